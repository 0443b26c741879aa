"""``python train.py``: build data, network, LightningModule and Trainer from the Hydra config."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import hydra
import lightning as L
import torch
from omegaconf import DictConfig, OmegaConf, open_dict

from ..datasets import open_grasp_file
from ..models import build_network
from ..models.precision import device_type, resolve
from ..models.registry import check_network_spec, network_display_name
from .cli import route_lightning_logs
from .default_data import default_grasp_dataset
from ..errors import SettingsError
from ..inputs import DEPTH_INPUTS, check_trained_on, recorded_depth_input

log = logging.getLogger(__name__)

# (network, device type, precision) -> the torch CPU capabilities where torch.compile made a
# training step >= 1.3x faster with the same loss curve (benchmarks/compile.py, fp32, the papers'
# sizes: GG-CNN + F 1.6-2.8x on an AMD EPYC with AVX2 and 2.2x on an Intel Xeon with AVX-512;
# GR-ConvNet + F 1.42-1.54x on the Xeon, curve within 9.3e-4, but 0.84-1.22x on the EPYC).
# ``trainer.compile=auto`` compiles there only; unmeasured combinations stay eager.
COMPILE_WINS = {("ggcnn", "cpu", "32-true"): {"AVX2", "AVX512"},
                ("grconvnet", "cpu", "32-true"): {"AVX512"}}


def dataset_path(cfg: DictConfig) -> str:
    if cfg.data.path:
        return str(cfg.data.path)
    path = default_grasp_dataset(int(cfg.input_size), cfg.paths.cache_dir, depth_input=cfg.data.get("depth_input") or "range")
    log.info("no data.path given: using the default dataset %s", path)
    return str(path)


def dataset_settings(path) -> dict:
    with open_grasp_file(path) as f:
        return json.loads(f.attrs["settings"])


def build_module(cfg: DictConfig, settings: dict, training_data: dict | None = None):
    """The LightningModule with its network; pre/post-processing constants come from the dataset,
    so the width is de-normalised with the same scale it was normalised with. ``training_data``
    (``tvgd.pipelines.provenance.training_record``) goes into the checkpoint."""
    net_config = OmegaConf.to_container(cfg.model.net, resolve=True)
    net = build_network(net_config, source="model.net")
    kwargs = OmegaConf.to_container(cfg.model, resolve=True)
    kwargs.pop("net")
    force_init = kwargs.pop("force_init", "label_median")
    if force_init not in ("label_median", "default"):
        raise SettingsError(f"model.force_init must be label_median or default, got {force_init!r}")
    median = ((training_data or {}).get("label_force_n") or {}).get("median")
    if getattr(net, "force_channels", 0) and force_init == "label_median" and median is not None:
        from ..tactile import FSRModel
        fsr = FSRModel(**settings["fsr"])
        net.start_force_at(float(fsr.volts_to_target(fsr.newtons_to_volts(median))))
    module_cls = hydra.utils.get_class(kwargs.pop("_target_"))
    return module_cls(net=net, net_config=net_config, width_scale=settings["width_scale"], fsr=settings["fsr"],
                      data_settings={**{k: settings[k] for k in ("source", "output_size", "crop_size", "width_scale")},
                                     "depth_input": recorded_depth_input(settings)},
                      training_data=training_data, **kwargs)


def matching_checkpoint(net_config: dict, path) -> dict:
    """The checkpoint at ``path``, checked (``load_checkpoint``), whose network is ``net_config``,
    the one configured here; anything else is refused in one line before Lightning reads it."""
    from ..io import DataFormatError
    from ..models.checkpoints import load_checkpoint
    from ..models.registry import network_differences
    ckpt = load_checkpoint(path)
    differ = network_differences(ckpt["hyper_parameters"]["net_config"], net_config)
    if "name" in differ:
        raise DataFormatError(path, f"its network is not the one configured here (a {differ['name'][0]}, "
                                    f"not a {differ['name'][1]})")
    if differ:
        said = "; ".join(f"{k}={theirs!r} in it, {ours!r} here" for k, (theirs, ours) in differ.items())
        fix = " ".join(f"model.net.{k}={theirs}" for k, (theirs, _) in differ.items())
        raise DataFormatError(path, f"its network is not the one configured here ({said}); to start from it, "
                                    f"pass {fix}")
    return ckpt


def check_depth_input(cfg: DictConfig, path, settings: dict, start: dict | None, start_path=None) -> str:
    """The dataset's depth input (``tvgd.inputs``), which ``data.depth_input`` (when set) and a
    checkpoint to fine-tune from must both match: a network never sees the other kind of depth."""
    from ..io import DataFormatError
    held = recorded_depth_input(settings)
    wanted = cfg.data.get("depth_input")
    if wanted and wanted != held:
        raise DataFormatError(path, f"it was built with depth_input={held}, but data.depth_input={wanted}; "
                                    f"build it again with python data_tools/build_grasp_dataset.py ... depth_input={wanted}")
    if start is not None:
        check_trained_on(held, recorded_depth_input(start["hyper_parameters"].get("data_settings")), path, start_path,
                         "fine-tuned")
    return held


def init_weights(module, ckpt: dict, path) -> None:
    """Start from the network weights of ``ckpt``, the checkpoint at ``path`` checked by
    ``matching_checkpoint`` (fine-tuning: the optimiser, the learning-rate schedule and the step
    count start fresh)."""
    from ..models.checkpoints import network_from_checkpoint
    module.net.load_state_dict(network_from_checkpoint(ckpt, path).state_dict())
    log.info("network weights from %s", path)


FORCE_CRITERION = "val/grasp_force_accuracy"


def checkpoint_criterion(cfg: DictConfig, record: dict) -> None:
    """The force experiments keep the checkpoint best on validation grasp + force accuracy; a run
    with no force head or no force label has no such figure, so it keeps the best on IoU accuracy
    instead, and says so."""
    chosen = (cfg.get("callbacks") or {}).get("model_checkpoint")
    if not chosen or chosen.get("monitor") != FORCE_CRITERION:
        return
    why = ("the network has no force head" if not cfg.model.net.get("force_channels")
           else "the training images have no force label" if not record["label_force_n"]["grasps"] else None)
    if why:
        log.info("%s: the best checkpoint is chosen on val/iou_accuracy, not %s", why, FORCE_CRITERION)
        with open_dict(cfg):
            chosen.monitor = "val/iou_accuracy"
            chosen.filename = "epoch{epoch:03d}-iou{val/iou_accuracy:.3f}"


def instantiate_all(group: DictConfig | None) -> list:
    return [hydra.utils.instantiate(c) for c in (group or {}).values() if c is not None and "_target_" in c]


_TRAINER_INTS = ("max_epochs", "max_steps", "min_epochs", "num_nodes", "log_every_n_steps",
                 "accumulate_grad_batches", "check_val_every_n_epoch", "num_sanity_val_steps")
_TRAINER_NUMBERS = ("limit_train_batches", "limit_val_batches", "limit_test_batches", "val_check_interval",
                    "gradient_clip_val")


def check_config(cfg: DictConfig) -> None:
    """One-line errors for settings that would otherwise fail after the work has started (or
    deep inside Lightning): run before the default dataset is simulated or anything is written."""
    if cfg.split not in ("image", "object"):
        raise SettingsError(f"split must be 'image' or 'object', got {cfg.split!r}")
    check_trainer(cfg)
    check_network_spec(OmegaConf.to_container(cfg.model.net, resolve=True), source="model.net")
    wanted = cfg.data.get("depth_input")
    if wanted is not None and wanted not in DEPTH_INPUTS:
        raise SettingsError(f"data.depth_input must be one of {DEPTH_INPUTS} (or null: the dataset's own), "
                            f"got {wanted!r}")


def check_trainer(cfg: DictConfig) -> None:
    """The ``trainer`` group's numbers and precision (``auto`` resolved in place for this machine)."""
    t = cfg.trainer
    for key in _TRAINER_INTS + _TRAINER_NUMBERS:
        value = t.get(key)
        ok = value is None or (isinstance(value, int) and not isinstance(value, bool)) or \
            (key in _TRAINER_NUMBERS and isinstance(value, float))
        if not ok:
            kind = "an integer" if key in _TRAINER_INTS else "a number"
            raise SettingsError(f"trainer.{key} must be {kind} or null, got {value!r}")
    precision = str(t.get("precision"))
    if precision == "auto":
        with open_dict(cfg):
            cfg.trainer.precision = precision = resolve("auto", device_type(t.get("accelerator")), "training",
                                                        (cfg.get("model") or {}).get("net", {}).get("name"))
    if precision in ("16", "16-mixed") and device_type(t.get("accelerator")) == "cpu":
        raise SettingsError(f"trainer.precision={precision} on a CPU: Lightning would silently train in bf16-mixed "
                            "instead; choose trainer.precision=bf16-mixed or 32-true")
    choice = t.get("compile", False)
    if choice not in (True, False, "auto"):
        raise SettingsError(f"trainer.compile must be true, false or auto, got {choice!r}")


def compile_choice(cfg: DictConfig, network: str | None, capability: str | None = None) -> bool:
    """Whether to torch.compile ``network``, taking ``trainer.compile`` out of the Trainer's
    arguments. ``auto`` compiles where ``benchmarks/compile.py`` measured a training step at least
    1.3x faster with the same loss curve: ``COMPILE_WINS`` (network, device type, precision, and
    the CPU capability torch reports, or ``capability``)."""
    with open_dict(cfg):
        choice = cfg.trainer.pop("compile", False)
    if choice != "auto":
        return bool(choice)
    if cfg.trainer.get("fast_dev_run"):          # one batch to check the run: compiling would be most of it
        return False
    device = device_type(cfg.trainer.get("accelerator"))
    capabilities = COMPILE_WINS.get((network, device, str(cfg.trainer.precision)), set())
    return (capability or torch.backends.cpu.get_cpu_capability()) in capabilities


class CompileTime(L.Callback):
    """Logs once how long the first training step took: with a compiled network, mostly compiling."""

    def on_train_batch_start(self, trainer, module, batch, batch_idx):
        if trainer.global_step == 0 and batch_idx == 0:
            self.t0 = time.perf_counter()

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx):
        if getattr(self, "t0", None) is not None:
            log.info("torch.compile: the first training step (compiling) took %.1f s", time.perf_counter() - self.t0)
            self.t0 = None


def train(cfg: DictConfig) -> dict:
    """Fit, then (``cfg.test``) evaluate the best checkpoint; returns paths and test metrics."""
    check_config(cfg)
    route_lightning_logs()
    net_config = OmegaConf.to_container(cfg.model.net, resolve=True)
    # both checkpoints are checked before any data is built or read; the one to start from is kept
    if cfg.get("ckpt_path"):
        matching_checkpoint(net_config, cfg.ckpt_path)
    start = matching_checkpoint(net_config, cfg.init_from) if cfg.get("init_from") else None
    L.seed_everything(cfg.seed, workers=True)
    path = dataset_path(cfg)
    settings = dataset_settings(path)
    if int(settings["output_size"]) != int(cfg.input_size):
        log.warning("dataset %s is %d px but input_size is %d: the network runs at the dataset's size",
                    path, settings["output_size"], cfg.input_size)
    check_depth_input(cfg, path, settings, start, cfg.get("init_from"))
    data_cfg = OmegaConf.to_container(cfg.data, resolve=True)
    data_cfg.pop("depth_input", None)             # a property of the file, checked above
    datamodule = hydra.utils.instantiate(data_cfg, path=path, _convert_="all")
    datamodule.setup("fit")
    from .provenance import training_record
    from ..tactile import FSRModel
    record = training_record(path, datamodule.split_info.train, FSRModel(**settings["fsr"]))
    module = build_module(cfg, settings, record)
    if start is not None:
        init_weights(module, start, cfg.init_from)
    checkpoint_criterion(cfg, record)
    callbacks = instantiate_all(cfg.get("callbacks"))
    validate = len(datamodule.split_info.val) > 0
    if not validate:               # e.g. data.val_fraction=0 to fine-tune on every one of a few real images
        log.info("no validation images (data.val_fraction=%s): no best checkpoint is kept, the last one is used",
                 cfg.data.get("val_fraction"))
        callbacks = [c for c in callbacks if not (isinstance(c, L.pytorch.callbacks.ModelCheckpoint) and c.monitor)]
    if compile_choice(cfg, net_config.get("name")):
        module.net.compile()           # in place: the checkpoint's keys stay the network's own
        callbacks.append(CompileTime())
        log.info("trainer.compile: the network is compiled with torch.compile (inductor)")
    if not cfg.trainer.get("enable_progress_bar", True):   # Lightning refuses a bar callback then
        callbacks = [c for c in callbacks if not isinstance(c, L.pytorch.callbacks.ProgressBar)]
    trainer: L.Trainer = hydra.utils.instantiate(cfg.trainer, callbacks=callbacks,
                                                 logger=instantiate_all(cfg.get("logger")) or False,
                                                 **({} if validate else {"limit_val_batches": 0}))
    trainer.fit(module, datamodule=datamodule, ckpt_path=cfg.get("ckpt_path"))
    result = {"output_dir": cfg.paths.output_dir, "data": path, "global_step": trainer.global_step,
              "network": network_display_name(module.hparams.net_config)}
    ckpts = [c for c in trainer.checkpoint_callbacks if c.monitor is not None]
    last = [c for c in trainer.checkpoint_callbacks if c.monitor is None]
    if (ckpts or last) and not cfg.trainer.get("fast_dev_run"):
        result["last_checkpoint"] = last[0].last_model_path or last[0].best_model_path if last else ""
        result["best_checkpoint"] = (ckpts[0].best_model_path if ckpts else "") or result["last_checkpoint"]
        log.info("best checkpoint: %s", result["best_checkpoint"])
        if cfg.get("test") and result["best_checkpoint"] and not len(datamodule.split_info.test):
            log.warning("no test images (data.test_fraction=%s): the test is skipped", cfg.data.get("test_fraction"))
        elif cfg.get("test") and result["best_checkpoint"]:
            # the same test_step as evaluate.py, on the training devices, once over all processes
            from .evaluate import test_report
            trainer.test(module, datamodule=datamodule, ckpt_path=result["best_checkpoint"], verbose=False)
            precision = "bf16" if str(cfg.trainer.precision).startswith("bf16") else "32"
            result["metrics"] = test_report(trainer, module, datamodule, Path(cfg.paths.output_dir) / "test", precision)
    return result
