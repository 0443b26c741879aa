# @package _global_
# UG-Net without the force block
defaults:
  - override /model: ugnet
task_name: ugnet_rgbd
input_size: 336
model:
  net:
    force_channels: 0
trainer:
  max_epochs: 30
