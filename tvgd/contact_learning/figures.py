"""Figures of the contact-learning experiment: learning curves and the block poses of a run."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from ..io.figures import save_figure  # noqa: E402

COLOURS = {"contact": "tab:blue", "vision": "tab:green", "random": "tab:gray", "td3": "tab:red",
           "td3_long": "tab:orange"}


def learning_curves(curves: dict, window: int, out_png) -> Path:
    """Windowed success per attempt: the mean over runs (thick) and each run (thin)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for method, c in curves.items():
        colour = COLOURS.get(method)
        x = np.arange(1, len(c["mean"]) + 1)
        for run in c["runs"]:
            ax.plot(x, run, color=colour, alpha=0.2, linewidth=0.7)
        ax.plot(x, c["mean"], color=colour, linewidth=2, label=f"{method} ({len(c['runs'])} runs)")
    ax.axhline(0.8, color="k", linestyle=":", linewidth=1)
    longest = max(len(c["mean"]) for c in curves.values())
    if longest > 300:
        ax.set_xscale("log")
    ax.set_xlabel("attempt")
    ax.set_ylabel(f"success rate (last {window} attempts)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, out_png)


def block_poses(poses, block_size, workspace: float, out_png, title: str = "") -> Path:
    """Every pose the block was dropped at in a run, as its outline seen from above."""
    fig, ax = plt.subplots(figsize=(5, 5))
    hx, hy = block_size[0], block_size[1]
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    colours = plt.cm.viridis(np.linspace(0, 1, max(len(poses), 1)))
    for (x, y, yaw), colour in zip(poses, colours):
        rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        ax.add_patch(Polygon(corners @ rot.T + [x, y], closed=True, fill=False, edgecolor=colour, alpha=0.6))
    r = workspace + hx + 0.01
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m); the uncorrected grasp opens along x")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{len(poses)} block poses (dark: first, light: last)", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out_png)
