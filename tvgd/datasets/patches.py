"""The grasp-patch VAE's data: a LightningDataModule over an array of patches and its split, as
``GraspDataModule`` serves the grasp networks."""

from __future__ import annotations

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, TensorDataset

from ..errors import SettingsError


class PatchDataModule(L.LightningDataModule):
    """Patches ``(N, C, S, S)`` float32 split into ``train_rows`` and ``val_rows`` (index arrays,
    e.g. by scene). Training batches are shuffled, and the last incomplete one is dropped when
    there is more than one batch (a batch of one breaks batch norm)."""

    def __init__(self, patches: np.ndarray, train_rows, val_rows, batch_size: int = 64, num_workers: int = 0):
        super().__init__()
        if batch_size < 1 or num_workers < 0:
            raise SettingsError(f"batch_size must be positive and num_workers 0 or more, got {batch_size}, "
                                f"{num_workers}")
        patches = torch.as_tensor(np.asarray(patches, dtype=np.float32))
        self.train_set = TensorDataset(patches[np.asarray(train_rows, dtype=np.int64)])
        self.val_set = TensorDataset(patches[np.asarray(val_rows, dtype=np.int64)])
        self.batch_size, self.num_workers = int(batch_size), int(num_workers)

    def train_dataloader(self) -> DataLoader:
        return DataLoader(self.train_set, batch_size=self.batch_size, shuffle=True, num_workers=self.num_workers,
                          drop_last=len(self.train_set) > self.batch_size)

    def val_dataloader(self) -> DataLoader:
        return DataLoader(self.val_set, batch_size=self.batch_size, num_workers=self.num_workers)
