"""Torch access to a grasp HDF5 file built by ``tvgd.datasets.build``."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset, default_collate

from ..grasp import GraspRectangles, render_grasp_maps
from ..inputs import normalise_inputs
from ..io import DataFormatError
from ..tactile import FSRModel
from .build import FORMAT, FORMAT_VERSION
from ..grasp.transforms import crop_matrix, warp_rgbd

MAP_KEYS = ("q", "cos2", "sin2", "width")


def open_grasp_file(path, arrays: bool = True) -> h5py.File:
    """Open a dataset file and check that it is one (and of a version this code reads), and with
    ``arrays`` that its arrays agree with each other (``check_grasp_arrays``; a reader of its
    attributes alone passes False)."""
    path = Path(path)
    if not path.is_file():
        hint = " (an interrupted build left its finished chunks in .parts: run the build again to resume)" \
            if path.with_name(path.name + ".parts").exists() else ""
        raise DataFormatError(path, f"grasp dataset file not found{hint}")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise DataFormatError(path, f"not a readable HDF5 file ({e})") from None
    if f.attrs.get("format") != FORMAT:
        f.close()
        raise DataFormatError(path, "not a tvgd grasp dataset (build one with data_tools/build_grasp_dataset.py)")
    if int(f.attrs.get("version", -1)) != FORMAT_VERSION:
        f.close()
        raise DataFormatError(path, f"dataset format version {f.attrs.get('version')} != {FORMAT_VERSION}; rebuild it")
    try:
        if arrays:
            check_grasp_arrays(f, path)
    except DataFormatError:
        f.close()
        raise
    return f


# every per-sample dataset of the format: its rank, and whether its axes 1-2 are the image
_ROWS = {"rgb": (4, True), "depth": (3, True), "q": (3, True), "cos2": (3, True), "sin2": (3, True),
         "width": (3, True), "force_mask": (3, True), "force": (4, False), "affine": (3, False),
         "image_index": (1, False), "copy": (1, False), "object_id": (1, False), "name": (1, False)}


def check_grasp_arrays(f: h5py.File, path) -> None:
    """The arrays agree with each other and with the stored settings, from their shapes alone
    (nothing is read but the rectangle offsets): one row per sample in every per-sample dataset,
    maps of ``output_size`` x ``output_size``, offsets that partition the rectangles."""
    try:
        size = json.loads(f.attrs["settings"])["output_size"]
    except (KeyError, TypeError, ValueError):
        raise DataFormatError(path, "attrs['settings'] holds no output_size: a damaged grasp dataset") from None
    if isinstance(size, bool) or not isinstance(size, int) or not 16 <= size <= 2048:
        raise DataFormatError(path, f"settings.output_size is {size!r}, expected a whole number of pixels in 16-2048")
    missing = [k for k in (*_ROWS, "rect_offsets", "rects", "rect_volts") if k not in f]
    if missing:
        raise DataFormatError(path, f"no {missing} dataset(s): a damaged or foreign grasp dataset")
    n = f["rgb"].shape[0]
    for name, (rank, image) in _ROWS.items():
        shape = f[name].shape
        if len(shape) != rank or shape[0] != n or (image and shape[1:3] != (size, size)):
            raise DataFormatError(path, f"{name} has shape {shape}, expected {n} rows" +
                                  (f" of {size} x {size} maps (settings.output_size)" if image else f" of rank {rank}"))
    if f["rgb"].shape[3] != 3 or f["force"].shape[1:] != (2, size, size):
        raise DataFormatError(path, f"rgb {f['rgb'].shape} / force {f['force'].shape}: expected 3 colour channels and "
                                    f"2 force maps of {size} x {size}")
    offsets = f["rect_offsets"]
    if offsets.shape != (n + 1,):
        raise DataFormatError(path, f"rect_offsets has shape {offsets.shape}, expected ({n + 1},)")
    off = offsets[:]
    rects = f["rects"].shape
    if off[0] != 0 or off[-1] != rects[0] or (np.diff(off) < 0).any() or rects[1:] != (4, 2) \
            or f["rect_volts"].shape != (rects[0], 2):
        raise DataFormatError(path, f"rect_offsets must rise from 0 to the {rects[0]} rectangles of rects (R, 4, 2), "
                                    "with rect_volts (R, 2)")


def check_finite_depth(path, chunk: int = 256) -> None:
    """Every depth pixel of the file finite (a NaN trains silently: the loss ignores nothing, the
    network learns NaN), read ``chunk`` rows at a time."""
    with open_grasp_file(path) as f:
        depth = f["depth"]
        for a in range(0, depth.shape[0], chunk):
            block = depth[a:a + chunk]
            bad = ~np.isfinite(block)
            if bad.any():
                row = a + int(np.argmax(bad.reshape(len(block), -1).any(axis=1)))
                name = f["name"][row]
                name = name.decode() if isinstance(name, bytes) else str(name)
                raise DataFormatError(path, f"depth of row {row} ({name}) holds {int(bad[row - a].sum())} NaN or "
                                            "infinite pixels; rebuild the dataset")


def label_forces(path, images, fsr) -> np.ndarray:
    """The force labels (N, the mean of the two fingers) of the positive rectangles of source
    ``images``, from their un-augmented rows; rectangles without a label are left out."""
    with open_grasp_file(path) as f:
        keep = np.nonzero(np.isin(f["image_index"][:], images) & (f["copy"][:] == 0))[0]
        offsets = f["rect_offsets"][:]
        volts = f["rect_volts"][:]
    rows = np.concatenate([volts[offsets[r]:offsets[r + 1]] for r in keep]) if len(keep) else np.zeros((0, 2))
    rows = rows[np.isfinite(rows).all(axis=1)]
    return fsr.volts_to_newtons(rows).mean(axis=1)


class GraspH5Dataset(Dataset):
    """Samples of a grasp HDF5 file as dicts of tensors.

    Keys: ``rgb`` (3, S, S) uint8 and ``depth`` (1, S, S) float32 metres as stored, targets
    ``q``, ``cos2``, ``sin2``, ``width`` (1, S, S), ``force`` (2, S, S), ``force_mask`` (1, S, S) as
    float16, and ``index`` (the row in the file, for ``rectangles(index)`` at evaluation).
    Items stay compact (a third of float32) so that worker processes and the host-to-GPU copy
    move less; ``normalise_batch`` turns a batch into network inputs on its device.

    With ``augment=True`` every un-augmented row (``copy == 0``) is rotated by one of
    ``rotations_deg`` and zoomed by a factor in ``zoom_range`` about its centre, fresh for each
    item, and its maps are re-rendered from the rectangles. A stored augmented copy is served as
    stored: it already is one draw of the build's augmentation, and augmenting it again would
    compound the zooms (0.25-1.0) and stack the rotations. So every item carries exactly one draw.
    The random draws use torch's generator, so ``seed_everything`` makes them repeatable.
    """

    def __init__(self, path, rows=None, augment: bool = False,
                 rotations_deg=(0.0, 90.0, 180.0, 270.0), zoom_range=(0.5, 1.0), with_rectangles: bool = False):
        self.path = Path(path)
        with open_grasp_file(self.path) as f:
            n = len(f["rgb"])
            self.settings = json.loads(f.attrs["settings"])
            self.offsets = f["rect_offsets"][:]
            self.image_index = f["image_index"][:]
            self.copy = f["copy"][:]
            self.object_id = f["object_id"][:]
        self.rows = np.arange(n) if rows is None else np.asarray(rows, dtype=np.int64)
        self.augment = augment
        self.with_rectangles = with_rectangles  # add "rects" / "volts" arrays (for evaluation)
        self.rotations_deg = tuple(rotations_deg)
        self.zoom_range = tuple(zoom_range)
        self.output_size = int(self.settings["output_size"])
        self.width_scale = float(self.settings["width_scale"])
        self.fsr = FSRModel(**self.settings["fsr"])
        self._file = None  # opened lazily in each worker process (h5py handles do not survive fork)

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_file"] = None
        return state

    @property
    def file(self) -> h5py.File:
        if self._file is None:
            self._file = h5py.File(self.path, "r")
        return self._file

    def __len__(self) -> int:
        return len(self.rows)

    def rectangles(self, row: int) -> GraspRectangles:
        """Positive rectangles of file row ``row`` in sample pixels, with voltages."""
        a, b = int(self.offsets[row]), int(self.offsets[row + 1])
        return GraspRectangles(self.file["rects"][a:b], self.file["rect_volts"][a:b])

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        row = int(self.rows[i])
        f = self.file
        rgb, depth = f["rgb"][row], f["depth"][row]
        augment = self.augment and self.copy[row] == 0      # stored copies are already augmented
        if augment:
            s = self.output_size
            draw = torch.rand(2)
            rot = self.rotations_deg[int(draw[0] * len(self.rotations_deg)) % len(self.rotations_deg)]
            zoom = self.zoom_range[0] + float(draw[1]) * (self.zoom_range[1] - self.zoom_range[0])
            m = crop_matrix(((s - 1) / 2.0, (s - 1) / 2.0), s, s, rot, zoom)
            rgb, depth = warp_rgbd(rgb, depth, m, s)
            rects = self.rectangles(row).transformed(m)
            maps = render_grasp_maps(rects, (s, s), self.width_scale, self.fsr.volts_to_target(rects.volts),
                                     dtype=np.float16)
        else:
            maps = {k: f[k][row] for k in (*MAP_KEYS, "force", "force_mask")}
        item = {"rgb": torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))),
                "depth": torch.from_numpy(np.asarray(depth, dtype=np.float32))[None],
                "index": torch.tensor(row)}
        for k in (*MAP_KEYS, "force_mask"):
            item[k] = torch.from_numpy(np.asarray(maps[k], dtype=np.float16))[None]
        item["force"] = torch.from_numpy(np.asarray(maps["force"], dtype=np.float16))
        if self.with_rectangles:
            r = rects if augment else self.rectangles(row)
            item["rects"], item["volts"] = r.corners, r.volts
        return item


def collate_grasps(items: list[dict]) -> dict:
    """Stack tensors; keep the per-sample rectangle arrays (ragged) as lists."""
    ragged = {k: [it.pop(k) for it in items] for k in ("rects", "volts") if k in items[0]}
    batch = default_collate(items)
    batch.update(ragged)
    return batch


def normalise_batch(batch: dict) -> dict:
    """Network inputs from a batch of ``GraspH5Dataset`` items, on whatever device it is.

    RGB and depth go through ``tvgd.inputs.normalise_inputs`` (the planner's own
    normalisation); targets become float32. Already-normalised batches (float RGB) pass through.
    """
    if not batch["rgb"].dtype == torch.uint8:
        return batch
    out = dict(batch)
    out["rgb"], out["depth"] = normalise_inputs(batch["rgb"], batch["depth"])
    for k in (*MAP_KEYS, "force", "force_mask"):
        out[k] = batch[k].float()
    return out
