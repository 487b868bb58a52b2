"""The settings tables: ``[planner]`` (and its planner-specific sub-tables) and ``[simulation]``.

Each is declared from its dataclass (:class:`~apf_mj.settings.PlannerSettings`,
:class:`~apf_mj.settings.SimulationSettings`): one :class:`~.tables.Key` per field, its type the
default's (a TOML integer stands for a float), and ``algorithm`` one of the planner registry's
names (:data:`apf_mj.planners.registry.PLANNERS`, the live registry: checked here, where files
are read, so that the settings do not import the planners). The bounds are the dataclasses'
own, whose messages the errors keep.

Settings specific to one planner may be written in their own sub-table, without their prefix:
``[planner.mink]`` (the ``mink_*`` settings), ``[planner.ompl]`` (``ompl_*``),
``[planner.guided]`` (``guided_*``); in a ``[[variant]]`` as dotted keys or inline tables
(``ompl = { budget = 2.0 }``). The flat names (``planner.ompl_budget``) stay accepted; one
setting given in both spellings in one table is an error naming both (:func:`flat_planner`).
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from ..errors import ScenarioError
from ..planners.registry import PLANNERS
from ..settings import PlannerSettings, SimulationSettings
from .tables import Key, Reader, Table, read_table

__all__ = [
    "PLANNER",
    "SIMULATION",
    "SUBTABLES",
    "algorithm_fault",
    "flat_planner",
    "flat_planner_overrides",
    "override_spellings",
    "read_planner",
    "read_simulation",
]

#: The planner-specific sub-tables of ``[planner]``: its name -> the prefix of its settings.
SUBTABLES = {"mink": "mink_", "ompl": "ompl_", "guided": "guided_"}
_TYPES = {bool: "bool", int: "int", float: "float", str: "str"}


def _in_registry(value: Any) -> bool:
    return value in PLANNERS  # the live registry: a planner added at run time counts


def _settings_table(cls, where: str, rules: dict | None = None) -> Table:
    """The table of a settings dataclass: one key per field, of its default's type."""
    defaults = cls()
    keys = []
    for f in fields(cls):
        default = getattr(defaults, f.name)
        keys.append(
            Key(
                f.name,
                _TYPES[type(default)],
                default,
                expected=f"a {type(default).__name__} (default {default!r})",
                rules=(rules or {}).get(f.name, ()),
            )
        )
    return Table(where, tuple(keys))


#: ``[planner]``: every field of PlannerSettings (flat names; the sub-tables are flattened first).
PLANNER = _settings_table(
    PlannerSettings,
    "[planner]",
    {"algorithm": ((_in_registry, f"one of {list(PLANNERS)}"),)},
)
#: ``[simulation]``: every field of SimulationSettings.
SIMULATION = _settings_table(SimulationSettings, "[simulation]")


def algorithm_fault(settings: dict) -> str | None:
    """Why the ``algorithm`` of a table of planner settings is none of the registry's, as the
    settings' own errors say it ("algorithm: expected ..., got ..."), or None."""
    if "algorithm" not in settings or _in_registry(settings["algorithm"]):
        return None
    return f"algorithm: expected one of {list(PLANNERS)}, got {settings['algorithm']!r}"


def _sub_names(prefix: str) -> list[str]:
    return sorted(n.removeprefix(prefix) for n in PLANNER.names if n.startswith(prefix))


def flat_planner(r: Reader, d: dict, prefix: str = "planner.") -> dict:
    """A table of planner settings with its sub-tables (``ompl = {budget = 2.0}``) turned into
    the flat names (``ompl_budget = 2.0``), in the table's order; ``prefix`` names the table in
    errors ("planner.", "variant[2]."). A setting given in both spellings is an error."""
    out: dict = {}
    for name, value in d.items():
        sub = SUBTABLES.get(name)
        if sub is None:
            out[name] = value
            continue
        if not isinstance(value, dict):
            r.fail(f"{prefix}{name}", f"a table of the {sub}* settings, without the prefix", value)
        for key, v in value.items():
            if key not in _sub_names(sub):
                r.check_keys({key: v}, _sub_names(sub), f"{prefix}{name}.", f"[{prefix}{name}]")
            if sub + key in d:
                r.fail(
                    f"{prefix}{name}.{key}",
                    f"either {prefix}{sub}{key} or {prefix}{name}.{key}, not both (one setting "
                    "given twice)",
                )
            out[sub + key] = v
    return out


def _flat_override(r: Reader, key: str, value: Any) -> list[tuple[str, Any]]:
    """One override with its planner settings in the flat names."""
    parts = key.split(".")
    if parts[0] != "planner" or len(parts) > 3:
        return [(key, value)]
    if len(parts) == 1:
        return [(key, flat_planner(r, value) if isinstance(value, dict) else value)]
    sub = SUBTABLES.get(parts[1])
    if sub is None:
        return [(key, value)]
    if len(parts) == 3:
        return [(f"planner.{sub}{parts[2]}", value)]
    if isinstance(value, dict):  # planner.ompl = {budget = 2.0}
        return [(f"planner.{sub}{k}", v) for k, v in value.items()]
    return [(key, value)]


def override_spellings(key: str, value: Any) -> list[tuple[str, Any]]:
    """The (key, value) pairs that the override ``key = value`` sets, planner settings in the
    flat names (``planner.ompl.budget`` -> ``planner.ompl_budget``); itself when it cannot be
    flattened (the reader then reports why)."""
    try:
        return [(key, value), *_flat_override(Reader(None), key, value)]
    except ScenarioError:
        return [(key, value)]


def flat_planner_overrides(data: dict, overrides: dict[str, Any], path=None) -> dict[str, Any]:
    """``overrides`` with their planner settings in the flat names, and ``data``'s ``[planner]``
    (changed in place) too, so that an override in either spelling replaces the file's setting
    in either (``--set planner.ompl_budget=2`` over a file's ``[planner.ompl] budget = 3``)."""
    if not any(k.split(".")[0] == "planner" for k in overrides):
        return overrides
    r = Reader(path)
    if isinstance(data.get("planner"), dict):
        data["planner"] = flat_planner(r, data["planner"])
    return dict(kv for k, v in overrides.items() for kv in _flat_override(r, k, v))


def _read_settings(r: Reader, d: dict | None, table: Table, cls, key: str):
    if d is None:
        return cls()
    values = read_table(r, d, table, f"{key}.")
    given = {k: values[k] for k in d}
    try:
        return cls(**given)
    except ValueError as exc:  # the settings' messages: "NAME: expected ..., got ..."
        name, _, msg = str(exc).partition(":")
        msg = msg.strip().removeprefix("expected ")
        msg = msg.split(", got ")[0]
        r.fail(f"{key}.{name}", msg, given.get(name))


def read_planner(r: Reader, d: dict | None, key: str = "planner") -> PlannerSettings:
    """The ``[planner]`` table ``d`` (None: absent) as PlannerSettings, sub-tables included."""
    flat = None if d is None else flat_planner(r, d, f"{key}.")
    return _read_settings(r, flat, PLANNER, PlannerSettings, key)


def read_simulation(r: Reader, d: dict | None, key: str = "simulation") -> SimulationSettings:
    """The ``[simulation]`` table ``d`` (None: absent) as SimulationSettings."""
    return _read_settings(r, d, SIMULATION, SimulationSettings, key)
