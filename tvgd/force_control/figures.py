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


CURVE_STYLE = {"predicted": ("tab:blue", "force read from the image"),
               "median": ("tab:orange", "training labels' median (constant)"),
               "oracle": ("tab:green", "oracle: minimal holding force x safety factor")}


def tradeoff_figure(summary: dict, out_png) -> Path:
    """Drop rate against mean set-point force, one curve per regulated force scaled by alpha, on
    the trials whose ``limit`` grasp kept the object; the 5% line and where each curve meets it."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    from ..io.figures import save_figure
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    n = None
    for curve, rows in summary["tradeoff"].items():
        colour, label = CURVE_STYLE[curve]
        pts = [r for r in rows.values() if r["drop_rate"] is not None]
        n = n or (pts[0]["trials"] if pts else 0)
        ax.plot([r["mean_force_n"] for r in pts], [r["drop_rate"] for r in pts], "o-", color=colour, label=label)
        for r in pts:
            ax.annotate(f"{r['alpha']:g}", (r["mean_force_n"], r["drop_rate"]), fontsize=6, color=colour,
                        textcoords="offset points", xytext=(3, 3))
        force = summary["force_at_5pct_drops"].get(curve)
        if force is not None:
            ax.axvline(force, color=colour, linestyle=":", linewidth=0.9)
    ax.axhline(summary["drop_target"], color="grey", linestyle="--", linewidth=0.8,
               label=f"{summary['drop_target']:.0%} drops")
    if not n:              # no trial's placement held (a tiny or untrained model): nothing to trade off
        ax.text(0.5, 0.5, "no trial whose limit grasp kept the object:\nno trade-off to draw", ha="center",
                va="center", transform=ax.transAxes, fontsize=9)
        ax.set_title("drops against force", fontsize=9)
        fig.tight_layout()
        return save_figure(fig, out_png)
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("mean force set-point (N); labels: alpha")
    ax.set_ylabel("drop rate")
    ratio = summary.get("force_ratio_at_5pct_drops")
    ax.set_title(f"drops against force, {n} trials whose placement held"
                 + (f"; predicted / median at 5%: {ratio:.2f}" if ratio else ""), fontsize=9)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, out_png)
