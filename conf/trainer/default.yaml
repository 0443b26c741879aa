# The common Trainer arguments, declared so they override without '+'.
_target_: lightning.Trainer
default_root_dir: ${paths.output_dir}
accelerator: auto        # cpu | gpu | auto
devices: auto            # e.g. 1, 4, [0, 1]
num_nodes: 1
strategy: auto           # ddp for several GPUs / nodes
precision: auto          # bf16-mixed where the CPU (AMX, AVX-512 bf16) or GPU has bf16 units, else 32-true
compile: auto            # torch.compile the network (inductor): true | false | auto (where it was measured >= 1.3x faster)
max_epochs: 30
max_steps: -1
max_time: null          # e.g. 00:00:05:00 (DD:HH:MM:SS)
min_epochs: null
limit_train_batches: null
limit_val_batches: null
limit_test_batches: null
val_check_interval: null
check_val_every_n_epoch: 1
num_sanity_val_steps: 2
log_every_n_steps: 10
accumulate_grad_batches: 1
gradient_clip_val: null
deterministic: false
benchmark: null
fast_dev_run: false
enable_progress_bar: true
