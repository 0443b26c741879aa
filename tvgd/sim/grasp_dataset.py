"""The simulated, tactile-augmented Cornell-format grasp dataset.

Per scene the camera image is rendered, candidate grasps are sampled around each object and
executed on the bench. Grasps that lift the object and keep it through the shake are positive
rectangles; grasps that drop it, or hit the table or an object on the way down, are negatives.
Each positive carries the two fingertip voltages measured (through the FSR model U = k F + b)
while holding the object at its minimal holding force (found to ``force_tolerance``) times
``safety_factor``: the label is measured, not assigned. Every grasp runs the fingertip force loop
to a set-point, the controller the force-control experiment executes, so a label is a set-point
that gripper can be given as it is. People grip at about 1.2-2x the force at
which an object would slip (Johansson & Westling 1984), and the TVGD labels are the forces people
used, so the default factor is 1.5; the minimal force and its bracket are kept beside the label.

Objects are drawn from material families (``tvgd.sim.families``): their look shows what they
are made of and their mass is volume x density, so the label force follows from what the image
shows, as it does for real objects.

Layout written under ``out`` (readable by ``tvgd.io.cornell`` unchanged)::

    01/pcd0100r.png  01/pcd0100d.tiff  01/pcd0100cpos.txt  01/pcd0100cneg.txt
    01/tactile/pcd0100cpos_force.txt
    meta/pcd0100.json      objects (family, volume, mass, ...), camera, every executed grasp and
                           its outcome, the force tolerance and safety factor (written last)
    object_ids.txt         image number -> object-set id, for object-wise splits

Scenes come in object sets: the same objects in ``views_per_set`` different arrangements, as
Cornell photographs each object in several poses. A scene whose meta file exists is done, so an
interrupted build resumes where it stopped; each scene is seeded by its index, so running again
with a larger ``n_scenes`` grows the dataset (the scenes built stay as they are).
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ..grasp import GraspRectangles, angle_difference, wrap_angle
from ..io._text import read_utf8
from ..io.atomic import remove_stale_temporaries, write_text_atomic
from ..io.cornell import write_cornell_sample
from ..io.errors import DataFormatError, SettingsError, check_settings
from ..io.lock import build_lock
from ..parallel import check_output_folder, ordered_map, shard_slice
from ..tactile import FSRModel
from .assets import describe_skipped, load_mesh_library, random_family_mesh_object
from .appearance import AppearanceRandomisation, draw_exposure, expose, jitter_camera, random_appearance
from .bench import PHYSICS_VERSION, Bench, BenchConfig, CameraConfig, GripperConfig, quat_to_matrix
from .antipodal import antipodal_check
from .depth_noise import DepthNoise
from .episodes import OUTCOMES, EpisodeSettings, WorldGrasp, holding_force_bracket, run_grasp
from .grasp_sampling import narrowest_side, support_width
from .families import FAMILIES, SEED_STREAMS, family_object, long_family_object, object_volume
from .procedural import procedural_family_object
from .render import process_renderer
from .scenes import random_scene
from .stereo import StereoDepth

log = logging.getLogger(__name__)

# what the labels mean: 2 = material families, labels at safety_factor x the minimal holding force;
# 3 = that force searched and measured with the fingertip force loop (set-points), as the trials run it
SIM_DATASET_VERSION = 3
NEGATIVE_OUTCOMES = ("dropped", "collided")      # a grasp that failed: a negative rectangle
LABEL_POSITIVES = ("held", "narrow_side")
LABEL_RULES = ("force", "antipodal")
DEPTH_CAMERAS = ("noise", "stereo")
LABELLER_ANGLE = np.deg2rad(30)    # how far from across the narrow side a drawn grasp may point (the IoU test's tolerance)


@dataclass(frozen=True)
class SimDatasetSettings:
    n_scenes: int = 32
    seed: int = 0
    views_per_set: int = 2             # scenes per object set (same objects, new arrangement)
    objects_per_scene: tuple = (1, 4)
    candidates_per_object: int = 6
    test_force: float = 20.0           # force limit of the first try of each candidate, N
    safety_factor: float = 1.5         # the label is measured at (minimal holding force) x this factor
    force_tolerance: float = 0.02      # relative precision of the minimal holding force
    grasp_depth: float = 0.015         # grasp point at most this far below the object's top, m
    # how much wider than the object the gripper opens (m, drawn per candidate in [lo, hi]): Cornell's
    # labellers draw openings of about twice the object's width
    opening_beyond_object: tuple = (0.02, 0.06)
    voltage_noise: float = 0.01        # std of the FSR read-out noise, V
    camera: CameraConfig = field(default_factory=CameraConfig)        # or a preset: camera_preset("cornell")
    depth_noise: DepthNoise = field(default_factory=DepthNoise)       # or STRUCTURED_LIGHT
    # how the depth image is made: "noise" = the rendered depth with depth_noise's errors added;
    # "stereo" = measured by the simulated structured-light camera (tvgd.sim.stereo), with ``stereo``
    depth_camera: str = "noise"
    stereo: StereoDepth = field(default_factory=StereoDepth)
    appearance: AppearanceRandomisation = field(default_factory=AppearanceRandomisation)
    pad_grid: tuple = (8, 8)
    fsr_k: float = -0.126
    fsr_b: float = 5.084
    exclude_families: tuple = ()       # material families never drawn (e.g. FORCE_TEST_FAMILIES: unseen materials)
    mesh_library: str | None = None    # a converted mesh library (tvgd.sim.assets) to draw objects from
    mesh_objects: float = 0.0          # share of the objects that are library meshes (with a family's physics)
    # share of the objects made long and low (tvgd.sim.families.long_family_object), as most of Cornell's are
    long_objects: float = 0.0
    # share of the objects made by tvgd.sim.procedural (extrusions, tori, bent, hollow and composed
    # shapes), among those neither library meshes nor long ones (the shares apply in that order)
    procedural_objects: float = 0.0
    # how grasps are labelled: "force" = each executed with the force loop and its minimal holding force
    # searched (positives carry force labels); "antipodal" = the ray-cast rule of tvgd.sim.antipodal, a
    # share ``verify_share`` of the candidates executed on the bench instead (grasp-only labels, far cheaper)
    label_rule: str = "force"
    verify_share: float = 0.1
    # the labelled rectangles' size across the opening, m: None = the pads' width (the footprint the
    # gripper covers); Cornell's labellers draw rectangles about 5 cm across, whatever the gripper
    label_jaw: float | None = None
    # which held grasps become positive rectangles: "held" = every one; "narrow_side" = as Cornell's
    # labellers draw them, one way per object: the holds within LABELLER_ANGLE of across its narrow
    # side (the others are left unlabelled, neither positive nor negative)
    label_positives: str = "held"
    stream: str = "train"              # seed stream (tvgd.sim.families.SEED_STREAMS); the force test has its own

    def __post_init__(self):
        # the nested settings come back from JSON (the task of a worker, sim_settings.json) as dicts
        for name, kind in (("camera", CameraConfig), ("depth_noise", DepthNoise), ("stereo", StereoDepth),
                           ("appearance", AppearanceRandomisation)):
            value = getattr(self, name)
            if isinstance(value, dict):
                object.__setattr__(self, name, kind(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()}))
            elif not isinstance(value, kind):
                raise SettingsError(f"{name} must be a {kind.__name__} or a dict of its fields, got {value!r}")
        unknown = [m for m in self.exclude_families if m not in FAMILIES]
        if unknown or len(set(self.exclude_families)) >= len(FAMILIES):
            raise SettingsError(f"exclude_families must name some, not all, of {sorted(FAMILIES)}; got "
                                f"{list(self.exclude_families)}")
        if self.stream not in SEED_STREAMS:
            raise SettingsError(f"stream must be one of {sorted(SEED_STREAMS)}, got {self.stream!r}")
        lo, hi = self.objects_per_scene
        checks = [(self.n_scenes >= 1, "n_scenes", "at least 1"), (self.views_per_set >= 1, "views_per_set", "at least 1"),
                  (1 <= lo <= hi <= 4, "objects_per_scene", "[lo, hi] with 1 <= lo <= hi <= 4"),
                  (self.candidates_per_object >= 1, "candidates_per_object", "at least 1"),
                  (len(self.opening_beyond_object) == 2
                   and 0 <= self.opening_beyond_object[0] <= self.opening_beyond_object[1] <= 0.1,
                   "opening_beyond_object", "[lo, hi] m with 0 <= lo <= hi <= 0.1"),
                  (0 < self.test_force <= GripperConfig().max_force, "test_force",
                   f"in (0, {GripperConfig().max_force:g}] N"),
                  (1 <= self.safety_factor <= 4, "label.safety_factor", "in [1, 4]", self.safety_factor),
                  (0 < self.force_tolerance < 1, "force_tolerance", "in (0, 1)"),
                  (min(self.camera.image_size) >= 32, "camera.image_size", "at least 32 x 32 pixels"),
                  (min(self.pad_grid) >= 1, "pad_grid", "at least 1 x 1 taxels"),
                  (self.voltage_noise >= 0, "voltage_noise", "0 or more"),
                  (0 <= self.mesh_objects <= 1 and (self.mesh_objects == 0 or bool(self.mesh_library)), "mesh_objects",
                   "in [0, 1], and above 0 only with a mesh_library"),
                  (0 <= self.long_objects <= 1, "long_objects", "in [0, 1]"),
                  (0 <= self.procedural_objects <= 1, "procedural_objects", "in [0, 1]"),
                  (self.depth_camera in DEPTH_CAMERAS, "camera.depth", f"one of {list(DEPTH_CAMERAS)}", self.depth_camera),
                  (self.label_rule in LABEL_RULES, "label.rule", f"one of {list(LABEL_RULES)}", self.label_rule),
                  (0 <= self.verify_share <= 1, "label.verify_share", "in [0, 1]", self.verify_share),
                  (self.label_jaw is None or 0.005 <= self.label_jaw <= 0.1, "label.jaw", "null or in [0.005, 0.1] m",
                   self.label_jaw),
                  (self.label_positives in LABEL_POSITIVES, "label.positives", f"one of {list(LABEL_POSITIVES)}",
                   self.label_positives)]
        check_settings(self, checks)

    @property
    def image_size(self) -> tuple:
        return tuple(self.camera.image_size)

    def bench_config(self, camera: CameraConfig | None = None) -> BenchConfig:
        # labels come from outcomes and pad forces, not from taxel maps: no mesh SDFs needed
        return BenchConfig(gripper=GripperConfig(pad_grid=tuple(self.pad_grid)), camera=camera or self.camera,
                           mesh_sdf=False)


def sample_candidates(rng: np.random.Generator, bench: Bench, i: int, n: int, grasp_depth: float,
                      opening_beyond_object: tuple = (0.01, 0.01)) -> list[WorldGrasp]:
    """Grasps around object ``i``: mostly across one of its horizontal axes, spread along the
    other axis, some at random angles and offsets (which tend to fail and become negatives); the
    gripper opens wider than the object by ``opening_beyond_object`` (m, [lo, hi])."""
    g = bench.config.gripper
    pos, quat = bench.object_pose(i)
    rot = quat_to_matrix(quat)
    axes = [rot[:2, k] for k in range(3) if np.linalg.norm(rot[:2, k]) > 0.5]
    # the pads' centres at the object's middle (its widest part for round objects), at most
    # grasp_depth below its top, and never so low that the fingertips hit the table
    z_nominal = min(bench.object_top(i) - grasp_depth, pos[2])
    lowest = g.lowest_grasp_height
    out = []
    for _ in range(n):
        z = max(z_nominal + rng.normal(0, 0.003), lowest)
        if rng.random() < 0.6 and axes:
            # across one of the object's axes, anywhere along the other: as densely as Cornell's
            # labellers mark a long object
            a = axes[rng.integers(len(axes))]
            yaw = np.arctan2(a[1], a[0]) + rng.normal(0, np.deg2rad(10))
            along = np.array([-np.sin(yaw), np.cos(yaw)])
            reach = 0.5 * support_width(bench, i, along) - g.pad_size[1] / 4
            offset = rng.normal(0, 0.004) * np.array([np.cos(yaw), np.sin(yaw)]) + \
                rng.uniform(-1, 1) * max(reach, 0.0) * along
        else:
            yaw = rng.uniform(-np.pi, np.pi)
            offset = rng.normal(0, 0.025, 2)
        direction = np.array([np.cos(yaw), np.sin(yaw)])
        width = support_width(bench, i, direction)
        lo, hi = opening_beyond_object
        margin = lo if hi == lo else rng.uniform(lo, hi)
        opening = float(min(width + margin, g.widest_grasp_opening))
        out.append(WorldGrasp(float(pos[0] + offset[0]), float(pos[1] + offset[1]), float(z),
                              float(wrap_angle(yaw)), opening))
    return out


def grasp_rectangle(bench: Bench, grasp: WorldGrasp, jaw: float | None = None) -> tuple[np.ndarray, float, float, float]:
    """The image rectangle of a world grasp: centre (col, row), angle, opening and jaw in pixels.

    The gripper's footprint (opening x ``jaw``, by default the pad width, horizontal at the grasp's height) is projected
    into the image: its centre, the image direction of its opening axis (the angle, counter-clockwise
    with rows pointing down, as Cornell's rectangles are) and the projected lengths of both axes.
    Under a tilted camera this is the rectangle a person labelling the image would draw."""
    cam = bench.config.camera
    opening_axis = np.array([np.cos(grasp.yaw), np.sin(grasp.yaw), 0.0])
    jaw_axis = np.array([-opening_axis[1], opening_axis[0], 0.0])
    centre = np.array(grasp.position)
    half_open, half_jaw = grasp.opening / 2, (bench.config.gripper.pad_size[1] if jaw is None else jaw) / 2
    ends = cam.project([centre, centre - half_open * opening_axis, centre + half_open * opening_axis,
                        centre - half_jaw * jaw_axis, centre + half_jaw * jaw_axis])
    du, dv = ends[2] - ends[1]
    return (ends[0], float(wrap_angle(np.arctan2(-dv, du))), float(np.hypot(du, dv)),
            float(np.linalg.norm(ends[4] - ends[3])))


def label_scene(bench: Bench, rng: np.random.Generator, s: SimDatasetSettings, fsr: FSRModel) -> list[dict]:
    """Execute candidate grasps on every object of the scene; one record per executed grasp.

    Every grasp is the one a force-controlled gripper executes: the fingertip force loop to a
    set-point (``run_grasp(force_setpoint=...)``), first at ``test_force`` (its outcome makes the
    rectangle positive or negative), then searched down to the smallest set-point that holds the
    object through the lift and the shake (``holding_force_bracket(loop_noise=...)``), and measured
    at ``safety_factor`` x that set-point: the label a force-controlled trial can execute as it is.
    Each candidate's tries draw the same FSR noise, from a seed the scene's generator gives it."""
    settings = EpisodeSettings()
    records = []
    max_force = bench.config.gripper.max_force
    for i in range(bench.n_objects):
        for grasp in sample_candidates(rng, bench, i, s.candidates_per_object, s.grasp_depth, s.opening_beyond_object):
            noise = int(rng.integers(2 ** 63))

            def loop_grasp(setpoint):
                return run_grasp(bench, grasp, force_setpoint=setpoint, object_index=i, settings=settings,
                                 record=False, rng=np.random.default_rng(noise))
            first = loop_grasp(s.test_force)
            rec = {"object": i, "grasp": asdict(grasp), "outcome": first.outcome}
            if first.collision:
                rec["collision"] = list(first.collision)
            if first.slip_phase:
                rec["slip_phase"] = first.slip_phase
            if first.kept:
                bracket = holding_force_bracket(bench, grasp, s.force_tolerance, high=s.test_force, settings=settings,
                                                object_index=i, high_holds=first.outcome == "held", loop_noise=noise)
                f_min = None if bracket is None else bracket[1]
                f_label = s.test_force if f_min is None else min(f_min * s.safety_factor, max_force)
                measured = loop_grasp(f_label)
                if not measured.kept:          # the search is not exact: fall back to the first try
                    measured, f_label = first, s.test_force
                volts = fsr.newtons_to_volts(measured.grip_force) + rng.normal(0, s.voltage_noise, 2)
                rec.update(minimal_force=f_min, minimal_force_bracket=None if bracket is None else list(bracket),
                           label_force=f_label, grip_force=measured.grip_force.tolist(), volts=volts.tolist())
            records.append(rec)
    return records


def label_scene_antipodal(bench: Bench, rng: np.random.Generator, s: SimDatasetSettings) -> list[dict]:
    """Label candidate grasps by the ray-cast rule (``tvgd.sim.antipodal``); one record per
    candidate with the rule's ``verdict``. A random share ``verify_share`` of them is executed on
    the bench as well (a force-limited close at ``test_force``, lift and shake): their ``outcome``
    is the physics', and it, not the rule, decides their label. Grasp-only labels: no forces."""
    settings = EpisodeSettings()
    records = []
    for i in range(bench.n_objects):
        for grasp in sample_candidates(rng, bench, i, s.candidates_per_object, s.grasp_depth, s.opening_beyond_object):
            bench.reset()
            verdict = antipodal_check(bench, grasp, i)
            rec = {"object": i, "grasp": asdict(grasp), "verdict": verdict, "positive": verdict == "antipodal"}
            if s.verify_share > 0 and rng.random() < s.verify_share:
                episode = run_grasp(bench, grasp, force=s.test_force, object_index=i, settings=settings, record=False)
                rec.update(outcome=episode.outcome, positive=episode.kept)
            records.append(rec)
    return records


def is_positive(record: dict) -> bool:
    """Whether a grasp record is a positive: the antipodal rule's records say so; the force
    rule's are positive when the executed grasp kept the object."""
    return record["positive"] if "positive" in record else record["outcome"] not in NEGATIVE_OUTCOMES


def mark_labeller_positives(bench: Bench, records: list[dict]) -> None:
    """Mark the held grasps a Cornell labeller would not draw (``drawn: false``). Cornell's labels
    point one way per object (the doubled angles' resultant length is 0.98 in the median real
    image), while a squarish or round object holds in every direction. So, per object, only the
    holds within ``LABELLER_ANGLE`` of across its narrow side are drawn (for a round object,
    across one of its horizontal axes: one way, as a labeller picks one)."""
    bench.reset()                      # the settled scene, where the grasps were sampled
    sides = [narrowest_side(bench, i) for i in range(bench.n_objects)]
    for r in records:
        if is_positive(r) and \
                float(angle_difference(r["grasp"]["yaw"], sides[r["object"]].yaw)) > LABELLER_ANGLE:
            r["drawn"] = False


def _scene_rngs(stream: str, seed: int, index: int, views: int):
    first = SEED_STREAMS[stream]
    set_rng = np.random.default_rng([first, seed, index // views, 1])
    return set_rng, np.random.default_rng([first, seed, index, 2])


def make_scene(s: SimDatasetSettings, index: int):
    """The scene of image ``index``: its object set is shared with the other views of the set."""
    set_rng, scene_rng = _scene_rngs(s.stream, s.seed, index, s.views_per_set)
    lo, hi = s.objects_per_scene
    allowed = training_families(s.exclude_families)
    objects = []
    for _ in range(int(set_rng.integers(lo, hi + 1))):
        family = str(set_rng.choice(allowed))
        if s.mesh_objects > 0 and set_rng.random() < s.mesh_objects:
            objects.append(random_family_mesh_object(set_rng, s.mesh_library, family))
        elif s.long_objects > 0 and set_rng.random() < s.long_objects:
            objects.append(long_family_object(set_rng, family))
        elif s.procedural_objects > 0 and set_rng.random() < s.procedural_objects:
            objects.append(procedural_family_object(set_rng, family))
        else:
            objects.append(family_object(set_rng, family))
    return random_scene(scene_rng, objects=objects), scene_rng


def training_families(exclude_families) -> list[str]:
    """The material families scenes built with ``exclude_families`` draw from."""
    return sorted(set(FAMILIES) - set(exclude_families))


def image_number(index: int) -> int:
    return 100 + index


def scene_paths(out: Path, index: int) -> tuple[Path, str, Path]:
    number = image_number(index)
    return out / f"{number // 100:02d}", f"pcd{number:04d}", out / "meta" / f"pcd{number:04d}.json"


def build_scene(task) -> tuple[int, int, int]:
    """Render, label and write one scene. Returns (index, positives, negatives)."""
    out, index, s = task
    s = SimDatasetSettings(**s) if isinstance(s, dict) else s
    folder, stem, meta_path = scene_paths(Path(out), index)
    scene, rng = make_scene(s, index)
    camera, look = s.camera, {}
    if s.appearance.enabled:
        scene = replace(scene, appearance=random_appearance(rng, scene.objects, s.appearance))
        camera = jitter_camera(rng, camera, s.appearance)
        look = {"appearance": asdict(scene.appearance), "exposure": draw_exposure(rng, s.appearance)}
    bench = Bench(scene, s.bench_config(camera))
    renderer = process_renderer(camera.image_size)
    rgb, depth, clear = renderer.render(bench, transparent_mask=True)
    sensor = s.stereo if s.depth_camera == "stereo" else s.depth_noise
    depth = camera.to_output_depth(sensor.apply(depth, camera.intrinsics[0, 0], rng, rgb, clear))
    if look:
        rgb = expose(rgb, look["exposure"])
    if s.label_rule == "antipodal":
        records = label_scene_antipodal(bench, rng, s)
    else:
        records = label_scene(bench, rng, s, FSRModel(k=s.fsr_k, b=s.fsr_b))
    if s.label_positives == "narrow_side":
        mark_labeller_positives(bench, records)
    pos, neg, pos_volts = [], [], []
    for r in records:
        rect = grasp_rectangle(bench, WorldGrasp(**r["grasp"]), s.label_jaw)
        if not is_positive(r):
            neg.append(rect)
        elif r.get("drawn", True):
            pos.append(rect)
            pos_volts.append(r.get("volts"))

    def rectangles(rects, volts=None):
        if not rects:
            return GraspRectangles()
        c, a, o, j = (np.array(v) for v in zip(*rects))
        with_force = volts is not None and all(v is not None for v in volts)
        return GraspRectangles.from_params(c, a, o, j, volts=np.array(volts) if with_force else None)

    meta = {"image": stem, "set": index // s.views_per_set, "renderer": renderer.name,
            "camera": {**asdict(camera), "intrinsics": camera.intrinsics.tolist(),
                       "camera_to_world": camera.camera_to_world.tolist()}, **look,
            "objects": [{"family": p.obj.material, "shape": p.obj.shape, "asset": p.obj.asset, "size": list(p.obj.size),
                         "volume": object_volume(p.obj), "mass": p.obj.mass, "friction": p.obj.friction, "stiffness": p.obj.stiffness,
                         "com_offset": list(p.obj.com_offset),
                         "position": bench.object_pose(k)[0].tolist(), "quat": bench.object_pose(k)[1].tolist()}
                        for k, p in enumerate(scene.objects)],
            "force_tolerance": s.force_tolerance, "safety_factor": s.safety_factor, "stream": s.stream,
            "label_rule": s.label_rule, "depth_camera": s.depth_camera,
            "grasps": records, "skipped": not pos}
    if pos:
        write_cornell_sample(folder, stem, rgb, depth, rectangles(pos, pos_volts), rectangles(neg))
    write_text_atomic(meta_path, json.dumps(meta, indent=1))      # last: marks the scene as done
    return index, len(pos), len(neg)


def build_sim_grasp_dataset(out, settings: SimDatasetSettings = SimDatasetSettings(), workers: int | None = None,
                            shard: str | None = None, progress: bool = True) -> Path:
    """Build (or resume) the dataset under ``out``; scenes in parallel, one process per core."""
    out = Path(out)
    check_output_folder(out)                           # a file, or a folder of other files, is never built into
    with build_lock(out, shard):                       # one build per folder (and shard) at a time
        if settings.mesh_objects > 0:
            # a missing or bad library: one error, before any work; objects it cannot use, named once
            said = describe_skipped(settings.mesh_library, load_mesh_library(settings.mesh_library))
            if said:
                log.warning("%s", said)
        indices = list(range(settings.n_scenes))[shard_slice(settings.n_scenes, shard)]
        settings_file = out / "sim_settings.json"
        # the bench's physics version is part of the settings: a folder labelled under other physics is not resumed.
        # Scenes are seeded by their index, so only n_scenes may differ: a larger one grows the dataset.
        wanted = json.dumps({**asdict(settings), "physics_version": PHYSICS_VERSION,
                             "dataset_version": SIM_DATASET_VERSION}, indent=1, default=list)
        if settings_file.is_file():
            # a setting added since the folder was built has its default there: new settings default to the old behaviour
            defaults = json.loads(json.dumps(asdict(SimDatasetSettings()), default=list))
            try:
                held = json.loads(read_utf8(settings_file))
            except json.JSONDecodeError as e:
                raise DataFormatError(settings_file, f"not JSON ({e}): a damaged settings file; use a new folder, "
                                                     "or write it again with the settings the folder was built with") from None
            if not isinstance(held, dict):
                raise DataFormatError(settings_file, f"must be a JSON object of settings, got {type(held).__name__}")
            # nested settings too (a field added to the camera or the looks): the default fills it in
            before = {k: {**v, **held[k]} if isinstance(v, dict) and isinstance(held.get(k), dict) else held.get(k, v)
                      for k, v in defaults.items()}
            before.update({k: v for k, v in held.items() if k not in defaults})
            if _what_shapes_the_images(before) != _what_shapes_the_images(json.loads(wanted)):
                raise DataFormatError(settings_file, "this folder was built with other settings; use a new folder "
                                                     "or the same settings (any n_scenes) to resume or grow it")
            if before["n_scenes"] > settings.n_scenes:
                wanted = json.dumps({**json.loads(wanted), "n_scenes": before["n_scenes"]}, indent=1)
        write_text_atomic(settings_file, wanted)
        remove_stale_temporaries(out)                      # half-written files of a killed run
        todo = [i for i in indices if not scene_paths(out, i)[2].is_file()]
        if len(todo) < len(indices):
            log.info("resuming %s: %d of %d scenes done", out, len(indices) - len(todo), len(indices))
        tasks = [(str(out), i, asdict(settings)) for i in todo]
        counts = np.zeros(2, dtype=int)
        for _, n_pos, n_neg in ordered_map(build_scene, tasks, workers, desc=f"simulate {out.name}", unit="scene",
                                           progress=progress, total=len(indices), done=len(indices) - len(todo)):
            counts += (n_pos, n_neg)
        _write_object_ids(out, settings)
        log.info("simulated %d scenes into %s (%d positive, %d negative grasps this run)", len(todo), out, *counts)
        return out


def _what_shapes_the_images(settings: dict) -> dict:
    """The settings a folder's scenes depend on: all but ``n_scenes`` (a larger one grows the
    folder) and the depth model the camera does not use (``depth_noise`` under
    ``camera.depth=stereo``, ``stereo`` otherwise)."""
    unused = "depth_noise" if settings.get("depth_camera") == "stereo" else "stereo"
    return {k: v for k, v in settings.items() if k not in ("n_scenes", unused)}


def _write_object_ids(out: Path, s: SimDatasetSettings) -> None:
    lines = []
    for i in range(json.loads((out / "sim_settings.json").read_text())["n_scenes"]):   # every scene in the folder
        folder, stem, meta = scene_paths(out, i)
        if meta.is_file() and (folder / f"{stem}cpos.txt").is_file():
            lines.append(f"{image_number(i):04d} {i // s.views_per_set}")
    write_text_atomic(out / "object_ids.txt", "\n".join(lines) + "\n")


def dataset_summary(out) -> dict:
    """Counts over the meta files: scenes, skipped scenes, grasps per outcome (and the holds left
    undrawn by ``label_positives``), label forces, the labels per object (the positives drawn and
    the negatives of each object of each scene, by family) and how
    learnable the force labels are (``label_learnability``)."""
    metas = [json.loads(p.read_text()) for p in sorted(Path(out, "meta").glob("pcd*.json"))]
    outcomes = [g["outcome"] for m in metas for g in m["grasps"] if "outcome" in g]
    forces = [g["label_force"] for m in metas for g in m["grasps"] if "label_force" in g]
    per_object = {}             # family -> list of (positives, negatives), one per object and scene
    for m in metas:
        for k, obj in enumerate(m["objects"]):
            mine = [g for g in m["grasps"] if g["object"] == k]
            negatives = sum(not is_positive(g) for g in mine)
            undrawn = sum(not g.get("drawn", True) for g in mine)
            per_object.setdefault(obj["family"], []).append((len(mine) - negatives - undrawn, negatives))
    counts = np.array([c for v in per_object.values() for c in v]).reshape(-1, 2)
    graspable = counts[counts[:, 0] > 0, 0]
    return {"scenes": len(metas), "skipped": sum(m["skipped"] for m in metas),
            **{o: outcomes.count(o) for o in OUTCOMES},
            "held_not_drawn": sum(not g.get("drawn", True) for m in metas for g in m["grasps"]),
            "label_force_mean": float(np.mean(forces)) if forces else float("nan"),
            "label_force_range": [float(np.min(forces)), float(np.max(forces))] if forces else [],
            "objects": len(counts), "graspable_objects": len(graspable),
            "positives_per_graspable_object": {"mean": float(graspable.mean()), "min": int(graspable.min())}
            if len(graspable) else {},
            "labels_per_object": {fam: {"objects": len(v), "positives_mean": round(float(np.mean([p for p, _ in v])), 2),
                                        "negatives_mean": round(float(np.mean([n for _, n in v])), 2)}
                                  for fam, v in sorted(per_object.items())},
            "label_learnability": label_learnability(metas), **rule_agreement(metas)}


def rule_agreement(metas: list[dict]) -> dict:
    """For grasps labelled by the antipodal rule: the verdicts counted, and over the candidates
    executed on the bench too (a random share), how often the rule and the physics agree (the
    rule's precision and recall against the physics lift). Empty for force-labelled datasets."""
    ruled = [g for m in metas for g in m["grasps"] if "verdict" in g]
    if not ruled:
        return {}
    checked = [(g["verdict"] == "antipodal", g["outcome"] not in NEGATIVE_OUTCOMES) for g in ruled if "outcome" in g]
    rule, lift = (np.array(v, dtype=bool).reshape(-1) for v in zip(*checked)) if checked else (np.zeros(0, bool),) * 2
    verdicts = [g["verdict"] for g in ruled]
    return {"rule_verdicts": {v: verdicts.count(v) for v in sorted(set(verdicts))},
            "rule_vs_lift": {"executed": int(len(rule)), "agreement": float(np.mean(rule == lift)) if len(rule) else None,
                             "precision": float(lift[rule].mean()) if rule.any() else None,
                             "recall": float(rule[lift].mean()) if lift.any() else None}}


def label_learnability(metas: list[dict], folds: int = 5) -> dict:
    """How much of the label force what the camera can see explains: the cross-validated R^2 of
    a linear regression of log label force on the object's family (one-hot) and log volume, over
    every labelled grasp, with folds by object set (no object is in its own training fold). Near 1:
    a model that recognises the material and measures the size can predict the force; near 0:
    the labels do not follow from the image."""
    from sklearn.model_selection import GroupKFold, cross_val_predict
    from sklearn.linear_model import LinearRegression
    rows = [(m["objects"][g["object"]]["family"], m["objects"][g["object"]]["volume"], g["label_force"], m["set"])
            for m in metas for g in m["grasps"] if "label_force" in g]
    groups = np.array([r[3] for r in rows])
    if len(rows) < 10 or len(np.unique(groups)) < folds:
        return {"grasps": len(rows), "r2_log_force": None, "note": f"fewer than {folds} object sets with labels"}
    families = sorted({r[0] for r in rows})
    x = np.array([[r[0] == f for f in families] + [np.log(r[1])] for r in rows], dtype=float)
    y = np.log([r[2] for r in rows])
    predicted = cross_val_predict(LinearRegression(), x, y, groups=groups, cv=GroupKFold(folds))
    r2 = 1 - np.sum((y - predicted) ** 2) / np.sum((y - y.mean()) ** 2)
    return {"grasps": len(rows), "r2_log_force": round(float(r2), 3),
            "by_family_n": {f: {"grasps": int(sum(r[0] == f for r in rows)),
                                "label_force_median": round(float(np.median([r[2] for r in rows if r[0] == f])), 2)}
                            for f in families}}
