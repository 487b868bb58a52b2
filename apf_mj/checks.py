"""Checks of the values the Python API and dm_env take: the rules scenario files follow.

One function per concept, used wherever that concept is taken in code (:class:`~apf_mj.servo.
Servo`, :func:`~apf_mj.episode.run_episode`, :func:`~apf_mj.dm_env.load`, :class:`~apf_mj.pose.
Pose`, :func:`~apf_mj.sweep.replay`, :func:`apf_mj.with_settings`, ...). Each raises an
:class:`~apf_mj.errors.ApfMjError` that is also the built-in exception Python users expect
(:class:`~apf_mj.errors.ApfMjValueError`, :class:`~apf_mj.errors.ApfMjTypeError`,
:class:`~apf_mj.errors.ApfMjIndexError`), with one message: ``WHAT: expected ..., got ...``.

* Joints (:func:`check_joints`): one finite angle [rad] per joint of the robot, each within its
  joint's range (:attr:`apf_mj.robots.Robot.joint_ranges`), as a scenario file's ``q``
  (:func:`joint_range_fault` is that rule, and its message, for both).
* Positions (:func:`check_position`): three finite coordinates [m], each within
  +-:data:`MAX_POSITION` = 100 m (a scenario file's bound, ``MAX_COORDINATE``).
* Quaternions (:func:`check_quat`): four finite numbers (w, x, y, z) of norm at least
  :data:`MIN_QUAT_NORM`, normalised to unit length.
* Indices (:func:`check_index`): a whole number in [0, n): no negative index from the end.
* Overrides (:func:`overrides`): a dict of dotted keys; numpy scalars and arrays in it are their
  Python values (:func:`plain`).
"""

from __future__ import annotations

import math
import numbers
from typing import TYPE_CHECKING, Any, NoReturn, cast

import numpy as np

from .errors import ApfMjIndexError, ApfMjTypeError, ApfMjValueError

if TYPE_CHECKING:
    from .robots import Robot

__all__ = [
    "MAX_POSITION",
    "MIN_QUAT_NORM",
    "check_index",
    "check_joints",
    "check_number",
    "check_position",
    "check_quat",
    "check_vector",
    "joint_range_fault",
    "overrides",
    "plain",
    "shown",
]

#: [m] the largest coordinate of a position given in code, as in a scenario file
#: (:data:`apf_mj.obstacles.base.MAX_COORDINATE`; a test keeps the two equal).
MAX_POSITION = 100.0
#: A quaternion of a smaller norm has no direction to normalise to.
MIN_QUAT_NORM = 1e-9
_UNIT_TOL = 1e-12  # a quaternion this near unit length is kept bit for bit (fingerprints)
_MAX_GOT = 200  # [characters] of the offending value shown in a message


def shown(value: Any) -> str:
    """``repr(value)``, cut to 200 characters (one line of a message)."""
    text = " ".join(repr(value).split())  # one line (a numpy array's repr has several)
    return text if len(text) <= _MAX_GOT else text[: _MAX_GOT - 3] + "..."


def fail(
    what: str,
    expected: str,
    got: Any,
    cls: type[ApfMjValueError | ApfMjTypeError] = ApfMjValueError,
) -> NoReturn:
    """Raise ``cls("WHAT: expected EXPECTED, got GOT")``."""
    raise cls(f"{what}: expected {expected}, got {shown(got)}")


def plain(value: Any) -> Any:
    """``value`` with numpy scalars as Python's (np.float64 -> float, np.int64 -> int,
    np.bool_ -> bool) and numpy arrays as lists, inside lists, tuples and dicts too."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, list):
        return [plain(x) for x in value]
    if isinstance(value, tuple):
        return tuple(plain(x) for x in value)
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    return value


def overrides(value: Any, what: str = "overrides") -> dict[str, Any]:
    """``value`` as overrides, ``{dotted key: value}`` (None: none), its values :func:`plain`.

    Raises:
        ApfMjTypeError: not a dict, or a key that is not a string.
    """
    if value is None:
        return {}
    if not isinstance(value, dict):
        fail(what, 'a dict {"dotted.key": value}', value, ApfMjTypeError)
    for key in value:
        if not isinstance(key, str):
            fail(f"{what} key", 'a string, e.g. "planner.k_rep"', key, ApfMjTypeError)
    return {k: plain(v) for k, v in value.items()}


def check_index(value: Any, n: int | None, what: str, items: str = "items") -> int:
    """``value`` as an index into ``n`` ``items``: a whole number (numpy's too) in [0, n)
    (n None: any number >= 0).

    Raises:
        ApfMjTypeError: not a whole number (a bool, a float, a string).
        ApfMjIndexError: outside [0, n) (a negative index from the end included).
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        fail(what, f"a whole number (an index of the {items})", value, ApfMjTypeError)
    if n is None:
        if value < 0:
            raise ApfMjIndexError(f"{what}: expected a whole number >= 0, got {shown(value)}")
    elif not 0 <= value < n:
        expected = (
            f"an index in [0, {n - 1}] (there are {n} {items})" if n else f"no index (no {items})"
        )
        raise ApfMjIndexError(f"{what}: expected {expected}, got {shown(value)}")
    return int(value)


def check_number(
    value: Any,
    what: str,
    *,
    lo: float | None = None,
    hi: float | None = None,
    open_lo: bool = False,
    unit: str = "",
) -> float:
    """A finite real number (not a bool), within [lo, hi] ((lo, hi] with ``open_lo``)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        fail(what, f"a number{unit}", value, ApfMjTypeError)
    try:
        x = float(value)
    except OverflowError:  # an int of 400 digits
        fail(what, f"a finite number{unit}", value)
    if not math.isfinite(x):
        fail(what, f"a finite number{unit}", value)
    if lo is not None and not (x > lo if open_lo else x >= lo):
        fail(what, f"a number {'>' if open_lo else '>='} {lo:g}{unit}", value)
    if hi is not None and not x <= hi:
        fail(what, f"a number <= {hi:g}{unit}", value)
    return x


def check_vector(value: Any, what: str, n: int, unit: str = "") -> np.ndarray:
    """``value`` as a float array of shape (n,), every entry a finite number.

    Raises:
        ApfMjTypeError: not numbers (None, strings, booleans, objects).
        ApfMjValueError: another length or shape, or a NaN or infinite entry.
    """
    expected = f"{n} finite numbers{unit}"
    if isinstance(value, (str, bytes)):
        fail(what, expected, value, ApfMjTypeError)
    try:
        a = np.asarray(value)
    except (TypeError, ValueError, OverflowError):  # ragged lists, ...
        fail(what, expected, value)
    if a.dtype.kind not in "iuf":  # strings, None, booleans, complex numbers
        if a.dtype.kind == "O":
            try:
                a = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                fail(what, expected, value, ApfMjTypeError)
            except OverflowError:  # Python ints beyond a float's range
                fail(what, expected, value)
        else:
            fail(what, expected, value, ApfMjTypeError)
    if a.shape != (n,):
        fail(what, expected, value)
    a = a.astype(float, copy=False)
    if not np.isfinite(a).all():
        fail(what, expected, value)
    return a


def _joint_range_text(robot: Robot, i: int) -> str:
    lo, hi = robot.joint_ranges[i]
    return (
        f"an angle within the {robot.name} {robot.joint_names[i]} joint range "
        f"[{lo:.4f}, {hi:.4f}] rad ({lo / math.pi:g} pi to {hi / math.pi:g} pi)"
    )


def joint_range_fault(robot: Robot, q) -> tuple[int, str] | None:
    """The first joint of ``q`` [rad] outside its range (:attr:`Robot.joint_ranges`, both ends
    included), as (index, what was expected), or None: the rule of a scenario file's ``q`` and
    of :func:`check_joints`."""
    for i, (v, (lo, hi)) in enumerate(zip(q, robot.joint_ranges)):
        if not lo <= v <= hi:
            return i, _joint_range_text(robot, i)
    return None


def check_joints(robot: Robot, q: Any, what: str, *, in_range: bool = True) -> np.ndarray:
    """``q`` as a joint configuration of ``robot`` [rad], shape (njoints,): finite, and each
    angle within its joint's range (``in_range=False``: not checked, for measured joints that
    the caller clamps).

    Raises:
        ApfMjTypeError: not numbers.
        ApfMjValueError: another length, a NaN or infinite angle, or (``in_range``) an angle
            outside its range: ``WHAT[i]: expected an angle within ...``.
    """
    a = check_vector(q, what, robot.njoints, " [rad], one per joint")
    if not in_range:
        return a
    fault = joint_range_fault(robot, a)
    if fault is not None:
        i, expected = fault
        fail(f"{what}[{i}]", expected, float(a[i]))
    return a


def _reals(value: Any, what: str, n: int, unit: str) -> tuple[float, ...]:
    """``value`` as n finite floats, quickly (a Pose is made at every tick of a goal path)."""
    expected = f"{n} finite numbers{unit}"
    if isinstance(value, (str, bytes)):
        fail(what, expected, value, ApfMjTypeError)
    try:
        items = tuple(value)
    except TypeError:
        fail(what, expected, value, ApfMjTypeError)
    if len(items) != n:
        fail(what, expected, value)
    out = []
    for x in items:
        if type(x) is not float:
            if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real):
                fail(what, expected, value, ApfMjTypeError)
            try:
                x = float(x)
            except OverflowError:
                fail(what, expected, value)
        if not math.isfinite(x):
            fail(what, expected, value)
        out.append(x)
    return tuple(out)


def check_position(value: Any, what: str) -> tuple[float, float, float]:
    """``value`` as a position [m]: three finite coordinates, each within +-MAX_POSITION."""
    if type(value) is tuple and len(value) == 3:  # the common case, fast (NaN fails here too)
        x, y, z = value
        m = MAX_POSITION
        if type(x) is float and type(y) is float and type(z) is float:
            if -m <= x <= m and -m <= y <= m and -m <= z <= m:
                return value
    p = _reals(value, what, 3, " [m]")
    if not all(-MAX_POSITION <= x <= MAX_POSITION for x in p):
        fail(what, f"3 coordinates within +-{MAX_POSITION:g} m", value)
    return cast("tuple[float, float, float]", p)


def check_quat(value: Any, what: str) -> tuple[float, float, float, float]:
    """``value`` as a unit quaternion (w, x, y, z): four finite numbers of norm at least
    MIN_QUAT_NORM, normalised (one within 1e-12 of unit length is kept as it is)."""
    if type(value) is tuple and len(value) == 4:  # the common case, fast (NaN, inf fail here)
        w, x, y, z = value
        if type(w) is float and type(x) is float and type(y) is float and type(z) is float:
            if abs(w * w + x * x + y * y + z * z - 1.0) <= _UNIT_TOL:
                return value
    q = _reals(value, what, 4, " (a quaternion w, x, y, z)")
    big = max(abs(x) for x in q)  # scale first: |(1e300, 1e300, 0, 0)| overflows
    norm = big * math.sqrt(sum((x / big) ** 2 for x in q)) if big > 0 else 0.0
    if not norm >= MIN_QUAT_NORM:
        fail(what, f"a quaternion (w, x, y, z) of norm >= {MIN_QUAT_NORM:g}", value)
    if abs(norm - 1.0) > _UNIT_TOL:
        s = math.sqrt(sum((x / big) ** 2 for x in q))
        q = tuple((x / big) / s for x in q)
    return cast("tuple[float, float, float, float]", q)
