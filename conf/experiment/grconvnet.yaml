# @package _global_
# GR-ConvNet on RGB-D, 224 x 224
defaults:
  - override /model: grconvnet
task_name: grconvnet
input_size: 224
model:
  net:
    force_channels: 0
trainer:
  max_epochs: 50
