"""The dm_control environment follows dm_env's conventions; the APF policy drives it to the goal."""

import numpy as np
import pytest

dm_env_test_utils = pytest.importorskip("dm_env.test_utils")
pytest.importorskip("dm_control")

from absl.testing import absltest  # noqa: E402

from apf_mj.dm_env import APFPolicy, load  # noqa: E402


class ApfEnvConformance(dm_env_test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's own conformance checks (specs, reset/step protocol) on the gantry scenario."""

    def make_object_under_test(self):
        return load("paper_gantry", time_limit=0.4)

    def make_action_sequence(self):
        env = self.make_object_under_test()
        spec = env.action_spec()
        q0 = env.reset().observation["qpos"]
        for _ in range(60):
            yield np.clip(q0, spec.minimum, spec.maximum)


def test_apf_policy_reaches_the_goal():
    env = load("paper_sphere")
    policy = APFPolicy(env)
    ts = env.reset()
    assert ts.first()
    steps = 0
    while not ts.last():
        ts = env.step(policy(ts))
        steps += 1
    # terminated at the goal (discount 0, no value after it), not truncated by the time limit
    assert ts.discount == 0.0 and env.task.outcome == "reached"
    assert -ts.reward <= 0.005 + 1e-9
    assert ts.observation["min_clearance"][0] > 0
    assert steps < 1000


def test_same_episode_twice():
    """Deterministic: two resets with the planner policy give the same trajectory."""
    runs = []
    for _ in range(2):
        env = load("paper_sphere", time_limit=0.8)
        policy = APFPolicy(env)
        ts = env.reset()
        qs = []
        while not ts.last():
            ts = env.step(policy(ts))
            qs.append(ts.observation["qpos"])
        runs.append(np.array(qs))
    assert np.array_equal(runs[0], runs[1])


def _episode(env, policy):
    """(return, last time step, steps) of one episode with ``policy(time_step) -> action``."""
    ts = env.reset()
    ret, steps = 0.0, 0
    while not ts.last():
        ts = env.step(policy(ts))
        ret += ts.reward
        steps += 1
    return ret, ts, steps


def _hold(env):
    q0 = env.reset().observation["qpos"].copy()
    return lambda ts: q0


def _crash(env):
    """Swing the elbow 1.5 rad: on paper_sphere the forearm hits the floor within 20 steps."""
    a = env.reset().observation["qpos"].copy()
    a[2] += 1.5
    return lambda ts: a


def test_specs_before_reset():
    env = load("paper_gantry")
    obs = env.observation_spec()
    assert set(obs) == {
        "qpos",
        "qvel",
        "flange_pos",
        "flange_quat",
        "tcp_pos",
        "tcp_quat",
        "goal_pos",
        "goal_quat",
        "min_clearance",
    }
    assert obs["qpos"].shape == (6,) and obs["flange_quat"].shape == (4,)
    assert env.action_spec().shape == (6,)
    ts = env.reset()
    for k, spec in obs.items():
        spec.validate(ts.observation[k])  # the observation matches its spec


def test_time_limit_truncates_and_a_contact_terminates_with_a_penalty():
    env = load("paper_sphere", time_limit=1.0)
    assert env.task.step_limit == 125  # 1 s of 8 ms control periods
    held, ts, steps = _episode(env, _hold(env))
    assert ts.last() and ts.discount == 1.0 and env.task.outcome == "time_limit"  # truncation
    assert steps == 125
    crashed, ts, steps = _episode(env, _crash(env))
    assert ts.last() and ts.discount == 0.0 and env.task.outcome == "collision"  # termination
    assert steps < 30 and ts.reward < -env.task.collision_penalty
    assert crashed < held  # crashing early does not pay
    # ... which is the penalty's doing: without it the crash would pay
    env = load("paper_sphere", time_limit=1.0, collision_penalty=0.0)
    crashed, _, _ = _episode(env, _crash(env))
    assert crashed > held


def test_default_penalty_bounds_any_contact_free_episode():
    """The default penalty is step_limit x a bound of the distance: no contact-free step loses
    more than penalty / step_limit, so a contact-free episode never returns less than -penalty,
    and an episode with a contact always does."""
    env = load("paper_sphere", time_limit=1.0)
    task = env.task
    per_step = task.collision_penalty / task.step_limit
    ts = env.reset()
    rng = np.random.default_rng(1)
    spec = env.action_spec()
    while not ts.last():  # random targets: the arm wanders (and may hit something)
        a = rng.uniform(spec.minimum, spec.maximum)
        ts = env.step(a)
        if task.outcome != "collision":
            assert 0 <= -ts.reward <= per_step
    crashed, _, _ = _episode(env, _crash(env))
    assert crashed < -task.collision_penalty


def test_bad_options():
    from apf_mj.errors import ApfMjError

    with pytest.raises(ApfMjError, match="time_limit"):
        load("paper_sphere", time_limit=0)
    with pytest.raises(ApfMjError, match="collision_penalty"):
        load("paper_sphere", collision_penalty=-1.0)


def test_the_environment_counts_contacts_after_every_physics_step():
    """The engine's substeps: the task's hooks run around each physics step of a control step
    (the mocap obstacles moved before, the contacts counted after)."""
    from apf_mj.dm_env import load

    env = load("paper_sphere")
    env.reset()
    seen = {"n": 0}
    real = env.task.sense

    def counted(data):
        seen["n"] += 1
        real(data)

    env.task.sense = counted
    env.step(env.physics.data.qpos[: env.physics.model.nu].copy())
    assert seen["n"] == env.task.scenario.simulation.substeps
