"""What a sweep varies, as row columns: the report's "success against each swept parameter".

A sweep file's ranges become columns of its rows (:func:`apf_mj.sweep.problems.problem`
writes the drawn values; ``sweep.json`` keeps the file's document under
``definition.sweep``). :func:`swept_parameters` reads that document back into the columns:

- ``[start]``: ``q_low``/``q_high`` -> ``start_q1..n``; ``position_*`` -> ``start_pose_x/y/z``;
  ``euler_zyx_*`` -> yaw, pitch and roll computed from ``start_pose_qw..qz`` (the rows hold the
  quaternion);
- ``[goal]``: ``position_*`` -> ``goal_x/y/z``; ``euler_zyx_*`` -> yaw, pitch and roll of
  ``goal_qw..qz``; ``[[goal_query]]`` (goals relative to an obstacle) -> ``goal_x/y/z``;
- ``[[obstacles]]`` (``index = J``): ``<param>_low`` -> ``obstacleJ_<param>`` (or its
  ``_x``/``_y``/``_z`` columns), ``between_*``/``offset`` -> ``obstacleJ_center_x/y/z``,
  ``path_shift_*`` -> ``obstacleJ_path_start_x/y/z``, ``speed_*`` -> ``obstacleJ_speed``,
  ``delay_*`` -> ``obstacleJ_delay``.

A MotionBenchMaker ``[variation]`` moves every obstacle of the scene (dozens of columns): its
obstacles are left out. Of these, the report plots the columns whose values differ between the
rows (a range whose low equals its high fixes the value), at most :data:`MAX_PARAMETERS`.
:class:`SweptValues` collects their values while the folder is read (float32, a few bytes a
row and parameter).
"""

from __future__ import annotations

import math
import re
from array import array
from dataclasses import dataclass

import numpy as np

__all__ = ["MAX_PARAMETERS", "Swept", "SweptValues", "euler_zyx_of_quats", "swept_parameters"]

#: At most this many swept parameters get a panel of the report's figure.
MAX_PARAMETERS = 24
#: Rows whose values the figure keeps at most: beyond, every other row of those kept is let go
#: (the stride doubles), so a folder of any size costs at most this many values per column
#: (float32: 128 kB each), and the figure is drawn from every stride-th row.
ROW_LIMIT = 1 << 15
_ANGLES = ("yaw", "pitch", "roll")
_UNITS = {"speed": "m/s", "delay": "s"}


@dataclass(frozen=True)
class Swept:
    """One swept parameter: its label, the row columns it is read from (one, or a quaternion's
    four, w x y z) and, for a quaternion, which Euler angle (0 yaw, 1 pitch, 2 roll; z-y-x)."""

    label: str
    columns: tuple[str, ...]
    angle: int = -1


def _plain(columns, unit: str) -> list[Swept]:
    return [Swept(f"{c} [{unit}]" if unit else c, (c,)) for c in columns]


def _pose(prefix: str, ranges: dict, header: list[str]) -> list[Swept]:
    """A start's or goal's pose ranges: the position's columns, the orientation's angles."""
    out: list[Swept] = []
    if "position_low" in ranges:
        out += _plain([f"{prefix}{k}" for k in "xyz" if f"{prefix}{k}" in header], "m")
    quat = tuple(f"{prefix}q{k}" for k in "wxyz")
    if "euler_zyx_low" in ranges and all(c in header for c in quat):
        base = prefix.rstrip("_")
        out += [
            Swept(f"{base} {name} (euler z-y-x of {prefix}q*) [rad]", quat, i)
            for i, name in enumerate(_ANGLES)
        ]
    return out


def _start(doc: dict, header: list[str]) -> list[Swept]:
    ranges = doc.get("start") or {}
    if not isinstance(ranges, dict):
        return []
    if "q_low" in ranges:
        joints = sorted(
            (c for c in header if re.fullmatch(r"start_q\d+", c)), key=lambda c: int(c[7:])
        )
        return _plain(joints, "rad")
    return _pose("start_pose_", ranges, header)


def _goal(doc: dict, header: list[str]) -> list[Swept]:
    ranges = doc.get("goal") or {}
    out = _pose("goal_", ranges, header) if isinstance(ranges, dict) else []
    if doc.get("goal_query") and not any(s.columns[0] == "goal_x" for s in out):
        out = _plain([f"goal_{k}" for k in "xyz" if f"goal_{k}" in header], "m") + out
    return out


def _obstacle(item: dict, header: list[str]) -> list[Swept]:
    """The columns of one ``[[obstacles]]`` table's ranges, in the table's order."""
    j = item.get("index")
    if not isinstance(j, int) or isinstance(j, bool):
        return []
    out: list[Swept] = []
    prefix = f"obstacle{j}_"
    for key in item:
        if not key.endswith("_low") and key != "offset":
            continue
        name = key[: -len("_low")] if key.endswith("_low") else "between"
        if name == "between":
            name = "center"  # a placement between start and goal draws the centre
        elif name == "path_shift":
            name = "path_start"  # the whole path shifted: where it starts says by how much
        cols = [c for c in header if c == prefix + name or c.startswith(f"{prefix}{name}_")]
        if name == "path_start":
            cols = [c for c in cols if c[-1] in "xyz"]
        unit = _UNITS.get(name, "m")  # the obstacles' rangeable parameters are lengths
        out += [s for s in _plain(cols, unit) if s not in out]
    return out


def swept_parameters(doc: dict, header: list[str]) -> list[Swept]:
    """The parameters the sweep document ``doc`` (a sweep file, as ``sweep.json`` keeps it)
    draws, as the columns of ``header`` that hold them, in the file's order: start, goal,
    obstacles (the module docstring lists the mapping). Empty for a document without ranges."""
    if not isinstance(doc, dict):
        return []
    out = _start(doc, header) + _goal(doc, header)
    obstacles = doc.get("obstacles") or []
    for item in obstacles if isinstance(obstacles, list) else []:
        if isinstance(item, dict):
            out += [s for s in _obstacle(item, header) if s not in out]
    return out


def euler_zyx_of_quats(q: np.ndarray) -> np.ndarray:
    """(yaw, pitch, roll) [rad] of unit quaternions (w, x, y, z), one per row of ``q`` (n, 4):
    :func:`apf_mj.rotations.matrix_to_euler_zyx` of their matrices, vectorised (away from
    gimbal lock). NaN rows stay NaN."""
    w, x, y, z = np.asarray(q, dtype=float).T
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return np.stack([yaw, pitch, roll], axis=1)


def _unwrapped(a: np.ndarray) -> np.ndarray:
    """Angles in (-pi, pi] moved into [0, 2 pi) where that spreads them less (a range across
    pi, such as yaw in [3, 3.3], would otherwise split into two ends)."""
    alt = np.mod(a, 2 * math.pi)
    f, g = a[np.isfinite(a)], alt[np.isfinite(alt)]
    return alt if len(f) and np.ptp(g) < np.ptp(f) - 1e-9 else a


def _cell(s: str) -> float:
    try:
        return float(s) if s else math.nan
    except ValueError:
        return math.nan


class SweptValues:
    """The swept parameters' values of a folder's rows, collected while it is read:
    ``collector(header)`` gives the ``collect(cells)`` of :func:`~apf_mj.sweep.results.index`
    (each line's cells, in the order the report's table adds them), :meth:`keep` the rows the
    index kept, :meth:`values` the parameters that vary."""

    def __init__(self, meta: dict | None) -> None:
        definition = (meta or {}).get("definition")
        self._doc = definition.get("sweep") if isinstance(definition, dict) else None
        self.parameters: list[Swept] = []
        self._arrays: dict[str, array] = {}
        self._kept: dict[str, np.ndarray] = {}
        self.stride = 1  # the values are those of the rows i with i % stride == 0
        self.take: np.ndarray | None = None  # those rows among the kept ones (None: all)

    def collector(self, header: list[str]):
        self.parameters = swept_parameters(self._doc or {}, header)[: 2 * MAX_PARAMETERS]
        wanted = list(dict.fromkeys(c for s in self.parameters for c in s.columns))
        self._arrays = {c: array("f") for c in wanted}
        at = [(c, header.index(c)) for c in wanted]
        seen = [0]

        def collect(cells: list[str]) -> None:
            row, seen[0] = seen[0], seen[0] + 1
            if row % self.stride:
                return
            for c, i in at:
                self._arrays[c].append(_cell(cells[i]))
            if wanted and len(self._arrays[wanted[0]]) > ROW_LIMIT:
                self._decimate()

        return collect

    def _decimate(self) -> None:
        """Let every other collected row go (rows 0, 2 stride, 4 stride, ... stay)."""
        for c, a in self._arrays.items():
            self._arrays[c] = a[::2]
        self.stride *= 2

    def keep(self, mask: np.ndarray) -> None:
        """Keep the rows where ``mask`` is true (:attr:`~apf_mj.sweep.results.Index.kept`),
        one column at a time (float32: the collected buffers are let go as they are copied)."""
        mask = np.asarray(mask, dtype=bool)
        if self.stride > 1:  # the collected rows among all, then among the kept ones
            self.take = np.flatnonzero(mask) % self.stride == 0
            mask = mask[:: self.stride]
        for c in list(self._arrays):
            a = self._arrays.pop(c)
            v = np.frombuffer(a, np.float32) if len(a) else np.zeros(0, np.float32)
            self._kept[c] = v[mask] if len(mask) == len(v) else v.copy()
            del a, v

    def _column(self, c: str) -> np.ndarray:
        if c not in self._kept:  # values() before keep(): every collected row
            a = self._arrays[c]
            return np.frombuffer(a, np.float32) if len(a) else np.zeros(0, np.float32)
        return self._kept[c]

    def values(self) -> list[tuple[str, np.ndarray]]:
        """(label, one value per kept row, float32 for a column and float64 for an angle) of
        each parameter whose values differ between the rows, at most :data:`MAX_PARAMETERS`."""
        out: list[tuple[str, np.ndarray]] = []
        quats: dict[tuple[str, ...], np.ndarray] = {}
        for s in self.parameters:
            if s.angle < 0:
                v = self._column(s.columns[0])
            else:
                if s.columns not in quats:
                    q = np.stack([self._column(c) for c in s.columns], axis=1)
                    quats[s.columns] = euler_zyx_of_quats(q)
                v = _unwrapped(quats[s.columns][:, s.angle])
            f = v[np.isfinite(v)]
            if len(f) and np.ptp(f) > 1e-9 * max(1.0, float(np.abs(f).max())):
                out.append((s.label, v))
            if len(out) == MAX_PARAMETERS:
                break
        return out
