# python data_tools/build_grasp_dataset.py source=cornell root=PATH out=FILE.h5
defaults:
  - source: cornell
  - _self_

root: ???            # dataset folder (Cornell: the folder holding 01/ 02/ ..., or one of them)
out: ???             # output HDF5 file
output_size: 336     # 336 UG-Net, 300 GG-CNN, 224 GR-ConvNet
width_scale: 150.0   # gripper opening (pixels of the output) that maps to width 1.0
depth_input: range   # the network's depth channel: range (camera depth, the published recipes) or height
                     # (above the table plane fitted in each image); checkpoints and the planner follow the file
augment:
  copies: 1          # augmented copies per image, besides the un-augmented one
  rotations_deg: [0, 90, 180, 270]
  zoom_range: [0.5, 1.0]
object_map: null     # file of "image-number object-id" lines; default ROOT/object_ids.txt when present
fsr:                 # fingertip FSR model U = k F + b, and the network target (U - offset) / scale
  k: -0.126
  b: 5.084
  target_offset: 2.5
  target_scale: 2.5
  max_force: 50.0    # N: label voltages outside the read-outs of 0 N .. max_force are refused
workers: null        # processes; null = all cores
executor: null           # a Dask scheduler (tcp://host:8786) or local:N to run the work on a cluster; null = local processes
shard: null          # "i/n": build only the i-th of n contiguous parts of the sorted image list
seed: 0
preview: 4           # samples drawn to preview.png in the run directory (0 = none)
progress: true

hydra:
  run:
    dir: outputs/build_grasp_dataset/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
