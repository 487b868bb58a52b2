"""Sweep results people analyse: a column per varied setting and the rows' provenance, a sorted
export that never touches episodes.csv, typed loading in pandas and polars, and the report's
paired comparison of the variants (McNemar's exact test, per-problem wins and losses)."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import shutil
from pathlib import Path

import pytest

import apf_mj
from apf_mj.cli import main
from apf_mj.errors import ApfMjError
from apf_mj.report import holm_adjust, mcnemar_exact, paired_comparison, write_report
from apf_mj.sweep import (
    ROW_KEY,
    column_types,
    columns,
    export_sorted,
    load_sweep,
    read_episodes,
    run_sweep,
)
from apf_mj.sweep.results import CSV_NAME, META_NAME, format_rows, scan
from apf_mj.sweep.rows import error_rows, sweep_cells, variant_columns

from ._folders import sphere_sweep_head, write_folder

#: Three variants that set different keys: each row must still have every variant_ column.
SWEEP = (
    sphere_sweep_head("analysis", 3)
    + """
[[variant]]
max_steps = 300

[[variant]]
max_steps = 300
escape = false
escape_gain = 2

[[variant]]
algorithm = "apf-khatib"
max_steps = 300
"""
)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """A 3-problem, 3-variant kinematic sweep (9 rows): (sweep file, results folder)."""
    d = tmp_path_factory.mktemp("analysis")
    (d / "a.toml").write_text(SWEEP)
    run_sweep(d / "a.toml", d / "out", workers=1, progress=False)
    return d / "a.toml", d / "out"


@pytest.fixture
def folder(swept, tmp_path):
    """A copy of the swept results folder, free to damage."""
    shutil.copytree(swept[1], tmp_path / "out")
    return tmp_path / "out"


def _digest(path: Path) -> tuple[str, int]:
    return hashlib.sha256(path.read_bytes()).hexdigest(), path.stat().st_mtime_ns


# ---------------------------------------------------------------------------------------------
# Columns
def test_a_column_per_varied_setting_and_the_provenance(swept):
    """variant_<key> for every key any variant sets (in first-appearance order, after the keys),
    with the variant's value or else the base's; the sweep's name, short fingerprint and the
    version on every row."""
    path, out = swept
    sweep = load_sweep(path)
    header = columns(sweep)
    varied = ["variant_max_steps", "variant_escape", "variant_escape_gain", "variant_algorithm"]
    assert variant_columns(sweep) == varied
    assert header[5:9] == varied and header[-3:] == [
        "sweep_name",
        "sweep_fingerprint",
        "apf_mj_version",
    ]
    rows = scan(out / CSV_NAME).rows
    assert len(rows) == 9 and scan(out / CSV_NAME).header == header
    expected = {
        "0": ("300", "true", "1.0", "apf"),  # escape, escape_gain, algorithm: the base's
        "1": ("300", "false", "2.0", "apf"),  # TOML's 2 for a float setting: 2.0
        "2": ("300", "true", "1.0", "apf-khatib"),
    }
    for r in rows:
        assert tuple(r[c] for c in varied) == expected[r["variant"]]
        assert r["sweep_name"] == "analysis"
        assert r["sweep_fingerprint"] == sweep.fingerprint[:12]
        assert r["apf_mj_version"] == apf_mj.__version__
    # the header is in the folder's fingerprint: sweep.json records it
    meta = json.loads((out / META_NAME).read_text())
    assert meta["definition"]["columns"] == header


def test_a_sweep_without_variants_has_no_variant_columns(tmp_path):
    p = tmp_path / "plain.toml"
    p.write_text(SWEEP[: SWEEP.index("[[variant]]")])
    sweep = load_sweep(p)
    assert variant_columns(sweep) == [] and sweep_cells(sweep, 0)["sweep_name"] == "analysis"
    assert [c for c in columns(sweep) if c.startswith("variant")] == ["variant", "variant_label"]


# ---------------------------------------------------------------------------------------------
# The sorted export
def _shuffle_and_damage(folder: Path) -> list[bytes]:
    """Reverse the rows (tasks finish in any order), make one task incomplete (its row says 2
    rows), add a garbage line and a torn tail. Returns the lines of the complete tasks' rows."""
    csv_path = folder / CSV_NAME
    head, *lines = csv_path.read_bytes().splitlines(keepends=True)
    lines.reverse()
    cells = next(csv.reader([lines[0].decode()]))
    assert cells[4] == "1"  # task_rows
    cells[4] = "2"
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    lines[0] = buf.getvalue().encode()
    csv_path.write_bytes(head + b"".join(lines) + b"garbage\n" + b"0,1,torn")
    return lines[1:]


def test_export_is_sorted_complete_and_leaves_the_source_alone(folder):
    kept = _shuffle_and_damage(folder)
    before = {n: _digest(folder / n) for n in (CSV_NAME, META_NAME)}
    info = export_sorted(folder)
    assert {n: _digest(folder / n) for n in (CSV_NAME, META_NAME)} == before
    out = Path(info["csv"])
    assert out == folder / "episodes_sorted.csv"
    assert (info["rows"], info["tasks"], info["incomplete_rows"], info["bad_lines"]) == (8, 8, 1, 1)
    assert info["torn_bytes"] == len(b"0,1,torn") and info["problems"]
    head, *lines = out.read_bytes().splitlines(keepends=True)
    assert head == (folder / CSV_NAME).read_bytes().splitlines(keepends=True)[0]
    assert sorted(lines) == sorted(kept)  # the rows' lines byte for byte
    keys = [tuple(int(r[k]) for k in ROW_KEY) for r in scan(out).rows]
    assert keys == sorted(keys) and len(keys) == 8
    # a resume then repairs the source as before (the export took nothing from it)
    assert len(scan(folder / CSV_NAME).bad) == 1


def test_export_refuses_the_folders_own_files(folder, tmp_path):
    for name in (CSV_NAME, META_NAME):
        before = _digest(folder / name)
        with pytest.raises(ApfMjError, match="never modifies"):
            export_sorted(folder, folder / name)
        assert _digest(folder / name) == before
    with pytest.raises(ApfMjError, match="expected a sweep's results folder"):
        export_sorted(tmp_path / "nowhere")
    info = export_sorted(folder, tmp_path / "elsewhere" / "x.csv")
    assert info["rows"] == 9 and (tmp_path / "elsewhere" / "x.csv").is_file()


def test_export_command(folder, tmp_path, capsys):
    assert main(["export", str(folder), "--out", str(tmp_path / "s.csv")]) == 0
    assert "wrote" in capsys.readouterr().out and (tmp_path / "s.csv").is_file()
    assert main(["export", str(folder), "--out", str(folder / CSV_NAME)]) == 2
    assert "never modifies" in capsys.readouterr().err


def test_export_of_a_sweep_sets_folder(folder, tmp_path):
    """Each part into its own folder; --out is refused there."""
    top = tmp_path / "set"
    top.mkdir()
    shutil.copytree(folder, top / "part_a")
    (top / "sweep_set.json").write_text(json.dumps({"parts": [{"name": "part_a", "path": "x"}]}))
    info = export_sorted(top)
    assert info["parts"]["part_a"]["rows"] == 9
    assert (top / "part_a" / "episodes_sorted.csv").is_file()
    with pytest.raises(ApfMjError, match="sweep set"):
        export_sorted(top, tmp_path / "one.csv")


# ---------------------------------------------------------------------------------------------
# pandas and polars
def _with_an_error_row(swept, folder: Path) -> None:
    """Append an error row (empty numbers; its reason "None", which is text, not missing)."""
    sweep = load_sweep(swept[0])
    row = {**error_rows(sweep, 7, 0, "None")[0], **sweep_cells(sweep, 0)}
    with open(folder / CSV_NAME, "ab") as fh:
        fh.write(format_rows([row], columns(sweep)))


def test_plain_pandas_and_polars_read_the_export_with_the_right_types(folder):
    pd = pytest.importorskip("pandas")
    pl = pytest.importorskip("polars")
    out = export_sorted(folder)["csv"]
    df = pd.read_csv(out)
    assert pd.api.types.is_string_dtype(df["outcome"])
    assert pd.api.types.is_integer_dtype(df["steps"])
    assert pd.api.types.is_float_dtype(df["min_clearance"])
    assert pd.api.types.is_float_dtype(df["first_contact_time"])
    assert df["first_contact_time"].isna().any()  # no contact: empty cells are missing
    assert pd.api.types.is_bool_dtype(df["variant_escape"])
    assert pd.api.types.is_integer_dtype(df["variant_max_steps"])
    assert list(df["episode"]) == sorted(df["episode"])
    lf = pl.read_csv(out)
    assert lf.schema["outcome"] == pl.String and lf.schema["steps"] == pl.Int64
    assert lf.schema["min_clearance"] == pl.Float64
    assert lf.schema["variant_escape"] == pl.Boolean


def test_read_episodes_types_every_column(swept, folder):
    """With an error row (missing numbers) and a column that is empty everywhere
    (first_contact_time, problem_note), where plain inference guesses: the declared types."""
    pd = pytest.importorskip("pandas")
    pl = pytest.importorskip("polars")
    _with_an_error_row(swept, folder)
    types = column_types(scan(folder / CSV_NAME).header)
    want_pd = {"int": "Int64", "float": "float64", "bool": "boolean", "str": "string"}
    df = read_episodes(folder)
    assert len(df) == 10
    assert {c: str(df[c].dtype) for c in df.columns} == {c: want_pd[t] for c, t in types.items()}
    error = df[df["outcome"] == "error"].iloc[0]
    assert pd.isna(error["steps"]) and error["reason"] == "None"
    assert df["first_contact_time"].isna().all() and df["variant_escape"].dtype == "boolean"
    want_pl = {"int": pl.Int64, "float": pl.Float64, "bool": pl.Boolean, "str": pl.String}
    lf = read_episodes(export_sorted(folder)["csv"], library="polars")
    assert dict(lf.schema) == {c: want_pl[t] for c, t in types.items()}
    err = lf.filter(pl.col("outcome") == "error")
    assert err["steps"][0] is None and err["reason"][0] == "None"
    assert lf["first_contact_time"].null_count() == len(lf)
    with pytest.raises(ApfMjError, match="library"):
        read_episodes(folder, library="spark")


# ---------------------------------------------------------------------------------------------
# The paired comparison
def test_mcnemar_exact_known_values():
    """Two-sided exact binomial p-values at 1/2: 2 * P(X <= min) for X ~ Bin(n, 1/2)."""
    assert mcnemar_exact(1, 7) == pytest.approx(2 * (1 + 8) / 2**8, rel=1e-12)  # 0.0703125
    assert mcnemar_exact(7, 1) == mcnemar_exact(1, 7)
    assert mcnemar_exact(0, 10) == pytest.approx(2 / 2**10, rel=1e-12)
    assert mcnemar_exact(3, 3) == 1.0 and mcnemar_exact(0, 0) == 1.0
    assert holm_adjust([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm_adjust([]) == []


def _row(e, v, outcome, start=0):
    return {
        "episode": str(e),
        "variant": str(v),
        "variant_label": "ab"[v],
        "start_index": str(start),
        "outcome": outcome,
    }


def _pairs_example() -> list[dict]:
    """A and B on 12 problems: both reach 3, only A 1, only B 7, neither 1; problem 12 is
    invalid for A (left out), problem 13 has no B row (left out)."""
    plan = ["AB"] * 3 + ["A"] + ["B"] * 7 + [""]
    rows = []
    for e, who in enumerate(plan):
        rows.append(_row(e, 0, "reached" if "A" in who else "local_minimum"))
        rows.append(_row(e, 1, "reached" if "B" in who else "step_budget"))
    rows += [_row(12, 0, "start_in_collision"), _row(12, 1, "reached"), _row(13, 0, "reached")]
    return rows


def test_paired_comparison_counts_and_mcnemar():
    (pair,) = paired_comparison(_pairs_example())
    assert (pair["a"], pair["b"], pair["pairs"]) == ("a", "b", 12)
    assert (pair["both"], pair["only_a"], pair["only_b"], pair["neither"]) == (3, 1, 7, 1)
    assert pair["p_value"] == pytest.approx(0.0703125, rel=1e-12)
    assert pair["p_holm"] == pair["p_value"]  # one pair
    assert (pair["problems"], pair["a_wins"], pair["b_wins"], pair["ties"]) == (12, 1, 7, 4)


def test_per_problem_wins_with_several_starts():
    """Problems with several starts (IK branches): a problem is A's where A reaches the goal
    from more of its paired starts; the rows are still compared one by one."""
    outcomes = {  # problem: (A's starts, B's starts), True = reached
        0: ((True, True, False), (True, False, False)),  # A better
        1: ((True, False), (False, True)),  # a tie, with two discordant rows
        2: ((False,), (True,)),  # B better
    }
    rows = []
    for e, (a, b) in outcomes.items():
        for v, starts in ((0, a), (1, b)):
            for k, ok in enumerate(starts):
                rows.append(_row(e, v, "reached" if ok else "local_minimum", start=k))
    (pair,) = paired_comparison(rows)
    assert (pair["a_wins"], pair["b_wins"], pair["ties"]) == (1, 1, 1)
    assert (pair["pairs"], pair["only_a"], pair["only_b"], pair["both"]) == (6, 2, 2, 1)
    assert pair["p_value"] == 1.0


def test_report_has_the_paired_table(tmp_path):
    rows = _pairs_example()
    write_folder(tmp_path, rows)
    write_report(tmp_path)
    text = (tmp_path / "report.md").read_text()
    assert "## Paired comparison (the same problems)" in text
    assert "| `a` | `b` | 12 | 3 | 1 | 7 | 1 | 0.0703 | 0.0703 | 1 / 7 / 4 |" in text
    doc = json.loads((tmp_path / "summary.json").read_text())
    assert doc["paired"][0]["only_b"] == 7 and doc["paired"][0]["p_value"] == pytest.approx(
        0.0703125
    )
    for name in ("success_by_variant.png", "clearance_histogram.png", "outcomes.png"):
        assert (tmp_path / name).stat().st_size > 0


def test_report_of_a_real_sweep_compares_every_pair(folder):
    write_report(folder)
    doc = json.loads((folder / "summary.json").read_text())
    assert [(p["a"], p["b"]) for p in doc["paired"]] == [
        ("max_steps=300", "max_steps=300,escape=false,escape_gain=2"),
        ("max_steps=300", "algorithm=apf-khatib,max_steps=300"),
        ("max_steps=300,escape=false,escape_gain=2", "algorithm=apf-khatib,max_steps=300"),
    ]
    for p in doc["paired"]:  # one start per problem: a problem is a row
        assert p["pairs"] == p["problems"] == 3
        assert p["both"] + p["only_a"] + p["only_b"] + p["neither"] == p["pairs"]
