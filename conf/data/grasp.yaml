_target_: tvgd.datasets.GraspDataModule
path: null               # HDF5 from data_tools/build_grasp_dataset.py; null = the default dataset (built and cached)
depth_input: null        # range | height (tvgd.inputs): must match the file's; null = whatever the file holds
batch_size: 8
split: ${split}
folds: ${folds}
fold: ${fold}
test_fraction: 0.1
val_fraction: 0.1
seed: ${seed}
online_augment: true     # fresh rotation + zoom per training item
use_stored_copies: true
rotations_deg: [0, 90, 180, 270]
zoom_range: [0.5, 1.0]
num_workers: 0
pin_memory: null         # null = when CUDA is available
persistent_workers: true
