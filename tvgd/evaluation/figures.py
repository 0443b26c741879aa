"""Figures of predictions: inputs, predicted maps beside ground truth, the best grasp drawn."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _draw(ax, corners, colour, lw=1.2):
    closed = np.vstack([corners, corners[:1]])
    ax.plot(closed[:, 0], closed[:, 1], color=colour, lw=lw)
    ax.plot(corners[:2, 0], corners[:2, 1], color="red", lw=lw)


def figure_sample(rgb, depth, pred: dict, gt: dict, gt_rects, grasp, fsr=None) -> dict:
    """One row of ``prediction_figure`` from numpy maps: ``pred`` and ``gt`` hold (H, W) ``q``,
    ``cos2``, ``sin2``, ``width`` and an optional (C, H, W) ``force`` (network targets); ``gt``
    also ``force_mask``, the pixels with a force label. With ``fsr`` (a ``FSRModel``) the force
    panels are in newtons, the mean of the fingers, and the target is shown on labelled pixels only."""
    def force_map(m, mask=None):
        force = m.get("force")
        if force is None:
            return None
        if fsr is None:
            return force[0]
        newtons = fsr.target_to_newtons(force).mean(axis=0)
        return newtons if mask is None else np.where(mask > 0, newtons, np.nan)

    def panels(m, mask_angle, mask=None):
        angle = 0.5 * np.arctan2(m["sin2"], m["cos2"])
        return {"q": m["q"], "angle": np.where(m["q"] > 0, angle, np.nan) if mask_angle else angle,
                "width": m["width"], "force": force_map(m, mask)}
    return {"rgb": rgb, "depth": depth, "pred": panels(pred, False), "gt": panels(gt, True, gt.get("force_mask")),
            "gt_rects": gt_rects, "grasp": grasp, "force_unit": "N" if fsr is not None else "target"}


def _force_limits(s: dict) -> tuple[float, float]:
    """One colour scale for a row's predicted and target force: 0 to the largest of the labels and
    of the prediction on the pixels it rates as grasps (or everywhere, when it rates none)."""
    if s.get("force_unit") != "N":
        return -1.0, 1.0
    labels = s["gt"].get("force")
    top = float(np.nanmax(labels)) if labels is not None and np.isfinite(labels).any() else 0.0
    top = max(top, 1.0)
    pred = s["pred"].get("force")
    if pred is not None:
        confident = pred[s["pred"]["q"] > 0.5] if (s["pred"]["q"] > 0.5).any() else pred.ravel()
        top = max(top, float(np.percentile(confident, 99)))
    return 0.0, top


def prediction_figure(samples: list[dict]):
    """One row per sample dict with ``rgb`` (H, W, 3 uint8 or float), ``depth``, ``pred`` and ``gt``
    map dicts (``q``, ``angle``, ``width``, ``force`` (H, W)), ``gt_rects`` (N, 4, 2) and ``grasp``.
    The predicted and target force of a row share one colour scale, with its bar in newtons."""
    cols = ["RGB + grasps", "depth", "Q pred", "Q gt", "angle pred", "angle gt", "width pred", "width gt",
            "force pred", "force gt"]
    fig, axes = plt.subplots(len(samples), len(cols), figsize=(1.9 * len(cols) + 0.6, 1.9 * len(samples)),
                             squeeze=False, layout="constrained")
    for r, s in enumerate(samples):
        rgb = s["rgb"]
        if rgb.dtype != np.uint8:
            rgb = np.clip((rgb - rgb.min()) / max(np.ptp(rgb), 1e-6), 0, 1)
        panels = [(rgb, None, {}), (s["depth"], "viridis", {})]
        for key, cmap, lim in (("q", "gray", (0, 1)), ("angle", "hsv", (-np.pi / 2, np.pi / 2)),
                               ("width", "jet", (0, 1)), ("force", "magma", _force_limits(s))):
            for src in ("pred", "gt"):
                m = s[src].get(key)
                panels.append((np.zeros_like(s["depth"]) if m is None else m, cmap, {"vmin": lim[0], "vmax": lim[1]}))
        for c, (img, cmap, kw) in enumerate(panels):
            ax = axes[r, c]
            shown = ax.imshow(img, cmap=cmap, **kw)
            ax.set_xticks([]), ax.set_yticks([])
            if r == 0:
                ax.set_title(cols[c], fontsize=8)
        unit = "N" if s.get("force_unit") == "N" else "target"
        bar = fig.colorbar(shown, ax=axes[r, -2:].tolist(), fraction=0.05, pad=0.02)
        bar.set_label(f"force ({unit})", fontsize=7)
        bar.ax.tick_params(labelsize=6)
        for corners in s.get("gt_rects", []):
            _draw(axes[r, 0], corners, "lime", 0.6)
        if s.get("grasp") is not None:
            _draw(axes[r, 0], s["grasp"].corners, "yellow", 1.8)
    return fig
