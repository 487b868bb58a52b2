"""Declared tables: each table of a file lists its keys once, and one checker reads them.

The obstacles declare their parameters (:class:`apf_mj.obstacles.Param`: a kind of value, its
size, unit, bounds and default), and the scenario reader follows those declarations. This module
extends the idea to every table of a scenario or sweep file: a :class:`Table` is the tuple of
its :class:`Key` s (name, type, bounds or choices, unit, default, and what an error says is
expected), and :func:`read_table` checks a parsed table against it: unknown keys, missing
required ones, each value's type, bounds, choices and further rules, in the declared order. The
readers (:mod:`apf_mj.readers.scenario`, :mod:`apf_mj.readers.sweep`,
:mod:`apf_mj.readers.planner`) declare their tables and keep only the
checks that relate several keys (a pose given twice, an IK solution that must exist) in code.

:class:`Reader` is the typed look-up that raises each error: a
:class:`~apf_mj.errors.ScenarioError` naming the file, the full key and what was expected.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, NoReturn, overload

from ..checks import joint_range_fault
from ..errors import ScenarioError, UnknownKeyError
from ..robots import UR5, Robot
from .angles import parse_angle

__all__ = ["REQUIRED", "TYPES", "Key", "Reader", "Table", "read_key", "read_table"]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: The default of a key that must be given.
REQUIRED: Any = _Required()


def _finite(v: Any) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond float's range
        return False


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


#: The types a key may declare: (test of a value, how an error says it, how it is kept).
TYPES: dict[str, tuple[Callable[[Any], bool], str, Callable[[Any], Any]]] = {
    "any": (lambda v: True, "a value", lambda v: v),
    "str": (lambda v: isinstance(v, str), "a string", lambda v: v),
    "bool": (lambda v: isinstance(v, bool), "true or false", lambda v: v),
    "int": (lambda v: isinstance(v, int) and not isinstance(v, bool), "a whole number", int),
    # a number of any size (TOML integers stand for floats): the bounds are the settings' own
    "float": (_is_number, "a number", float),
    "number": (lambda v: _is_number(v) and _finite(v), "a number", float),  # finite
    "table": (lambda v: isinstance(v, dict), "a table", lambda v: v),
    "array": (lambda v: isinstance(v, list), "an array", lambda v: v),
    "tables": (
        lambda v: isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v),
        "a non-empty array of tables",
        lambda v: v,
    ),
}


@dataclass(frozen=True)
class Key:
    """One key of a table, declared once.

    Attributes:
        name: the TOML key.
        type: a key of :data:`TYPES` ("str", "bool", "int", "float", "number", "table", ...).
        default: the value when the key is absent, or :data:`REQUIRED`.
        bounds: (lo, hi) of a number (both included; None: no bound on that side).
        choices: the values allowed (a live collection: a registry's names).
        unit: the unit of a number, as an error shows it ("[m]", "s").
        expected: what an error says a valid value is (default: from the type, bounds, choices
            and unit).
        missing: what an error about a missing required key says (default: ``expected`` and
            "(it is missing)").
        rules: further (test, expected) pairs, each checked in turn once the type fits.
        doc: one line for the reader.
    """

    name: str
    type: str = "any"
    default: Any = None
    bounds: tuple[float | None, float | None] | None = None
    choices: Collection[Any] = ()
    unit: str = ""
    expected: str = ""
    missing: str = ""
    rules: tuple[tuple[Callable[[Any], bool], str], ...] = ()
    doc: str = ""

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f"Key {self.name}: type must be one of {sorted(TYPES)}")

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def expectation(self) -> str:
        """What a valid value is, as an error says it."""
        if self.expected:
            return self.expected
        if self.choices:
            return f"one of {list(self.choices)}"
        what = TYPES[self.type][1]
        if self.bounds is not None:
            lo, hi = self.bounds
            if hi is None:
                what += f" >= {lo:g}"
            elif lo is None:
                what += f" <= {hi:g}"
            else:
                what += f" in [{lo:g}, {hi:g}]"
        return f"{what} {self.unit}" if self.unit else what

    def fits(self, value: Any) -> bool:
        """Whether ``value`` has this key's type and lies within its bounds and choices."""
        if not TYPES[self.type][0](value):
            return False
        if self.bounds is not None:
            lo, hi = self.bounds
            if (lo is not None and not lo <= value) or (hi is not None and not value <= hi):
                return False
        return not self.choices or _among(value, self.choices)


def _among(value: Any, choices: Collection[Any]) -> bool:
    try:
        return value in choices
    except TypeError:  # an unhashable value (a list) against a dict's keys
        return False


@dataclass(frozen=True)
class Table:
    """A table's declaration: its keys, in the order they are checked, and how an error about
    an unknown key names the table ("[planner]", "the top level")."""

    where: str
    keys: tuple[Key, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(k.name for k in self.keys)

    def key(self, name: str) -> Key:
        return next(k for k in self.keys if k.name == name)


def read_key(r: Reader, d: dict, key: Key, prefix: str = "") -> Any:
    """The value of ``key`` in the table ``d`` (its default when absent), checked."""
    full = f"{prefix}{key.name}"
    if key.name not in d:
        if key.required:
            r.fail(full, key.missing or f"{key.expectation()} (it is missing)")
        return key.default
    value = d[key.name]
    if not key.fits(value):
        r.fail(full, key.expectation(), value)
    for test, expected in key.rules:
        if not test(value):
            r.fail(full, expected, value)
    return TYPES[key.type][2](value)


def read_table(r: Reader, d: dict, table: Table, prefix: str = "") -> dict[str, Any]:
    """Every declared key of ``d`` (a parsed table), checked, with the defaults of the absent
    ones; an undeclared key is an error."""
    r.check_keys(d, table.names, prefix, table.where)
    return {k.name: read_key(r, d, k, prefix) for k in table.keys}


class Reader:
    """Typed look-ups into a TOML table that raise ScenarioError with the full key.

    ``robot`` is the robot whose joints :meth:`joints` checks (set it once the file names one).
    """

    def __init__(self, path: str | Path | None, robot: Robot = UR5):
        self.path = None if path is None else str(path)
        self.robot = robot

    def fail(self, key: str, expected: str, got: Any = None) -> NoReturn:
        raise ScenarioError(self.path, key, expected, got)

    @overload
    def table(self, d: dict, key: str, prefix: str, *, required: Literal[True] = True) -> dict: ...

    @overload
    def table(self, d: dict, key: str, prefix: str, *, required: bool) -> dict | None: ...

    def table(self, d: dict, key: str, prefix: str, *, required: bool = True) -> dict | None:
        full = f"{prefix}{key}"
        if key not in d:
            if required:
                self.fail(full, "a table (it is missing)")
            return None
        if not isinstance(d[key], dict):
            self.fail(full, "a table", d[key])
        return d[key]

    def check_keys(self, d: dict, allowed, prefix: str, where: str):
        """Every key of ``d`` among ``allowed``; else an :class:`UnknownKeyError` naming the
        nearest allowed keys (``did you mean 'k_rep'?``)."""
        for k in d:
            if k not in allowed:
                raise UnknownKeyError(self.path, f"{prefix}{k}", k, allowed, where)

    def number(
        self,
        value: Any,
        key: str,
        *,
        angle: bool = False,
        positive: bool = False,
        bounds: tuple[float, float] | None = None,
        unit: str = "",
    ) -> float:
        """A finite float; with ``bounds`` (lo, hi), within them (both included)."""
        if isinstance(value, bool):
            self.fail(key, "a number", value)
        if angle and isinstance(value, str):
            try:
                value = parse_angle(value)
            except ValueError as exc:
                self.fail(key, f"a number ({exc})")
        if not isinstance(value, (int, float)):
            self.fail(key, "a number" + (" or an expression of pi" if angle else ""), value)
        if not _finite(value):  # an integer too large for a float, nan, inf
            self.fail(key, "a finite number", value)
        value = float(value)
        if positive and value <= 0:
            self.fail(key, "a number > 0", value)
        if bounds is not None and not bounds[0] <= value <= bounds[1]:
            self.fail(key, f"a number in [{bounds[0]:g}, {bounds[1]:g}]{unit}", value)
        return value

    def vector(
        self,
        value: Any,
        key: str,
        n: int,
        *,
        angle: bool = False,
        bounds: tuple[float, float] | None = None,
        unit: str = "",
    ) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            self.fail(key, f"a list of {n} numbers", value)
        return tuple(
            self.number(v, f"{key}[{i}]", angle=angle, bounds=bounds, unit=unit)
            for i, v in enumerate(value)
        )

    def joints(self, value: Any, key: str, robot: Robot | None = None) -> tuple[float, ...]:
        """One angle [rad] per joint of ``robot`` (default :attr:`robot`), each within its
        joint's range (:attr:`Robot.joint_ranges`)."""
        robot = robot or self.robot
        q = self.vector(value, key, robot.njoints, angle=True)
        fault = joint_range_fault(robot, q)  # the rule of joints given in code too
        if fault is not None:
            self.fail(f"{key}[{fault[0]}]", fault[1], q[fault[0]])
        return q
