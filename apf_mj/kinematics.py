"""The planner's kinematics on a MuJoCo model: flange pose, points on links, point Jacobians.

One :class:`Kinematics` owns a planning-only ``MjData``: :meth:`Kinematics.update` runs
``mj_kinematics`` only (about 1.5 us), and every query reads the frames it computed. The point
Jacobians of Eq. (7) are evaluated for many points at once with numpy from the joint axes and
anchors (``xaxis``, ``xanchor``), so the planner pays one vectorised call per step rather than one
``mj_jac`` call per critical point. Tests check them against ``mj_jac`` and finite differences.

Jacobian layout: MuJoCo's, linear rows first. :meth:`Kinematics.point_jacobian` returns the paper's
Eq. (3) stacking ``[J_w; J_v]`` (angular rows first) when asked with ``paper_order=True``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .errors import ApfMjTypeError
from .robots import Robot, get_robot
from .rotations import matrix_to_quat

__all__ = ["Kinematics"]


class Kinematics:
    """Kinematics of ``robot`` in ``model`` (which may also hold obstacles, floor, cameras).

    Args:
        model: a compiled model containing the robot, built by
            :func:`apf_mj.robots.mjcf.robot_spec`.
        robot: its :class:`~apf_mj.robots.Robot` (with its tool, if any) or registry name: the
            caller says which robot it is (a scenario's ``robot_description``, a planning
            :class:`~apf_mj.planners.problem.Problem`'s ``robot``); none is read from the model.

    Attributes:
        robot: the robot description; ``robot.njoints`` is n below.
    """

    def __init__(self, model: mujoco.MjModel, robot: Robot | str):
        if isinstance(robot, str):
            robot = get_robot(robot)
        elif not isinstance(robot, Robot):
            raise ApfMjTypeError(
                f"robot: expected a Robot or a robot name, got {type(robot).__name__}"
            )
        self.robot = robot
        self.model = model
        self.data = mujoco.MjData(model)
        try:
            self._jnt = np.array([model.joint(n).id for n in robot.joint_names])
            self._link_body = np.array([model.body(n).id for n in robot.link_names])
            self._site = model.site("flange").id
            self._tcp = model.site("tcp").id
            cap_geoms = [model.geom(c.name).id for c in robot.capsules]
        except KeyError as exc:
            raise ValueError(
                f"model has no {robot.name} element {exc}; build it with apf_mj.robots.mjcf"
            ) from None
        self._qadr = model.jnt_qposadr[self._jnt]
        self._dofadr = model.jnt_dofadr[self._jnt]
        self._cap_geom = np.array(cap_geoms)
        self._cap_half = model.geom_size[self._cap_geom, 1].copy()
        self.capsule_radius = model.geom_size[self._cap_geom, 0].copy()
        """Radii [m] of the link capsules, shape (ncapsules,)."""
        self.capsule_link = np.array([c.link for c in robot.capsules])
        """Link (1..n) that carries each capsule, shape (ncapsules,)."""
        self.capsule_names = tuple(c.name for c in robot.capsules)
        self.njoints = robot.njoints
        """n, the robot's number of joints (and links)."""
        self.q = np.zeros(self.njoints)
        self._joint_numbers = np.arange(1, self.njoints + 1)

    # ----------------------------------------------------------------------------------------
    def update(self, q) -> None:
        """Set the joint angles q [rad], shape (n,), and recompute all frames (mj_kinematics)."""
        q = np.asarray(q, dtype=float)
        self.q = q.copy()
        self.data.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, self.data)

    # ---- flange ------------------------------------------------------------------------------
    def flange_pos(self) -> np.ndarray:
        """Flange position [m], shape (3,): the translation of ^0T_n, Eq. (1)."""
        return self.data.site_xpos[self._site].copy()

    def flange_mat(self) -> np.ndarray:
        """Flange orientation, 3x3 rotation matrix of ^0T_n."""
        return self.data.site_xmat[self._site].reshape(3, 3).copy()

    def flange_quat(self) -> np.ndarray:
        """Flange orientation as a unit quaternion (w, x, y, z), w >= 0."""
        return matrix_to_quat(self.flange_mat())

    def flange_pose(self) -> np.ndarray:
        """^0T_n as a 4x4 homogeneous matrix."""
        return self._site_pose(self._site)

    # ---- tool centre point (the flange without a tool) --------------------------------------
    def tcp_pos(self) -> np.ndarray:
        """Tool centre point [m], shape (3,): the point the goal applies to (the flange's
        origin when the robot carries no tool, else the tool's tip)."""
        return self.data.site_xpos[self._tcp].copy()

    def tcp_mat(self) -> np.ndarray:
        """TCP orientation (the flange's: the tool lies along its z axis), 3x3."""
        return self.data.site_xmat[self._tcp].reshape(3, 3).copy()

    def tcp_quat(self) -> np.ndarray:
        """TCP orientation as a unit quaternion (w, x, y, z), w >= 0."""
        return matrix_to_quat(self.tcp_mat())

    def tcp_pose(self) -> np.ndarray:
        """^0T_tcp as a 4x4 homogeneous matrix."""
        return self._site_pose(self._tcp)

    def _site_pose(self, site: int) -> np.ndarray:
        t = np.eye(4)
        t[:3, :3] = self.data.site_xmat[site].reshape(3, 3)
        t[:3, 3] = self.data.site_xpos[site]
        return t

    def tcp_jacobian(self) -> np.ndarray:
        """6 x n Jacobian of the TCP: rows [J_v; J_w] (MuJoCo order), Eq. (7) at the TCP."""
        return self._site_jacobian(self._tcp)

    # ---- frames and points -------------------------------------------------------------------
    def link_frame(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World position [m] (3,) and rotation (3, 3) of DH frame ``link`` (1..n)."""
        b = self._link_body[self._check_link(link) - 1]
        return self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy()

    def point(self, link: int, local) -> np.ndarray:
        """World position [m] of a point given in DH frame ``link`` (1..n), shape (3,)."""
        pos, rot = self.link_frame(link)
        return pos + rot @ np.asarray(local, dtype=float)

    def capsule_segments(self) -> np.ndarray:
        """World end points [m] of every link capsule's axis, shape (ncapsules, 2, 3)."""
        return self.segments_from_frames(*self.capsule_frames())

    def capsule_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """The capsules' frames: centres [m] (ncapsules, 3) and rotations (ncapsules, 9), copies
        (a clearance monitor keeps them per configuration: :meth:`segments_from_frames`)."""
        g = self._cap_geom
        return self.data.geom_xpos[g], self.data.geom_xmat[g]

    def segments_from_frames(self, centre, xmat, capsules=None) -> np.ndarray:
        """Axis end points [m] (k, 2, 3) of capsules ``capsules`` (default: every one, in
        order) with frames ``centre`` (k, 3) and ``xmat`` (k, 9): :meth:`capsule_segments`'s
        arithmetic, for frames kept from other configurations."""
        half_length = self._cap_half if capsules is None else self._cap_half[capsules]
        axis = np.asarray(xmat).reshape(-1, 3, 3)[:, :, 2]
        half = half_length[:, None] * axis
        return np.stack([centre - half, centre + half], axis=1)

    def capsule_ends_local(self) -> np.ndarray:
        """End points [m] of every capsule's axis in its link's DH frame, shape (ncapsules, 2,
        3), in the order of :meth:`capsule_segments` (MuJoCo's geom axis, which may run
        p1 -> p0 of the robot description's capsule)."""
        m = self.model
        g = self._cap_geom
        rot = np.empty(9)
        out = np.empty((len(g), 2, 3))
        for i, gi in enumerate(g):
            mujoco.mju_quat2Mat(rot, m.geom_quat[gi])
            half = m.geom_size[gi, 1] * rot.reshape(3, 3)[:, 2]
            out[i, 0], out[i, 1] = m.geom_pos[gi] - half, m.geom_pos[gi] + half
        return out

    # ---- Jacobians ---------------------------------------------------------------------------
    def linear_jacobians(self, points, links) -> np.ndarray:
        """Linear point Jacobians J_v of Eq. (7) for many points at once.

        Args:
            points: world points [m], shape (n, 3).
            links: the link (1..n_joints) each point is attached to, shape (n,).

        Returns:
            Array (n, 3, n_joints): column j is z_j x (p - o_j) for the joints j <= link, zero
            after.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        links = np.asarray(links).reshape(-1)
        axes = self.data.xaxis[self._jnt]  # (n_joints, 3), z_{j} in the world
        anchors = self.data.xanchor[self._jnt]  # (n_joints, 3), origin o_j on the axis
        r = points[:, None, :] - anchors[None, :, :]  # (n, n_joints, 3)
        jac = np.empty((len(points), 3, self.njoints))
        # z x r written out: np.cross costs ~30 us of overhead on arrays this small.
        jac[:, 0] = axes[:, 1] * r[:, :, 2] - axes[:, 2] * r[:, :, 1]
        jac[:, 1] = axes[:, 2] * r[:, :, 0] - axes[:, 0] * r[:, :, 2]
        jac[:, 2] = axes[:, 0] * r[:, :, 1] - axes[:, 1] * r[:, :, 0]
        jac *= (self._joint_numbers[None, :] <= links[:, None])[:, None, :]
        return jac

    def angular_jacobian(self, link: int) -> np.ndarray:
        """Angular Jacobian J_w of Eq. (4)/(7) for a point on ``link``, shape (3, n)."""
        link = self._check_link(link)
        jw = self.data.xaxis[self._jnt].T.copy()
        jw[:, link:] = 0.0
        return jw

    def point_jacobian(self, link: int, point, *, paper_order: bool = False) -> np.ndarray:
        """6 x n Jacobian of a world point on ``link``: rows [J_v; J_w], or [J_w; J_v] (Eq. 3)."""
        jv = self.linear_jacobians(np.asarray(point, dtype=float)[None], [link])[0]
        jw = self.angular_jacobian(link)
        return np.vstack([jw, jv] if paper_order else [jv, jw])

    def flange_jacobian(self) -> np.ndarray:
        """6 x n Jacobian of the flange: rows [J_v; J_w] (MuJoCo order). Every joint moves it."""
        return self._site_jacobian(self._site)

    def _site_jacobian(self, site: int) -> np.ndarray:
        axes = self.data.xaxis[self._jnt]
        r = self.data.site_xpos[site] - self.data.xanchor[self._jnt]  # (n, 3)
        jac = np.empty((6, self.njoints))
        jac[0] = axes[:, 1] * r[:, 2] - axes[:, 2] * r[:, 1]
        jac[1] = axes[:, 2] * r[:, 0] - axes[:, 0] * r[:, 2]
        jac[2] = axes[:, 0] * r[:, 1] - axes[:, 1] * r[:, 0]
        jac[3:] = axes.T
        return jac

    # ---- helpers -----------------------------------------------------------------------------
    @property
    def joint_qpos_adr(self) -> np.ndarray:
        """Addresses of the robot's joints in ``qpos``, shape (n,)."""
        return self._qadr.copy()

    @property
    def joint_dof_adr(self) -> np.ndarray:
        """Addresses of the robot's joints in ``qvel``, shape (n,)."""
        return self._dofadr.copy()

    @property
    def link_body_ids(self) -> np.ndarray:
        """Body ids of links 1..n, shape (n,)."""
        return self._link_body.copy()

    def _check_link(self, link: int) -> int:
        link = int(link)
        if not 1 <= link <= self.njoints:
            raise ValueError(f"link must be in 1..{self.njoints}, got {link}")
        return link
