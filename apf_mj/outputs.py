"""Writing files safely: never through a symbolic link, never onto a special file, all at once.

Every file apf-mj writes goes through these few functions, so three rules hold everywhere:

- **No link is followed.** A path whose last part is a symbolic link is refused (``O_NOFOLLOW``
  on every open; a rename never follows the link it replaces, but it is refused before that),
  so a link planted in a results folder (``DIR/report.md -> ~/.bashrc``) cannot make a command
  write outside the folder the user named. Links in the folders *above* the named one are the
  user's own and are followed.
- **Only regular files are replaced.** A path that exists and is not a regular file
  (``/dev/full``, a FIFO, a socket) is refused: an atomic rename would replace the device node.
- **All at once.** :func:`write_atomic` writes a new file beside the target (a fresh name,
  ``O_CREAT | O_EXCL``), calls ``fsync`` on it and renames it over the target: a kill leaves the old
  file or the new one.

Errors are :class:`~apf_mj.errors.ApfMjError` with one line: ``cannot write PATH: REASON``.
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from pathlib import Path

from .errors import ApfMjError, output_fault

__all__ = [
    "LinkError",
    "check_output",
    "fsync_dir",
    "open_append",
    "open_read",
    "resolve_folder",
    "save_figure",
    "write_atomic",
]

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


class LinkError(ApfMjError):
    """A path inside a folder apf-mj writes or reads is a symbolic link (never followed)."""


def _link_error(path: Path, verb: str) -> LinkError:
    return LinkError(
        f"cannot {verb} {path}: it is a symbolic link (apf-mj never follows a link to a file "
        "it writes or reads in a results folder); remove it or use another folder"
    )


def check_output(path: str | Path) -> Path:
    """Check that ``path`` may be written: absent, or a regular file that is not a link
    (:func:`~apf_mj.errors.output_fault`).

    Raises:
        LinkError: ``cannot write PATH: it is a symbolic link ...``.
        ApfMjError: ``cannot write PATH: ...`` for a folder or a special file.
    """
    p = Path(path)
    fault = output_fault(p)
    if fault is not None:
        cls = LinkError if p.is_symlink() else ApfMjError
        raise cls(f"cannot write {p}: {fault}")
    return p


def fsync_dir(folder: Path) -> None:
    """``fsync`` a folder (a rename in it survives a power cut); failures are ignored."""
    try:
        fd = os.open(folder, os.O_RDONLY | _CLOEXEC)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_atomic(path: str | Path, data: bytes | str | None = None, *, chunks=None) -> None:
    """Replace ``path`` by ``data`` (or the byte strings of the iterable ``chunks``) all at
    once: a kill leaves the old file or the new one; see the module docstring for the checks.

    Raises:
        OSError: the write failed (no space, read-only); the temporary file is removed.
        ApfMjError: ``path`` is a link, a folder or a special file.
    """
    p = check_output(path)
    if isinstance(data, str):
        data = data.encode()
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            if data is not None:
                fh.write(data)
            for chunk in chunks or ():
                fh.write(chunk)
            fh.flush()
            os.fsync(fh.fileno())
        check_output(p)  # nothing planted at the target meanwhile
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    fsync_dir(p.parent)


def save_figure(fig, path: str | Path) -> Path:
    """Save a matplotlib figure to ``path`` (PNG) through :func:`write_atomic`: matplotlib's
    own ``savefig(path)`` would follow a link planted at ``path``."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".") or "png")
    write_atomic(path, buf.getvalue())
    return Path(path)


def open_append(path: str | Path, *, create: bool = True, read: bool = False) -> int:
    """A file descriptor appending to the regular file ``path`` (created ``0o644`` where
    ``create``; readable too where ``read``), never through a link.

    Raises:
        LinkError: ``path`` is a symbolic link.
        OSError: it cannot be opened.
    """
    p = Path(path)
    flags = (os.O_RDWR if read else os.O_WRONLY) | os.O_APPEND | _NOFOLLOW | _CLOEXEC
    flags |= os.O_CREAT if create else 0
    try:
        fd = os.open(p, flags, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _link_error(p, "write") from None
        raise
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise ApfMjError(f"cannot write {p}: it is not a regular file")
    return fd


def open_read(path: str | Path):
    """The regular file ``path`` opened for reading in binary, never through a link.

    Raises:
        LinkError: ``path`` is a symbolic link.
        ApfMjError: it is not a regular file (a folder, a FIFO, a device).
        OSError: it cannot be opened (FileNotFoundError where it does not exist).
    """
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY | _NOFOLLOW | _CLOEXEC | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _link_error(p, "read") from None
        raise
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise ApfMjError(f"cannot read {p}: it is not a regular file")
    return os.fdopen(fd, "rb")


def resolve_folder(folder: str | Path, what: str = "--out") -> Path:
    """``folder`` as given, checked: a link loop or a file where a folder is expected is one
    line (the folder itself may be a link the user made: it is followed)."""
    p = Path(folder)
    try:
        p.resolve(strict=False)
        if p.exists() and not p.is_dir():
            raise ApfMjError(f"{what} {p}: expected a folder, it is a file")
    except RuntimeError as exc:  # Python < 3.13: "Symlink loop from ..."
        raise ApfMjError(f"{what} {p}: {exc} (a symbolic link that points to itself)") from None
    except OSError as exc:
        raise ApfMjError(f"{what} {p}: {exc.strerror or exc}") from None
    return p
