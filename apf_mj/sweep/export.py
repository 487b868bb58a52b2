"""A sweep's rows for analysis: a sorted copy of ``episodes.csv``, and typed data frames.

``episodes.csv`` holds the rows in the order their tasks finished (:mod:`.results`: one append
per task, a torn tail cut off, rows read back by key on resume), so its order depends on the
worker count and on what was resumed. It is never rewritten for the sake of order: a sort in
place would be one more rewrite of the file a running or killed sweep owns. Instead,
:func:`export_sorted` (``apf-mj export DIR``) writes a *new* file, by default
``DIR/episodes_sorted.csv``, with the header and the valid rows of the complete tasks in
(episode, variant, start_index) order, each row's line byte for byte as in ``episodes.csv``;
it only reads the source (no lock: it reads whole lines, as a resume does, so it may run beside
a sweep and takes the tasks finished so far), and writes atomically.

:func:`read_episodes` loads a results folder (its sorted valid rows, read as above) or a CSV
with the columns' types (:func:`~apf_mj.sweep.rows.column_types`) in pandas or polars: whole
numbers as (nullable) integers, numbers as floats, ``true``/``false`` as booleans, the rest as
strings, and only empty cells as missing values.
"""

from __future__ import annotations

import csv
import io
import itertools
import os
from pathlib import Path

import numpy as np

from ..errors import ApfMjError
from ..outputs import check_output, open_read, resolve_folder, write_atomic
from .results import ALL_OUTCOMES, CSV_NAME, LOCK_NAME, META_NAME, REJECTED_NAME, _line, read_folder
from .rows import column_types

__all__ = ["SORTED_NAME", "export_sorted", "read_episodes", "sorted_rows"]

#: The default name of the sorted export, beside episodes.csv.
SORTED_NAME = "episodes_sorted.csv"


def _write_sorted(folder: Path, write) -> dict:
    """Index ``folder``'s rows (:func:`~.results.read_folder`) and hand ``write`` the header
    and the lines of the valid rows of complete tasks in (episode, variant, start_index)
    order, a chunk at a time (bounded memory); what was read."""
    ix, _ = read_folder(folder, outcomes=ALL_OUTCOMES)
    csv_path = folder / CSV_NAME
    assert ix.header is not None  # read_folder refuses a file without one
    complete = ix.complete_mask()
    rows = np.flatnonzero(complete)
    rows = rows[np.lexsort((ix.start[rows], ix.variant[rows], ix.episode[rows]))]
    with open_read(csv_path) as fh:
        write(itertools.chain([_line(ix.header).encode()], ix.lines(fh, rows)))
    return {
        "rows": len(rows),
        "tasks": len(np.unique(ix.episode[rows].astype(np.int64) * (1 << 24) + ix.variant[rows])),
        "incomplete_rows": int((~complete).sum()),
        "bad_lines": len(ix.bad),
        "torn_bytes": ix.torn[1],
        "problems": ix.problems(csv_path),
    }


def sorted_rows(folder: str | Path) -> tuple[bytes, dict]:
    """The header and the valid rows of the complete tasks of ``folder/episodes.csv`` in
    (episode, variant, start_index) order, as CSV bytes (each row's line as in the file), and
    what was read: {"rows", "tasks", "incomplete_rows", "bad_lines", "torn_bytes",
    "problems"}. Raises ApfMjError where there is no episodes.csv with a header, no
    sweep.json, or a header without the provenance columns (:func:`~.results.read_folder`)."""
    parts: list[bytes] = []
    info = _write_sorted(Path(folder), lambda chunks: parts.extend(chunks))
    return b"".join(parts), info


def export_sorted(folder: str | Path, out: str | Path | None = None) -> dict:
    """Write the rows of the results folder ``folder`` sorted by (episode, variant,
    start_index) to ``out`` (default ``folder/episodes_sorted.csv``), atomically; never
    modifies ``episodes.csv``; memory stays bounded whatever the number of rows.

    Only the valid rows of complete tasks are written (a task cut short by a kill, bad lines
    and a torn tail are left out and counted; a resume would run or repair them). A sweep set's
    folder (:mod:`.sets`) exports each part to ``folder/<part>/episodes_sorted.csv`` (``out``
    must then be None). ``out`` must not be a link, a folder or a special file
    (:func:`~apf_mj.outputs.check_output`). Returns {"csv", "rows", "tasks",
    "incomplete_rows", "bad_lines", "torn_bytes", "problems"}, or for a set {"parts": {name:
    that}}.
    """
    from .sets import part_folder, set_parts

    folder = resolve_folder(folder, "results folder")
    parts = set_parts(folder) if folder.is_dir() else None
    if parts is not None:
        if out is not None:
            raise ApfMjError(
                f"--out {out}: {folder} is a sweep set's folder; each part is exported to "
                f"{folder}/<part>/{SORTED_NAME} (or export one part: apf-mj export "
                f"{folder}/<part> --out FILE.csv)"
            )
        return {
            "parts": {
                p["name"]: export_sorted(part_folder(folder, p["name"]))
                for p in parts
                if os.path.lexists(part_folder(folder, p["name"]) / CSV_NAME)
            }
        }
    if not folder.is_dir():
        raise ApfMjError(f"{folder}: expected a sweep's results folder (no such folder)")
    target = Path(out) if out is not None else folder / SORTED_NAME
    own = {folder / n for n in (CSV_NAME, META_NAME, LOCK_NAME, REJECTED_NAME)}
    if target.is_dir() and not target.is_symlink():
        raise ApfMjError(f"--out {target}: expected a file name, it is a folder")
    if any(target.resolve() == p.resolve() for p in own):
        raise ApfMjError(
            f"--out {target}: that is the results folder's own {target.name}; the export "
            f"never modifies it (default: {folder / SORTED_NAME})"
        )
    check_output(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        info = _write_sorted(folder, lambda chunks: write_atomic(target, chunks=chunks))
    except OSError as exc:
        raise ApfMjError(f"cannot write {target}: {exc.strerror or exc}") from None
    return {"csv": str(target), **info}


def _pandas_dtypes(types: dict[str, str]) -> dict:
    names = {"int": "Int64", "float": "float64", "bool": "boolean", "str": "string"}
    return {c: names[t] for c, t in types.items()}


def _polars_schema(types: dict[str, str]) -> dict:
    import polars as pl

    names = {"int": pl.Int64, "float": pl.Float64, "bool": pl.Boolean, "str": pl.String}
    return {c: names[t] for c, t in types.items()}


def read_episodes(path: str | Path, library: str = "pandas"):
    """A sweep's rows as a data frame with the columns' types (see the module docstring).

    ``path``: a results folder (its valid rows of complete tasks, sorted, as
    :func:`export_sorted` writes them) or a CSV file (``episodes_sorted.csv``, or an
    ``episodes.csv`` known to be clean); ``library``: ``"pandas"`` (dtypes ``Int64``,
    ``float64``, ``boolean``, ``string``) or ``"polars"`` (``Int64``, ``Float64``,
    ``Boolean``, ``String``). Needs that library installed.
    """
    p = Path(path)
    if library not in ("pandas", "polars"):
        raise ApfMjError(f"library: expected 'pandas' or 'polars', got {library!r}")
    if p.is_dir():
        data, _ = sorted_rows(p)
    else:
        try:
            with open_read(p) as fh:
                data = fh.read()
        except OSError as exc:
            raise ApfMjError(f"cannot read {p}: {exc.strerror or exc}") from None
    first = data.split(b"\n", 1)[0].decode(errors="replace")
    header = next(csv.reader([first]), [])
    types = column_types(header)
    if library == "pandas":
        import pandas as pd  # type: ignore[import-untyped]

        return pd.read_csv(
            io.BytesIO(data),
            dtype=_pandas_dtypes(types),
            keep_default_na=False,  # "NA" or "None" in a reason is text; only "" is missing
            na_values=[""],
        )
    import polars as pl

    return pl.read_csv(io.BytesIO(data), schema_overrides=_polars_schema(types))
