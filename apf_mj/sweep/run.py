"""Running a sweep into its results folder (resumable), and replaying one of its rows."""

from __future__ import annotations

import logging
import os
import signal
import sys
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from ..errors import ApfMjError
from ..readers.sweep import load_sweep
from .backends import Done, process_backend, ray_backend, serial_backend
from .file import Sweep
from .problems import problem
from .results import ALL_OUTCOMES, CSV_NAME, FORMAT, ResultsFolder
from .rows import PROVENANCE_COLUMNS, WORKER_DIED, columns, sweep_cells
from .sets import is_sweep_set, part_folder, record_set, sum_runs

if TYPE_CHECKING:
    from ..episode import Mode

__all__ = ["SweepRun", "SweepTerminated", "replay", "run_sweep", "run_sweep_set"]

log = logging.getLogger("apf_mj")


class SweepTerminated(BaseException):
    """The sweep was stopped by SIGTERM (like KeyboardInterrupt for SIGINT): the finished rows
    are kept and the same command resumes. Its ``run`` (as a KeyboardInterrupt's that stopped
    :func:`run_sweep`) is the :class:`SweepRun` of what was done, ``interrupted`` True."""

    run: SweepRun | None = None


@dataclass(frozen=True, eq=False)
class SweepRun(Mapping[str, Any]):
    """What a :func:`run_sweep` call did.

    It also reads as the dict ``run_sweep`` returned before (:attr:`summary`):
    ``run["tasks"]``, ``run["new_rows"]``, ``run["wall_time"]``, ``dict(run)``.

    Attributes:
        out: the results folder (a sweep set's: the set's, its parts in :attr:`parts`).
        csv: its ``episodes.csv`` (a set's: the parts' files, joined by ", ").
        tasks: the tasks (a problem and a variant each) this call ran; those a resumed run
            found done are :attr:`skipped`.
        skipped: the tasks already in the folder, not run again.
        rows_written: the rows this call appended to ``episodes.csv`` (a task writes one per
            start configuration, or an error row).
        wall_time: [s] the call took.
        workers: the worker processes (Ray: the workers it had).
        notes: what the results folder said about itself (logged as notes too).
        ray: on the Ray backend, the cluster's ``address``, ``nodes``, ``cpus``, ``workers`` and
            ``imports``; else None.
        interrupted: True when SIGINT or SIGTERM stopped the run (this SweepRun is then the
            ``run`` of the KeyboardInterrupt or :class:`SweepTerminated` raised; :attr:`tasks`
            counts the tasks that finished): the same call resumes.
        parts: a sweep set's runs, one per part (else empty).
    """

    out: Path
    csv: str
    tasks: int
    skipped: int
    rows_written: int
    wall_time: float
    workers: int | None
    notes: tuple[str, ...] = ()
    ray: dict | None = None
    interrupted: bool = False
    parts: tuple[SweepRun, ...] = ()

    @property
    def new_rows(self) -> int:
        """:attr:`rows_written` (its key in :attr:`summary`)."""
        return self.rows_written

    @property
    def summary(self) -> dict[str, Any]:
        """The figures as ``run_sweep`` returned them before: {"tasks", "new_rows", "skipped",
        "wall_time", "csv", "workers", "notes"} and on Ray "ray". (The statistics of the rows,
        per variant: :func:`apf_mj.report.write_report` of :attr:`out`.)"""
        d: dict[str, Any] = {
            "tasks": self.tasks,
            "new_rows": self.rows_written,
            "skipped": self.skipped,
            "wall_time": self.wall_time,
            "csv": self.csv,
            "workers": self.workers,
            "notes": list(self.notes),
        }
        if self.ray is not None:
            d["ray"] = self.ray
        return d

    def __getitem__(self, key: str) -> Any:
        return self.summary[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.summary)

    def __len__(self) -> int:
        return len(self.summary)


def _terminate(signum, frame):
    raise SweepTerminated(f"stopped by signal {signum}")


# complexity 16: the set dispatch, the resume, the worker count and the interrupted run (its
# SweepRun on the exception); options, backends and the SweepRun are helpers
def run_sweep(
    path: str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    episodes: int | None = None,
    backend: str = "process",
    address: str | None = None,
    progress: bool = True,
    retry_errors: bool = False,
    ray_ship_package: bool = False,
    seed: int | None = None,
) -> SweepRun:
    """Run (or resume) a sweep into the results folder ``out`` (a sweep set: each of its parts
    into ``out/<part name>``, :mod:`apf_mj.sweep.sets`): a :class:`SweepRun` of what it did.

    ``seed``: draw the problems with this seed instead of the file's (a held-out set of the
    same distribution; it is part of the definition, so it needs its own results folder).
    ``retry_errors``: run every task that ended as an ``error`` row again (tasks whose worker
    died are always run again). ``backend="ray"``: a local Ray, or the cluster at ``address``
    (``workers`` then defaults to the cluster's CPUs); ``ray_ship_package`` sends this apf_mj
    package to the Ray workers (:func:`~apf_mj.sweep.backends.ship_env`). The SweepRun also
    reads as the dict this returned before, {"tasks", "new_rows", "skipped", "wall_time",
    "csv", "workers", "notes"}, and on Ray "ray": the cluster's ``address``, ``nodes``,
    ``cpus``, ``workers`` and ``imports`` (node id: the folder its workers import apf_mj from).
    Raises ApfMjError on bad options, on a Ray worker that runs another apf-mj than this
    process, and on a folder that holds another sweep, is locked by another sweep, or cannot be
    written; SweepTerminated on SIGTERM (KeyboardInterrupt on SIGINT), whose ``run`` is the
    SweepRun of the tasks that finished (``interrupted`` True).
    """
    if is_sweep_set(path):  # several sweeps, one folder each (apf_mj.sweep.sets)
        return run_sweep_set(
            path,
            out,
            workers=workers,
            episodes=episodes,
            backend=backend,
            address=address,
            progress=progress,
            retry_errors=retry_errors,
            ray_ship_package=ray_ship_package,
            seed=seed,
        )
    sweep = load_sweep(path)
    if seed is not None:
        sweep = sweep.with_seed(seed)
    assert sweep.path is not None  # load_sweep records the file's path
    spath = str(Path(sweep.path).resolve())
    n = sweep.episodes if episodes is None else episodes
    _check_options(n, workers, backend, ray_ship_package)
    try:
        cols = columns(sweep)
    except (ValueError, ApfMjError) as exc:  # a sweep file that passed load_sweep but cannot draw
        raise ApfMjError(f"{sweep.path}: its problem 0 cannot be drawn ({exc})") from None
    labels = sweep.labels()
    nv = len(labels)
    cells = [sweep_cells(sweep, v) for v in range(nv)]  # every row of variant v has these
    definition = {"format": FORMAT, **sweep.definition(), "columns": cols}
    retry = frozenset({""} if retry_errors else {WORKER_DIED})
    main_thread = hasattr(signal, "SIGTERM") and _is_main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    t0 = time.perf_counter()
    bar = None
    ok = total = finished = todo = skipped = 0
    notes: list[str] = []
    requested = workers
    ray_info: dict = {}

    def result(tasks: int, interrupted: bool = False) -> SweepRun:
        return SweepRun(
            out=Path(out),
            csv=str(Path(out) / CSV_NAME),
            tasks=tasks,
            skipped=skipped,
            rows_written=total,
            wall_time=time.perf_counter() - t0,
            workers=workers,
            notes=tuple(notes),
            ray=ray_info if backend == "ray" else None,
            interrupted=interrupted,
        )

    try:
        provenance = {k: str(cells[0][k]) for k in PROVENANCE_COLUMNS}
        with ResultsFolder(
            out, cols, definition, labels, ALL_OUTCOMES, retry=retry, provenance=provenance
        ) as rf:
            for note in rf.notes:
                log.warning(note)
            rf.write_meta(
                n,
                {
                    "name": sweep.name,
                    "sweep": spath,
                    "seed": sweep.seed,
                    "mode": sweep.mode,
                    "apf_mj": definition["apf_mj"],
                },
            )
            done = rf.done
            skipped = done.count_below(n)
            todo = n * nv - skipped
            tasks = ((i, v) for i in range(n) for v in range(nv) if (i, v) not in done)
            cap = min(workers or os.cpu_count() or 1, max(todo, 1))
            if backend == "process":
                cap = min(cap, os.cpu_count() or 1)
            if workers is not None and cap < workers and todo > 0:
                log.warning(
                    f"--workers {workers}: using {cap} ({todo} task(s) to run, "
                    f"{os.cpu_count()} cores)"
                )
            workers = cap
            if backend == "ray" and address and requested is None and todo > 0:
                workers = None  # the cluster's CPUs (ray_backend), not this machine's
            bar = _bar(todo, progress)
            stream = _stream(
                sweep, tasks, workers, backend, address, todo, ray_ship_package, ray_info
            )
            try:
                for _t, rows in stream:
                    rf.append([{**r, **cells[int(r["variant"])]} for r in rows])
                    total += len(rows)
                    finished += 1
                    ok += sum(r.get("outcome") == "reached" for r in rows)
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(success=f"{ok / max(total, 1):.1%}")
            finally:
                close = getattr(stream, "close", None)
                if close is not None:
                    close()  # a generator backend stops its workers here
            notes = rf.notes
            if backend == "ray":
                workers = ray_info.get("workers", workers)
    except (SweepTerminated, KeyboardInterrupt) as exc:  # what was done, for the caller
        exc.run = result(finished, interrupted=True)  # type: ignore[union-attr]
        raise
    finally:
        if bar is not None:
            bar.close()
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
    return result(todo)


def run_sweep_set(path, out, **kw) -> SweepRun:
    """Run (or resume) every part of the sweep set ``path`` into ``out/<part name>``
    (:mod:`apf_mj.sweep.sets`); the summed figures of :func:`run_sweep` (``csv``: the parts'
    files; :attr:`SweepRun.parts`: each part's run). ``kw``: :func:`run_sweep`'s options, for
    every part."""
    out, parts = record_set(path, out)
    runs = [run_sweep(part["path"], part_folder(out, part["name"]), **kw) for part in parts]
    total = sum_runs([r.summary for r in runs])
    return SweepRun(
        out=Path(out),
        csv=total["csv"],
        tasks=total["tasks"],
        skipped=total["skipped"],
        rows_written=total["new_rows"],
        wall_time=total["wall_time"],
        workers=total["workers"],
        notes=tuple(total["notes"]),
        parts=tuple(runs),
    )


def _check_options(n, workers, backend: str, ray_ship_package: bool) -> None:
    """Refuse bad options of :func:`run_sweep` (ApfMjError, naming the option)."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ApfMjError(f"--episodes: expected a whole number >= 1, got {n!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)):
        raise ApfMjError(f"--workers: expected a whole number >= 1, got {workers!r}")
    if workers is not None and workers < 1:
        raise ApfMjError(f"--workers: expected a whole number >= 1, got {workers}")
    if backend not in ("process", "ray"):
        raise ApfMjError(f"--backend: expected 'process' or 'ray', got {backend!r}")
    if ray_ship_package and backend != "ray":
        raise ApfMjError("--ray-ship-package: only with --backend ray")


def _stream(
    sweep: Sweep, tasks, workers, backend: str, address, todo: int, ship: bool, stats: dict
) -> Iterator[Done]:
    """The finished tasks of ``tasks`` from the backend: Ray (``stats`` filled with the
    cluster's figures; nothing to reach when there is nothing ``todo``), a process pool, or
    this process for one worker."""
    if backend == "ray" and todo == 0:
        return iter(())  # nothing to run: no cluster to reach
    if backend == "ray":
        return ray_backend(sweep, tasks, workers, address, ship_package=ship, stats=stats)
    assert workers is not None  # None only for Ray (run_sweep)
    if workers > 1:
        return process_backend(sweep, tasks, workers)
    return serial_backend(sweep, tasks)


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _bar(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total, desc="episodes", unit="ep", file=sys.stderr, smoothing=0.05, disable=None
    )  # None: no bar when stderr is not a terminal (logs, CI)


def replay(path, episode: int, variant: int, start_index: int = 0):
    """Run one row of a sweep (a file, a shipped name, or a :class:`Sweep`, e.g. one with
    another seed) again, recorded: (scene, scenario, result, trajectory).

    Raises:
        ApfMjIndexError: a negative ``episode``, a ``variant`` or ``start_index`` the sweep
            has not.
    """
    from ..checks import check_index
    from ..episode import run_episode
    from ..robots.ik import ik_all
    from ..scene import build_scene

    sweep = path if isinstance(path, Sweep) else load_sweep(path)
    # any problem index draws a problem (a folder may hold more episodes than the file now)
    episode = check_index(episode, None, "episode", "problems")
    variant = check_index(variant, len(sweep.variants), "variant", "variants of the sweep")
    sc, _ = problem(sweep, episode)
    sc = replace(sc, planner=replace(sc.planner, **sweep.variants[variant]))
    starts = (
        sc.start_configurations()
        if sc.start.pose is None  # joint angles: q or q_list
        else ik_all(sc.start.pose.matrix(), sc.robot_description)
    )
    start_index = check_index(start_index, len(starts), "start_index", "starts of the episode")
    scene = build_scene(sc)
    mode = cast("Mode", sweep.mode)  # one of MODES: load_sweep checked it
    result, traj = run_episode(
        sc, starts[start_index], start_index=start_index, mode=mode, scene=scene, record=True
    )
    return scene, sc, result, traj
