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
    for k, g in enumerate(groups):
        mask = np.ones(len(table), bool) if g == "all" else table.groups == g
        means = {label: table.features[mask & (table.stable == label)] for label in (1, 0)}
        means = {label: (v.mean(axis=0).reshape(pads, rows, cols), len(v)) if len(v) else (None, 0)
                 for label, v in means.items()}
        # one colour scale per object, shared by its stable and unstable maps
        vmax = max([float(m.max()) for m, _ in means.values() if m is not None] + [1e-6])
        for j, (label, title) in enumerate([(1, "stable"), (0, "unstable")]):
            ax = axes[k, j]
            maps, n = means[label]
            if maps is not None:
                ax.imshow(np.concatenate(list(maps), axis=1), vmin=0, vmax=vmax, cmap="magma")
            ax.set_title(f"{g}: {title} (n={n}, max {vmax / 1000:.0f} kPa)", fontsize=8)     # features in Pa
            ax.axis("off")
        ax = axes[k, 2]
        counts = [int((table.stable[mask] == 1).sum()), int((table.stable[mask] == 0).sum())]
        ax.bar(["stable", "unstable"], counts, color=["tab:green", "tab:red"])
        ax.set_title("grasps", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle("mean pressure maps when the grip has closed (left | right pad)", fontsize=9)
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
    """Per control cycle of a few trials per object: the grip force the pads measure (the grasp's
    minimal holding force dashed) and the model's p(stable) (the threshold dotted); the loop lifts
    at the last point."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.5, 6), sharex=True)
    shown: dict = {}
    for t in trials:
        if shown.get(t["object"], 0) >= per_object:
            continue
        shown[t["object"]] = shown.get(t["object"], 0) + 1
        loop = t["closed_loop"]
        cycles = np.arange(len(loop["grip_forces"]))
        line, = top.plot(cycles, loop["grip_forces"], marker=".", markersize=3,
                         label=f"{t['object']} ({loop['outcome']})")
        if t["minimal_force"] is not None:
            top.axhline(t["minimal_force"], color=line.get_color(), linestyle="--", linewidth=0.8)
        bottom.plot(cycles, loop["p_stable"], marker=".", markersize=3, color=line.get_color())
    if trials:
        bottom.axhline(trials[0]["threshold"], color="k", linestyle=":", linewidth=1)
    top.set_yscale("log")
    top.set_ylabel("grip force (N)")
    top.set_title("closed loop: tighten until stable (dashed: minimal holding force)", fontsize=9)
    top.legend(fontsize=7)
    bottom.set_ylabel("p(stable)")
    bottom.set_xlabel("control cycle")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out_png)


def threshold_figure(sweep: list[dict], used: float, out_png) -> Path:
    """Per candidate threshold on the validation trials: held rate and median force over the
    minimal holding force; the threshold the study uses marked."""
    t = np.array([r["threshold"] for r in sweep])
    fig, left = plt.subplots(figsize=(5.5, 3.5))
    left.plot(t, [100 * r["held_rate"] for r in sweep], "o-", color="tab:blue")
    left.set_xlabel("threshold on p(stable)")
    left.set_ylabel("held (%)", color="tab:blue")
    right = left.twinx()
    right.plot(t, [np.nan if r["force_over_minimal"] is None else r["force_over_minimal"] for r in sweep], "s--",
               color="tab:red")
    right.set_ylabel("median force / minimal holding force", color="tab:red")
    left.axvline(used, color="k", linestyle=":", linewidth=1)
    left.set_title(f"threshold sweep on {sweep[0]['trials']} validation trials (dotted: used)", fontsize=9)
    left.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out_png)
