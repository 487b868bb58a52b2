"""The text of a sweep's report: ``report.md`` of one results folder (:func:`report_markdown`:
the variants side by side, the notes, the table against the obstacle's speed, the paired
comparison, the figures and the failure videos, linked relative to the folder) and of a sweep
set's folder (:func:`set_markdown`: one row per part and variant, links to the parts' reports).
The numbers come from :mod:`.statistics`; this module only writes them (``report.html`` is
this text as a page, :mod:`.html`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import cast
from urllib.parse import quote

from ..sweep.results import ALL_OUTCOMES
from .plots import FIGURES, short_label
from .statistics import CONTACT_KINDS
from .videos import Video

__all__ = ["Media", "report_markdown", "set_markdown"]

#: Each figure's heading and caption in the report.
_FIGURE_TEXT = {
    "success_by_variant.png": (
        "Success by variant",
        "Success over valid episodes per variant, with its 95 % Wilson interval; reached / "
        "valid above each bar.",
    ),
    "outcomes.png": (
        "Outcomes",
        "The outcome of every row per variant, stacked, with the counts (one colour per "
        "outcome in every figure: reached green, collision red).",
    ),
    "clearance_histogram.png": (
        "Minimum clearance",
        "The smallest link-obstacle clearance of each valid episode: one panel per variant on "
        "the same bins, or a dot per episode below 30 episodes per variant.",
    ),
    "success_by_parameter.png": (
        "Success against the swept parameters",
        "Success over valid episodes against each parameter the sweep file draws (its ranges, "
        "as the rows' columns: joint angles, goal position, goal orientation as z-y-x Euler "
        "angles of its quaternion, obstacle parameters), in bins of equal width; a line per "
        "variant.",
    ),
}


@dataclass(frozen=True)
class Media:
    """What the report shows besides its tables: the figures written beside it (file names,
    in the order of :data:`~.plots.FIGURES`), why there are none (``no_figures``), the failure
    videos (:func:`~.videos.failure_videos`) and how many more are left out."""

    figures: Sequence[str] = ()
    no_figures: str = ""
    videos: Sequence[Video] = ()
    more_videos: int = 0


def _figures_markdown(media: Media) -> list[str]:
    lines = ["", "## Figures", ""]
    if not media.figures:
        return lines + [f"No figures: {media.no_figures or 'none were written'}."]
    for name in sorted(media.figures, key=lambda n: FIGURES.index(n) if n in FIGURES else 99):
        title, caption = _FIGURE_TEXT.get(name, (name, ""))
        lines += [f"### {title}", "", f"![{title}]({quote(name)})", ""]
        if caption:
            lines += [f"*{caption}*", ""]
    return lines[:-1]


def _videos_markdown(media: Media) -> list[str]:
    lines = ["", "## Failure videos", ""]
    if not media.videos:
        return lines + [
            "No failure videos in `videos/` (`apf-mj sweep SWEEP --out DIR --video-failures K` "
            "renders the first K failures, then `apf-mj report DIR` shows them here)."
        ]
    lines += [
        "The failed episodes replayed by `apf-mj sweep --video-failures K` (`report.html` "
        "plays them):",
        "",
    ]
    for v in media.videos:
        what = v.outcome.replace("_", " ") if v.outcome else "no such row in episodes.csv"
        lines.append(
            f"- [episode {v.episode}, {short_label(v.label)}, start {v.start}: {what}]({v.href})"
        )
    if media.more_videos:
        lines += ["", f"{media.more_videos} more in `videos/`."]
    return lines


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


def _kinds_cell(s: dict) -> str:
    """The valid episodes with a contact of each kind (an episode may count in several)."""
    kinds = s.get("collision_with") or {}
    return " / ".join(str(kinds.get(k, "-")) for k in CONTACT_KINDS)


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


def report_markdown(
    summary: dict,
    meta: dict,
    problems: list[str] | tuple = (),
    paired: list[dict] | tuple = (),
    speeds: list[dict] | tuple = (),
    media: Media | None = None,
) -> str:
    """``report.md`` of one results folder: ``summary`` (:func:`~.statistics.summarize`), the
    folder's ``sweep.json`` (``meta``), its data problems, the pairs
    (:func:`~.statistics.paired_comparison`), the speed bins (:func:`~.statistics.by_speed`)
    and, given ``media``, the figures and failure videos (relative links)."""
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
        ("collisions with an obstacle / the floor / itself", _kinds_cell),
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
    if media is not None:
        lines += _figures_markdown(media) + _videos_markdown(media)
    lines.append("")
    return "\n".join(lines)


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


def set_markdown(
    name: str,
    rows: list[tuple[str, str, dict | None]],
    speeds: list[dict],
    reports: Sequence[tuple[str, str]] = (),
) -> str:
    """``report.md`` of a sweep set's folder ``name``: ``rows`` (part, variant, its summary; None
    for a part not run yet) in one table, then the speed bins of every part together, then
    links to the parts' own reports (``reports``: (part, its report's path relative to the
    set's folder))."""
    lines = [f"# Sweep set report: {name}", "", _SET_HEADER, _SET_RULE]
    for part, label, s in rows:
        lines.append(
            _set_row(part, label, s) if s is not None else f"| {part} | (not run) |" + " |" * 7
        )
    if speeds:
        lines += _speed_markdown(speeds)
        lines[-len(speeds) - 4] = "## Against the moving obstacle's speed (every part)"
    lines += [
        "",
        "Success over feasible: over the rows the feasibility oracle labels `feasible`, 95 % "
        'Wilson interval ("of valid": a part without labels, e.g. a moving scene, over its '
        "valid episodes). Collisions: episodes with any robot-obstacle, robot-floor or self "
        "contact. Each part's own report is in its folder.",
    ]
    if reports:
        lines += ["", "## The parts' reports", ""]
        for part, folder in reports:
            md, html = quote(f"{folder}/report.md"), quote(f"{folder}/report.html")
            lines.append(f"- {part}: [report.md]({md}), [report.html]({html})")
    lines.append("")
    return "\n".join(lines)
