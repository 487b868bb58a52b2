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
    assert ts.discount == 1.0  # terminated at the goal, not by the time limit or a contact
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
