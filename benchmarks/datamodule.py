"""Samples/s of the HDF5 DataModule against a decode-every-item loader, same samples, same
augmentation (random quarter-turn rotation + zoom 0.5-1.0), in one run.

The decode-every-item loader does per item what the GG-CNN / GR-ConvNet Cornell loaders do:
decode the PNG and the TIFF, parse the rectangle file, rotate the full image about the grasp
centre, crop, zoom and resize with scikit-image, and draw the target maps.

    python benchmarks/datamodule.py [--items N] [--workers W]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from skimage.draw import polygon
from skimage.transform import resize, rotate
from torch.utils.data import DataLoader, Dataset

from _machine import machine, recorded
from tvgd.datasets import BuildSettings, GraspDataModule, build_grasp_dataset, write_synthetic_cornell
from tvgd.io import find_cornell_samples, read_cornell_rectangles, read_depth, read_rgb

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "cornell"
SIZE = 336


class DecodeEveryItem(Dataset):
    """Reference-style loader: everything from the raw files, every time."""

    def __init__(self, root, n_items):
        self.samples = find_cornell_samples(root)
        self.n = n_items

    def __len__(self):
        return self.n

    def __getitem__(self, i):
        s = self.samples[i % len(self.samples)]
        rgb, depth = read_rgb(s.rgb), read_depth(s.depth)
        rects, _ = read_cornell_rectangles(s.cpos)
        rot = float(np.random.choice([0, np.pi / 2, np.pi, 3 * np.pi / 2]))
        zoom = float(np.random.uniform(0.5, 1.0))
        center = rects.centers.mean(axis=0)
        cx = int(min(max(center[0] - SIZE // 2, 0), 640 - SIZE))
        cy = int(min(max(center[1] - SIZE // 2, 0), 480 - SIZE))

        def img_aug(img):
            img = rotate(img, np.degrees(rot), center=center, mode="symmetric", preserve_range=True)
            img = img[cy:cy + SIZE, cx:cx + SIZE]
            sr = int(SIZE * (1 - zoom)) // 2
            img = img[sr:SIZE - sr, sr:SIZE - sr]
            return resize(img, (SIZE, SIZE), preserve_range=True).astype(np.float32)

        depth, rgb = img_aug(depth), img_aug(rgb)
        # rectangles through the same rotation / crop / zoom
        c, si = np.cos(rot), np.sin(rot)
        pts = rects.corners - center
        pts = np.stack([c * pts[..., 0] + si * pts[..., 1], -si * pts[..., 0] + c * pts[..., 1]], -1) + center
        pts = (pts - [cx, cy] - SIZE / 2) / zoom + SIZE / 2
        q, ang, wid = (np.zeros((SIZE, SIZE), np.float32) for _ in range(3))
        for corners in pts:
            d = corners[1] - corners[0]
            rr, cc = polygon(corners[:, 1], corners[:, 0], (SIZE, SIZE))
            q[rr, cc] = 1
            ang[rr, cc] = np.arctan2(-d[1], d[0])
            wid[rr, cc] = np.hypot(*d) / 150
        depth = np.clip(depth - depth.mean(), -1, 1)
        rgb = rgb.transpose(2, 0, 1) / 255.0
        rgb -= rgb.mean()
        x = torch.from_numpy(np.concatenate([depth[None], rgb]).astype(np.float32))
        return x, torch.from_numpy(np.stack([q, np.cos(2 * ang), np.sin(2 * ang), wid]).astype(np.float32))


def samples_per_s(loader, n_items, prepare=lambda b: b):
    t0 = time.perf_counter()
    seen = 0
    for batch in loader:
        batch = prepare(batch)     # the DataModule's on-device normalisation is part of its cost
        seen += len(batch[0] if isinstance(batch, (list, tuple)) else batch["rgb"])
    assert seen == n_items
    return n_items / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--items", type=int, default=320)
    ap.add_argument("--workers", type=int, default=0)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    root = SHARED if SHARED.is_dir() else write_synthetic_cornell(tmp / "cornell", 20)
    h5 = build_grasp_dataset(root, tmp / "d.h5", BuildSettings(output_size=SIZE), progress=False, workers=1)
    torch.manual_seed(0)
    np.random.seed(0)
    rows = []
    for online in (True, False):
        dm = GraspDataModule(str(h5), batch_size=8, test_fraction=0.0, val_fraction=0.0,
                             online_augment=online, num_workers=args.workers)
        dm.setup()
        train = dm.datasets["train"]
        # repeat the training rows to reach the item count (same images as the decode loader)
        train.rows = np.resize(train.rows, args.items)
        rows.append((f"HDF5 DataModule, online augmentation {'on' if online else 'off (stored copies)'}",
                     samples_per_s(dm.train_dataloader(), args.items, lambda b: dm.on_after_batch_transfer(b, 0))))
    ref = DataLoader(DecodeEveryItem(root, args.items), batch_size=8, num_workers=args.workers)
    base = samples_per_s(ref, args.items)
    print(f"machine: {machine()}; data: {root}; {args.items} items of {SIZE}x{SIZE}, batch 8, "
          f"{args.workers} loader workers")
    print("| loader | samples/s | vs decode-every-item |\n|---|---|---|")
    print(f"| decode every item (PNG + TIFF + skimage rotate/crop/zoom), augmentation on | {base:.1f} | 1.0x |")
    for name, v in rows:
        print(f"| {name} | {v:.1f} | {v / base:.1f}x |")


if __name__ == "__main__":
    with recorded("datamodule"):
        main()
