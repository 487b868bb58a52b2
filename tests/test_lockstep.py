"""The lockstep engine (apf_mj.episode.batch): a sweep's rows are the single-episode engine's,
timing columns aside, on the shipped sweeps' first problems; and the lockstep really ran."""

from __future__ import annotations

import pytest

from apf_mj import load_scenario
from apf_mj.episode import Episode
from apf_mj.episode import batch as batch_mod
from apf_mj.planners.compiled import PlannerStack
from apf_mj.resources import SCENARIO_DIR
from apf_mj.scene import build_scene
from apf_mj.sweep import backends, load_sweep
from apf_mj.sweep.rows import TIMING_COLUMNS

SWEEPS_FAST = ["sweep_gantry"]
SWEEPS_ALL = sorted(  # the sweep sets (a "parts" list) aside: their parts are listed themselves
    p.stem
    for p in SCENARIO_DIR.glob("sweep_*.toml")
    if not any(line.startswith("parts") for line in p.read_text().splitlines())
)


def _rows(sweep, tasks, *, lockstep: bool, monkeypatch) -> tuple[list[dict], dict]:
    monkeypatch.setattr(backends, "_ompl_installed", lambda: False)  # no labels: not compared
    calls = {"n": 0, "stack": 0}
    real = batch_mod._Lockstep.step

    def counted(self, *args):
        calls["n"] += 1
        return real(self, *args)

    monkeypatch.setattr(batch_mod._Lockstep, "step", counted)
    real_stack = PlannerStack.step

    def stacked(self, rows):
        calls["stack"] += 1
        return real_stack(self, rows)

    calls["stack"] = 0
    monkeypatch.setattr(PlannerStack, "step", stacked)
    if not lockstep:
        monkeypatch.setattr(batch_mod, "can_lockstep", lambda ep: False)
    backends._CACHE.clear()
    key = backends._install(sweep)
    out = [row for rows in backends.run_tasks(key, tasks) for row in rows]
    monkeypatch.undo()
    if not lockstep:
        assert calls["n"] == calls["stack"] == 0
    return out, calls


def _compare(name: str, problems: int, monkeypatch) -> int:
    sweep = load_sweep(SCENARIO_DIR / f"{name}.toml")
    tasks = [(i, v) for i in range(problems) for v in range(len(sweep.variants))]
    single, _ = _rows(sweep, tasks, lockstep=False, monkeypatch=monkeypatch)
    locked, calls = _rows(sweep, tasks, lockstep=True, monkeypatch=monkeypatch)
    assert len(single) == len(locked) > 0
    for a, b in zip(single, locked):
        a = {k: v for k, v in a.items() if k not in TIMING_COLUMNS}
        b = {k: v for k, v in b.items() if k not in TIMING_COLUMNS}
        assert a == b, {k: (a[k], b.get(k)) for k in a if a[k] != b.get(k)}
    return calls


@pytest.mark.parametrize("name", SWEEPS_FAST)
def test_lockstep_rows_equal_the_single_engine(name, monkeypatch):
    calls = _compare(name, 2, monkeypatch)
    # the rows came from the lockstep (and its stacked planner steps), not from a fallback
    assert calls["n"] > 100 and calls["stack"] > 100


@pytest.mark.slow
@pytest.mark.parametrize("name", SWEEPS_ALL)
def test_lockstep_rows_equal_the_single_engine_on_every_shipped_sweep(name, monkeypatch):
    _compare(name, 1, monkeypatch)  # the first problem, every variant: CI time


def test_a_colliding_episode_is_run_again_by_the_single_engine():
    """k_rep = 0: the arm hits the sphere; its contact leaves the lockstep, and the row is the
    single engine's (its contact counts, first contact time and final state to the bit)."""
    sc = load_scenario("paper_sphere", {"planner.k_rep": 0.0})
    scene = build_scene(sc)
    q0 = sc.start_configurations()[0]
    single, _ = Episode(sc, scene=scene).run(q0)
    [locked] = batch_mod.run_lockstep([Episode(sc, scene=scene)], [q0])
    assert single.outcome == locked.outcome == "collision"
    a, b = single.to_dict(), locked.to_dict()
    for d in (a, b):
        d.pop("wall_time"), d.pop("planner_step_us")
    assert a == b


def test_what_cannot_run_in_lockstep_runs_alone():
    sc = load_scenario("crossing_sphere")  # a moving obstacle
    assert not batch_mod.can_lockstep(Episode(sc))
    sc = load_scenario("paper_sphere")
    assert batch_mod.can_lockstep(Episode(sc))
    assert not batch_mod.can_lockstep(Episode(sc, mode="kinematic"))
    assert not batch_mod.can_lockstep(Episode(sc, record=True))


def test_the_exact_check_kernel_is_the_numpy_rule():
    """kernels.batch.exact_rows against the rule written in numpy: a contact count after any
    step, a time that did not advance by the tick, a limited joint at or past its margin, or a
    NaN makes a row inexact."""
    import numpy as np

    from apf_mj.kernels.batch import exact_rows

    rng = np.random.default_rng(0)
    n, k, nstate, nsens = 200, 4, 9, 5
    state0 = np.zeros((n, nstate))
    state0[:, 0] = rng.uniform(0, 5, n)
    states = rng.uniform(-1, 1, (n, k, nstate))
    states[:, :, 0] = state0[:, :1] + 0.002 * np.arange(1, k + 1)
    sensors = np.zeros((n, k, nsens))
    sensor_adr = np.array([0, 2, 4])
    sensors[rng.random((n, k)) < 0.05, 2] = 1.0  # contacts
    sensors[rng.random((n, k)) < 0.05, 1] = 3.0  # not a contact sensor: ignored
    states[rng.random(n) < 0.05, -1, 0] = 0.0  # a reset
    limit_adr = np.array([1, 3], dtype=np.int32)
    lo, hi = np.array([-0.9, -0.95]), np.array([0.9, 0.95])
    states[rng.random((n, k)) < 0.02, 3] = np.nan
    exact = np.empty(n, dtype=bool)
    exact_rows(state0, states, sensors, sensor_adr, limit_adr, lo, hi, k * 0.002, exact)
    expected = state0[:, 0] + k * 0.002
    late = np.abs(states[:, -1, 0] - expected) > 1e-9 + 1e-12 * np.abs(expected)
    q = states[:, :, 1 + limit_adr]
    inside = ((q > lo) & (q < hi)).all(axis=(1, 2))
    found = sensors[:, :, sensor_adr].any(axis=(1, 2))
    rule = ~found & ~late & inside
    assert np.array_equal(exact, rule)
    assert 0 < rule.sum() < n  # both kinds of rows occur
