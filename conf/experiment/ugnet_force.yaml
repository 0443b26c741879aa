# @package _global_
# UG-Net with force block on RGB-D, 336 x 336 (TVGD paper)
defaults:
  - override /model: ugnet
task_name: ugnet_force
input_size: 336
model:
  net:
    force_channels: 1
trainer:
  max_epochs: 30
