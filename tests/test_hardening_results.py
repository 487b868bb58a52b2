"""Results that cannot be mixed, folders that cannot be escaped (issue: the second fuzz and fault
campaign).

- A row copied in from another sweep (another seed: another fingerprint) is a bad line for
  ``report``, ``export`` and a resume, which quarantines it to ``rejected.txt``; a folder of an
  older apf-mj without the provenance columns is refused with one line.
- No command writes through a symbolic link inside a results folder, onto a special file, or
  outside the folder it was given (sweep-set part names are plain file names).
- Typed cells, CRLF and BOM files, repeated columns and non-finite numbers are handled.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from apf_mj.cli import main
from apf_mj.errors import ApfMjError
from apf_mj.report import summarize, write_report
from apf_mj.sweep import TIMING_COLUMNS, read_rows, run_sweep
from apf_mj.sweep.export import export_sorted
from apf_mj.sweep.results import CSV_NAME, META_NAME, REJECTED_NAME, scan
from apf_mj.sweep.sets import SET_FILE, load_sweep_set

from .test_sweep import SWEEP

KEY = ("episode", "variant", "start_index")
SMALL = SWEEP.replace("episodes = 6", "episodes = 3")


def _stable(rows):
    return {
        tuple(int(r[k]) for k in KEY): {k: v for k, v in r.items() if k not in TIMING_COLUMNS}
        for r in rows
    }


@pytest.fixture(scope="module")
def two(tmp_path_factory):
    """Sweeps A (seed 3) and B (seed 4) that differ in their seed alone, each run once."""
    d = tmp_path_factory.mktemp("two")
    (d / "a.toml").write_text(SMALL)
    (d / "b.toml").write_text(SMALL.replace("seed = 3", "seed = 4"))
    for name in ("a", "b"):
        run_sweep(d / f"{name}.toml", d / name, workers=1, progress=False)
    return d


def _copy(two, tmp_path) -> Path:
    for name in ("a.toml", "b.toml"):
        shutil.copy(two / name, tmp_path / name)
    for name in ("a", "b"):
        shutil.copytree(two / name, tmp_path / name)
    return tmp_path


def _lines(p: Path) -> list[bytes]:
    return p.read_bytes().splitlines(keepends=True)


# -------------------------------------------------------------------------------------------
# Mixing
def test_rows_of_another_sweep_are_bad_lines_and_a_resume_quarantines_them(two, tmp_path):
    d = _copy(two, tmp_path)
    reference = _stable(scan(two / "a" / CSV_NAME).rows)
    shutil.copy(d / "b" / CSV_NAME, d / "a" / CSV_NAME)  # B's rows under A's sweep.json

    with pytest.raises(ApfMjError, match="no episodes to report"):
        write_report(d / "a", plots=False)
    assert export_sorted(d / "a")["rows"] == 0

    info = run_sweep(d / "a.toml", d / "a", workers=1, progress=False)
    assert info["tasks"] == 6 and info["skipped"] == 0  # every task of A runs: none was done
    assert _stable(scan(d / "a" / CSV_NAME).rows) == reference
    rejected = (d / "a" / REJECTED_NAME).read_text()
    assert rejected.count("a row of another sweep (sweep_fingerprint") == 6


def test_spliced_rows_for_missing_tasks_are_not_kept(two, tmp_path):
    d = _copy(two, tmp_path)
    reference = _stable(scan(two / "a" / CSV_NAME).rows)
    a, b = _lines(d / "a" / CSV_NAME), _lines(d / "b" / CSV_NAME)
    (d / "a" / CSV_NAME).write_bytes(b"".join(a[:4] + b[4:]))  # B's rows for A's last 3 tasks

    summary = write_report(d / "a", plots=False)
    assert sum(s["episodes"] for s in summary.values()) == 3
    text = (d / "a" / "report.md").read_text()
    assert "a row of another sweep" in text  # the data problems name them

    info = run_sweep(d / "a.toml", d / "a", workers=1, progress=False)
    assert info["tasks"] == 3
    assert _stable(scan(d / "a" / CSV_NAME).rows) == reference


def test_a_rows_under_b_sweep_json_are_refused_by_b(two, tmp_path):
    d = _copy(two, tmp_path)
    reference = _stable(scan(two / "b" / CSV_NAME).rows)
    shutil.copy(d / "a" / CSV_NAME, d / "b" / CSV_NAME)
    run_sweep(d / "b.toml", d / "b", workers=1, progress=False)
    assert _stable(scan(d / "b" / CSV_NAME).rows) == reference


def test_an_old_folder_without_provenance_columns_is_refused(two, tmp_path, capsys):
    d = _copy(two, tmp_path)
    lines = list(csv.reader(io.StringIO((d / "a" / CSV_NAME).read_text())))
    keep = [i for i, c in enumerate(lines[0]) if c not in ("sweep_name", "sweep_fingerprint")]
    body = io.StringIO()
    csv.writer(body, lineterminator="\n").writerows([[r[i] for i in keep] for r in lines])
    (d / "a" / CSV_NAME).write_text(body.getvalue())
    before = (d / "a" / CSV_NAME).read_bytes()
    for argv in (["report", str(d / "a")], ["export", str(d / "a")]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "older apf-mj" in err[0]
    with pytest.raises(ApfMjError, match="an older apf-mj"):
        run_sweep(d / "a.toml", d / "a", workers=1, progress=False)
    assert (d / "a" / CSV_NAME).read_bytes() == before


def test_a_folder_without_sweep_json_is_refused_by_report(two, tmp_path):
    d = _copy(two, tmp_path)
    (d / "a" / META_NAME).unlink()
    with pytest.raises(ApfMjError, match="no sweep.json"):
        write_report(d / "a")


def test_read_rows_of_a_folder_checks_its_rows(two, tmp_path):
    d = _copy(two, tmp_path)
    a, b = _lines(d / "a" / CSV_NAME), _lines(d / "b" / CSV_NAME)
    (d / "a" / CSV_NAME).write_bytes(b"".join(a + b[1:2]))
    assert len(read_rows(d / "a")) == 6  # B's row is not A's
    assert len(read_rows(d / "a" / CSV_NAME)) == 6  # a duplicate key: the first row stays


# -------------------------------------------------------------------------------------------
# Cells and lines
@pytest.mark.parametrize(
    "column, cell", [("min_clearance", "abc"), ("contacts", "lots"), ("sim_time", '"1,5"')]
)
def test_typed_cells_are_checked(two, tmp_path, column, cell):
    d = _copy(two, tmp_path)
    lines = _lines(d / "a" / CSV_NAME)
    header = next(csv.reader([lines[0].decode()]))
    cells = next(csv.reader([lines[1].decode()]))
    cells[header.index(column)] = "@"
    quoted = io.StringIO()
    csv.writer(quoted, lineterminator="\n").writerow(cells)
    lines[1] = quoted.getvalue().replace("@", cell).encode()
    (d / "a" / CSV_NAME).write_bytes(b"".join(lines))
    summary = write_report(d / "a", plots=False)
    assert sum(s["episodes"] for s in summary.values()) == 5
    assert f"{column} must be a" in (d / "a" / "report.md").read_text()
    info = export_sorted(d / "a")
    assert info["bad_lines"] == 1 and info["rows"] == 5


def test_crlf_and_bom_files_are_read_and_repaired(two, tmp_path):
    d = _copy(two, tmp_path)
    reference = _stable(scan(two / "a" / CSV_NAME).rows)
    data = (d / "a" / CSV_NAME).read_bytes()
    (d / "a" / CSV_NAME).write_bytes(b"\xef\xbb\xbf" + data.replace(b"\n", b"\r\n"))
    assert _stable(read_rows(d / "a")) == reference
    assert sum(s["episodes"] for s in write_report(d / "a", plots=False).values()) == 6
    info = run_sweep(d / "a.toml", d / "a", workers=1, progress=False)
    assert info["tasks"] == 0
    assert (d / "a" / CSV_NAME).read_bytes() == data  # rewritten with \n, no BOM


def test_a_header_that_repeats_a_column_is_refused(two, tmp_path):
    d = _copy(two, tmp_path)
    lines = _lines(d / "a" / CSV_NAME)
    lines[0] = lines[0].replace(b",reason,", b",outcome,", 1)
    (d / "a" / CSV_NAME).write_bytes(b"".join(lines))
    with pytest.raises(ApfMjError, match="repeats the column"):
        write_report(d / "a")


def test_summary_json_is_strict_json(two, tmp_path):
    d = _copy(two, tmp_path)
    meta = json.loads((d / "a" / META_NAME).read_text())
    meta["seed_note"] = float("nan")  # a non-finite number in sweep.json comes back as null
    (d / "a" / META_NAME).write_text(json.dumps(meta))
    write_report(d / "a", plots=False)

    def refuse(token):
        raise AssertionError(f"summary.json holds {token}")

    doc = json.loads((d / "a" / "summary.json").read_text(), parse_constant=refuse)
    assert doc["meta"]["seed_note"] is None


@pytest.mark.parametrize(
    "rows",
    [[{}], [{"variant": "0"}], ["text"], [{"variant": "x", "episode": "0", "outcome": "reached"}]],
)
def test_summarize_refuses_rows_without_keys(rows):
    with pytest.raises(ApfMjError) as info:
        summarize(rows)
    assert isinstance(info.value, ValueError) and "row 0" in str(info.value)


# -------------------------------------------------------------------------------------------
# Links, special files, escapes
def _victim(tmp_path: Path) -> Path:
    v = tmp_path / "victim.txt"
    v.write_text("precious\n")
    return v


@pytest.mark.parametrize(
    "name", [".lock", "episodes.csv", "sweep.json", "rejected.txt", "report.md", "summary.json"]
)
def test_no_command_writes_through_a_link_in_the_folder(two, tmp_path, name, capsys):
    d = _copy(two, tmp_path)
    victim = _victim(tmp_path)
    target = d / "a" / name
    if target.exists():
        target.unlink()
    target.symlink_to(victim)
    lines = _lines(d / "a" / CSV_NAME) if name != "episodes.csv" else None
    if lines is not None:  # a garbage line: a resume would write rejected.txt
        (d / "a" / CSV_NAME).write_bytes(b"".join(lines) + b"garbage\n")
    codes = [
        main(["sweep", str(d / "a.toml"), "--out", str(d / "a"), "--workers", "1", "--quiet"]),
        main(["report", str(d / "a"), "--no-plots"]),
        main(["export", str(d / "a")]),
    ]
    err = capsys.readouterr().err
    assert victim.read_text() == "precious\n"
    assert target.is_symlink()
    assert 2 in codes and "symbolic link" in err  # one line each: test_the_cli_never_...


def test_a_link_to_a_plot_is_not_followed(two, tmp_path):
    d = _copy(two, tmp_path)
    victim = _victim(tmp_path)
    (d / "a" / "outcomes.png").symlink_to(victim)
    with pytest.raises(ApfMjError, match="symbolic link"):
        write_report(d / "a")
    assert victim.read_text() == "precious\n"


def test_export_refuses_special_files_and_links_as_out(two, tmp_path, capsys):
    d = _copy(two, tmp_path)
    victim = _victim(tmp_path)
    link = tmp_path / "link.csv"
    link.symlink_to(victim)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for out in ("/dev/full", "/dev/null", str(link), str(fifo)):
        assert main(["export", str(d / "a"), "--out", out]) == 2, out
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "cannot write" in err[0], err
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    assert victim.read_text() == "precious\n" and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_link_loop_is_one_line(tmp_path, capsys):
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    for cmd in ("export", "report"):
        assert main([cmd, str(loop)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "loop" in err[0]


SET = """
name = "s"
parts = ["part.toml"]
"""


@pytest.mark.parametrize(
    "name", ["../../escaped_part", "/tmp/apf_mj_escaped_abs", ".", "..", "a/b"]
)
def test_set_part_names_are_plain_file_names(tmp_path, name, capsys):
    (tmp_path / "part.toml").write_text(SMALL.replace('name = "t"', f'name = "{name}"'))
    (tmp_path / "set.toml").write_text(SET)
    with pytest.raises(ApfMjError, match="plain file name"):
        load_sweep_set(tmp_path / "set.toml")
    for argv in (
        ["check", str(tmp_path / "set.toml")],
        ["sweep", str(tmp_path / "set.toml"), "--out", str(tmp_path / "o" / "p"), "--quiet"],
    ):
        assert main(argv) == 2
        assert "plain file name" in capsys.readouterr().err
    assert (
        not (tmp_path / "escaped_part").exists()
        and not Path(name).is_absolute()
        or not (Path(name).exists())
    )
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").rglob("episodes.csv"))


@pytest.mark.parametrize("name", ["../victimdir/results", "/tmp/apf_mj_victim", ".", ""])
def test_a_hand_edited_set_record_cannot_send_report_outside(two, tmp_path, name, capsys):
    d = _copy(two, tmp_path)
    out = tmp_path / "set"
    out.mkdir()
    shutil.copytree(d / "a", out / "a")
    (out / SET_FILE).write_text(json.dumps({"name": "s", "parts": [{"name": name, "path": "x"}]}))
    (tmp_path / "victimdir" / "results").mkdir(parents=True)
    shutil.copytree(d / "b", tmp_path / "victimdir" / "results", dirs_exist_ok=True)
    before = sorted(p.name for p in (tmp_path / "victimdir" / "results").iterdir())
    for cmd in ("report", "export"):
        assert main([cmd, str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and SET_FILE in err[0]
    assert sorted(p.name for p in (tmp_path / "victimdir" / "results").iterdir()) == before


def test_a_part_folder_that_is_a_link_is_refused(two, tmp_path):
    d = _copy(two, tmp_path)
    out = tmp_path / "set"
    out.mkdir()
    (out / "a").symlink_to(d / "a")
    (out / SET_FILE).write_text(json.dumps({"name": "s", "parts": [{"name": "a", "path": "x"}]}))
    with pytest.raises(ApfMjError, match="symbolic link"):
        write_report(out)
    assert not (d / "a" / "report.md").exists()


def test_the_cli_never_tracebacks_on_a_link_in_the_folder(two, tmp_path):
    """The same as above through a real process: exit 2 and one line on stderr."""
    d = _copy(two, tmp_path)
    victim = _victim(tmp_path)
    (d / "a" / "report.md").symlink_to(victim)
    r = subprocess.run(
        [sys.executable, "-m", "apf_mj", "report", str(d / "a"), "--no-plots"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert victim.read_text() == "precious\n"


def test_read_rows_of_a_missing_path_is_an_error(tmp_path):
    with pytest.raises(ApfMjError, match="no such file"):
        read_rows(tmp_path / "no_such_folder")
    with pytest.raises(TypeError):
        read_rows(3)


def test_report_notes_are_prefixed_lines(two, tmp_path, capsys):
    """Every stderr line of a report of a damaged folder is an apf-mj line (notes, then the
    error), so scripts can tell them apart."""
    d = _copy(two, tmp_path)
    shutil.copy(d / "b" / CSV_NAME, d / "a" / CSV_NAME)
    assert main(["report", str(d / "a"), "--no-plots"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[-1].startswith("apf-mj: error: ") and "no episodes to report" in lines[-1]
    assert len(lines) > 1 and all(x.startswith("apf-mj: note: ") for x in lines[:-1])


def test_a_dotted_key_too_deep_is_refused_before_the_parser(tmp_path, monkeypatch):
    """tomllib builds every level of a dotted key (20,000 levels: 1.7 GB): the text is checked
    first, so the parser never sees it."""
    import tomllib

    from apf_mj.errors import ScenarioError
    from apf_mj.scenario import read_toml

    p = tmp_path / "deep.toml"
    p.write_text("a." * 20000 + "a = 1\n")

    def parser_called(*a, **k):
        raise AssertionError("the parser ran")

    monkeypatch.setattr(tomllib, "loads", parser_called)
    with pytest.raises(ScenarioError, match="nested at most 32 deep"):
        read_toml(p)
    assert main(["run", "paper_sphere", "--kinematic", "--set", "x={" + "a." * 40 + "a=1}"]) == 2
