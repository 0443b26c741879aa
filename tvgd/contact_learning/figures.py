"""Figures of the contact-learning experiment: learning curves and the block poses of a run."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from ..io.figures import save_figure  # noqa: E402

COLOURS = {"contact": "tab:blue", "vision": "tab:green", "contact_paper": "tab:cyan", "vision_paper": "tab:olive",
           "random": "tab:gray", "uncorrected": "tab:brown", "td3": "tab:red", "td3_long": "tab:orange"}

def learning_curves(curves: dict, window: int, out_png, budget: int | None = None, early: int = 100,
                    rates: dict | None = None) -> Path:
    """Windowed lifted rate per attempt: the mean over runs (thick) and each run (thin), attempt
    ``early`` marked (the stationary rate is taken after it; ``rates``: method -> that rate and its
    interval, shown in the legend). Runs longer than ``budget`` (a longer TD3 run) get a second
    panel over their whole length."""
    budget = budget or min(len(c["mean"]) for c in curves.values())
    longer = {m: c for m, c in curves.items() if len(c["mean"]) > budget}
    fig, axes = plt.subplots(1, 2 if longer else 1, figsize=(12 if longer else 7, 4), squeeze=False,
                             gridspec_kw={"width_ratios": [1, 1] if longer else [1]})
    panels = [(axes[0, 0], curves, budget)] + ([(axes[0, 1], longer, None)] if longer else [])
    for ax, shown, limit in panels:
        for method, c in shown.items():
            colour = COLOURS.get(method)
            mean = c["mean"][:limit]
            x = np.arange(1, len(mean) + 1)
            for run in c["runs"]:
                ax.plot(x, run[:limit], color=colour, alpha=0.2, linewidth=0.7)
            r = (rates or {}).get(method)
            stationary = f"; after {early}: {r[0]:.2f} [{r[1]:.2f}, {r[2]:.2f}]" if r and r[0] is not None else ""
            ax.plot(x, mean, color=colour, linewidth=2, label=f"{method} ({len(c['runs'])} runs{stationary})")
        ax.axhline(0.8, color="k", linestyle=":", linewidth=1)
        ax.axvline(early, color="grey", linestyle="--", linewidth=0.8)    # the start ends, the stationary rate begins
        ax.set_xlabel("attempt")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0, 0].set_ylabel(f"lifted rate (last {window} attempts)")
    axes[0, 0].set_title(f"the first {budget} attempts", fontsize=9)
    if longer:
        axes[0, 1].set_title("the longer budget", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out_png)


def block_poses(poses, block_size, workspace: float, out_png, title: str = "") -> Path:
    """Every pose the block was dropped at in a run, seen from above: its long axis as a line
    (coloured from the first pose to the last) and the outline of the first pose."""
    fig, ax = plt.subplots(figsize=(5, 5))
    hx, hy = block_size[0], block_size[1]
    colours = plt.cm.viridis(np.linspace(0, 1, max(len(poses), 1)))
    for k, ((x, y, yaw), colour) in enumerate(zip(poses, colours)):
        d = hx * np.array([np.cos(yaw), np.sin(yaw)])
        ax.plot([x - d[0], x + d[0]], [y - d[1], y + d[1]], color=colour, linewidth=1.2, alpha=0.8)
        ax.plot(x, y, ".", color=colour, markersize=3)
        if k == 0:
            rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
            corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ rot.T + [x, y]
            ax.add_patch(Polygon(corners, closed=True, fill=False, edgecolor=colour, linestyle="--"))
    r = workspace + hx + 0.01
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m); the uncorrected grasp opens along x")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{len(poses)} block poses", fontsize=9)
    ax.text(0.01, 0.01, "long axis per pose, dark = first, light = last; dashed: the first block",
            transform=ax.transAxes, fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out_png)
