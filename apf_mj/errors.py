"""The project's exceptions: one base class; messages name the file, the key, the expectation."""

from __future__ import annotations

import contextlib
import difflib
import os
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import TypeVar, overload

__all__ = [
    "ApfMjError",
    "ApfMjIndexError",
    "ApfMjTypeError",
    "ApfMjValueError",
    "InputFileError",
    "OverrideError",
    "ScenarioError",
    "UnknownKeyError",
    "cannot_write",
    "check_writable",
    "close_matches",
    "did_you_mean",
    "output_fault",
    "writing",
]

_MAX_GOT = 200  # [characters] of the offending value shown in a message


class ApfMjError(Exception):
    """Base class of every error apf-mj raises on purpose (bad input, impossible request)."""


class ApfMjValueError(ApfMjError, ValueError):
    """A bad value given in code (the Python API, dm_env): not finite, out of its range, of the
    wrong length. The message: ``WHAT: expected ..., got ...``."""


class ApfMjTypeError(ApfMjError, TypeError):
    """A value of the wrong type given in code (a string where a Scenario goes, None, ...)."""


class ApfMjIndexError(ApfMjValueError, IndexError):
    """An index out of range given in code (a start, an obstacle, an episode, a variant): a
    ValueError, and an IndexError as Python's sequences raise."""


class ScenarioError(ApfMjError):
    """A scenario (or sweep) file that cannot be used.

    Attributes:
        path: the file, or None for a scenario built in code.
        key: dotted key inside the file, e.g. ``obstacles[1].radius``.
        expected: what a valid value looks like.
        got: the offending value (already formatted), or None.
    """

    def __init__(self, path: str | Path | None, key: str, expected: str, got: object = None):
        self.path = None if path is None else str(path)
        self.key = key
        self.expected = expected
        self.got = got
        where = self.path if self.path is not None else "<scenario>"
        super().__init__(f"{where}: key '{key}': {self.detail}")

    @property
    def detail(self) -> str:
        """The message after the file and the key: ``expected ..., got ...``."""
        msg = f"expected {self.expected}"
        if self.got is not None:
            shown = repr(self.got)
            if len(shown) > _MAX_GOT:  # one line, not a megabyte
                shown = shown[: _MAX_GOT - 3] + "..."
            msg += f", got {shown}"
        return msg


def close_matches(word: object, choices: Iterable[object], n: int = 3) -> list[str]:
    """The names among ``choices`` nearest ``word`` (:func:`difflib.get_close_matches`, case
    ignored), best first; none when nothing is close."""
    by_lower: dict[str, str] = {}
    for c in choices:
        by_lower.setdefault(str(c).lower(), str(c))
    found = difflib.get_close_matches(str(word).lower()[:200], list(by_lower), n=n, cutoff=0.6)
    return [by_lower[f] for f in found]


def did_you_mean(matches: Iterable[str]) -> str:
    """``did you mean 'a'?``, ``did you mean 'a' or 'b'?``, ...; empty for no match."""
    quoted = [repr(m) for m in matches]
    if not quoted:
        return ""
    listed = quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]
    return f"did you mean {listed}?"


class UnknownKeyError(ScenarioError):
    """A key that its table does not declare. With a close match among the declared keys the
    message names it: ``FILE: key 'planner.k_rpe': unknown key in [planner]; did you mean
    'k_rep'?``; without one it lists them all (``expected one of [...] in [planner] (unknown
    key)``).

    Attributes (beside ScenarioError's): ``name`` (the unknown key itself, ``k_rpe``),
    ``allowed`` (the table's keys, sorted), ``table`` (how the message names the table:
    ``[planner]``, ``the top level``) and ``matches`` (the nearest allowed keys, best first).
    """

    def __init__(self, path: str | Path | None, key: str, name: str, allowed: Iterable, table: str):
        self.name = str(name)
        self.allowed = sorted(allowed)
        self.table = table
        self.matches = close_matches(self.name, self.allowed)
        super().__init__(path, key, f"one of {self.allowed} in {table} (unknown key)")

    @property
    def detail(self) -> str:
        if not self.matches:
            return super().detail
        return f"unknown key in {self.table}; {did_you_mean(self.matches)}"


class InputFileError(ScenarioError):
    """A scenario or sweep that is neither a file nor a shipped name, or a file of the other
    kind (a sweep given where a scenario goes): ``message`` names the input as it was given and
    what to do (``paper_gantyr: no such file, nor a shipped scenario; did you mean
    'paper_gantry'? ...``). ``key`` is ``(file)``; ``matches``: the nearest shipped names."""

    def __init__(self, path: str | Path | None, message: str, matches: Iterable[str] = ()):
        self.path = None if path is None else str(path)
        self.key = "(file)"
        self.expected = message
        self.got = None
        self.matches = list(matches)
        ApfMjError.__init__(self, message)

    @property
    def detail(self) -> str:
        return self.expected


class OverrideError(ScenarioError):
    """An override (``--set KEY=VALUE``; a key of ``overrides`` in code) that the scenario
    cannot take: the message names the override, not the file it was applied to, e.g.
    ``override 'planner.k_rpe': unknown key in [planner]; did you mean 'k_rep'?`` (the command
    line says ``--set planner.k_rpe: ...``: :meth:`message`).

    Attributes (beside ScenarioError's, which are the cause's): ``option`` (the override's key
    as it was given) and ``cause`` (the error the override led to, naming the file).
    """

    def __init__(self, option: str, cause: ScenarioError):
        self.option = option
        self.cause = cause
        self.path = cause.path
        self.key = cause.key
        self.expected = cause.expected
        self.got = cause.got
        ApfMjError.__init__(self, self.message())

    @property
    def detail(self) -> str:
        if self.cause.key == self.option:
            return self.cause.detail
        return f"key '{self.cause.key}': {self.cause.detail}"

    def message(self, label: str | None = None) -> str:
        """The message with the override named as ``LABEL KEY`` (``--set planner.k_rpe``), or
        without a label as ``override 'KEY'``."""
        option = self.option if len(self.option) <= 100 else self.option[:97] + "..."
        named = f"override {option!r}" if label is None else f"{label} {option}"
        return f"{named}: {self.detail}"


def _reason(exc: BaseException) -> str:
    """Why a write failed, in a few words."""
    if isinstance(exc, (FileExistsError, NotADirectoryError)):
        return "a part of the path is a file, not a folder"
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    lines = [x.strip() for x in str(exc).splitlines() if x.strip()]
    return lines[-1] if lines else type(exc).__name__


_E = TypeVar("_E", bound=ApfMjError)


@overload
def cannot_write(path, exc: BaseException) -> ApfMjError: ...


@overload
def cannot_write(path, exc: BaseException, cls: type[_E]) -> _E: ...


def cannot_write(path, exc: BaseException, cls: type[ApfMjError] = ApfMjError) -> ApfMjError:
    """The error ``cannot write PATH: REASON`` for a failed write of ``path``."""
    return cls(f"cannot write {path}: {_reason(exc)}")


def output_fault(path) -> str | None:
    """Why ``path`` may not be written (None: it is absent or a regular file). apf-mj never
    writes through a symbolic link (a link planted in a results folder would send the write
    outside it) nor onto a special file (``/dev/full``: an atomic rename would replace the
    device node)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return None
    except OSError as exc:
        return exc.strerror or str(exc)
    if stat.S_ISLNK(mode):
        return (
            "it is a symbolic link (apf-mj never writes through a link); remove it or name "
            "another file"
        )
    if stat.S_ISDIR(mode):
        return "it is a folder"
    if not stat.S_ISREG(mode):
        return "it exists and is not a regular file (a device, a FIFO or a socket)"
    return None


def check_writable(path, cls: type[ApfMjError] = ApfMjError) -> None:
    """Make ``path``'s folder and check that ``path`` can be created there, before any work:
    not a link, a folder or a special file (:func:`output_fault`).

    Leaves no file behind (an existing one is kept as it is).

    Raises:
        cls: ``cannot write PATH: REASON`` (a parent is a file, read-only, no space, ...).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fault = output_fault(path)
        if fault is not None:
            raise cls(f"cannot write {path}: {fault}")
        existed = path.exists()
        flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
        os.close(os.open(path, flags, 0o644))
        if not existed:
            path.unlink()
    except OSError as exc:
        raise cannot_write(path, exc, cls) from None


@contextlib.contextmanager
def writing(path, cls: type[ApfMjError] = ApfMjError):
    """A context in which an OSError becomes ``cannot write PATH: REASON`` (``cls``)."""
    try:
        yield
    except OSError as exc:
        raise cannot_write(path, exc, cls) from None
