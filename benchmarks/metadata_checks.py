"""What the checks on files' metadata cost a normal run: a checkpoint load and a mesh-library load,
each beside the same load without the new checks, in one run (ratios; these machines are shared).

    python benchmarks/metadata_checks.py [--repeats 15] [--objects 1000] [--out RESULTS.json]

- checkpoint: ``load_checkpoint`` of a GG-CNN + F checkpoint (written here, with a training
  record) against ``torch.load`` of the same file alone, and the record's schema check alone
  (``checked_training_record``).
- mesh library: ``load_mesh_library`` of a synthetic library (``--objects`` objects of 4 convex
  parts of 40 vertices, the size of random_urdfs') against reading the JSON and making the arrays
  only, what the reader did before every part was checked.
Each is timed ``--repeats`` times, interleaved, and the median is shown.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _machine import machine, record_results

from tvgd.io.records import checked_training_record
from tvgd.models import build_network
from tvgd.models.checkpoints import load_checkpoint
from tvgd.sim.assets import load_mesh_library

RECORD = {"data": "data/sim300f_160c.h5", "train_images": 240,
          "simulation": {"stream": "train", "seed": 0, "n_scenes": 300, "families": ["carton", "felt", "metal"],
                         "safety_factor": 1.5, "dataset_version": 2},
          "label_force_n": {"grasps": 2301, "median": 1.63, "median_by_family": {"carton": 6.9, "felt": 0.96},
                            "learnability_r2": 0.59},
          "fixed95_force_n": 19.84}


def write_checkpoint(path: Path) -> Path:
    spec = {"name": "ggcnn", "inputs": "rgbd", "force_channels": 1}
    net = build_network(spec)
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()},
                "hyper_parameters": {"net_config": spec, "width_scale": 150.0, "training_data": RECORD}}, path)
    return path


def write_library(path: Path, objects: int) -> Path:
    rng = np.random.default_rng(0)
    entries = {}
    for i in range(objects):
        parts = [np.round(rng.normal(size=3) * 0.01 + rng.uniform(-0.01, 0.01, (40, 3)), 6).tolist() for _ in range(4)]
        entries[f"obj{i:04d}"] = {"parts": parts, "hull_approximated": False, "scale": 1.0, "file": f"obj{i:04d}.obj"}
    path.write_text(json.dumps({"format": "tvgd mesh library 1", "source": "synthetic", "licence": "none",
                                "max_parts": 16, "objects": entries, "skipped": {}}))
    return path


def unchecked_library(path: Path) -> dict:
    library = json.loads(path.read_text())
    return {name: tuple(np.asarray(p, dtype=float) for p in e["parts"]) for name, e in library["objects"].items()}


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--objects", type=int, default=1000)
    ap.add_argument("--out", help="also write the table as JSON here")
    ap.add_argument("--record", metavar="NAME", help="write benchmarks/results/NAME.json for report.py")
    args = ap.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = write_checkpoint(Path(tmp) / "ggcnn_force.ckpt")
        library = write_library(Path(tmp) / "meshes.json", args.objects)
        load_checkpoint(ckpt), load_mesh_library.__wrapped__(str(library))       # imports, caches warm
        runs = {"checkpoint: torch.load": lambda: torch.load(ckpt, map_location="cpu", weights_only=True),
                "checkpoint: load_checkpoint (all checks)": lambda: load_checkpoint(ckpt),
                "checkpoint: training record schema only": lambda: checked_training_record(RECORD, ckpt),
                "mesh library: JSON + arrays (no checks)": lambda: unchecked_library(library),
                "mesh library: load_mesh_library (every part checked)":
                    lambda: load_mesh_library.__wrapped__(str(library))}
        times = {k: [] for k in runs}
        for _ in range(args.repeats):
            for name, fn in runs.items():
                times[name].append(timed(fn))
    ms = {k: 1e3 * statistics.median(v) for k, v in times.items()}
    rows = [f"| {k} | {v:.2f} |" for k, v in ms.items()]
    ratio_ckpt = ms["checkpoint: load_checkpoint (all checks)"] / ms["checkpoint: torch.load"]
    ratio_mesh = ms["mesh library: load_mesh_library (every part checked)"] / ms["mesh library: JSON + arrays (no checks)"]
    table = "\n".join([f"Machine: {machine()}; one thread; median of {args.repeats}; "
                       f"mesh library of {args.objects} objects x 4 parts x 40 vertices", "",
                       "| load | ms |", "|---|---:|", *rows,
                       f"| ratio: checkpoint, checked / torch.load | {ratio_ckpt:.2f} |",
                       f"| ratio: mesh library, checked / unchecked | {ratio_mesh:.2f} |"])
    print(table)
    if args.out:
        Path(args.out).write_text(json.dumps({"ms": ms, "ratio_checkpoint": ratio_ckpt, "ratio_mesh": ratio_mesh,
                                              "machine": machine()}, indent=1))
    if args.record:
        print("recorded:", record_results(args.record, {"metadata_checks": table}))


if __name__ == "__main__":
    main()
