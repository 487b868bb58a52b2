"""The figures (matplotlib, the optional ``[plot]`` extra).

Of an episode (:func:`plot_episode`): joint trajectories against time (the paper's Figures 11,
14, 16), and distance to the goal and minimum clearance against time, with local-minimum
detections and escapes marked.

Of a sweep's report (:func:`sweep_plots`): success per variant, the outcomes, the clearance
histograms and success against each swept parameter, from :mod:`.statistics`' summary and the
rows.

Every figure draws an outcome in its colour of :data:`OUTCOME_COLORS` (reached green, collision
red), variants and joints in :data:`SERIES_COLORS` (neither red nor green), counts on integer
ticks, and names a variant by :func:`short_label` (``apf, escape=false`` for
``algorithm=apf,escape=false``)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from ..errors import ApfMjError
from ..outputs import save_figure
from ..sweep.table import Table
from .statistics import ALL_OUTCOMES, INVALID, finite

__all__ = [
    "EVENT_COLORS",
    "FIGURES",
    "OUTCOME_COLORS",
    "SERIES_COLORS",
    "SMALL_N",
    "have_matplotlib",
    "joint_labels",
    "plot_episode",
    "short_label",
    "sweep_plots",
]

#: One colour per outcome, the same in every figure: reached green, collision red.
OUTCOME_COLORS = {
    "reached": "#2ca02c",
    "local_minimum": "#ff7f0e",
    "step_budget": "#1f77b4",
    "collision": "#d62728",
    "diverged": "#9467bd",
    "start_in_collision": "#8c564b",
    "goal_in_collision": "#e377c2",
    "unreachable": "#7f7f7f",
    "error": "#222222",
}
#: The colours of lines that are no outcome (variants, joints): none of them red, green or the
#: local minimum's orange.
SERIES_COLORS = (
    "#1f77b4",
    "#9467bd",
    "#8c564b",
    "#17becf",
    "#bcbd22",
    "#e377c2",
    "#7f7f7f",
    "#393b79",
    "#8c6d31",
)
#: An episode's marked events: a local minimum in the outcome's colour, an escape in black
#: (no series colour).
EVENT_COLORS = {"local_minimum": OUTCOME_COLORS["local_minimum"], "escape": "#000000"}
#: The sweep report's figures, by file name, in the report's order.
FIGURES = (
    "success_by_variant.png",
    "outcomes.png",
    "clearance_histogram.png",
    "success_by_parameter.png",
)


def short_label(label: str) -> str:
    """A variant's label for a figure: ``algorithm=X`` as ``X``, the other ``key=value`` parts
    kept (``algorithm=apf,escape=false`` -> ``apf, escape=false``)."""
    parts = [p.removeprefix("algorithm=") for p in str(label).split(",")]
    return ", ".join(parts)


def have_matplotlib() -> bool:
    """Whether matplotlib (the ``[plot]`` extra) can be imported."""
    try:
        return importlib.util.find_spec("matplotlib") is not None
    except (ImportError, ValueError):  # a None or broken entry in sys.modules
        return False


def _integer_ticks(axis, nbins: int | None = None) -> None:
    """Whole numbers only on a count axis (at most ``nbins`` intervals; None: matplotlib's
    choice)."""
    from matplotlib.ticker import MaxNLocator

    axis.set_major_locator(MaxNLocator(nbins=nbins or "auto", integer=True))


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
        color = EVENT_COLORS.get(kind, EVENT_COLORS["escape"])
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

    fig, ax = plt.subplots(figsize=(9.5, 4.5), dpi=110)
    labels = joint_labels(scenario.robot_description)
    for j, label in enumerate(labels):
        n = len(SERIES_COLORS)  # past nine joints the colours repeat, dashed
        ax.plot(t, a["q"][:, j], label=label, color=SERIES_COLORS[j % n], ls="-:"[j // n % 2])
    _mark_events(ax, traj.events)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle [rad]")
    ax.set_title(
        f"{scenario.name}, start {result.start_index}: joint trajectories ({result.outcome})"
    )
    ax.grid(alpha=0.3)
    # beside the axes, not over the curves
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    paths.append(save_figure(fig, out_dir / f"{stem}_joints.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9.5, 4.5), dpi=110)
    # the goal is the TCP's (the tool's tip, the flange without a tool): its distance is the
    # TCP's, the flange's beside it where a tool makes them differ
    point = "TCP" if scenario.tool is not None else "flange (TCP)"
    blue, purple = SERIES_COLORS[0], SERIES_COLORS[1]
    ax.plot(
        t, np.linalg.norm(a["tcp"] - goal, axis=1), color=blue, label=f"{point} distance to goal"
    )
    if scenario.tool is not None:
        ax.plot(
            t,
            np.linalg.norm(a["flange"] - goal, axis=1),
            color=blue,
            ls="--",
            alpha=0.7,
            label="flange distance to goal",
        )
    ax.plot(t, a["clearance"], color=purple, label="min link-obstacle clearance (sampled)")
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
        ax.plot(
            t[contacts],
            np.zeros(len(contacts)),
            "x",
            color=OUTCOME_COLORS["collision"],
            label="contact",
        )
    _mark_events(ax, traj.events)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("[m]")
    ax.set_title(f"{scenario.name}, start {result.start_index}: distance to goal and clearance")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    paths.append(save_figure(fig, out_dir / f"{stem}_distances.png"))
    plt.close(fig)
    return paths


def _save(plt, fig, path: Path, *, tight: bool = True) -> Path:
    if tight:
        fig.tight_layout()
    save_figure(fig, path)  # never through a link planted in the folder
    plt.close(fig)
    return path


#: Below this many episodes per variant the clearance figure shows every episode as a dot.
SMALL_N = 30
#: The most bins of a parameter in the figure of success against the swept parameters.
MAX_BINS = 10


def _variant_color(i: int) -> str:
    return SERIES_COLORS[i % len(SERIES_COLORS)]


def _mark_contact(ax, values) -> None:
    """A red line at zero clearance where some episode went below it (a contact)."""
    if any(len(a) and a.min() < 0 for a in values):
        ax.axvline(0.0, color=OUTCOME_COLORS["collision"], lw=0.9, ls="--", zorder=0)


def sweep_plots(
    summary: dict,
    rows: Table,
    out: Path,
    name: str = "",
    parameters: list[tuple[str, np.ndarray]] | tuple = (),
    take: np.ndarray | None = None,
) -> list[Path]:
    """The figures of :data:`FIGURES` in ``out``: ``success_by_variant.png``, ``outcomes.png``,
    ``clearance_histogram.png`` and, given swept ``parameters`` ((label, a value per row of
    ``rows``, or of the rows ``take`` selects: :class:`~.parameters.SweptValues`),
    ``success_by_parameter.png``. Titled
    (``name``: the sweep's), the counts written on the bars, the clearance histograms on the
    same bins for every variant (a dot per episode when every variant has fewer than
    :data:`SMALL_N`). Nothing ([]) without matplotlib."""
    if not have_matplotlib():
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(summary)
    where = f"{name}: " if name else ""
    paths = [
        _success_figure(plt, summary, labels, where, out),
        _outcomes_figure(plt, summary, labels, where, out),
        _clearance_figure(plt, rows, labels, where, out),
    ]
    if parameters:
        paths.append(_parameter_figure(plt, rows, labels, list(parameters), where, out, take))
    return paths


def _variant_ticks(ax, labels: list[str]) -> None:
    short = [short_label(v) for v in labels]
    long = any(len(v) > 12 for v in short) or len(short) > 4
    ax.set_xticks(
        np.arange(len(labels)),
        short,
        rotation=20 if long else 0,
        ha="right" if long else "center",
        fontsize=8,
    )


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
    ax.bar(x, rates, yerr=err, capsize=4, color=OUTCOME_COLORS["reached"], width=0.6)
    for i, v in enumerate(labels):  # k/n above the interval: what the rate is made of
        top = 100 * summary[v]["success_ci95"][1] if summary[v]["valid"] else 0.0
        _label_above(ax, i, min(top, 100.0), f"{summary[v]['success']}/{summary[v]['valid']}")
    _variant_ticks(ax, labels)
    ax.set_ylabel("success rate [%] (95 % Wilson CI)")
    ax.set_ylim(0, 112)
    ax.set_yticks(range(0, 101, 20))
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    ax.set_title(f"{where}success over valid episodes (reached / valid)", fontsize=10)
    return _save(plt, fig, out / "success_by_variant.png")


def _dot_figure(plt, values: dict, labels: list[str], where: str, xlabel: str):
    """Every episode's clearance a dot, a row per variant (few episodes)."""
    fig, ax = plt.subplots(figsize=(7, max(3.5, 0.5 * len(labels) + 2)), dpi=110)
    jitter = np.random.default_rng(0)
    for i, v in enumerate(labels):
        a = values[v]
        y = i + jitter.uniform(-0.15, 0.15, len(a))
        ax.scatter(a, y, s=22, alpha=0.8, color=_variant_color(i))
    _mark_contact(ax, values.values())
    ticks = [f"{short_label(v)} (n = {len(values[v])})" for v in labels]
    ax.set_yticks(range(len(labels)), ticks, fontsize=8)
    ax.set_ylim(len(labels) - 0.5, -0.5)
    ax.grid(axis="x", alpha=0.3)
    ax.set_xlabel(xlabel)
    ax.set_title(f"{where}minimum clearance per valid episode (a dot each)", fontsize=10)
    return fig


def _histogram_figure(plt, values: dict, labels: list[str], where: str, xlabel: str):
    """One panel per variant, the same bins and axes."""
    edges = np.histogram_bin_edges(np.concatenate([a for a in values.values() if len(a)]), 40)
    fig, axes = plt.subplots(
        len(labels),
        1,
        sharex=True,
        sharey=True,
        squeeze=False,
        figsize=(7, 1.0 + 1.15 * len(labels)),
        dpi=110,
    )
    for i, (v, ax) in enumerate(zip(labels, axes[:, 0])):
        ax.hist(values[v], bins=edges, color=_variant_color(i), alpha=0.85)
        ax.text(
            0.99,
            0.9,
            f"{short_label(v)} (n = {len(values[v])})",
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=8,
        )
        _mark_contact(ax, [values[v]])
        ax.set_ylabel("episodes", fontsize=8)
        ax.tick_params(labelsize=8)
        _integer_ticks(ax.yaxis, nbins=3)  # a short panel: 0, a middle and a top tick
    axes[-1, 0].set_xlabel(xlabel)
    fig.suptitle(
        f"{where}minimum clearance per valid episode (the same {len(edges) - 1} bins for "
        "every variant)",
        fontsize=10,
    )
    return fig


def _clearance_figure(plt, rows: Table, labels: list[str], where: str, out: Path) -> Path:
    c = rows.columns()
    valid = ~rows.outcome_is(*INVALID)
    values = {
        v: finite(c["min_clearance"][valid & (c["group"] == rows.labels.index(v))]) for v in labels
    }
    xlabel = "minimum link-obstacle clearance over the episode [m]"
    if not any(len(a) for a in values.values()):
        fig, ax = plt.subplots(figsize=(7, 3.5), dpi=110)
        ax.text(0.5, 0.5, "no valid episode with a clearance", ha="center", va="center")
        ax.set_axis_off()
        ax.set_title(f"{where}minimum clearance per valid episode", fontsize=10)
    elif max(len(a) for a in values.values()) < SMALL_N:
        fig = _dot_figure(plt, values, labels, where, xlabel)
    else:
        fig = _histogram_figure(plt, values, labels, where, xlabel)
    return _save(plt, fig, out / "clearance_histogram.png")


def _outcomes_figure(plt, summary: dict, labels: list[str], where: str, out: Path) -> Path:
    x = np.arange(len(labels))
    fig, ax = plt.subplots(figsize=(max(6, 1.6 * len(labels) + 2.5), 4.2), dpi=110)
    bottom = np.zeros(len(labels))
    totals = np.array([sum(summary[v]["outcomes"].values()) for v in labels], dtype=float)
    for k in ALL_OUTCOMES:
        vals = np.array([summary[v]["outcomes"][k] for v in labels], dtype=float)
        if vals.sum():
            ax.bar(x, vals, bottom=bottom, label=k, color=OUTCOME_COLORS[k], width=0.6)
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
    _variant_ticks(ax, labels)
    ax.set_ylabel("episodes (rows)")
    ax.set_ylim(0, max(totals.max(initial=0) * 1.12, 1))
    _integer_ticks(ax.yaxis)
    ax.set_title(f"{where}outcome of every row per variant", fontsize=10)
    if ax.get_legend_handles_labels()[0]:  # no labelled artist when every row is an error
        # in the stacking order, top first, beside the axes
        handles, names = ax.get_legend_handles_labels()
        ax.legend(
            handles[::-1],
            [n.replace("_", " ") for n in names[::-1]],
            fontsize=8,
            loc="upper left",
            bbox_to_anchor=(1.02, 1.0),
            borderaxespad=0.0,
        )
    return _save(plt, fig, out / "outcomes.png")


def _bins(v: np.ndarray, per_variant: int) -> tuple[np.ndarray, np.ndarray]:
    """(edges, the x of each bin) of a parameter's values ``v``: bins of equal width (about the
    square root of the rows per variant, 2 to MAX_BINS), or the values themselves where the
    parameter takes at most MAX_BINS of them, each in at least two rows per variant."""
    f = finite(v)
    exact = np.unique(f)
    if len(exact) <= min(MAX_BINS, per_variant // 2):
        mids = (exact[:-1] + exact[1:]) / 2
        edges = np.concatenate([[exact[0] - 1.0], mids, [exact[-1] + 1.0]])
        return edges, exact
    n = int(np.clip(round(np.sqrt(max(per_variant, 1))), 2, MAX_BINS))
    edges = np.linspace(f.min(), f.max(), n + 1)
    return edges, (edges[:-1] + edges[1:]) / 2


def _sampled(rows: Table, take: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(group, valid, reached) of the rows (those ``take`` selects: a large folder's sample)."""
    group = rows.columns()["group"]
    valid, reached = ~rows.outcome_is(*INVALID), rows.outcome_is("reached")
    if take is None:
        return group, valid, reached
    return group[take], valid[take], reached[take]


def _parameter_panel(ax, rows: Table, labels: list[str], v: np.ndarray, per_variant: int, take):
    """Success rate [%] against one parameter, a line per variant, over the valid rows."""
    group, valid, reached = _sampled(rows, take)
    valid = valid & np.isfinite(v)
    edges, x = _bins(v[valid], per_variant)
    for i, label in enumerate(labels):
        m = valid & (group == rows.labels.index(label))
        if per_variant < SMALL_N:  # few rows: each one a tick at 100 % (reached) or 0 %
            y = np.where(reached[m], 100.0, 0.0) + np.where(reached[m], -1.5, 1.5) * (i + 1)
            ax.scatter(v[m], y, marker="|", s=40, lw=1.0, alpha=0.7, color=_variant_color(i))
        n = np.histogram(v[m], bins=edges)[0]
        ok = np.histogram(v[m & reached], bins=edges)[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            rate = np.where(n > 0, 100.0 * ok / np.maximum(n, 1), np.nan)
        ax.plot(
            x,
            rate,
            marker="o",
            ms=4,
            lw=1.4,
            color=_variant_color(i),
            label=short_label(label),
        )
    ax.set_ylim(-5, 105)
    ax.set_yticks(range(0, 101, 25))
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=7)


def _parameter_figure(
    plt,
    rows: Table,
    labels: list[str],
    parameters: list[tuple[str, np.ndarray]],
    where: str,
    out: Path,
    take: np.ndarray | None = None,
) -> Path:
    """A panel per swept parameter: success against its bins, a line per variant."""
    ncols = min(3, len(parameters))
    nrows = -(-len(parameters) // ncols)
    fig, axes = plt.subplots(
        nrows,
        ncols,
        squeeze=False,
        sharey=True,
        figsize=(max(3.4 * ncols + 2.2, 8.0), 2.3 * nrows + 1.2),
        dpi=110,
        layout="constrained",
    )
    group, valid, _ = _sampled(rows, take)
    per_variant = min(
        (int((valid & (group == rows.labels.index(v))).sum()) for v in labels), default=0
    )
    for k, ax in enumerate(axes.flat):
        if k >= len(parameters):
            ax.set_axis_off()
            continue
        name, values = parameters[k]
        _parameter_panel(ax, rows, labels, values, per_variant, take)
        ax.set_xlabel(name, fontsize=8)
        if k % ncols == 0:
            ax.set_ylabel("success [%]", fontsize=8)
    handles, names = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside right upper", fontsize=8, title="variant")
    ticks = "; a tick per episode at 0 or 100 %" if per_variant < SMALL_N else ""
    fig.suptitle(
        f"{where}success against each swept parameter\n"
        f"(valid episodes in bins of equal width: a point per bin{ticks})",
        fontsize=10,
    )
    return _save(plt, fig, out / "success_by_parameter.png", tight=False)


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
