"""The planner's compiled kernels (numba), one module per concept.

* :mod:`.kinematics`: modified-DH forward kinematics of any serial arm (Eq. 1), the flange
  Jacobian and the point-Jacobian products of Eqs. (7) and (13), rotation matrix to quaternion.
* :mod:`.geometry`: the signed distance and outward normal of every registered obstacle kind
  (dispatched over :data:`apf_mj.obstacles.ALL_KINDS`, whose kernels live in each kind's own
  file), and the exact capsule-obstacle distance.
* :mod:`.clearance`: link samples in the world and their per-capsule sampled clearances.
* :mod:`.window`: the local-minimum detector of Section 3 (shared with the numpy planner and the
  mink baseline through :class:`apf_mj.local_minimum.LocalMinimumDetector`).
* :mod:`.profile`: the repulsion profile of Eq. (12) (a force's magnitude at a clearance).
* :mod:`.self_collision`: the closest points of two capsule axes and the repulsion between the
  robot's self-collision pairs.
* :mod:`.joint_limits`: the joint-limit repulsion and the null-space projection of redundant
  arms.
* :mod:`.validity`: the global planner's state and motion checks.
* :mod:`.step`: one APF step (Eqs. 8-17 and the escape), composed of the above.

Data crosses into the kernels as a few typed arrays whose fields are named (numpy structured
dtypes, :mod:`.layout`), so a kernel reads ``params.k_rep``, never ``prm[2]``.

Numba caches compiled code on disk per source file and checks only that file. The obstacle
registry is read at import and the kinds' kernels live in their own files, and one kernel inlines
others from other files, so a cache compiled for another registry or another version of a
callee would be stale: :func:`_drop_stale_cache` deletes this package's cache files when any of
them changes.

The first run after an install (or after a kernel's source changed) compiles the kernels, which
takes a while: :func:`announce_compilation` (the command line calls it) prints
:data:`COMPILE_NOTE` on stderr when this process starts compiling one of them, that is when
numba's cache holds none for it (numba's ``numba:compile`` event fires on a cache miss only).
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path
from typing import Any

try:
    import numba
    from numba.core.errors import NumbaExperimentalFeatureWarning

    # literal_unroll over the registered kinds' kernels types them as first-class functions.
    warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)
    njit = numba.njit(cache=True, fastmath=False, nogil=True)
except ImportError:  # pragma: no cover - numba is a dependency
    numba = None  # type: ignore[assignment]

    def njit(f):
        return f


__all__ = ["COMPILE_NOTE", "announce_compilation", "available", "njit"]

#: The line :func:`announce_compilation` prints when this process compiles the kernels.
COMPILE_NOTE = (
    "apf-mj: compiling the planner kernels (numba), once: about 20 s; later runs load them "
    "from the cache"
)
#: Whether announce_compilation was called, in which process, and whether it printed.
_NOTE: dict[str, Any] = {"pid": None, "printed": False, "listening": False}


def available() -> bool:
    """Whether numba is installed (the compiled planner falls back to the reference without)."""
    return numba is not None


def _note_compile(dispatcher: Any) -> bool:
    """Print :data:`COMPILE_NOTE` (once per process) when ``dispatcher`` is one of apf_mj's
    kernels and :func:`announce_compilation` asked for it in this process; whether it did."""
    if _NOTE["printed"] or _NOTE["pid"] != os.getpid():  # a forked pool worker stays quiet
        return False
    module = getattr(getattr(dispatcher, "py_func", None), "__module__", None) or ""
    if not module.startswith("apf_mj."):
        return False
    _NOTE["printed"] = True
    print(COMPILE_NOTE, file=sys.stderr, flush=True)
    return True


def announce_compilation() -> None:
    """From now on, print :data:`COMPILE_NOTE` on stderr, once, when this process compiles one
    of apf_mj's kernels: numba found no cached code for it (a cold cache: the first run, or a
    kernel's source changed). A warm cache prints nothing; stdout is never written."""
    _NOTE["pid"] = os.getpid()
    if numba is None or _NOTE["listening"]:
        return
    from numba.core import event

    class CompileNote(event.Listener):
        def on_start(self, ev) -> None:
            _note_compile((ev.data or {}).get("dispatcher"))

        def on_end(self, ev) -> None:
            pass

    event.register("numba:compile", CompileNote())
    _NOTE["listening"] = True


def _drop_stale_cache() -> None:
    """Delete this package's numba cache when the registry or a kernel it calls changed.

    Numba checks only the source file of the function it caches, but :mod:`.geometry` and
    :mod:`.step` call kernels defined in other files (each obstacle kind's, the shared convex
    distances of :mod:`apf_mj.obstacles.convex`, the literal gantry field's, and this package's
    other modules): the stamp is those files' names, sizes and
    modification times.
    """
    import inspect

    from ..fields import base as field_base
    from ..fields import gantry as gantry_field
    from ..obstacles import ALL_KINDS
    from ..obstacles import base as obstacle_base
    from ..obstacles import convex as obstacle_convex

    files = {inspect.getfile(k) for k in ALL_KINDS}
    files |= {inspect.getfile(gantry_field), inspect.getfile(obstacle_base)}
    files |= {inspect.getfile(field_base)}  # MIN_CLEARANCE and TIE, compiled in as constants
    files |= {inspect.getfile(obstacle_convex)}
    # ... and this package's own files: step.py inlines kernels of the others
    files |= {str(p) for p in Path(__file__).parent.glob("*.py")}
    parts = [f"{k.__module__}.{k.__qualname__}" for k in ALL_KINDS]
    for f in sorted(files):
        st = os.stat(f)
        parts.append(f"{f}:{st.st_size}:{st.st_mtime_ns}")
    stamp = "\n".join(parts)
    cache = Path(__file__).parent / "__pycache__"
    mark = cache / "registry.txt"
    try:
        if mark.exists() and mark.read_text() == stamp:
            return
        for p in cache.glob("*.nb[ci]"):
            p.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        mark.write_text(stamp)
    except OSError:  # a read-only install: numba then caches elsewhere or not at all
        pass


_drop_stale_cache()
