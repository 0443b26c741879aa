"""The grasp-stability dataset, simulated on the MuJoCo bench.

Six object presets mirror the source paper's objects (pear, nectarine, orange, plastic bottle,
egg, pop-top can). Each grasp draws a new object of its preset (size, mass, centre of mass,
friction and stiffness randomised, so the label does not follow from the preset), drops it at a
random pose, and grasps it across its narrowest horizontal side at one of five locations (the
centre, left / right along the object, higher / lower). The closing force is drawn log-uniformly
around that grasp's own minimal holding force (within ``force_spread`` times either way), so
about half the grasps hold.

Features: both pads' pressure maps (Pa, with sensor noise) when the grip has closed, before the
lift. Label: stable = the object is ``held`` through the lift and the shake; ``slipped`` and
``dropped`` are unstable. A grasp that collides on its way down is drawn again at a new pose.

Grasps are simulated in chunks, one process per core; each chunk is written atomically to
``OUT.parts/``, so an interrupted build resumes, and ``shard="i/n"`` builds a part of the chunks
(on another machine); the first run that finds every chunk joins them into ``OUT`` (HDF5).
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..io.errors import SettingsError, check_settings
from ..parallel import build_in_chunks
from ..sim.bench import PHYSICS_VERSION, Bench, BenchConfig, GripperConfig, PlacedObject, Scene
from ..sim.episodes import OUTCOMES, WorldGrasp, minimal_holding_force, run_grasp, static_holding_force
from ..sim.grasp_sampling import narrowest_side
from ..sim.objects import MATERIALS, Material, random_object
from ..sim.scenes import resting_quat
from .table import TactileTable

log = logging.getLogger(__name__)

# The paper's six objects. Fruit: soft, light to medium mass, fairly high friction; the egg is
# stiff and slippery; the bottle light and soft; the can rigid and slippery.
STABILITY_OBJECTS: dict[str, Material] = {
    "pear": Material("pear", 950, 0.6, 3e4, (0.75, 0.8, 0.25, 1), ("ellipsoid",), (0.03, 0.04)),
    "nectarine": Material("nectarine", 950, 0.7, 3.5e4, (0.85, 0.3, 0.2, 1), ("sphere",), (0.026, 0.032)),
    "orange": Material("orange", 900, 0.8, 5e4, (0.95, 0.55, 0.1, 1), ("sphere",), (0.032, 0.04)),
    "plastic_bottle": MATERIALS["plastic_bottle"],
    "egg": MATERIALS["egg"],
    "pop_top_can": MATERIALS["pop_top_can"],
}
# grasp locations: offsets along the object (across the pads) and up, as fractions of its half-extents
LOCATIONS = ((0.0, 0.0), (0.35, 0.0), (-0.35, 0.0), (0.0, 0.3), (0.0, -0.3))
CHUNK = 25            # grasps per task and per file in OUT.parts/
DATASET_VERSION = 2    # of the file layout and units: 2 = features in Pa (1 held kPa); a cache of another is rebuilt


@dataclass(frozen=True)
class StabilityDatasetSettings:
    objects: tuple = tuple(STABILITY_OBJECTS)
    grasps_per_object: int = 300
    force_spread: float = 2.5          # forces log-uniform in [f_min / spread, f_min * spread]
    force_tolerance: float = 0.05      # relative precision of each grasp's minimal holding force
    pressure_noise: float = 300.0      # Pa, std of the taxels' read-out noise
    pad_grid: tuple = (8, 8)
    seed: int = 0

    def __post_init__(self):
        unknown = [o for o in self.objects if o not in STABILITY_OBJECTS]
        if unknown or not self.objects:
            raise SettingsError(f"objects must be among {list(STABILITY_OBJECTS)}, got {list(self.objects)}")
        checks = [(self.grasps_per_object >= 1, "grasps_per_object", "at least 1"),
                  (self.force_spread > 1, "force_spread", "above 1"),
                  (0 < self.force_tolerance < 1, "force_tolerance", "in (0, 1)"),
                  (self.pressure_noise >= 0, "pressure_noise", "0 or more"),
                  (len(self.pad_grid) == 2 and min(self.pad_grid) >= 1, "pad_grid", "(rows, cols) of at least 1")]
        check_settings(self, checks)

    @property
    def n_grasps(self) -> int:
        return len(self.objects) * self.grasps_per_object

    def bench_config(self) -> BenchConfig:
        return BenchConfig(gripper=GripperConfig(pad_grid=tuple(self.pad_grid)))


def taxel_readings(pressure: np.ndarray, rng: np.random.Generator | None, noise: float) -> np.ndarray:
    """What the pads' arrays read: the pressure maps (Pa) with read-out noise of std ``noise`` Pa,
    never below 0. The dataset's features and the closed loop's both come from here."""
    pa = np.asarray(pressure, dtype=np.float64)
    if rng is not None and noise > 0:
        pa = pa + rng.normal(0, noise, pa.shape)
    return np.maximum(pa, 0)


def feature_names(pad_grid) -> list[str]:
    rows, cols = pad_grid
    return [f"{pad}_r{r}_c{c}" for pad in ("left", "right") for r in range(rows) for c in range(cols)]


def trial_bench(rng: np.random.Generator, material: Material, config: BenchConfig) -> Bench:
    """A fresh object of ``material`` dropped near the table centre at a random yaw."""
    obj = random_object(rng, material)
    placed = PlacedObject(obj, tuple(float(v) for v in rng.uniform(-0.02, 0.02, 2)),
                          tuple(float(q) for q in resting_quat(obj, rng.uniform(-np.pi, np.pi))))
    return Bench(Scene((placed,)), config)


def trial_grasp(bench: Bench, location: int, rng: np.random.Generator | None = None) -> WorldGrasp | None:
    """A top-down grasp across the settled object's narrowest horizontal side at ``LOCATIONS[location]``
    (None when the object is wider than the gripper opens in every direction)."""
    g = bench.config.gripper
    side = narrowest_side(bench, 0)
    if side.width + 0.01 > g.widest_grasp_opening:
        return None
    pos, along, half_along = side.position, side.along, side.half_length
    half_up = bench.object_top(0) - pos[2]
    f_along, f_up = LOCATIONS[location]
    jitter = rng.normal(0, 0.002, 2) if rng is not None else np.zeros(2)
    xy = pos[:2] + along * (f_along * half_along + jitter[0])
    lowest = g.lowest_grasp_height                    # the fingertips stay above the table
    z = float(np.clip(pos[2] + f_up * half_up + jitter[1], lowest, max(lowest, bench.object_top(0) - 0.004)))
    return WorldGrasp(float(xy[0]), float(xy[1]), z, side.yaw, float(side.width + 0.01))


def simulate_grasp(s: StabilityDatasetSettings, index: int) -> dict | None:
    """Grasp number ``index``: object ``index // grasps_per_object``, location ``index % 5``."""
    name = s.objects[index // s.grasps_per_object]
    rng = np.random.default_rng([s.seed, index])
    config = s.bench_config()
    location = index % len(LOCATIONS)
    for _ in range(5):                  # a pose the gripper cannot grasp cleanly is drawn again
        bench = trial_bench(rng, STABILITY_OBJECTS[name], config)
        grasp = trial_grasp(bench, location, rng)
        if grasp is None:
            continue
        f_min = minimal_holding_force(bench, grasp, s.force_tolerance, object_index=0)
        low = f_min if f_min is not None else static_holding_force(bench, 0)
        force = float(np.clip(low * s.force_spread ** rng.uniform(-1, 1), 0.02, config.gripper.max_force))
        rec = run_grasp(bench, grasp, force=force, object_index=0, record=False)
        if rec.outcome == "collided" or rec.grip_pressure is None:
            continue
        o = bench.scene.objects[0].obj
        return {"features": taxel_readings(rec.grip_pressure, rng, s.pressure_noise).astype(np.float32), "stable": rec.outcome == "held",
                "outcome": OUTCOMES.index(rec.outcome), "object": name, "location": location, "force": force,
                "minimal_force": np.nan if f_min is None else f_min, "grip_force": rec.grip_force,
                "mass": o.mass, "friction": o.friction, "stiffness": o.stiffness}
    return None


_FIELDS = ("features", "stable", "outcome", "location", "force", "minimal_force", "grip_force", "mass",
           "friction", "stiffness")


def _simulate_chunk(task) -> int:
    path, settings, indices = task
    s = StabilityDatasetSettings(**{k: v for k, v in settings.items() if k not in ("physics_version", "dataset_version")})
    rows = [(i, r) for i in indices if (r := simulate_grasp(s, i)) is not None]
    arrays = {k: np.array([r[k] for _, r in rows]) for k in _FIELDS}
    arrays["object"] = np.array([r["object"] for _, r in rows], dtype="U32")
    arrays["index"] = np.array([i for i, _ in rows], dtype=np.int64)
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(tmp, **arrays)
    return len(rows)


def default_dataset_path(cache_dir, s: StabilityDatasetSettings) -> Path:
    """Where the experiments cache the dataset of these settings; the name carries the bench's
    physics version, so data labelled under older physics is not reused."""
    return Path(cache_dir) / (f"stability_{len(s.objects)}x{s.grasps_per_object}_s{s.seed}_p{PHYSICS_VERSION}"
                              f"_v{DATASET_VERSION}.h5")


def build_stability_dataset(out, settings: StabilityDatasetSettings = StabilityDatasetSettings(),
                            workers: int | None = None, shard: str | None = None, progress: bool = True) -> Path | None:
    """Simulate (or resume) the dataset; returns ``out`` once every chunk is there and joined, or
    None when other shards are still missing."""
    wanted = {**asdict(settings), "physics_version": PHYSICS_VERSION, "dataset_version": DATASET_VERSION}
    return build_in_chunks(out, wanted, settings.n_grasps, CHUNK, _simulate_chunk,
                           lambda paths, path: _join(paths, path, settings), workers, shard, progress)


def _join(paths: list[Path], out: Path, s: StabilityDatasetSettings) -> None:
    import h5py
    loaded = [np.load(p, allow_pickle=False) for p in paths]
    data = {k: np.concatenate([chunk[k] for chunk in loaded]) for k in _FIELDS + ("object", "index")}
    with atomic_path(out, suffix=".h5") as tmp, h5py.File(tmp, "w") as f:
        f.create_dataset("features", data=data["features"], compression="gzip", shuffle=True)
        f.create_dataset("stable", data=data["stable"].astype(np.int8))
        f.create_dataset("object", data=data["object"].astype(object), dtype=h5py.string_dtype())
        for k in ("outcome", "location", "index"):
            f.create_dataset(k, data=data[k])
        for k in ("force", "minimal_force", "grip_force", "mass", "friction", "stiffness"):
            f.create_dataset(k, data=data[k].astype(np.float32))
        f.attrs["settings"] = json.dumps({**asdict(s), "physics_version": PHYSICS_VERSION,
                                          "dataset_version": DATASET_VERSION})
        f.attrs["feature_names"] = json.dumps(feature_names(s.pad_grid))
        f.attrs["outcomes"] = json.dumps(list(OUTCOMES))
        f.attrs["units"] = "features: Pa per taxel, (grasp, pad left/right, row, col); forces N; mass kg"


def dataset_summary(table: TactileTable, path) -> dict:
    """Grasps, label balance and outcomes per object."""
    import h5py
    with h5py.File(path, "r") as f:
        outcomes = f["outcome"][()]
        over = f["force"][()] / f["minimal_force"][()]
    out = {"grasps": len(table), "stable_fraction": float(table.stable.mean()), "objects": {}}
    for g in table.group_names:
        m = table.groups == g
        out["objects"][g] = {"grasps": int(m.sum()), "stable_fraction": float(table.stable[m].mean()),
                             **{n: int((outcomes[m] == k).sum()) for k, n in enumerate(OUTCOMES[:3])},
                             "force_over_minimal_median": float(np.nanmedian(over[m]))}
    return out
