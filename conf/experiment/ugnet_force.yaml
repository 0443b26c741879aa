# @package _global_
# UG-Net with force block on RGB-D, 336 x 336 (TVGD paper)
defaults:
  - override /model: ugnet
task_name: ugnet_force
input_size: 336
model:
  net:
    force_channels: 1
data:
  # rotations only: a force label follows the object's size, and a zoomed image would show the same
  # object larger with the same force (the stored copies of a dataset built with augment.copies > 0 are zoomed too)
  zoom_range: [1.0, 1.0]
trainer:
  max_epochs: 30
