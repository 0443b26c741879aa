"""Build a grasp dataset (Cornell or Jacquard layout) into one HDF5 file.

Layout of the file (``attrs["format"] == "tvgd-grasp"``), one row per sample (an image or one of
its augmented copies), all at ``output_size`` x ``output_size``:

==================  ==================  ==================================================
``rgb``             (N, S, S, 3) uint8  input colour image
``depth``           (N, S, S) float32   input depth, metres
``q``               (N, S, S) uint8     grasp quality target (0 / 1)
``cos2``, ``sin2``  (N, S, S) float16   cos 2phi, sin 2phi on grasp pixels
``width``           (N, S, S) float16   opening / width_scale on grasp pixels
``force``           (N, 2, S, S) f16    per-finger force target (U - 2.5) / 2.5
``force_mask``      (N, S, S) uint8     pixels whose rectangle has a force label
``affine``          (N, 2, 3) float32   source pixel -> sample pixel
``image_index``     (N,) int32          which source image (splits are made on these)
``copy``            (N,) int16          0 = un-augmented, 1.. = augmented copies
``object_id``       (N,) int64          object of the image, -1 when unknown
``name``            (N,) str            e.g. ``01/pcd0100``
``rect_offsets``    (N + 1,) int64      sample i owns rectangles [off[i], off[i+1])
``rects``           (R, 4, 2) float32   positive rectangles in sample pixels
``rect_volts``      (R, 2) float32      fingertip voltages (left, right), NaN = no label
==================  ==================  ==================================================

The build writes ``OUT.partial`` and renames it to ``OUT`` when complete; an interrupted build
started again with the same settings resumes where it stopped.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import re
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import h5py
import numpy as np
from tqdm.auto import tqdm

from ..grasp import render_grasp_maps
from ..io import (DataFormatError, FSRModel, find_cornell_samples, find_jacquard_samples,
                  load_cornell_sample, load_jacquard_sample)
from .transforms import clamped_center, crop_matrix, warp_rgbd

log = logging.getLogger(__name__)

FORMAT = "tvgd-grasp"
FORMAT_VERSION = 1
# datasets with one row per sample (rects / rect_volts are indexed through rect_offsets)
ROW_KEYS = ("rgb", "depth", "q", "cos2", "sin2", "width", "force", "force_mask", "affine",
            "image_index", "copy", "object_id", "name")


@dataclass(frozen=True)
class BuildSettings:
    """Everything that decides the content of the file (a resumed build must match it)."""

    source: str = "cornell"
    output_size: int = 336
    crop_size: float | None = None       # source pixels; None = output_size (no rescale)
    width_scale: float = 150.0           # opening (px) that maps to width 1.0
    augment_copies: int = 0              # augmented copies per image besides the original
    rotations_deg: tuple[float, ...] = (0.0, 90.0, 180.0, 270.0)
    zoom_range: tuple[float, float] = (0.5, 1.0)
    seed: int = 0
    fsr: FSRModel = field(default_factory=FSRModel)

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


def _find(source: str, root):
    if source == "cornell":
        return find_cornell_samples(root), load_cornell_sample
    if source == "jacquard":
        return find_jacquard_samples(root), load_jacquard_sample
    raise ValueError(f"source must be 'cornell' or 'jacquard', got {source!r}")


def read_object_map(path) -> dict[int, int]:
    """``image-number object-id [ignored...]`` per line (e.g. ``0100 12``, ``pcd0100 12``)."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "object-id mapping not found")
    mapping = {}
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        parts = line.replace(",", " ").split()
        if not parts or parts[0].startswith("#"):
            continue
        digits = re.sub(r"\D", "", parts[0])
        if len(parts) < 2 or not digits or not re.fullmatch(r"-?\d+", parts[1]):
            raise DataFormatError(path, f"expected 'image-number object-id', got {line.strip()!r}", lineno)
        mapping[int(digits)] = int(parts[1])
    return mapping


def object_ids_for(samples, source: str, root, object_map=None) -> tuple[np.ndarray, str]:
    """One object id per image and a sentence saying where the ids came from."""
    if source == "jacquard":
        names = sorted({s.object_id for s in samples})
        lookup = {n: i for i, n in enumerate(names)}
        return np.array([lookup[s.object_id] for s in samples]), f"{len(names)} objects from Jacquard folders"
    default_map = Path(root) / "object_ids.txt"
    if object_map is None and default_map.is_file():
        object_map = default_map
    if object_map is None:
        return np.full(len(samples), -1), "no object-id mapping: object-wise splits use contiguous blocks"
    mapping = read_object_map(object_map)
    missing = [s.name for s in samples if s.number not in mapping]
    if missing:
        raise DataFormatError(object_map, f"no object id for {len(missing)} image(s), e.g. {missing[0]}")
    ids = np.array([mapping[s.number] for s in samples])
    return ids, f"{len(np.unique(ids))} objects from {object_map}"


def _process_image(task):
    """Worker: load one image and produce its samples (original + augmented copies)."""
    image_index, sample, loader, settings = task
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        data = loader(sample)
    messages = [str(w.message) for w in caught]
    rng = np.random.default_rng([settings.seed, image_index])   # independent of worker count
    rgb, depth, rects = data["rgb"], data["depth"], data["positives"]
    size = settings.output_size
    crop = float(settings.crop_size or size)
    center = clamped_center(rects.centers.mean(axis=0), rgb.shape, crop)
    out = []
    for copy in range(1 + settings.augment_copies):
        if copy == 0:
            rot, zoom = 0.0, 1.0
        else:
            rot = float(rng.choice(settings.rotations_deg))
            zoom = float(rng.uniform(*settings.zoom_range))
        m = crop_matrix(center, crop, size, rot, zoom)
        rgb_s, depth_s = warp_rgbd(rgb, depth, m, size)
        rects_s = rects.transformed(m)
        maps = render_grasp_maps(rects_s, (size, size), settings.width_scale,
                                 settings.fsr.volts_to_target(rects_s.forces))
        out.append({"rgb": rgb_s, "depth": depth_s, "maps": maps, "affine": m, "copy": copy,
                    "rects": rects_s.corners, "volts": rects_s.forces})
    return image_index, data["name"], data["nan_skipped"], messages, out


def _worker_init():
    cv2.setNumThreads(1)


class _Writer:
    """Appends samples to the partial HDF5 file; each image is committed as a whole."""

    def __init__(self, path: Path, settings: BuildSettings, n_images: int, meta: dict):
        s = settings.output_size
        fresh = not path.exists()
        if not fresh:
            try:
                self.f = h5py.File(path, "a")
                same = self.f.attrs.get("settings") == settings.to_json()
            except OSError:  # killed in the middle of a write: the file cannot be trusted
                same, self.f = False, None
            if not same:
                if self.f is not None:
                    self.f.close()
                path.unlink()
                log.warning("discarding %s: unreadable or started with other settings", path)
                fresh = True
        if fresh:
            self.f = h5py.File(path, "w")
            f = self.f
            f.attrs.update(format=FORMAT, version=FORMAT_VERSION, settings=settings.to_json(),
                           images_done=0, n_images=n_images, **meta)
            img = dict(chunks=(1, s, s), maxshape=(None, s, s))  # one sample per chunk
            f.create_dataset("rgb", (0, s, s, 3), np.uint8, chunks=(1, s, s, 3), maxshape=(None, s, s, 3))
            f.create_dataset("depth", (0, s, s), np.float32, **img)
            f.create_dataset("q", (0, s, s), np.uint8, compression="lzf", **img)
            for name in ("cos2", "sin2", "width"):
                f.create_dataset(name, (0, s, s), np.float16, compression="lzf", **img)
            f.create_dataset("force", (0, 2, s, s), np.float16, compression="lzf", chunks=(1, 2, s, s),
                             maxshape=(None, 2, s, s))
            f.create_dataset("force_mask", (0, s, s), np.uint8, compression="lzf", **img)
            f.create_dataset("affine", (0, 2, 3), np.float32, maxshape=(None, 2, 3))
            for name, dt in (("image_index", np.int32), ("copy", np.int16), ("object_id", np.int64)):
                f.create_dataset(name, (0,), dt, maxshape=(None,))
            f.create_dataset("name", (0,), h5py.string_dtype(), maxshape=(None,))
            f.create_dataset("rect_offsets", data=np.zeros(1, np.int64), maxshape=(None,))
            f.create_dataset("rects", (0, 4, 2), np.float32, maxshape=(None, 4, 2))
            f.create_dataset("rect_volts", (0, 2), np.float32, maxshape=(None, 2))
        self.images_done = int(self.f.attrs["images_done"])
        self._truncate_to_committed()

    def _truncate_to_committed(self):
        # rows written after the last committed image (an interrupted append) are dropped
        f = self.f
        n = int(np.searchsorted(f["image_index"][:], self.images_done)) if len(f["image_index"]) else 0
        for name in ROW_KEYS:
            f[name].resize(n, axis=0)
        off = f["rect_offsets"]
        off.resize(n + 1, axis=0)
        for name in ("rects", "rect_volts"):
            f[name].resize(int(off[n]), axis=0)

    def append(self, image_index: int, name: str, object_id: int, samples: list[dict]):
        f = self.f
        n0, k = len(f["rgb"]), len(samples)
        for key in ROW_KEYS:
            f[key].resize(n0 + k, axis=0)
        r0 = int(f["rect_offsets"][n0])
        n_rects = [len(s["rects"]) for s in samples]
        f["rect_offsets"].resize(n0 + k + 1, axis=0)
        f["rect_offsets"][n0 + 1:] = r0 + np.cumsum(n_rects)
        for key in ("rects", "rect_volts"):
            f[key].resize(r0 + sum(n_rects), axis=0)
        for i, s in enumerate(samples):
            j = n0 + i
            f["rgb"][j], f["depth"][j], f["affine"][j] = s["rgb"], s["depth"], s["affine"]
            for key in ("q", "cos2", "sin2", "width", "force", "force_mask"):
                f[key][j] = s["maps"][key]
            f["image_index"][j], f["copy"][j], f["object_id"][j], f["name"][j] = image_index, s["copy"], object_id, name
            a, b = int(f["rect_offsets"][j]), int(f["rect_offsets"][j + 1])
            f["rects"][a:b], f["rect_volts"][a:b] = s["rects"], s["volts"]
        self.images_done = image_index + 1
        f.attrs["images_done"] = self.images_done
        f.flush()

    def close(self):
        self.f.close()


def shard_slice(n: int, shard: str | None) -> slice:
    """``"i/n"``: the i-th of n contiguous parts (0-based), for builds spread over machines."""
    if shard is None:
        return slice(0, n)
    m = re.fullmatch(r"(\d+)/(\d+)", str(shard))
    if not m or not 0 <= int(m.group(1)) < int(m.group(2)):
        raise ValueError(f"shard must look like 'i/n' with 0 <= i < n, got {shard!r}")
    i, k = int(m.group(1)), int(m.group(2))
    return slice(i * n // k, (i + 1) * n // k)


def build_grasp_dataset(root, out, settings: BuildSettings = BuildSettings(), object_map=None,
                        workers: int | None = None, shard: str | None = None, progress: bool = True) -> Path:
    """Build ``out`` (HDF5) from the dataset at ``root``; returns the output path.

    Images are processed in parallel (``workers`` processes, default: all cores) and written in
    order, so the file is identical whatever the number of workers.
    """
    out = Path(out)
    samples, loader = _find(settings.source, root)
    object_ids, object_note = object_ids_for(samples, settings.source, root, object_map)
    part = shard_slice(len(samples), shard)
    indices = list(range(len(samples)))[part]
    partial = out.with_name(out.name + ".partial")
    meta = {"root": str(Path(root).resolve()), "object_ids_from": object_note, "shard": shard or "0/1"}
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = _Writer(partial, settings, len(indices), meta)
    # images are numbered within the shard so that splits of one file see 0..n-1
    todo = [(i, samples[j], loader, settings) for i, j in enumerate(indices) if i >= writer.images_done]
    if writer.images_done:
        log.info("resuming %s after %d of %d images", partial, writer.images_done, len(indices))
    workers = workers or os.cpu_count() or 1
    nan_skipped = 0
    try:
        bar = tqdm(total=len(indices), initial=len(indices) - len(todo), desc=f"build {out.name}",
                   unit="img", disable=not progress)
        # worker start-up (~1 s each, spawned) only pays off on more than a few dozen images
        if workers > 1 and len(todo) >= 32:
            # spawn, not fork: a forked child can inherit locks held by the parent's threads
            pool = ProcessPoolExecutor(min(workers, len(todo)), mp_context=multiprocessing.get_context("spawn"),
                                       initializer=_worker_init)
            results = pool.map(_process_image, todo, chunksize=2)
        else:
            pool, results = None, map(_process_image, todo)
        try:
            for image_index, name, skipped, messages, samples_out in results:
                for m in messages:
                    log.warning(m)
                nan_skipped += skipped
                writer.append(image_index, name, int(object_ids[indices[image_index]]), samples_out)
                bar.update(1)
        finally:
            if pool is not None:
                pool.shutdown(cancel_futures=True)
            bar.close()
        writer.f.attrs["nan_groups_skipped"] = int(writer.f.attrs.get("nan_groups_skipped", 0)) + nan_skipped
    finally:
        writer.close()
    os.replace(partial, out)
    log.info("wrote %s: %d images (%s)", out, len(indices), object_note)
    return out
