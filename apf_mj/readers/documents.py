"""TOML documents: a scenario or sweep file found (a path, or a shipped name), read bounded and
parsed (:func:`read_toml`), and changed by dotted keys (:func:`apply_overrides`, ``--set``).

Bounds: a regular file of at most :data:`MAX_FILE_SIZE` bytes (:mod:`.inputs`), tables and
arrays nested at most :data:`MAX_NESTING` deep (in a file, or an override's key and value
together), integers of at most 4300 digits. Each refusal is a
:class:`~apf_mj.errors.ScenarioError` naming the file.
"""

from __future__ import annotations

import copy
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import (
    InputFileError,
    OverrideError,
    ScenarioError,
    close_matches,
    did_you_mean,
)
from ..resources import SCENARIO_DIR, shipped
from .inputs import read_input_bytes, shown_path
from .planner import flat_planner_overrides, override_spellings

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "MAX_FILE_SIZE",
    "MAX_NESTING",
    "REPLACED_TABLES",
    "apply_overrides",
    "blame_override",
    "deep_key_fault",
    "kind_error",
    "nesting_depth",
    "read_toml",
    "read_with_overrides",
    "resolve_path",
    "tomllib",
]

#: Largest scenario or sweep file [bytes] (1 MiB: the largest shipped one is a few kB; a
#: 1000-start q_list is about 60 kB).
MAX_FILE_SIZE = 1 << 20
#: Deepest nesting of tables and arrays in a scenario or sweep file, or in a ``--set`` value
#: (and its dotted key). The deepest a file needs is 5 (``obstacles[i].path[k].center[j]``);
#: 32 leaves room, and keeps ``copy.deepcopy`` and every recursive walk of the document far from
#: Python's recursion limit (one dotted key 20,000 levels deep ended in a RecursionError).
MAX_NESTING = 32
#: Top-level tables that a table override replaces whole instead of merging into (a pose's
#: keys exclude one another): see :func:`apply_overrides`.
REPLACED_TABLES = frozenset({"start", "goal", "goal_path"})


#: How each kind of shipped file is run (``NAME``: the file or its shipped name).
COMMANDS = {"scenario": "apf-mj run NAME", "sweep": "apf-mj sweep NAME --out DIR"}


def resolve_path(path: str | Path, folder: Path = SCENARIO_DIR, kind: str | None = None) -> Path:
    """``path`` itself, or a bare name (``paper_gantry``) looked up in ``folder``.

    ``kind`` ("scenario", "sweep" or None: either) is what the caller reads: an input that is
    neither a file nor a shipped name gets an :class:`~apf_mj.errors.InputFileError` naming the
    nearest shipped names of that kind first (``did you mean 'paper_gantry'?``), then the
    shipped scenarios and sweeps, each with the command that runs it."""
    if "\0" in str(path):  # the OS cannot take it (Path.exists would raise ValueError)
        raise ScenarioError(shown_path(path), "(file)", "a file path without a NUL byte")
    p = Path(path)
    if not p.exists() and p.suffix == "" and (folder / f"{p.name}.toml").exists():
        p = folder / f"{p.name}.toml"
    if p.exists() and not p.is_file():  # a folder, a FIFO, /dev/zero: refused before a read
        read_input_bytes(p)  # raises "a regular file, not a FIFO (named pipe)", ...
    if not p.is_file():
        raise _not_found(path, folder, kind)
    return p


def _not_found(path: str | Path, folder: Path, kind: str | None) -> InputFileError:
    """``NAME: no such file, nor a shipped scenario; did you mean 'paper_gantry'? shipped
    scenarios (apf-mj run NAME): ...; shipped sweeps (apf-mj sweep NAME --out DIR): ...``: the
    nearest names first; the nearest of the other kind with the command that takes it."""
    given = shown_path(path)
    p = Path(path)
    stem = p.stem if p.suffix == ".toml" else p.name
    files = shipped(folder)
    kinds = {s.name: s.kind for s in files}
    names = {k: [s.name for s in files if s.kind == k] for k in COMMANDS}
    nearest = close_matches(stem, kinds, n=5)
    own = [m for m in nearest if kind not in COMMANDS or kinds[m] == kind][:3]
    hint = did_you_mean(own)
    if nearest and nearest[0] not in own:  # closest to another kind: `apf-mj run sweep_gantr`
        other = kinds[nearest[0]]
        command = COMMANDS[other].replace("NAME", nearest[0])
        hint = f"did you mean the {other} {nearest[0]!r} ({command})?"
        own = nearest[:1]
    what = f"a shipped {kind}" if kind in COMMANDS else "a shipped scenario or sweep"
    order = sorted(COMMANDS, key=lambda k: k != kind)
    listing = "; ".join(
        f"shipped {k}s ({COMMANDS[k]}): {', '.join(names[k])}" for k in order if names[k]
    )
    head = f"{given}: no such file, nor {what};"
    message = " ".join(x for x in (head, hint, listing or f"none shipped in {folder}") if x)
    return InputFileError(given, message, own)


def kind_error(path: str | Path, found: str, kind: str) -> InputFileError:
    """The error for a file of the kind ``found`` given where one of ``kind`` goes: ``NAME: a
    sweep file, not a scenario (it names a base scenario); run it with: apf-mj sweep NAME --out
    DIR``."""
    given = shown_path(path)
    why = {
        "sweep": "it names a base scenario",
        "sweep set": "it names its parts",
        "scenario": "it names no base scenario",
    }[found]
    command = COMMANDS["scenario" if found == "scenario" else "sweep"].replace("NAME", given)
    return InputFileError(
        given, f"{given}: a {found} file, not a {kind} ({why}); run it with: {command}"
    )


_KEY_PART = re.compile(r"\[(\d+)\]|([^.\[\]]+)")


def _key_parts(key: str) -> list[str | int]:
    """``obstacles[1].radius`` -> ["obstacles", 1, "radius"]."""
    return [int(i) if i else name for i, name in _KEY_PART.findall(key)]


def _holds(node: Any, parts: list[str | int]) -> bool:
    """Whether ``node`` (a document, or a value set by an override) has the key ``parts``."""
    for part in parts:
        if isinstance(part, int) and isinstance(node, list) and -len(node) <= part < len(node):
            node = node[part]
        elif isinstance(part, str) and isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return False
    return True


def _set_by(value: Any, rest: list[str | int], document: dict, key: list[str | int]) -> bool:
    """Whether the key ``key`` (``rest`` below the override's own key) is the override's: set in
    its ``value``, absent from the file's ``document``, or under an array the override
    replaced whole (a key missing from a table of ``obstacles = [...]``)."""
    if _holds(value, rest) or not _holds(document, key) or str(key[0]) in REPLACED_TABLES:
        return True
    node = value
    for part in rest:
        if isinstance(node, list):
            return True
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return False


def _override_of(exc: ScenarioError, overrides: dict[str, Any], document: dict, applying: bool):
    """The override (its key as given) that ``exc`` is about, or None: the key it set (in either
    spelling of a planner setting), a key inside the table or array it set, or a key it made
    (``--set plannr.k_rep=1`` makes the unknown top-level key ``plannr``)."""
    wrong = _key_parts(exc.key)
    for given, value in overrides.items():
        for key, v in override_spellings(given, value):
            parts: list[str | int] = list(key.split("."))
            if wrong == parts:
                return given
            if wrong[: len(parts)] == parts and _set_by(v, wrong[len(parts) :], document, wrong):
                return given
            if parts[: len(wrong)] == wrong and (applying or not _holds(document, wrong)):
                return given
    return None


def blame_override(
    exc: ScenarioError, overrides: dict[str, Any] | None, document: dict, path, applying=False
) -> ScenarioError:
    """``exc`` (raised on the file ``path`` with ``overrides`` applied to its ``document``) as an
    :class:`~apf_mj.errors.OverrideError` naming the override when it is about one (``--set
    planner.k_rpe: unknown key in [planner]; did you mean 'k_rep'?``), else ``exc`` itself.
    ``applying``: raised while the overrides were applied (:func:`apply_overrides`)."""
    if not overrides or isinstance(exc, OverrideError) or exc.path != str(path):
        return exc
    given = _override_of(exc, overrides, document, applying)
    return exc if given is None else OverrideError(given, exc)


def read_with_overrides(path: Path, overrides: dict[str, Any] | None, build: Callable):
    """``build(document, path)`` of the file ``path`` with ``overrides`` applied; an error
    about an override names it (:func:`blame_override`), not the file."""
    document = read_toml(path)
    try:
        data = apply_overrides(document, overrides, path)
    except ScenarioError as exc:
        raise blame_override(exc, overrides, document, path, applying=True) from None
    try:
        return build(data, path)
    except ScenarioError as exc:
        raise blame_override(exc, overrides, document, path) from None


def nesting_depth(value: Any, limit: int = MAX_NESTING) -> int:
    """How deeply tables (dicts) and arrays (lists) nest in ``value`` (a scalar: 0), counted
    without recursion; the count stops once it passes ``limit``."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, dict):
            children: Any = node.values()
        elif isinstance(node, (list, tuple)):
            children = node
        else:
            continue
        depth += 1
        deepest = max(deepest, depth)
        if deepest > limit:
            return deepest
        stack.extend((c, depth) for c in children)
    return deepest


#: A dotted key of more than MAX_NESTING parts (bare or quoted): found in the text *before* the
#: TOML parser runs, since tomllib builds every level of such a key (one 20,000 levels deep, a
#: 40 kB file, took 1.7 GB and 7 s before the nesting check could refuse it).
_DEEP_KEY = re.compile(
    r"""(?:(?:[A-Za-z0-9_-]+|"[^"\n]*"|'[^'\n]*')[ \t]*\.[ \t]*)""" + f"{{{MAX_NESTING + 1}}}"
)


def deep_key_fault(text: str) -> bool:
    """Whether ``text`` (TOML) holds a dotted key nested deeper than :data:`MAX_NESTING`."""
    return "." in text and _DEEP_KEY.search(text) is not None


_TOO_DEEP = f"tables and arrays nested at most {MAX_NESTING} deep (they nest deeper)"


def _nesting_fault(value: Any, where: str | Path | None, key: str) -> None:
    if nesting_depth(value) > MAX_NESTING:
        raise ScenarioError(where, key, _TOO_DEEP)


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file (a regular file of at most :data:`MAX_FILE_SIZE` bytes, read with
    :func:`apf_mj.readers.inputs.read_input_bytes`, nested at most :data:`MAX_NESTING` deep);
    read, syntax and encoding errors become ScenarioError."""
    p = Path(path)
    raw = read_input_bytes(p, limit=MAX_FILE_SIZE)
    try:
        text = raw.decode("utf-8")
        if deep_key_fault(text):
            raise ScenarioError(p, "(syntax)", _TOO_DEEP)
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(p, "(syntax)", f"valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise ScenarioError(p, "(file)", "a UTF-8 text file") from None
    except RecursionError:  # [[[[[[...: nested too deeply for the parser
        raise ScenarioError(p, "(syntax)", "valid TOML (nested too deeply)") from None
    except ValueError as exc:  # an integer of over 4300 digits (sys.get_int_max_str_digits)
        digits = getattr(sys, "get_int_max_str_digits", lambda: 4300)()
        why = f"integers of at most {digits} digits" if "digits" in str(exc) else _first_line(exc)
        raise ScenarioError(p, "(syntax)", f"valid TOML ({why})") from None
    _nesting_fault(data, p, "(syntax)")
    return data


def _first_line(exc: BaseException) -> str:
    lines = [x.strip() for x in str(exc).splitlines() if x.strip()]
    return lines[0] if lines else type(exc).__name__


def apply_overrides(data: dict, overrides: dict[str, Any] | None, path=None) -> dict:
    """A copy of ``data`` with dotted keys set (``{"planner.escape": False}``).

    A table given as a value (``{"planner": {"k_rep": 0.01}}``, ``--set planner={k_rep=0.01}``)
    is merged into the table already there, key by key and table by table, as more lines of
    that table in the file would be: the keys it does not name keep their values. The pose
    tables (:data:`REPLACED_TABLES`: ``start``, ``goal``, ``goal_path``) are the exception: their
    keys are alternatives of one another (``q`` or ``position`` + an orientation), so a table
    given for one of them is the new pose, whole (``{"goal": {"q": [...]}}`` replaces a
    ``position`` goal). Any other value replaces what was there. A planner setting may be named
    in either spelling (``planner.ompl_budget`` or ``planner.ompl.budget``) whichever the file
    uses (:func:`~apf_mj.readers.planner.flat_planner_overrides`). The document and each override
    (its key's parts and its value's nesting together) nest at most :data:`MAX_NESTING` deep.
    """
    _nesting_fault(data, path, "(syntax)")
    for key, value in (overrides or {}).items():
        parts = key.split(".")
        if len(parts) > MAX_NESTING or len(parts) + nesting_depth(value) > MAX_NESTING:
            raise ScenarioError(
                path,
                key if len(key) <= 100 else key[:97] + "...",
                f"a key and value nested at most {MAX_NESTING} deep (tables, arrays and the "
                "key's dotted parts together)",
            )
    data = copy.deepcopy(data)
    for key, value in flat_planner_overrides(data, overrides or {}, path).items():
        parts = key.split(".")
        node = data
        for i, part in enumerate(parts[:-1]):
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise ScenarioError(path, ".".join(parts[: i + 1]), "a table to set keys in", nxt)
            node = nxt
        if node is data and parts[-1] in REPLACED_TABLES:
            node[parts[-1]] = copy.deepcopy(value)  # a new pose, whole
        else:
            _merge(node, parts[-1], value)
    return data


def _merge(node: dict, key: str, value: Any) -> None:
    """``node[key] = value``, but a table merged into a table already there (recursively)."""
    old = node.get(key)
    if isinstance(value, dict) and isinstance(old, dict):
        for k, v in value.items():
            _merge(old, k, v)
    else:
        node[key] = copy.deepcopy(value)
