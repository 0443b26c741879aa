"""One line naming the machine a benchmark ran on: the CPU, its vector and matrix units, cores."""

import os
import platform

_UNITS = ("avx2", "avx512f", "avx512_bf16", "amx_bf16")   # what decides fp32 / bf16 speed on a CPU


def cpu_flags() -> set:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("flags"):
                return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def machine() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    units = [u for u in _UNITS if u in cpu_flags()]
    try:
        import torch
        capability = f"torch CPU capability {torch.backends.cpu.get_cpu_capability()}"
    except ImportError:
        capability = "torch not installed"
    return (f"{model} ({', '.join(units) or 'no AVX2'}; {capability}), {os.cpu_count()} cores, "
            f"Python {platform.python_version()}")
