"""A sweep's results folder: ``episodes.csv``, ``sweep.json`` and the lock that guards them.

What a user who validates collision-free statistics needs is that the rows of ``episodes.csv``
are exactly the episodes of the sweep they ran, whatever happened to the machine. This module
holds the rules that make it so, in one place:

- **One record per line.** Header and rows end in ``\\n`` (never ``\\r\\n``) and no cell holds a
  line break or another control character (:func:`clean_cell`), so a line is a record and the
  file is read in bytes: what follows the last ``\\n`` is a torn write and is cut off exactly.
- **Whole tasks.** Task (problem ``episode``, ``variant``) writes all its rows (one per start
  configuration) in one ``write``; each row carries ``task_rows``, the number of rows of its
  task, so a task cut short is seen as incomplete and run again.
- **Checked lines.** :func:`index` parses every line on its own and rejects what is not a row of
  this sweep (garbage, binary, a short row, a wrong key or label, a cell that is no value of its
  column's type, a duplicate), naming the line. A resume moves rejected lines to
  ``rejected.txt`` and rewrites ``episodes.csv`` atomically (a new file, ``fsync``,
  ``os.replace``) before it appends anything.
- **Rows of this sweep only.** Every row carries its sweep's name, fingerprint and the apf-mj
  version (:data:`~.rows.PROVENANCE_COLUMNS`); ``sweep.json`` records them (``provenance``). A
  row whose cells differ (copied in from another sweep's folder) is a bad line for ``report``,
  ``export`` and a resume alike; a folder whose header lacks those columns (an older apf-mj) is
  refused with one line.
- **Bounded memory.** Reading never holds the rows: :class:`Index` keeps a few int64 per row
  (where its line is, its key), so a resume, ``export`` and ``report`` of a million-row folder
  stay within a few hundred MB.
- **No link followed.** Every file of the folder is opened with ``O_NOFOLLOW`` and replaced by
  rename (:mod:`apf_mj.outputs`): a symbolic link planted in the folder is refused, never
  written through.
- **The same sweep.** ``sweep.json`` records the sweep's *definition* (every input that defines
  its rows: the sweep file's content but for ``episodes``, the base scenario's content, the
  variants, the columns, the package version) and its SHA-256 fingerprint. A resume with another
  definition is refused (exit 2), naming what differs, before anything is touched.
- **One writer.** ``OUT/.lock`` is held (``fcntl.flock``) while a sweep writes; a second sweep on
  the same folder is refused.
- **Disk full.** A failed append (``ENOSPC``, ``EFBIG``) is cut back to the last whole task and
  reported; nothing written before is lost, and the same command resumes.
"""

from __future__ import annotations

import csv
import errno
import json
import math
import os
import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..episode import OUTCOMES
from ..errors import ApfMjError, ApfMjTypeError
from ..outputs import check_output, open_append, open_read, resolve_folder, write_atomic
from .file import fingerprint

__all__ = [
    "ALL_OUTCOMES",
    "FORMAT",
    "KEY_COLUMNS",
    "Index",
    "ResultsFolder",
    "Scan",
    "TaskSet",
    "clean_cell",
    "fingerprint",
    "format_rows",
    "index",
    "provenance",
    "read_folder",
    "read_meta",
    "read_rows",
    "scan",
]

FORMAT = 2  # the layout of a results folder; 1 was apf-mj 0.1's (no task_rows, no fingerprint)
KEY_COLUMNS = ("episode", "variant", "variant_label", "start_index", "task_rows")
CSV_NAME = "episodes.csv"
META_NAME = "sweep.json"
LOCK_NAME = ".lock"
REJECTED_NAME = "rejected.txt"
#: The values of a row's ``outcome``: an episode's (:data:`apf_mj.episode.OUTCOMES`), or
#: ``error`` (the episode raised, or its worker died).
ALL_OUTCOMES = (*OUTCOMES, "error")
_FSYNC_PERIOD = 2.0  # [s] between fsyncs of the appended rows (a kill loses none either way)


# ---------------------------------------------------------------------------------------------
# Cells and lines
def clean_cell(v: Any) -> str:
    """A value as a CSV cell: no line breaks or control characters, floats exact (``repr``),
    non-finite floats and None empty, booleans ``true``/``false``."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    s = str(v)
    if any(ord(c) < 32 or ord(c) == 127 for c in s):
        s = " ".join("".join(c if ord(c) >= 32 and ord(c) != 127 else " " for c in s).split())
    return s


def _line(cells: list[str]) -> str:
    import io

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


def format_rows(rows: list[dict], columns: list[str]) -> bytes:
    """Rows as CSV lines (UTF-8, ``\\n``), columns in order, missing keys empty."""
    return "".join(_line([clean_cell(r.get(k)) for k in columns]) for r in rows).encode()


# ---------------------------------------------------------------------------------------------
# Reading
#: Bad lines whose reasons are kept word for word; past them a reason is its kind alone, so a
#: scan's memory stays bounded when a whole file of another sweep's rows is bad.
_MAX_REASONS = 1000
_BOM = b"\xef\xbb\xbf"
_EMPTY = np.zeros(0, np.int64)


@dataclass
class Index:
    """Where the valid rows of an ``episodes.csv`` are, without holding them (:func:`index`):
    a few dozen bytes per row, whatever the file's size.

    Attributes:
        path: the file read.
        header: the column names of line 1 (None for an empty file or a bad header).
        header_ok: whether line 1 is written as this module writes a header (no BOM, no
            ``\\r``); a repair rewrites it otherwise.
        line, offset, length: per valid row (file order, duplicates removed), its line number,
            the byte offset of its line and the line's length (its line break included).
        crlf: per valid row, whether its line ends in ``\\r\\n`` (read as ``\\n``).
        episode, variant, start, task_rows: the valid rows' keys (int64 arrays).
        bad: (line number, why, offset, length) of every rejected line, in line order.
        torn: (offset, length) of the bytes after the last line break (length 0: none).
        errors: (row, reason) of every valid ``error`` row (row: an index into the arrays).
        kept: per line that passed the line checks, in order, whether it is a valid row (not a
            second row for a key); aligns what ``collect`` saw with the arrays.
    """

    path: Path
    header: list[str] | None = None
    header_ok: bool = True
    line: np.ndarray = field(default_factory=lambda: _EMPTY)
    offset: np.ndarray = field(default_factory=lambda: _EMPTY)
    length: np.ndarray = field(default_factory=lambda: _EMPTY)
    crlf: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    episode: np.ndarray = field(default_factory=lambda: _EMPTY)
    variant: np.ndarray = field(default_factory=lambda: _EMPTY)
    start: np.ndarray = field(default_factory=lambda: _EMPTY)
    task_rows: np.ndarray = field(default_factory=lambda: _EMPTY)
    bad: list[tuple[int, str, int, int]] = field(default_factory=list)
    torn: tuple[int, int] = (0, 0)
    errors: list[tuple[int, str]] = field(default_factory=list)
    kept: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    def __len__(self) -> int:
        return len(self.line)

    def complete_mask(self) -> np.ndarray:
        """Per valid row, whether every row of its task (episode, variant) is there: its rows
        all say the same ``task_rows`` k and there are k of them (their start indices are
        distinct and < k, so they are 0..k-1)."""
        n = len(self)
        if n == 0:
            return np.zeros(0, bool)
        order = np.lexsort((self.variant, self.episode))
        e, v, k = self.episode[order], self.variant[order], self.task_rows[order]
        new = np.ones(n, bool)
        new[1:] = (e[1:] != e[:-1]) | (v[1:] != v[:-1])
        group = np.cumsum(new) - 1
        count = np.bincount(group)
        kmin = np.full(len(count), _KEY_MAX, np.int64)
        kmax = np.zeros(len(count), np.int64)
        np.minimum.at(kmin, group, k)
        np.maximum.at(kmax, group, k)
        ok = (kmin == kmax) & (kmax == count)
        out = np.empty(n, bool)
        out[order] = ok[group]
        return out

    def tasks(self) -> dict[tuple[int, int], bool]:
        """{(episode, variant): every row there} for each task with rows."""
        ok = self.complete_mask()
        return {(int(e), int(v)): bool(c) for e, v, c in zip(self.episode, self.variant, ok)}

    def lines(self, fh, rows: np.ndarray | None = None, chunk: int = 1 << 20):
        """The lines of the valid rows ``rows`` (indices into the arrays; all, in file order,
        by default) read from ``fh``, the open file :attr:`path`, each ending in ``\\n``; as
        byte strings of about ``chunk`` bytes."""
        idx = np.arange(len(self)) if rows is None else rows
        out: list[bytes] = []
        size = 0
        for i in idx:
            fh.seek(int(self.offset[i]))
            b = fh.read(int(self.length[i]))
            if self.crlf[i]:
                b = b[:-2] + b"\n"
            out.append(b)
            size += len(b)
            if size >= chunk:
                yield b"".join(out)
                out, size = [], 0
        if out:
            yield b"".join(out)

    def bad_lines(self, fh):
        """(line number, why, the line's bytes) of every bad line, read from ``fh``."""
        for n, why, off, length in self.bad:
            fh.seek(off)
            yield n, why, fh.read(length).removesuffix(b"\n").removesuffix(b"\r")

    def torn_bytes(self, fh) -> bytes:
        fh.seek(self.torn[0])
        return fh.read(self.torn[1])

    def problems(self, shown: str | Path | None = None) -> list[str]:
        """One line per problem found, for a warning (empty when the file is clean)."""
        path = self.path if shown is None else shown
        out = []
        if self.bad:
            with open_read(self.path) as fh:
                for n, why, off, _length in self.bad[:20]:
                    fh.seek(off)
                    raw = fh.read(min(_length, 60)).rstrip(b"\r\n")
                    out.append(f"{path}:{n}: {why}: {raw.decode(errors='replace')!r}")
        if len(self.bad) > 20:
            out.append(f"{path}: ... and {len(self.bad) - 20} more bad lines")
        if self.torn[1]:
            out.append(f"{path}: {self.torn[1]} bytes of a torn last line (a write cut short)")
        ok = self.complete_mask()
        if not ok.all():
            tasks = sorted({(int(e), int(v)) for e, v in zip(self.episode[~ok], self.variant[~ok])})
            out.append(
                f"{path}: {len(tasks)} task(s) with missing rows (episode, variant): "
                f"{tasks[:10]}{' ...' if len(tasks) > 10 else ''}"
            )
        return out


_KEY_MAX = 2**31 - 1  # keys are held as int32 (a row's episode, variant, start, task_rows)


def _int(text: str, low: int = 0) -> int | None:
    if not (text.isascii() and text.isdigit()) or len(text) > 10:
        return None
    v = int(text)
    return v if low <= v <= _KEY_MAX else None


def _cell_fault(cell: str, kind: str) -> str | None:
    """Why ``cell`` is no value of its column's type (None: it is one, or empty)."""
    if cell == "":
        return None
    if kind == "float":
        try:
            return None if math.isfinite(float(cell)) else "a finite number"
        except ValueError:
            return "a number"
    if kind == "int":
        body = cell[1:] if cell[:1] == "-" else cell
        ok = body.isascii() and body.isdigit() and len(body) <= 18
        return None if ok else "a whole number"
    return None if cell in ("true", "false") else "true or false"


class _Checker:
    """The checks of one line of :func:`index`."""

    def __init__(self, header, labels, outcomes, expect):
        from .rows import column_type

        self.width = len(header)
        self.idx = {k: header.index(k) for k in (*KEY_COLUMNS, "outcome") if k in header}
        self.labels = labels
        self.outcomes = outcomes
        self.expect = [(header.index(k), k, v) for k, v in (expect or {}).items() if k in header]
        self.typed = [
            (i, c, t)
            for i, c in enumerate(header)
            if c not in KEY_COLUMNS and (t := column_type(c)) in ("int", "float", "bool")
        ]

    # complexity 14: one check per way a line can be bad, in the order the reasons name them
    def __call__(self, cells: list[str]):
        """(why, (episode, variant, start_index, task_rows)); why is None for a valid row."""
        if len(cells) != self.width:
            return f"{len(cells)} fields, the header has {self.width}", None
        idx = self.idx
        if "episode" not in idx or "variant" not in idx or "start_index" not in idx:
            return "the header lacks the key columns", None
        e, v, s = (_int(cells[idx[k]]) for k in ("episode", "variant", "start_index"))
        if e is None or v is None or s is None:
            return "episode, variant and start_index must be whole numbers in [0, 2**31)", None
        k = _int(cells[idx["task_rows"]], 1) if "task_rows" in idx else 1
        if k is None or s >= k:
            return "task_rows must be a whole number > start_index", None
        labels = self.labels
        if labels is not None:
            if v >= len(labels):
                return f"variant {v} does not exist (the sweep has {len(labels)})", None
            if "variant_label" in idx and cells[idx["variant_label"]] != labels[v]:
                return f"variant_label is not variant {v}'s ({labels[v]!r})", None
        if self.outcomes is not None and "outcome" in idx:
            if cells[idx["outcome"]] not in self.outcomes:
                return f"unknown outcome {cells[idx['outcome']][:40]!r}", None
        for i, col, want in self.expect:
            if cells[i] != want:
                got = cells[i][:40]
                return f"a row of another sweep ({col} {got!r}, the folder's is {want!r})", None
        for i, col, kind in self.typed:
            fault = _cell_fault(cells[i], kind)
            if fault is not None:
                return f"{col} must be {fault}, it is {cells[i][:40]!r}", None
        return None, (e, v, s, k)


def _header(raw: bytes) -> tuple[list[str] | None, str]:
    """The column names of a header line, or (None, why)."""
    try:
        names = next(csv.reader([raw.decode()], strict=True))
    except (UnicodeDecodeError, csv.Error, StopIteration):
        return None, "the header is not a CSV line"
    if len(set(names)) < len(names):
        dup = sorted({c for c in names if names.count(c) > 1})
        return None, f"the header repeats the column(s) {dup[:5]}"
    return names, ""


_FIELDS = ("line", "offset", "length", "e", "v", "s", "k")


# complexity 19 (mccabe 21): one pass over the file, the torn tail and the line checks inline
def index(
    path: str | Path,
    columns: list[str] | None = None,
    labels: list[str] | None = None,
    outcomes: tuple[str, ...] | None = None,
    expect: dict[str, str] | None = None,
    collect=None,
) -> Index:
    """Read ``path`` line by line, in bytes, check every line and note where the valid rows
    are (:class:`Index`).

    ``columns``: the expected header (None: take the file's; another header: no row is read);
    ``labels``: the variants' labels (a row's ``variant`` must index them and its
    ``variant_label`` match); ``outcomes``: the allowed ``outcome`` values; ``expect``:
    {column: value} that every row must hold (the folder's provenance, so that a row of
    another sweep is a bad line); ``collect(cells)``: called with the cells of every line that
    passes the line checks, in order (:attr:`Index.kept` says which of them stay once later
    duplicates are known).

    A line is rejected when it is not UTF-8 text, not one CSV record, has another number of
    fields than the header, bad keys, an unknown outcome, another sweep's provenance, a typed
    cell that is no value of its type (:func:`~.rows.column_type`), or repeats the key of an
    earlier row. A ``\\r\\n`` line end is read as ``\\n`` and a UTF-8 BOM before the header
    as nothing; a header that repeats a column is bad (no row is read). The file must be a
    regular file, not a link (:func:`~apf_mj.outputs.open_read`).
    """
    out = Index(path=Path(path))
    try:
        fh = open_read(path)
    except FileNotFoundError:
        return out
    except OSError as exc:
        raise ApfMjError(f"cannot read {path}: {exc.strerror or exc}") from None
    cols = {k: array("q" if k == "offset" else "i") for k in _FIELDS}  # 32 bytes a row
    crlf = bytearray()
    errors: list[tuple[int, str]] = []
    with fh:
        first = fh.readline()
        if not first.endswith(b"\n"):
            out.torn = (0, len(first))
            return out
        head = first[:-1]
        out.header_ok = not (head.endswith(b"\r") or head.startswith(_BOM))
        head = head.removesuffix(b"\r").removeprefix(_BOM)  # apf-mj 0.1 wrote \r\n
        header, why = _header(head)
        out.header = header
        if header is None:
            out.bad.append((1, why, 0, len(first)))
            return out
        if columns is not None and header != columns:
            return out  # the caller compares headers; rows of another layout are not read
        check = _Checker(header, labels, outcomes, expect)
        at_outcome = check.idx.get("outcome")
        at_reason = header.index("reason") if "reason" in header else None
        offset, n = len(first), 1
        add = [cols[k].append for k in _FIELDS]
        for raw in fh:
            n += 1
            if not raw.endswith(b"\n"):
                out.torn = (offset, len(raw))
                break
            body = raw[:-1]
            cr = body.endswith(b"\r")
            try:
                cells = next(csv.reader([(body[:-1] if cr else body).decode()], strict=True), [])
                why, key = check(cells)
            except UnicodeDecodeError:
                why, key = "not UTF-8 text", None
            except csv.Error as exc:
                why, key = f"not a CSV record ({exc})", None
            if why is not None:
                if len(out.bad) >= _MAX_REASONS:
                    why = why.split(" (")[0].split(", it is")[0]
                out.bad.append((n, why, offset, len(raw)))
            else:
                for f, x in zip(add, (n, offset, len(raw), *key)):
                    f(x)
                crlf.append(cr)
                if at_outcome is not None and cells[at_outcome] == "error":
                    reason = cells[at_reason] if at_reason is not None else ""
                    errors.append((len(crlf) - 1, reason[:200]))
                if collect is not None:
                    collect(cells)
            offset += len(raw)
    a = {
        k: np.frombuffer(cols[k], np.int64 if k == "offset" else np.int32)
        if len(cols[k])
        else _EMPTY
        for k in _FIELDS
    }
    keep = np.ones(len(a["line"]), bool)
    if len(keep) > 1:  # a second row for a key is bad: the first one in the file stays
        order = np.lexsort((a["line"], a["s"], a["v"], a["e"]))
        e, v, s = a["e"][order], a["v"][order], a["s"][order]
        keep[order[1:]] = ~((e[1:] == e[:-1]) & (v[1:] == v[:-1]) & (s[1:] == s[:-1]))
    if not keep.all():
        for i in np.flatnonzero(~keep):
            key = (int(a["e"][i]), int(a["v"][i]), int(a["s"][i]))
            why = f"a second row for (episode, variant, start_index) = {key}"
            out.bad.append((int(a["line"][i]), why, int(a["offset"][i]), int(a["length"][i])))
        out.bad.sort(key=lambda b: b[0])
    position = np.cumsum(keep) - 1  # a line's index among the kept rows
    out.errors = [(int(position[i]), r) for i, r in errors if keep[i]]
    if not keep.all():  # (no copy of the arrays where every row stays)
        a = {k: x[keep] for k, x in a.items()}
    out.line, out.offset, out.length = a["line"], a["offset"], a["length"]
    out.episode, out.variant, out.start, out.task_rows = a["e"], a["v"], a["s"], a["k"]
    flags = np.frombuffer(bytes(crlf), bool) if len(crlf) else np.zeros(0, bool)
    out.crlf = flags if keep.all() else flags[keep]
    out.kept = keep
    return out


@dataclass
class Scan:
    """The rows of a (small) ``episodes.csv`` in memory, as :func:`scan` read them.

    Attributes:
        header: the column names of line 1 (None for an empty file).
        rows: the valid rows in file order, at most one per (episode, variant, start_index).
        row_lines: the line of each row (``\\n``-ended).
        bad: (line number, why, the line's bytes) of every rejected line.
        torn: the bytes after the last line break (a write cut short), b"" when none.
        tasks: for every (episode, variant) with rows, whether all of its rows are there.
    """

    header: list[str] | None = None
    rows: list[dict] = field(default_factory=list)
    row_lines: list[bytes] = field(default_factory=list)
    bad: list[tuple[int, str, bytes]] = field(default_factory=list)
    torn: bytes = b""
    tasks: dict[tuple[int, int], bool] = field(default_factory=dict)
    index: Index | None = None

    def complete(self) -> set[tuple[int, int]]:
        """The (episode, variant) tasks with every row present."""
        return {t for t, ok in self.tasks.items() if ok}

    def problems(self, path: str | Path) -> list[str]:
        """One line per problem found, for a warning (empty when the file is clean)."""
        return [] if self.index is None else self.index.problems(path)


def scan(
    path: str | Path,
    columns: list[str] | None = None,
    labels: list[str] | None = None,
    outcomes: tuple[str, ...] | None = None,
    expect: dict[str, str] | None = None,
) -> Scan:
    """:func:`index`, with the valid rows read into memory (dicts of strings): for small
    files and tests; the report, the export and a resume read through :func:`index`."""
    cells: list[list[str]] = []
    ix = index(path, columns, labels, outcomes, expect, collect=cells.append)
    out = Scan(header=ix.header, index=ix, tasks=ix.tasks())
    header = ix.header or []
    out.rows = [dict(zip(header, c)) for c, k in zip(cells, ix.kept) if k]
    if ix.bad or ix.torn[1] or len(ix):
        with open_read(path) as fh:
            out.row_lines = list(ix.lines(fh, chunk=0))
            out.bad = list(ix.bad_lines(fh))
            out.torn = ix.torn_bytes(fh) if ix.torn[1] else b""
    return out


def provenance(meta: dict) -> dict[str, str] | None:
    """The provenance cells (:data:`~.rows.PROVENANCE_COLUMNS`) that every row of the folder
    whose ``sweep.json`` is ``meta`` holds: recorded there, or for a folder written before
    they were recorded, derived from its definition (None where neither can be had)."""
    recorded = meta.get("provenance")
    if isinstance(recorded, dict) and all(isinstance(v, str) for v in recorded.values()):
        return dict(recorded)
    d = meta.get("definition")
    if not isinstance(d, dict) or not isinstance(meta.get("name"), str):
        return None
    from .rows import FINGERPRINT_DIGITS

    sweep_definition = {k: v for k, v in d.items() if k not in ("format", "columns")}
    return {
        "sweep_name": meta["name"],
        "sweep_fingerprint": fingerprint(sweep_definition)[:FINGERPRINT_DIGITS],
        "apf_mj_version": str(d.get("apf_mj", "")),
    }


def read_meta(folder: str | Path) -> dict | None:
    """The results folder's ``sweep.json`` (None without one).

    Raises:
        ApfMjError: it is not a JSON object, is a link or not a regular file.
    """
    path = Path(folder) / META_NAME
    try:
        with open_read(path) as fh:
            data = fh.read(_MAX_META + 1)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise ApfMjError(f"cannot read {path}: {exc.strerror or exc}") from None
    if len(data) > _MAX_META:
        raise ApfMjError(f"{path}: larger than {_MAX_META >> 20} MiB; not a sweep.json")
    try:
        meta = json.loads(data)
    except (ValueError, RecursionError) as exc:
        raise ApfMjError(f"{path}: not readable JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ApfMjError(f"{path}: expected a JSON object")
    return meta


_MAX_META = 64 << 20  # [bytes] a sweep.json is a few kB; anything this large is not one


def read_folder(
    folder: str | Path, *, outcomes: tuple[str, ...] | None = None, collector=None
) -> tuple[Index, dict]:
    """Index the rows of a results folder against its ``sweep.json`` (the variants' labels
    and the provenance every row must have): (the index, sweep.json's content).
    ``collector(header)``: returns the ``collect`` of :func:`index` for that header.

    Raises:
        ApfMjError: not a folder; no ``episodes.csv``; no ``sweep.json`` beside rows; a header
            without the provenance columns (a folder of an older apf-mj).
    """
    from .rows import PROVENANCE_COLUMNS

    f = resolve_folder(folder, "results folder")
    csv_path = f / CSV_NAME
    if not f.is_dir():
        raise ApfMjError(f"{f}: expected a sweep's results folder (no such folder)")
    meta = read_meta(f)
    head = index(csv_path, columns=[])  # the header alone
    if head.header is None and not head.bad and not head.torn[1]:
        if not os.path.lexists(csv_path):
            raise ApfMjError(f"{csv_path}: no such file (run apf-mj sweep --out {f} first)")
        raise ApfMjError(f"{csv_path}: no header line (an empty or damaged file)")
    if head.header is None:
        why = head.bad[0][1] if head.bad else "no whole header line"
        raise ApfMjError(f"{csv_path}: {why}")
    if not {"episode", "variant", "start_index", "outcome"} <= set(head.header):
        raise ApfMjError(f"{csv_path}: not a sweep's episodes.csv (no episode/variant columns)")
    if meta is None:
        raise ApfMjError(
            f"{csv_path}: no {META_NAME} beside it, so its rows cannot be checked to be one "
            "sweep's; report a folder that apf-mj sweep wrote"
        )
    missing = [c for c in PROVENANCE_COLUMNS if c not in head.header]
    if missing:
        raise ApfMjError(
            f"{csv_path}: no {', '.join(missing)} column(s): written by an older apf-mj, its "
            "rows cannot be checked to be one sweep's; run the sweep again into a new folder"
        )
    labels = meta.get("variants") if isinstance(meta.get("variants"), list) else None
    expect = provenance(meta)
    if expect is None:
        raise ApfMjError(f"{f / META_NAME}: no sweep definition and name to check rows against")
    collect = None if collector is None else collector(head.header)
    ix = index(csv_path, labels=labels, outcomes=outcomes, expect=expect, collect=collect)
    return ix, meta


def read_rows(path: str | Path) -> list[dict]:
    """The valid rows of an ``episodes.csv``, or of a results folder's (checked against its
    ``sweep.json``), as dicts of strings (see :func:`index`); bad lines and a torn last line
    are left out. For small folders: the rows are held in memory."""
    p = Path(path)
    if isinstance(path, (str, os.PathLike)) and p.is_dir():
        cells: list[list[str]] = []
        ix, _ = read_folder(p, collector=lambda header: cells.append)
        return [dict(zip(ix.header or [], c)) for c, k in zip(cells, ix.kept) if k]
    if not isinstance(path, (str, os.PathLike)):
        raise ApfMjTypeError(f"read_rows: expected a path, got {type(path).__name__}")
    if not os.path.lexists(p):
        raise ApfMjError(f"read_rows: {p}: no such file or folder")
    return scan(p).rows


# ---------------------------------------------------------------------------------------------
# Writing
def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ, with the two values where they are short."""
    out = []
    for k in sorted(set(old) | set(new), key=str):
        a, b = old.get(k, "<absent>"), new.get(k, "<absent>")
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{k}.")
            continue
        ja, jb = (json.dumps(x, default=str) for x in (a, b))
        short = len(ja) <= 40 and len(jb) <= 40
        out.append(f"{prefix}{k} ({ja} in the folder, {jb} now)" if short else f"{prefix}{k}")
    return out


class TaskSet:
    """The (episode, variant) tasks already done, as one sorted int64 array (8 bytes a task:
    a million tasks take 8 MB): ``(e, v) in done``, ``len(done)``, iteration."""

    _V = 1 << 24  # variant < MAX_VARIANTS (1000) << this

    def __init__(self, episodes=(), variants=()):
        codes = np.asarray(episodes, np.int64) * self._V + np.asarray(variants, np.int64)
        self._codes = np.unique(codes)

    def __contains__(self, task) -> bool:
        c = int(task[0]) * self._V + int(task[1])
        i = int(np.searchsorted(self._codes, c))
        return i < len(self._codes) and int(self._codes[i]) == c

    def __len__(self) -> int:
        return len(self._codes)

    def __iter__(self):
        return ((int(c) // self._V, int(c) % self._V) for c in self._codes)

    def __eq__(self, other) -> bool:
        return set(self) == set(other)

    def count_below(self, n: int) -> int:
        """The tasks of problems 0..n-1."""
        return int(np.searchsorted(self._codes, n * self._V))


class ResultsFolder:
    """The results folder of one sweep, opened for writing under its lock.

    Use as a context manager: ``with ResultsFolder(out, columns, definition, labels, outcomes,
    provenance=cells) as rf: ...``. Opening checks the folder (same definition, same header,
    every row this sweep's), repairs what a kill or a bad write left (see the module
    docstring) and holds the lock until closed. ``provenance``: the cells
    (:data:`~.rows.PROVENANCE_COLUMNS`) every row of this sweep holds, recorded in
    ``sweep.json``; a row with others is a bad line.
    """

    def __init__(
        self,
        folder: str | Path,
        columns: list[str],
        definition: dict,
        labels: list[str],
        outcomes: tuple[str, ...],
        *,
        retry: frozenset[str] | set[str] = frozenset(),
        provenance: dict[str, str] | None = None,
    ):
        self.folder = Path(folder)
        self.csv_path = self.folder / CSV_NAME
        self.meta_path = self.folder / META_NAME
        self.columns = list(columns)
        self.definition = definition
        self.fingerprint = fingerprint(definition)
        self.labels = list(labels)
        self.outcomes = outcomes
        self.provenance = dict(provenance or {})
        self.retry = retry  # reasons (prefixes) of error rows that a resume runs again
        self.done: TaskSet = TaskSet()
        self.notes: list[str] = []
        self._lock_fd: int | None = None
        self._fd: int | None = None
        self._size = 0
        self._synced = time.monotonic()

    # -- opening -------------------------------------------------------------------------------
    def __enter__(self) -> ResultsFolder:
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # complexity 14 (mccabe; ruff 12): one refusal per unsafe or mismatched file, in check order
    def _open(self) -> None:
        f = resolve_folder(self.folder)
        try:
            f.mkdir(parents=True, exist_ok=True)
            self._lock()
        except OSError as exc:
            raise ApfMjError(f"--out {f}: cannot write there ({exc.strerror or exc})") from None
        for name in (CSV_NAME, META_NAME, REJECTED_NAME):
            if os.path.islink(f / name):
                check_output(f / name)  # a link is refused, never followed
        old_meta = read_meta(f)
        try:
            has_rows = os.stat(self.csv_path).st_size > 0
        except FileNotFoundError:
            has_rows = False
        if has_rows and old_meta is None:
            raise ApfMjError(
                f"{self.csv_path}: the folder has results but no {META_NAME}, so it cannot be "
                "checked to be this sweep's (written by apf-mj 0.1?); use another --out"
            )
        if old_meta is not None:
            self._check_same_sweep(old_meta)
        if has_rows:
            self._recover()
        meta: dict[str, Any] = {
            "format": FORMAT,
            "fingerprint": self.fingerprint,
            "episodes": max(int((old_meta or {}).get("episodes", 0)), 0),
            "variants": self.labels,
            "definition": self.definition,
        }
        if self.provenance:
            meta["provenance"] = self.provenance
        self._meta = meta
        try:
            if not has_rows:
                write_atomic(self.csv_path, _line(self.columns).encode())
            self._fd = open_append(self.csv_path, create=False)
        except OSError as exc:
            raise ApfMjError(f"cannot write {self.csv_path}: {exc.strerror or exc}") from None
        self._size = os.fstat(self._fd).st_size

    def _lock(self) -> None:
        import fcntl

        fd = open_append(self.folder / LOCK_NAME, read=True)  # never through a link
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.pread(fd, 64, 0)
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                shown = holder.decode(errors="replace").strip()
                raise ApfMjError(
                    f"--out {self.folder}: another sweep is writing to this folder "
                    f"(process {shown or '?'} holds {self.folder / LOCK_NAME}); wait for it "
                    "or use another --out"
                ) from None
            raise
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._lock_fd = fd

    def _check_same_sweep(self, meta: dict) -> None:
        if meta.get("format") != FORMAT or "definition" not in meta:
            raise ApfMjError(
                f"{self.meta_path}: a results folder of another format "
                f"({meta.get('format', 1)}; this apf-mj writes {FORMAT}); use another --out"
            )
        if meta.get("fingerprint") == self.fingerprint:
            return
        old = meta["definition"] if isinstance(meta["definition"], dict) else {}
        diffs = _differences(old, self.definition)
        if len(diffs) > 1:  # the columns follow from the rest
            diffs = [d for d in diffs if not d.startswith("columns")]
        diffs = diffs or ["the fingerprint"]
        more = f", and {len(diffs) - 6} more" if len(diffs) > 6 else ""
        raise ApfMjError(
            f"--out {self.folder}: the folder holds another sweep's results; refusing to mix "
            f"them (nothing was changed). What differs: {', '.join(diffs[:6])}{more}. "
            "Use another --out, or the same sweep and base scenario (only --episodes may change)"
        )

    def _recover(self) -> None:
        from .rows import PROVENANCE_COLUMNS

        ix = index(self.csv_path, self.columns, self.labels, self.outcomes, self.provenance)
        if ix.header is None and not ix.bad:  # not one whole line: a header cut short, no rows
            self._reject(ix, None)
            write_atomic(self.csv_path, _line(self.columns).encode())
            return
        if ix.header != self.columns:
            missing = [c for c in PROVENANCE_COLUMNS if c not in (ix.header or [])]
            old = f" (no {', '.join(missing)} column: an older apf-mj wrote it)" if missing else ""
            raise ApfMjError(
                f"{self.csv_path}: its header does not match this sweep's columns{old}; nothing "
                "was changed; use another --out or delete the file"
            )
        retried = {
            (int(ix.episode[i]), int(ix.variant[i]))
            for i, reason in ix.errors
            if any(reason.startswith(x) for x in self.retry)
        }
        kept = ix.complete_mask()
        if retried:
            codes = ix.episode.astype(np.int64) * TaskSet._V + ix.variant
            kept &= ~np.isin(codes, [e * TaskSet._V + v for e, v in retried])
        self.done = TaskSet(ix.episode[kept], ix.variant[kept])
        self.notes += ix.problems(self.csv_path)
        if retried:
            self.notes.append(f"{self.csv_path}: {len(retried)} error task(s) will run again")
        clean = kept.all() and not ix.bad and not ix.torn[1] and ix.header_ok
        if clean and not ix.crlf.any():
            return  # nothing to repair: the file stays as it is
        self._reject(ix, np.flatnonzero(~kept))
        try:
            with open_read(self.csv_path) as fh:
                body = ix.lines(fh, np.flatnonzero(kept))
                write_atomic(self.csv_path, _line(self.columns).encode(), chunks=body)
        except OSError as exc:
            raise ApfMjError(f"cannot repair {self.csv_path}: {exc.strerror or exc}") from None

    def _reject(self, ix: Index, dropped: np.ndarray | None) -> None:
        """Keep what a repair takes out of episodes.csv, for inspection (streamed)."""
        stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
        try:
            fd = open_append(self.folder / REJECTED_NAME)
        except (OSError, ApfMjError) as exc:
            self.notes.append(f"{self.folder / REJECTED_NAME}: not written ({exc})")
            return  # the record of garbage is a courtesy; the repair goes on
        try:
            with os.fdopen(fd, "ab") as out, open_read(self.csv_path) as fh:
                out.write(f"# {stamp}: lines taken out of {CSV_NAME} by a resume\n".encode())
                for n, why, raw in ix.bad_lines(fh):
                    out.write(f"# line {n}: {why}:\n".encode() + raw + b"\n")
                if ix.torn[1]:
                    out.write(b"# a torn last line:\n" + ix.torn_bytes(fh) + b"\n")
                if dropped is not None and len(dropped):
                    out.write(b"# rows of incomplete or retried tasks (they run again):\n")
                    for chunk in ix.lines(fh, dropped):
                        out.write(chunk)
        except OSError:
            pass

    # -- writing -------------------------------------------------------------------------------
    def write_meta(self, episodes: int, extra: dict | None = None) -> None:
        """Write ``sweep.json`` (atomically): the definition, its fingerprint, the problem
        count the rows cover (the largest ``--episodes`` so far) and ``extra`` fields."""
        self._meta["episodes"] = max(self._meta["episodes"], episodes)
        self._meta.update(extra or {})
        data = json.dumps(self._meta, indent=2, default=str, allow_nan=False).encode()
        try:
            write_atomic(self.meta_path, data)
        except OSError as exc:
            raise ApfMjError(f"cannot write {self.meta_path}: {exc.strerror or exc}") from None

    def append(self, rows: list[dict]) -> None:
        """Append one task's rows in one write; a failed write is cut back and reported."""
        data = format_rows(rows, self.columns)
        view = memoryview(data)
        fd = self._fd
        assert fd is not None, "append() on a closed ResultsFolder"
        try:
            while view:
                n = os.write(fd, view)
                view = view[n:]
        except OSError as exc:
            try:
                os.ftruncate(fd, self._size)
            except OSError:
                pass
            raise ApfMjError(
                f"cannot write {self.csv_path}: {exc.strerror or exc}; the rows written before "
                "are kept, and the same command resumes the sweep"
            ) from None
        self._size += len(data)
        if time.monotonic() - self._synced > _FSYNC_PERIOD:
            self.sync()

    def sync(self) -> None:
        if self._fd is not None:
            try:
                os.fsync(self._fd)
            except OSError:
                pass
            self._synced = time.monotonic()

    def close(self) -> None:
        if self._fd is not None:
            self.sync()
            os.close(self._fd)
            self._fd = None
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing releases the flock
            self._lock_fd = None
