# @package _global_
# GG-CNN on depth, 300 x 300
defaults:
  - override /model: ggcnn
task_name: ggcnn
input_size: 300
model:
  net:
    force_channels: 0
trainer:
  max_epochs: 30
