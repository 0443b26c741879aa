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


def figure_sample(rgb, depth, pred: dict, gt: dict, gt_rects, grasp) -> dict:
    """One row of ``prediction_figure`` from numpy maps: ``pred`` and ``gt`` hold (H, W) ``q``,
    ``cos2``, ``sin2``, ``width`` and an optional (C, H, W) ``force``."""
    def panels(m, mask_angle):
        angle = 0.5 * np.arctan2(m["sin2"], m["cos2"])
        force = m.get("force")
        return {"q": m["q"], "angle": np.where(m["q"] > 0, angle, np.nan) if mask_angle else angle,
                "width": m["width"], "force": None if force is None else force[0]}
    return {"rgb": rgb, "depth": depth, "pred": panels(pred, False), "gt": panels(gt, True),
            "gt_rects": gt_rects, "grasp": grasp}


def prediction_figure(samples: list[dict]):
    """One row per sample dict with ``rgb`` (H, W, 3 uint8 or float), ``depth``, ``pred`` and ``gt``
    map dicts (``q``, ``angle``, ``width``, ``force`` (H, W)), ``gt_rects`` (N, 4, 2) and ``grasp``."""
    cols = ["RGB + grasps", "depth", "Q pred", "Q gt", "angle pred", "angle gt", "width pred", "width gt",
            "force pred", "force gt"]
    fig, axes = plt.subplots(len(samples), len(cols), figsize=(1.9 * len(cols), 1.9 * len(samples)), squeeze=False)
    for r, s in enumerate(samples):
        rgb = s["rgb"]
        if rgb.dtype != np.uint8:
            rgb = np.clip((rgb - rgb.min()) / max(np.ptp(rgb), 1e-6), 0, 1)
        panels = [(rgb, None, {}), (s["depth"], "viridis", {})]
        for key, cmap, lim in (("q", "gray", (0, 1)), ("angle", "hsv", (-np.pi / 2, np.pi / 2)),
                               ("width", "jet", (0, 1)), ("force", "magma", (-1, 1))):
            for src in ("pred", "gt"):
                m = s[src].get(key)
                panels.append((np.zeros_like(s["depth"]) if m is None else m, cmap, {"vmin": lim[0], "vmax": lim[1]}))
        for c, (img, cmap, kw) in enumerate(panels):
            ax = axes[r, c]
            ax.imshow(img, cmap=cmap, **kw)
            ax.set_xticks([]), ax.set_yticks([])
            if r == 0:
                ax.set_title(cols[c], fontsize=8)
        for corners in s.get("gt_rects", []):
            _draw(axes[r, 0], corners, "lime", 0.6)
        if s.get("grasp") is not None:
            _draw(axes[r, 0], s["grasp"].corners, "yellow", 1.8)
    fig.tight_layout()
    return fig
