"""Named layouts of the data the compiled kernels take: numpy structured dtypes.

A kernel receives a handful of arrays whose records have named fields (``params.k_rep``,
``joints[j].q_min``, ``fields[f].influence``), so the data flow reads like the numpy planner's.
Each layout is built once per planner (:mod:`apf_mj.planners.compiled`) from the robot description,
the obstacles and the settings; only ``q``, ``state`` and the detector's window change per step.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "CAPSULE",
    "FIELD",
    "JOINT",
    "MAX_JOINTS",
    "PACK_SIZE",
    "PARAMS",
    "PROFILES",
    "SAMPLE",
    "SELF_PAIR",
    "STATE",
    "WINDOW",
]

#: Floats of an obstacle's packed parameters (each kind names its slots in ``PACK``).
PACK_SIZE = 26
#: Most joints of an arm the STATE record holds a joint-space subgoal for.
MAX_JOINTS = 8

#: One joint of the arm: its fixed transform O_i in the previous frame (3x4: the chain's
#: origin, :mod:`apf_mj.robots.chain`; a modified-DH row's matrix before Eq. (1)) and range [rad].
JOINT = np.dtype(
    [
        ("origin", "f8", (3, 4)),
        ("q_min", "f8"),
        ("q_max", "f8"),
    ]
)

#: One link capsule: the index of its DH frame (0-based: link - 1) and its axis end points in
#: that frame [m].
CAPSULE = np.dtype([("frame", "i8"), ("p0", "f8", (3,)), ("p1", "f8", (3,))])

#: One sample on a capsule axis (the critical-point candidates): p0 + t (p1 - p0).
SAMPLE = np.dtype([("capsule", "i8"), ("t", "f8"), ("radius", "f8")])

#: One self-collision pair: capsule indices a, b (into the CAPSULE array) and their radii [m].
SELF_PAIR = np.dtype([("a", "i8"), ("b", "i8"), ("ra", "f8"), ("rb", "f8")])

#: One repulsive field: its obstacle's kind (index into apf_mj.obstacles.ALL_KINDS) and packed
#: parameters, the literal gantry variant flag, its influence distance rho_0 [m], the links it
#: acts on (bit j: link j + 1), whether it counts for the reported clearance (not the floor),
#: and whether its obstacle moves, with its velocity [m/s] (:ref:`moving`).
FIELD = np.dtype(
    [
        ("kind", "i8"),
        ("literal", "i8"),
        ("influence", "f8"),
        ("links", "i8"),
        ("obstacle", "i8"),
        ("prm", "f8", (PACK_SIZE,)),
        ("moving", "i8"),
        ("vel", "f8", (3,)),
    ]
)

#: ``repulsion_profile`` as an integer (see PlannerSettings).
PROFILES = {"paper": 0, "continuous": 1, "firas": 2}

#: The planner settings of one step (apf_mj.settings.PlannerSettings) and the goal.
PARAMS = np.dtype(
    [
        ("k_att_position", "f8"),
        ("k_att_orientation", "f8"),
        ("k_rep", "f8"),
        ("k_firas", "f8"),
        ("profile", "i8"),
        ("paper_weights", "i8"),
        ("position_tolerance", "f8"),
        ("orientation_tolerance", "f8"),
        ("slow_down_distance", "f8"),
        ("slow_down_angle", "f8"),
        ("fade_distance", "f8"),
        ("fade_angle", "f8"),
        ("step_size", "f8"),
        ("minimum_threshold", "f8"),
        ("escape", "i8"),
        ("max_escapes", "i8"),
        ("escape_steps", "i8"),
        ("escape_gain", "f8"),
        ("k_att_joint", "f8"),  # the joint-space subgoal attraction (apf-guided)
        ("k_joint_limit", "f8"),  # k_q of the joint-limit repulsion (0: off)
        ("joint_limit_distance", "f8"),  # rho_q [rad]
        ("self_influence", "f8"),  # rho_s [m] of the self-collision repulsion
        ("null_space_gain", "f8"),  # k_N of the null-space term (arms with > 6 joints)
        ("lookahead", "f8"),  # tau [s] of a moving obstacle's predicted clearance
        ("tcp", "f8", (3,)),  # the tool centre point in the last joint frame [m]
        ("tcp_rot", "f8", (3, 3)),  # ... and its orientation there
        ("goal_pos", "f8", (3,)),
        ("goal_quat", "f8", (4,)),
    ]
)

#: The planner's state between steps (escape) and what the last step saw (outputs).
STATE = np.dtype(
    [
        # carried from step to step
        ("escape_left", "i8"),  # steps the current escape force still acts
        ("escapes", "i8"),
        ("local_minima", "i8"),
        ("escape_dir", "f8", (3,)),
        # apf-guided: 1 = attract toward the joint configuration ``subgoal`` instead of the
        # flange goal (Eqs. 8-11); set by the guided planner between steps
        ("subgoal_mode", "i8"),
        ("subgoal", "f8", (MAX_JOINTS,)),
        # outputs of the last step
        ("reached", "i8"),
        ("n_critical", "i8"),
        ("n_moving", "i8"),  # critical points of moving obstacles
        ("local_minimum", "i8"),
        ("escaping", "i8"),
        ("escape_started", "i8"),
        ("trapped", "i8"),
        ("position_error", "f8"),
        ("orientation_error", "f8"),
        ("min_clearance", "f8"),
        ("self_clearance", "f8"),  # [m] smallest over the self-collision pairs (inf: none)
        ("n_self", "i8"),  # self-collision pairs within rho_s
        ("n_limit", "i8"),  # joint limits within rho_q
    ]
)

#: The local-minimum detector's bookkeeping (its window of configurations is separate arrays:
#: see apf_mj.local_minimum).
WINDOW = np.dtype([("count", "i8"), ("head", "i8"), ("has_last", "i8"), ("step_sum", "f8")])


# ---------------------------------------------------------------------------------------------
# Building the layouts from the project's objects
def pack_joints(robot, model=None) -> np.ndarray:
    """JOINT records of ``robot``; the ranges from ``model`` when given (the compiled scene's,
    which the reference planner clamps to), else the robot's own."""
    n = robot.njoints
    out = np.zeros(n, JOINT)
    out["origin"] = robot.chain.matrices()[:, :3, :]
    if model is not None:
        ids = [model.joint(name).id for name in robot.joint_names]
        out["q_min"], out["q_max"] = model.jnt_range[ids, 0], model.jnt_range[ids, 1]
    else:
        out["q_min"] = [lo for lo, _ in robot.joint_ranges]
        out["q_max"] = [hi for _, hi in robot.joint_ranges]
    return out


def pack_capsules(kin) -> np.ndarray:
    """CAPSULE records of the robot's capsules (an apf_mj.kinematics.Kinematics), in their order
    and with their axes as the numpy planner samples them (Kinematics.capsule_segments)."""
    ends = kin.capsule_ends_local()
    out = np.zeros(len(ends), CAPSULE)
    out["frame"] = np.asarray(kin.capsule_link) - 1
    out["p0"], out["p1"] = ends[:, 0], ends[:, 1]
    return out


def pack_self_pairs(robot, kin, enabled: bool = True) -> np.ndarray:
    """SELF_PAIR records of ``robot``'s self-collision pairs (none when not ``enabled``), their
    radii from the model (``kin``: an apf_mj.kinematics.Kinematics)."""
    pairs = robot.self_collision_pairs if enabled else ()
    out = np.zeros(len(pairs), SELF_PAIR)
    for k, (i, j) in enumerate(pairs):
        out[k] = (i, j, kin.capsule_radius[i], kin.capsule_radius[j])
    return out


def pack_samples(samples) -> np.ndarray:
    """SAMPLE records of an :class:`apf_mj.clearance.CapsuleSamples`."""
    out = np.zeros(len(samples), SAMPLE)
    out["capsule"] = samples.capsule
    out["t"] = samples.t
    out["radius"] = samples.radius
    return out


def pack_field(obstacle, *, literal: bool, influence: float, links, counts: bool) -> np.ndarray:
    """One FIELD record: ``obstacle``'s kind and parameters, the literal gantry variant flag,
    rho_0 [m], the links it acts on (booleans, link 1 first) and whether it counts for the
    reported clearance."""
    from .geometry import KIND_INDEX

    rec = np.zeros((), FIELD)
    rec["kind"] = KIND_INDEX[type(obstacle)]
    rec["literal"] = 1 if literal else 0
    rec["influence"] = influence
    rec["links"] = sum(1 << i for i, on in enumerate(links) if on)
    rec["obstacle"] = 1 if counts else 0
    prm = np.asarray(obstacle.pack(), dtype=float)
    if prm.size > PACK_SIZE:
        raise ValueError(f"{type(obstacle).__name__}.pack() has {prm.size} > {PACK_SIZE} floats")
    rec["prm"][: prm.size] = prm
    return rec


def pack_params(settings, goal, tcp=None) -> np.ndarray:
    """The PARAMS record of planner ``settings`` (apf_mj.settings.PlannerSettings), ``goal``
    (an apf_mj.scenario.Pose) and the robot's TCP in its last joint frame, a 4x4 transform
    (:attr:`apf_mj.robots.Robot.tcp_matrix`; None: that frame itself)."""
    s = settings
    p = np.zeros(1, PARAMS)
    r = p[0]
    for name in (
        "k_att_position",
        "k_att_orientation",
        "k_rep",
        "k_firas",
        "position_tolerance",
        "orientation_tolerance",
        "slow_down_distance",
        "slow_down_angle",
        "step_size",
        "minimum_threshold",
        "max_escapes",
        "escape_steps",
        "escape_gain",
    ):
        r[name] = getattr(s, name)
    r["fade_distance"], r["fade_angle"] = s.repulsion_fade_distance, s.repulsion_fade_angle
    r["k_att_joint"] = getattr(s, "guided_k_att_joint", 1.0)
    r["k_joint_limit"], r["joint_limit_distance"] = s.k_joint_limit, s.joint_limit_distance
    r["self_influence"] = s.self_influence_distance
    r["null_space_gain"] = s.null_space_gain
    r["lookahead"] = s.moving_lookahead
    t = np.eye(4) if tcp is None else np.asarray(tcp, dtype=float)
    r["tcp"], r["tcp_rot"] = t[:3, 3], t[:3, :3]
    r["profile"] = PROFILES[s.repulsion_profile]
    r["paper_weights"] = 1 if s.paper_weights else 0
    r["escape"] = 1 if s.escape else 0
    r["goal_pos"], r["goal_quat"] = goal.position, goal.quat
    return p
