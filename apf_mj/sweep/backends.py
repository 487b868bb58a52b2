"""Running a sweep's tasks: the task (problem ``i``, variant ``v``) that every backend runs, and
the backends, each a generator of (task, rows) as tasks complete, from a lazy iterator of tasks:
in this process (:func:`serial_backend`), on a local process pool (:func:`process_backend`) or on
Ray (:func:`ray_backend`).

A worker holds the sweep itself (handed over once, not re-read from a path that may have
changed), keyed by its fingerprint, with a collision checker, the scenes it compiled, one
validity checker per scene (for the rows' feasibility labels: :func:`_label`) and the labels it
computed (a problem's label is the same for every variant, so a worker labels each start once). A
task
that raises is an ``error`` row; a worker that dies loses only the task it was running, recorded
as an error row (:data:`~apf_mj.sweep.rows.WORKER_DIED`) that the next resume runs again. The
backends look :func:`run_task` up in this module when they run a task.
"""

from __future__ import annotations

import itertools
import os
import signal
import sys
from dataclasses import replace
from typing import Any

from ..errors import ApfMjError
from ..scenario import Scenario
from .file import Sweep
from .problems import _Checker, problem
from .rows import WORKER_DIED, error_rows, feasibility_cells, result_cells

__all__ = [
    "process_backend",
    "ray_backend",
    "run_task",
    "serial_backend",
]

_CACHE: dict[str, Any] = {}


def _install(sweep: Sweep) -> str:
    """Make ``sweep`` this process's current sweep; returns its fingerprint (the task key)."""
    key = sweep.fingerprint
    if _CACHE.get("key") != key:
        _CACHE.clear()
        _CACHE.update(key=key, sweep=sweep, checker=_Checker(sweep), scenes={})
    return key


def _scene_for(sc: Scenario):
    """Compile a scene once per distinct set of obstacles in this process."""
    from ..scene import build_scene

    key = _scene_key(sc)
    scenes = _CACHE.setdefault("scenes", {})
    if key not in scenes:
        if len(scenes) > 64:
            scenes.clear()
        scenes[key] = build_scene(sc)
    return scenes[key]


def _scene_key(sc: Scenario) -> str:
    return repr((sc.obstacles, sc.simulation))


def _ompl_installed() -> bool:
    """Whether OMPL's Python modules import (once per process)."""
    if "ompl" not in _CACHE:
        from ..global_planning.oracle import require_ompl

        try:
            require_ompl()
            _CACHE["ompl"] = True
        except ApfMjError:
            _CACHE["ompl"] = False
    return _CACHE["ompl"]


def _validity_checker(sc: Scenario, scene):
    """One validity checker per scene, with the base scenario's margin (the label's)."""
    from ..global_planning.validity import ValidityChecker
    from ..kinematics import Kinematics

    margin = _CACHE["sweep"].base.planner.ompl_margin
    key = _scene_key(sc)
    checkers = _CACHE.setdefault("checkers", {})
    if key not in checkers:
        if len(checkers) > 64:
            checkers.clear()
        checkers[key] = ValidityChecker(Kinematics(scene.model), sc.obstacles, margin=margin)
    return checkers[key]


def _label(i: int, k: int, sc: Scenario, scene, q0) -> dict:
    """The feasibility cells of problem ``i``'s start ``k`` (configuration ``q0``): the oracle's
    answer with the base scenario's ``ompl_budget``, ``ompl_seed`` and ``ompl_margin``, the same
    for every variant (computed once per worker and kept); empty without OMPL; a label that
    raises has an empty ``feasible`` and the error as its reason, never an error row."""
    if not _ompl_installed():
        return {}
    labels = _CACHE.setdefault("labels", {})
    if (i, k) in labels:
        return labels[(i, k)]
    from ..global_planning.oracle import solve

    base = _CACHE["sweep"].base.planner
    try:
        answer = solve(
            sc.robot_description,
            sc.goal,
            sc.obstacles,
            q0,
            budget=base.ompl_budget,
            seed=base.ompl_seed,
            checker=_validity_checker(sc, scene),
        )
        cells = feasibility_cells(answer)
    except Exception as exc:  # noqa: BLE001 - a label that fails is said, the row stays
        cells = feasibility_cells(error=f"{type(exc).__name__}: {exc}")
    if len(labels) > 4096:
        labels.clear()
    labels[(i, k)] = cells
    return cells


def run_task(key: str, i: int, v: int) -> list[dict]:
    """All rows of problem ``i`` under variant ``v`` (one per start configuration) of the sweep
    installed under ``key`` in this process."""
    from ..episode import run_episode

    if _CACHE.get("key") != key:
        raise ApfMjError("this worker holds another sweep than the task's (a bug)")
    sweep, checker = _CACHE["sweep"], _CACHE["checker"]
    try:
        sc, params = problem(sweep, i, checker)
        sc = replace(sc, planner=replace(sc.planner, **sweep.variants[v]))
        starts = sc.start_configurations() if sc.start.q is not None else None
        if starts is None:
            starts = checker.ik(sc.start.pose.matrix())
        scene = _scene_for(sc)
    except Exception as exc:  # noqa: BLE001 - a failed problem is a row, never a crash
        return error_rows(sweep, i, v, f"{type(exc).__name__}: {exc}")
    if len(starts) == 0:
        rows = error_rows(sweep, i, v, "the start pose has no IK solution", **params)
        rows[0]["outcome"] = "unreachable"
        return rows
    rows = []
    for k, q0 in enumerate(starts):
        row = {
            "episode": i,
            "variant": v,
            "variant_label": sweep.variant_label(v),
            "start_index": k,
            "task_rows": len(starts),
            **params,
            **{f"start_q{j + 1}": float(x) for j, x in enumerate(q0)},
            **_label(i, k, sc, scene, q0),
        }
        try:
            result, _ = run_episode(sc, q0, start_index=k, mode=sweep.mode, scene=scene)
            row.update(result_cells(result))
        except Exception as exc:  # noqa: BLE001
            row.update(outcome="error", reason=f"{type(exc).__name__}: {exc}")
        rows.append(row)
    return rows


def serial_backend(sweep: Sweep, tasks):
    """Yield (task, rows) for each task, run one after the other in this process."""
    key = _install(sweep)
    for t in tasks:
        yield t, run_task(key, *t)


def _init_worker(sweep: Sweep) -> None:
    """A pool worker: it ends with its parent (Linux: PR_SET_PDEATHSIG), leaves SIGINT to the
    parent (which stops the pool) and holds the sweep."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
        except (AttributeError, OSError):  # pragma: no cover - not glibc
            pass
        if os.getppid() == 1:  # the parent died before prctl took effect
            os._exit(1)
    _install(sweep)


def _stop_pool(pool) -> None:
    """End a process pool now: terminate its workers (they may be mid-episode)."""
    procs = list(getattr(pool, "_processes", {}).values())
    for p in procs:
        if p.is_alive():
            p.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.join(timeout=5)


def process_backend(sweep: Sweep, tasks, workers: int):
    """Yield (task, rows) as they complete, on a local process pool.

    When a worker dies the pool breaks and every task in flight fails with it. Those suspects
    are then run one by one, each in a process of its own, so only the task that kills its
    worker is lost (as an error row); the rest go on in a new pool. On any exit other than the
    end (an error, SIGINT, SIGTERM, the consumer closing the generator) the workers are
    terminated, never left running.
    """
    import concurrent.futures as cf
    import multiprocessing as mp

    ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    key = sweep.fingerprint
    tasks = iter(tasks)
    suspects: list = []
    exhausted = False

    def pool_of(n):
        return cf.ProcessPoolExecutor(
            max_workers=n, mp_context=ctx, initializer=_init_worker, initargs=(sweep,)
        )

    while not exhausted or suspects:
        pool = pool_of(workers)
        try:
            futures: dict = {}
            while True:
                while not exhausted and not suspects and len(futures) < 2 * workers:
                    t = next(tasks, None)
                    if t is None:
                        exhausted = True
                        break
                    futures[pool.submit(run_task, key, *t)] = t
                if not futures:
                    break
                done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
                for f in done:
                    t = futures.pop(f)
                    try:
                        rows = f.result()
                    except cf.process.BrokenProcessPool:
                        suspects.append(t)
                        continue
                    yield t, rows
            pool.shutdown(wait=True)
        except BaseException:
            _stop_pool(pool)
            raise
        while suspects:
            t = suspects.pop(0)
            alone = pool_of(1)
            try:
                rows = alone.submit(run_task, key, *t).result()
            except cf.process.BrokenProcessPool:
                rows = error_rows(sweep, *t, WORKER_DIED)
            except BaseException:
                _stop_pool(alone)
                raise
            alone.shutdown(wait=True)
            yield t, rows


def _ray_task(sweep: Sweep, i: int, v: int) -> list[dict]:
    return run_task(_install(sweep), i, v)


def _check_address(address: str, timeout: float = 10.0) -> None:
    """Fail fast on a Ray address that does not answer (ray.init would wait for minutes)."""
    import socket

    if address in ("auto", "local"):
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ApfMjError(f"--address: expected HOST:PORT (or ray://HOST:PORT), got {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ApfMjError(
            f"--address {address}: no Ray cluster answers there within {timeout:.0f} s ({exc}); "
            "start one with `ray start --head` or check the address"
        ) from None


def ray_backend(sweep: Sweep, tasks, workers: int, address: str | None):
    try:
        import ray
    except ImportError:
        raise ApfMjError("the Ray backend needs Ray: pip install 'apf-mj[ray]'") from None
    started = False
    if not ray.is_initialized():
        if address:
            _check_address(address)
        try:
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ApfMjError(f"Ray could not start or connect ({exc})") from None
        started = True
    try:
        remote = ray.remote(max_retries=1)(_ray_task)
        ref = ray.put(sweep)  # the sweep travels with the tasks, not as a path
        in_flight = {}
        queue = iter(tasks)
        for t in itertools.islice(queue, 4 * workers):
            in_flight[remote.remote(ref, *t)] = t
        while in_flight:
            done, _ = ray.wait(list(in_flight), num_returns=1)
            for r in done:
                t = in_flight.pop(r)
                try:
                    rows = ray.get(r)
                except Exception as exc:  # noqa: BLE001 - a lost task is an error row
                    rows = error_rows(sweep, *t, f"{WORKER_DIED} (Ray: {type(exc).__name__})")
                yield t, rows
                nxt = next(queue, None)
                if nxt is not None:
                    in_flight[remote.remote(ref, *nxt)] = nxt
    finally:
        if started:
            ray.shutdown()
