"""A sweep file (TOML, :ref:`sweeps`): what varies around a base scenario, as a frozen
:class:`Sweep`.

The file is read and checked by :mod:`apf_mj.readers.sweep` (:func:`load_sweep`, importable from
here as before); this module holds the data and what drawing needs of it (:func:`_drawn`,
:func:`_with_params`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import ApfMjValueError
from ..scenario import Scenario

__all__ = [
    "ObstacleRanges",
    "Range",
    "Sweep",
    "variant_label",
]


def fingerprint(definition: dict) -> str:
    """SHA-256 of a definition's canonical JSON (sorted keys; TOML dates as strings): a
    sweep's, and a results folder's (:mod:`apf_mj.sweep.results`)."""
    text = json.dumps(definition, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Range:
    """Uniform ranges [low, high] for a vector; low == high fixes the value."""

    low: tuple[float, ...]
    high: tuple[float, ...]

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.low, self.high)


@dataclass(frozen=True)
class ObstacleRanges:
    """What a sweep draws for the base's obstacle ``index``: ranges of its kind's rangeable
    parameters (``Param.rangeable``), as (name, range) pairs in the kind's PARAMS order, and, for
    a kind with ``SWEEP_BETWEEN``, that position at a fraction ``between`` of the way from the
    start flange to the goal plus a uniform offset in a cube of half-width ``offset`` [m]."""

    index: int
    ranges: tuple[tuple[str, Range], ...] = ()
    between: Range | None = None
    offset: float = 0.0
    # a moving obstacle (its base has a path): every waypoint's centre shifted by a drawn
    # vector [m], the path retimed to a drawn constant speed [m/s] from a drawn start time [s]
    path_shift: Range | None = None
    speed: Range | None = None
    delay: Range | None = None

    def range(self, name: str) -> Range | None:
        """The range of parameter ``name``, or None."""
        return dict(self.ranges).get(name)


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file."""

    name: str
    path: str | None
    base: Scenario
    episodes: int
    seed: int
    mode: str
    start_q: Range | None
    start_position: Range | None
    start_euler: Range | None
    start_ik: bool
    goal_position: Range | None
    goal_euler: Range | None
    obstacles: tuple[ObstacleRanges, ...]
    variants: tuple[dict, ...]
    description: str = ""
    reject_collisions: bool = True
    #: False: no OMPL feasibility labels for the rows (the sweep key ``oracle``; faster).
    oracle: bool = True
    #: MotionBenchMaker's scene variation and goal queries (:mod:`apf_mj.sweep.variation`).
    variation: Any = None
    goal_queries: tuple = ()
    document: dict = field(default_factory=dict, compare=False, repr=False)  # the parsed file
    base_document: dict = field(default_factory=dict, compare=False, repr=False)

    def variant_label(self, v: int) -> str:
        return variant_label(self.variants[v])

    def labels(self) -> list[str]:
        return [self.variant_label(v) for v in range(len(self.variants))]

    def definition(self) -> dict:
        """Everything that defines this sweep's rows, for the results folder's fingerprint.

        The sweep file's content but for ``episodes`` (a resume may run more or fewer problems),
        ``description`` and ``base`` (its path: the base scenario's *content* counts instead),
        the variants, and the package version (a new release may change results). ``oracle``
        counts only when false, so that the sweeps written before it keep their fingerprints.
        """
        from .. import __version__

        skip = ("episodes", "description", "base", "oracle")
        doc = {k: v for k, v in self.document.items() if k not in skip}
        out: dict[str, Any] = {
            "apf_mj": __version__,
            "sweep": doc,
            "base_scenario": self.base_document,
            "variants": self.labels(),
        }
        gp = self.base.goal_path
        if gp is not None:  # a CSV goal path's content is not in the scenario file
            out["goal_path"] = [gp.times.tolist(), gp.positions.tolist(), gp.quats.tolist()]
        if not self.oracle:
            out["oracle"] = False
        return out

    @property
    def fingerprint(self) -> str:
        return fingerprint(self.definition())

    def with_seed(self, seed: int) -> Sweep:
        """The same sweep with another ``seed`` (other problems: a held-out set of the same
        distribution; its definition, fingerprint and results folder are its own).

        Raises:
            ApfMjValueError: ``seed`` is not a whole number in [0, 2**63).
        """
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ApfMjValueError(f"--seed: expected a whole number >= 0, got {seed!r}")
        if not 0 <= int(seed) < 2**63:
            raise ApfMjValueError(f"--seed: expected a whole number in [0, 2**63), got {seed!r}")
        return replace(self, seed=int(seed), document={**self.document, "seed": int(seed)})


def _fmt(x) -> str:
    return str(x).lower() if isinstance(x, bool) else str(x)


def variant_label(variant: dict) -> str:
    """A variant's label, which names its rows: ``key=value`` pairs in its order ("default")."""
    return ",".join(f"{k}={_fmt(x)}" for k, x in variant.items()) or "default"


def _drawn(param, value):
    """A drawn (or range-end) value as the parameter takes it: a float, or a tuple of floats."""
    v = np.atleast_1d(np.asarray(value, dtype=float))
    return float(v[0]) if param.size == 1 else tuple(float(x) for x in v)


def _with_params(obstacle, values: dict):
    """``obstacle`` with the parameters ``values`` replaced (a parameter's ``excludes`` reset to
    their defaults: a drawn ``euler_zyx`` drops a base ``quat``)."""
    kind = type(obstacle)
    kw = dict(values)
    for name in values:
        for other in kind.param(name).excludes:
            kw.setdefault(other, kind.param(other).default)
    return replace(obstacle, **kw)
