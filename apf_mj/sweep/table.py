"""The rows a report reads, as a compact column store: a few arrays, not a dict per row.

A million-row ``episodes.csv`` (a cluster sweep) is about 800 MB of text; a list of dicts of it
would take several GB. :class:`Table` keeps only what the statistics of :mod:`apf_mj.report`
use: per row the variant's group, episode, start index, outcome and feasibility label as small
integers, and the metric columns of :data:`METRICS` (NaN for an empty cell; those of
:data:`EXACT` as float64, counts and timings as float32), about 80 bytes a row.
:meth:`Table.collector` fills one while :func:`~.results.index` checks the lines, so reading a
folder holds the file's text one line at a time.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Iterable, Mapping

import numpy as np

from ..errors import ApfMjValueError

__all__ = ["EXACT", "METRICS", "Table"]

#: The numeric columns the report reads (an absent column reads as empty).
METRICS = (
    "contacts",
    "floor_contacts",
    "self_contacts",
    "escapes",
    "min_clearance",
    "steps",
    "path_length",
    "sim_time",
    "global_queries",
    "planner_step_us_p50",
    "planner_step_us_p98",
    "local_minima",
    "tracking_error_p95",
    "feasible_margin",
)
_KEYS = ("variant", "episode", "start_index")


#: The metrics held as float64 (their percentiles are reported to the last digit); the others
#: are counts (float32 is exact for whole numbers below 2**24) or timings and tracking errors
#: reported to 3-4 digits, held as float32.
EXACT = ("min_clearance", "path_length", "sim_time", "feasible_margin")
_DTYPES = {"i": np.int32, "h": np.int16, "f": np.float32, "d": np.float64}


def _view(a: array) -> np.ndarray:
    """An array's buffer as numpy (no copy)."""
    dtype = _DTYPES[a.typecode]
    return np.frombuffer(a, dtype) if len(a) else np.zeros(0, dtype)


def _float(v) -> float:
    if v is None or v == "":
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _is_speed(name: str) -> bool:
    return name.startswith("obstacle") and name.endswith("_speed")


class _Codes:
    """Strings as small integers, in the order first seen."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self._code: dict[str, int] = {}

    def __call__(self, s: str) -> int:
        c = self._code.get(s)
        if c is None:
            c = self._code[s] = len(self.names)
            self.names.append(s)
        return c


class Table:
    """Rows as columns (see the module docstring).

    Attributes:
        labels: the variants' labels (``variant_label``, else the variant number), in the
            order first seen; ``group`` indexes them.
        numbers: per label, the variant number of its first row.
        group, variant, episode, start: int64 per row.
        outcome, feasible: per row an index into :attr:`outcomes` / :attr:`feasibility`.
        metric: {column: float64 per row (NaN: empty)} for :data:`METRICS`.
        speed: per row the fastest moving obstacle's speed [m/s] (NaN: none).
    """

    def __init__(self) -> None:
        self._labels = _Codes()
        self._outcomes = _Codes()
        self._feasible = _Codes()
        self.numbers: list[int] = []
        # int32 episodes and starts, int16 codes (variants < 1000), float64 for the metrics
        # of EXACT, float32 for the rest: about 80 bytes a row
        self._int = {k: array("i") for k in ("episode", "start")}
        self._small = {k: array("h") for k in ("group", "variant", "outcome", "feasible")}
        self._metric = {k: array("d" if k in EXACT else "f") for k in METRICS}
        self._speed = array("f")
        self._frozen: dict[str, np.ndarray] | None = None

    # -- filling ---------------------------------------------------------------------------
    def add(self, get) -> None:
        """Add one row; ``get(column)`` returns its cell (a string, '' where absent). A table
        is filled first, then read (:meth:`columns` freezes it)."""
        if self._frozen is not None:
            raise RuntimeError("Table.add after the table was read")
        label = get("variant_label") or get("variant")
        g = self._labels(str(label))
        if g == len(self.numbers):
            self.numbers.append(int(get("variant")))
        i, s = self._int, self._small
        s["group"].append(g)
        s["variant"].append(int(get("variant")))
        i["episode"].append(int(get("episode")))
        i["start"].append(int(get("start_index") or 0))
        s["outcome"].append(self._outcomes(str(get("outcome"))))
        s["feasible"].append(self._feasible(str(get("feasible") or "")))
        for k, a in self._metric.items():
            a.append(_float(get(k)))

    def collector(self, header: list[str]):
        """A ``collect(cells)`` for :func:`~.results.index` that adds each line's row."""
        at = {k: header.index(k) for k in header}
        speeds = [i for k, i in at.items() if _is_speed(k)]

        def collect(cells: list[str]) -> None:
            self.add(lambda k: cells[at[k]] if k in at else "")
            vals = [float(cells[i]) for i in speeds if cells[i]]
            self._speed.append(max(vals) if vals else math.nan)

        return collect

    @classmethod
    def from_rows(cls, rows: Iterable[Mapping]) -> Table:
        """A table of rows given as mappings (``episodes.csv`` rows as :func:`~.results.
        read_rows` returns them, or rows built in code).

        Raises:
            ApfMjValueError: a row that is not a mapping, lacks ``variant``, ``episode`` or
                ``outcome``, or has keys that are not whole numbers.
        """
        t = cls()
        for n, r in enumerate(rows):
            if not isinstance(r, Mapping):
                raise ApfMjValueError(
                    f"row {n}: expected a mapping of column to cell, got {r!r:.80}"
                )
            for k in ("variant", "episode", "outcome"):
                if r.get(k) in (None, ""):
                    raise ApfMjValueError(f"row {n}: no {k!r} (a row of episodes.csv has it)")
            try:
                t.add(lambda k, r=r: r.get(k, ""))
            except (TypeError, ValueError, OverflowError) as exc:
                raise ApfMjValueError(f"row {n}: variant, episode and start_index: {exc}") from None
            speeds = [_float(v) for k, v in r.items() if _is_speed(str(k))]
            speeds = [v for v in speeds if not math.isnan(v)]
            t._speed.append(max(speeds) if speeds else math.nan)
        return t

    @classmethod
    def concat(cls, tables: Iterable[Table]) -> Table:
        """One table of several (a sweep set's parts); the same label is one variant."""
        out = cls()
        for t in tables:
            c = t.columns()
            remap = np.array([out._labels(s) for s in t.labels], np.int64)
            for g in range(len(t.labels)):
                if remap[g] == len(out.numbers):
                    out.numbers.append(t.numbers[g])
            out._small["group"].extend(remap[c["group"]].tolist())
            out._small["variant"].extend(c["variant"].tolist())
            for k in ("episode", "start"):
                out._int[k].extend(c[k].tolist())
            for k, codes, names in (
                ("outcome", out._outcomes, t.outcomes),
                ("feasible", out._feasible, t.feasibility),
            ):
                m = np.array([codes(s) for s in names], np.int64)
                out._small[k].extend(m[c[k]].tolist() if len(m) else [])
            for k in METRICS:
                out._metric[k].extend(c[k].tolist())
            out._speed.extend(c["speed"].tolist())
        return out

    def keep(self, mask: np.ndarray) -> Table:
        """The rows where ``mask`` (one bool per row added) is true."""
        c = self.columns()
        self._frozen = {k: v[mask] for k, v in c.items()}
        return self

    # -- reading ---------------------------------------------------------------------------
    @property
    def labels(self) -> list[str]:
        return self._labels.names

    @property
    def outcomes(self) -> list[str]:
        return self._outcomes.names

    @property
    def feasibility(self) -> list[str]:
        return self._feasible.names

    def columns(self) -> dict[str, np.ndarray]:
        """The columns as arrays (views of the filled buffers: no copy)."""
        if self._frozen is None:
            c: dict[str, np.ndarray] = {k: _view(a) for k, a in self._int.items()}
            c.update({k: _view(a) for k, a in self._small.items()})
            c.update({k: _view(a) for k, a in self._metric.items()})
            c["speed"] = _view(self._speed)
            self._frozen = c
        return self._frozen

    def __len__(self) -> int:
        return len(self.columns()["group"])

    def outcome_is(self, *names: str) -> np.ndarray:
        """Per row, whether its outcome is one of ``names``."""
        codes = [i for i, s in enumerate(self.outcomes) if s in names]
        return np.isin(self.columns()["outcome"], codes)

    def feasible_is(self, name: str) -> np.ndarray:
        codes = [i for i, s in enumerate(self.feasibility) if s == name]
        return np.isin(self.columns()["feasible"], codes)

    def order(self) -> list[int]:
        """The groups in variant-number order (the order of the report's tables)."""
        return sorted(range(len(self.labels)), key=lambda g: self.numbers[g])
