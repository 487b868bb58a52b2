"""The paper's APF planner (Section 2.2 and the local-minimum escape of Section 3).

One :meth:`APFPlanner.step` does, at the planner's joint configuration q_n:

1. kinematics (``mj_kinematics`` only) and the attraction of Eqs. (8)-(11) at the flange;
2. critical points: every link capsule's axis is sampled every ``sample_spacing`` (at least its
   two end points); per
   link and obstacle the sampled point with the smallest *surface* clearance (obstacle distance
   minus capsule radius) is a critical point when that clearance is below ``influence_distance``;
3. repulsion at each critical point from the obstacle's field (:mod:`apf_mj.fields`), mapped to
   joint torques through the critical points' Jacobians (Eq. 13, Eq. 7 for the Jacobians);
4. the weighted sum of Eq. (14), T = alpha_att T_att + alpha_rep * T_rep (element-wise), with
   alpha_att = 1 and alpha_rep from Eq. (15) as explained below;
5. the step of Eqs. (16)-(17), dq = C s T / |T|, with s in (0, 1] shrinking with the remaining
   goal error, and q_{n+1} = q_n + dq clamped to the joint ranges.

Choices where the paper is silent or does not work as printed (also in :ref:`paper-decisions`):

* Eq. (12)'s magnitude k_rep / |dX| jumps from k_rep / rho_0 to 0 where a point leaves the
  influence distance rho_0; points flickering across it make the path chatter (18 % of the
  Table 3 steps reversed direction). With ``repulsion_profile = "continuous"`` (default) every
  field's force is multiplied by (1 - |dX| / rho_0), so it vanishes at rho_0 and keeps the
  paper's 1/|dX| growth near the obstacle; ``"paper"`` keeps it as printed.
* Eq. (15) weights alpha_rep = sum_i J_cr,i^T [1/dx_i, 1/dy_i, 1/dz_i]^T. Taken literally a
  component of the distance vector near zero gives an unbounded weight and a negative component
  flips the sign of a joint's repulsive torque. We keep its intent (a joint's weight grows as the
  critical points it moves near the obstacle): alpha_rep = sum_i |J_cr,i|^T [1, 1, 1]^T / |dX_i|,
  with |J| taken entry-wise; it multiplies T_rep element-wise (Eq. 14).
* Eq. (16) moves by C whatever the remaining error, so the arm chatters around the goal. The
  step is scaled by s = min(1, max(e_p / slow_down_distance, e_o / slow_down_angle)).
* At the goal the attraction vanishes but a link within the influence distance is still pushed
  (the paper's Figure 6), which holds the flange off the goal: APF's "goal non-reachable with
  obstacles nearby" problem. As in Ge and Cui's (2000) goal-distance-weighted repulsion, the
  repulsive torque is multiplied by min(1, max(e_p / d_f, e_o / a_f))^2
  (``repulsion_fade_distance`` d_f, ``repulsion_fade_angle`` a_f), so the linear attraction wins
  near the goal. The simulation's contact sensing still judges that motion.
* Local minimum (Section 3: "standard deviation of the joint angles over a horizon below a
  threshold"): over the last ``minimum_horizon`` steps, |std(q)| is compared with what a straight
  motion at the same mean step length would give (step * H / sqrt(12)); below the fraction
  ``minimum_threshold`` of it the planner is trapped. Scaling by the step makes the test work
  while the step shrinks near the goal.
* Escape (Section 3): a virtual force perpendicular to F_att, of magnitude
  ``escape_gain`` |F_att|, applied at the flange for ``escape_steps`` steps; its torque is added to
  Eq. (14). Its direction is the part of the summed repulsive force perpendicular to F_att (away
  from the obstacle), or a horizontal perpendicular when there is none; successive escapes cycle
  through +-that direction and +-F_att x it.
* Joint limits (the paper leaves them to future work): a joint within ``joint_limit_distance``
  rho_q of a limit is pushed back by T_lim = k_q (1/d - 1/rho_q) (Eq. 12 in joint space,
  :mod:`apf_mj.joint_limits`), added to Eq. (14) beside the repulsion, and q is clamped to the
  model's ranges.
* Self-collision: the robot's self-collision pairs (capsules on links two frames apart or
  more) repel each other within ``self_influence_distance`` (:mod:`apf_mj.self_collision`);
  their torques join T_rep and the Eq. (15) weights.
* Redundant arms (more than 6 joints): z = alpha_rep * T_rep + T_lim is added once more through
  the TCP Jacobian's null space, k_N (I - J^+ J) z (``null_space_gain``), which moves the elbow
  away from obstacles and the joints away from their limits without moving the TCP; unlike z
  itself it is not faded near the goal.
* Tool: the goal, the attraction and its Jacobian apply to the TCP (the flange when the robot
  carries no tool, :class:`apf_mj.robots.Tool`).
* The floor (absent from the paper's scenes) repels links 2-n like an obstacle
  (``avoid_floor``), with the same gain and its own, shorter influence distance
  (``floor_influence_distance``): the Table 3 goal holds the flange 9 cm above the floor.
* Subgoal mode (apf-guided, :mod:`apf_mj.planners.guided`: not in the paper): after
  :meth:`APFPlanner.set_subgoal` ``(q_w)`` the attraction is the joint-space
  T_att = k_j (q_w - q) (``guided_k_att_joint``) in place of Eqs. (8)-(11)'s J^T [F; M]; the
  repulsion, its weights, the joint-limit term and the escape are the paper's, but the steps are
  full (s = 1) and the repulsion is not faded (the goal errors say nothing about the distance
  to q_w), and a redundant arm gets no null-space term (it would move the joints off the path).
  The goal test and the escape force stay Cartesian: a TCP within the tolerances holds, and an
  escape acts at the TCP with escape_gain |F_att| (F_att of Eq. 8).
"""

from __future__ import annotations

import numpy as np

from ..attraction import attraction
from ..checks import check_vector
from ..clearance import CapsuleSamples
from ..fields import MIN_CLEARANCE, TIE
from ..joint_limits import joint_limit_torque, null_space_project
from ..local_minimum import LocalMinimumDetector
from ..rotations import quat_angle
from ..self_collision import SelfPairs
from .base import StepInfo, field_table
from .problem import Problem

__all__ = ["APFPlanner"]


class APFPlanner:
    """The APF planner of a :class:`~apf_mj.planners.problem.Problem`.

    Args:
        problem: the robot, its obstacles, the TCP goal pose and the planner settings; the
            kinematics run on :meth:`~apf_mj.planners.problem.Problem.robot_model` (the scene's
            model, or the robot's own).
    """

    def __init__(self, problem: Problem):
        settings = problem.settings
        obstacles, goal = problem.obstacles, problem.goal
        self.settings = settings
        self.kin = problem.kinematics()
        model = self.kin.model
        self.robot = self.kin.robot
        n = self.robot.njoints
        table = field_table(obstacles, settings, n)
        self.fields = [f.field for f in table]
        self._field_links = [f.links for f in table]
        self._counts = [f.counts for f in table]
        self._influence = [f.influence for f in table]
        self._moving = np.zeros(len(table), dtype=bool)  # which fields' obstacles move
        self._velocity = [np.zeros(3) for _ in table]  # ... and how fast [m/s]
        self.obstacles = tuple(obstacles)
        self.goal_pos = np.asarray(goal.position, dtype=float)
        self.goal_quat = np.asarray(goal.quat, dtype=float)
        jnt = [model.joint(name).id for name in self.robot.joint_names]
        self.q_min = model.jnt_range[jnt, 0].copy()
        self.q_max = model.jnt_range[jnt, 1].copy()

        self.samples = CapsuleSamples(self.kin, settings.sample_spacing)
        self.self_pairs = SelfPairs(self.kin, settings.self_collision)
        self._links = np.arange(1, n + 1)
        self._subgoal: np.ndarray | None = None  # q_w of the subgoal mode (None: Eqs. 8-11)
        self.reset(np.zeros(n))

    # -------------------------------------------------------------------------------------
    def set_subgoal(self, q_subgoal) -> None:
        """Attract the joints toward ``q_subgoal`` [rad], shape (njoints,) (apf-guided's
        waypoints), instead of the flange goal, from the next step on: T_att = k_j (q_w - q)
        in place of Eqs. (8)-(11), full steps, no fade, no null-space term (the module
        docstring). None: back to the Cartesian goal. The escape state and the local-minimum
        window carry over either way."""
        if q_subgoal is None:
            self._subgoal = None
            return
        q_w = check_vector(q_subgoal, "q_subgoal", self.robot.njoints, " [rad]")
        self._subgoal = q_w.copy()

    def cancel_escape(self) -> None:
        """Stop the escape force now (apf-guided follows a global path instead). The escape
        count and the local-minimum window stay as they are (an escape that runs out clears
        the window; a cancelled one leaves that to the caller)."""
        self._escape_left = 0

    def set_goal(self, goal) -> None:
        """Plan toward ``goal`` (a :class:`~apf_mj.pose.Pose` of the TCP) from the next step on."""
        self.goal_pos = np.asarray(goal.position, dtype=float)
        self.goal_quat = np.asarray(goal.quat, dtype=float)

    def set_obstacle(self, index: int, obstacle, velocity=None) -> None:
        """Obstacle ``index`` is now ``obstacle`` (the same kind, moved), moving at ``velocity``
        [m/s] (None: standing). A moving obstacle's repulsion is not faded near the goal and
        looks ``moving_lookahead`` ahead (:mod:`apf_mj.kernels.step`)."""
        from ..fields import make_field
        from .base import check_obstacle_update

        v = check_obstacle_update(self.obstacles, index, obstacle, velocity)
        obstacles = list(self.obstacles)
        obstacles[index] = obstacle
        self.obstacles = tuple(obstacles)
        self.fields[index] = make_field(obstacle, self.settings.gantry_field)
        self._velocity[index] = v
        self._moving[index] = bool(np.any(v != 0.0))

    def reset(self, q0) -> None:
        """Start planning from q0 [rad], shape (njoints,)."""
        self.q = np.clip(np.asarray(q0, dtype=float), self.q_min, self.q_max)
        self.detector = LocalMinimumDetector(
            self.settings.minimum_horizon, self.robot.njoints, self.settings.minimum_threshold
        )
        self._escape_left = 0
        self._escape_dir = np.zeros(3)
        self._subgoal = None
        self.local_minima = 0
        self.escapes = 0
        self.steps = 0

    def goal_errors(self, q=None) -> tuple[float, float]:
        """(position error [m], orientation error [rad]) at q (default: the planner's q)."""
        self.kin.update(self.q if q is None else q)
        return (
            float(np.linalg.norm(self.goal_pos - self.kin.tcp_pos())),
            quat_angle(self.goal_quat, self.kin.tcp_quat()),
        )

    # -------------------------------------------------------------------------------------
    def critical_points(self):
        """Critical points at the current kinematics: (points (k,3), links (k,), clearance (k,),
        radius (k,), field index (k,)); also the smallest sampled clearance. A moving field's
        clearance is the predicted one, d - tau max(0, v . n) (:mod:`apf_mj.kernels.step`)."""
        s = self.settings
        smp = self.samples
        pts = smp.points()
        out_p, out_l, out_c, out_r, out_f = [], [], [], [], []
        min_clear = np.inf
        for fi, field in enumerate(self.fields):
            clear = field.distance(pts) - smp.radius
            if self._counts[fi]:
                min_clear = min(min_clear, float(clear.min()))
            per_link = np.append(clear, np.inf)[smp.link_index]  # (njoints, width)
            # The first sample within TIE of the link's minimum: samples along a capsule
            # parallel to a surface tie, and a tolerance keeps the choice from hanging on
            # rounding (FastAPFPlanner breaks ties the same way).
            low = per_link.min(axis=1)
            j = np.argmax(per_link <= (low + TIE)[:, None], axis=1)
            best = per_link[self._links - 1, j]
            vel = self._velocity[fi]
            moving = self._moving[fi]
            reach = self._influence[fi]
            if moving:
                reach = reach + s.moving_lookahead * float(np.sqrt(vel @ vel))
            crit = (best < reach) & self._field_links[fi]
            if not np.any(crit):
                continue
            idx = smp.link_index[crit, j[crit]]
            if moving:  # the clearance lookahead seconds on: d_e = d - tau max(0, v . n)
                closing = self.fields[fi].obstacle.normals(pts[idx]) @ vel
                eff = np.where(closing > 0.0, best[crit] - s.moving_lookahead * closing, best[crit])
                keep = eff < self._influence[fi]
                best = best.copy()
                best[crit] = eff
                crit[np.flatnonzero(crit)[~keep]] = False
                idx = idx[keep]
                if not len(idx):
                    continue
            out_p.append(pts[idx])
            out_l.append(self._links[crit])
            out_c.append(best[crit])
            out_r.append(smp.radius[idx])
            out_f.append(np.full(int(crit.sum()), fi))
        if not out_p:
            e = np.empty(0)
            return np.empty((0, 3)), np.empty(0, dtype=int), e, e, np.empty(0, dtype=int), min_clear
        return (
            np.concatenate(out_p),
            np.concatenate(out_l),
            np.concatenate(out_c),
            np.concatenate(out_r),
            np.concatenate(out_f),
            min_clear,
        )

    # complexity 17: the numpy reference reads as the paper's step (Eqs. 8-17, the escape) in
    # order, one branch per term; the compiled twin (kernels/step.py) is held to it.
    def step(self) -> StepInfo:
        """One planner step from the current q; advances it and returns what happened."""
        s = self.settings
        kin = self.kin
        kin.update(self.q)
        pos, quat = kin.tcp_pos(), kin.tcp_quat()
        jac_flange = kin.tcp_jacobian()
        att = attraction(
            self.goal_pos,
            self.goal_quat,
            pos,
            quat,
            jac_flange,
            s.k_att_position,
            s.k_att_orientation,
        )
        ang_err = quat_angle(self.goal_quat, quat)
        points, links, clear, radius, fidx, min_clear = self.critical_points()
        n_crit = len(links)
        reached = att.position_error <= s.position_tolerance and ang_err <= s.orientation_tolerance
        mov = self._moving[fidx] if len(fidx) else np.zeros(0, dtype=bool)
        n_mov = int(mov.sum())
        if reached and not mov.any():  # q_{n+1} = q_n
            return StepInfo(
                self.q.copy(),
                att.position_error,
                ang_err,
                True,
                n_crit,
                min_clear,
                self_clearance=self.self_pairs.clearance(),
            )
        if reached:  # a moving obstacle within reach: only its repulsion acts at the goal
            points, links, clear, radius, fidx = (
                a[mov] for a in (points, links, clear, radius, fidx)
            )
            mov = mov[mov]

        # Eq. (13) and the weights of Eq. (15) (see the module docstring).
        n = self.robot.njoints
        t_rep = np.zeros(n)
        t_mov = np.zeros(n)  # the moving obstacles' repulsion: not faded near the goal
        alpha_rep = np.zeros(n) if s.paper_weights else np.ones(n)
        f_rep_sum = np.zeros(3)
        if len(links):
            forces = self.repulsive_forces(points, clear, radius, fidx)
            jac = kin.linear_jacobians(points, links)  # (k, 3, n)
            t_rep = np.einsum("kij,ki->j", jac[~mov], forces[~mov])
            t_mov = np.einsum("kij,ki->j", jac[mov], forces[mov])
            if s.paper_weights:
                alpha_rep = (np.abs(jac).sum(axis=1) / np.maximum(clear, 1e-3)[:, None]).sum(0)
            f_rep_sum = forces.sum(axis=0)
        self_clear = float("inf")
        if len(self.self_pairs):
            t_self, w_self, self_clear = self._self_repulsion()
            t_rep = t_rep + t_self
            if s.paper_weights:
                alpha_rep = alpha_rep + w_self
        t_lim, _ = joint_limit_torque(
            self.q, self.q_min, self.q_max, s.k_joint_limit, s.joint_limit_distance
        )

        scale = min(
            1.0, max(att.position_error / s.slow_down_distance, ang_err / s.slow_down_angle)
        )
        fade = 1.0
        if s.repulsion_fade_distance > 0 and s.repulsion_fade_angle > 0:
            fade = (
                min(
                    1.0,
                    max(
                        att.position_error / s.repulsion_fade_distance,
                        ang_err / s.repulsion_fade_angle,
                    ),
                )
                ** 2
            )
        t_att = att.torque  # Eq. (11): J^T [F; M]
        subgoal = self._subgoal
        if subgoal is not None:  # apf-guided's waypoint q_w: a joint-space attraction
            t_att = s.guided_k_att_joint * (subgoal - self.q)
            scale = 1.0  # full steps and the full repulsion (no goal fade) along the path
            fade = 1.0
        z = alpha_rep * t_rep + t_lim  # the secondary terms (see the module docstring)
        z_m = alpha_rep * t_mov  # the moving obstacles': never faded
        moving = bool(mov.any())
        ns = np.zeros(n)  # not faded near the goal: it does not move the TCP
        if n > 6 and s.null_space_gain > 0 and subgoal is None:
            ns = null_space_project(jac_flange, z + z_m if moving else z)
        torque = t_att + fade * z + s.null_space_gain * ns  # Eq. (14), alpha_att = 1
        if moving:  # the moving repulsion's share of the torque sets the step at least
            n0, nm = float(np.sqrt(torque @ torque)), float(np.sqrt(z_m @ z_m))
            torque = torque + z_m
            if nm > 0.0:
                scale = max(scale, nm / (n0 + nm))

        # Local minimum test over the horizon, then the escape force (Section 3).
        local_min = False
        trapped = False
        started = False
        if self._escape_left == 0 and self.detector.trapped():
            local_min = True
            self.local_minima += 1
            if s.escape and self.escapes < s.max_escapes:
                self._start_escape(att.force, f_rep_sum)
                started = True
            else:
                trapped = True
        escaping = self._escape_left > 0
        if escaping:
            f_esc = s.escape_gain * np.linalg.norm(att.force) * self._escape_dir
            torque = torque + jac_flange[:3].T @ f_esc
            self._escape_left -= 1
            if self._escape_left == 0:
                self.detector.clear()

        norm = float(np.linalg.norm(torque))
        if norm > 1e-12 and not trapped:
            dq = s.step_size * scale * torque / norm  # Eq. (16), scaled near the goal
            self.q = np.clip(self.q + dq, self.q_min, self.q_max)  # Eq. (17)
        self.detector.push(self.q)
        self.steps += 1
        return StepInfo(
            q=self.q.copy(),
            position_error=att.position_error,
            orientation_error=ang_err,
            reached=False,
            n_critical=n_crit,
            min_clearance=min_clear,
            local_minimum=local_min,
            escaping=escaping,
            escape_started=started,
            trapped=trapped,
            self_clearance=self_clear,
            n_moving=n_mov,
        )

    def _self_repulsion(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(torques (n,), Eq. (15) weights (n,), smallest self clearance [m]) of the
        self-collision pairs (:mod:`apf_mj.self_collision`) at the current kinematics."""
        s = self.settings
        n = self.robot.njoints
        pa, pb, clear = self.self_pairs.closest()
        dist = np.linalg.norm(pa - pb, axis=1)
        crit = (clear < s.self_influence_distance) & (dist >= 1e-12)
        torque, weights = np.zeros(n), np.zeros(n)
        if np.any(crit):
            mag = self._magnitude(clear[crit], s.self_influence_distance) / dist[crit]
            force = mag[:, None] * (pa[crit] - pb[crit])
            links = self.self_pairs.links[crit]
            inv = 1.0 / np.maximum(clear[crit], 1e-3)
            for pts, lk, f in ((pa[crit], links[:, 0], force), (pb[crit], links[:, 1], -force)):
                jac = self.kin.linear_jacobians(pts, lk)
                torque += np.einsum("kij,ki->j", jac, f)
                weights += (np.abs(jac).sum(axis=1) * inv[:, None]).sum(0)
        return torque, weights, float(clear.min())

    def _magnitude(self, clear, rho0: float) -> np.ndarray:
        """|F| of Eq. (12) with the repulsion profile at clearances ``clear`` [m]."""
        s = self.settings
        rho = np.maximum(clear, MIN_CLEARANCE)
        if s.repulsion_profile == "firas":
            return s.k_firas * (1.0 / rho - 1.0 / rho0) / rho / rho
        mag = s.k_rep / rho
        if s.repulsion_profile == "continuous":
            mag = mag * (1.0 - np.clip(clear, 0.0, None) / rho0)
        return mag

    def repulsive_forces(self, points, clear, radius, fidx) -> np.ndarray:
        """Forces [world] at critical points (k, 3) from their fields, with the profile applied
        (Eq. 12 and its variants: see ``repulsion_profile``)."""
        s = self.settings
        forces = np.empty((len(points), 3))
        gain = 1.0 if s.repulsion_profile == "firas" else s.k_rep
        for fi, field in enumerate(self.fields):
            m = fidx == fi
            if np.any(m):
                forces[m] = field.force(points[m], clear[m], radius[m], gain)
        rho0 = np.asarray(self._influence)[fidx]
        if s.repulsion_profile == "continuous":
            forces *= (1.0 - np.clip(clear, 0.0, None) / rho0)[:, None]
        elif s.repulsion_profile == "firas":
            # eta (1/rho - 1/rho_0) / rho^2 along the field's direction (|F| was 1/rho)
            rho = np.maximum(clear, MIN_CLEARANCE)
            forces *= (s.k_firas * (1.0 / rho - 1.0 / rho0) / rho)[:, None]
        return forces

    # -------------------------------------------------------------------------------------
    def _start_escape(self, f_att: np.ndarray, f_rep: np.ndarray) -> None:
        u = f_att / max(np.linalg.norm(f_att), 1e-12)
        e1 = f_rep - (f_rep @ u) * u
        if np.linalg.norm(e1) < 1e-9:
            ref = np.array([0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
            e1 = np.cross(u, ref)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        k = self.escapes % 4
        self._escape_dir = (e1, -e1, e2, -e2)[k]
        self._escape_left = self.settings.escape_steps
        self.escapes += 1
        self.detector.clear()
