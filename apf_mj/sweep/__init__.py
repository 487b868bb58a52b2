"""Scenario sweeps: randomised problems x a grid of planner variants, resumable, on a process pool
or on Ray.

A sweep file (TOML, see :ref:`sweeps`) names a base scenario and what varies. Problem ``i`` is
drawn from ``numpy.random.default_rng([seed, i])`` alone, so a sweep gives the same problems,
and the same rows, whatever the worker count or the backend. Every problem runs once per planner
variant (the cartesian product of ``[variants]``, or the ``[[variant]]`` list), so variants
compare row by row on the same problems.

Rows go to ``OUT/episodes.csv`` as tasks complete, one write per task; the results folder and
the rules that keep it exact under kills, torn writes, a full disk, a second writer or a
mismatched resume are :mod:`apf_mj.sweep.results`. Tasks are generated lazily (memory does not
grow with ``episodes``). An episode that raises becomes an ``error`` row; a worker that dies
loses only the task it was running, recorded as an error row that the next resume runs again.

One concept per module:

- :mod:`~apf_mj.sweep.file`: the sweep file (:class:`Sweep`, :func:`load_sweep` and its checks);
- :mod:`~apf_mj.sweep.problems`: drawing problem ``i`` (:func:`problem`) and checking it;
- :mod:`~apf_mj.sweep.rows`: the rows' key and columns (:func:`columns`, derived from
  :class:`~apf_mj.episode.EpisodeResult`), error rows;
- :mod:`~apf_mj.sweep.results`: the results folder (checked lines, fingerprint, lock, repair);
- :mod:`~apf_mj.sweep.backends`: running a task (:func:`run_task`) in this process, on a process
  pool or on Ray;
- :mod:`~apf_mj.sweep.run`: :func:`run_sweep` (resumable) and :func:`replay` (one row again);
- :mod:`~apf_mj.sweep.export`: the rows for analysis: :func:`export_sorted` (a sorted copy of
  ``episodes.csv``, which stays as it is) and :func:`read_episodes` (a typed pandas or polars
  data frame).
"""

from __future__ import annotations

from ..readers.sweep import BETWEEN, MAX_OFFSET, MAX_VARIANTS, load_sweep
from .backends import _check_address, run_task
from .export import export_sorted, read_episodes
from .file import ObstacleRanges, Range, Sweep
from .problems import problem
from .results import read_rows
from .rows import ROW_KEY, TIMING_COLUMNS, WORKER_DIED, column_types, columns, error_rows
from .run import SweepTerminated, replay, run_sweep

__all__ = [
    "BETWEEN",
    "MAX_OFFSET",
    "MAX_VARIANTS",
    "ROW_KEY",
    "TIMING_COLUMNS",
    "WORKER_DIED",
    "ObstacleRanges",
    "Range",
    "Sweep",
    "SweepTerminated",
    "_check_address",
    "column_types",
    "columns",
    "error_rows",
    "export_sorted",
    "load_sweep",
    "problem",
    "read_episodes",
    "read_rows",
    "replay",
    "run_sweep",
    "run_task",
]
