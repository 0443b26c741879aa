"""Simulate grasps on the MuJoCo bench and write a tactile-augmented Cornell-format dataset.

    python data_tools/build_sim_grasp_dataset.py n_scenes=200 out=data/sim_cornell
    python data_tools/build_sim_grasp_dataset.py camera=cornell appearance.enabled=true n_scenes=200 out=data/sim_kinect
    python data_tools/build_grasp_dataset.py root=data/sim_cornell out=data/sim_cornell.h5
    python data_tools/build_sim_grasp_dataset.py --help

An interrupted run resumes: run the same command again.
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from tvgd.parallel import cluster
from tvgd.pipelines.cli import check_command_line, clear_errors, flag, setting
from tvgd.sim.appearance import AppearanceRandomisation
from tvgd.sim.bench import CameraConfig
from tvgd.sim.depth_noise import DepthNoise
from tvgd.sim.stereo import StereoDepth
from tvgd.sim.assets import load_mesh_library
from tvgd.sim.grasp_dataset import SimDatasetSettings, build_sim_grasp_dataset, dataset_summary

def settings_from_config(cfg: DictConfig) -> SimDatasetSettings:
    ints = ("n_scenes", "seed", "views_per_set", "candidates_per_object")
    floats = ("test_force", "force_tolerance", "grasp_depth", "voltage_noise")
    cam, noise, look = cfg.camera, cfg.depth_noise, cfg.appearance
    camera = CameraConfig(**{k: setting(cam, k, float) for k in ("height", "fovy", "tilt", "azimuth", "roll")},
                          image_size=setting(cam, "image_size", (tuple, int)), target=setting(cam, "target", (tuple, float)),
                          depth_output=str(cam.depth_output))
    stereo = cfg.stereo
    stereo = StereoDepth(**{k: setting(stereo, k, float) for k in ("baseline", "disparity_step", "dot_density", "ambient",
                                                                   "ir_noise", "smoothing")},
                         **{k: setting(stereo, k, int) for k in ("block_size", "uniqueness", "speckle_window",
                                                                 "pattern_seed")},
                         depth_range=setting(stereo, "depth_range", (tuple, float)), inpaint=flag(stereo, "inpaint"))
    depth_noise = DepthNoise(**{k: setting(noise, k, float) for k in noise if k != "inpaint"}, inpaint=flag(noise, "inpaint"))
    appearance = AppearanceRandomisation(
        enabled=flag(look, "enabled"),
        **{k: setting(look, k, (tuple, int)) for k in ("extra_lights", "distractors", "border_distractors")},
        **{k: setting(look, k, (tuple, float)) for k in ("exposure", "border_ring")},
        **{k: setting(look, k, float) for k in look if k not in ("enabled", "extra_lights", "distractors", "exposure",
                                                                 "border_distractors", "border_ring")})
    return SimDatasetSettings(
        **{k: setting(cfg, k, int) for k in ints}, **{k: setting(cfg, k, float) for k in floats},
        objects_per_scene=setting(cfg, "objects_per_scene", (tuple, int)), camera=camera, depth_noise=depth_noise,
        opening_beyond_object=setting(cfg, "opening_beyond_object", (tuple, float)),
        appearance=appearance, pad_grid=setting(cfg, "pad_grid", (tuple, int)),
        fsr_k=setting(cfg, "fsr.k", float), fsr_b=setting(cfg, "fsr.b", float),
        safety_factor=setting(cfg, "label.safety_factor", float), stream=str(cfg.stream),
        exclude_families=tuple(cfg.exclude_families or ()), mesh_objects=setting(cfg, "mesh_objects", float),
        long_objects=setting(cfg, "long_objects", float), procedural_objects=setting(cfg, "procedural_objects", float),
        depth_camera=str(cam.depth), stereo=stereo, label_rule=str(cfg.label.rule),
        verify_share=setting(cfg, "label.verify_share", float),
        label_jaw=None if cfg.label.jaw is None else setting(cfg, "label.jaw", float),
        label_positives=str(cfg.label.positives),
        mesh_library=None if cfg.mesh_library is None else str(Path(cfg.mesh_library).resolve()))


@hydra.main(version_base="1.3", config_path="../conf", config_name="build_sim_grasp_dataset")
@clear_errors
def main(cfg: DictConfig) -> None:
    settings = settings_from_config(cfg)
    with cluster(cfg.executor):
        out = build_sim_grasp_dataset(cfg.out, settings, workers=cfg.workers, shard=cfg.shard, progress=cfg.progress)
    summary = dataset_summary(out)
    if settings.mesh_objects > 0:            # library objects that could not be simulated, counted
        summary["mesh_library_left_out"] = len(load_mesh_library(settings.mesh_library).skipped)
    print(json.dumps(summary, indent=1))
    print(f"dataset: {Path(out).resolve()}")
    if cfg.preview and (Path(out) / "object_ids.txt").read_text().strip():
        from tvgd.sim.figures import dataset_preview
        png = dataset_preview(out, Path(HydraConfig.get().runtime.output_dir) / "preview.png", int(cfg.preview))
        print(f"preview: {png.resolve()}")


if __name__ == "__main__":
    check_command_line("build_sim_grasp_dataset")
    main()
