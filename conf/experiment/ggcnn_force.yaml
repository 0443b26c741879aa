# @package _global_
# GG-CNN with one more head predicting the force map (TVGD paper's variant)
defaults:
  - override /model: ggcnn
task_name: ggcnn_force
input_size: 300
model:
  net:
    force_channels: 1
trainer:
  max_epochs: 30
