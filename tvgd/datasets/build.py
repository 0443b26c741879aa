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

A dataset built from a simulated folder also holds that folder's ``sim_settings.json`` in
``attrs["simulation"]``: the material families, seed stream and label safety factor its scenes
were made with, which a trained checkpoint records.

The build is crash-safe by construction. Images are processed in chunks of ``CHUNK_IMAGES``;
each chunk is written to its own file in ``OUT.parts/`` under a temporary name and renamed when
complete (after an fsync), and ``OUT`` itself appears only when the chunks are joined, the same
way. Whatever kills a build at whatever moment, ``OUT`` holds nothing or a complete file, and a
rerun with the same settings, root and image list (``OUT.parts/manifest.json``) reuses the
finished chunks; a ``.parts`` folder made otherwise is discarded, with the reason in the log.
"""

from __future__ import annotations

import functools
import json
import logging
import os
import re
import shutil
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import h5py
import numpy as np

from ..grasp import render_grasp_maps
from ..inputs import DEPTH_INPUTS, PlaneFitWarning, depth_input_image
from ..grasp.transforms import clamped_center, crop_matrix, warp_rgbd
from ..io import (DataFormatError, find_cornell_samples, find_jacquard_samples, load_cornell_sample,
                  load_jacquard_sample)
from ..io.atomic import atomic_path, write_text_atomic
from ..io.errors import SettingsError, check_settings
from ..io.lock import build_lock
from ..parallel import (check_output_file, check_writable, discard_damaged, is_hdf5_with, ordered_map, resume_parts,
                        shard_slice)
from ..tactile import FSRModel

log = logging.getLogger(__name__)

FORMAT = "tvgd-grasp"
FORMAT_VERSION = 1
# datasets with one row per sample (rects / rect_volts are indexed through rect_offsets)
ROW_KEYS = ("rgb", "depth", "q", "cos2", "sin2", "width", "force", "force_mask", "affine",
            "image_index", "copy", "object_id", "name")
RECT_KEYS = ("rects", "rect_volts")
CHUNK_IMAGES = 8          # images per chunk file: what a killed build can lose at most
# per-chunk counts, kept in each chunk file's attributes and summed when the chunks are joined
COUNTS = ("nan_groups_skipped", "plane_fit_failures")
POOL_MIN_IMAGES = 32      # worker start-up (~1 s each) only pays off on more than a few dozen images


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
    depth_input: str = "range"           # or "height": above the table plane fitted in each image (tvgd.inputs)

    def __post_init__(self):
        zoom = tuple(self.zoom_range)
        checks = [
            (self.source in ("cornell", "jacquard"), "source", "'cornell' or 'jacquard'"),
            (isinstance(self.output_size, int) and self.output_size >= 16, "output_size", "an integer of at least 16"),
            (self.crop_size is None or self.crop_size > 0, "crop_size", "positive (source pixels) or null"),
            (self.width_scale > 0, "width_scale", "positive"),
            (self.depth_input in DEPTH_INPUTS, "depth_input", f"one of {', '.join(DEPTH_INPUTS)}"),
            (isinstance(self.augment_copies, int) and self.augment_copies >= 0, "augment.copies",
             "an integer, 0 or more", self.augment_copies),
            (len(self.rotations_deg) > 0 and np.isfinite(self.rotations_deg).all(), "augment.rotations_deg",
             "a non-empty list of angles", self.rotations_deg),
            (len(zoom) == 2 and 0 < zoom[0] <= zoom[1] <= 1, "augment.zoom_range", "[lo, hi] with 0 < lo <= hi <= 1",
             self.zoom_range),
        ]
        check_settings(self, checks)

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


def _find(settings: BuildSettings, root):
    if settings.source == "cornell":
        # the accepted fingertip voltages follow from the FSR model of these settings
        return find_cornell_samples(root), functools.partial(load_cornell_sample, fsr=settings.fsr)
    return find_jacquard_samples(root), load_jacquard_sample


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


# Cornell's own image-to-object list, from its processed-data release: one line per labelled
# rectangle, "image-id object-id description background-id" (image ids 0000-1034, object ids 0-281)
CORNELL_OBJECT_LIST = "z.txt"


def find_cornell_object_list(root) -> Path | None:
    """Cornell's ``z.txt`` in ``root`` or a folder under it (the first found), or None."""
    root = Path(root)
    direct = root / CORNELL_OBJECT_LIST
    if direct.is_file():
        return direct
    return next(iter(sorted(root.rglob(CORNELL_OBJECT_LIST))), None)


def read_cornell_object_list(path) -> dict[int, int]:
    """Image number -> object id from Cornell's ``z.txt`` (an image's lines all name one object)."""
    path = Path(path)
    mapping = {}
    for lineno, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) < 2 or not parts[0].isdigit() or not re.fullmatch(r"-?\d+", parts[1]):
            raise DataFormatError(path, f"expected Cornell's 'image-id object-id description background', got "
                                        f"{line.strip()[:60]!r}", lineno)
        image, obj = int(parts[0]), int(parts[1])
        if mapping.setdefault(image, obj) != obj:
            raise DataFormatError(path, f"image {parts[0]} is given object {mapping[image]} and object {obj}", lineno)
    if not mapping:
        raise DataFormatError(path, "no image-to-object lines")
    return mapping


def write_object_ids(path, mapping: dict[int, int]) -> Path:
    """``object_ids.txt``: one ``image-number object-id`` line per image (what ``read_object_map`` reads)."""
    write_text_atomic(Path(path), "".join(f"{image:04d} {obj}\n" for image, obj in sorted(mapping.items())))
    return Path(path)


def object_ids_for(samples, source: str, root, object_map=None) -> tuple[np.ndarray, str]:
    """One object id per image and a sentence saying where the ids came from: the Jacquard
    folders, an ``object_ids.txt`` (given, or in ``root``), or Cornell's own ``z.txt``."""
    if source == "jacquard":
        names = sorted({s.object_id for s in samples})
        lookup = {n: i for i, n in enumerate(names)}
        return np.array([lookup[s.object_id] for s in samples]), f"{len(names)} objects from Jacquard folders"
    default_map = Path(root) / "object_ids.txt"
    if object_map is None and default_map.is_file():
        object_map = default_map
    if object_map is not None:
        mapping = read_object_map(object_map)
    elif source == "cornell" and (listed := find_cornell_object_list(root)) is not None:
        object_map, mapping = listed, read_cornell_object_list(listed)
    else:
        return np.full(len(samples), -1), ("no object-id mapping (object_ids.txt, or Cornell's z.txt): object-wise "
                                           "splits use contiguous blocks of the sorted images")
    missing = [s.name for s in samples if s.number not in mapping]
    if missing:
        raise DataFormatError(object_map, f"no object id for {len(missing)} image(s), e.g. {missing[0]}")
    ids = np.array([mapping[s.number] for s in samples])
    return ids, f"{len(np.unique(ids))} objects from {object_map}"


def _process_image(task):
    """Worker: load one image and produce its samples (original + augmented copies)."""
    image_index, sample, loader, settings = task
    cv2.setNumThreads(1)      # one process per core already
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        data = loader(sample)
    messages = [str(w.message) for w in caught]
    rng = np.random.default_rng([settings.seed, image_index])   # independent of worker count
    rgb, depth, rects = data["rgb"], data["depth"], data["positives"]
    plane_failed = False
    size = settings.output_size
    crop = float(settings.crop_size or size)
    if crop > max(rgb.shape[:2]):        # the crop would be padding on every side: refuse, not shrink
        which = f"source.crop_size={settings.crop_size:g}" if settings.crop_size else f"output_size={size} (no crop_size)"
        raise SettingsError(f"{which} is larger than image {data['name']} ({rgb.shape[1]}x{rgb.shape[0]} px): "
                            f"choose a crop of at most {max(rgb.shape[:2])} source pixels")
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
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", PlaneFitWarning)
            depth_s, plane = depth_input_image(depth_s, settings.depth_input)      # the planner does the same
        messages += [f"{data['name']} (copy {copy}): {w.message}" for w in caught]
        plane_failed |= plane is not None and not plane.fitted
        rects_s = rects.transformed(m)
        maps = render_grasp_maps(rects_s, (size, size), settings.width_scale,
                                 settings.fsr.volts_to_target(rects_s.volts))
        out.append({"rgb": rgb_s, "depth": depth_s, "maps": maps, "affine": m, "copy": copy,
                    "rects": rects_s.corners, "volts": rects_s.volts})
    return image_index, data["name"], data["nan_skipped"], messages, out, plane_failed


def _create_layout(f: h5py.File, size: int) -> None:
    """The empty datasets of the file layout (see the module docstring)."""
    s = size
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


def _grow(f: h5py.File, rows: int, rects: int) -> tuple[int, int]:
    """Make room for ``rows`` more samples and ``rects`` more rectangles; returns the old sizes."""
    n0, r0 = len(f["rgb"]), int(f["rect_offsets"][-1])
    for key in ROW_KEYS:
        f[key].resize(n0 + rows, axis=0)
    f["rect_offsets"].resize(n0 + rows + 1, axis=0)
    for key in RECT_KEYS:
        f[key].resize(r0 + rects, axis=0)
    return n0, r0


def _write_images(f: h5py.File, results: list) -> None:
    """Append the samples of processed images (``_process_image`` results, in order)."""
    for image_index, name, object_id, samples in results:
        n_rects = [len(s["rects"]) for s in samples]
        n0, r0 = _grow(f, len(samples), sum(n_rects))
        f["rect_offsets"][n0 + 1:] = r0 + np.cumsum(n_rects)
        for i, s in enumerate(samples):
            j = n0 + i
            f["rgb"][j], f["depth"][j], f["affine"][j] = s["rgb"], s["depth"], s["affine"]
            for key in ("q", "cos2", "sin2", "width", "force", "force_mask"):
                f[key][j] = s["maps"][key]
            f["image_index"][j], f["copy"][j], f["object_id"][j], f["name"][j] = image_index, s["copy"], object_id, name
            a, b = int(f["rect_offsets"][j]), int(f["rect_offsets"][j + 1])
            f["rects"][a:b], f["rect_volts"][a:b] = s["rects"], s["volts"]


def _join(chunks: list[Path], f: h5py.File) -> dict:
    """Copy the chunk files, in order, into the empty layout of ``f``; returns the ``COUNTS``
    summed over the chunks (a resumed build's chunks included).

    Image-sized datasets are stored one sample per HDF5 chunk in both files, so their rows are
    copied as the stored (compressed) bytes, without decoding and re-encoding them."""
    counts = dict.fromkeys(COUNTS, 0)
    for path in chunks:
        with h5py.File(path, "r") as c:
            rows, rects = len(c["rgb"]), len(c["rects"])
            n0, r0 = _grow(f, rows, rects)
            for key in ROW_KEYS:
                src, dst = c[key], f[key]
                if src.chunks is not None and src.chunks[0] == 1 and src.chunks[1:] == src.shape[1:]:
                    zeros = (0,) * (src.ndim - 1)
                    for i in range(rows):
                        mask, data = src.id.read_direct_chunk((i, *zeros))
                        dst.id.write_direct_chunk((n0 + i, *zeros), data, mask)
                else:
                    dst[n0:n0 + rows] = src[:]
            f["rect_offsets"][n0 + 1:] = r0 + c["rect_offsets"][1:]
            for key in RECT_KEYS:
                f[key][r0:] = c[key][:]
            for key in COUNTS:
                counts[key] += int(c.attrs[key])
    return counts


def _write_chunk(path: Path, settings: BuildSettings, results: list, counts: dict) -> None:
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            _create_layout(f, settings.output_size)
            _write_images(f, results)
            f.attrs.update(counts)


def _readable_chunk(path: Path) -> bool:
    try:
        with h5py.File(path, "r") as f:
            return all(key in f for key in ROW_KEYS) and all(key in f.attrs for key in COUNTS)
    except OSError:
        return False


def check_output_path(out) -> Path:
    """The dataset file to write: not a folder, in a folder that can be made and written. The
    build replaces an existing grasp dataset (``attrs["format"] == "tvgd-grasp"``), and refuses any
    other file there."""
    out = Path(out)
    check_output_file(out, ours=lambda p: is_hdf5_with(p, "format", "tvgd-grasp"), kind="a tvgd grasp dataset (HDF5)")
    check_writable(out.parent, "out")
    return out


def build_grasp_dataset(root, out, settings: BuildSettings = BuildSettings(), object_map=None,
                        workers: int | None = None, shard: str | None = None, progress: bool = True) -> Path:
    """Build ``out`` (HDF5) from the dataset at ``root``; returns the output path.

    Images are processed in parallel (``workers`` processes, default: all cores) and written in
    order, so the file is identical whatever the number of workers; a killed build resumes.
    """
    out = check_output_path(out)
    with build_lock(out, shard):                       # one build per file (and shard) at a time
        samples, loader = _find(settings, root)
        object_ids, object_note = object_ids_for(samples, settings.source, root, object_map)
        indices = list(range(len(samples)))[shard_slice(len(samples), shard)]
        root_path = str(Path(root).resolve())
        manifest = {"format_version": FORMAT_VERSION, "settings": settings.to_json(), "root": root_path,
                    "images": [samples[j].name for j in indices], "object_ids": [int(object_ids[j]) for j in indices],
                    "shard": shard or "0/1", "chunk_images": CHUNK_IMAGES}
        parts = out.with_name(out.name + ".parts")
        out.parent.mkdir(parents=True, exist_ok=True)
        resume_parts(parts, manifest)
        # images are numbered within the shard, so that splits of one file see 0..n-1
        chunk_of = [range(a, min(a + CHUNK_IMAGES, len(indices))) for a in range(0, len(indices), CHUNK_IMAGES)]
        chunk_files = [parts / f"chunk-{k:06d}.h5" for k in range(len(chunk_of))]
        discard_damaged(chunk_files, _readable_chunk)
        todo = [k for k, path in enumerate(chunk_files) if not path.is_file()]
        if len(todo) < len(chunk_files):
            log.info("resuming %s: %d of %d chunks done", parts, len(chunk_files) - len(todo), len(chunk_files))
        tasks = [(i, samples[indices[i]], loader, settings) for k in todo for i in chunk_of[k]]
        pending: dict[int, list] = {}
        counts: dict[int, dict] = {}
        results = ordered_map(_process_image, tasks, workers if len(tasks) >= POOL_MIN_IMAGES else 1,
                              desc=f"build {out.name}", unit="img", progress=progress, total=len(indices),
                              done=len(indices) - len(tasks))
        for image_index, name, nan_skipped, messages, samples_out, plane_failed in results:
            for m in messages:
                log.warning(m)
            k = image_index // CHUNK_IMAGES
            pending.setdefault(k, []).append((image_index, name, int(object_ids[indices[image_index]]), samples_out))
            chunk_counts = counts.setdefault(k, dict.fromkeys(COUNTS, 0))
            chunk_counts["nan_groups_skipped"] += nan_skipped
            chunk_counts["plane_fit_failures"] += plane_failed
            if len(pending[k]) == len(chunk_of[k]):
                _write_chunk(chunk_files[k], settings, pending.pop(k), counts.pop(k))
        # joined inside .parts (a killed join leaves its temporary there, cleaned on the next run),
        # then moved onto OUT in one rename
        joined = parts / "joined.h5"
        with atomic_path(joined) as tmp:
            with h5py.File(tmp, "w") as f:
                f.attrs.update(format=FORMAT, version=FORMAT_VERSION, settings=settings.to_json(), n_images=len(indices),
                               root=root_path, object_ids_from=object_note, shard=shard or "0/1")
                simulated = Path(root, "sim_settings.json")
                if simulated.is_file():      # a simulated source: its settings go with the data (families, seed stream)
                    f.attrs["simulation"] = simulated.read_text()
                _create_layout(f, settings.output_size)
                totals = _join(chunk_files, f)
                f.attrs["nan_groups_skipped"] = totals["nan_groups_skipped"]
                if settings.depth_input == "height":     # images where the table was not found in a crop
                    f.attrs["plane_fit_failures"] = totals["plane_fit_failures"]
                    if totals["plane_fit_failures"]:
                        log.warning("%s: the table was not found in %d of %d images (see the warnings)",
                                    out, totals["plane_fit_failures"], len(indices))
        os.replace(joined, out)
        shutil.rmtree(parts)
        log.info("wrote %s: %d images (%s)", out, len(indices), object_note)
        return out
