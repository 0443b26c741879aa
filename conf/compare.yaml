# python compare.py [data.path=FILE.h5] [split=object] [train_overrides="['trainer.max_epochs=5']"]
# Each model trains on the dataset at its own input size unless data.path is given: then all use
# that file (build one per size for a paper-faithful comparison).
experiments: [ugnet_force, ugnet_rgbd, ggcnn, ggcnn_force, grconvnet, grconvnet_force]
data:
  path: null
split: image
seed: 0
train_overrides: []      # extra overrides for every training run

hydra:
  run:
    dir: outputs/compare/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
