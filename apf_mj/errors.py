"""The project's exceptions: one base class; messages name the file, the key, the expectation."""

from __future__ import annotations

import contextlib
import os
import stat
from pathlib import Path
from typing import TypeVar, overload

__all__ = [
    "ApfMjError",
    "ApfMjIndexError",
    "ApfMjTypeError",
    "ApfMjValueError",
    "ScenarioError",
    "cannot_write",
    "check_writable",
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
        msg = f"{where}: key '{key}': expected {expected}"
        if got is not None:
            shown = repr(got)
            if len(shown) > _MAX_GOT:  # one line, not a megabyte
                shown = shown[: _MAX_GOT - 3] + "..."
            msg += f", got {shown}"
        super().__init__(msg)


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
