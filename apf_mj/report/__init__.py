"""A sweep's report: ``apf-mj report DIR`` writes ``report.md``, ``report.html``,
``summary.json`` and the figures (:func:`write_report`).

The package, one concept per module:

- :mod:`.statistics`: the numbers (:func:`summarize` per variant with Wilson intervals,
  percentiles and the outcome breakdown, :func:`paired_comparison` with McNemar's exact test
  and Holm's adjustment, :func:`by_speed`), and what they count;
- :mod:`.parameters`: which row columns hold what the sweep file draws (its ranges), and
  their values;
- :mod:`.plots`: the figures (a sweep's, and an episode's :func:`~.plots.plot_episode`);
- :mod:`.videos`: the failure videos rendered into the folder;
- :mod:`.markdown`: the text of ``report.md`` (one folder's, a sweep set's), with its figures
  and videos linked;
- :mod:`.html`: that text as ``report.html`` (the figures shown, the videos playing);
- here: reading a results folder (or a sweep set's folder of them) and writing the report's
  files, atomically and never through a link.
"""

from __future__ import annotations

import json
import logging
import math
import os
from pathlib import Path

from ..errors import ApfMjError
from ..outputs import resolve_folder, write_atomic
from ..sweep.results import CSV_NAME, Index, read_folder, read_meta
from ..sweep.sets import part_folder, set_parts
from ..sweep.table import Table
from .html import markdown_html
from .markdown import Media, report_markdown, set_markdown
from .parameters import SweptValues
from .plots import have_matplotlib, sweep_plots
from .statistics import (
    ALL_OUTCOMES,
    INVALID,
    by_speed,
    holm_adjust,
    mcnemar_exact,
    paired_comparison,
    summarize,
    wilson_interval,
)
from .videos import failure_videos

__all__ = [
    "ALL_OUTCOMES",
    "INVALID",
    "by_speed",
    "holm_adjust",
    "mcnemar_exact",
    "paired_comparison",
    "summarize",
    "wilson_interval",
    "write_report",
]

log = logging.getLogger("apf_mj")
#: The report as a page, beside ``report.md``.
HTML_NAME = "report.html"


def _write_set_report(out: Path, parts: list[dict], *, plots: bool) -> dict:
    """The report of a sweep set's folder: each part's, then one table of them all."""
    combined: dict = {}
    rows: list[tuple[str, str, dict | None]] = []
    tables: list[Table] = []
    reports: list[tuple[str, str]] = []
    for part in parts:
        folder = part_folder(out, part["name"])
        if not os.path.lexists(folder / CSV_NAME):
            rows.append((part["name"], "", None))
            continue
        summary, table = _report_folder(folder, plots=plots)
        for label, s in summary.items():
            combined[f"{part['name']}: {label}"] = s
            rows.append((part["name"], label, s))
        tables.append(table)
        reports.append((part["name"], part["name"]))
    speeds = by_speed(Table.concat(tables))
    doc = {"parts": combined, **({"by_speed": speeds} if speeds else {})}
    report = set_markdown(out.name, rows, speeds, reports)
    _write_outputs(
        out, {"summary.json": _json(doc), "report.md": report, HTML_NAME: markdown_html(report)}
    )
    return combined


def _json(doc) -> str:
    """``doc`` as strict JSON: a non-finite number (NaN, inf) is written as null."""

    def clean(x):
        if isinstance(x, float):
            return x if math.isfinite(x) else None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x

    return json.dumps(clean(doc), indent=2, default=str, allow_nan=False)


def _write_outputs(out: Path, files: dict[str, str]) -> None:
    """Write the report's files in ``out``, each atomically and never through a link."""
    for name, text in files.items():
        try:
            write_atomic(out / name, text)
        except OSError as exc:
            raise ApfMjError(f"cannot write the report in {out}: {exc.strerror or exc}") from None


def _read(out: Path) -> tuple[Table, SweptValues, Index, dict]:
    """The folder's rows as a table, the swept parameters' values, the index and
    ``sweep.json``, in one pass over ``episodes.csv``."""
    table = Table()
    swept = SweptValues(read_meta(out) if out.is_dir() else None)

    def collector(header: list[str]):
        rows, values = table.collector(header), swept.collector(header)

        def collect(cells: list[str]) -> None:
            rows(cells)
            values(cells)

        return collect

    ix, meta = read_folder(out, outcomes=ALL_OUTCOMES, collector=collector)
    table.keep(ix.kept)
    swept.keep(ix.kept)
    return table, swept, ix, meta


def _figures(summary: dict, table: Table, swept: SweptValues, out: Path, meta: dict, plots: bool):
    """Draw the figures: (their file names, why there are none)."""
    if not plots:
        return [], "the report was written without plots (`apf-mj report --no-plots`)"
    if not have_matplotlib():
        return [], "matplotlib is not installed (`pip install 'apf-mj[plot]'`)"
    try:
        name = str(meta.get("name") or "")
        paths = sweep_plots(summary, table, out, name, swept.values(), swept.take)
    except OSError as exc:
        raise ApfMjError(f"cannot write the report in {out}: {exc.strerror or exc}") from None
    return [p.name for p in paths], ""


def _report_folder(out: Path, *, plots: bool) -> tuple[dict, Table]:
    """Report one sweep's results folder: (its summary, its rows as a table)."""
    csv_path = out / CSV_NAME
    table, swept, ix, meta = _read(out)
    problems = ix.problems(csv_path)
    for line in problems:
        log.warning(line)
    if not len(table):
        raise ApfMjError(f"{csv_path}: no episodes to report (run apf-mj sweep first)")
    summary = summarize(table)
    paired = paired_comparison(table)
    speeds = by_speed(table)
    doc = {"meta": meta, "variants": summary, "paired": paired, "data_problems": problems}
    if speeds:
        doc["by_speed"] = speeds
    figures, no_figures = _figures(summary, table, swept, out, meta, plots)
    videos, more = failure_videos(out, table)
    media = Media(figures, no_figures, videos, more)
    report = report_markdown(summary, meta, problems, paired, speeds, media)
    _write_outputs(
        out,
        {"summary.json": _json(doc), "report.md": report, HTML_NAME: markdown_html(report)},
    )
    return summary, table


def write_report(out_dir, *, plots: bool = True) -> dict:
    """Read ``OUT/episodes.csv`` (checked against ``OUT/sweep.json``: a row of another sweep
    is a bad line, named in the report); write the figures (with matplotlib, unless
    ``plots`` is false), ``report.md`` (the tables, the figures and the failure videos of
    ``OUT/videos/`` linked), ``report.html`` (the same as a page: the figures shown, the
    videos playing) and ``summary.json``; return the summary. Memory stays bounded whatever
    the number of rows (a column store, :class:`~apf_mj.sweep.table.Table`). A sweep set's
    folder (:mod:`apf_mj.sweep.sets`) reports each part in its own folder and writes one table
    of them all in ``OUT/report.md`` and ``OUT/report.html``, linking the parts' reports; its
    summary's labels are ``PART: VARIANT``. No file is written through
    a symbolic link (:mod:`apf_mj.outputs`)."""
    out = resolve_folder(out_dir, "results folder")
    parts = set_parts(out) if out.is_dir() else None
    if parts is not None:
        return _write_set_report(out, parts, plots=plots)
    return _report_folder(out, plots=plots)[0]
