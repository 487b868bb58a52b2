"""The figures (matplotlib, the optional ``[plot]`` extra).

Of an episode (:func:`plot_episode`): joint trajectories against time (the paper's Figures 11,
14, 16), and distance to the goal and minimum clearance against time, with local-minimum
detections and escapes marked.

Of a sweep's report (:func:`sweep_plots`): success per variant, the clearance histograms and
the outcomes, from :mod:`.statistics`' summary."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ApfMjError
from ..outputs import save_figure
from ..sweep.table import Table
from .statistics import ALL_OUTCOMES, INVALID, finite

__all__ = ["SMALL_N", "joint_labels", "plot_episode", "sweep_plots"]


def joint_labels(robot) -> tuple[str, ...]:
    """Legend labels of a robot's joints: "q1 shoulder pan", ..., one per joint."""
    return tuple(f"q{j + 1} {name.replace('_', ' ')}" for j, name in enumerate(robot.joint_names))


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise ApfMjError(
            "plots need matplotlib: pip install 'apf-mj[plot]' (make demo installs it)"
        ) from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _mark_events(ax, events) -> None:
    seen = set()
    for t, kind in events:
        color = "tab:red" if kind == "local_minimum" else "tab:green"
        label = None if kind in seen else kind.replace("_", " ")
        seen.add(kind)
        ax.axvline(t, color=color, lw=0.8, ls="--", label=label)


def plot_episode(traj, result, scenario, out_dir, stem: str) -> list[Path]:
    """Write ``{stem}_joints.png`` and ``{stem}_distances.png`` into ``out_dir``; return them."""
    plt = _pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    a = traj.arrays()
    t = a["time"]
    goal = np.asarray(scenario.goal.position)
    paths = []

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    labels = joint_labels(scenario.robot_description)
    for j, label in enumerate(labels):
        ax.plot(t, a["q"][:, j], label=label)
    _mark_events(ax, traj.events)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle [rad]")
    ax.set_title(
        f"{scenario.name}, start {result.start_index}: joint trajectories ({result.outcome})"
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    paths.append(save_figure(fig, out_dir / f"{stem}_joints.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    # the goal is the TCP's (the tool's tip, the flange without a tool): its distance is the
    # TCP's, the flange's beside it where a tool makes them differ
    point = "TCP" if scenario.tool is not None else "flange (TCP)"
    ax.plot(t, np.linalg.norm(a["tcp"] - goal, axis=1), label=f"{point} distance to goal")
    if scenario.tool is not None:
        ax.plot(
            t, np.linalg.norm(a["flange"] - goal, axis=1), ls="--", label="flange distance to goal"
        )
    ax.plot(t, a["clearance"], label="min link-obstacle clearance (sampled)")
    ax.axhline(
        scenario.planner.influence_distance,
        color="grey",
        lw=0.8,
        ls=":",
        label="influence distance",
    )
    ax.axhline(0.0, color="black", lw=0.8)
    contacts = np.flatnonzero(a["contacts"] > 0)
    if len(contacts):
        ax.plot(t[contacts], np.zeros(len(contacts)), "rx", label="contact")
    _mark_events(ax, traj.events)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("[m]")
    ax.set_title(f"{scenario.name}, start {result.start_index}: distance to goal and clearance")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(save_figure(fig, out_dir / f"{stem}_distances.png"))
    plt.close(fig)
    return paths


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    save_figure(fig, path)  # never through a link planted in the folder
    plt.close(fig)
    return path


#: Below this many episodes per variant the clearance figure shows every episode as a dot.
SMALL_N = 30


def sweep_plots(summary: dict, rows: Table, out: Path, name: str = "") -> list[Path]:
    """``success_by_variant.png``, ``clearance_histogram.png`` and ``outcomes.png`` in ``out``:
    titled (``name``: the sweep's), the counts written on the bars, the clearance histograms on
    the same bins for every variant (a dot per episode when every variant has fewer than
    :data:`SMALL_N`). Nothing ([]) without matplotlib."""
    try:
        import matplotlib
    except ImportError:
        return []
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(summary)
    where = f"{name}: " if name else ""
    return [
        _success_figure(plt, summary, labels, where, out),
        _clearance_figure(plt, rows, labels, where, out),
        _outcomes_figure(plt, summary, labels, where, out),
    ]


def _success_figure(plt, summary: dict, labels: list[str], where: str, out: Path) -> Path:
    x = np.arange(len(labels))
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
        _label_above(ax, i, min(top, 100.0), f"{summary[v]['success']}/{summary[v]['valid']}")
    ax.set_xticks(x, labels, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("success rate [%] (95 % Wilson CI)")
    ax.set_ylim(0, 112)
    ax.set_yticks(range(0, 101, 20))
    ax.set_title(f"{where}success over valid episodes (reached / valid)", fontsize=10)
    return _save(plt, fig, out / "success_by_variant.png")


def _clearance_figure(plt, rows: Table, labels: list[str], where: str, out: Path) -> Path:
    c = rows.columns()
    valid = ~rows.outcome_is(*INVALID)
    values = {
        v: finite(c["min_clearance"][valid & (c["group"] == rows.labels.index(v))]) for v in labels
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
    return _save(plt, fig, out / "clearance_histogram.png")


def _outcomes_figure(plt, summary: dict, labels: list[str], where: str, out: Path) -> Path:
    x = np.arange(len(labels))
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
        _label_above(ax, i, n, f"{int(n)}")
    ax.set_xticks(x, labels, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("episodes (rows)")
    ax.set_ylim(0, max(totals.max(initial=0) * 1.12, 1))
    ax.set_title(f"{where}outcome of every row per variant", fontsize=10)
    if ax.get_legend_handles_labels()[0]:  # no labelled artist when every row is an error
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(plt, fig, out / "outcomes.png")


def _label_above(ax, x, y, text: str) -> None:
    """A small label just above the point (x, y) of a bar chart (a count, k/n)."""
    ax.annotate(
        text,
        (x, y),
        xytext=(0, 3),
        textcoords="offset points",
        ha="center",
        va="bottom",
        fontsize=8,
    )
