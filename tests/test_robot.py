"""The generated UR5 model: in sync with the generator, servos that track and hold."""

import mujoco
import numpy as np
import pytest

from apf_mj.robots.dh import fk_flange
from apf_mj.robots.mjcf import HOME_Q, JOINT_NAMES, MODEL_PATH, model_xml, ur5_spec

from .conftest import TABLE2_START


def test_committed_model_is_what_the_generator_writes():
    """models/ur5.xml equals the generator's output (rerun `apf-mj model` after a change)."""
    assert MODEL_PATH.read_text() == model_xml()


def test_committed_model_loads_and_matches_dh():
    """The file on disk compiles and its flange site is Eq. (1)'s frame to 1e-9."""
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        t = fk_flange(q)
        assert np.allclose(d.site("flange").xpos, t[:3, 3], atol=1e-9)
        assert np.allclose(d.site("flange").xmat.reshape(3, 3), t[:3, :3], atol=1e-9)


def test_model_names_keyframe_and_masses():
    m = ur5_spec().compile()
    assert [m.joint(i).name for i in range(m.njnt)] == list(JOINT_NAMES)
    assert [m.actuator(i).name for i in range(m.nu)] == list(JOINT_NAMES)
    assert np.allclose(m.key("home").qpos, HOME_Q)
    assert m.body_subtreemass[m.body("base").id] == pytest.approx(
        4.0 + 3.7 + 8.393 + 2.33 + 1.219 + 1.219 + 0.1879, abs=1e-9
    )
    assert np.allclose(m.jnt_range[2], [-np.pi, np.pi])
    assert np.allclose(m.jnt_range[[0, 1, 3, 4, 5]], [[-2 * np.pi, 2 * np.pi]] * 5)


def _settle(m, d, steps):
    peak = np.full(6, -np.inf)
    for _ in range(steps):
        mujoco.mj_step(m, d)
        peak = np.maximum(peak, d.qpos[:6])
    return peak


def test_servos_hold_under_gravity():
    """Position actuators hold the Table 2 start under gravity to better than 0.005 rad."""
    m = ur5_spec().compile()
    d = mujoco.MjData(m)
    d.qpos[:] = d.ctrl[:] = TABLE2_START
    _settle(m, d, 1000)
    assert np.abs(d.qpos - TABLE2_START).max() < 0.005


@pytest.mark.parametrize("joint", range(6))
def test_servo_step_response(joint):
    """A 0.5 rad step settles within 0.005 rad and overshoots by less than 5 %."""
    m = ur5_spec().compile()
    d = mujoco.MjData(m)
    q0 = np.array(TABLE2_START)
    d.qpos[:] = d.ctrl[:] = q0
    d.ctrl[joint] += 0.5
    peak = _settle(m, d, 1500)
    assert abs(d.qpos[joint] - q0[joint] - 0.5) < 0.005
    assert peak[joint] - q0[joint] < 0.5 * 1.05
    assert peak[joint] - q0[joint] > 0.45  # it did move
