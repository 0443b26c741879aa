"""Convert Cornell point clouds (pcdXXXX.txt) to depth images (pcdXXXXd.tiff) beside them.

Depth = Euclidean distance of each point / 1000 (millimetres -> metres); pixels without a point
are inpainted. Existing TIFFs are kept unless overwrite=true, so an interrupted run resumes.
Cornell's image-to-object list (``z.txt``, in the folder or under it) becomes ``object_ids.txt``
in the folder, which object-wise splits (``split=object``) read.

    python data_tools/cornell_pcd_to_depth.py root=PATH [overwrite=true] [workers=N]
"""

from __future__ import annotations

import re
from pathlib import Path

import hydra
from omegaconf import DictConfig

from tvgd.datasets.build import CORNELL_OBJECT_LIST, find_cornell_object_list, read_cornell_object_list, write_object_ids
from tvgd.io import DataFormatError, pcd_to_depth, write_depth
from tvgd.parallel import ordered_map
from tvgd.pipelines.cli import check_command_line, clear_errors


def convert(args) -> Path:
    pcd, height, width = args
    out = pcd.with_name(pcd.stem + "d.tiff")
    write_depth(out, pcd_to_depth(pcd, (height, width)))  # atomic: never a half-written TIFF
    return out


@hydra.main(version_base="1.3", config_path="../conf", config_name="cornell_pcd_to_depth")
@clear_errors
def main(cfg: DictConfig) -> None:
    root = Path(cfg.root)
    if not root.is_dir():
        raise DataFormatError(root, "folder not found")
    clouds = sorted(p for p in root.rglob("pcd*.txt") if re.fullmatch(r"pcd\d+\.txt", p.name))
    todo = [p for p in clouds if cfg.overwrite or not p.with_name(p.stem + "d.tiff").exists()]
    print(f"{len(clouds)} point clouds, {len(todo)} to convert")
    tasks = [(p, cfg.height, cfg.width) for p in todo]
    for _ in ordered_map(convert, tasks, cfg.workers, desc="convert", unit="cloud"):
        pass
    # object-wise splits need each image's object: from Cornell's own list (z.txt), once
    ids = root / "object_ids.txt"
    listed = None if ids.exists() else find_cornell_object_list(root)
    if listed is not None:
        mapping = read_cornell_object_list(listed)
        write_object_ids(ids, mapping)
        print(f"{ids}: {len(mapping)} images of {len(set(mapping.values()))} objects, from {listed}")
    elif not ids.exists():
        print(f"no {CORNELL_OBJECT_LIST} (Cornell's image-to-object list) under {root}: object-wise splits "
              "(split=object) will use contiguous blocks of images; put it there and run again for true object ids")


if __name__ == "__main__":
    check_command_line("cornell_pcd_to_depth")
    main()
