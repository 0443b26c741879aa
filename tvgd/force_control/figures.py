"""The force-control experiment's figure (the TVGD paper's Figure 8(b))."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def force_figure(trials: list[dict], name: str, out_png, baseline: str = "fixed95") -> Path:
    """Figure 8(b): the force sequences of one object's trials without force control (the
    ``baseline`` grasp) and with it, the predicted force of each dashed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.figures import save_figure
    ts = [t for t in trials if t["object"] == name and t["planned"]]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    colours = plt.cm.tab10(np.linspace(0, 1, 10))
    without = {"fixed95": "closes with the fixed95 force", "limit": "closes to the force limit"}[baseline]
    for ax, key, title in ((axes[0], baseline, f"without force control ({without})"),
                           (axes[1], "with", "with force control at the predicted force")):
        for k, t in enumerate(ts):
            c = colours[k % 10]
            ax.plot(t[key]["series"]["time"], t[key]["series"]["force"], color=c, linewidth=1,
                    label=f"trial {t['trial']} ({t[key]['outcome']})")
            ax.axhline(t["predicted_force"], color=c, linestyle="--", linewidth=0.8)
        ax.set_title(f"{name}: {title}", fontsize=9)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fingertip force (N, mean of both pads)")
    axes[1].set_yscale("symlog", linthresh=1.0)
    axes[1].set_ylim(bottom=0)                 # forces are never negative (the axes share y)
    axes[1].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return save_figure(fig, out_png)
