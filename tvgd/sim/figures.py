"""Figures of the bench: a simulated dataset at a glance, and one episode's tactile record."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from ..io.figures import save_figure  # noqa: E402
from ..io.cornell import find_cornell_samples, load_cornell_sample  # noqa: E402
from .episodes import PHASES, EpisodeRecord  # noqa: E402
from ..errors import SettingsError


def dataset_preview(root, out_png, n: int = 4) -> Path:
    """RGB with positive (green, opening edge thick) and negative (red) rectangles, and depth, for
    the first ``n`` images of a simulated dataset; the objects' material families in each title."""
    samples = find_cornell_samples(root)[:n]
    fig, axes = plt.subplots(2, len(samples), figsize=(3.2 * len(samples), 6.4), squeeze=False)
    for k, sample in enumerate(samples):
        data = load_cornell_sample(sample, with_negatives=True)
        meta_path = Path(root) / "meta" / f"{Path(sample.name).name}.json"
        materials = [o["family"] for o in json.loads(meta_path.read_text())["objects"]] if meta_path.is_file() else []
        ax = axes[0, k]
        ax.imshow(data["rgb"])
        for corners, colour in [(c, "red") for c in data["negatives"].corners] + \
                               [(c, "lime") for c in data["positives"].corners]:
            ax.add_patch(Polygon(corners, closed=True, fill=False, edgecolor=colour, linewidth=0.8))
            if colour == "lime":
                ax.plot(corners[:2, 0], corners[:2, 1], color="blue", linewidth=1.6)
        ax.set_title(f"{sample.name}\n{', '.join(materials)}", fontsize=7)
        axes[1, k].imshow(data["depth"], cmap="viridis")
        axes[1, k].set_title(f"depth (m), {len(data['positives'])} pos / {len(data['negatives'])} neg", fontsize=7)
        for ax in axes[:, k]:
            ax.axis("off")
    fig.tight_layout()
    return save_figure(fig, out_png)


def episode_figure(record: EpisodeRecord, out_png) -> Path:
    """Time series of one recorded episode (finger efforts, pad forces, object height, phases)
    and both pads' pressure maps at the end of the lift."""
    s = record.series
    if not s:
        raise SettingsError("the episode was run with record=False: nothing to draw")
    t, phase = s["time"], s["phase"]
    fig = plt.figure(figsize=(11, 4.2))
    grid = fig.add_gridspec(2, 3, width_ratios=[2.4, 1, 1])
    ax = fig.add_subplot(grid[:, 0])
    ax.plot(t, s["finger_effort"][:, 0], label="effort left (N)")
    ax.plot(t, s["finger_effort"][:, 1], label="effort right (N)", linestyle="--")
    ax.plot(t, s["pad_force"].sum(axis=1) / 2, label="mean pad force (N)")
    ax2 = ax.twinx()
    ax2.plot(t, s["object_pos"][:, 2] * 100, color="black", linewidth=1, label="object height (cm)")
    ax2.set_ylabel("object height (cm)")
    for p in range(len(PHASES)):
        where = np.nonzero(phase == p)[0]
        if len(where):
            ax.axvspan(t[where[0]], t[where[-1]], alpha=0.07 * (p % 2 + 1), color="grey")
            ax.text(t[where[0]], 0.98, PHASES[p], transform=ax.get_xaxis_transform(), fontsize=7, va="top",
                    rotation=90)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force (N)")
    ax.legend(fontsize=7, loc="center left")
    ax.set_title(f"outcome: {record.outcome}, force limit {record.force_limit:.2f} N", fontsize=9)
    lifted = np.nonzero(phase == PHASES.index("lift"))[0]
    k = int(lifted[-1]) if len(lifted) else len(t) - 1
    vmax = max(float(s["pressure"][k].max()), 1e-9)
    for pad, name in enumerate(("left", "right")):
        a = fig.add_subplot(grid[:, 1 + pad])
        im = a.imshow(s["pressure"][k, pad] / 1000, cmap="inferno", vmin=0, vmax=vmax / 1000)
        a.set_title(f"{name} pad, end of lift (kPa)", fontsize=8)
        a.set_xticks([])
        a.set_yticks([])
        fig.colorbar(im, ax=a, fraction=0.046)
    fig.tight_layout()
    return save_figure(fig, out_png)
