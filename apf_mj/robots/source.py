"""Where a robot read from a file comes from, and what its reader found: :class:`RobotSource`
(a file and the two ends of its chain), :class:`ChainFile` (a reader's result, before
:func:`apf_mj.robots.files.assemble` makes a Robot of it), :class:`RobotFileError`, the
``package://`` search path and the mesh files' vertices, and the rigid-body arithmetic the
readers share. The readers (:mod:`apf_mj.robots.urdf`, :mod:`apf_mj.robots.mjcf_file`,
:mod:`apf_mj.robots.collision_matrix`) import this module and nothing above it.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ApfMjError
from .base import LinkGeom

__all__ = [
    "CONTINUOUS_RANGE",
    "MESH_SUFFIXES",
    "ChainFile",
    "RobotFileError",
    "RobotSource",
    "combine_inertia",
    "example_robot_data_share",
    "inertia_in",
    "matrix_quat",
    "mesh_vertices",
    "package_roots",
    "quat_matrix",
    "resolve_uri",
]

#: A continuous joint's range [rad]: two turns, so a wrap never hits a limit.
CONTINUOUS_RANGE = (-2 * np.pi, 2 * np.pi)
#: The mesh files MuJoCo reads.
MESH_SUFFIXES = (".stl", ".obj", ".msh")


class RobotFileError(ApfMjError, ValueError):
    """A robot file that cannot be used. The message: ``FILE: ELEMENT: expected WHAT``.

    Attributes:
        path: the file.
        element: the element (``joint 'elbow' <limit lower>``) or key.
        expected: what a valid one is.
    """

    def __init__(self, path: str | Path, element: str, expected: str):
        self.path, self.element, self.expected = str(path), element, expected
        super().__init__(f"{path}: {element}: expected {expected}")


@dataclass(frozen=True)
class RobotSource:
    """Where a robot comes from: a file and the chain's two ends (a scenario's ``robot`` table).

    Attributes:
        kind: "urdf" or "mjcf".
        path: the file's absolute path.
        base: the base link (URDF) or body (MJCF).
        tip: the tip link or body: the flange (with ``tip_site`` the site's body).
        tip_site: an MJCF site that is the flange ("" none).
        srdf: an SRDF file whose ``disable_collisions`` (and ``group_state``) apply ("": none;
            the self-collision pairs are then sampled).
        package_path: folders searched first for ``package://`` URIs.
        name: the robot's name (default: the file's robot or model name).
        joint_values: (joint, value) of joints off the chain held at a value other than 0 [m or
            rad] (a URDF's gripper fingers, open).
    """

    kind: str
    path: str
    base: str
    tip: str
    tip_site: str = ""
    srdf: str = ""
    package_path: tuple[str, ...] = ()
    name: str = ""
    joint_values: tuple[tuple[str, float], ...] = ()

    def __post_init__(self):
        if self.kind not in ("urdf", "mjcf"):
            raise ValueError(f"RobotSource.kind must be 'urdf' or 'mjcf', got {self.kind!r}")


@dataclass
class ChainFile:
    """What a reader found in a file, before :func:`assemble` (frames at q = 0, in the base
    link's frame; every geom and inertial already in its chain link's joint frame).

    ``links`` has n + 1 entries: the base's file-link name, then each joint's child.
    ``groups[k]`` names the file links riding on chain link k (0: the base).
    """

    path: str
    name: str
    joint_names: list[str]
    links: list[str]
    frames: np.ndarray  # (n + 1, 4, 4): F_0 = identity, F_1..F_n
    flange: np.ndarray  # 4x4, in frame n
    ranges: list[tuple[float, float]]
    speeds: list[float | None]
    efforts: list[float | None]
    collision: list[LinkGeom]
    visual: list[LinkGeom]
    # per chain link 0..n: (mass [kg], centre of mass [m], 3x3 inertia about it) in its frame
    inertia: list[tuple[float, np.ndarray, np.ndarray]]
    groups: list[list[str]]
    adjacent: set[frozenset[str]] = field(default_factory=set)
    disabled: set[frozenset[str]] | None = None  # None: sample them
    home: list[float] | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def njoints(self) -> int:
        return len(self.joint_names)


# ------------------------------------------------------------------------ files and packages


def package_roots(extra: Sequence[str | Path] = ()) -> list[Path]:
    """The folders ``package://NAME/...`` is looked up in, in order: ``extra`` (a scenario's
    ``package_path``), ``ROS_PACKAGE_PATH``'s entries, and the installed ``example-robot-data``
    package's share folder (and its ``robots/``), where there is one."""
    roots = [Path(p) for p in extra]
    roots += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    share = example_robot_data_share()
    if share is not None:
        roots += [share.parent, share / "robots"]
    return roots


def example_robot_data_share() -> Path | None:
    """The ``share/example-robot-data`` folder of the installed package, or None."""
    try:
        import cmeel  # type: ignore[import-untyped]  # example-robot-data's installer
    except ImportError:
        base = None
    else:
        base = Path(cmeel.__file__).parent
    candidates = []
    if base is not None:
        candidates.append(base.parent / "cmeel.prefix" / "share" / "example-robot-data")
    import sysconfig

    candidates.append(
        Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data"
    )
    return next((c for c in candidates if c.is_dir()), None)


def resolve_uri(
    uri: str, relative_to: Path, roots: Sequence[Path], path: str | Path, element: str
) -> Path:
    """The file a URDF or MJCF names: ``package://NAME/REST`` in the first root holding a
    folder NAME (or named NAME), ``file://`` or a plain path (relative to ``relative_to``).

    Raises:
        RobotFileError: no such file.
    """
    if uri.startswith("package://"):
        package, _, rest = uri[len("package://") :].partition("/")
        for root in roots:
            for folder in (root / package, root if root.name == package else None):
                if folder is not None and (folder / rest).is_file():
                    return (folder / rest).resolve()
        where = [str(r) for r in roots] or ["(none: set package_path or ROS_PACKAGE_PATH)"]
        raise RobotFileError(
            path, element, f"package {package!r} with the file {rest!r} in one of {where}"
        )
    target = Path(uri[len("file://") :] if uri.startswith("file://") else uri)
    if not target.is_absolute():
        target = relative_to / target
    if not target.is_file():
        raise RobotFileError(path, element, f"an existing file (there is none at {target})")
    return target.resolve()


@functools.lru_cache(maxsize=256)
def mesh_vertices(path: str, scale: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> np.ndarray:
    """A mesh file's vertices [m], scaled, in the frame the file gives them (MuJoCo reads the
    file and moves it to its centre of mass; this undoes that move: ``mesh_pos``,
    ``mesh_quat``). Shape (k, 3)."""
    import mujoco

    spec = mujoco.MjSpec()
    mesh = spec.add_mesh(name="m", file=path)
    mesh.scale = list(scale)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="m")
    model = spec.compile()
    return _declared_vertices(model, 0)


def _declared_vertices(model, mesh_id: int) -> np.ndarray:
    """Mesh ``mesh_id``'s vertices in its file's own frame (MuJoCo's centring undone)."""
    import mujoco

    adr, num = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
    v = np.asarray(model.mesh_vert[adr : adr + num], dtype=float)
    r = np.empty(9)
    mujoco.mju_quat2Mat(r, model.mesh_quat[mesh_id])
    return v @ r.reshape(3, 3).T + model.mesh_pos[mesh_id]


def quat_matrix(quat) -> np.ndarray:
    import mujoco

    r = np.empty(9)
    mujoco.mju_quat2Mat(r, np.asarray(quat, dtype=float))
    return r.reshape(3, 3)


def matrix_quat(r: np.ndarray) -> tuple[float, float, float, float]:
    """A rotation matrix's unit quaternion (w, x, y, z)."""
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r, dtype=float).ravel())
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def inertia_in(mass: float, com, inertia, t: np.ndarray):
    """A body's (mass, centre, inertia about the centre) moved by the rigid transform ``t``
    (4x4): the centre and the inertia expressed in the frame ``t`` maps into."""
    r = t[:3, :3]
    return mass, r @ np.asarray(com, dtype=float) + t[:3, 3], r @ np.asarray(inertia) @ r.T


def combine_inertia(parts):
    """One (mass, centre, inertia about the centre) of rigid parts (parallel axis theorem)."""
    mass = sum(m for m, _, _ in parts)
    if mass <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = sum(m * np.asarray(c) for m, c, _ in parts) / mass
    total = np.zeros((3, 3))
    for m, c, inertia in parts:
        d = np.asarray(c) - com
        total += inertia + m * ((d @ d) * np.eye(3) - np.outer(d, d))
    return mass, com, total
