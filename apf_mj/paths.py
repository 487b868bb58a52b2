"""Paths in time: a goal that moves (``[goal_path]``) and obstacles that move (an obstacle's
``path``), the building blocks of teleoperation (:mod:`apf_mj.motion` moves a scenario along them).

A path is a list of waypoints ``(t [s], position [m], orientation)``, strictly increasing in t.
Between two waypoints the position is interpolated linearly and the orientation by spherical
linear interpolation (slerp) of the unit quaternions, along the shorter arc; before the first
waypoint the path holds the first, after the last it holds the last. Its velocity is the
piecewise-constant slope of the positions (zero while held). A path with one waypoint is fixed.

Waypoints come from a list of tables (``{"t": ..., "position": [...], "euler_zyx": [...]}`` or
``"quat"``) or from a CSV file with the columns ``t, x, y, z`` and optionally ``qw, qx, qy, qz``
or ``yaw, pitch, roll``. Bad input raises :class:`~apf_mj.errors.ScenarioError` naming the key.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ScenarioError
from .readers.angles import parse_angle
from .readers.inputs import read_input_bytes
from .rotations import euler_zyx_to_matrix, matrix_to_quat

__all__ = ["MAX_CSV_FIELDS", "MAX_CSV_LINE", "MAX_WAYPOINTS", "Path3", "slerp"]

#: Most waypoints of one path (a CSV of a 10-minute trajectory at 100 Hz has 60,000 rows).
MAX_WAYPOINTS = 100_000
#: Most fields (commas + 1) and characters of one CSV line: the columns read are 8 at most, a
#: spreadsheet's export may add some; a line is parsed only once it is within both, so a line of
#: 20 million fields cannot become 20 million strings (it took 1.7 GB).
MAX_CSV_FIELDS = 64
MAX_CSV_LINE = 4096
_LIMIT = 100.0  # [m] positions within +-100 m, as scenario positions
_MAX_TIME = 3600.0  # [s] as an episode's simulated time


def slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """The unit quaternion a fraction ``s`` in [0, 1] of the way from q0 to q1 (w, x, y, z), along
    the shorter arc (q1 is flipped into q0's hemisphere first)."""
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    dot = float(q0 @ q1)
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 1.0 - 1e-12:  # (nearly) the same orientation: the chord is the arc
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(min(1.0, dot))
    q = (math.sin((1.0 - s) * theta) * q0 + math.sin(s * theta) * q1) / math.sin(theta)
    return q / np.linalg.norm(q)


@dataclass(frozen=True)
class Path3:
    """A path of positions and orientations in time (see the module docstring).

    Attributes:
        times: waypoint times [s], strictly increasing, shape (k,).
        positions: [m], shape (k, 3).
        quats: unit quaternions (w, x, y, z), shape (k, 4), each in the previous one's hemisphere.
    """

    times: np.ndarray
    positions: np.ndarray
    quats: np.ndarray
    oriented: bool = True  # the waypoints gave orientations (else every quat is the identity)

    def __len__(self) -> int:
        return len(self.times)

    def _segment(self, t: float) -> tuple[int, float]:
        """(i, s): t lies a fraction s of the way from waypoint i to i + 1 (held at the ends)."""
        ts = self.times
        if len(ts) == 1 or t <= ts[0]:
            return 0, 0.0
        if t >= ts[-1]:
            return len(ts) - 2, 1.0
        i = int(np.searchsorted(ts, t, side="right")) - 1
        return i, float((t - ts[i]) / (ts[i + 1] - ts[i]))

    def position(self, t: float) -> np.ndarray:
        """The position at time t [m], shape (3,)."""
        if len(self.times) == 1:
            return self.positions[0].copy()
        i, s = self._segment(t)
        return self.positions[i] + s * (self.positions[i + 1] - self.positions[i])

    def positions_at(self, times) -> np.ndarray:
        """The positions at many times [s] at once, shape (m, 3): :meth:`position`, vectorised
        (linear between waypoints, held before the first and after the last)."""
        ts = np.asarray(times, dtype=float)
        if len(self.times) == 1:
            return np.repeat(self.positions[:1], len(ts), axis=0)
        return np.stack([np.interp(ts, self.times, self.positions[:, k]) for k in range(3)], 1)

    def quat(self, t: float) -> np.ndarray:
        """The orientation at time t, a unit quaternion (w, x, y, z)."""
        if len(self.times) == 1:
            return self.quats[0].copy()
        i, s = self._segment(t)
        return slerp(self.quats[i], self.quats[i + 1], s)

    def velocity(self, t: float) -> np.ndarray:
        """The linear velocity at time t [m/s], shape (3,): the slope of the segment t lies in
        (the later one at a waypoint), zero before the first and after the last waypoint."""
        ts = self.times
        if len(ts) == 1 or t < ts[0] or t >= ts[-1]:
            return np.zeros(3)
        i = int(np.searchsorted(ts, t, side="right")) - 1
        return (self.positions[i + 1] - self.positions[i]) / (ts[i + 1] - ts[i])

    def pose(self, t: float):
        """The pose at time t, a :class:`~apf_mj.pose.Pose` (position and orientation)."""
        from .pose import Pose

        p, q = self.position(t), self.quat(t)
        return Pose(
            (float(p[0]), float(p[1]), float(p[2])),
            (float(q[0]), float(q[1]), float(q[2]), float(q[3])),
        )

    @property
    def duration(self) -> float:
        """Time of the last waypoint [s]."""
        return float(self.times[-1])

    # ---- reading ------------------------------------------------------------------------------
    # complexity 14: one pass over the waypoints, each check a line; split, it would pass its
    # three growing lists and the error's context through every part
    @classmethod
    def from_waypoints(
        cls,
        waypoints: Any,
        key: str,
        path: str | Path | None = None,
        *,
        orientation: bool = True,
        position_key: str = "position",
    ) -> Path3:
        """A path from a list of tables with ``t``, ``position`` (or ``position_key``: an
        obstacle's ``center``) and (with ``orientation``) either ``quat`` or ``euler_zyx``, or
        without them the identity; ``key`` names the list in error messages
        (``goal_path.waypoints``)."""

        def fail(k: str, expected: str, got: object = None):
            raise ScenarioError(path, k, expected, got)

        if not isinstance(waypoints, list) or not waypoints:
            fail(key, "a non-empty array of waypoint tables ({t, position, ...})", waypoints)
        if len(waypoints) > MAX_WAYPOINTS:
            fail(key, f"at most {MAX_WAYPOINTS} waypoints", f"{len(waypoints)} of them")
        times, positions, quats = [], [], []
        pk = position_key
        allowed = {"t", pk, "quat", "euler_zyx"} if orientation else {"t", pk}
        for n, w in enumerate(waypoints):
            k = f"{key}[{n}]"
            if not isinstance(w, dict):
                fail(k, "a table {t, position, ...}", w)
            for name in w:
                if name not in allowed:
                    fail(f"{k}.{name}", f"one of {sorted(allowed)} (unknown key)")
            for name in ("t", pk):
                if name not in w:
                    fail(f"{k}.{name}", "a value (it is missing)")
            times.append(_number(w["t"], f"{k}.t", path))
            positions.append(_vector(w[pk], 3, f"{k}.{pk}", path))
            if "quat" in w and "euler_zyx" in w:
                fail(f"{k}.quat", "quat or euler_zyx, not both")
            if "quat" in w:
                quats.append(_quat(_vector(w["quat"], 4, f"{k}.quat", path), f"{k}.quat", path))
            elif "euler_zyx" in w:
                e = _angles(w["euler_zyx"], f"{k}.euler_zyx", path)
                quats.append(matrix_to_quat(euler_zyx_to_matrix(*e)))
            else:
                quats.append(np.array([1.0, 0.0, 0.0, 0.0]))
        given = sum(1 for w in waypoints if "quat" in w or "euler_zyx" in w)
        if 0 < given < len(waypoints):
            i = next(n for n, w in enumerate(waypoints) if "quat" not in w and "euler_zyx" not in w)
            fail(
                f"{key}[{i}].quat",
                "an orientation in every waypoint or in none (quat or euler_zyx)",
            )
        return cls._build(times, positions, quats, key, path, oriented=given > 0)

    # complexity 20: one streaming pass over a bounded file (no list of its lines); split, the
    # parts would share the header, the rows and the line numbers of every error
    @classmethod
    def from_csv(
        cls, csv_path: str | Path, key: str = "goal_path.csv", owner: str | Path | None = None
    ) -> Path3:
        """A path from a CSV file with a header: ``t, x, y, z`` and optionally ``qw, qx, qy, qz``
        or ``yaw, pitch, roll`` [s, m, rad].

        Bounded: a regular file of at most :data:`~apf_mj.readers.inputs.MAX_INPUT_BYTES` (64 MiB),
        at most :data:`MAX_WAYPOINTS` rows, :data:`MAX_CSV_FIELDS` fields and
        :data:`MAX_CSV_LINE` characters a line; every number finite (``nan``, ``inf`` are
        refused) and within the bounds of a waypoint table's. ``owner``: the scenario file
        whose ``key`` names this one (named in the error about a path with a NUL byte)."""
        p = Path(csv_path)
        raw = read_input_bytes(p, key=key, owner=owner, what="CSV file")
        try:
            text = raw.decode("utf-8-sig")  # (a spreadsheet's BOM)
        except UnicodeDecodeError as exc:
            raise ScenarioError(
                p, key, f"a UTF-8 CSV file ({exc.reason} at byte {exc.start})"
            ) from None
        del raw
        header: list[str] = []
        rows: list[tuple[int, list[str]]] = []  # (line number, fields)
        blank = 0
        for n, line in enumerate(_lines(text), start=1):
            if len(line) > MAX_CSV_LINE:
                raise ScenarioError(
                    p, key, f"lines of at most {MAX_CSV_LINE} characters (line {n} is longer)"
                )
            if line.count(",") >= MAX_CSV_FIELDS:
                raise ScenarioError(
                    p, key, f"at most {MAX_CSV_FIELDS} fields a line (line {n} has more)"
                )
            if not line.strip():
                blank += 1
                if blank > MAX_WAYPOINTS:
                    raise ScenarioError(p, key, f"at most {MAX_WAYPOINTS} blank lines")
                continue
            try:
                fields = next(csv.reader([line]))
            except csv.Error as exc:
                raise ScenarioError(p, key, f"a CSV file (line {n}: {exc})") from None
            if not header:
                header = [f.strip() for f in fields]
                continue
            if len(rows) >= MAX_WAYPOINTS:
                raise ScenarioError(p, key, f"at most {MAX_WAYPOINTS} rows")
            rows.append((n, fields))
        del text
        column = {name: i for i, name in enumerate(header)}
        if len(column) < len(header):  # "z,z": which one would be the z?
            twice = next(c for i, c in enumerate(header) if c in header[:i])
            raise ScenarioError(p, key, f"each column once (the header names {twice!r} twice)")

        def cell(fields: list[str], name: str) -> str | None:
            i = column[name]
            return fields[i] if i < len(fields) else None

        missing = [c for c in ("t", "x", "y", "z") if c not in header]
        if missing:
            raise ScenarioError(p, key, "columns t, x, y, z (missing: " + ", ".join(missing) + ")")
        has_quat = all(c in header for c in ("qw", "qx", "qy", "qz"))
        has_euler = all(c in header for c in ("yaw", "pitch", "roll"))
        for cols, whole in (
            (("qw", "qx", "qy", "qz"), has_quat),
            (("yaw", "pitch", "roll"), has_euler),
        ):
            if not whole and any(c in header for c in cols):
                absent = ", ".join(c for c in cols if c not in header)
                raise ScenarioError(
                    p, key, f"all of the columns {', '.join(cols)} or none (missing: {absent})"
                )
        if has_quat and has_euler:
            raise ScenarioError(p, key, "qw, qx, qy, qz or yaw, pitch, roll columns, not both")
        times, positions, quats = [], [], []
        for n, row in rows:
            k = f"{key} line {n}"
            times.append(_number(_float(cell(row, "t"), f"{k} t", p), f"{k} t", p))
            positions.append(
                _vector([_float(cell(row, c), f"{k} {c}", p) for c in "xyz"], 3, f"{k} position", p)
            )
            if has_quat:  # components bounded as a waypoint table's quat (within +-100)
                q = [_float(cell(row, c), f"{k} {c}", p) for c in ("qw", "qx", "qy", "qz")]
                quats.append(_quat(_vector(q, 4, f"{k} quat", p), f"{k} quat", p))
            elif has_euler:
                e = [_float(cell(row, c), f"{k} {c}", p) for c in ("yaw", "pitch", "roll")]
                quats.append(matrix_to_quat(euler_zyx_to_matrix(*_angles(e, f"{k} angles", p))))
            else:
                quats.append(np.array([1.0, 0.0, 0.0, 0.0]))
        if not times:
            raise ScenarioError(p, key, "at least one row after the header")
        return cls._build(times, positions, quats, key, p, oriented=has_quat or has_euler)

    @classmethod
    def _build(cls, times, positions, quats, key: str, path, *, oriented: bool = True) -> Path3:
        ts = np.asarray(times, dtype=float)
        if np.any(np.diff(ts) <= 0):
            i = int(np.argmax(np.diff(ts) <= 0)) + 1
            raise ScenarioError(
                path, f"{key}[{i}].t", "times strictly increasing along the path", float(ts[i])
            )
        qs = np.array(quats, dtype=float)
        for i in range(1, len(qs)):  # each in the previous one's hemisphere: slerp's short arc
            if qs[i] @ qs[i - 1] < 0:
                qs[i] = -qs[i]
        return cls(ts, np.array(positions, dtype=float), qs, oriented)


def _lines(text: str):
    """The lines of ``text`` (ending in ``\n`` or ``\r\n``), one at a time: no list of them
    and no second copy of the text (a 64 MiB file of newlines would be 64 million strings)."""
    start, end = 0, len(text)
    while start < end:
        stop = text.find("\n", start)
        stop = end if stop < 0 else stop + 1
        yield text[start:stop].removesuffix("\n").removesuffix("\r")
        start = stop


def _float(text: str | None, key: str, path) -> float:
    """A CSV cell as a finite number (``nan``, ``inf`` and ``1e999`` are refused)."""
    try:
        value = float(text or "")
    except ValueError:
        raise ScenarioError(path, key, "a number", text) from None
    if not math.isfinite(value):
        raise ScenarioError(path, key, "a finite number", text)
    return value


def _number(v: Any, key: str, path) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioError(path, key, "a finite number [s]", v)
    if not 0.0 <= v <= _MAX_TIME:
        raise ScenarioError(path, key, f"a time in [0, {_MAX_TIME:g}] s", v)
    return float(v)


def _vector(v: Any, n: int, key: str, path) -> np.ndarray:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise ScenarioError(path, key, f"a list of {n} numbers", v)
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise ScenarioError(path, key, f"a list of {n} finite numbers", v)
        if abs(x) > _LIMIT:
            raise ScenarioError(path, key, f"numbers within +-{_LIMIT:g}", v)
        out.append(float(x))
    return np.array(out)


def _angles(v: Any, key: str, path) -> np.ndarray:
    """Three angles [rad]: numbers or expressions of pi ("pi/2"), as a scenario's poses take
    them, each within +-4 pi."""
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ScenarioError(path, key, "a list of 3 angles [rad] (numbers or expressions of pi)", v)
    out = []
    for x in v:
        if isinstance(x, str):
            try:
                x = parse_angle(x)
            except ValueError as exc:
                raise ScenarioError(path, key, f"angles ({exc})", v) from None
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise ScenarioError(path, key, "a list of 3 finite angles [rad]", v)
        if abs(x) > 4 * math.pi:
            raise ScenarioError(path, key, "angles within +-4 pi", v)
        out.append(float(x))
    return np.array(out)


def _quat(q: np.ndarray, key: str, path) -> np.ndarray:
    """``q`` normalised (scaled by its largest component first, so that no norm overflows)."""
    q = np.asarray(q, dtype=float)
    if not np.all(np.isfinite(q)):
        raise ScenarioError(path, key, "a quaternion (w, x, y, z) of finite numbers", q.tolist())
    big = float(np.abs(q).max())
    if not big > 0.0 or float(np.linalg.norm(q / big)) * big < 1e-9:
        raise ScenarioError(path, key, "a non-zero quaternion (w, x, y, z)", q.tolist())
    q = q / big
    return q / float(np.linalg.norm(q))
