"""Running a sweep's tasks: the task (problem ``i``, variant ``v``) that every backend runs, and
the backends, each a generator of (task, rows) as tasks complete, from a lazy iterator of tasks:
in this process (:func:`serial_backend`), on a local process pool (:func:`process_backend`) or on
Ray (:func:`ray_backend`).

A worker holds the sweep itself (handed over once, not re-read from a path that may have
changed), keyed by its fingerprint, with a collision checker, the scenes it compiled, one
validity checker per scene (for the rows' feasibility labels: :func:`_label`) and the labels it
computed (a problem's label is the same for every variant, so a worker labels each start once). A
task that raises is an ``error`` row. A local worker runs :data:`BATCH_TASKS` tasks at a time
(:func:`run_tasks`: their episodes in lockstep, :mod:`apf_mj.episode.batch`); a worker that dies
makes its batch's tasks suspects, each then run alone (:func:`run_task`), so it loses only the task
that kills it, recorded as an error row (:data:`~apf_mj.sweep.rows.WORKER_DIED`) that the next
resume runs again. The backends look :func:`run_tasks` and :func:`run_task` up in this module when
they run a task.

On Ray the tasks are self-contained: each carries the pickled sweep (with its parsed base
scenario; robots and obstacles are built from their descriptions, no model or mesh file is
read), so a worker reads no file of the driver's and may run on any node. The code is the
worker's own: every task carries the driver's :func:`code_identity` (apf-mj's version, a digest
of its sources, the versions of numpy, MuJoCo, numba, OMPL and ruckig), and a worker that
differs, or cannot import apf_mj, stops the sweep with a message naming the node;
:func:`ship_env` sends the driver's package instead.
"""

from __future__ import annotations

import itertools
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import replace
from typing import Any

from ..errors import ApfMjError
from ..scenario import Scenario
from .file import Sweep
from .problems import _Checker, problem
from .rows import WORKER_DIED, error_rows, feasibility_cells, result_cells

#: One task of a sweep: (episode, variant).
Task = tuple[int, int]
#: What a backend yields as each task completes: the task and its rows.
Done = tuple[Task, list[dict]]

__all__ = [
    "IDENTITY_KEYS",
    "code_identity",
    "process_backend",
    "ray_backend",
    "run_task",
    "run_tasks",
    "serial_backend",
    "ship_env",
]

log = logging.getLogger("apf_mj")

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
    """What a scene depends on: the obstacles, which of them move (mocap bodies), whether the
    goal moves (a marker) and the simulation settings; not the paths, which the episode
    follows itself."""
    moving = tuple(p is not None for p in sc.obstacle_paths)
    return repr((sc.obstacles, moving, sc.goal_path is not None, sc.simulation))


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


def _validity_checker(sc: Scenario, scene, margin: float | None = None):
    """One validity checker per scene and margin (default: the base scenario's)."""
    from ..global_planning.validity import ValidityChecker
    from ..kinematics import Kinematics

    if margin is None:
        margin = _CACHE["sweep"].base.planner.ompl_margin
    key = (_scene_key(sc), float(margin))
    checkers = _CACHE.setdefault("checkers", {})
    if key not in checkers:
        if len(checkers) > 64:
            checkers.clear()
        checkers[key] = ValidityChecker(
            Kinematics(scene.model, sc.robot_description),
            sc.obstacles,
            margin=margin,
            floor_height=sc.planner.floor_height,
        )
    return checkers[key]


def _label(i: int, k: int, sc: Scenario, scene, q0) -> dict:
    """The feasibility cells of problem ``i``'s start ``k`` (configuration ``q0``): the oracle's
    answers down the clearance ladder (:data:`~apf_mj.global_planning.oracle.LADDER`: 2 cm,
    1 cm, 5 mm, with the base scenario's ``ompl_budget``, ``ompl_seed``, ``ompl_goal_margin``
    and ``ompl_goal_radius``), the same for every variant (computed once per worker and kept);
    empty without OMPL; a label that raises has an empty ``feasible`` and the error as its
    reason, never an error row."""
    if not _CACHE["sweep"].oracle or not _ompl_installed():  # (the sweep key oracle = false)
        return {}
    if sc.moving:  # the oracle plans among standing obstacles: no label for a moving scene
        return feasibility_cells(error="a moving scene: the oracle answers for standing obstacles")
    labels = _CACHE.setdefault("labels", {})
    if (i, k) in labels:
        return labels[(i, k)]
    from ..global_planning.oracle import solve_ladder

    base = _CACHE["sweep"].base.planner
    try:
        ladder = solve_ladder(
            sc.robot_description,
            sc.goal,
            sc.obstacles,
            q0,
            budget=base.ompl_budget,
            seed=base.ompl_seed,
            checkers=lambda m: _validity_checker(sc, scene, m),
            goal_margin=base.ompl_goal_margin,
            goal_radius=base.ompl_goal_radius,
        )
        cells = feasibility_cells(ladder)
    except Exception as exc:  # noqa: BLE001 - a label that fails is said, the row stays
        cells = feasibility_cells(error=f"{type(exc).__name__}: {exc}")
    if len(labels) > 4096:
        labels.clear()
    labels[(i, k)] = cells
    return cells


def run_task(key: str, i: int, v: int) -> list[dict]:
    """All rows of problem ``i`` under variant ``v`` (one per start configuration) of the sweep
    installed under ``key`` in this process."""
    return run_tasks(key, [(i, v)])[0]


#: Tasks a local worker runs at once, their episodes in lockstep (:mod:`apf_mj.episode.batch`).
BATCH_TASKS = 16


def run_tasks(key: str, tasks: list[Task]) -> list[list[dict]]:
    """The rows of each of ``tasks`` (problem, variant) of the sweep installed under ``key``,
    in order. Their episodes run in lockstep, a batch per scene and variant, where the lockstep
    takes them (physics, standing scenes: :func:`apf_mj.episode.batch.can_lockstep`), else one
    by one; the rows are the same either way (tests/test_lockstep.py)."""
    if _CACHE.get("key") != key:
        raise ApfMjError("this worker holds another sweep than the task's (a bug)")
    out: list[list[dict]] = []
    pending: list[tuple[dict, Any, Any]] = []  # (row, episode, q0), one per start
    for i, v in tasks:
        rows = _task_rows(i, v, pending)
        out.append(rows)
    _run_pending(pending)
    return out


def _task_rows(i: int, v: int, pending: list) -> list[dict]:
    """Task (i, v)'s rows before their episodes run (their episodes appended to ``pending``),
    or its error rows."""
    from ..episode import Episode

    sweep, checker = _CACHE["sweep"], _CACHE["checker"]
    try:
        sc, params = problem(sweep, i, checker)
        sc = replace(sc, planner=replace(sc.planner, **sweep.variants[v]))
        starts = (
            sc.start_configurations()  # joint angles: q or q_list
            if sc.start.pose is None
            else checker.ik(sc.start.pose.matrix())
        )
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
            ep = Episode(sc, start_index=k, mode=sweep.mode, scene=scene)
            pending.append((row, ep, q0))
        except Exception as exc:  # noqa: BLE001
            row.update(outcome="error", reason=f"{type(exc).__name__}: {exc}")
        rows.append(row)
    return rows


def _run_pending(pending: list) -> None:
    """Run the episodes of ``pending`` and fill their rows: in lockstep per scene (the scene
    object) where they can, else one by one; an episode that raises is an error row."""
    from ..episode.batch import can_lockstep, run_lockstep

    groups: dict[int, list] = {}
    for item in pending:
        _, ep, _ = item
        if can_lockstep(ep):
            groups.setdefault(id(ep.scene), []).append(item)
        else:
            _run_one(item)
    for items in groups.values():
        try:
            results = run_lockstep([ep for _, ep, _ in items], [q0 for _, _, q0 in items])
        except Exception as exc:  # noqa: BLE001 - find the episode that raises: one by one
            log.warning(f"lockstep: {type(exc).__name__}: {exc}; running its episodes one by one")
            for row, ep, q0 in items:
                again = type(ep)(
                    ep.scenario, start_index=ep.start_index, mode=ep.mode, scene=ep.scene
                )
                _run_one((row, again, q0))
            continue
        for (row, _, _), result in zip(items, results):
            row.update(result_cells(result))


def _run_one(item) -> None:
    row, ep, q0 = item
    try:
        result, _ = ep.run(q0)
        row.update(result_cells(result))
    except Exception as exc:  # noqa: BLE001
        row.update(outcome="error", reason=f"{type(exc).__name__}: {exc}")


def serial_backend(sweep: Sweep, tasks: Iterable[Task]) -> Iterator[Done]:
    """Yield (task, rows) for each task, run one after the other in this process."""
    key = _install(sweep)
    it = iter(tasks)
    while chunk := list(itertools.islice(it, BATCH_TASKS)):
        yield from zip(chunk, run_tasks(key, chunk))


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


# complexity 14: one pool loop with its two recoveries (a dead worker's suspects, any exit);
# split, the pool's lifetime would span functions.
def process_backend(sweep: Sweep, tasks: Iterable[Task], workers: int) -> Iterator[Done]:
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
    queue = iter(tasks)
    suspects: list[Task] = []
    exhausted = False

    def pool_of(n):
        return cf.ProcessPoolExecutor(
            max_workers=n, mp_context=ctx, initializer=_init_worker, initargs=(sweep,)
        )

    while not exhausted or suspects:
        pool = pool_of(workers)
        try:
            futures: dict[Any, list[Task]] = {}
            while True:
                while not exhausted and not suspects and len(futures) < 2 * workers:
                    chunk = list(itertools.islice(queue, BATCH_TASKS))
                    if len(chunk) < BATCH_TASKS:
                        exhausted = True
                    if not chunk:
                        break
                    futures[pool.submit(run_tasks, key, chunk)] = chunk
                if not futures:
                    break
                done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
                for f in done:
                    chunk = futures.pop(f)
                    try:
                        answers = f.result()
                    except cf.process.BrokenProcessPool:
                        suspects.extend(chunk)
                        continue
                    yield from zip(chunk, answers)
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


# ---------------------------------------------------------------------------------------------
# Ray: the tasks carry everything a worker needs (the pickled sweep: its base scenario, ranges
# and variants), so no worker reads a file of the driver's; the code is the workers' own
# apf-mj, checked against the driver's in every task, or this driver's package shipped to them
# as a runtime_env (``ship_package``, ``--ray-ship-package``).

#: What a Ray worker must share with the driver for its rows to be the sweep's (a local run's):
#: apf-mj's version and a digest of its Python sources, and the versions of the libraries that
#: compute the rows ("none": not installed; without OMPL the feasibility labels are empty).
IDENTITY_KEYS = ("apf_mj", "digest", "numpy", "mujoco", "numba", "ompl", "ruckig")
_IDENTITY: dict[str, str] = {}


def code_identity() -> dict[str, str]:
    """What this process runs: ``apf_mj`` (the version), ``digest`` (SHA-256, 16 hex digits,
    over the relative path and the bytes of every ``.py`` file of the imported ``apf_mj``
    package, the package data aside), the installed versions of ``numpy``, ``mujoco``,
    ``numba``, ``ompl`` and ``ruckig`` ("none" where missing), and where it runs: ``path`` (the
    package's folder) and ``host``. Computed once per process."""
    if not _IDENTITY:
        import hashlib
        import socket
        from importlib import metadata
        from pathlib import Path

        from .. import __version__

        root = Path(__file__).resolve().parent.parent
        h = hashlib.sha256()
        for f in sorted(root.rglob("*.py")):
            rel = f.relative_to(root).as_posix()
            if rel.startswith("_data/"):
                continue
            h.update(rel.encode() + b"\0" + f.read_bytes() + b"\0")
        found = {"apf_mj": __version__, "digest": h.hexdigest()[:16]}
        for dist in IDENTITY_KEYS[2:]:
            try:
                found[dist] = metadata.version(dist)
            except metadata.PackageNotFoundError:
                found[dist] = "none"
        _IDENTITY.update(found, path=str(root), host=socket.gethostname())
    return dict(_IDENTITY)


def ship_env() -> dict:
    """The Ray ``runtime_env`` of ``--ray-ship-package``: this driver's ``apf_mj`` package
    folder as a ``py_modules`` entry (its bytecode and numba caches left out). The workers import
    it before an installed apf-mj; its dependencies (numpy, MuJoCo, numba, ...) must be on the
    nodes."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    return {"py_modules": [str(root)], "excludes": ["__pycache__/", "*.pyc", "*.nbi", "*.nbc"]}


def _task_function():
    """The function every Ray task runs. It is made here, as a nested function, so that Ray
    (cloudpickle) ships it by value: it needs only the standard library to start, so a worker
    that cannot import apf_mj, or imports another apf-mj than the driver's, answers with what it
    has ({"mismatch": its code_identity() or None, ...}) instead of failing to unpickle the
    task. The sweep arrives as pickled bytes, unpickled once per worker process after the
    check; a task's answer is {"rows": [...], "node": ..., "path": ...}."""

    def apf_mj_sweep_task(expected: dict, key: str, blob: bytes, i: int, v: int) -> dict:
        import socket
        import sys

        found = None
        try:
            import apf_mj

            found = getattr(apf_mj, "__file__", None)
            from apf_mj.sweep import backends

            mine = backends.code_identity()
        except Exception as exc:  # noqa: BLE001 - said to the driver, which stops the sweep
            return {
                "mismatch": None,
                "error": f"{type(exc).__name__}: {exc}",
                "found": found,
                "host": socket.gethostname(),
                "python": sys.executable,
            }
        if any(mine.get(k) != x for k, x in expected.items()):
            return {"mismatch": mine, "host": mine.get("host"), "python": sys.executable}
        return backends._ray_run(key, blob, i, v)

    return apf_mj_sweep_task


def _ray_run(key: str, blob: bytes, i: int, v: int) -> dict:
    """A Ray task in a worker that runs the driver's apf-mj: the sweep (pickled ``blob``, the
    driver's fingerprint ``key``) installed once per process, then :func:`run_task`."""
    import pickle

    import ray

    if _CACHE.get("ray_key") != key:
        _install(pickle.loads(blob))
        _CACHE["ray_key"] = key
    node = ray.get_runtime_context().get_node_id()
    return {"rows": run_task(_CACHE["key"], i, v), "node": node, "path": _IDENTITY["path"]}


def _mismatch(answer: dict, mine: dict, ship_package: bool) -> ApfMjError:
    """The error that stops a sweep whose Ray worker runs other code than the driver."""
    hint = (
        f"install the same apf-mj ({mine['apf_mj']}, the same build) and libraries on every "
        "node as on this driver (pip install the same wheel; docs/sweeps.md, 'Sweeps on a "
        "cluster'), or "
        "pass --ray-ship-package to send this driver's apf_mj package with the tasks"
    )
    if ship_package:
        hint = (
            "with --ray-ship-package: the workers import another apf_mj before the shipped one "
            "(a folder early on their sys.path, e.g. the driver's current folder: run the sweep "
            "from another folder), or a library differs; else " + hint
        )
    where = f"on {answer.get('host', '?')} ({answer.get('python', '?')})"
    theirs = answer.get("mismatch")
    if theirs is None:
        found = answer.get("found")
        what = "cannot import apf_mj" if found is None else f"imports another apf_mj ({found})"
        return ApfMjError(
            f"a Ray worker {where} {what} and cannot run this driver's tasks "
            f"({answer.get('error')}): {hint}"
        )
    diff = ", ".join(
        f"{k} {theirs.get(k)} (this driver: {mine[k]})"
        for k in IDENTITY_KEYS
        if theirs.get(k) != mine[k]
    )
    return ApfMjError(
        f"a Ray worker {where} runs other code than this driver: {diff}; it imports apf_mj "
        f"from {theirs.get('path')}, this driver from {mine['path']}: {hint}"
    )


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


#: Longest waits [s] for ``ray.init``: to connect to ``--address`` (an address that answers the
#: reachability check can still hang it for minutes, when Ray rewrites 127.0.0.1 to another
#: interface of this machine) and to start a local Ray. ``APF_MJ_RAY_TIMEOUT`` (seconds) sets both.
RAY_CONNECT_TIMEOUT = 60.0
RAY_START_TIMEOUT = 120.0
_RAY_TIMEOUT_ENV = "APF_MJ_RAY_TIMEOUT"


def ray_init_timeout(address: str | None) -> float:
    """How long ``ray.init`` may take [s]: ``APF_MJ_RAY_TIMEOUT``, else
    :data:`RAY_CONNECT_TIMEOUT` with an address, :data:`RAY_START_TIMEOUT` without."""
    raw = os.environ.get(_RAY_TIMEOUT_ENV, "").strip()
    if raw:
        try:
            value = float(raw)
        except ValueError:
            value = float("nan")
        if not 0 < value <= 86400:  # also NaN
            raise ApfMjError(f"{_RAY_TIMEOUT_ENV}: expected seconds in (0, 86400], got {raw!r}")
        return value
    return RAY_CONNECT_TIMEOUT if address else RAY_START_TIMEOUT


class _RayInitLog(logging.Filter):
    """Drops Ray's warning that a ray.init outside the main thread sets no SIGTERM handler (the
    sweep's own handler stays: SIGTERM still stops it with its resume message), and keeps the
    address Ray says it connects to (``tried``: it may differ from the one given)."""

    def __init__(self) -> None:
        super().__init__()
        self.tried: str | None = None

    def filter(self, record: logging.LogRecord) -> bool:
        text = str(record.msg)
        if "not the main thread" in text:
            return False
        if "Connecting to existing Ray cluster at address" in text:
            self.tried = record.getMessage().rpartition("address:")[2].strip(" .") or None
        return True


#: Set once this process's Ray is shut down: the threads that ran ``ray.init`` may end.
_RAY_INIT_RELEASE: list[threading.Event] = []


def _ray_init_within(ray, timeout: float, where: str | None, **kwargs) -> None:
    """``ray.init(**kwargs)``, given up after ``timeout`` seconds: it runs in a daemon thread
    that this thread waits for, so Ctrl-C acts at once too (a hung ``ray.init`` waits in C++,
    where the main thread's signal handlers would not run). ``where``: the address (None: a
    local Ray), for the message.

    The thread outlives a successful ``ray.init`` until :func:`_release_ray_init` (after
    ``ray.shutdown``): the processes of a local Ray die with the thread that started them
    (Ray starts them with PR_SET_PDEATHSIG, which follows the thread, not the process).

    Raises:
        ApfMjError: the bound passed (one line naming the address and the bound).
    """
    outcome: dict[str, BaseException] = {}
    finished = threading.Event()
    release = threading.Event()

    def init() -> None:
        try:
            ray.init(**kwargs)
        except BaseException as exc:  # noqa: BLE001 - handed to the waiting thread
            outcome["error"] = exc
            return
        finally:
            finished.set()
        release.wait()  # Ray's processes live as long as this thread

    seen = _RayInitLog()
    ray_log = logging.getLogger("ray._private.worker")
    ray_log.addFilter(seen)
    try:
        threading.Thread(target=init, name="apf-mj ray.init", daemon=True).start()
        # Short waits: this thread runs a signal's handler (Ctrl-C) within 0.25 s, even when
        # the signal went to another thread.
        deadline = time.monotonic() + timeout
        while not finished.is_set() and time.monotonic() < deadline:
            finished.wait(min(0.25, max(deadline - time.monotonic(), 0.0)))
    finally:
        ray_log.removeFilter(seen)
    if not finished.is_set():
        raise ApfMjError(_ray_timeout_message(where, timeout, seen.tried))
    if "error" in outcome:
        raise outcome["error"]
    _RAY_INIT_RELEASE.append(release)


def _release_ray_init() -> None:
    """Let the threads that ran ``ray.init`` end (Ray is shut down)."""
    while _RAY_INIT_RELEASE:
        _RAY_INIT_RELEASE.pop().set()


def _ray_timeout_message(address: str | None, timeout: float, tried: str | None = None) -> str:
    longer = f"set {_RAY_TIMEOUT_ENV}=SECONDS to wait longer"
    if not address:
        return f"a local Ray did not start within {timeout:g} s ({longer})"
    host = address.removeprefix("ray://").rpartition(":")[0].strip("[]")
    if tried and tried.rpartition(":")[0].strip("[]") != host:
        rewritten = f"Ray rewrote it to {tried}"
    else:
        rewritten = "Ray may have rewritten it to another interface of this machine"
    return (
        f"--address {address}: Ray did not connect within {timeout:g} s (the address answers, "
        f"but ray.init hangs: {rewritten}; give the address that `ray start --head` printed, "
        f"or check `ray status` on the head node; {longer})"
    )


def _ray_start(ray, workers: int | None, address: str | None, ship_package: bool) -> bool:
    """Start or connect Ray unless this process is connected; whether this call started it.
    ``ray.init`` gets :func:`ray_init_timeout` seconds (:func:`_ray_init_within`)."""
    # Ray takes folders per job only
    env: dict[str, Any] = {"runtime_env": ship_env()} if ship_package else {}
    if ray.is_initialized():
        if ship_package:
            raise ApfMjError(
                "--ray-ship-package: Ray is already initialized in this process; pass "
                "runtime_env=apf_mj.sweep.backends.ship_env() to its ray.init instead"
            )
        return False
    timeout = ray_init_timeout(address)
    if address:
        _check_address(address, timeout=min(10.0, timeout))
    try:
        if address:
            _ray_init_within(ray, timeout, address, address=address, log_to_driver=False, **env)
        else:
            _ray_init_within(
                ray,
                timeout,
                None,
                num_cpus=workers or os.cpu_count() or 1,
                include_dashboard=False,
                log_to_driver=False,
                **env,
            )
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise ApfMjError(f"Ray could not start or connect ({exc})") from None
    return True


def _ray_cluster(ray, workers, address, ship_package: bool, stats) -> tuple[int, dict]:
    """The tasks to run at once (``workers``, else the cluster's CPUs) and the node -> import
    folder map, both also in ``stats``; logs the cluster."""
    cpus = float(ray.cluster_resources().get("CPU", 0))
    nodes = sum(1 for n in ray.nodes() if n.get("Alive"))
    if workers is None:
        workers = max(1, int(cpus))
        if cpus < 1:
            log.warning(
                "the Ray cluster offers no CPU yet: 1 task at a time; an autoscaling "
                "cluster grows with the demand: pass --workers N to ask for N CPUs"
            )
    info = stats if stats is not None else {}
    imports: dict[str, str] = {}
    info.update(
        address=address or "local", nodes=nodes, cpus=cpus, workers=workers, imports=imports
    )
    log.info(
        f"Ray ({address or 'local'}): {nodes} node(s), {cpus:g} CPUs, up to {workers} "
        f"task(s) at once{', shipping apf_mj' if ship_package else ''}"
    )
    return workers, imports


def _ray_answer(ray, ref, sweep: Sweep, t: Task) -> dict:
    """A finished Ray task's answer; a task that raised or was lost is its error rows."""
    try:
        return ray.get(ref)
    except ray.exceptions.RuntimeEnvSetupError as exc:
        raise ApfMjError(f"Ray could not set up the workers' runtime_env ({exc})") from None
    except ray.exceptions.RayTaskError as exc:  # raised in the task: not a death
        cause = exc.cause if exc.cause is not None else exc
        return {"rows": error_rows(sweep, *t, f"{type(cause).__name__}: {cause}")}
    except Exception as exc:  # noqa: BLE001 - a lost task is an error row
        return {"rows": error_rows(sweep, *t, f"{WORKER_DIED} (Ray: {type(exc).__name__})")}


def ray_backend(
    sweep: Sweep,
    tasks: Iterable[Task],
    workers: int | None,
    address: str | None,
    *,
    ship_package: bool = False,
    stats: dict | None = None,
) -> Iterator[Done]:
    """Yield (task, rows) as they complete, on Ray: a local Ray of ``workers`` CPUs, the
    cluster at ``address`` or the Ray this process is already connected to.

    At most ``workers`` tasks run at once (``4 * workers`` are in flight); None: the cluster's
    CPUs when the sweep starts (an autoscaling cluster grows with the demand, so give it
    ``workers``). The tasks carry the pickled sweep (put once in the object store) and the
    driver's :func:`code_identity`: a worker that runs another apf-mj, or none, stops the sweep
    with an :class:`~apf_mj.errors.ApfMjError` that says which node and what differs (the rows
    done are kept). ``ship_package``: send this driver's ``apf_mj`` package to the workers as the
    job's runtime_env (:func:`ship_env`; only when this call starts or connects Ray). A task
    whose worker or node dies (after Ray's one retry) is an error row
    (:data:`~apf_mj.sweep.rows.WORKER_DIED`) that the next resume runs again; one that raises
    in the task (not in an episode: those are rows already) is an error row with its message.
    ``stats`` (a dict) receives ``address``, ``nodes``, ``cpus``, ``workers`` and ``imports``
    (node id: the folder its workers import apf_mj from).
    """
    import pickle

    try:
        import ray
    except ImportError:
        raise ApfMjError("the Ray backend needs Ray: pip install 'apf-mj[ray]'") from None
    started = _ray_start(ray, workers, address, ship_package)
    in_flight: dict[Any, Task] = {}
    try:
        workers, imports = _ray_cluster(ray, workers, address, ship_package, stats)
        remote = ray.remote(max_retries=1)(_task_function())
        mine = code_identity()
        expected = {k: mine[k] for k in IDENTITY_KEYS}
        key = sweep.fingerprint
        blob = ray.put(pickle.dumps(sweep, protocol=pickle.HIGHEST_PROTOCOL))
        queue = iter(tasks)

        def submit(t) -> None:
            in_flight[remote.remote(expected, key, blob, *t)] = t

        for t in itertools.islice(queue, 4 * workers):
            submit(t)
        while in_flight:
            done, _ = ray.wait(list(in_flight), num_returns=1)
            for r in done:
                t = in_flight.pop(r)
                answer = _ray_answer(ray, r, sweep, t)
                if "rows" not in answer:
                    raise _mismatch(answer, mine, ship_package)
                if answer.get("node") is not None and answer["node"] not in imports:
                    imports[answer["node"]] = answer["path"]
                    log.debug(f"Ray node {answer['node']} imports apf_mj from {answer['path']}")
                yield t, answer["rows"]
                nxt = next(queue, None)
                if nxt is not None:
                    submit(nxt)
    finally:
        if started:
            ray.shutdown()  # the job ends: Ray stops its tasks
            _release_ray_init()
        else:
            for r in in_flight:
                try:
                    ray.cancel(r, force=True)
                except Exception:  # noqa: BLE001, S110 - a task that already ended
                    pass
