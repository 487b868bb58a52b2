"""What a sweep's rows hold: their key, their columns, the rows of a task.

The columns are fixed by the sweep, whatever the rows: the task's keys, the variant's settings
(:func:`variant_columns`: ``variant_<key>`` for every planner setting that some variant of the
sweep sets, with the value this row's variant uses, else the base scenario's), the problem's
drawn parameters (:func:`~apf_mj.sweep.problems.problem`), the start configuration, the problem's
feasibility label (:data:`FEASIBILITY_COLUMNS`), then every field of
:class:`~apf_mj.episode.EpisodeResult` flattened by its ``flat_columns`` (``planner_step_us``
as ``planner_step_us_p50``..., ``final_q`` as ``final_q1..n``), less the fields that the row
says by its keys, and last where the row comes from (:data:`PROVENANCE_COLUMNS`: the sweep's
name, the first 12 hex digits of :attr:`Sweep.fingerprint <apf_mj.sweep.file.Sweep.fingerprint>`
and the package version). The variant and provenance cells depend on the variant alone
(:func:`sweep_cells`); the sweep adds them to every row it writes.

Every column has a type (:func:`column_types`: ``int``, ``float``, ``bool`` or ``str``), so the
CSV loads with the right dtypes in pandas and polars (:func:`apf_mj.sweep.export.read_episodes`).

The feasibility label is the oracle's answer (:func:`~apf_mj.global_planning.oracle.solve`) for
the row's start configuration and the problem's goal and obstacles, with the *base* scenario's
``ompl_budget``, ``ompl_seed`` and ``ompl_margin``: a property of the problem, the same for every
variant. Its cells are empty where OMPL is not installed; a label that raised has an empty
``feasible`` and the error as ``feasible_reason``.
"""

from __future__ import annotations

import re
import typing
from collections.abc import Iterable
from dataclasses import fields, replace
from functools import cache
from types import NoneType, UnionType

from ..episode import STEP_TIME_KEYS, EpisodeResult
from ..settings import PlannerSettings
from .file import Sweep
from .problems import problem

__all__ = [
    "FEASIBILITY_COLUMNS",
    "FINGERPRINT_DIGITS",
    "PROVENANCE_COLUMNS",
    "ROW_KEY",
    "TIMING_COLUMNS",
    "WORKER_DIED",
    "column_type",
    "column_types",
    "columns",
    "error_rows",
    "feasibility_cells",
    "result_cells",
    "sweep_cells",
    "variant_columns",
    "variant_keys",
]

ROW_KEY = ("episode", "variant", "start_index")
# The reason of an error row whose worker died; the next resume runs such tasks again.
WORKER_DIED = "the worker process died"
#: The problem's feasibility label: the oracle's answer down the clearance ladder (``feasible``:
#: a path with at least 5 mm, the ladder's last rung), its reason, the queries' time [ms] and
#: the largest margin of the ladder at which a path exists [m] (empty: none).
FEASIBILITY_COLUMNS = ("feasible", "feasible_reason", "feasible_ms", "feasible_margin")
# Columns that measure the machine, not the episode: they differ between runs of the same row.
TIMING_COLUMNS = (*(f"planner_step_us_{k}" for k in STEP_TIME_KEYS), "wall_time", "feasible_ms")
# EpisodeResult fields that are no columns: the row's keys and start_q1..n say them.
_NOT_COLUMNS = ("start_q", "scenario", "start_index", "mode")
#: Where a row comes from: the sweep's name, its fingerprint (short) and the apf-mj version.
PROVENANCE_COLUMNS = ("sweep_name", "sweep_fingerprint", "apf_mj_version")
#: Hex digits of :attr:`Sweep.fingerprint` in ``sweep_fingerprint`` (48 bits: two different
#: sweeps share them with probability 2**-48).
FINGERPRINT_DIGITS = 12
_VARIANT_PREFIX = "variant_"


def variant_keys(sweep: Sweep) -> list[str]:
    """The planner settings that some variant of the sweep sets, in the order they first
    appear (variant 0's keys first)."""
    keys: dict[str, None] = {}
    for v in sweep.variants:
        keys.update(dict.fromkeys(v))
    return list(keys)


def variant_columns(sweep: Sweep) -> list[str]:
    """``variant_<key>`` for each of :func:`variant_keys` (``variant_algorithm``...)."""
    return [_VARIANT_PREFIX + k for k in variant_keys(sweep)]


def sweep_cells(sweep: Sweep, v: int) -> dict:
    """The cells of every row of variant ``v`` that depend on the variant alone: its settings
    (:func:`variant_columns`: the value the variant uses, else the base scenario's, so every
    row has every column) and :data:`PROVENANCE_COLUMNS`."""
    from .. import __version__

    planner = replace(sweep.base.planner, **sweep.variants[v])
    cells: dict = {}
    for k in variant_keys(sweep):
        x = getattr(planner, k)
        if _planner_types().get(k) == "float" and type(x) is int:
            x = float(x)  # TOML's 1 for a float setting: 1.0, as the base's values are written
        cells[_VARIANT_PREFIX + k] = x
    cells.update(
        sweep_name=sweep.name,
        sweep_fingerprint=sweep.fingerprint[:FINGERPRINT_DIGITS],
        apf_mj_version=__version__,
    )
    return cells


def columns(sweep: Sweep) -> list[str]:
    """The CSV header: keys, the variant's settings, parameters, metrics, provenance (fixed by
    the sweep, whatever the rows)."""
    sc, params = problem(sweep, 0)
    n = sc.robot_description.njoints
    cols = ["episode", "variant", "variant_label", "start_index", "task_rows"]
    cols += variant_columns(sweep)
    cols += list(params) + [f"start_q{j}" for j in range(1, n + 1)]
    cols += list(FEASIBILITY_COLUMNS)
    cols += EpisodeResult.flat_columns(n, exclude=_NOT_COLUMNS)
    return cols + list(PROVENANCE_COLUMNS)


# ---------------------------------------------------------------------------------------------
# Column types (for typed loading: pandas, polars)
_TYPES = {int: "int", float: "float", bool: "bool", str: "str"}
#: Columns of fixed names that are not EpisodeResult fields.
_FIXED_TYPES = {
    "episode": "int",
    "variant": "int",
    "variant_label": "str",
    "start_index": "int",
    "task_rows": "int",
    "draws": "int",
    "goal_query": "str",
    "problem_note": "str",
    "feasible": "str",
    "feasible_reason": "str",
    "feasible_ms": "float",
    "feasible_margin": "float",
    **dict.fromkeys(PROVENANCE_COLUMNS, "str"),
}
# Drawn parameters: start_pose_x.., goal_x.., goal_qw.., start_q1.., obstacleJ_type, and the
# obstacles' rangeable parameters (numbers: obstacleJ_radius, obstacleJ_center_x...).
_FLOAT_PATTERNS = (
    re.compile(r"start_pose_(x|y|z|qw|qx|qy|qz)"),
    re.compile(r"goal_(x|y|z|qw|qx|qy|qz)"),
    re.compile(r"start_q\d+"),
    re.compile(r"obstacle\d+_(?!type$)\w+"),
)
_OBSTACLE_TYPE = re.compile(r"obstacle\d+_type")


def _scalar_type(hint) -> str | None:
    """'int', 'float', 'bool' or 'str' of a field's type hint (``float | None``: 'float')."""
    if isinstance(hint, UnionType) or typing.get_origin(hint) is typing.Union:
        args = [a for a in typing.get_args(hint) if a is not NoneType]
        return _scalar_type(args[0]) if len(args) == 1 else None
    if typing.get_origin(hint) is typing.Literal:  # Outcome, Mode: strings
        kinds = {type(a) for a in typing.get_args(hint)}
        return _TYPES.get(kinds.pop()) if len(kinds) == 1 else None
    return _TYPES.get(hint)


@cache
def _result_types() -> dict[str, str]:
    """The type of every EpisodeResult column (dict and per-joint fields hold floats)."""
    hints = typing.get_type_hints(EpisodeResult)
    out = {}
    for f in fields(EpisodeResult):
        if "keys" in f.metadata or f.metadata.get("per_joint"):
            continue  # flattened: matched by name in column_type
        t = _scalar_type(hints[f.name])
        if t is not None:
            out[f.name] = t
    return out


@cache
def _planner_types() -> dict[str, str]:
    hints = typing.get_type_hints(PlannerSettings)
    out = {}
    for f in fields(PlannerSettings):
        t = _scalar_type(hints[f.name])
        if t is not None:
            out[f.name] = t
    return out


def column_type(name: str) -> str | None:
    """The type of the column ``name`` of a sweep's CSV: ``"int"``, ``"float"``, ``"bool"``
    or ``"str"``; None for a name that is no sweep column. Empty cells are missing values of
    any type."""
    if name in _FIXED_TYPES:
        return _FIXED_TYPES[name]
    if name in _result_types():
        return _result_types()[name]
    if name.startswith(_VARIANT_PREFIX) and name[len(_VARIANT_PREFIX) :] in _planner_types():
        return _planner_types()[name[len(_VARIANT_PREFIX) :]]
    if name.startswith("planner_step_us_") or re.fullmatch(r"final_q\d+", name):
        return "float"
    if _OBSTACLE_TYPE.fullmatch(name):
        return "str"
    if any(p.fullmatch(name) for p in _FLOAT_PATTERNS):
        return "float"
    return None


def column_types(header: Iterable[str]) -> dict[str, str]:
    """{column: type} for a CSV header (:func:`column_type`; a column it does not know, e.g.
    one added by hand, is ``"str"``)."""
    return {c: column_type(c) or "str" for c in header}


def feasibility_cells(answer=None, error: str | None = None) -> dict:
    """The :data:`FEASIBILITY_COLUMNS` cells of a row: from the oracle's answers down the
    ladder (a :class:`~apf_mj.global_planning.oracle.Ladder`; a single
    :class:`~apf_mj.global_planning.oracle.Feasibility` counts as a ladder of its margin), or,
    for a label that raised, an empty ``feasible`` with ``error`` as the reason."""
    if answer is None:
        return dict(zip(FEASIBILITY_COLUMNS, ("", error or "", "", "")))
    if hasattr(answer, "answers"):  # a Ladder
        a, margin, ms = answer.answer, answer.margin, answer.time_ms
    else:
        a, ms = answer, answer.time_ms
        margin = answer.margin if answer.feasible else None
    reason = a.reason if margin is None else f"{a.reason} (margin {margin:g} m)"
    return dict(zip(FEASIBILITY_COLUMNS, (a.answer, reason, ms, margin)))


def result_cells(result: EpisodeResult) -> dict:
    """An episode's result as the cells of its row (the metrics part of :func:`columns`)."""
    return result.flat(exclude=_NOT_COLUMNS)


def error_rows(sweep: Sweep, i: int, v: int, reason: str, **params) -> list[dict]:
    """The one row of a task that produced no episode (every row has its variant's label)."""
    return [
        {
            "episode": i,
            "variant": v,
            "variant_label": sweep.variant_label(v),
            "start_index": 0,
            "task_rows": 1,
            **params,
            "outcome": "error",
            "reason": reason,
        }
    ]
