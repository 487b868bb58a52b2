"""The project's exceptions: one base class; messages name the file, the key, the expectation."""

from __future__ import annotations

from pathlib import Path

__all__ = ["ApfMjError", "ScenarioError"]


class ApfMjError(Exception):
    """Base class of every error apf-mj raises on purpose (bad input, impossible request)."""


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
            msg += f", got {got!r}"
        super().__init__(msg)
