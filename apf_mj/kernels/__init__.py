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
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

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


__all__ = ["available", "njit"]


def available() -> bool:
    """Whether numba is installed (the compiled planner falls back to the reference without)."""
    return numba is not None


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
