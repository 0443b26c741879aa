model_checkpoint:        # the best on validation grasp accuracy
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "epoch{epoch:03d}-iou{val/iou_accuracy:.3f}"
  auto_insert_metric_name: false
  monitor: val/iou_accuracy
  mode: max
  save_top_k: 1
last_checkpoint:         # every epoch (save_last of the one above only writes when the best changes)
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: last
  save_top_k: 1
  monitor: null
  enable_version_counter: false
progress_bar:
  _target_: lightning.pytorch.callbacks.RichProgressBar
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: epoch
