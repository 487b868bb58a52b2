"""Results folders written by hand for the report's tests: rows with their provenance and a
``sweep.json`` that records it (what ``apf-mj sweep`` writes, less the definition)."""

import csv
import json
from pathlib import Path

import apf_mj
from apf_mj.sweep.results import CSV_NAME, FORMAT, META_NAME

PROVENANCE = {
    "sweep_name": "by_hand",
    "sweep_fingerprint": "0123456789ab",
    "apf_mj_version": apf_mj.__version__,
}


def write_folder(folder: Path, rows: list[dict], **meta) -> Path:
    """Write ``rows`` (dicts, one column set) as ``folder/episodes.csv`` with ``sweep.json``."""
    folder.mkdir(parents=True, exist_ok=True)
    rows = [{**r, **PROVENANCE} for r in rows]
    with open(folder / CSV_NAME, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    doc = {"format": FORMAT, "name": "by_hand", "provenance": PROVENANCE, **meta}
    (folder / META_NAME).write_text(json.dumps(doc))
    return folder


def sphere_sweep_head(name: str, episodes: int, extra: str = "") -> str:
    """The head of a small kinematic sweep around the Table 2 sphere (TOML): its name, base,
    episodes, seed and ``extra`` top-level lines, then start ranges near the Table 2 start and
    the sphere's position and radius ranges; a test appends its [planner] and variants."""
    from apf_mj.scenario import SCENARIO_DIR

    return f'''name = "{name}"
base = "{SCENARIO_DIR / "paper_sphere.toml"}"
episodes = {episodes}
seed = 3
mode = "kinematic"
{extra}
[start]
q_low = ["-pi/1.7 - 0.2", "-pi/3 - 0.1", "pi/4 - 0.1", 0.4, 0.7, 0.0]
q_high = ["-pi/1.7 + 0.2", "-pi/3 + 0.1", "pi/4 + 0.1", 0.6, 0.9, 0.3]

[[obstacles]]
index = 0
between_low = 0.3
between_high = 0.7
offset = 0.05
radius_low = 0.1
radius_high = 0.25
'''
