"""The default training data: simulated on the MuJoCo bench once, then cached, so a new user can
train with no download.

The scenes are written in the tactile-augmented Cornell format by ``tvgd.sim.grasp_dataset``
(positives are grasps the simulated gripper executed successfully, each with measured fingertip
voltages), then built into HDF5 like any Cornell folder.
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..datasets.build import BuildSettings, build_grasp_dataset

log = logging.getLogger(__name__)

DEFAULT_SCENES = 32
# the centre of the bench camera's 336 px image: objects lie within +-0.11 m of the table centre,
# and a 256 px crop (+-0.15 m) holds them all, 1.3x larger than the whole image would show them
DEFAULT_CROP = 256


def default_grasp_dataset(output_size: int, cache_dir="data/cache", n_scenes: int = DEFAULT_SCENES,
                          seed: int = 0, depth_input: str = "range") -> Path:
    from ..sim.bench import PHYSICS_VERSION
    from ..sim.grasp_dataset import SIM_DATASET_VERSION
    cache_dir = Path(cache_dir)
    # the name carries the bench's physics and the labels' versions: a cache made otherwise is not reused
    name = f"sim_cornell_{n_scenes}_s{seed}_p{PHYSICS_VERSION}_d{SIM_DATASET_VERSION}"
    out = cache_dir / f"{name}_{output_size}_c{DEFAULT_CROP}{'' if depth_input == 'range' else '_' + depth_input}.h5"
    if out.is_file():
        return out
    from ..sim.grasp_dataset import SimDatasetSettings, build_sim_grasp_dataset
    root = cache_dir / name
    log.info("simulating the default dataset (%d scenes on the MuJoCo bench) in %s; this happens once", n_scenes, root)
    settings = SimDatasetSettings(n_scenes=n_scenes, seed=seed)
    build_sim_grasp_dataset(root, settings)
    return build_grasp_dataset(root, out, BuildSettings(output_size=output_size, crop_size=float(DEFAULT_CROP),
                                                        augment_copies=0, seed=seed, depth_input=depth_input),
                               progress=False)
