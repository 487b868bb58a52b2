"""MotionBenchMaker problem sets as apf-mj scenarios and sweeps (``apf-mj mbm``).

MotionBenchMaker (Chamzas et al., "MotionBenchMaker: A Tool to Generate and Benchmark Motion
Planning Datasets", IEEE RA-L 2022; github.com/KavrakiLab/motion_bench_maker) describes a problem
set with four YAML files: a nominal scene, a variation file, queries and a problem spec per robot.
:func:`import_problem` reads a problem spec (``configs/problems/<set>_<robot>.yaml``; its
``package://motion_bench_maker/...`` paths resolve against the checkout the file sits in) and
writes two files: ``NAME.toml``, the nominal scene as a scenario, and ``NAME_sweep.toml``, a
sweep whose problems are drawn as MotionBenchMaker's generator draws them
(:mod:`apf_mj.sweep.variation`).

How each field maps (the frames are robowflex's and MoveIt's, read from their sources):

* ``scene``: each ``collision_objects`` entry's primitives become obstacles: ``box`` (full
  ``dimensions`` [x, y, z]) a box, ``cylinder`` (``[height, radius]``, axis along local z) a
  cylinder, ``sphere`` (``[radius]``) a sphere; ``primitive_poses`` (``orientation`` x, y, z, w)
  their poses. Their ``frame_id`` (``base_link``) is the robot's base link: for the UR5
  ``T_root_base_link = Trans(0, 0, 0.9144) Rz(1.57)`` (the UR5 of MotionBenchMaker stands on a
  0.9144 m pedestal, ``ur5_robotiq_robot_limited_small_table``), for the Panda the root
  ``panda_link0``. Meshes and URDF scenes (``kitchen``, ``table_bars``) are refused.
* ``base_offset``: moves every object in the root frame (``P = O B P_nominal``); the robot
  stays at the root. The scenario's obstacles are these poses in apf-mj's base frame (for the
  UR5, ROS's ``base``: ``base_link`` turned by pi about z, where the built-in UR5's frame 0 is).
* ``variation``: the ``World`` entry is the sweep's world noise, acting in the root frame
  (``frame_position`` / ``frame_quat`` give the root in the base frame); every other entry is an
  object noise on the obstacles it names (``P <- P L``). Positions are drawn uniformly, as the
  published datasets were (robowflex before 2023-05 drew its "gaussian" uniformly too).
* ``queries``: each ``goal_queries`` entry gives one goal query per object it names: the IK tip's
  target is ``P(object) offset ee_offset^-1`` (MotionBenchMaker's ``setStateFromQuery``); the
  query's pose here is that, times the tip-to-flange transform and the tool, so it is the TCP's.
  ``start_queries`` are refused (``table_under_pick``: not yet). The tolerances are not used:
  the goal is the query's exact pose.
* ``ee_offset``: folded into each query, as above. The IK tip is the UR5's ``ee_link`` (its x
  axis is the approach; the flange ``tool0``'s z) and the Panda's ``panda_link8`` (its flange).
* ``robot_description``: ``ur5.yaml`` is the built-in UR5 with a tool standing in for the Robotiq
  2F-85 (:data:`UR5_TOOL`); ``panda.yaml`` the packaged Panda (``robot = "panda"``, its hand on
  the flange, fingers closed). The start is the file's ``robot_state`` (its arm joints).
* ``samples``: the sweep's problems (``--samples`` overrides it); ``--seed``: the sweep's seed.

A bad file gets one line naming the file, the key and what is supported
(:class:`~apf_mj.errors.ScenarioError`, exit code 2).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..robots.base import Tool
from ..rotations import matrix_to_quat, quat_to_matrix

__all__ = ["UR5_TOOL", "MbmProblem", "import_problem", "read_problem"]

#: The tool standing in for the UR5's Robotiq 2F-85 gripper: a capsule 0.12 m long, 0.04 m in
#: radius, along the flange's z (the approach axis; MotionBenchMaker's ``ee_link`` x). The
#: gripper's base sits 0.035 m past ``ee_link``, its finger links reach about 0.14 m; the capsule
#: covers the body and the fingers closed, not the open fingers, which close around a can at the
#: goal (with a capsule over them every can goal would be in contact).
UR5_TOOL = Tool(length=0.12, radius=0.04)
#: MotionBenchMaker's UR5: its base link in the URDF root (the pedestal's foot).
UR5_BASE_LINK = (0.0, 0.0, 0.9144, 1.57)  # x, y, z [m], yaw [rad]
#: The built-in UR5's frame 0 is ROS's ``base``: ``base_link`` turned by -pi about z.
UR5_BASE_TO_BASE_LINK_YAW = math.pi
#: ROS's UR ``ee_link`` and ``tool0`` on wrist_3_link (ur_description: both at (0, 0.0823, 0),
#: ee_link rpy (0, 0, pi/2), tool0 rpy (-pi/2, 0, 0)): their orientations there.
_EE_LINK_RPY = (0.0, 0.0, math.pi / 2)
_TOOL0_RPY = (-math.pi / 2, 0.0, 0.0)


def ee_link_in_tool0() -> np.ndarray:
    """The UR's ``ee_link`` in its flange ``tool0`` (4x4): a pure rotation taking ee_link's x
    (MotionBenchMaker's approach axis) to tool0's z."""
    from ..robots.urdf import rpy_matrix

    t = np.eye(4)
    t[:3, :3] = rpy_matrix(_TOOL0_RPY).T @ rpy_matrix(_EE_LINK_RPY)
    return t


#: The variants of every imported sweep.
IMPORTED_PLANNERS = ("apf", "apf-guided", "mink", "ompl")
#: The robots MotionBenchMaker's problem specs may name, by their robot file.
ROBOTS = {"ur5.yaml": "ur5", "panda.yaml": "panda"}
_ARM_JOINTS = {
    "ur5": (
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    ),
    "panda": tuple(f"panda_joint{i}" for i in range(1, 8)),
}


def _rz(yaw: float) -> np.ndarray:
    t = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    t[:2, :2] = [[c, -s], [s, c]]
    return t


def _pose(position, quat_xyzw) -> np.ndarray:
    x, y, z, w = quat_xyzw
    t = np.eye(4)
    t[:3, :3] = quat_to_matrix((w, x, y, z))
    t[:3, 3] = position
    return t


def _wxyz(r: np.ndarray) -> list[float]:
    q = matrix_to_quat(r)
    return [round(float(x), 12) for x in q]


def _vec(t: np.ndarray) -> list[float]:
    return [round(float(x), 12) for x in t[:3, 3]]


class _Yaml:
    """One YAML file and the typed look-ups that raise ScenarioError (file, key, expected)."""

    def __init__(self, path: Path):
        try:
            import yaml  # type: ignore[import-untyped]
        except ImportError:
            raise ScenarioError(
                path, "(file)", 'PyYAML to read MotionBenchMaker files: pip install "apf-mj[mbm]"'
            ) from None
        self.path = path
        try:
            self.data = yaml.safe_load(path.read_text())
        except OSError as exc:
            raise ScenarioError(path, "(file)", f"a readable file ({exc.strerror})") from None
        except yaml.YAMLError as exc:
            why = " ".join(str(exc).split())[:200]
            raise ScenarioError(path, "(file)", f"well-formed YAML ({why})") from None

    def fail(self, key: str, expected: str, got: Any = None):
        raise ScenarioError(self.path, key, expected, got)

    def get(self, d: Any, key: str, where: str = "") -> Any:
        full = f"{where}{key}"
        if not isinstance(d, dict) or key not in d:
            self.fail(full, "a value (it is missing)")
        return d[key]

    def numbers(self, v: Any, key: str, n: int) -> list[float]:
        ok = isinstance(v, list) and len(v) == n
        ok = ok and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        if not ok or not all(math.isfinite(x) for x in v):
            self.fail(key, f"{n} finite numbers", v)
        return [float(x) for x in v]

    def pose(self, d: Any, key: str) -> np.ndarray:
        p = self.numbers(self.get(d, "position", key + "."), f"{key}.position", 3)
        q = self.numbers(self.get(d, "orientation", key + "."), f"{key}.orientation", 4)
        if not np.linalg.norm(q) > 1e-9:
            self.fail(f"{key}.orientation", "a non-zero quaternion (x, y, z, w)", q)
        return _pose(p, np.asarray(q) / np.linalg.norm(q))


def _package_root(problem: Path) -> Path:
    """The motion_bench_maker checkout a file sits in (the parent of its ``configs`` folder)."""
    for folder in problem.resolve().parents:
        if folder.name == "configs":
            return folder.parent
    return problem.resolve().parent


def _resolve(doc: _Yaml, root: Path, key: str, value: Any) -> Path:
    if not isinstance(value, str) or not value:
        doc.fail(key, "a file path or package://motion_bench_maker/... URI", value)
    prefix = "package://motion_bench_maker/"
    if value.startswith("package://") and not value.startswith(prefix):
        doc.fail(key, f"a {prefix}... URI (other packages are not read)", value)
    path = root / value[len(prefix) :] if value.startswith(prefix) else doc.path.parent / value
    if not path.is_file():
        doc.fail(key, f"an existing file (there is none at {path})", value)
    return path


class MbmProblem:
    """A MotionBenchMaker problem spec, read (module docstring): its robot, obstacles (in
    apf-mj's base frame), start, goal queries and variation."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        spec = _Yaml(self.path)
        if not isinstance(spec.data, dict):
            spec.fail("(file)", "a MotionBenchMaker problem spec (a mapping of keys)", spec.data)
        root = _package_root(self.path)
        files = {
            k: _resolve(spec, root, k, spec.get(spec.data, k))
            for k in ("robot_description", "scene", "queries", "variation")
        }
        self.files = files
        self.name = self.path.stem
        rfile = files["robot_description"].name
        if rfile not in ROBOTS:
            spec.fail("robot_description", f"one of {sorted(ROBOTS)} (the arms apf-mj has)", rfile)
        self.robot = ROBOTS[rfile]
        self.samples = spec.get(spec.data, "samples")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            spec.fail("samples", "a whole number >= 1", self.samples)
        base_offset = spec.pose(spec.get(spec.data, "base_offset"), "base_offset")
        ee_offset = spec.pose(spec.get(spec.data, "ee_offset"), "ee_offset")
        # frames: root (MBM's world), base_link (the scene's frame_id), apf-mj's base
        if self.robot == "ur5":
            x, y, z, yaw = UR5_BASE_LINK
            base_link = _rz(yaw)
            base_link[:3, 3] = (x, y, z)
            base = base_link @ _rz(-UR5_BASE_TO_BASE_LINK_YAW)
            tip_to_tcp = np.linalg.inv(ee_link_in_tool0()) @ UR5_TOOL.matrix()
        else:
            base_link = np.eye(4)
            base = np.eye(4)
            tip_to_tcp = np.eye(4)
        self.tool = UR5_TOOL if self.robot == "ur5" else None
        self.root_in_base = np.linalg.inv(base)
        self.ids, self.obstacles = self._scene(files["scene"], base_link, base_offset)
        self.start = self._start(files["robot_description"])
        self.queries = self._queries(files["queries"], ee_offset, tip_to_tcp)
        self.world, self.objects = self._variation(files["variation"])

    def _scene(self, path: Path, base_link: np.ndarray, offset: np.ndarray):
        if path.suffix != ".yaml":
            raise ScenarioError(
                self.path,
                "scene",
                "a YAML scene of boxes, cylinders and spheres (URDF scenes, "
                "as kitchen's and table_bars', are not read)",
                path.name,
            )
        doc = _Yaml(path)
        world = doc.get(doc.data, "world")
        objects = doc.get(world, "collision_objects", "world.")
        if not isinstance(objects, list) or not objects:
            doc.fail("world.collision_objects", "a non-empty list of objects", objects)
        ids, out = [], []
        for k, obj in enumerate(objects):
            key = f"world.collision_objects[{k}]"
            oid = doc.get(obj, "id", key + ".")
            if "meshes" in obj and obj["meshes"]:
                doc.fail(f"{key}.meshes", "boxes, cylinders and spheres (meshes are not read)")
            frame = (obj.get("header") or {}).get("frame_id", "")
            if frame not in ("", "base_link", "world"):
                doc.fail(f"{key}.header.frame_id", "'base_link' or the root frame", frame)
            frame_tf = base_link if frame == "base_link" else np.eye(4)
            prims = doc.get(obj, "primitives", key + ".")
            poses = doc.get(obj, "primitive_poses", key + ".")
            if (
                not isinstance(prims, list)
                or not isinstance(poses, list)
                or len(prims) != len(poses)
            ):
                doc.fail(f"{key}.primitives", "a list with one primitive_poses entry each", prims)
            obj_tf = doc.pose(obj["pose"], f"{key}.pose") if "pose" in obj else np.eye(4)
            for j, (prim, ppose) in enumerate(zip(prims, poses)):
                pk = f"{key}.primitives[{j}]"
                t = (
                    self.root_in_base
                    @ offset
                    @ frame_tf
                    @ obj_tf
                    @ doc.pose(ppose, f"{key}.primitive_poses[{j}]")
                )
                out.append(self._obstacle(doc, pk, prim, t))
                ids.append(str(oid) if len(prims) == 1 else f"{oid}_{j}")
        return ids, out

    @staticmethod
    def _obstacle(doc: _Yaml, key: str, prim: Any, t: np.ndarray) -> dict:
        kind = str(doc.get(prim, "type", key + ".")).lower()
        dims = doc.get(prim, "dimensions", key + ".")
        center = _vec(t)
        if kind == "box":
            d = doc.numbers(dims, f"{key}.dimensions", 3)
            return {"type": "box", "center": center, "size": d, "quat": _wxyz(t[:3, :3])}
        if kind == "cylinder":
            h, r = doc.numbers(dims, f"{key}.dimensions", 2)
            return {
                "type": "cylinder",
                "center": center,
                "radius": r,
                "length": h,
                "quat": _wxyz(t[:3, :3]),
            }
        if kind == "sphere":
            (r,) = doc.numbers(dims, f"{key}.dimensions", 1)
            return {"type": "sphere", "center": center, "radius": r}
        doc.fail(f"{key}.type", "box, cylinder or sphere", kind)
        raise AssertionError  # unreachable: fail raises

    def _start(self, path: Path) -> list[float]:
        doc = _Yaml(path)
        js = doc.get(doc.get(doc.data, "robot_state"), "joint_state", "robot_state.")
        names = doc.get(js, "name", "robot_state.joint_state.")
        values = doc.get(js, "position", "robot_state.joint_state.")
        if not isinstance(names, list) or not isinstance(values, list) or len(names) != len(values):
            doc.fail("robot_state.joint_state", "name and position lists of one length")
        by_name = dict(zip(names, values))
        q = []
        for j in _ARM_JOINTS[self.robot]:
            if j not in by_name:
                doc.fail("robot_state.joint_state.name", f"the arm joint {j!r}", names)
            q.append(float(by_name[j]))
        return q

    def _index(self, doc: _Yaml, key: str, name: Any) -> int:
        if name not in self.ids:
            doc.fail(key, f"an object of the scene ({', '.join(self.ids)})", name)
        return self.ids.index(name)

    def _queries(self, path: Path, ee_offset: np.ndarray, tip_to_tcp: np.ndarray) -> list[dict]:
        doc = _Yaml(path)
        if not isinstance(doc.data, dict):
            doc.fail("(file)", "a mapping with goal_queries", doc.data)
        if doc.data.get("start_queries"):
            doc.fail(
                "start_queries",
                "goal queries only (start queries, as table_under_pick's, are not supported yet)",
            )
        entries = doc.get(doc.data, "goal_queries")
        if not isinstance(entries, list) or not entries:
            doc.fail("goal_queries", "a non-empty list of queries", entries)
        out = []
        post = np.linalg.inv(ee_offset) @ tip_to_tcp
        for k, e in enumerate(entries):
            key = f"goal_queries[{k}]"
            offset = doc.pose(doc.get(e, "offset", key + "."), f"{key}.offset")
            objs = doc.get(e, "objects", key + ".")
            if not isinstance(objs, list) or not objs:
                doc.fail(f"{key}.objects", "a non-empty list of object names", objs)
            tag = str(e.get("tag", ""))
            rel = offset @ post
            for name in objs:
                i = self._index(doc, f"{key}.objects", name)
                out.append(
                    {
                        "obstacle": i,
                        "position": _vec(rel),
                        "quat": _wxyz(rel[:3, :3]),
                        "name": f"{name}_{tag}",
                    }
                )
        return out

    def _variation(self, path: Path):
        doc = _Yaml(path)
        if not isinstance(doc.data, list):
            doc.fail(
                "(file)", "a list of variations (names, position, orientation, type)", doc.data
            )
        world, objects = None, []
        for k, e in enumerate(doc.data):
            key = f"[{k}]"
            names = doc.get(e, "names", key + ".")
            pos = doc.numbers(doc.get(e, "position", key + "."), f"{key}.position", 3)
            rpy = doc.numbers(doc.get(e, "orientation", key + "."), f"{key}.orientation", 3)
            kind = doc.get(e, "type", key + ".")
            if kind not in ("uniform", "gaussian"):
                doc.fail(f"{key}.type", "'uniform' or 'gaussian'", kind)
            noise = {"position": [abs(x) for x in pos], "rpy": [abs(x) for x in rpy]}
            if not isinstance(names, list) or not names:
                doc.fail(f"{key}.names", "a non-empty list of object names", names)
            if "World" in names:
                world = noise
            else:
                idx = [self._index(doc, f"{key}.names", n) for n in names]
                objects.append({"indices": idx, **noise})
        return world, objects

    # ------------------------------------------------------------------------------ writing

    def scenario(self) -> dict:
        """The nominal scene as a scenario document. Its goal: the first query the arm's IK
        solves at the nominal scene, else the first query (the draws move the scene: some sets,
        as box_panda, are out of reach at their nominal pose)."""
        from ..pose import Pose
        from ..robots import get_robot

        arm = get_robot(self.robot).with_tool(self.tool)
        poses = []
        for q in self.queries:
            o = self.obstacles[q["obstacle"]]
            t_obj = np.eye(4)
            if "quat" in o:
                t_obj[:3, :3] = quat_to_matrix(o["quat"])
            t_obj[:3, 3] = o["center"]
            poses.append(t_obj @ _pose(q["position"], [*q["quat"][1:], q["quat"][0]]))
        k = next((i for i, t in enumerate(poses) if arm.ik is not None and len(arm.ik(t))), None)
        reach = "" if k is not None else "; out of reach at the nominal scene"
        k = 0 if k is None else k
        goal = Pose.from_matrix(poses[k])
        name = self.queries[k]["name"]
        doc: dict[str, Any] = {
            "name": self.name,
            "description": f"MotionBenchMaker's {self.name} (nominal scene, goal {name}{reach})",
            "robot": self.robot,
        }
        if self.tool is not None:
            doc["tool"] = {"length": self.tool.length, "radius": self.tool.radius}
        doc["start"] = {"q": self.start}
        doc["goal"] = {
            "position": [round(float(x), 12) for x in goal.position],
            "quat": [round(float(x), 12) for x in goal.quat],
        }
        doc["obstacles"] = self.obstacles
        doc["planner"] = {"self_collision": True}
        if self.robot == "ur5":
            # the pedestal's foot: MotionBenchMaker's UR5 stands on a 0.9144 m box
            doc["planner"]["floor_height"] = -UR5_BASE_LINK[2]
        else:
            doc["planner"]["floor_height"] = self._floor_below()
        return doc

    def _floor_below(self) -> float:
        """[m] a floor 0.1 m below the lowest obstacle and the world noise's reach (MotionBench
        Maker's Panda has none: it floats above its scenes)."""
        low = min(float(o["center"][2]) - _reach_down(o) for o in self.obstacles)
        reach = 0.0 if self.world is None else self.world["position"][2]
        return round(low - reach - 0.1, 4)

    def sweep(self, samples: int | None, seed: int) -> dict:
        """The sweep document: its problems drawn as MotionBenchMaker draws them."""
        doc: dict[str, Any] = {
            "name": f"{self.name}_sweep",
            "description": f"MotionBenchMaker's {self.name}: drawn scenes and goals",
            "base": f"{self.name}.toml",
            "episodes": int(samples or self.samples),
            "seed": int(seed),
            "mode": "physics",
        }
        var: dict[str, Any] = {
            "frame_position": _vec(self.root_in_base),
            "frame_quat": _wxyz(self.root_in_base[:3, :3]),
        }
        if self.world is not None:
            var["world_position"] = self.world["position"]
            var["world_rpy"] = self.world["rpy"]
        if self.objects:
            var["objects"] = self.objects
        doc["variation"] = var
        doc["goal_query"] = self.queries
        doc["planner"] = {"self_collision": True}
        doc["variant"] = [{"algorithm": a} for a in IMPORTED_PLANNERS]
        return doc


def _reach_down(o: dict) -> float:
    """[m] how far below its centre an obstacle may reach, whatever its orientation."""
    if o["type"] == "box":
        return 0.5 * float(np.linalg.norm(o["size"]))
    if o["type"] == "cylinder":
        return math.hypot(o["radius"], 0.5 * o["length"])
    return float(o["radius"])


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        import json

        return json.dumps(v)
    return "[" + ", ".join(_value(x) for x in v) + "]"


def dumps(doc: dict, prefix: str = "") -> str:
    """A TOML document of ``doc`` (scalars and arrays of scalars inline, then tables and arrays
    of tables), one line per key: what the importer writes, easy to read and to diff."""
    lines, later = [], []
    for k, v in doc.items():
        if isinstance(v, dict):
            later.append(f"\n[{prefix}{k}]\n" + dumps(v, f"{prefix}{k}."))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            later += [f"\n[[{prefix}{k}]]\n" + dumps(x, f"{prefix}{k}.") for x in v]
        else:
            lines.append(f"{k} = {_value(v)}")
    return "\n".join(lines) + ("\n" if lines else "") + "".join(later)


def read_problem(path: str | Path) -> MbmProblem:
    """Read a MotionBenchMaker problem spec (module docstring).

    Raises:
        ScenarioError: a file, key or value that cannot be used (one line; exit code 2).
    """
    return MbmProblem(path)


def import_problem(
    path: str | Path,
    out: str | Path,
    *,
    samples: int | None = None,
    seed: int = 1,
    name: str | None = None,
):
    """Write ``OUT/NAME.toml`` (the nominal scene) and ``OUT/NAME_sweep.toml`` (the sweep) of a
    MotionBenchMaker problem spec (NAME: ``name``, default the spec's file name); return their
    paths. The scenario and the sweep are read back (and so validated) before this returns."""
    from ..errors import writing
    from ..outputs import write_atomic

    p = read_problem(path)
    if name is not None:
        p.name = name
    out = Path(out)
    named = ", ".join(f.name for f in p.files.values())
    header = (
        f"# Imported by `apf-mj mbm` from MotionBenchMaker's {Path(path).name} (Chamzas et al.,\n"
        "# IEEE RA-L 2022; github.com/KavrakiLab/motion_bench_maker, configs/problems and the\n"
        f"# scene, query and variation files it names: {named}).\n"
        '# docs/benchmarks.md, "MotionBenchMaker": how each field maps and what differs from\n'
        "# the published sets.\n"
    )
    files = []
    for name, doc in (
        (f"{p.name}.toml", p.scenario()),
        (f"{p.name}_sweep.toml", p.sweep(samples, seed)),
    ):
        target = out / name
        with writing(target):
            out.mkdir(parents=True, exist_ok=True)
            write_atomic(target, header + dumps(doc))
        files.append(target)
    from ..scenario import load_scenario
    from ..sweep import load_sweep

    load_scenario(files[0])
    load_sweep(files[1])
    return files
