"""The force-control experiment's figure (the TVGD paper's Figure 8(b))."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def force_figure(series: list[dict], name: str, out_png) -> Path:
    """Figure 8(b): the force sequences of one object's test trials without force control (the
    ``fixed95`` close) and with it (the force loop to the prediction at its calibrated alpha), the
    predicted force of each dashed. ``series`` are ``run_trial``'s, one per trial in the curves."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.figures import save_figure
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    colours = plt.cm.tab10(np.linspace(0, 1, 10))
    for ax, key, title in ((axes[0], "fixed95", "without force control (closes with the fixed95 force)"),
                           (axes[1], "predicted", "with force control at the predicted force")):
        for k, t in enumerate(series[:10]):
            c = colours[k % 10]
            ax.plot(t[key]["time"], t[key]["force"], color=c, linewidth=1,
                    label=f"trial {t['trial']} ({t[key]['outcome']})")
            ax.axhline(t["predicted_n"], color=c, linestyle="--", linewidth=0.8)
        ax.set_title(f"{name}: {title}", fontsize=9)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    if not series:
        axes[0].text(0.5, 0.5, "no trial of this object in the curves", ha="center", va="center",
                     transform=axes[0].transAxes, fontsize=9)
    axes[0].set_ylabel("fingertip force (N, mean of both pads)")
    axes[1].set_yscale("symlog", linthresh=1.0)
    axes[1].set_ylim(bottom=0)                 # forces are never negative (the axes share y)
    if series:
        axes[1].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return save_figure(fig, out_png)


CURVE_STYLE = {"predicted": ("tab:blue", "force read from the image"),
               "median": ("tab:orange", "training labels' median (constant)"),
               "oracle": ("tab:green", "oracle: minimal holding set-point x safety factor")}


def tradeoff_figure(summary: dict, out_png) -> Path:
    """Drop rate against the mean measured force on the test split (the mean of the seeds), one
    curve per force-loop policy scaled by alpha; each calibrated alpha ringed, the 5% line."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    from ..io.figures import save_figure
    from .trials import DROP_TARGET
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    chosen = summary.get("alpha") or {}
    n = 0
    for curve, rows in (summary.get("tradeoff") or {}).items():
        colour, label = CURVE_STYLE[curve]
        pts = [(a, r) for a, r in sorted(rows.items()) if r["mean_measured"] is not None]
        if not pts:
            continue
        n = max(n, pts[0][1]["trials"])
        ax.plot([r["mean_measured"] for _, r in pts], [r["dropped_rate"] for _, r in pts], "o-", color=colour, label=label)
        for a, r in pts:
            ax.annotate(f"{a:g}", (r["mean_measured"], r["dropped_rate"]), fontsize=6, color=colour,
                        textcoords="offset points", xytext=(3, 3))
        for seed_alpha in {c.get(curve) for c in chosen.values()} - {None}:
            r = rows.get(seed_alpha)
            if r and r["mean_measured"] is not None:
                ax.plot(r["mean_measured"], r["dropped_rate"], "o", markersize=11, markerfacecolor="none", color=colour)
    ax.axhline(DROP_TARGET, color="grey", linestyle="--", linewidth=0.8, label=f"{DROP_TARGET:.0%} drops")
    if not n:              # no trial in the curves (a tiny or untrained model): nothing to trade off
        ax.text(0.5, 0.5, "no test trial whose placement held\nand whose minimal set-point was found", ha="center",
                va="center", transform=ax.transAxes, fontsize=9)
        ax.set_title("drops against force", fontsize=9)
        fig.tight_layout()
        return save_figure(fig, out_png)
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("mean measured pad force while lifted (N); labels: alpha")
    ax.set_ylabel("drop rate (test split)")
    ax.set_title(f"drops against force, test trials in the curves ({n} over the seeds); ringed: calibrated alpha",
                 fontsize=8)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, out_png)
