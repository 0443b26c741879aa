# @package _global_
# The grasp-patch VAE of the grasp-height method.
#   python train.py +experiment=height_vae                           (bench dataset, built once)
#   python train.py +experiment=height_vae data.path=data/height_vae.h5 trainer.max_epochs=100   (built with
#     data_tools/build_height_dataset.py data@_global_=height_vae_bench out=data/height_vae.h5: the patches' own file)
defaults:
  - override /data: height_vae_bench
  - override /model: null
  - override /callbacks: null

task_name: height_vae
pipeline: height_vae
workers: null            # processes for simulating the dataset; null = all cores
progress: true           # progress bars
val_fraction: 0.1        # scenes held out for validation
batch_size: 64           # patches per training step

vae:
  latent: 16             # latent dimensions: the grasp patch's features for the height regressors
  width: 32              # channels of the first convolution
lr: 0.001                # Adam's learning rate
beta: 0.001              # weight of the KL term
log_images: 8            # reconstructions shown in TensorBoard

trainer:
  max_epochs: 40
  log_every_n_steps: 5

callbacks:
  model_checkpoint:
    _target_: lightning.pytorch.callbacks.ModelCheckpoint
    dirpath: ${paths.output_dir}/checkpoints
    filename: "epoch{epoch:03d}-loss{val/loss:.2f}"
    auto_insert_metric_name: false
    monitor: val/loss
    mode: min
    save_top_k: 1
