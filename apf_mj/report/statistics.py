"""The numbers of a sweep's report: per planner variant, side by side, success rate with a 95 %
Wilson score interval (:func:`wilson_interval`), collision rate (episodes with any
robot-obstacle or robot-floor contact; a success with a contact is flagged as a bug), the
outcome breakdown, percentiles of minimum clearance, steps and path length, planner step time,
and local-minimum escapes (:func:`summarize`). Episodes whose start was already in collision,
or whose goal was unusable, are counted in the breakdown but left out of the success rate
("valid" episodes).

Beside it, the success rate over *feasible* episodes: rows whose feasibility label (the column
``feasible``, the oracle's answer for the problem, the same for every variant) is
``"feasible"``, with its Wilson interval and the counts of ``infeasible`` and ``unknown`` rows
(and of unlabelled ones: OMPL missing, or a label that failed). Then time to goal (``sim_time``
of reached episodes) and global queries per episode.

The variants run on the same problems, so they are also compared pair by pair
(:func:`paired_comparison`): on the rows valid for both (the same ``episode`` and
``start_index``), the counts of rows both reach, only one reaches and neither reaches, McNemar's
exact test on the discordant rows (a two-sided binomial test of "only A" among the discordant
ones at p = 1/2, :func:`mcnemar_exact`) with Holm's adjustment over the pairs
(:func:`holm_adjust`), and per problem (``episode``) the wins, losses and ties (which variant
reaches the goal from more of the problem's starts).

A sweep with moving obstacles (an ``obstacleJ_speed`` column, :mod:`apf_mj.sweep.problems`) also
gets the collision and success rates per variant against the obstacle's speed, in bins of
0.1 m/s (:func:`by_speed`), and the tracking error of a moving goal where the rows have one.
"""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np

from ..errors import ApfMjTypeError
from ..sweep.results import ALL_OUTCOMES
from ..sweep.table import Table

__all__ = [
    "ALL_OUTCOMES",
    "INVALID",
    "SPEED_BIN",
    "by_speed",
    "finite",
    "holm_adjust",
    "mcnemar_exact",
    "paired_comparison",
    "summarize",
    "wilson_interval",
]

#: The outcomes of an episode that was not run for its goal (left out of the rates).
INVALID = ("start_in_collision", "goal_in_collision", "unreachable")


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion (0, 1 for n = 0)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def _table(rows) -> Table:
    """``rows`` as a :class:`~apf_mj.sweep.table.Table` (a table, or rows as mappings)."""
    if isinstance(rows, Table):
        return rows
    if isinstance(rows, (str, bytes)) or not hasattr(rows, "__iter__"):
        raise ApfMjTypeError(
            f"rows: expected a Table or an iterable of row mappings, got {type(rows).__name__}"
        )
    return Table.from_rows(rows)


def finite(a: np.ndarray) -> np.ndarray:
    """The finite values of ``a``."""
    return a[np.isfinite(a)]


def _mean(a: np.ndarray) -> float | None:
    """The mean, or None for no values (a variant whose episodes all ended as errors)."""
    a = finite(a)
    return float(a.mean()) if len(a) else None


def _median(a: np.ndarray) -> float | None:
    a = finite(a)
    return float(np.median(a)) if len(a) else None


def _pct(a: np.ndarray, qs=(5, 50, 95)) -> dict:
    a = finite(a)
    if len(a) == 0:
        return {f"p{q}": None for q in qs}
    return {f"p{q}": float(np.percentile(a, q)) for q in qs}


#: The kinds of contact a row counts (``collision_with`` in a summary) -> their row columns.
CONTACT_KINDS = {"obstacle": "contacts", "floor": "floor_contacts", "self": "self_contacts"}


def _touched(t: Table) -> np.ndarray:
    """Per row, any MuJoCo contact of the robot: with an obstacle, the floor or itself."""
    c = t.columns()
    return np.logical_or.reduce([np.nan_to_num(c[col]) > 0 for col in CONTACT_KINDS.values()])


def _counts(codes: np.ndarray, names: list[str]) -> dict[str, int]:
    if not len(codes):
        return {}
    n = np.bincount(codes.astype(np.int64), minlength=len(names))
    return {s: int(k) for s, k in zip(names, n) if k}


def _feasibility(t: Table, m: np.ndarray, reached: np.ndarray) -> dict:
    """The feasibility part of a variant's summary (rows ``m`` labelled by the oracle)."""
    labels = _counts(t.columns()["feasible"][m], t.feasibility)
    feasible = m & t.feasible_is("feasible")
    ok = int((feasible & reached).sum())
    n = int(feasible.sum())
    lo, hi = wilson_interval(ok, n)
    failed = _counts(t.columns()["outcome"][feasible & ~reached], t.outcomes)
    return {
        "labelled": int(m.sum()) - labels.get("", 0),
        "feasible": n,
        "infeasible": labels.get("infeasible", 0),
        "unknown": labels.get("unknown", 0),
        "unlabelled": labels.get("", 0),
        "success_feasible": ok,
        "success_feasible_rate": ok / n if n else None,
        "success_feasible_ci95": [lo, hi],
        "failed_feasible_outcomes": failed,
        "success_feasible_by_margin": _by_margin(t, m, reached),
    }


def _by_margin(t: Table, m: np.ndarray, reached: np.ndarray) -> dict[str, dict]:
    """Success over the rows ``m`` with a path at each clearance of the ladder (their
    ``feasible_margin`` at least that margin), with Wilson intervals: {"0.02": {...}, ...}."""
    from ..global_planning.oracle import LADDER

    have = t.columns()["feasible_margin"]
    out = {}
    for margin in LADDER:
        rows = m & (np.nan_to_num(have, nan=-1.0) >= margin - 1e-12)
        n, ok = int(rows.sum()), int((rows & reached).sum())
        out[f"{margin:g}"] = {
            "feasible": n,
            "success": ok,
            "rate": ok / n if n else None,
            "ci95": list(wilson_interval(ok, n)),
        }
    return out


def summarize(rows) -> dict:
    """The statistics of a sweep's rows, per variant: ``rows`` a
    :class:`~apf_mj.sweep.table.Table` or rows as mappings (``episodes.csv`` rows).

    Raises:
        ApfMjError: rows without the key columns (``variant``, ``episode``, ``outcome``).
    """
    t = _table(rows)
    c = t.columns()
    invalid = t.outcome_is(*INVALID)
    reached = t.outcome_is("reached")
    touched = _touched(t)
    out = {}
    for g in t.order():
        label = t.labels[g]
        m = c["group"] == g
        valid = m & ~invalid
        ok = valid & reached
        bugs = ok & touched
        n_valid, n_ok, n_contact = int(valid.sum()), int(ok.sum()), int((valid & touched).sum())
        lo, hi = wilson_interval(n_ok, n_valid)
        escapes = c["escapes"][valid]
        outcomes = _counts(c["outcome"][m], t.outcomes)
        out[label] = {
            "variant": t.numbers[g],
            "episodes": int(m.sum()),
            "valid": n_valid,
            "success": n_ok,
            "success_rate": n_ok / n_valid if n_valid else None,
            "success_ci95": [lo, hi],
            "collision": n_contact,
            "collision_rate": n_contact / n_valid if n_valid else None,
            "collision_ci95": list(wilson_interval(n_contact, n_valid)),
            "collision_with": {  # valid episodes with a contact of each kind (some: several)
                kind: int((valid & (np.nan_to_num(c[col]) > 0)).sum())
                for kind, col in CONTACT_KINDS.items()
            },
            "success_with_contact": int(bugs.sum()),
            "success_with_contact_episodes": [
                (int(e), int(s)) for e, s in zip(c["episode"][bugs][:20], c["start"][bugs][:20])
            ],
            "outcomes": {k: outcomes.get(k, 0) for k in ALL_OUTCOMES},
            "min_clearance_m": _pct(c["min_clearance"][valid]),
            "steps_to_goal": _pct(c["steps"][ok]),
            "path_length_m": _pct(c["path_length"][ok]),
            "time_to_goal_s": _pct(c["sim_time"][ok]),
            "global_queries_mean": _mean(c["global_queries"][valid]),
            **_feasibility(t, m, reached),
            "planner_step_us": {
                "p50": _median(c["planner_step_us_p50"][valid]),
                "p98": _median(c["planner_step_us_p98"][valid]),
            },
            "local_minima_mean": _mean(c["local_minima"][valid]),
            "episodes_with_escapes": int((finite(escapes) > 0).sum()),
            "successes_after_escape": int((ok & (np.nan_to_num(c["escapes"]) > 0)).sum()),
        }
    return out


#: [m/s] the width of the speed bins of :func:`by_speed`.
SPEED_BIN = 0.1


def by_speed(rows) -> list[dict]:
    """Per variant and obstacle-speed bin (``SPEED_BIN`` wide, [lo, hi)), over the valid rows:
    their number, collisions (any contact) and successes, each rate with its 95 % Wilson
    interval, and the median tracking error p95 [m] where the rows tracked a moving goal.
    Empty for a sweep without moving obstacles. ``rows``: as :func:`summarize` takes them."""
    t = _table(rows)
    c = t.columns()
    moving = np.isfinite(c["speed"]) & ~t.outcome_is(*INVALID)
    if not moving.any():
        return []
    bins = np.floor(c["speed"][moving] / SPEED_BIN + 1e-9).astype(np.int64)
    groups = c["group"][moving]
    hit_all, ok_all = _touched(t)[moving], t.outcome_is("reached")[moving]
    track_all = c["tracking_error_p95"][moving]
    rank = {g: i for i, g in enumerate(t.order())}
    out = []
    for g, b in sorted(
        {(int(g), int(b)) for g, b in zip(groups, bins)}, key=lambda k: (rank[k[0]], k[1])
    ):
        m = (groups == g) & (bins == b)
        n, hit, ok = int(m.sum()), int(hit_all[m].sum()), int(ok_all[m].sum())
        out.append(
            {
                "variant": t.labels[g],
                "speed_low": round(b * SPEED_BIN, 6),
                "speed_high": round((b + 1) * SPEED_BIN, 6),
                "valid": n,
                "collision": hit,
                "collision_rate": hit / n,
                "collision_ci95": list(wilson_interval(hit, n)),
                "success": ok,
                "success_rate": ok / n,
                "success_ci95": list(wilson_interval(ok, n)),
                "tracking_error_p95_median": _median(track_all[m]),
            }
        )
    return out


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """McNemar's exact test: the two-sided p-value of ``only_a`` rows that only A reached
    against ``only_b`` that only B reached (the discordant pairs), a binomial test of
    ``only_a`` in ``only_a + only_b`` trials at p = 1/2 (scipy's ``binomtest``); 1.0 without
    discordant pairs."""
    n = only_a + only_b
    if n == 0:
        return 1.0
    from scipy.stats import binomtest  # type: ignore[import-untyped]

    return min(1.0, float(binomtest(only_a, n, 0.5, alternative="two-sided").pvalue))


def holm_adjust(pvalues: list[float]) -> list[float]:
    """Holm's step-down adjustment of ``pvalues`` (the family-wise error rate over them all),
    in their order."""
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: pvalues[i])
    out = [1.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        out[i] = running
    return out


def paired_comparison(rows) -> list[dict]:
    """Every pair (A, B) of variants (in variant order, A first) on the same rows.

    The rows of a pair are the (episode, start_index) that both variants have as *valid* rows
    (the episodes :func:`summarize` rates: start free, goal reachable; an ``error`` row is a
    valid failure there too). Returns, per pair: ``a``, ``b``, ``pairs`` (rows), ``both``,
    ``only_a``, ``only_b``, ``neither`` (reached by both, by A only, B only, neither),
    ``p_value`` (:func:`mcnemar_exact` of ``only_a`` and ``only_b``), ``p_holm`` (Holm-adjusted
    over all the pairs) and per problem (``episode``; its starts together): ``problems``,
    ``a_wins`` (A reaches from more of the problem's paired starts than B), ``b_wins`` and
    ``ties``. ``rows``: as :func:`summarize` takes them.
    """
    t = _table(rows)
    c = t.columns()
    valid = ~t.outcome_is(*INVALID)
    reached = t.outcome_is("reached")
    per: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for g in range(len(t.labels)):
        m = valid & (c["group"] == g)
        key = c["episode"][m].astype(np.int64) * (1 << 24) + c["start"][m]
        # the last row of a key counts (rows of one folder have one per key)
        rev_key, rev_first = np.unique(key[::-1], return_index=True)
        last = len(key) - 1 - rev_first
        per[g] = (rev_key, reached[m][last], c["episode"][m][last])
    out: list[dict] = []
    for ga, gb in combinations(t.order(), 2):
        ka, ra, ea = per[ga]
        kb, rb, _ = per[gb]
        _, ia, ib = np.intersect1d(ka, kb, assume_unique=True, return_indices=True)
        xa, xb, ep = ra[ia], rb[ib], ea[ia]
        only_a, only_b = int((xa & ~xb).sum()), int((~xa & xb).sum())
        problems, inv = np.unique(ep, return_inverse=True)
        sa = np.bincount(inv, weights=xa, minlength=len(problems))
        sb = np.bincount(inv, weights=xb, minlength=len(problems))
        out.append(
            {
                "a": t.labels[ga],
                "b": t.labels[gb],
                "pairs": len(ia),
                "both": int((xa & xb).sum()),
                "only_a": only_a,
                "only_b": only_b,
                "neither": int((~xa & ~xb).sum()),
                "p_value": mcnemar_exact(only_a, only_b),
                "problems": len(problems),
                "a_wins": int((sa > sb).sum()),
                "b_wins": int((sb > sa).sum()),
                "ties": int((sa == sb).sum()),
            }
        )
    for pair, adjusted in zip(out, holm_adjust([p["p_value"] for p in out])):
        pair["p_holm"] = adjusted
    return out
