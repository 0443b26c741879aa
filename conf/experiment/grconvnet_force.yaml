# @package _global_
# GR-ConvNet with one more head predicting the force map (TVGD paper's variant)
defaults:
  - override /model: grconvnet
task_name: grconvnet_force
input_size: 224
model:
  net:
    force_channels: 1
trainer:
  max_epochs: 50
