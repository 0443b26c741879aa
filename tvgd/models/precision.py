"""The fastest correct numeric precision for the hardware at hand (``precision=auto``).

bf16 is faster than fp32 on CPUs with AMX or AVX-512 bf16 units (recent Xeons: 1.7-3.9x measured
for these networks' forward and training steps) and on GPUs with bf16 support, and 8-50x slower
where it is emulated (an AVX2-only CPU). So ``auto`` means:

- training: ``bf16-mixed`` on such hardware, else ``32-true``;
- inference: ``bf16`` (autocast) with channels_last on such hardware, else fp32 with channels_last.

Having bf16 units is not enough on its own: for a known network, ``auto`` takes bf16 only on
the units where it was measured to win for that network (``BF16_WINS``: faster, and in training
as accurate). On an AMD EPYC with AVX-512 bf16 and no AMX, GG-CNN plans slower in bf16 than in
fp32 and trains to lower real accuracy, while GR-ConvNet plans faster; on an AMX Xeon bf16 wins
for all three networks.

The CPU's units come from its flags (``/proc/cpuinfo``), checked against what torch reports
(``torch.backends.cpu.get_cpu_capability()`` must be at least AVX512); a GPU's from
``torch.cuda.is_bf16_supported()``. The choice is logged once, in one line; any explicit
precision overrides it.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass

import torch

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PrecisionChoice:
    training: str        # a Lightning precision: "bf16-mixed" or "32-true"
    inference: str       # a GraspPlanner precision: "bf16" or "32"
    reason: str          # the unit that decided it, e.g. "AMX", or why not


@functools.lru_cache(maxsize=1)
def cpu_flags() -> frozenset:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return frozenset(line.split(":", 1)[1].split())
    except OSError:
        pass
    return frozenset()


def choose_precision(device_type: str, capability: str | None = None, flags=None,
                     cuda_bf16: bool | None = None) -> PrecisionChoice:
    """The ``auto`` precision for ``device_type`` ("cpu" or "cuda"); the hardware facts can be
    passed in (tests), else they are read from torch and the CPU."""
    if device_type == "cuda":
        bf16 = torch.cuda.is_bf16_supported() if cuda_bf16 is None else cuda_bf16
        return (PrecisionChoice("bf16-mixed", "bf16", "GPU with bf16") if bf16
                else PrecisionChoice("32-true", "32", "GPU without bf16"))
    capability = torch.backends.cpu.get_cpu_capability() if capability is None else capability
    flags = cpu_flags() if flags is None else frozenset(flags)
    if capability.startswith("AVX512"):
        if "amx_bf16" in flags:
            return PrecisionChoice("bf16-mixed", "bf16", "AMX")
        if "avx512_bf16" in flags:
            return PrecisionChoice("bf16-mixed", "bf16", "AVX-512 bf16")
    return PrecisionChoice("32-true", "32", f"CPU capability {capability}, no bf16 units: bf16 would be emulated")


def device_type(accelerator) -> str:
    """"cuda" or "cpu": what a Lightning ``accelerator`` setting ("auto", "gpu", "cpu", ...) runs on."""
    if accelerator in ("gpu", "cuda") or (accelerator in (None, "auto") and torch.cuda.is_available()):
        return "cuda"
    return "cpu"


# (network, kind) -> the CPU bf16 units (``PrecisionChoice.reason``) where bf16 was measured to win
# for that network: ``benchmarks/networks.py --sections precision`` (speed, side by side) and, for
# training, real accuracy after the same steps (``benchmarks/sim_only.py``, ``sim_to_real.py``).
# - AMX (Intel Xeon, 2 cores): bf16 1.7-2.7x faster training and 2.2-3.9x faster inference for
#   all three networks, their IoU and force accuracy unchanged (benchmarks/precision_accuracy.py);
# - AVX-512 bf16 without AMX (AMD EPYC, 2 cores, benchmarks/results/networks_precision_epyc.json):
#   GG-CNN + F plans in 30.1 ms in bf16 against 14.1 in fp32, and GG-CNN trained to lower real
#   accuracy in bf16-mixed (48.7% against 61.3% after 750 steps on 20 real images) and slower
#   end to end than fp32 compiled (14 against 10 minutes), although an eager bf16 step is 1.5x
#   faster; GR-ConvNet + F plans faster in bf16 (51.0 against 59.9 ms) and an eager bf16 step is
#   1.9x faster, but its accuracy in bf16 is not measured there, so it trains in fp32; UG-Net is
#   not measured there.
# A GPU with bf16 keeps bf16 (not measured here per network); a network not listed, the hardware rule.
BF16_WINS = {("ggcnn", "training"): {"AMX"}, ("ggcnn", "inference"): {"AMX"},
             ("grconvnet", "training"): {"AMX"}, ("grconvnet", "inference"): {"AMX", "AVX-512 bf16"},
             ("ugnet", "training"): {"AMX"}, ("ugnet", "inference"): {"AMX"}}
FP32 = {"training": "32-true", "inference": "32"}

_logged: set = set()


def resolve(precision: str, device_type: str, kind: str, network: str | None = None) -> str:
    """``precision`` itself, or for ``"auto"`` the choice for ``device_type`` (``kind``:
    "training" or "inference") and ``network`` (its registry name, e.g. "ggcnn": bf16 only
    where ``BF16_WINS`` measured it to win), logged once per process."""
    if str(precision) != "auto":
        return str(precision)
    choice = choose_precision(device_type)
    value = getattr(choice, kind)
    reason = choice.reason
    wins = BF16_WINS.get((network, kind))
    if device_type == "cpu" and value != FP32[kind] and wins is not None and choice.reason not in wins:
        value, reason = FP32[kind], f"{choice.reason}, but bf16 was measured slower or less accurate for {network} there"
    line = f"precision auto -> {value} ({reason})"
    if line not in _logged:
        _logged.add(line)
        log.info(line)
    return value
