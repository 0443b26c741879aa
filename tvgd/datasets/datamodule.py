"""LightningDataModule over a grasp HDF5 file."""

from __future__ import annotations

import logging

import lightning as L
import numpy as np
import torch
from lightning.pytorch.overrides.distributed import UnrepeatedDistributedSampler
from torch.utils.data import DataLoader

from .hdf5 import GraspH5Dataset, check_finite_depth, collate_grasps, normalise_batch, open_grasp_file
from .splits import Split, split_images
from ..errors import DataFormatError, SettingsError

log = logging.getLogger(__name__)


class GraspDataModule(L.LightningDataModule):
    """Train / val / test loaders over one dataset file.

    The split is made on source images (``split="image"`` or ``"object"``, optionally k-fold).
    Training uses every stored copy of its images (``use_stored_copies``) as stored and, with
    ``online_augment``, gives each un-augmented image a fresh random rotation and zoom every time
    it is drawn: every training item carries exactly one draw of the augmentation. Validation and
    test use only the un-augmented copy and are never augmented.

    A batch leaves the loaders compact (uint8 RGB, float16 maps) and is normalised on the device
    it was moved to, in ``on_after_batch_transfer``; ``datasets[name].rectangles(row)`` are the
    un-augmented rectangles of a stored row.
    """

    def __init__(self, path: str, batch_size: int = 8, split: str = "image", test_fraction: float = 0.1,
                 val_fraction: float = 0.1, folds: int | None = None, fold: int = 0, seed: int = 0,
                 online_augment: bool = False, use_stored_copies: bool = True,
                 rotations_deg=(0.0, 90.0, 180.0, 270.0), zoom_range=(0.5, 1.0),
                 num_workers: int = 0, pin_memory: bool | None = None, persistent_workers: bool = True):
        super().__init__()
        if split not in ("image", "object"):
            raise SettingsError(f"split must be 'image' or 'object', got {split!r}")
        if batch_size < 1:
            raise SettingsError(f"data.batch_size must be at least 1, got {batch_size!r}")
        # test_fraction 1 is evaluation's "every image of the file" (evaluate.py test_fraction=1)
        for name, value, top in (("test_fraction", test_fraction, 1), ("val_fraction", val_fraction, 0.999999)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= top:
                raise SettingsError(f"data.{name} must be a fraction in [0, 1{']' if top == 1 else ')'}, got {value!r}")
        if test_fraction < 1 and test_fraction + val_fraction >= 1:
            raise SettingsError(f"data.test_fraction + data.val_fraction must leave images to train on (sum below 1), "
                                f"got {test_fraction} + {val_fraction}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SettingsError(f"seed must be a whole number, 0 or more, got {seed!r}")
        if folds is not None and (isinstance(folds, bool) or not isinstance(folds, int) or folds < 2
                                  or not 0 <= fold < folds):
            raise SettingsError(f"data.folds must be a whole number of at least 2 and fold in [0, folds), got folds="
                                f"{folds!r}, fold={fold!r}")
        self.save_hyperparameters()
        self.split_info: Split | None = None
        self.datasets: dict[str, GraspH5Dataset] = {}

    def _rows(self):
        with open_grasp_file(self.hparams.path) as f:
            image_index = f["image_index"][:]
            copy = f["copy"][:]
            object_id = f["object_id"][:]
        # every source image has at least one row, so its index is below the row count: checked
        # before an array of that size is made (one index of 2**31 would ask for 16 GiB)
        if len(image_index) and (image_index.min() < 0 or image_index.max() >= len(image_index)
                                 or not np.issubdtype(image_index.dtype, np.integer)):
            raise DataFormatError(self.hparams.path, f"image_index holds values in [{image_index.min()}, "
                                                     f"{image_index.max()}], expected whole numbers in [0, "
                                                     f"{len(image_index)}) (one per source image, below the rows)")
        if not len(copy) == len(object_id) == len(image_index):
            raise DataFormatError(self.hparams.path, f"image_index, copy and object_id have {len(image_index)}, "
                                                     f"{len(copy)} and {len(object_id)} rows; one per sample expected")
        n_images = int(image_index.max()) + 1 if len(image_index) else 0
        per_image_object = np.full(n_images, -1)
        per_image_object[image_index] = object_id
        return image_index, copy, per_image_object

    def setup(self, stage: str | None = None):
        if self.datasets:
            return
        hp = self.hparams
        check_finite_depth(hp.path)                 # before a NaN depth trains (or tests) silently
        image_index, copy, objects = self._rows()
        self.split_info = split_images(objects, hp.split, hp.test_fraction, hp.val_fraction, hp.folds, hp.fold, hp.seed)
        log.info("%s: %d train / %d val / %d test images", self.split_info.note,
                 len(self.split_info.train), len(self.split_info.val), len(self.split_info.test))

        def rows(images, all_copies):
            keep = np.isin(image_index, images) & ((copy == 0) | all_copies)
            return np.nonzero(keep)[0]

        aug = dict(rotations_deg=hp.rotations_deg, zoom_range=hp.zoom_range)
        self.datasets = {
            "train": GraspH5Dataset(hp.path, rows(self.split_info.train, hp.use_stored_copies),
                                    augment=hp.online_augment, **aug),
            "val": GraspH5Dataset(hp.path, rows(self.split_info.val, False), with_rectangles=True),
            "test": GraspH5Dataset(hp.path, rows(self.split_info.test, False), with_rectangles=True),
        }

    def _loader(self, name: str, shuffle: bool) -> DataLoader:
        hp = self.hparams
        pin = torch.cuda.is_available() if hp.pin_memory is None else hp.pin_memory
        sampler = None
        trainer = getattr(self, "trainer", None)
        if name != "train" and trainer is not None and trainer.world_size > 1:
            # every image exactly once over the processes (the default sampler pads with repeats)
            sampler = UnrepeatedDistributedSampler(self.datasets[name], num_replicas=trainer.world_size,
                                                   rank=trainer.global_rank, shuffle=False)
        return DataLoader(self.datasets[name], batch_size=hp.batch_size, shuffle=shuffle and sampler is None,
                          sampler=sampler, collate_fn=collate_grasps, num_workers=hp.num_workers, pin_memory=pin,
                          persistent_workers=hp.persistent_workers and hp.num_workers > 0)

    def on_after_batch_transfer(self, batch, dataloader_idx: int):
        # normalise on the device the batch was moved to (the GPU when training on one)
        return normalise_batch(batch)

    def train_dataloader(self):
        return self._loader("train", shuffle=True)

    def val_dataloader(self):
        return self._loader("val", shuffle=False)

    def test_dataloader(self):
        return self._loader("test", shuffle=False)
