"""Speed of the HDF5 dataset builder: images per second for 1 and 2 workers, and what the
crash-safe chunk files cost (the time spent joining them into the output).

    python benchmarks/build.py [--root ../shared/data/cornell] [--copies 4] [--size 336]

Without ``--root`` it writes 40 synthetic Cornell-format images first.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from _machine import machine, recorded
import tvgd.datasets.build as build
from tvgd.datasets import BuildSettings, build_grasp_dataset, write_synthetic_cornell


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--root", default=None)
    p.add_argument("--copies", type=int, default=4)
    p.add_argument("--size", type=int, default=336)
    a = p.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="tvgd_build_bench_"))
    try:
        root = Path(a.root) if a.root else write_synthetic_cornell(tmp / "cornell", n_images=40, seed=0)
        settings = BuildSettings(output_size=a.size, augment_copies=a.copies)
        join = build._join
        spent = [0.0]

        def timed_join(*args, **kwargs):
            t = time.perf_counter()
            out = join(*args, **kwargs)
            spent[0] += time.perf_counter() - t
            return out

        build._join = timed_join
        rows = []
        for workers in (1, 2):
            spent[0] = 0.0
            t0 = time.perf_counter()
            out = build_grasp_dataset(root, tmp / f"w{workers}.h5", settings, workers=workers, progress=False)
            total = time.perf_counter() - t0
            n = len(build.find_cornell_samples(root))
            rows.append((workers, n, total, spent[0], out.stat().st_size / 1e6))
        print(f"machine: {machine()}; {root}; output {a.size} px, {a.copies} augmented copies per image")
        print("\n| workers | images | total (s) | images / s | joining the chunks (s) | share | file (MB) |")
        print("|---|---|---|---|---|---|---|")
        for workers, n, total, joined, mb in rows:
            print(f"| {workers} | {n} | {total:.2f} | {n / total:.1f} | {joined:.2f} | {joined / total:.0%} | {mb:.0f} |")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    with recorded("build"):
        main()
