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
