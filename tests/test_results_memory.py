"""Memory stays bounded whatever the number of rows: ``report``, ``export`` and a resume of a
generated million-row results folder (0.9 GB of CSV) each peak at <= 500 MB (marked slow: about
three minutes, ``report`` and ``export`` run at the same time; ``benchmarks/large_folder.py``
prints the same figures)."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

from apf_mj.sweep.results import CSV_NAME, REJECTED_NAME, scan

_BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "large_folder.py"
ROWS = int(os.environ.get("APF_MJ_MEMORY_ROWS", "1000000"))
LIMIT_MB = 500


def _bench():
    spec = importlib.util.spec_from_file_location("large_folder", _BENCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_a_million_row_folder_in_bounded_memory(tmp_path):
    result = _bench().measure(ROWS, tmp_path, parallel=True)  # report beside export: CI time
    for name, r in result["commands"].items():
        assert r["exit"] == 0, (name, r)
        assert r["peak_mb"] <= LIMIT_MB, (name, r, result)
    out = tmp_path / "out"
    assert (out / "report.md").exists() and (out / "episodes_sorted.csv").exists()
    # the resume repaired the 3 planted bad lines and kept every row
    assert b"garbage" in (out / REJECTED_NAME).read_bytes()
    with open(out / CSV_NAME, "rb") as fh:
        lines = sum(1 for _ in fh)
    assert lines == ROWS + 1


def test_the_generator_makes_valid_rows(tmp_path):
    """The benchmark's folder is a real sweep's: every generated line is a valid row."""
    bench = _bench()
    _sweep, out, problems = bench.make_folder(tmp_path, 40)
    s = scan(out / CSV_NAME)
    assert len(s.rows) == 40 and problems == 20
    assert [n for n, *_ in s.bad] == [42, 43, 44]  # garbage, a short row, a duplicate
