"""Plots of an episode (matplotlib, the optional ``[plot]`` extra): joint trajectories against
time (the paper's Figures 11, 14, 16), and distance to the goal and minimum clearance against
time, with local-minimum detections and escapes marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ApfMjError
from ..outputs import save_figure

__all__ = ["joint_labels", "plot_episode"]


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
