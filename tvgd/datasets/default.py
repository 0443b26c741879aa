"""The default training data: built once and cached, so a new user can train with no download.

Until the MuJoCo bench writes simulated data, it is the generated Cornell-format box scenes,
which carry force labels (the real Cornell samples in ``../shared/data`` have none).
"""

from __future__ import annotations

import logging
from pathlib import Path

from .build import BuildSettings, build_grasp_dataset
from .synthetic import write_synthetic_cornell

log = logging.getLogger(__name__)

DEFAULT_IMAGES = 48


def default_grasp_dataset(output_size: int, cache_dir="data/cache", n_images: int = DEFAULT_IMAGES,
                          seed: int = 0) -> Path:
    cache_dir = Path(cache_dir)
    out = cache_dir / f"synthetic_boxes_{n_images}_s{seed}_{output_size}.h5"
    if out.is_file():
        return out
    root = cache_dir / f"synthetic_boxes_{n_images}_s{seed}"
    if not (root / "object_ids.txt").is_file():   # written last: its presence means complete
        write_synthetic_cornell(root, n_images=n_images, seed=seed, views_per_object=2)
    log.info("building the default dataset (%d generated box scenes with force labels) at %s", n_images, out)
    return build_grasp_dataset(root, out, BuildSettings(output_size=output_size, crop_size=320, augment_copies=0,
                                                        seed=seed), progress=False)
