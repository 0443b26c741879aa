"""Grasp height from an optical tactile sensor (after "Learning height for top-down grasps with the
DIGIT sensor", ICRA 2023).

- ``objects``: the ordinary and the difficult objects (thin, round, clear, overhanging, a bowl),
  and the patch VAE's own objects;
- ``patches``: the depth heuristic's grasp height and the 7-channel oriented grasp patch;
- ``dataset``: the best-of-5-heights dataset, simulated on the bench (HDF5, resumable, sharded),
  and its labels (the heights that held, or the paper's argmax);
- ``calibration``: the heuristic's bias per object and the grasp depth that removes it;
- ``validation``: the contact area epsilon as a success predictor (Tables I, II, Figure 10);
- ``regression``: the six grid-searched regressors and their k-fold study (Figure 11);
- ``evaluation``: grasping with vs without the learnt correction (Table III).

The patch VAE is ``tvgd.models.patch_vae`` (network) and ``tvgd.lit.height_vae`` (training).
"""

from .dataset import HeightDataset, HeightDatasetSettings, build_height_dataset, load_height_dataset
from .patches import PATCH_CHANNELS, ImageGrasp, grasp_patch, initial_height

__all__ = ["PATCH_CHANNELS", "HeightDataset", "HeightDatasetSettings", "ImageGrasp", "build_height_dataset",
           "grasp_patch", "initial_height", "load_height_dataset"]
