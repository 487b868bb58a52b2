"""Statistics of a sweep: ``apf-mj report DIR`` writes ``report.md``, ``summary.json`` and plots.

Per planner variant, side by side: success rate with a 95 % Wilson score interval, collision
rate (episodes with any robot-obstacle or robot-floor contact; a success with a contact is
flagged as a bug),
the outcome breakdown, percentiles of minimum clearance, steps and path length, planner step
time, and local-minimum escapes. Episodes whose start was already in collision, or whose goal
was unusable, are counted in the breakdown but left out of the success rate ("valid" episodes).

Beside it, the success rate over *feasible* episodes: rows whose feasibility label (the column
``feasible``, the oracle's answer for the problem, the same for every variant) is
``"feasible"``, with its Wilson interval and the counts of ``infeasible`` and ``unknown`` rows
(and of unlabelled ones: OMPL missing, or a label that failed). Then time to goal (``sim_time``
of reached episodes) and global queries per episode.

The variants run on the same problems, so they are also compared pair by pair
(:func:`paired_comparison`): on the rows valid for both (the same ``episode`` and
``start_index``), the counts of rows both reach, only one reaches and neither reaches, McNemar's
exact test on the discordant rows (a two-sided binomial test of "only A" among the discordant
ones at p = 1/2, :func:`mcnemar_exact`) with Holm's adjustment over the pairs, and per problem
(``episode``) the wins, losses and ties (which variant reaches the goal from more of the
problem's starts).

A sweep with moving obstacles (an ``obstacleJ_speed`` column, :mod:`apf_mj.sweep.problems`) also
gets the collision and success rates per variant against the obstacle's speed, in bins of
0.1 m/s (:func:`by_speed`), and the tracking error of a moving goal where the rows have one.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Callable
from functools import partial
from itertools import combinations
from pathlib import Path
from typing import cast

import numpy as np

from ..episode import OUTCOMES
from ..errors import ApfMjError, ApfMjTypeError
from ..outputs import resolve_folder, save_figure, write_atomic
from ..sweep.results import CSV_NAME, read_folder
from ..sweep.table import Table

__all__ = [
    "by_speed",
    "holm_adjust",
    "mcnemar_exact",
    "paired_comparison",
    "summarize",
    "wilson_interval",
    "write_report",
]

log = logging.getLogger("apf_mj")

INVALID = ("start_in_collision", "goal_in_collision", "unreachable")
ALL_OUTCOMES = (*OUTCOMES, "error")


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


def _finite(a: np.ndarray) -> np.ndarray:
    return a[np.isfinite(a)]


def _mean(a: np.ndarray) -> float | None:
    """The mean, or None for no values (a variant whose episodes all ended as errors)."""
    a = _finite(a)
    return float(a.mean()) if len(a) else None


def _median(a: np.ndarray) -> float | None:
    a = _finite(a)
    return float(np.median(a)) if len(a) else None


def _pct(a: np.ndarray, qs=(5, 50, 95)) -> dict:
    a = _finite(a)
    if len(a) == 0:
        return {f"p{q}": None for q in qs}
    return {f"p{q}": float(np.percentile(a, q)) for q in qs}


def _touched(t: Table) -> np.ndarray:
    """Per row, any MuJoCo contact of the robot: with an obstacle, the floor or itself."""
    c = t.columns()
    return (
        (np.nan_to_num(c["contacts"]) > 0)
        | (np.nan_to_num(c["floor_contacts"]) > 0)
        | (np.nan_to_num(c["self_contacts"]) > 0)
    )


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
            "episodes_with_escapes": int((_finite(escapes) > 0).sum()),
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


def _speed_markdown(table: list[dict]) -> list[str]:
    if not table:
        return []
    lines = [
        "",
        "## Against the moving obstacle's speed",
        "",
        "| variant | speed [m/s] | valid | collisions [95 % CI] | success [95 % CI] | "
        "tracking error p95, median [m] |",
        "|---|---|---|---|---|---|",
    ]
    for t in table:
        c_lo, c_hi = t["collision_ci95"]
        s_lo, s_hi = t["success_ci95"]
        track = t["tracking_error_p95_median"]
        lines.append(
            f"| `{t['variant']}` | {t['speed_low']:.1f}-{t['speed_high']:.1f} | {t['valid']} | "
            f"{t['collision']} ({t['collision_rate']:.1%}) [{c_lo:.1%}, {c_hi:.1%}] | "
            f"{t['success']} ({t['success_rate']:.1%}) [{s_lo:.1%}, {s_hi:.1%}] | "
            f"{'-' if track is None else format(track, '.3f')} |"
        )
    return lines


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


def _p(x: float) -> str:
    return "1" if x >= 0.9995 else f"{x:.3g}" if x >= 1e-4 else f"{x:.1e}"


def _paired_markdown(paired: list[dict]) -> list[str]:
    if not paired:
        return []
    lines = [
        "",
        "## Paired comparison (the same problems)",
        "",
        "| A | B | paired rows | both reached | only A | only B | neither | McNemar p | "
        "Holm p | problems: A better / B better / tie |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for q in paired:
        lines.append(
            f"| `{q['a']}` | `{q['b']}` | {q['pairs']} | {q['both']} | {q['only_a']} | "
            f"{q['only_b']} | {q['neither']} | {_p(q['p_value'])} | {_p(q['p_holm'])} | "
            f"{q['a_wins']} / {q['b_wins']} / {q['ties']} |"
        )
    lines += [
        "",
        "Paired rows: the (episode, start) rows valid for both variants. McNemar's exact test "
        "(two-sided) on the rows only one of the two reached; Holm p adjusts it over the "
        f"{len(paired)} pair(s). Per problem, A is better where it reaches the goal from more "
        "of the problem's paired starts than B (one start per problem: the discordant rows).",
    ]
    return lines


def _f(x, fmt="{:.3f}"):
    return "-" if x is None else fmt.format(x)


def _labels_cell(s: dict) -> str:
    return f"{s['infeasible']} / {s['unknown']} / {s['unlabelled']}"


def _margins(summary: dict) -> list[str]:
    """The ladder's margins the summary has labels for (none: the rows have no
    ``feasible_margin``)."""
    for s in summary.values():
        by = s.get("success_feasible_by_margin") or {}
        if any(v["feasible"] for v in by.values()):
            return list(by)
    return []


def _margin_cell(s: dict, *, key: str) -> str:
    v = (s.get("success_feasible_by_margin") or {}).get(key)
    if not v or not v["feasible"]:
        return "-"
    lo, hi = v["ci95"]
    return f"{v['success']}/{v['feasible']} = {v['rate']:.1%} [{lo:.1%}, {hi:.1%}]"


def _markdown(
    summary: dict,
    meta: dict,
    problems: list[str] | tuple = (),
    paired: list[dict] | tuple = (),
    speeds: list[dict] | tuple = (),
) -> str:
    labels = list(summary)
    lines = [f"# Sweep report: {meta.get('name', '')}", ""]
    if meta:
        lines += [
            f"- sweep file: `{meta.get('sweep', '')}`",
            f"- problems: {meta.get('episodes')}, seed {meta.get('seed')}, mode {meta.get('mode')}",
            "",
        ]

    def pct(s, key, fmt):
        return " / ".join(_f(s[key][p], fmt) for p in ("p5", "p50", "p95"))

    def ci(s, rate, interval):
        lo, hi = s[interval]
        return f"{_f(s[rate], '{:.1%}')} [{lo:.1%}, {hi:.1%}]"

    rows = [
        ("episodes (rows)", lambda s: str(s["episodes"])),
        ("valid episodes", lambda s: str(s["valid"])),
        ("success rate [95 % CI]", lambda s: ci(s, "success_rate", "success_ci95")),
        ("feasible episodes (oracle)", lambda s: str(s["feasible"])),
        (
            "success rate over feasible [95 % CI]",
            lambda s: ci(s, "success_feasible_rate", "success_feasible_ci95"),
        ),
        ("infeasible / unknown / unlabelled", _labels_cell),
        *(
            (
                f"success over feasible at {float(k) * 1000:g} mm [95 % CI]",
                cast(Callable[[dict], str], partial(_margin_cell, key=k)),
            )
            for k in _margins(summary)
        ),
        ("collision rate [95 % CI]", lambda s: ci(s, "collision_rate", "collision_ci95")),
        ("successes with a contact (bug)", lambda s: str(s["success_with_contact"])),
    ]
    rows += [
        (f"outcome: {k}", partial(lambda s, k: str(s["outcomes"][k]), k=k)) for k in ALL_OUTCOMES
    ]
    rows += [
        ("min clearance [m] p5 / p50 / p95", lambda s: pct(s, "min_clearance_m", "{:.3f}")),
        ("steps to goal p5 / p50 / p95", lambda s: pct(s, "steps_to_goal", "{:.0f}")),
        ("path length [m] p5 / p50 / p95", lambda s: pct(s, "path_length_m", "{:.3f}")),
        ("time to goal [s] p5 / p50 / p95", lambda s: pct(s, "time_to_goal_s", "{:.2f}")),
        (
            "planner step p50 / p98 [us]",
            lambda s: (
                f"{_f(s['planner_step_us']['p50'], '{:.0f}')}"
                f" / {_f(s['planner_step_us']['p98'], '{:.0f}')}"
            ),
        ),
        ("local minima per episode (mean)", lambda s: _f(s["local_minima_mean"], "{:.2f}")),
        ("global queries per episode (mean)", lambda s: _f(s["global_queries_mean"], "{:.2f}")),
        ("episodes with escapes", lambda s: str(s["episodes_with_escapes"])),
        ("successes after an escape", lambda s: str(s["successes_after_escape"])),
    ]
    lines.append("| | " + " | ".join(f"`{v}`" for v in labels) + " |")
    lines.append("|---|" + "---|" * len(labels))
    for name, fn in rows:
        lines.append(f"| {name} | " + " | ".join(fn(summary[v]) for v in labels) + " |")
    bugs = {
        v: s["success_with_contact_episodes"]
        for v, s in summary.items()
        if s["success_with_contact"]
    }
    lines.append("")
    if bugs:
        lines.append(
            "**Flagged:** episodes reported as reached although MuJoCo saw a contact "
            f"(episode, start): {bugs}"
        )
    else:
        lines.append("No episode reported success with a MuJoCo contact.")
    if not any(s["labelled"] for s in summary.values()):
        lines += [
            "",
            "**Feasibility labels are missing** (the `feasible` column is empty: the sweep ran "
            "without OMPL, `pip install 'apf-mj[plan]'`, or before labels existed): no success "
            "rate over feasible episodes.",
        ]
    if problems:
        lines += ["", "**Data problems** (these lines were left out; a resume repairs them):", ""]
        lines += [f"- {p}" for p in problems]
    lines += [
        "",
        "Success and collision rates are over valid episodes (start free of contact, "
        "goal reachable). The success rate over feasible episodes is over the rows the "
        "feasibility oracle labelled `feasible` (a collision-free path with at least 5 mm of "
        "clearance in MuJoCo's geometry exists; the same label for every variant); "
        '"at X mm" is over the rows with a path at that clearance (`feasible_margin`: the '
        "largest rung of the ladder 20, 10, 5 mm with a path; near the goal configuration the "
        "path may keep the goal zone's margin, `ompl_goal_margin`). Time to goal is the simulated "
        "time of reached episodes (with the settling time in physics). Intervals are 95 % "
        "Wilson score intervals.",
    ]
    lines += _speed_markdown(list(speeds))
    lines += _paired_markdown(list(paired))
    lines.append("")
    return "\n".join(lines)


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    save_figure(fig, path)  # never through a link planted in the folder
    plt.close(fig)
    return path


#: Below this many episodes per variant the clearance figure shows every episode as a dot.
SMALL_N = 30


def _plots(summary: dict, rows: Table, out: Path, name: str = "") -> list[Path]:
    """``success_by_variant.png``, ``clearance_histogram.png`` and ``outcomes.png``: titled,
    the counts written on the bars, the clearance histograms on the same bins for every
    variant (a dot per episode when every variant has fewer than :data:`SMALL_N`)."""
    try:
        import matplotlib
    except ImportError:
        return []
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(summary)
    where = f"{name}: " if name else ""
    x = np.arange(len(labels))
    paths = []
    fig, ax = plt.subplots(figsize=(max(5, 1.6 * len(labels)), 4.2), dpi=110)
    rates = [100 * (summary[v]["success_rate"] or 0) for v in labels]
    err = np.array(
        [
            [
                100 * ((summary[v]["success_rate"] or 0) - summary[v]["success_ci95"][0]),
                100 * (summary[v]["success_ci95"][1] - (summary[v]["success_rate"] or 0)),
            ]
            for v in labels
        ]
    ).T
    err = np.clip(err, 0.0, None)  # at 0 % or 100 % rounding leaves -1e-15
    ax.bar(x, rates, yerr=err, capsize=4, color="tab:blue")
    for i, v in enumerate(labels):  # k/n above the interval: what the rate is made of
        top = 100 * summary[v]["success_ci95"][1] if summary[v]["valid"] else 0.0
        ax.annotate(
            f"{summary[v]['success']}/{summary[v]['valid']}",
            (i, min(top, 100.0)),
            xytext=(0, 3),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=8,
        )
    ax.set_xticks(x, labels, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("success rate [%] (95 % Wilson CI)")
    ax.set_ylim(0, 112)
    ax.set_yticks(range(0, 101, 20))
    ax.set_title(f"{where}success over valid episodes (reached / valid)", fontsize=10)
    paths.append(_save(plt, fig, out / "success_by_variant.png"))

    c = rows.columns()
    valid = ~rows.outcome_is(*INVALID)
    values = {
        v: _finite(c["min_clearance"][valid & (c["group"] == rows.labels.index(v))]) for v in labels
    }
    counts = {v: len(a) for v, a in values.items()}
    filled = [a for a in values.values() if len(a)]
    small = max(counts.values(), default=0) < SMALL_N
    xlabel = "minimum link-obstacle clearance over the episode [m]"
    if not filled or small:
        fig, ax = plt.subplots(figsize=(7, max(3.5, 0.5 * len(labels) + 2)), dpi=110)
        if not filled:
            ax.text(0.5, 0.5, "no valid episode with a clearance", ha="center", va="center")
            ax.set_axis_off()
            ax.set_title(f"{where}minimum clearance per valid episode", fontsize=10)
        else:  # every episode a dot, a row per variant
            jitter = np.random.default_rng(0)
            for i, v in enumerate(labels):
                a = values[v]
                ax.scatter(a, i + jitter.uniform(-0.15, 0.15, len(a)), s=22, alpha=0.8)
            ticks = [f"{v} (n = {counts[v]})" for v in labels]
            ax.set_yticks(range(len(labels)), ticks, fontsize=8)
            ax.set_ylim(len(labels) - 0.5, -0.5)
            ax.grid(axis="x", alpha=0.3)
            ax.set_xlabel(xlabel)
            ax.set_title(f"{where}minimum clearance per valid episode (a dot each)", fontsize=10)
    else:  # one panel per variant, the same bins and axes
        edges = np.histogram_bin_edges(np.concatenate(filled), bins=40)
        fig, axes = plt.subplots(
            len(labels),
            1,
            sharex=True,
            sharey=True,
            squeeze=False,
            figsize=(7, 1.0 + 1.15 * len(labels)),
            dpi=110,
        )
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for i, (v, ax) in enumerate(zip(labels, axes[:, 0])):
            ax.hist(values[v], bins=edges, color=colors[i % len(colors)], alpha=0.85)
            ax.text(
                0.99,
                0.9,
                f"{v} (n = {counts[v]})",
                transform=ax.transAxes,
                ha="right",
                va="top",
                fontsize=8,
            )
            ax.set_ylabel("episodes", fontsize=8)
            ax.tick_params(labelsize=8)
        axes[-1, 0].set_xlabel(xlabel)
        fig.suptitle(
            f"{where}minimum clearance per valid episode (the same {len(edges) - 1} bins for "
            "every variant)",
            fontsize=10,
        )
    paths.append(_save(plt, fig, out / "clearance_histogram.png"))

    fig, ax = plt.subplots(figsize=(max(6, 1.6 * len(labels) + 2), 4.2), dpi=110)
    bottom = np.zeros(len(labels))
    totals = np.array([sum(summary[v]["outcomes"].values()) for v in labels], dtype=float)
    for k in ALL_OUTCOMES:
        vals = np.array([summary[v]["outcomes"][k] for v in labels], dtype=float)
        if vals.sum():
            ax.bar(x, vals, bottom=bottom, label=k)
            for i, n in enumerate(vals):  # the count in its segment, where it fits
                if n and n >= 0.04 * totals.max():
                    ax.text(
                        i,
                        bottom[i] + n / 2,
                        f"{int(n)}",
                        ha="center",
                        va="center",
                        fontsize=8,
                        color="white",
                    )
            bottom += vals
    for i, n in enumerate(totals):
        ax.annotate(
            f"{int(n)}",
            (i, n),
            xytext=(0, 3),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=8,
        )
    ax.set_xticks(x, labels, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("episodes (rows)")
    ax.set_ylim(0, max(totals.max(initial=0) * 1.12, 1))
    ax.set_title(f"{where}outcome of every row per variant", fontsize=10)
    if ax.get_legend_handles_labels()[0]:  # no labelled artist when every row is an error
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    paths.append(_save(plt, fig, out / "outcomes.png"))
    return paths


def _write_set_report(out: Path, parts: list[dict], *, plots: bool) -> dict:
    """The report of a sweep set's folder: each part's, then one table of them all."""
    from ..sweep.sets import part_folder

    combined: dict = {}
    lines = [f"# Sweep set report: {out.name}", "", _SET_HEADER, _SET_RULE]
    tables: list[Table] = []
    for part in parts:
        folder = part_folder(out, part["name"])
        if not os.path.lexists(folder / CSV_NAME):
            lines.append(f"| {part['name']} | (not run) |" + " |" * 7)
            continue
        summary, table = _report_folder(folder, plots=plots)
        for label, s in summary.items():
            combined[f"{part['name']}: {label}"] = s
            lines.append(_set_row(part["name"], label, s))
        tables.append(table)
    speeds = by_speed(Table.concat(tables))
    if speeds:
        lines += _speed_markdown(speeds)
        lines[-len(speeds) - 4] = "## Against the moving obstacle's speed (every part)"
    lines += [
        "",
        "Success over feasible: over the rows the feasibility oracle labels `feasible`, 95 % "
        'Wilson interval ("of valid": a part without labels, e.g. a moving scene, over its '
        "valid episodes). Collisions: episodes with any robot-obstacle, robot-floor or self "
        "contact. Each part's own report is in its folder.",
        "",
    ]
    doc = {"parts": combined, **({"by_speed": speeds} if speeds else {})}
    _write_outputs(out, {"summary.json": _json(doc), "report.md": "\n".join(lines)})
    return combined


def _json(doc) -> str:
    """``doc`` as strict JSON: a non-finite number (NaN, inf) is written as null."""

    def clean(x):
        if isinstance(x, float):
            return x if math.isfinite(x) else None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x

    return json.dumps(clean(doc), indent=2, default=str, allow_nan=False)


def _write_outputs(out: Path, files: dict[str, str]) -> None:
    """Write the report's files in ``out``, each atomically and never through a link."""
    for name, text in files.items():
        try:
            write_atomic(out / name, text)
        except OSError as exc:
            raise ApfMjError(f"cannot write the report in {out}: {exc.strerror or exc}") from None


_SET_HEADER = (
    "| part | variant | valid | feasible | success over feasible [95 % CI] | collisions | "
    "min clearance p5 [m] | planner step p50 [us] | time to goal p50 [s] |"
)
_SET_RULE = "|---|---|---|---|---|---|---|---|---|"


def _set_row(part: str, label: str, s: dict) -> str:
    def num(x, fmt):
        return "-" if x is None else format(x, fmt)

    if s.get("success_feasible_rate") is not None:
        lo, hi = s["success_feasible_ci95"]
        success = f"{s['success_feasible_rate']:.1%} [{lo:.1%}, {hi:.1%}]"
    elif s.get("success_rate") is not None:  # no labels (a moving scene): over valid episodes
        lo, hi = s["success_ci95"]
        success = f"{s['success_rate']:.1%} [{lo:.1%}, {hi:.1%}] of valid"
    else:
        success = "-"
    step = (s.get("planner_step_us") or {}).get("p50")
    goal = (s.get("time_to_goal_s") or {}).get("p50")
    return (
        f"| {part} | {label} | {s['valid']} | {s.get('feasible', '-')} | {success} | "
        f"{s['collision']} | {num(s['min_clearance_m']['p5'], '.4f')} | {num(step, '.1f')} | "
        f"{num(goal, '.2f')} |"
    )


def _report_folder(out: Path, *, plots: bool) -> tuple[dict, Table]:
    """Report one sweep's results folder: (its summary, its rows as a table)."""
    csv_path = out / CSV_NAME
    table = Table()
    ix, meta = read_folder(out, outcomes=ALL_OUTCOMES, collector=table.collector)
    table.keep(ix.kept)
    problems = ix.problems(csv_path)
    for line in problems:
        log.warning(line)
    if not len(table):
        raise ApfMjError(f"{csv_path}: no episodes to report (run apf-mj sweep first)")
    summary = summarize(table)
    paired = paired_comparison(table)
    speeds = by_speed(table)
    doc = {"meta": meta, "variants": summary, "paired": paired, "data_problems": problems}
    if speeds:
        doc["by_speed"] = speeds
    _write_outputs(
        out,
        {
            "summary.json": _json(doc),
            "report.md": _markdown(summary, meta, problems, paired, speeds),
        },
    )
    if plots:
        try:
            _plots(summary, table, out, str(meta.get("name") or ""))
        except OSError as exc:
            raise ApfMjError(f"cannot write the report in {out}: {exc.strerror or exc}") from None
    return summary, table


def write_report(out_dir, *, plots: bool = True) -> dict:
    """Read ``OUT/episodes.csv`` (checked against ``OUT/sweep.json``: a row of another sweep
    is a bad line, named in the report); write ``report.md``, ``summary.json`` and plots;
    return the summary. Memory stays bounded whatever the number of rows (a column store,
    :class:`~apf_mj.sweep.table.Table`). A sweep set's folder (:mod:`apf_mj.sweep.sets`)
    reports each part in its own folder and writes one table of them all in
    ``OUT/report.md``; its summary's labels are ``PART: VARIANT``. No file is written through
    a symbolic link (:mod:`apf_mj.outputs`)."""
    from ..sweep.sets import set_parts

    out = resolve_folder(out_dir, "results folder")
    parts = set_parts(out) if out.is_dir() else None
    if parts is not None:
        return _write_set_report(out, parts, plots=plots)
    return _report_folder(out, plots=plots)[0]
