"""The trained models shipped in ``checkpoints/``: put one there, and measure each on data it was
not trained on (the figures of its model card).

    python benchmarks/shipped.py ship sim_only_grasp outputs/RUN/checkpoints/last.ckpt
    python benchmarks/shipped.py measure --real ../data/cornell --jacquard ../data/jacquard \
        --biotac ../data/tactile/bts3_palmside/biotac-palmside-grasps.csv

``ship NAME FILE`` copies a training checkpoint (``.ckpt``: slimmed to what loading and planning
read, ``tvgd.models.checkpoints.slim_checkpoint``) or a scikit-learn model (``.skops``) to
``checkpoints/NAME.EXT`` and writes its SHA-256 into ``checkpoints/SHA256SUMS``.

``measure`` writes ``benchmarks/results/shipped.json``: for each shipped grasp network its IoU
accuracy (%) on the real Cornell images (the development half, pcd0100-0109, and the report half,
pcd0110-0119, each alone; every model card says which half it saw) and on the Jacquard object,
the network once and with its maps averaged over quarter turns; for the stability model its
accuracy on the real BioTac table it was trained on (a training-set figure: its held-out figures
are the study's, on its card). ``tests/test_shipped_models.py`` recomputes them.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import tempfile
from pathlib import Path

from _machine import machine, record_results, run_main
from sim_to_real import cornell_halves, h5, iou_accuracy, subset

CHECKPOINTS = Path(__file__).resolve().parents[1] / "checkpoints"
SUMS = CHECKPOINTS / "SHA256SUMS"


def sha256(path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_sums(path: Path = SUMS) -> dict[str, str]:
    """``file name -> SHA-256`` from a ``sha256sum``-style file (``HASH  NAME`` per line)."""
    if not path.is_file():
        return {}
    return {name: digest for digest, name in (line.split(maxsplit=1) for line in path.read_text().splitlines() if line)}


def ship(name: str, source: Path) -> Path:
    from tvgd.io.atomic import write_text_atomic
    from tvgd.models.checkpoints import slim_checkpoint
    if source.suffix not in (".ckpt", ".skops"):
        raise SystemExit(f"{source}: a .ckpt or .skops file is shipped, not {source.suffix!r}")
    out = CHECKPOINTS / f"{name}{source.suffix}"
    if source.suffix == ".ckpt":
        slim_checkpoint(source, out)
    else:
        shutil.copyfile(source, out)
    sums = {**read_sums(), out.name: sha256(out)}
    write_text_atomic(SUMS, "".join(f"{digest}  {file}\n" for file, digest in sorted(sums.items())))
    print(f"{out} ({out.stat().st_size / 1e6:.2f} MB), sha256 {sums[out.name]}")
    return out


def grasp_figures(ckpt: Path, real: Path, jacquard: Path | None, work: Path,
                  names=("cornell_dev", "cornell_report", "jacquard"), rotations=(1, 4)) -> dict:
    """IoU accuracy (%) of a shipped grasp network on the real images (``names``: the Cornell
    halves and the Jacquard object), once and with quarter turns (``rotations``)."""
    from tvgd.inputs import recorded_depth_input
    from tvgd.models.checkpoints import load_checkpoint
    hp = load_checkpoint(ckpt)["hyper_parameters"]
    data = hp.get("data_settings") or {}
    size, depth_input = int(data.get("output_size", 300)), recorded_depth_input(data)
    halves = dict(zip(("cornell_dev", "cornell_report"), cornell_halves(real)))
    tests = {name: h5(subset(real, part, work / name), work / f"{name}_{size}_{depth_input}.h5", size,
                      depth_input=depth_input) for name, part in halves.items() if name in names}
    if jacquard and "jacquard" in names:
        tests["jacquard"] = h5(jacquard, work / f"jacquard_{size}_{depth_input}.h5", size, "jacquard", 1024.0,
                               depth_input=depth_input)
    row = {}
    for name, path in tests.items():
        for turns in rotations:
            row[name + ("" if turns == 1 else f"_rot{turns}")] = f"{iou_accuracy(str(ckpt), path, rotations=turns)[0]:.1f}"
    return row


def stability_figures(model: Path, table: Path) -> dict:
    """Accuracy (%) of the shipped stability model on the real BioTac table (its training data)."""
    import numpy as np

    from tvgd.stability.models import load_model
    from tvgd.stability.table import read_tactile_table
    data = read_tactile_table(table, label_column="slipped", group_column="object", positive_label=0)
    clf = load_model(model, features=data.features.shape[1])
    return {"biotac_training_table": f"{100 * float(np.mean(clf.predict(data.features) == data.stable)):.1f}"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    s = sub.add_parser("ship", help="copy a model into checkpoints/ and record its checksum")
    s.add_argument("name")
    s.add_argument("source", type=Path)
    m = sub.add_parser("measure", help="measure every shipped model (benchmarks/results/shipped.json)")
    m.add_argument("--real", type=Path, required=True, help="a real Cornell folder (the 20 sample images)")
    m.add_argument("--jacquard", type=Path, help="a real Jacquard folder")
    m.add_argument("--biotac", type=Path, help="the real BioTac stability table (CSV)")
    a = ap.parse_args()
    if a.command == "ship":
        ship(a.name, a.source)
        return
    os.environ.setdefault("MUJOCO_GL", "egl")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for ckpt in sorted(CHECKPOINTS.glob("*.ckpt")):
            rows += [(ckpt.stem, k, v) for k, v in grasp_figures(ckpt, a.real, a.jacquard, Path(tmp)).items()]
    for model in sorted(CHECKPOINTS.glob("*.skops")):
        if a.biotac and model.stem.startswith("stability"):
            rows += [(model.stem, k, v) for k, v in stability_figures(model, a.biotac).items()]
    table = "\n".join(["| model | data | figure (%) |", "|---|---|---|"] + [f"| {m} | {d} | {v} |" for m, d, v in rows])
    print(f"Shipped models ({machine()})\n\n{table}")
    print("results:", record_results("shipped", {"figures": table}))


if __name__ == "__main__":
    run_main(main)
