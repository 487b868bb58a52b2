"""The mink baseline: differential inverse kinematics with collision-avoidance constraints.

Each step solves mink's QP (daqp): a FrameTask pulling the flange to the goal pose, a
ConfigurationLimit (joint ranges), a VelocityLimit and a CollisionAvoidanceLimit between every
link capsule and every obstacle geom (the gantry's 32 prisms, the sphere, the floor), then
integrates the velocity. Steps are planner steps like the APF planner's: ``dt`` = 1 step, and
the velocity limit is ``step_size / sqrt(n)`` [rad] per joint and step (n joints), so neither
planner moves the joints by more than C = ``step_size`` (in norm) per step.

mink's collision bound is J_n v <= gain (d - d_min) / dt: a velocity bound, so over one step of
``dt`` the distance may close by at most gain (d - d_min), whatever ``dt`` is. The suite checks
that this holds at several dt before the baseline is trusted (tests/test_baselines.py).

Local minima are detected with the APF planner's test (:mod:`apf_mj.local_minimum`; no escape:
mink has none); the episode ends as ``local_minimum`` then.
"""

from __future__ import annotations

import numpy as np

from ..errors import ApfMjError
from ..kinematics import Kinematics
from ..local_minimum import LocalMinimumDetector
from ..rotations import quat_angle
from .base import StepInfo
from .problem import Problem

__all__ = ["MinkPlanner"]


class MinkPlanner:
    """mink's differential IK as a planner with the APF planner's interface.

    Args:
        problem: the robot, obstacles, goal and settings; mink's collision constraints need the
            obstacles as MuJoCo geoms: :meth:`~apf_mj.planners.problem.Problem.scene_model`
            (the scene's model, or one composed of the robot, the obstacles and a floor).
    """

    def __init__(self, problem: Problem):
        try:
            import mink
        except ImportError:
            raise ApfMjError(
                "the mink baseline needs mink and daqp: pip install mink daqp"
            ) from None
        settings, goal = problem.settings, problem.goal
        model = problem.scene_model()
        self.settings = settings
        self.kin = Kinematics(model, problem.robot)
        n = self.kin.njoints
        self.configuration = mink.Configuration(model)
        self.task = mink.FrameTask(
            "tcp",
            "site",
            position_cost=settings.mink_position_cost,
            orientation_cost=settings.mink_orientation_cost,
            lm_damping=1.0,
        )
        self.task.set_target(
            mink.SE3.from_rotation_and_translation(
                mink.SO3(wxyz=np.asarray(goal.quat, dtype=float)),
                np.asarray(goal.position, dtype=float),
            )
        )
        self.goal_pos = np.asarray(goal.position, dtype=float)
        self.goal_quat = np.asarray(goal.quat, dtype=float)
        robot = [model.geom(i).name for i in range(model.ngeom) if model.geom_contype[i] == 1]
        others = [model.geom(i).name for i in range(model.ngeom) if model.geom_contype[i] == 2]
        joints = list(self.kin.robot.joint_names)
        self.limits = [
            mink.ConfigurationLimit(model),
            # |v_j| <= C / sqrt(n) for every joint: |dq| <= C per step, as the APF step's bound
            mink.VelocityLimit(model, {j: settings.step_size / np.sqrt(n) for j in joints}),
            mink.CollisionAvoidanceLimit(
                model,
                [(robot, others)],
                minimum_distance_from_collisions=settings.mink_min_distance,
                collision_detection_distance=settings.mink_detection_distance,
            ),
        ]
        self._mink = mink
        self._adr = self.kin.joint_qpos_adr
        jnt = [model.joint(name).id for name in joints]
        self.q_min = model.jnt_range[jnt, 0].copy()
        self.q_max = model.jnt_range[jnt, 1].copy()
        self.reset(np.zeros(n))

    @property
    def q(self) -> np.ndarray:
        """The planner's joint configuration [rad]."""
        return self._q

    @q.setter
    def q(self, value) -> None:
        """Set from outside (a servo's measured joints): mink's configuration moves there too,
        so that its next solve starts from it."""
        self._q = np.asarray(value, dtype=float).copy()
        q = self.configuration.q.copy()
        q[self._adr] = self._q
        self.configuration.update(q)

    def set_goal(self, goal) -> None:
        """Track ``goal`` (a TCP :class:`~apf_mj.pose.Pose`) from the next step on."""
        self.task.set_target(
            self._mink.SE3.from_rotation_and_translation(
                self._mink.SO3(wxyz=np.asarray(goal.quat, dtype=float)),
                np.asarray(goal.position, dtype=float),
            )
        )
        self.goal_pos = np.asarray(goal.position, dtype=float)
        self.goal_quat = np.asarray(goal.quat, dtype=float)

    def set_obstacle(self, index: int, obstacle, velocity=None) -> None:
        """Move obstacle ``index``'s mocap body in mink's own copy of the scene: its collision
        limit then sees where the obstacle is (positions only; mink takes no velocity)."""
        from ..motion import body_quat

        body = self.configuration.model.body(f"obstacle_{index}")
        mid = int(body.mocapid[0])
        if mid < 0:
            raise ValueError(
                f"obstacle {index} is not a mocap body in this scene: give it a path (the "
                "scenario's obstacle 'path') so that it can move"
            )
        data = self.configuration.data
        data.mocap_pos[mid] = obstacle.center
        data.mocap_quat[mid] = body_quat(obstacle)
        self.configuration.update()
        self._dynamic = True  # from now on it solves at the goal too: it may have to dodge

    def reset(self, q0) -> None:
        self.q = np.clip(np.asarray(q0, dtype=float), self.q_min, self.q_max)  # (and mink's)
        self.detector = LocalMinimumDetector(
            self.settings.minimum_horizon, self.kin.njoints, self.settings.minimum_threshold
        )
        self.local_minima = 0
        self.escapes = 0
        self.steps = 0
        self._dynamic = False

    def step(self) -> StepInfo:
        s = self.settings
        self.kin.update(self.q)
        pos_err = float(np.linalg.norm(self.goal_pos - self.kin.tcp_pos()))
        ang_err = quat_angle(self.goal_quat, self.kin.tcp_quat())
        reached = pos_err <= s.position_tolerance and ang_err <= s.orientation_tolerance
        trapped = local_min = False
        if not reached or self._dynamic:  # (holding a goal among moving obstacles: solving)
            if not reached and self.detector.trapped():
                local_min = trapped = True
                self.local_minima += 1
            if not trapped:
                v = self._mink.solve_ik(
                    self.configuration, [self.task], 1.0, "daqp", damping=1e-3, limits=self.limits
                )
                self.configuration.integrate_inplace(v, 1.0)
                self._q = np.clip(self.configuration.q[self._adr], self.q_min, self.q_max)
            if not reached:  # holding the goal is no local minimum
                self.detector.push(self.q)
            self.steps += 1
        return StepInfo(
            q=self.q.copy(),
            position_error=pos_err,
            orientation_error=ang_err,
            reached=reached,
            n_critical=0,
            min_clearance=float("inf"),
            local_minimum=local_min,
            escaping=False,
            escape_started=False,
            trapped=trapped,
        )
