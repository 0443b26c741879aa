"""The best-height dataset, simulated on the MuJoCo bench.

Each scene holds one object (``tvgd.height.objects``) at a random pose under a random light. The
camera's RGB-D image is rendered (depth with sensor noise; a clear object is read in patches,
``transparent_seen`` of its pixels, and the camera sees the table through the rest),
and top-down grasp candidates (x, y, theta) come from the bench's ground truth: across the
object's narrowest horizontal side, at offsets along it, with angle noise. For each candidate:

1. the initial height z_i from the depth image (``patches.initial_height``);
2. the grasp is executed at the 5 heights z_i + ``offsets`` (+2 ... -2 cm): close with the fixed
   grip force, read both pads' optical tactile images once the grip has closed, lift, shake;
3. the contact area epsilon of each pad (``tvgd.tactile.ContactArea``: the fitted ellipse's area,
   0 without one); the label (``height_label``): by default the epsilon-weighted best of the
   heights that held, ``label="argmax"`` the paper's largest epsilon whatever the outcome
   (candidates without one are kept, with ``best = -1`` and a NaN target, but not learnt from);
4. the grasp's 7-channel image patch (``patches.grasp_patch``) and the target z_c - z_i.

With ``sweep=False`` no grasp is tried: the file holds the patches only (the patch VAE's data).

Every height's outcome is kept, so the same file serves the epsilon validation study. Scenes are
simulated in chunks, one process per core, resumable and shardable (``tvgd.parallel.build_in_chunks``);
the chunks are joined into one HDF5 file.
"""

from __future__ import annotations

import inspect
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..io.errors import DataFormatError, SettingsError, check_settings
from ..parallel import build_in_chunks
from ..sim.bench import PHYSICS_VERSION, Bench, BenchConfig, CameraConfig, GripperConfig
from ..sim.depth_noise import DepthNoise
from ..sim.episodes import OUTCOMES, Outcome, WorldGrasp, height_sweep
from ..sim.grasp_sampling import narrowest_side, support_width
from ..sim.render import clear_mask, process_renderer
from ..sim.scenes import random_scene
from ..tactile.contact import CONTACT_AREA_VERSION, ContactArea
from ..tactile.optical import background_image
from .objects import ALL_OBJECTS, DIFFICULT_OBJECTS, OBJECTS_VERSION, TRAINING_OBJECTS, height_object
from .patches import PATCH_CHANNELS, ImageGrasp, grasp_patch, initial_height

CHUNK = 4             # scenes per task and per file in OUT.parts/
CANDIDATES = ("ground_truth", "planner")
NOT_TRIED = -1        # the outcome of a height that a patches-only dataset did not grasp at
TACTILE_SIZE = (240, 320)


@dataclass(frozen=True)
class HeightDatasetSettings:
    objects: tuple = tuple(TRAINING_OBJECTS) + tuple(DIFFICULT_OBJECTS)
    n_scenes: int = 200
    candidates_per_scene: int = 4
    offsets: tuple = (0.02, 0.01, 0.0, -0.01, -0.02)   # heights tried around z_i (m)
    grip_force: float = 5.0            # N per finger, the gripper's fixed force
    grasp_depth: float = 0.0325        # heuristic: the pads' centre this far below the strip's highest point (calibrated)
    clearance: float = 0.012           # heuristic: the fingertips at least this far above the table
    depth_noise: float = 0.0008        # std of the depth camera's noise (m)
    transparent_seen: float = 0.5      # share of a clear object's pixels the depth camera reads (the rest: the table)
    image_size: tuple = (336, 336)
    patch_size: int = 32               # patch pixels per side
    patch_metres: float = 0.08         # the patch's side on the table (m)
    pad_grid: tuple = (16, 16)         # taxels of each pad: the optical image is made from them
    contact_area: dict = field(default_factory=lambda: {"relative": 0.15})  # ContactArea parameters
    label: str = "held"                # the best height: "held" (heights that held) or "argmax" (height_label)
    sweep: bool = True                 # False: patches only, no grasps (the patch VAE's training data)
    candidates: str = "ground_truth"   # or "planner": the best grasps of the trained network at ckpt_path
    ckpt_path: str | None = None       # a grasp network's checkpoint, for candidates="planner"
    seed: int = 0

    def __post_init__(self):
        unknown = [o for o in self.objects if o not in ALL_OBJECTS]
        if unknown or not self.objects:
            raise SettingsError(f"objects must be among {sorted(ALL_OBJECTS)}, got {list(self.objects)}")
        checks = [(self.n_scenes >= 1, "n_scenes", "at least 1"),
                  (self.candidates_per_scene >= 1, "candidates_per_scene", "at least 1"),
                  (len(self.offsets) >= 2, "offsets", "at least two heights"),
                  (len(set(self.offsets)) == len(self.offsets) and all(abs(o) <= 0.1 for o in self.offsets),
                   "offsets", "distinct heights within +-0.1 m of the heuristic's (they are metres)"),
                  (0 < self.grip_force <= GripperConfig().max_force, "grip_force",
                   f"in (0, {GripperConfig().max_force:g}] N"),
                  (self.clearance >= 0, "clearance", "0 or more"),
                  (self.depth_noise >= 0, "depth_noise", "0 or more (metres)"),
                  (0 <= self.transparent_seen <= 1, "transparent_seen", "a share in [0, 1]"),
                  (self.patch_size >= 8 and self.patch_metres > 0, "patch_size", "at least 8 (and patch_metres > 0)"),
                  (self.label in LABELS, "label", f"one of {LABELS}"),
                  (self.candidates in CANDIDATES, "candidates", f"one of {CANDIDATES}"),
                  (self.candidates != "planner" or bool(self.ckpt_path), "ckpt_path",
                   "a grasp network's checkpoint when candidates is 'planner'")]
        check_settings(self, checks)
        if self.candidates == "planner" and not Path(self.ckpt_path).is_file():
            raise SettingsError(f"ckpt_path {self.ckpt_path}: no such checkpoint (train a grasp network with "
                                "python train.py +experiment=ggcnn)")
        allowed = set(inspect.signature(ContactArea).parameters) - {"base", "strict"}
        if not isinstance(self.contact_area, dict) or set(self.contact_area) - allowed:
            raise SettingsError(f"contact_area must map ContactArea parameters ({', '.join(sorted(allowed))}) to "
                                f"values, got {self.contact_area!r}")

    def bench_config(self) -> BenchConfig:
        return BenchConfig(gripper=GripperConfig(pad_grid=tuple(self.pad_grid)),
                           camera=CameraConfig(image_size=tuple(self.image_size)))

    def lowest(self) -> float:
        """The heuristic's lowest grasp height: the pads' centre with the fingertips at the clearance."""
        return GripperConfig().pad_size[0] / 2 + self.clearance


def height_map(depth: np.ndarray, camera: CameraConfig) -> np.ndarray:
    """Height above the table (m) of what each pixel sees, for the bench's top-down camera."""
    return (camera.height - np.asarray(depth, dtype=np.float64)).astype(np.float32)


def image_grasp(bench: Bench, grasp: WorldGrasp) -> ImageGrasp:
    """The world grasp as the camera sees it (sizes at the table's height)."""
    cam = bench.config.camera
    a, b = cam.project([[grasp.x, grasp.y, 0.0], [grasp.x + np.cos(grasp.yaw) * 0.01,
                                                   grasp.y + np.sin(grasp.yaw) * 0.01, 0.0]])
    return ImageGrasp((float(a[0]), float(a[1])), float(np.arctan2(b[1] - a[1], b[0] - a[0])),
                      cam.metres_to_pixels(grasp.opening, 0.0),
                      cam.metres_to_pixels(bench.config.gripper.pad_size[1], 0.0))


def candidate_grasps(bench: Bench, rng: np.random.Generator, n: int) -> list[WorldGrasp]:
    """Ground-truth top-down candidates for object 0: across its narrowest horizontal side, at
    random offsets along it and with angle noise (z is left at 0: the heuristic sets it)."""
    g = bench.config.gripper
    side = narrowest_side(bench, 0)
    pos, base_yaw, along, half_along = side.position, side.yaw, side.along, side.half_length
    out = []
    for _ in range(n):
        yaw = base_yaw + rng.normal(0, np.deg2rad(8))
        direction = np.array([np.cos(yaw), np.sin(yaw)])
        xy = pos[:2] + along * rng.uniform(-0.4, 0.4) * half_along + rng.normal(0, 0.002, 2)
        opening = float(min(support_width(bench, 0, direction) + 0.01, g.widest_grasp_opening))
        out.append(WorldGrasp(float(xy[0]), float(xy[1]), 0.0, float(np.arctan2(direction[1], direction[0])), opening))
    return out


def world_grasp(bench: Bench, grasp) -> WorldGrasp:
    """An image grasp (``tvgd.grasp.Grasp``: centre, angle, opening in pixels) on the table plane:
    its centre and the ends of its opening back-projected to z = 0 (the heuristic sets z)."""
    cam = bench.config.camera
    pose, k_inv = cam.camera_to_world, np.linalg.inv(cam.intrinsics)
    u, v = grasp.center
    half = np.array([np.cos(grasp.angle), -np.sin(grasp.angle)]) * grasp.opening / 2   # (column, row)
    points = []
    for uv in (np.array([u, v]), np.array([u, v]) - half, np.array([u, v]) + half):
        ray = pose[:3, :3] @ (k_inv @ np.array([uv[0], uv[1], 1.0]))
        points.append(pose[:3, 3] - pose[2, 3] / ray[2] * ray)
    centre, a, b = points
    opening = float(np.clip(np.linalg.norm(b - a), 0.01, bench.config.gripper.widest_grasp_opening))
    return WorldGrasp(float(centre[0]), float(centre[1]), 0.0, float(np.arctan2(b[1] - a[1], b[0] - a[0])), opening)


_PLANNERS: dict = {}


def planner_candidates(bench: Bench, rgb: np.ndarray, height_map: np.ndarray, ckpt_path: str, n: int) -> list[WorldGrasp]:
    """The trained network's ``n`` best grasps in the camera's image, as world grasps (one
    planner per process and checkpoint)."""
    import torch

    from ..planning import GraspPlanner
    if ckpt_path not in _PLANNERS:
        torch.set_num_threads(1)
        _PLANNERS[ckpt_path] = GraspPlanner.from_checkpoint(ckpt_path, device="cpu")
    depth = (bench.config.camera.height - np.asarray(height_map, dtype=np.float64)).astype(np.float32)
    return [world_grasp(bench, g) for g in _PLANNERS[ckpt_path].plan(rgb, depth, n_grasps=n)]


def scene_candidates(bench: Bench, rng: np.random.Generator, rgb, height_map, s: HeightDatasetSettings):
    """The scene's top-down candidates: the bench's ground truth or the trained network's."""
    if s.candidates == "planner":
        return planner_candidates(bench, rgb, height_map, str(s.ckpt_path), s.candidates_per_scene)
    return candidate_grasps(bench, rng, s.candidates_per_scene)


def make_scene(s: HeightDatasetSettings, index: int):
    """Scene ``index``: object ``objects[index % len(objects)]`` (every object equally often)."""
    rng = np.random.default_rng([s.seed, index])
    name = s.objects[index % len(s.objects)]
    return random_scene(rng, objects=[height_object(rng, name)]), rng, name


def contact_area(s: HeightDatasetSettings) -> ContactArea:
    """The contact-area measurement of the bench's synthesised tactile images, with the settings'."""
    return ContactArea((background_image(TACTILE_SIZE) * 255).astype(np.uint8), **s.contact_area)


def contact_areas(bench: Bench, pressure: np.ndarray | None, area: ContactArea) -> np.ndarray:
    """Epsilon of each pad: the contact ellipse's area in tactile-image pixels, 0 without one."""
    if pressure is None:
        return np.zeros(2)
    found = [area(img) for img in bench.optical_images(TACTILE_SIZE, pressure=pressure)]
    return np.array([0.0 if e is None else e.area for e in found])


def try_heights(bench: Bench, grasp: WorldGrasp, heights, s: HeightDatasetSettings, area: ContactArea) -> dict:
    """The grasp executed at each height: outcome index and both pads' epsilon."""
    records = height_sweep(bench, grasp, heights, force=s.grip_force, object_index=0, record=False)
    return {"outcome": np.array([OUTCOMES.index(rec.outcome) for rec in records], dtype=np.int8),
            "epsilon": np.array([contact_areas(bench, rec.grip_pressure, area) for rec in records], dtype=np.float32)}


def best_height(epsilon: np.ndarray) -> int:
    """Index of the height with the largest combined epsilon (both pads), -1 when none touched."""
    total = np.asarray(epsilon).sum(axis=-1)
    return int(np.argmax(total)) if total.max() > 0 else -1


LABELS = ("held", "argmax")
NEAR_BEST = 0.9        # "held" label: heights whose epsilon is within 10% of the best one's share the label


def height_label(offsets, outcome, epsilon, method: str = "held") -> tuple[int, float]:
    """(index of the best height, the correction z_c - z_i in m) of one swept candidate; (-1, NaN)
    when it has none.

    ``argmax`` (the source paper's): the height with the largest combined epsilon, whatever its
    outcome. ``held``: only heights whose grasp held the object through the lift and the shake
    count. The best of them is the one with the largest epsilon, and the label is the
    epsilon-weighted mean of the run of held heights around it whose epsilon is within 10% of the
    best's. A pad flat on a face gives about the same epsilon over a range of heights, and a
    parabola through such a flat top has next to no curvature, so its peak lands anywhere; the
    weighted mean moves smoothly with the epsilons, turns a toss-up between two heights into their
    midpoint and never leaves the heights that held. Held heights without any ellipse weigh alike."""
    if method not in LABELS:
        raise SettingsError(f"label must be one of {LABELS}, got {method!r}")
    offsets, total = np.asarray(offsets, dtype=np.float64), np.asarray(epsilon, dtype=np.float64).sum(axis=-1)
    if method == "argmax":
        best = best_height(epsilon)
        return best, (float(offsets[best]) if best >= 0 else float("nan"))
    run = best_run(offsets, outcome, epsilon)
    if run is None:
        return -1, float("nan")
    best, members = run
    weights = total[members] if total[best] > 0 else np.ones(len(members))
    return best, float(np.average(offsets[members], weights=weights))


def best_run(offsets, outcome, epsilon) -> tuple[int, np.ndarray] | None:
    """(index of the held height with the largest epsilon, indices of the run of neighbouring held
    heights whose epsilon is within 10% of it, that one included) of one swept candidate; None
    when no height held. These are the heights the ``held`` label averages."""
    offsets, total = np.asarray(offsets, dtype=np.float64), np.asarray(epsilon, dtype=np.float64).sum(axis=-1)
    ok = np.asarray(outcome) == OUTCOMES.index(Outcome.HELD)
    if not ok.any():
        return None
    order = np.argsort(-offsets)                       # the heights from the highest down
    ok, score = ok[order], total[order]
    best = int(np.argmax(np.where(ok, score, -1.0)))
    near = lambda k: ok[k] and score[k] >= NEAR_BEST * score[best]   # noqa: E731
    lo = hi = best
    while lo > 0 and near(lo - 1):
        lo -= 1
    while hi < len(ok) - 1 and near(hi + 1):
        hi += 1
    return int(order[best]), order[lo:hi + 1]


def observe(bench: Bench, s: HeightDatasetSettings, rng: np.random.Generator):
    """The camera's view: RGB and the height map (with depth noise; clear objects read in patches)."""
    rgb, depth, surface = process_renderer(s.image_size).render_clear(bench)
    camera = DepthNoise(sigma=s.depth_noise, transparent_seen=s.transparent_seen)
    depth = camera.apply(depth, bench.config.camera.intrinsics[0, 0], rng, transparent=clear_mask(depth, surface),
                         surface=surface)
    return rgb, height_map(depth, bench.config.camera)


def heuristic_and_patch(bench: Bench, rgb, heights_map, grasp: WorldGrasp, s: HeightDatasetSettings):
    """z_i and the 7-channel patch of a candidate."""
    cam = bench.config.camera
    ig = image_grasp(bench, grasp)
    z_i = initial_height(heights_map, ig, s.grasp_depth, s.lowest())
    crop = cam.metres_to_pixels(s.patch_metres, 0.0)
    patch = grasp_patch(rgb, heights_map, ig, crop, 1.0 / cam.metres_to_pixels(1.0, 0.0), s.patch_size)
    return z_i, patch


def simulate_scene(s: HeightDatasetSettings, index: int) -> list[dict]:
    """Every candidate of scene ``index``, swept over the heights."""
    scene, rng, name = make_scene(s, index)
    bench = Bench(scene, s.bench_config())
    rgb, hmap = observe(bench, s, rng)
    area = contact_area(s)
    top = bench.object_top(0)             # of the settled object, before any grasp moves it
    rows = []
    for grasp in scene_candidates(bench, rng, rgb, hmap, s):
        z_i, patch = heuristic_and_patch(bench, rgb, hmap, grasp, s)
        heights = z_i + np.asarray(s.offsets)
        if s.sweep:
            swept = try_heights(bench, grasp, heights, s, area)
        else:                              # patches only (the VAE's data): no height is tried
            swept = {"outcome": np.full(len(heights), NOT_TRIED, np.int8),
                     "epsilon": np.zeros((len(heights), 2), np.float32)}
        best, target = height_label(s.offsets, swept["outcome"], swept["epsilon"], s.label)
        rows.append({"patch": patch.astype(np.float16), "z_initial": z_i, "heights": heights.astype(np.float32),
                     **swept, "best": best, "target": np.float32(target),
                     "object": name, "scene": index, "grasp": np.array([grasp.x, grasp.y, grasp.yaw, grasp.opening],
                                                                        dtype=np.float32),
                     "object_top": top})
    return rows


_FIELDS = ("patch", "z_initial", "heights", "outcome", "epsilon", "best", "target", "scene", "grasp", "object_top")


def _simulate_chunk(task) -> int:
    path, settings, indices = task
    s = settings_from_dict(settings)
    rows = [r for i in indices for r in simulate_scene(s, i)]
    arrays = {k: np.array([r[k] for r in rows]) for k in _FIELDS}
    arrays["object"] = np.array([r["object"] for r in rows], dtype="U32")
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(tmp, **arrays)
    return len(rows)


def settings_from_dict(d: dict) -> HeightDatasetSettings:
    d = {k: v for k, v in d.items() if k not in ("physics_version", "contact_area_version", "objects_version")}
    return HeightDatasetSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def _recorded(s: HeightDatasetSettings) -> dict:
    return json.loads(json.dumps({**asdict(s), "physics_version": PHYSICS_VERSION,
                                  "contact_area_version": CONTACT_AREA_VERSION, "objects_version": OBJECTS_VERSION}))


def build_height_dataset(out, settings: HeightDatasetSettings = HeightDatasetSettings(), workers: int | None = None,
                         shard: str | None = None, progress: bool = True) -> Path | None:
    """Simulate (or resume) the dataset into ``out`` (HDF5); None while other shards are missing."""
    return build_in_chunks(out, _recorded(settings), settings.n_scenes, CHUNK, _simulate_chunk,
                           lambda paths, path: _join(paths, path, settings), workers, shard, progress)


def _join(paths: list[Path], out: Path, s: HeightDatasetSettings) -> None:
    import h5py
    loaded = [np.load(p, allow_pickle=False) for p in paths]
    data = {k: np.concatenate([c[k] for c in loaded]) for k in _FIELDS + ("object",)}
    with atomic_path(out, suffix=".h5") as tmp, h5py.File(tmp, "w") as f:
        f.create_dataset("patch", data=data["patch"], compression="gzip", shuffle=True, chunks=True)
        f.create_dataset("object", data=data["object"].astype(object), dtype=h5py.string_dtype())
        for k in _FIELDS[1:]:
            f.create_dataset(k, data=data[k])
        f.attrs["settings"] = json.dumps(_recorded(s))
        f.attrs["patch_channels"] = json.dumps(list(PATCH_CHANNELS))
        f.attrs["outcomes"] = json.dumps(list(OUTCOMES))
        f.attrs["units"] = ("heights, z_initial, target, object_top: m above the table; epsilon: tactile-image "
                            "pixels, (grasp, height, pad); grasp: x, y (m), yaw (rad), opening (m)")


@dataclass
class HeightDataset:
    """A height dataset in memory (``load_height_dataset``)."""

    patch: np.ndarray          # (N, 7, P, P) float32
    z_initial: np.ndarray
    heights: np.ndarray        # (N, H)
    outcome: np.ndarray        # (N, H) indices into OUTCOMES
    epsilon: np.ndarray        # (N, H, 2)
    best: np.ndarray           # (N,) -1: no height touched
    target: np.ndarray         # (N,) z_c - z_i (m), NaN when best is -1
    object: np.ndarray         # (N,) object names
    scene: np.ndarray
    settings: dict

    def __len__(self) -> int:
        return len(self.best)


def load_height_dataset(path, label: str | None = None) -> HeightDataset:
    """Read a file written by ``build_height_dataset``; a file of another kind is refused by name.
    With ``label`` ("held" or "argmax"), ``best`` and ``target`` are recomputed from the stored
    outcomes and epsilons by that rule (``height_label``), whichever rule the file was built with."""
    import h5py
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such height dataset (build one with data_tools/build_height_dataset.py)")
    with h5py.File(path, "r") as f:
        missing = [k for k in _FIELDS + ("object",) if k not in f]
        if missing:
            raise DataFormatError(path, f"not a height dataset: missing {missing}")
        patch = f["patch"]
        if patch.ndim != 4 or patch.shape[1] != len(PATCH_CHANNELS):
            raise DataFormatError(path, f"patch must be (N, {len(PATCH_CHANNELS)}, P, P), got {patch.shape}")
        d = {k: f[k][()] for k in _FIELDS}
        names = np.array([o.decode() if isinstance(o, bytes) else str(o) for o in f["object"][()]])
        settings = json.loads(f.attrs.get("settings", "{}"))
    if label is not None and label != settings.get("label", "argmax"):
        offsets = settings.get("offsets") or (d["heights"][0] - d["z_initial"][0]).tolist()
        labelled = [height_label(offsets, o, e, label) for o, e in zip(d["outcome"], d["epsilon"])]
        d["best"] = np.array([b for b, _ in labelled], dtype=d["best"].dtype)
        d["target"] = np.array([t for _, t in labelled], dtype=np.float32)
        settings = {**settings, "label": label}
    return HeightDataset(patch=d["patch"].astype(np.float32), z_initial=d["z_initial"], heights=d["heights"],
                         outcome=d["outcome"], epsilon=d["epsilon"], best=d["best"], target=d["target"], object=names,
                         scene=d["scene"], settings=settings)
