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
from collections import Counter
from functools import partial
from itertools import combinations
from pathlib import Path

import numpy as np

from .episode import OUTCOMES
from .errors import ApfMjError
from .sweep.results import scan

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


def _num(rows, key):
    out = []
    for r in rows:
        v = r.get(key, "")
        if v not in ("", None):
            out.append(float(v))
    return np.asarray(out)


def _mean(a: np.ndarray) -> float | None:
    """The mean, or None for no values (a variant whose episodes all ended as errors)."""
    return float(a.mean()) if len(a) else None


def _pct(a: np.ndarray, qs=(5, 50, 95)) -> dict:
    if len(a) == 0:
        return {f"p{q}": None for q in qs}
    return {f"p{q}": float(np.percentile(a, q)) for q in qs}


def _touched(row: dict) -> bool:
    """Any MuJoCo contact of the robot: with an obstacle, the floor or itself."""
    return any(float(row.get(k) or 0) > 0 for k in ("contacts", "floor_contacts", "self_contacts"))


def _feasibility(rs: list[dict]) -> dict:
    """The feasibility part of a variant's summary (rows labelled by the oracle)."""
    labels = Counter(r.get("feasible") or "" for r in rs)
    feasible = [r for r in rs if r.get("feasible") == "feasible"]
    ok = [r for r in feasible if r["outcome"] == "reached"]
    lo, hi = wilson_interval(len(ok), len(feasible))
    return {
        "labelled": len(rs) - labels.get("", 0),
        "feasible": len(feasible),
        "infeasible": labels.get("infeasible", 0),
        "unknown": labels.get("unknown", 0),
        "unlabelled": labels.get("", 0),
        "success_feasible": len(ok),
        "success_feasible_rate": len(ok) / len(feasible) if feasible else None,
        "success_feasible_ci95": [lo, hi],
        "failed_feasible_outcomes": dict(
            Counter(r["outcome"] for r in feasible if r["outcome"] != "reached")
        ),
    }


def summarize(rows: list[dict]) -> dict:
    """The statistics of episodes.csv rows, per variant."""
    variants: dict[str, list[dict]] = {}
    for r in rows:
        variants.setdefault(r.get("variant_label") or r["variant"], []).append(r)
    out = {}
    for label, rs in sorted(variants.items(), key=lambda kv: int(kv[1][0]["variant"])):
        outcomes = Counter(r["outcome"] for r in rs)
        valid = [r for r in rs if r["outcome"] not in INVALID]
        ok = [r for r in valid if r["outcome"] == "reached"]
        contact = [r for r in valid if _touched(r)]
        bugs = [r for r in ok if _touched(r)]
        lo, hi = wilson_interval(len(ok), len(valid))
        escapes = _num(valid, "escapes")
        escaped_ok = sum(1 for r in ok if float(r.get("escapes") or 0) > 0)
        out[label] = {
            "variant": int(rs[0]["variant"]),
            "episodes": len(rs),
            "valid": len(valid),
            "success": len(ok),
            "success_rate": len(ok) / len(valid) if valid else None,
            "success_ci95": [lo, hi],
            "collision": len(contact),
            "collision_rate": len(contact) / len(valid) if valid else None,
            "collision_ci95": list(wilson_interval(len(contact), len(valid))),
            "success_with_contact": len(bugs),
            "success_with_contact_episodes": [
                (int(r["episode"]), int(r["start_index"])) for r in bugs
            ][:20],
            "outcomes": {k: outcomes.get(k, 0) for k in ALL_OUTCOMES},
            "min_clearance_m": _pct(_num(valid, "min_clearance")),
            "steps_to_goal": _pct(_num(ok, "steps")),
            "path_length_m": _pct(_num(ok, "path_length")),
            "time_to_goal_s": _pct(_num(ok, "sim_time")),
            "global_queries_mean": _mean(_num(valid, "global_queries")),
            **_feasibility(rs),
            "planner_step_us": {
                "p50": float(np.median(_num(valid, "planner_step_us_p50")))
                if len(_num(valid, "planner_step_us_p50"))
                else None,
                "p98": float(np.median(_num(valid, "planner_step_us_p98")))
                if len(_num(valid, "planner_step_us_p98"))
                else None,
            },
            "local_minima_mean": _mean(_num(valid, "local_minima")),
            "episodes_with_escapes": int((escapes > 0).sum()),
            "successes_after_escape": escaped_ok,
        }
    return out


#: [m/s] the width of the speed bins of :func:`by_speed`.
SPEED_BIN = 0.1


def _speed(row: dict) -> float | None:
    """The fastest moving obstacle's speed of a row [m/s] (None: no moving obstacle)."""
    speeds = [
        float(v) for k, v in row.items() if k.startswith("obstacle") and k.endswith("_speed") and v
    ]
    return max(speeds) if speeds else None


def by_speed(rows: list[dict]) -> list[dict]:
    """Per variant and obstacle-speed bin (``SPEED_BIN`` wide, [lo, hi)), over the valid rows:
    their number, collisions (any contact) and successes, each rate with its 95 % Wilson
    interval, and the median tracking error p95 [m] where the rows tracked a moving goal.
    Empty for a sweep without moving obstacles."""
    table: dict[tuple[str, int], list[dict]] = {}
    order: dict[str, int] = {}
    for r in rows:
        v = _speed(r)
        if v is None or r["outcome"] in INVALID:
            continue
        label = r.get("variant_label") or str(r["variant"])
        order.setdefault(label, int(r["variant"]))
        table.setdefault((label, int(math.floor(v / SPEED_BIN + 1e-9))), []).append(r)
    out = []
    for (label, b), rs in sorted(table.items(), key=lambda kv: (order[kv[0][0]], kv[0][1])):
        hit = sum(1 for r in rs if _touched(r))
        ok = sum(1 for r in rs if r["outcome"] == "reached")
        track = _num(rs, "tracking_error_p95")
        out.append(
            {
                "variant": label,
                "speed_low": round(b * SPEED_BIN, 6),
                "speed_high": round((b + 1) * SPEED_BIN, 6),
                "valid": len(rs),
                "collision": hit,
                "collision_rate": hit / len(rs),
                "collision_ci95": list(wilson_interval(hit, len(rs))),
                "success": ok,
                "success_rate": ok / len(rs),
                "success_ci95": list(wilson_interval(ok, len(rs))),
                "tracking_error_p95_median": float(np.median(track)) if len(track) else None,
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


def _label_of(r: dict) -> str:
    return r.get("variant_label") or r["variant"]


def paired_comparison(rows: list[dict]) -> list[dict]:
    """Every pair (A, B) of variants (in variant order, A first) on the same rows.

    The rows of a pair are the (episode, start_index) that both variants have as *valid* rows
    (the episodes :func:`summarize` rates: start free, goal reachable; an ``error`` row is a
    valid failure there too). Returns, per pair: ``a``, ``b``, ``pairs`` (rows), ``both``,
    ``only_a``, ``only_b``, ``neither`` (reached by both, by A only, B only, neither),
    ``p_value`` (:func:`mcnemar_exact` of ``only_a`` and ``only_b``), ``p_holm`` (Holm-adjusted
    over all the pairs) and per problem (``episode``; its starts together): ``problems``,
    ``a_wins`` (A reaches from more of the problem's paired starts than B), ``b_wins`` and
    ``ties``.
    """
    valid: dict[str, dict[tuple[int, int], bool]] = {}
    number: dict[str, int] = {}
    for r in rows:
        label = _label_of(r)
        number.setdefault(label, int(r["variant"]))
        if r["outcome"] in INVALID:
            continue
        key = (int(r["episode"]), int(r.get("start_index") or 0))
        valid.setdefault(label, {})[key] = r["outcome"] == "reached"
    labels = sorted(number, key=lambda v: number[v])
    out: list[dict] = []
    for a, b in combinations(labels, 2):
        ra, rb = valid.get(a, {}), valid.get(b, {})
        keys = sorted(set(ra) & set(rb))
        cells = Counter((ra[k], rb[k]) for k in keys)
        per_problem: dict[int, list[int]] = {}
        for k in keys:
            score = per_problem.setdefault(k[0], [0, 0])
            score[0] += ra[k]
            score[1] += rb[k]
        only_a, only_b = cells[(True, False)], cells[(False, True)]
        out.append(
            {
                "a": a,
                "b": b,
                "pairs": len(keys),
                "both": cells[(True, True)],
                "only_a": only_a,
                "only_b": only_b,
                "neither": cells[(False, False)],
                "p_value": mcnemar_exact(only_a, only_b),
                "problems": len(per_problem),
                "a_wins": sum(1 for sa, sb in per_problem.values() if sa > sb),
                "b_wins": sum(1 for sa, sb in per_problem.values() if sb > sa),
                "ties": sum(1 for sa, sb in per_problem.values() if sa == sb),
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
        "feasibility oracle labelled `feasible` (a collision-free path with the base scenario's "
        "`ompl_margin` exists; the same label for every variant). Time to goal is the simulated "
        "time of reached episodes (with the settling time in physics). Intervals are 95 % "
        "Wilson score intervals.",
    ]
    lines += _speed_markdown(list(speeds))
    lines += _paired_markdown(list(paired))
    lines.append("")
    return "\n".join(lines)


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


#: Below this many episodes per variant the clearance figure shows every episode as a dot.
SMALL_N = 30


def _plots(summary: dict, rows: list[dict], out: Path, name: str = "") -> list[Path]:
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

    values = {
        v: _num(
            [r for r in rows if _label_of(r) == v and r["outcome"] not in INVALID], "min_clearance"
        )
        for v in labels
    }
    values = {v: a[np.isfinite(a)] for v, a in values.items()}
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
    combined: dict = {}
    lines = [f"# Sweep set report: {out.name}", "", _SET_HEADER, _SET_RULE]
    all_rows: list[dict] = []
    for part in parts:
        folder = out / part["name"]
        if not (folder / "episodes.csv").exists():
            lines.append(f"| {part['name']} | (not run) |" + " |" * 7)
            continue
        summary = write_report(folder, plots=plots)
        for label, s in summary.items():
            combined[f"{part['name']}: {label}"] = s
            lines.append(_set_row(part["name"], label, s))
        all_rows += scan(folder / "episodes.csv", outcomes=ALL_OUTCOMES).rows
    speeds = by_speed(all_rows)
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
    try:
        doc = {"parts": combined, **({"by_speed": speeds} if speeds else {})}
        (out / "summary.json").write_text(json.dumps(doc, indent=2, default=str))
        (out / "report.md").write_text("\n".join(lines))
    except OSError as exc:
        raise ApfMjError(f"cannot write the report in {out}: {exc.strerror or exc}") from None
    return combined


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


def write_report(out_dir, *, plots: bool = True) -> dict:
    """Read ``OUT/episodes.csv``; write ``report.md``, ``summary.json`` and plots; return the
    summary. A sweep set's folder (:mod:`apf_mj.sweep.sets`) reports each part in its own
    folder and writes one table of them all in ``OUT/report.md``; its summary's labels are
    ``PART: VARIANT``."""
    from .sweep.sets import set_parts

    out = Path(out_dir)
    parts = set_parts(out) if out.is_dir() else None
    if parts is not None:
        return _write_set_report(out, parts, plots=plots)
    csv_path = out / "episodes.csv"
    if not out.is_dir():
        raise ApfMjError(f"{out}: expected a sweep's results folder")
    meta = {}
    if (out / "sweep.json").exists():
        try:
            meta = json.loads((out / "sweep.json").read_text())
        except (ValueError, UnicodeDecodeError) as exc:
            raise ApfMjError(f"{out / 'sweep.json'}: not readable JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise ApfMjError(f"{out / 'sweep.json'}: expected a JSON object")
    labels = meta.get("variants") if isinstance(meta.get("variants"), list) else None
    found = scan(csv_path, labels=labels, outcomes=ALL_OUTCOMES)
    if found.header is not None and not {"episode", "variant", "outcome"} <= set(found.header):
        raise ApfMjError(f"{csv_path}: not a sweep's episodes.csv (no episode/outcome columns)")
    rows = found.rows
    problems = found.problems(csv_path)
    for line in problems:
        log.warning(line)
    if not rows:
        raise ApfMjError(f"{csv_path}: no episodes to report (run apf-mj sweep first)")
    summary = summarize(rows)
    paired = paired_comparison(rows)
    speeds = by_speed(rows)
    doc = {"meta": meta, "variants": summary, "paired": paired, "data_problems": problems}
    if speeds:
        doc["by_speed"] = speeds
    try:
        (out / "summary.json").write_text(json.dumps(doc, indent=2, default=str))
        (out / "report.md").write_text(_markdown(summary, meta, problems, paired, speeds))
        if plots:
            _plots(summary, rows, out, str(meta.get("name") or ""))
    except OSError as exc:
        raise ApfMjError(f"cannot write the report in {out}: {exc.strerror or exc}") from None
    return summary
