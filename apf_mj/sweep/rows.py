"""What a sweep's rows hold: their key, their columns, the rows of a task.

The columns are fixed by the sweep, whatever the rows: the task's keys, the problem's drawn
parameters (:func:`~apf_mj.sweep.problems.problem`), the start configuration, the problem's
feasibility label (:data:`FEASIBILITY_COLUMNS`), then every field of
:class:`~apf_mj.episode.EpisodeResult` flattened by its ``flat_columns`` (``planner_step_us``
as ``planner_step_us_p50``..., ``final_q`` as ``final_q1..n``), less the fields that the row
says by its keys.

The feasibility label is the oracle's answer (:func:`~apf_mj.global_planning.oracle.solve`) for
the row's start configuration and the problem's goal and obstacles, with the *base* scenario's
``ompl_budget``, ``ompl_seed`` and ``ompl_margin``: a property of the problem, the same for every
variant. Its cells are empty where OMPL is not installed; a label that raised has an empty
``feasible`` and the error as ``feasible_reason``.
"""

from __future__ import annotations

from ..episode import STEP_TIME_KEYS, EpisodeResult
from .file import Sweep
from .problems import problem

__all__ = [
    "FEASIBILITY_COLUMNS",
    "ROW_KEY",
    "TIMING_COLUMNS",
    "WORKER_DIED",
    "columns",
    "error_rows",
    "feasibility_cells",
    "result_cells",
]

ROW_KEY = ("episode", "variant", "start_index")
# The reason of an error row whose worker died; the next resume runs such tasks again.
WORKER_DIED = "the worker process died"
#: The problem's feasibility label (the oracle's answer, reason and query time [ms]).
FEASIBILITY_COLUMNS = ("feasible", "feasible_reason", "feasible_ms")
# Columns that measure the machine, not the episode: they differ between runs of the same row.
TIMING_COLUMNS = (*(f"planner_step_us_{k}" for k in STEP_TIME_KEYS), "wall_time", "feasible_ms")
# EpisodeResult fields that are no columns: the row's keys and start_q1..n say them.
_NOT_COLUMNS = ("start_q", "scenario", "start_index", "mode")


def columns(sweep: Sweep) -> list[str]:
    """The CSV header: keys, parameters, metrics (fixed by the sweep, whatever the rows)."""
    sc, params = problem(sweep, 0)
    n = sc.robot_description.njoints
    cols = ["episode", "variant", "variant_label", "start_index", "task_rows"]
    cols += list(params) + [f"start_q{j}" for j in range(1, n + 1)]
    cols += list(FEASIBILITY_COLUMNS)
    return cols + EpisodeResult.flat_columns(n, exclude=_NOT_COLUMNS)


def feasibility_cells(answer=None, error: str | None = None) -> dict:
    """The :data:`FEASIBILITY_COLUMNS` cells of a row: from the oracle's ``answer`` (a
    :class:`~apf_mj.global_planning.oracle.Feasibility`), or, for a label that raised, an empty
    ``feasible`` with ``error`` as the reason."""
    if answer is None:
        return dict(zip(FEASIBILITY_COLUMNS, ("", error or "", "")))
    return dict(zip(FEASIBILITY_COLUMNS, (answer.answer, answer.reason, answer.time_ms)))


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
