"""Figures of the stability method: the dataset at a glance, accuracy vs training ratio, and the
closed loop's force over its control cycles."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..io.figures import save_figure  # noqa: E402
from .table import TactileTable  # noqa: E402


def dataset_preview(table: TactileTable, out_png) -> Path:
    """Mean pressure maps (both pads side by side) of stable and unstable grasps per object, and
    the label balance. Needs ``table.map_shape`` (a simulated dataset)."""
    pads, rows, cols = table.map_shape
    groups = table.group_names or ["all"]
    fig, axes = plt.subplots(len(groups), 3, figsize=(8, 1.9 * len(groups)), squeeze=False,
                             gridspec_kw={"width_ratios": [1, 1, 0.8]})
    vmax = float(np.percentile(table.features, 99.5)) or 1.0
    for k, g in enumerate(groups):
        mask = np.ones(len(table), bool) if g == "all" else table.groups == g
        for j, (label, title) in enumerate([(1, "stable"), (0, "unstable")]):
            ax = axes[k, j]
            sel = table.features[mask & (table.stable == label)]
            if len(sel):
                maps = sel.mean(axis=0).reshape(pads, rows, cols)
                ax.imshow(np.concatenate(list(maps), axis=1), vmin=0, vmax=vmax, cmap="magma")
            ax.set_title(f"{g}: {title} (n={len(sel)})", fontsize=8)
            ax.axis("off")
        ax = axes[k, 2]
        counts = [int((table.stable[mask] == 1).sum()), int((table.stable[mask] == 0).sum())]
        ax.bar(["stable", "unstable"], counts, color=["tab:green", "tab:red"])
        ax.set_title("grasps", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle(f"mean pressure (kPa, left | right pad, colour up to {vmax:.0f})", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out_png)


def ratio_figure(summary: list[dict], models, scale: bool, out_png) -> Path:
    """Accuracy vs training ratio, mean ± std over the repeats, one panel per dataset (Figure 9)."""
    datasets = list(dict.fromkeys(r["dataset"] for r in summary))
    n = len(datasets)
    ncols = min(n, 4)
    nrows = -(-n // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.4 * ncols, 2.8 * nrows), squeeze=False, sharey=True)
    for ax, d in zip(axes.ravel(), datasets):
        for m in models:
            pts = sorted((r["ratio"], r["mean"], r["std"]) for r in summary
                         if r["dataset"] == d and r["model"] == m and r["scale"] == scale)
            if not pts:
                continue
            x, mean, std = (np.array(v) for v in zip(*pts))
            ax.plot(x, 100 * mean, marker="o", markersize=3, label=m)
            ax.fill_between(x, 100 * (mean - std), 100 * (mean + std), alpha=0.15)
        ax.set_title(d, fontsize=9)
        ax.set_xlabel("training ratio", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("accuracy (%)", fontsize=8)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, out_png)


def closed_loop_figure(trials: list[dict], out_png, per_object: int = 1) -> Path:
    """Force limit over the control cycles for a few trials per object; the grasp's minimal holding
    force dashed; the last point marks where the model said stable (or the limit was reached)."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    shown: dict = {}
    for t in trials:
        if shown.get(t["object"], 0) >= per_object:
            continue
        shown[t["object"]] = shown.get(t["object"], 0) + 1
        f = t["closed_loop"]["forces"]
        line, = ax.plot(np.arange(len(f)), f, marker=".", markersize=3,
                        label=f"{t['object']} ({t['closed_loop']['outcome']})")
        if f:
            ax.plot(len(f) - 1, f[-1], "o", color=line.get_color())
        if t["minimal_force"] is not None:
            ax.axhline(t["minimal_force"], color=line.get_color(), linestyle="--", linewidth=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("control cycle")
    ax.set_ylabel("force limit (N)")
    ax.set_title("closed loop: tighten until stable (dashed: minimal holding force)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out_png)
