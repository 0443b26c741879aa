"""Is the contact area epsilon a predictor of grasp success? (the source paper's Tables I and II,
Figure 10), over every (candidate, height) grasp of a height dataset.

A grasp counts when the gripper closed on the object: grasps that collided on the way down never
closed, have no tactile image, and are left out (counted apart). ``found`` = a contact ellipse on
both pads; success = the object was lifted and kept (``held`` or ``slipped``); stable = ``held``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..sim.episodes import OUTCOMES
from .dataset import HeightDataset

COLLIDED, HELD, SLIPPED = OUTCOMES.index("collided"), OUTCOMES.index("held"), OUTCOMES.index("slipped")


def grasp_table(data: HeightDataset) -> dict:
    """Flat arrays over the closed grasps: object, found, success, stable, combined epsilon."""
    outcome = data.outcome.ravel()
    closed = outcome != COLLIDED
    eps = data.epsilon.reshape(-1, 2)
    return {"object": np.repeat(data.object, data.outcome.shape[1])[closed],
            "found": (eps > 0).all(axis=1)[closed], "success": np.isin(outcome, (HELD, SLIPPED))[closed],
            "stable": (outcome == HELD)[closed], "epsilon": eps.sum(axis=1)[closed],
            "collided": int((~closed).sum())}


def confusion(t: dict) -> dict:
    """Table I: counts of found / not found against success / failure, and the agreement."""
    f, s = t["found"], t["success"]
    cells = {"found_success": int((f & s).sum()), "found_failure": int((f & ~s).sum()),
             "none_success": int((~f & s).sum()), "none_failure": int((~f & ~s).sum())}
    n = max(len(f), 1)
    return {**cells, "grasps": len(f), "collided_left_out": t["collided"],
            "accuracy": (cells["found_success"] + cells["none_failure"]) / n,
            "precision": cells["found_success"] / max(cells["found_success"] + cells["found_failure"], 1),
            "recall": cells["found_success"] / max(cells["found_success"] + cells["none_success"], 1)}


def per_object(t: dict) -> dict:
    """Table II: per object, the fraction of grasps that succeeded, were stable, found an ellipse;
    and the median epsilon of successes and failures."""
    out = {}
    for name in sorted(set(t["object"])):
        m = t["object"] == name
        eps_s, eps_f = t["epsilon"][m & t["success"]], t["epsilon"][m & ~t["success"]]
        out[name] = {"grasps": int(m.sum()), "success": float(t["success"][m].mean()),
                     "stable": float(t["stable"][m].mean()), "found": float(t["found"][m].mean()),
                     "epsilon_success_median": float(np.median(eps_s)) if len(eps_s) else None,
                     "epsilon_failure_median": float(np.median(eps_f)) if len(eps_f) else None}
    return out


def markdown(conf: dict, objects: dict) -> str:
    lines = ["Table I: contact ellipse found on both pads vs grasp success "
             f"({conf['grasps']} closed grasps; {conf['collided_left_out']} collisions left out)", "",
             "| | success | failure |", "|---|---|---|",
             f"| ellipse found | {conf['found_success']} | {conf['found_failure']} |",
             f"| no ellipse | {conf['none_success']} | {conf['none_failure']} |", "",
             f"accuracy {conf['accuracy']:.3f}, precision {conf['precision']:.3f}, recall {conf['recall']:.3f}", "",
             "Table II: per object", "",
             "| object | grasps | success (%) | stable (%) | ellipse found (%) | median ε success | median ε failure |",
             "|---|---|---|---|---|---|---|"]

    def eps(v):
        return "–" if v is None else f"{v:.0f}"
    for name, o in objects.items():
        lines.append(f"| {name} | {o['grasps']} | {100 * o['success']:.1f} | {100 * o['stable']:.1f} | "
                     f"{100 * o['found']:.1f} | {eps(o['epsilon_success_median'])} | "
                     f"{eps(o['epsilon_failure_median'])} |")
    return "\n".join(lines) + "\n"


def epsilon_boxplot(t: dict, out_png) -> Path:
    """Figure 10: epsilon of successful vs failed grasps, per object and over all."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.figures import save_figure
    names = ["all"] + sorted(set(t["object"]))
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(names)), 3.6))
    for k, name in enumerate(names):
        m = np.ones(len(t["object"]), bool) if name == "all" else t["object"] == name
        for j, (sel, colour) in enumerate([(t["success"], "tab:green"), (~t["success"], "tab:red")]):
            values = t["epsilon"][m & sel]
            if len(values):
                b = ax.boxplot([values], positions=[3 * k + j], widths=0.8, patch_artist=True, showfliers=False)
                b["boxes"][0].set_facecolor(colour)
    ax.set_xticks([3 * k + 0.5 for k in range(len(names))], names, rotation=30, fontsize=8)
    ax.set_ylabel("ε, both pads (tactile-image pixels)")
    ax.set_title("contact area of successful (green) and failed (red) grasps", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out_png)
