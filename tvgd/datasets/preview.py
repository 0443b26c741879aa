"""A PNG of dataset samples: input images with rectangles and the target maps beside them."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..io.figures import save_figure  # noqa: E402
from .hdf5 import GraspH5Dataset  # noqa: E402


def draw_rectangles(ax, rectangles, colour="lime", lw=1.0):
    for c in rectangles.corners:
        closed = np.vstack([c, c[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color=colour, lw=lw)
        ax.plot(c[:2, 0], c[:2, 1], color="red", lw=lw)  # the opening edge p0 -> p1


def save_dataset_preview(h5_path, out_png, n: int = 4, rows=None) -> Path:
    """Rows of RGB + rectangles, depth, Q, angle, width and force target for ``n`` samples."""
    ds = GraspH5Dataset(h5_path)
    rows = list(range(min(n, len(ds)))) if rows is None else list(rows)
    titles = ["RGB + rectangles", "depth", "Q", "angle (deg)", "width", "force (left)"]
    fig, axes = plt.subplots(len(rows), len(titles), figsize=(2.6 * len(titles), 2.6 * len(rows)), squeeze=False)
    for r, row in enumerate(rows):
        f = ds.file
        rgb, depth = f["rgb"][row], f["depth"][row]
        angle = np.degrees(0.5 * np.arctan2(f["sin2"][row].astype(np.float32), f["cos2"][row].astype(np.float32)))
        angle[f["q"][row] == 0] = np.nan
        panels = [rgb, depth, f["q"][row], angle, f["width"][row], f["force"][row][0]]
        cmaps = [None, "viridis", "gray", "hsv", "jet", "magma"]
        for c, (img, cmap) in enumerate(zip(panels, cmaps)):
            ax = axes[r, c]
            ax.imshow(img, cmap=cmap, **({"vmin": -90, "vmax": 90} if c == 3 else {}))
            ax.set_xticks([]), ax.set_yticks([])
            if r == 0:
                ax.set_title(titles[c], fontsize=9)
        draw_rectangles(axes[r, 0], ds.rectangles(row))
        axes[r, 0].set_ylabel(f"{f['name'][row].decode()} #{int(f['copy'][row])}", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, out_png, dpi=80)
