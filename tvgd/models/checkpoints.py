"""Reading and writing trained networks without ever running code from the file.

A training checkpoint holds tensors and plain data only (the state dict, the network spec of
``tvgd.models.registry``, the dataset's pre-/post-processing constants) and is read with
``torch.load(..., weights_only=True)``. Weights for sharing are a ``.safetensors`` file with a
``.json`` config beside it. In both, the network is named by a registry key; anything else is
refused with a one-line ``DataFormatError``.

The network a file names is first built on PyTorch's ``meta`` device, which allocates nothing,
and its parameter names and shapes are compared with the tensors the file really stores. Only
a file whose weights fit is built for real, so a few bytes of metadata naming a huge network
cannot make the loader allocate gigabytes.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from ..errors import first_line
from ..io import DataFormatError, atomic_path, write_text_atomic
from ..io.records import checked_data_settings, checked_datamodule_record, checked_training_record
from .registry import build_network, check_network_spec

SHARED_KEYS = ("net_config", "data_settings", "width_scale", "fsr")


def _checked_spec(meta: dict, path: Path) -> dict:
    if not isinstance(meta, dict) or "net_config" not in meta:
        raise DataFormatError(path, "no network config (net_config) in it: not a tvgd checkpoint")
    try:
        check_network_spec(meta["net_config"], source="net_config")
    except ValueError as e:
        raise DataFormatError(path, str(e)) from None
    return meta["net_config"]


def checked_network(spec: dict, shapes: dict, path, source: str = "net_config") -> torch.nn.Module:
    """The network ``spec`` names, built only after its parameters are checked, on the ``meta``
    device, against ``shapes`` (name -> shape of the tensors the file stores)."""
    path = Path(path)
    try:
        with torch.device("meta"):
            skeleton = build_network(spec, source=source)
    except Exception as e:            # a negative width, a bad option: the constructor's own error
        first = first_line(e)
        raise DataFormatError(path, f"{source} {spec} does not describe a network that can be built "
                                    f"({first})") from None
    mismatch = shape_mismatch({k: v.shape for k, v in skeleton.state_dict().items()}, shapes)
    if mismatch:
        raise DataFormatError(path, f"its weights do not fit the network {spec} it names ({mismatch})")
    return build_network(spec, source=source)


def shape_mismatch(want: dict, stored: dict) -> str | None:
    """How the tensors a file stores (name -> shape) differ from a network's, or None when they fit."""
    want = {k: tuple(v) for k, v in want.items()}
    stored = {k: tuple(v) for k, v in stored.items()}
    missing = [k for k in want if k not in stored]
    extra = [k for k in stored if k not in want]
    wrong = [k for k in want if k in stored and stored[k] != want[k]]
    if missing:
        return f"missing tensors {missing[:3]}"
    if extra:
        return f"unexpected {extra[:3]}"
    if wrong:
        return f"{wrong[0]} is {stored[wrong[0]]} where the network has {want[wrong[0]]}"
    return None


def _check_constants(meta: dict, path: Path) -> None:
    """The pre-/post-processing constants a checkpoint or exported config carries."""
    import math

    from ..tactile import FSRModel
    scale = meta.get("width_scale", 150.0)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not math.isfinite(scale) or scale <= 0:
        raise DataFormatError(path, f"width_scale must be a positive number of pixels, got {scale!r}")
    fsr = meta.get("fsr") or {}
    if not isinstance(fsr, dict):
        raise DataFormatError(path, f"fsr must be a mapping of the sensor constants, got {type(fsr).__name__}")
    try:
        FSRModel(**fsr)
    except (TypeError, ValueError) as e:
        raise DataFormatError(path, f"fsr constants {fsr}: {e}") from None


def load_checkpoint(path) -> dict:
    """A training checkpoint, loaded as tensors and plain data (no code runs), with its network
    spec checked."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "checkpoint not found")
    with open(path, "rb") as f:
        if f.read(4) != b"PK\x03\x04":         # torch.save writes a zip archive
            raise DataFormatError(path, "not a checkpoint torch can read (not a torch.save archive)")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises several kinds here, with multi-line advice
        first = first_line(e)
        if "Weights only load failed" in first or "weights_only" in str(e):
            raise DataFormatError(path, "holds objects other than tensors and plain data (a pickled model?); "
                                        "refused without running any of it") from None
        raise DataFormatError(path, f"not a checkpoint torch can read ({first})") from None
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get("state_dict"), dict):
        raise DataFormatError(path, "no state_dict in it: not a tvgd training checkpoint")
    state = ckpt["state_dict"]
    not_tensors = [k for k, v in state.items() if not isinstance(v, torch.Tensor)]
    if not_tensors:
        raise DataFormatError(path, f"state_dict entries {not_tensors[:3]} are not tensors")
    check_weights_compute(state, path)
    others = [k for k in state if not str(k).startswith("net.")]
    if others:
        raise DataFormatError(path, f"state_dict holds entries {others[:3]} besides the network's (net.*): "
                                    "not a tvgd training checkpoint, or edited")
    hp = ckpt.get("hyper_parameters")
    spec = _checked_spec(hp, path)
    _check_constants(hp, path)
    if hp.get("training_data") is not None:        # its provenance, before anything reads it
        hp["training_data"] = checked_training_record(hp["training_data"], path)
    if hp.get("data_settings") is not None:        # the planner resizes to these: bounded before any allocation
        hp["data_settings"] = checked_data_settings(hp["data_settings"], path)
    if ckpt.get("datamodule_hyper_parameters") is not None:   # evaluate.py rebuilds the test split from these
        ckpt["datamodule_hyper_parameters"] = checked_datamodule_record(ckpt["datamodule_hyper_parameters"], path)
    checked_network(spec, {k[len("net."):]: v.shape for k, v in state.items()}, path)
    return ckpt


def check_weights_compute(state: dict, path) -> None:
    """Weights that can compute: every tensor a floating type, every value finite. A file whose
    weights are NaN or were cast to integers would otherwise evaluate to normal-looking zeros.
    Integer buffers a network keeps (a batch-norm's step count) are the one exception."""
    for name, tensor in state.items():
        if not torch.is_floating_point(tensor):
            if str(name).endswith("num_batches_tracked"):
                continue
            raise DataFormatError(path, f"weight {name} is {str(tensor.dtype).replace('torch.', '')}, expected a "
                                        "floating type (float32, float16 or bfloat16)")
        if tensor.numel() and not bool(torch.isfinite(tensor).all()):
            bad = int((~torch.isfinite(tensor)).sum())
            raise DataFormatError(path, f"weight {name} has {bad} of {tensor.numel()} values NaN or infinite: these "
                                        "weights cannot compute a prediction")


def _load_weights(net: torch.nn.Module, state: dict, path: Path) -> torch.nn.Module:
    try:
        net.load_state_dict(state)
    except RuntimeError as e:
        raise DataFormatError(path, f"its weights do not fit the network it names ({str(e).splitlines()[0]})") from None
    return net.eval()


def network_from_checkpoint(ckpt: dict, path="checkpoint") -> torch.nn.Module:
    """The trained network of a checkpoint returned by ``load_checkpoint`` (which has checked that
    its weights fit the network it names)."""
    state = {k[len("net."):]: v for k, v in ckpt["state_dict"].items() if k.startswith("net.")}
    return _load_weights(build_network(ckpt["hyper_parameters"]["net_config"]), state, Path(path))


def export_safetensors(ckpt_path, out_path) -> tuple[Path, Path]:
    """Weights for sharing: ``OUT.safetensors`` (the network's tensors) and ``OUT.json`` beside it
    (the network spec and pre-/post-processing constants). Loading them runs no code."""
    from safetensors.torch import save_file

    ckpt = load_checkpoint(ckpt_path)
    net = network_from_checkpoint(ckpt, ckpt_path)
    out = Path(out_path).with_suffix(".safetensors")
    with atomic_path(out) as tmp:
        save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(tmp))
    hp = ckpt["hyper_parameters"]
    config = out.with_suffix(".json")
    write_text_atomic(config, json.dumps({k: hp.get(k) for k in SHARED_KEYS}, indent=2) + "\n")
    return out, config


def load_safetensors(path) -> tuple[torch.nn.Module, dict]:
    """The network and its config from ``export_safetensors``'s pair of files."""
    from safetensors import SafetensorError, safe_open
    from safetensors.torch import load_file

    path = Path(path)
    config = path.with_suffix(".json")
    for p in (path, config):
        if not p.is_file():
            raise DataFormatError(p, "not found (export_safetensors writes both the .safetensors and the .json)")
    try:
        meta = json.loads(config.read_text())
    except (ValueError, UnicodeDecodeError) as e:
        raise DataFormatError(config, f"not valid JSON ({e})") from None
    spec = _checked_spec(meta, config)
    _check_constants(meta, config)
    if meta.get("data_settings") is not None:
        meta["data_settings"] = checked_data_settings(meta["data_settings"], config)
    try:
        with safe_open(str(path), "pt") as f:
            shapes = {k: tuple(f.get_slice(k).get_shape()) for k in f.keys()}
        net = checked_network(spec, shapes, path)
        state = load_file(str(path))
    except (SafetensorError, OSError) as e:
        raise DataFormatError(path, f"not a safetensors file ({e})") from None
    check_weights_compute(state, path)
    return _load_weights(net, state, path), meta


# what a shipped checkpoint keeps: all that loading, planning and evaluate.py read
SHIPPED_KEYS = ("state_dict", "hyper_parameters", "datamodule_hyper_parameters", "epoch", "global_step",
                "pytorch-lightning_version")


def slim_checkpoint(src, dst) -> Path:
    """A training checkpoint made fit to ship: the network's weights, its hyper-parameters and
    the data module's settings (``SHIPPED_KEYS``), without the optimizer's and the callbacks'
    state, which only resuming the training needs (about half the file). ``src`` is checked as
    every checkpoint is; the copy loads the same network."""
    load_checkpoint(src)                                   # refused here if it is not a tvgd checkpoint
    raw = torch.load(Path(src), map_location="cpu", weights_only=True)
    dst = Path(dst)
    with atomic_path(dst) as tmp:
        torch.save({k: raw[k] for k in SHIPPED_KEYS if k in raw}, tmp)
    return dst
