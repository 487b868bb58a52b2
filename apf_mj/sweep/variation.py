"""Scene variations and goal queries: MotionBenchMaker's way of drawing a problem from a scene.

A sweep's ``[variation]`` table perturbs the whole scene and then single obstacles, and its
``[[goal_query]]`` tables place the goal relative to an obstacle, as MotionBenchMaker's scene
sampler and problem generator do (Chamzas et al., IEEE RA-L 2022; KavrakiLab/motion_bench_maker
``src/scene_sampler.cpp`` and ``src/problem_generator.cpp``, on robowflex's ``Scene``):

* **World.** One pose ``W`` per problem moves every obstacle: ``P <- F W F^-1 P``, where ``F``
  is the frame the variation acts in, given in the robot's base frame (``frame_position``,
  ``frame_quat``; MotionBenchMaker's: the robot file's root link, so for its UR5 the floor under
  the pedestal, and for its Panda the base). ``W``'s translation is drawn per axis from
  ``position`` (uniform on +-position, or normal with that standard deviation) and its rotation
  is ``Rx(roll) Ry(pitch) Rz(yaw)`` with each angle uniform on +-``rpy`` (robowflex's
  ``TF::sampleOrientationUniform``; pitch as robowflex draws it, ``acos(U(cos(b + pi/2),
  cos(-b + pi/2))) - pi/2``).
* **Objects.** Each ``[[variation.objects]]`` entry draws a pose ``L`` of the same kind for each
  obstacle it lists, one draw per obstacle, applied in the obstacle's own frame: ``P <- P L``
  (robowflex's ``moveObjectLocal``), after the world's.
* **Goal queries.** A problem's goal is one of the queries, drawn uniformly: the obstacle's
  drawn pose times the query's pose (``position``, ``quat``: the TCP in the obstacle's frame).
  The importer (:mod:`apf_mj.readers.mbm`) folds MotionBenchMaker's ``ee_offset`` and the arm's
  tool into that pose.

Draws come from the problem's own generator (seed, index), world first, then the objects in
file order, then the query. Spheres take the translation only (they have no orientation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..pose import Pose
from ..rotations import matrix_to_quat, quat_to_matrix

__all__ = ["DISTRIBUTIONS", "GoalQuery", "PoseNoise", "SceneVariation", "query_goal"]

#: How a translation is drawn: uniform on +-position, or normal with standard deviation position.
DISTRIBUTIONS = ("uniform", "gaussian")


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def pose_matrix(position, quat) -> np.ndarray:
    """The 4x4 transform of a position [m] and a unit quaternion (w, x, y, z)."""
    t = np.eye(4)
    t[:3, :3] = quat_to_matrix(quat)
    t[:3, 3] = position
    return t


@dataclass(frozen=True)
class PoseNoise:
    """A random pose: translation per axis from ``position`` [m] (uniform on +-position or
    normal with that standard deviation), rotation ``Rx Ry Rz`` with each angle uniform on
    +-``rpy`` [rad] (module docstring)."""

    position: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distribution: str = "uniform"

    def __post_init__(self):
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(f"PoseNoise.distribution: expected one of {DISTRIBUTIONS}")

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        """One pose, a 4x4 transform."""
        pos = np.asarray(self.position, dtype=float)
        if self.distribution == "uniform":
            p = rng.uniform(-pos, pos)
        else:
            p = rng.normal(0.0, 1.0, 3) * pos
        br, bp, by = (float(b) for b in self.rpy)
        roll = rng.uniform(-min(br, math.pi), min(br, math.pi))
        bp = min(bp, math.pi / 2)
        lo, hi = math.cos(-bp + math.pi / 2), math.cos(bp + math.pi / 2)
        pitch = math.acos(min(max(rng.uniform(min(lo, hi), max(lo, hi)), -1.0), 1.0)) - math.pi / 2
        yaw = rng.uniform(-min(by, math.pi), min(by, math.pi))
        t = np.eye(4)
        t[:3, :3] = _rx(roll) @ _ry(pitch) @ _rz(yaw)
        t[:3, 3] = p
        return t


@dataclass(frozen=True)
class SceneVariation:
    """A sweep's ``[variation]`` (module docstring).

    Attributes:
        frame: the frame the world variation acts in, in the base frame: (position, quat w x y z).
        world: the whole scene's random pose, or None.
        objects: (obstacle indices, their random pose) pairs, applied in order.
    """

    frame: tuple[tuple[float, float, float], tuple[float, float, float, float]]
    world: PoseNoise | None
    objects: tuple[tuple[tuple[int, ...], PoseNoise], ...] = ()

    def apply(self, obstacles, rng: np.random.Generator) -> list:
        """The obstacles moved by one draw (world, then each listed obstacle)."""
        poses = [_obstacle_pose(o) for o in obstacles]
        if self.world is not None:
            f = pose_matrix(*self.frame)
            w = f @ self.world.draw(rng) @ np.linalg.inv(f)
            poses = [w @ p for p in poses]
        for indices, noise in self.objects:
            for i in indices:
                poses[i] = poses[i] @ noise.draw(rng)
        return [_posed(o, p) for o, p in zip(obstacles, poses)]


@dataclass(frozen=True)
class GoalQuery:
    """A goal relative to obstacle ``obstacle``: the TCP at (``position``, ``quat``) in its
    frame. ``name`` says which (MotionBenchMaker's ``object_tag``)."""

    obstacle: int
    position: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    name: str = ""


def query_goal(queries, obstacles, rng: np.random.Generator) -> tuple[Pose, int]:
    """A goal drawn uniformly among ``queries`` on the (drawn) ``obstacles``, and its index."""
    k = int(rng.integers(len(queries)))
    q = queries[k]
    t = _obstacle_pose(obstacles[q.obstacle]) @ pose_matrix(q.position, q.quat)
    return Pose.from_matrix(t), k


def _turns(o) -> bool:
    """Whether the obstacle's kind takes an orientation quaternion (a box, a cylinder)."""
    return any(p.name == "quat" for p in type(o).PARAMS)


def _obstacle_pose(o) -> np.ndarray:
    t = np.eye(4)
    if _turns(o):
        t[:3, :3] = o.rotation
    t[:3, 3] = o.center
    return t


def _posed(o, t: np.ndarray):
    """``o`` moved to the pose ``t`` (a kind without an orientation: its centre only)."""
    if not _turns(o):
        return o.moved(t[:3, 3])
    return o.moved(t[:3, 3], tuple(float(x) for x in matrix_to_quat(t[:3, :3])))
