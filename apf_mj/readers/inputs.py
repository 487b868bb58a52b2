"""Reading the files the project takes as input, bounded: a regular file, at most so many bytes.

Every input file (a scenario or sweep TOML, a goal path's CSV) is read through
:func:`read_input_bytes`, so that no input can hang a command or exhaust its memory:

* only a regular file is read: a folder, a FIFO (which would block forever), a device
  (``/dev/zero`` never ends) or a socket is refused before a byte is read; the file is opened
  with ``O_NONBLOCK`` so that even opening a FIFO cannot block, and the check is made with
  ``os.fstat`` on the opened descriptor (no race between a check and the open);
* its size is bounded (:data:`MAX_INPUT_BYTES`, 64 MiB, unless the caller asks for less: a
  scenario file takes at most 1 MiB); the size ``fstat`` reports is checked first, and then at
  most ``limit + 1`` bytes are read, so a file that grows while it is read is refused too;
* a path holding a NUL byte (which the operating system cannot take) is refused with the key
  that named it.

Each refusal is a :class:`~apf_mj.errors.ScenarioError`: one line naming the file, the key and
what was expected. The robots and their meshes are built in code (:mod:`apf_mj.robots`), so no
model file is read.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import ScenarioError

__all__ = ["MAX_INPUT_BYTES", "read_input_bytes", "shown_path"]

#: Largest input file [bytes] (64 MiB): a goal path of 100,000 rows (paths.MAX_WAYPOINTS) with
#: eight 20-digit columns is 17 MB, so this leaves room for wide spreadsheets' extra columns, and
#: the bytes, their text and the parsed rows stay far below the 1 GB an episode may use.
MAX_INPUT_BYTES = 64 << 20

_CHUNK = 1 << 20  # [bytes] read at a time


def shown_path(path: str | os.PathLike) -> str:
    """``path`` as a message shows it: a NUL byte (or another control character) escaped."""
    text = os.fspath(path)
    if isinstance(text, bytes):  # pragma: no cover - the project passes str paths
        text = text.decode("utf-8", "backslashreplace")
    if any(ord(c) < 32 for c in text):
        return repr(text)[1:-1]
    return text


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


# complexity 15: one refusal per way a path can fail to be a bounded regular file (its own
# line each: the messages name the case); split, the open-and-check sequence would scatter.
def read_input_bytes(
    path: str | os.PathLike,
    *,
    key: str = "(file)",
    limit: int = MAX_INPUT_BYTES,
    owner: str | os.PathLike | None = None,
    what: str = "file",
) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them (see the module
    docstring).

    Args:
        path: the file to read.
        key: the key named in an error (``"(file)"``, ``"goal_path.csv"``).
        limit: most bytes accepted [bytes].
        owner: the file whose ``key`` named ``path`` (a scenario naming its CSV); it is named in
            the error about a path that cannot be a file name at all (a NUL byte), else ``path``.
        what: what the file is, in messages ("file", "CSV file").

    Raises:
        ScenarioError: a NUL byte in the path, a missing or unreadable file, not a regular file,
            or one larger than ``limit``.
    """
    text = os.fspath(path)
    if isinstance(text, str) and "\0" in text:
        where = os.fspath(owner) if owner is not None else shown_path(text)
        raise ScenarioError(where, key, f"the path of a {what} (without a NUL byte)", text)
    p = Path(text)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    flags |= getattr(os, "O_BINARY", 0)  # Windows
    try:
        fd = os.open(p, flags)
    except FileNotFoundError:
        raise ScenarioError(p, key, f"a readable {what} (there is none: no such file)") from None
    except OSError as exc:
        if isinstance(exc, IsADirectoryError):  # (Windows cannot open a folder)
            raise ScenarioError(p, key, f"a regular {what}, not a folder") from None
        raise ScenarioError(p, key, f"a readable {what} ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ScenarioError(p, key, f"a regular {what}, not {_kind(st.st_mode)}")
        if st.st_size > limit:
            raise ScenarioError(p, key, f"a {what} of at most {limit} bytes (it has {st.st_size})")
        chunks: list[bytes] = []
        size = 0
        while size <= limit:  # at most limit + 1 bytes, however the file grows meanwhile
            try:
                chunk = os.read(fd, min(_CHUNK, limit + 1 - size))
            except BlockingIOError:  # pragma: no cover - a regular file does not block
                continue
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise ScenarioError(p, key, f"a {what} of at most {limit} bytes (it grew past that)")
        return b"".join(chunks)
    except OSError as exc:
        raise ScenarioError(p, key, f"a readable {what} ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
