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


def record_results(name: str, tables: dict, argv=None) -> str:
    """Write a benchmark's Markdown tables to ``benchmarks/results/NAME.json`` with today's date,
    this machine and the command, for ``report.py`` to check the README against."""
    import datetime
    import json
    import shlex
    import sys
    from pathlib import Path
    argv = sys.argv if argv is None else argv
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    path = out / f"{name}.json"
    command = "python " + " ".join(shlex.quote(a) for a in [f"benchmarks/{Path(argv[0]).name}", *argv[1:]])
    result = {"name": name, "date": datetime.date.today().isoformat(), "machine": machine(), "command": command,
              "tables": {k: v.strip() + "\n" for k, v in tables.items()}}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result, indent=1) + "\n")
    tmp.replace(path)
    return str(path)
