"""docs/figures.py: every table a page includes is written from the stored data (or says how to
measure it), and the stored scripts' output and the suite's JUnit reports render as tables."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


@pytest.fixture()
def figures(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("docs_figures", DOCS / "figures.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "GENERATED", tmp_path / "_generated")
    return module


def _includes() -> set[str]:
    found = set()
    for page in DOCS.glob("*.md"):
        found |= set(re.findall(r"\{include\} _generated/([\w.-]+\.md)", page.read_text()))
    return found


def test_every_included_table_is_written(figures):
    written = {p.name for p in figures.write_generated()}
    wanted = _includes()
    assert wanted, "the pages include no generated table"
    assert wanted <= written, sorted(wanted - written)


def test_no_page_keeps_a_table_typed_by_hand():
    """The pages' measured tables come from docs/data/ (issue: "never typed by hand"): no page
    keeps a note of a table "Measured by hand", nor a Markdown table row of rates with their
    intervals ("55.3 % [50.9, 59.6]") typed into the page instead of included."""
    left = {}
    for page in DOCS.glob("*.md"):
        text = page.read_text()
        n = text.count("**Measured by hand**")
        rate = re.compile(r"\d % \[\d")
        n += sum(1 for line in text.splitlines() if line.startswith("|") and rate.search(line))
        if n:
            left[page.name] = n
    assert left == {}, left


def test_a_stored_script_renders_as_markdown_or_as_text(figures):
    doc = {
        "stamp": figures.stamp(),
        "command": "python benchmarks/servo.py",
        "wall_s": 3.0,
        "output": "### A heading\n1. a numbered heading\n| a | b |\n|---|---|\n| 1 | 2 |\n",
    }
    md = figures.script_markdown("servo", doc)
    assert "**A heading**" in md and "**1. a numbered heading**" in md and "| 1 | 2 |" in md
    assert "python benchmarks/servo.py" in md and "(3 s)" in md
    text = figures.script_markdown("servo_loop_500hz", dict(doc, output="2500 calls"))
    assert "```text\n2500 calls\n```" in text
    assert "--script servo" in figures.script_markdown("servo", None)


def test_the_suites_junit_reports_become_a_table(figures, tmp_path, monkeypatch):
    monkeypatch.setattr(figures, "SUITE_JSON", tmp_path / "suite.json")
    fast, slow = tmp_path / "junit-fast.xml", tmp_path / "junit-slow.xml"
    fast.write_text(
        '<?xml version="1.0"?><testsuites><testsuite name="pytest" errors="0" failures="1"'
        ' skipped="2" tests="10" time="12.5"/></testsuites>'
    )
    slow.write_text(
        '<testsuite name="pytest" errors="0" failures="0" skipped="0" tests="3" time="40"/>'
    )
    figures.store_suite([str(fast), str(slow)])
    doc = json.loads((tmp_path / "suite.json").read_text())
    assert [t["tests"] for t in doc["tiers"]] == [10, 3]
    md = figures.suite_markdown(doc)
    assert "| fast (`-m 'not slow'`) | 10 | 7 | 1 | 2 | 12 s |" in md
    assert "| slow | 3 | 3 | 0 | 0 | 40 s |" in md and "13 tests in all." in md
    with pytest.raises(SystemExit, match="no such file"):
        figures.store_suite([str(tmp_path / "missing.xml")])


def test_a_held_out_seed_is_stored_beside_the_files_own(figures, tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text('name = "s"\nseed = 7\n')
    assert not figures._held_out({"sweep": str(sweep), "name": "s", "seed": 7})
    assert figures._held_out({"sweep": str(sweep), "name": "s", "seed": 8})


def test_the_readmes_generated_blocks_are_the_stored_data(figures):
    """README.md's MotionBenchMaker table (from docs/data/scripts/mbm.json) and its safety item
    (from the stored sweeps) are written by docs/figures.py: the committed README holds exactly
    what it would write, and an edit by hand is written over."""
    text = (ROOT / "README.md").read_text()
    for begin, end in [
        (figures.README_BEGIN, figures.README_END),
        (figures.README_SAFETY_BEGIN, figures.README_SAFETY_END),
    ]:
        assert begin in text and end in text
    path = figures.SCRIPTS_DIR / "mbm.json"
    doc = json.loads(path.read_text()) if path.is_file() else None
    sweeps = {p.stem: json.loads(p.read_text()) for p in figures.SWEEPS.glob("*.json")}
    assert figures.readme_text(text, doc, sweeps) == text
    edited = text.replace(figures.README_END, "| a row typed by hand |\n" + figures.README_END)
    edited = edited.replace(
        figures.README_SAFETY_END, "- typed by hand\n" + figures.README_SAFETY_END
    )
    assert figures.readme_text(edited, doc, sweeps) == text


def test_the_readmes_safety_item_sums_the_four_sweeps(figures):
    def variant(valid, feasible, success, collision):
        rate = success / feasible
        return dict(valid=valid, feasible=feasible, success_feasible=success,
                    success_feasible_rate=rate, collision=collision)  # fmt: skip

    sweeps = {}
    for k, name in enumerate(figures.SAFETY_SWEEPS):
        sweeps[name] = {
            "results_finished": f"2026-12-2{k} 10:00 UTC",
            "stamp": {"date": "2026-12-25 10:00 UTC"},
            "variants": {
                "algorithm=apf": variant(500, 400, 100 + 100 * k, 0),
                "algorithm=apf-guided": variant(500, 400, 400, 0),
                "algorithm=mink": variant(500, 400, 200, k),
            },
        }
    item = " ".join(figures.readme_safety(sweeps).split())
    assert "(2,000 valid episodes per planner)" in item
    assert "reached 1,600 of the 1,600 feasible problems with 0 episodes in contact" in item
    assert "the paper's APF 25-100 % of them with 0" in item
    assert "mink collided in 6 episodes" in item and "run 2026-12-23" in item
    assert "seed" not in item  # no held-out seed stored
    for name in figures.SAFETY_SWEEPS[:3]:  # a held-out seed with three of the four: not shown
        sweeps[f"{name}_seed5"] = sweeps[name]
    assert "seed" not in " ".join(figures.readme_safety(sweeps).split())
    sweeps["sweep_bore_seed5"] = dict(sweeps["sweep_bore"], results_finished="2026-12-30 1:00")
    item = " ".join(figures.readme_safety(sweeps).split())
    assert "on problems not tuned on (seed 5) `apf-guided` reached 1,600 of the 1,600" in item
    assert "run 2026-12-30" in item
    del sweeps["sweep_bore"]
    assert "not stored yet" in figures.readme_safety(sweeps)


def test_a_stored_sweep_shows_its_outcomes_and_short_labels(figures):
    """A stored sweep's section: the variants named without ``algorithm=``, and an outcomes
    table with the outcomes some variant has (and only those) and the escapes."""

    def variant(reached, trapped, escapes, after):
        return {
            "valid": 10,
            "feasible": 10,
            "success_feasible_rate": reached / 10,
            "success_feasible_ci95": [0.0, 1.0],
            "success_rate": reached / 10,
            "success_ci95": [0.0, 1.0],
            "outcomes": {"reached": reached, "local_minimum": trapped, "collision": 0},
            "episodes_with_escapes": escapes,
            "successes_after_escape": after,
            "collision_with": {"obstacle": 0, "floor": 0, "self": escapes},
        }

    doc = {
        "name": "s",
        "kind": "sweep",
        "folder": "r",
        "command": "apf-mj report r",
        "results_finished": None,
        "stamp": figures.stamp(),
        "meta": {"episodes": 10, "seed": 1, "mode": "physics"},
        "variants": {
            "algorithm=apf": variant(6, 4, 5, 1),
            "algorithm=apf,escape=false": variant(5, 5, 0, 0),
        },
    }
    md = figures.sweep_markdown(doc)
    assert "algorithm=" not in md
    head = "| variant | reached | local_minimum | in contact: obstacle / floor / self |"
    assert head + " with an escape | reached after an escape |" in md
    assert "| `apf` | 6 | 4 | 0 / 0 / 5 | 5 | 1 |" in md
    assert "| `apf, escape=false` | 5 | 5 | 0 / 0 / 0 | 0 | 0 |" in md


def test_a_sweep_set_drawn_with_another_seed_is_stored_under_its_own_name(
    figures, tmp_path, monkeypatch
):
    monkeypatch.setattr(figures, "SWEEPS", tmp_path / "sweeps")
    folder = tmp_path / "robots_99"
    parts = ["a", "b"]
    for name in parts:
        (folder / name).mkdir(parents=True)
        (folder / name / "episodes.csv").write_text("x\n")
        toml = tmp_path / f"{name}.toml"
        toml.write_text('name = "x"\nseed = 5\n')
        meta = {"name": name, "seed": 99, "sweep": str(toml), "episodes": 3}
        (folder / name / "summary.json").write_text(json.dumps({"meta": meta}))
    (folder / "sweep_set.json").write_text(json.dumps({"name": "robots", "parts": parts}))
    (folder / "summary.json").write_text(json.dumps({"parts": {"a: algorithm=apf": {}}}))
    path = figures.store_results(folder)
    assert path.name == "robots_seed99.json"
    assert json.loads(path.read_text())["parts_meta"]["b"]["seed"] == 99


def test_the_stored_sweeps_section_leaves_out_those_a_page_shows(figures, tmp_path, monkeypatch):
    docs, sweeps = tmp_path / "docs", tmp_path / "sweeps"
    docs.mkdir(), sweeps.mkdir()
    (docs / "page.md").write_text("```{include} _generated/sweep_shown.md\n```\n")
    monkeypatch.setattr(figures, "DOCS", docs)
    monkeypatch.setattr(figures, "SWEEPS", sweeps)
    for name in ("shown", "other"):
        doc = {
            "name": name,
            "kind": "sweep",
            "folder": name,
            "command": f"apf-mj report {name}",
            "results_finished": None,
            "stamp": figures.stamp(),
            "meta": {"episodes": 1},
            "variants": {},
        }
        (sweeps / f"{name}.json").write_text(json.dumps(doc))
    md = figures.sweeps_markdown()
    assert "### `other`" in md and "### `shown`" not in md
    assert "in {doc}`page`: `shown`" in md
