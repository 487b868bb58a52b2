"""A scenario's MuJoCo scene: its robot, obstacles, a floor, lights, cameras, contact sensors.

Composed with ``mujoco.MjSpec`` in about 8 ms (measured on a 2-core machine; dm_control.mjcf
took about 100 ms for the same scene). Collision filtering: the robot's capsules have contype 1
/ conaffinity 2 and every obstacle and the floor contype 2 / conaffinity 1, so MuJoCo checks
robot-vs-obstacle and robot-vs-floor pairs only (the base has no collision geometry), plus the
robot's explicit self-collision ``<pair>`` elements (:mod:`apf_mj.robots.mjcf`). One contact sensor
per obstacle (and one for the floor) counts the contacts between the robot's subtree and that
obstacle, and reports the smallest contact distance; ``contact_self`` counts the contacts
between two of the robot's own geoms (both sides in the robot's subtree).

A moving obstacle (one with a ``path``, :mod:`apf_mj.motion`) is a mocap body, named like the
fixed ones (``obstacle_0``, ...): :meth:`Scene.move` puts it where its path has it before every
physics step, so the contact sensors judge the moving geometry. A scene with a ``[goal_path]``
(or built with ``goal_marker=True``, the viewer's teleoperation) also has a mocap body ``goal``
with visual geoms only (a sphere and three axes), placed at the goal pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .obstacles import Gantry, Obstacle
from .robots.mjcf import robot_spec
from .scenario import Scenario

__all__ = ["Scene", "build_scene", "CAMERAS", "OFFSCREEN_SIZE", "look_at_xyaxes"]

CAMERAS = ("three_quarter", "gantry_axis", "top")
#: (width, height) [px] of the scene's offscreen buffer: the largest video frame.
OFFSCREEN_SIZE = (1920, 1080)
#: The sky's colours (a skybox gradient): overhead and at the horizon.
SKY_TOP = (0.52, 0.68, 0.86)
SKY_HORIZON = (0.93, 0.95, 0.97)


def look_at_xyaxes(pos, target, up=(0.0, 0.0, 1.0)) -> list[float]:
    """MuJoCo camera ``xyaxes`` for a camera at ``pos`` looking at ``target`` [m]."""
    pos, target, up = (np.asarray(v, dtype=float) for v in (pos, target, up))
    f = target - pos
    f /= np.linalg.norm(f)
    x = np.cross(f, up)
    if np.linalg.norm(x) < 1e-9:  # looking along `up`: any right vector will do
        x = np.cross(f, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, f)
    return [float(v) for v in (*x, *y)]


@dataclass
class Scene:
    """A compiled scene and the names and sensor addresses the episode code reads."""

    scenario: Scenario
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    obstacle_bodies: tuple[str, ...]
    contact_sensors: tuple[str, ...]  # one per obstacle, in the scenario's order
    floor_sensor: str
    self_sensor: str = "contact_self"
    goal_marker: bool = False  # a mocap body "goal" shows the goal pose

    def __post_init__(self):
        m = self.model
        from .motion import Motion

        self.motion = Motion(self.scenario)
        # (mocap id, path) of each moving obstacle, and the goal marker's mocap id (or -1)
        # (obstacle index, mocap id) of each moving obstacle
        self._moving = [
            (i, int(m.body(self.obstacle_bodies[i]).mocapid[0])) for i in self.motion.moving
        ]
        self.goal_mocap = int(m.body("goal").mocapid[0]) if self.goal_marker else -1
        # sensordata addresses of the "found" counts: read as one array every physics step
        self._contact_adr = np.array(
            [m.sensor_adr[m.sensor(s).id] for s in self.contact_sensors], dtype=int
        )
        self._floor_adr = int(m.sensor_adr[m.sensor(self.floor_sensor).id])
        self._self_adr = int(m.sensor_adr[m.sensor(self.self_sensor).id])
        self._all_adr = self.sensor_addresses()

    def sensor_addresses(self) -> np.ndarray:
        """The ``sensordata`` addresses of every contact sensor's "found" count: the obstacles',
        the floor's and the self-collision one (the lockstep engine reads them per step)."""
        return np.concatenate([self._contact_adr, [self._floor_adr, self._self_adr]]).astype(int)

    def contact_counts(self, data: mujoco.MjData) -> tuple[int, int, int]:
        """(robot-obstacle, robot-floor, self) contacts MuJoCo found in ``data``: one read of
        the sensors when there are none (the common case: ~1 us)."""
        found = data.sensordata[self._all_adr]
        if not found.any():
            return 0, 0, 0
        return self.obstacle_contacts(data), self.floor_contacts(data), self.self_contacts(data)

    def obstacle_contacts(self, data: mujoco.MjData) -> int:
        """Robot-obstacle contacts MuJoCo found in ``data`` (after a forward or a step)."""
        return int(data.sensordata[self._contact_adr].sum())

    def floor_contacts(self, data: mujoco.MjData) -> int:
        """Robot-floor contacts MuJoCo found in ``data``."""
        return int(data.sensordata[self._floor_adr])

    def self_contacts(self, data: mujoco.MjData) -> int:
        """Contacts between two of the robot's own geoms (its self-collision pairs)."""
        return int(data.sensordata[self._self_adr])

    def move(self, data: mujoco.MjData, t: float, motion=None) -> None:
        """Put the moving obstacles' mocap bodies, and the goal marker when the goal follows a
        path, where they are at time t [s] (call before ``mj_step`` / ``mj_forward``).

        ``motion``: the :class:`~apf_mj.motion.Motion` to follow (default this scene's
        scenario's; a sweep reuses a scene for problems whose paths differ)."""
        motion = motion or self.motion
        for i, mid in self._moving:
            path = motion.paths[i]
            data.mocap_pos[mid] = path.position(t)
            if path.oriented:
                data.mocap_quat[mid] = path.quat(t)
        if self.goal_mocap >= 0 and motion.goal_path is not None:
            gp = motion.goal_path
            data.mocap_pos[self.goal_mocap] = gp.position(t)
            data.mocap_quat[self.goal_mocap] = gp.quat(t)

    def set_goal_marker(self, data: mujoco.MjData, pose) -> None:
        """Put the goal marker at ``pose`` (a :class:`~apf_mj.pose.Pose`)."""
        if self.goal_mocap >= 0:
            data.mocap_pos[self.goal_mocap] = pose.position
            data.mocap_quat[self.goal_mocap] = pose.quat

    def goal_marker_pose(self, data: mujoco.MjData):
        """The goal marker's pose in ``data`` (the teleoperated goal), a Pose."""
        from .pose import Pose

        p, q = data.mocap_pos[self.goal_mocap], data.mocap_quat[self.goal_mocap]
        n = float(np.linalg.norm(q)) or 1.0
        return Pose(
            (float(p[0]), float(p[1]), float(p[2])),
            (float(q[0] / n), float(q[1] / n), float(q[2] / n), float(q[3] / n)),
        )

    def to_xml(self) -> str:
        """The composed scene as MJCF text (meshes inline), for MuJoCo's own viewer."""
        return self.spec.to_xml()


def _add_contact_sensor(spec: mujoco.MjSpec, name: str, body: str) -> None:
    s = spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_CONTACT)
    s.objtype = mujoco.mjtObj.mjOBJ_XBODY  # subtree1 = the robot's base: every link
    s.objname = "base"
    s.reftype = mujoco.mjtObj.mjOBJ_BODY
    s.refname = body
    s.intprm = [1 | 8, 1, 1]  # data = "found dist", reduce = "mindist", num = 1


def _add_goal_marker(spec: mujoco.MjSpec, goal) -> None:
    """A mocap body ``goal`` at the goal pose: a translucent sphere and its x, y, z axes (red,
    green, blue), visual only (no contacts, group 2)."""
    body = spec.worldbody.add_body(
        name="goal", pos=list(goal.position), quat=list(goal.quat), mocap=True
    )
    body.explicitinertial = True
    body.mass = 1.0
    body.inertia = [1.0, 1.0, 1.0]
    visual = {"contype": 0, "conaffinity": 0, "group": 2}
    body.add_geom(
        name="goal_marker",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.025, 0, 0],
        rgba=[1.0, 0.75, 0.1, 0.6],
        **visual,
    )
    for k, rgba in enumerate(([0.9, 0.1, 0.1, 1], [0.1, 0.8, 0.1, 1], [0.1, 0.2, 0.9, 1])):
        end = [0.0, 0.0, 0.0]
        end[k] = 0.07
        body.add_geom(
            name=f"goal_axis_{'xyz'[k]}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0.0, 0.0, 0.0, *end],
            size=[0.004, 0, 0],
            rgba=rgba,
            **visual,
        )


def build_scene(scenario: Scenario, *, goal_marker: bool | None = None) -> Scene:
    """Compose and compile the scene of ``scenario`` (its robot: ``scenario.robot``).

    ``goal_marker``: add the mocap goal marker (default: when the goal follows a path)."""
    spec = robot_spec(scenario.robot_description)
    spec.modelname = f"apf_mj_{scenario.name}"
    spec.option.timestep = scenario.simulation.timestep
    spec.visual.global_.offwidth, spec.visual.global_.offheight = OFFSCREEN_SIZE
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    # A sky: light blue overhead to white at the horizon, the haze (the floor's far edge) in
    # the horizon's colour.
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=list(SKY_TOP),
        rgb2=list(SKY_HORIZON),
        width=256,
        height=6 * 256,
    )
    spec.visual.rgba.haze = [*SKY_HORIZON, 1.0]

    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.50, 0.53, 0.57],
        rgb2=[0.43, 0.46, 0.50],
        width=256,
        height=256,
    )
    mat = spec.add_material(name="floor", texrepeat=[8, 8], reflectance=0.0)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    world = spec.worldbody
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3, 3, 0.05],
        pos=[0, 0, scenario.planner.floor_height],
        material="floor",
        contype=2,
        conaffinity=1,
        group=0,
    )
    world.add_light(name="key", pos=[1.5, -1.5, 3.0], dir=[-0.4, 0.4, -1.0], castshadow=True)
    world.add_light(name="fill", pos=[-1.5, 1.0, 2.5], dir=[0.5, -0.2, -1.0], castshadow=False)

    names = []
    paths = scenario.obstacle_paths or (None,) * len(scenario.obstacles)
    for i, obstacle in enumerate(scenario.obstacles):
        name = f"obstacle_{i}"
        obstacle.add_to_spec(spec, name)
        if paths[i] is not None:  # a moving obstacle: MuJoCo moves it as a mocap body
            spec.body(name).mocap = True
        names.append(name)
    if goal_marker is None:
        goal_marker = scenario.goal_path is not None
    if goal_marker:
        _add_goal_marker(spec, scenario.goal)

    _add_cameras(spec, scenario.obstacles)
    sensors = []
    for name in names:
        _add_contact_sensor(spec, f"contact_{name}", name)
        sensors.append(f"contact_{name}")
    s = spec.add_sensor(name="contact_floor", type=mujoco.mjtSensor.mjSENS_CONTACT)
    s.objtype = mujoco.mjtObj.mjOBJ_XBODY
    s.objname = "base"
    s.reftype = mujoco.mjtObj.mjOBJ_GEOM
    s.refname = "floor"
    s.intprm = [1 | 8, 1, 1]
    s = spec.add_sensor(name="contact_self", type=mujoco.mjtSensor.mjSENS_CONTACT)
    s.objtype = s.reftype = mujoco.mjtObj.mjOBJ_XBODY  # both sides in the robot's subtree
    s.objname = s.refname = "base"
    s.intprm = [1 | 8, 1, 1]

    try:
        model = spec.compile()
    except ValueError as exc:  # MuJoCo's compiler: "Error: fromto points too close in geom ..."
        from .errors import ScenarioError

        why = "; ".join(x.strip() for x in str(exc).splitlines() if x.strip())
        raise ScenarioError(
            scenario.path, "(scene)", f"a scene MuJoCo can compile (it says: {why[:300]})"
        ) from None
    return Scene(
        scenario,
        spec,
        model,
        tuple(names),
        tuple(sensors),
        "contact_floor",
        goal_marker=goal_marker,
    )


def _add_cameras(spec: mujoco.MjSpec, obstacles: tuple[Obstacle, ...]) -> None:
    world = spec.worldbody
    target = np.array([0.35, 0.25, 0.3])
    pos = np.array([0.85, -1.55, 1.05])
    world.add_camera(name="three_quarter", pos=pos.tolist(), xyaxes=look_at_xyaxes(pos, target))
    gantry = next((o for o in obstacles if isinstance(o, Gantry)), None)
    if gantry is not None:
        axis = np.asarray(gantry.axis, dtype=float) / np.linalg.norm(gantry.axis)
        centre = np.asarray(gantry.center, dtype=float)
        # From in front of the front face (the side facing the robot base), along the bore axis.
        side = 1.0 if np.dot(-centre, axis) >= 0 else -1.0
        cpos = centre + side * axis * (gantry.length / 2 + 2.2 * gantry.outer_radius + 0.6)
        up = (0.0, 0.0, 1.0) if abs(axis[2]) < 0.9 else (0.0, 1.0, 0.0)
        world.add_camera(
            name="gantry_axis", pos=cpos.tolist(), xyaxes=look_at_xyaxes(cpos, centre, up)
        )
    else:
        cpos = np.array([0.35, -2.2, 0.6])
        world.add_camera(name="gantry_axis", pos=cpos.tolist(), xyaxes=look_at_xyaxes(cpos, target))
    world.add_camera(name="top", pos=[0.35, 0.25, 3.2], xyaxes=[1, 0, 0, 0, 1, 0])
