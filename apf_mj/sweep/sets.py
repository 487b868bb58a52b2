"""Sweep sets: several sweeps run and reported as one (``sweep_robots``: the same tasks on every
arm).

A sweep set file (TOML) names its parts, each an ordinary sweep file (its own base scenario,
ranges and variants)::

    name = "sweep_robots"
    description = "..."
    parts = ["sweep_robots_ur5_sphere.toml", "sweep_robots_iiwa7_gantry.toml"]

``apf-mj sweep SET --out DIR`` runs each part into its own results folder ``DIR/<part name>``
(every rule of :mod:`.results` holds per part: resume, fingerprint, lock, repair) and records the
set in ``DIR/sweep_set.json``; ``apf-mj report DIR`` reports each part in its folder and writes
``DIR/report.md`` with one table of every part's variants. ``--episodes N`` applies to every
part.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import ApfMjError
from ..outputs import open_read, resolve_folder, write_atomic
from ..scenario import Reader, read_toml, resolve_path

__all__ = [
    "SET_FILE",
    "SweepSet",
    "is_sweep_set",
    "load_sweep_set",
    "part_folder",
    "part_name_fault",
    "record_set",
    "set_parts",
    "sum_runs",
]

#: The file a set's results folder names its parts in.
SET_FILE = "sweep_set.json"
MAX_PARTS = 100


def part_name_fault(name: object) -> str | None:
    """Why ``name`` cannot name a part's results folder (None: it can). A part's folder is
    ``OUT/<name>``, so the name must be a plain file name: not empty, not ``.`` or ``..``, no
    ``/``, ``\\`` or NUL, not starting with ``-``, at most 100 characters."""
    if not isinstance(name, str) or not name.strip():
        return "a non-empty string"
    if name in (".", "..") or any(c in name for c in "/\\\0") or name.startswith("-"):
        return "a plain file name (no '/', '\\', NUL, leading '-', and not '.' or '..')"
    if len(name) > 100 or any(ord(c) < 32 for c in name):
        return "a plain file name of at most 100 printable characters"
    return None


def part_folder(out: str | Path, name: str) -> Path:
    """The results folder ``out/name`` of a set's part, checked: ``name`` a plain file name
    (:func:`part_name_fault`) and ``out/name`` not a symbolic link.

    Raises:
        ApfMjError: one line naming the set's record and the part.
    """
    fault = part_name_fault(name)
    if fault is not None:
        raise ApfMjError(f"{Path(out) / SET_FILE}: part name {name!r}: expected {fault}")
    folder = Path(out) / name
    if folder.is_symlink():
        raise ApfMjError(
            f"{folder}: a set's part folder is a symbolic link; apf-mj never follows links "
            "inside a results folder"
        )
    return folder


@dataclass(frozen=True)
class SweepSet:
    """A validated sweep set file: its name and the paths of its parts (sweep files)."""

    name: str
    path: str
    parts: tuple[str, ...]
    description: str = ""


def is_sweep_set(path: str | Path) -> bool:
    """Whether the sweep file ``path`` (a path or a shipped name) is a set (has ``parts``)."""
    try:
        data = read_toml(resolve_path(path))
    except (ApfMjError, OSError, ValueError):
        return False  # load_sweep reports what is wrong with it
    return isinstance(data, dict) and "parts" in data


def load_sweep_set(path: str | Path) -> SweepSet:
    """Read and check a sweep set file; every part must load as a sweep."""
    from ..readers.sweep import load_sweep

    p = resolve_path(path)
    data = read_toml(p)
    r = Reader(p)
    r.check_keys(data, {"name", "description", "parts"}, "", "a sweep set's top level")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        r.fail("name", "a non-empty string", name)
    parts = data["parts"]
    if not isinstance(parts, list) or not parts or len(parts) > MAX_PARTS:
        r.fail("parts", f"a list of 1 to {MAX_PARTS} sweep files", parts)
    paths = []
    names = set()
    for i, part in enumerate(parts):
        if not isinstance(part, str):
            r.fail(f"parts[{i}]", "a sweep file name", part)
        part_path = Path(part) if Path(part).is_absolute() else Path(p).parent / part
        try:
            sweep = load_sweep(part_path)
        except ApfMjError as exc:
            raise ApfMjError(f"{p}: parts[{i}] ({part}): {exc}") from None
        fault = part_name_fault(sweep.name)
        if fault is not None:
            raise ApfMjError(
                f"{p}: parts[{i}] ({part}): its name {sweep.name!r} names the part's results "
                f"folder OUT/<name>: expected {fault}"
            )
        if sweep.name in names:
            r.fail(f"parts[{i}]", "sweeps with different names (they name the folders)", part)
        names.add(sweep.name)
        paths.append(str(part_path))
    description = data.get("description", "")
    if not isinstance(description, str):
        r.fail("description", "a string", description)
    return SweepSet(name=str(name), path=str(p), parts=tuple(paths), description=description)


def record_set(path, out) -> tuple[Path, list[dict]]:
    """Check the sweep set ``path`` and record it in ``out/sweep_set.json`` (``out`` made
    where it is missing): (the folder, its parts as {"name", "path"}), for
    :func:`~apf_mj.sweep.run.run_sweep_set` to run each part into :func:`part_folder`."""
    from ..readers.sweep import load_sweep

    sweep_set = load_sweep_set(path)
    out = resolve_folder(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        parts = [{"name": load_sweep(part).name, "path": part} for part in sweep_set.parts]
        record = {"name": sweep_set.name, "path": sweep_set.path, "parts": parts}
        write_atomic(out / SET_FILE, json.dumps(record, indent=2))
    except OSError as exc:
        raise ApfMjError(f"cannot write {out}: {exc.strerror or exc}") from None
    return out, parts


def sum_runs(infos: list[dict]) -> dict:
    """The figures of the parts' runs (:func:`~apf_mj.sweep.run.run_sweep`'s) summed: tasks,
    rows and time added, the most workers, the notes and the ``csv`` files joined."""
    total: dict = {"tasks": 0, "new_rows": 0, "skipped": 0, "wall_time": 0.0, "workers": 0}
    notes: list[str] = []
    for info in infos:
        for key in ("tasks", "new_rows", "skipped", "wall_time"):
            total[key] += info[key]
        total["workers"] = max(total["workers"], info["workers"])
        notes += info["notes"]
    return {**total, "csv": ", ".join(info["csv"] for info in infos), "notes": notes}


def set_parts(out) -> list[dict] | None:
    """The parts ({"name", "path"}) a set's results folder ``out`` records, or None when it is
    not a set's folder."""
    f = Path(out) / SET_FILE
    try:
        with open_read(f) as fh:
            data = fh.read(_MAX_RECORD + 1)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise ApfMjError(f"cannot read {f}: {exc.strerror or exc}") from None
    try:
        if len(data) > _MAX_RECORD:
            raise ValueError(f"larger than {_MAX_RECORD >> 20} MiB")
        record = json.loads(data)
        parts = record["parts"]
        if not isinstance(parts, list) or not all(
            isinstance(p, dict) and isinstance(p.get("name"), str) for p in parts
        ):
            raise ValueError("parts: expected a list of {name, path}")
    except (ValueError, KeyError, TypeError, UnicodeDecodeError, RecursionError) as exc:
        raise ApfMjError(f"{f}: not a sweep set's record ({exc})") from None
    names = [p["name"] for p in parts]
    for name in names:
        part_folder(out, name)  # a plain file name, not a link: raises otherwise
    if len(set(names)) < len(names):
        raise ApfMjError(f"{f}: two parts have the same name")
    return parts


_MAX_RECORD = 16 << 20  # [bytes] a set's record is a few hundred bytes
