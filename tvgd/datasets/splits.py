"""Train / validation / test splits over images: image-wise, object-wise and k-fold.

Splits are made on images, never on augmented copies; the data module then takes every copy of
a training image and only the un-augmented copy of validation and test images.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from sklearn.model_selection import GroupKFold, GroupShuffleSplit, KFold, train_test_split
from ..errors import SettingsError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Split:
    train: np.ndarray
    val: np.ndarray
    test: np.ndarray
    note: str  # how the split was made, for logs and metrics.json


def _holdout(idx, groups, fraction, mode, seed):
    """Split ``idx`` into (rest, held-out) of about ``fraction`` (1: all of it held out)."""
    if fraction >= 1:
        return idx[:0], idx
    if fraction <= 0 or len(idx) < 2:
        return idx, idx[:0]
    if mode == "image":
        rest, held = train_test_split(idx, test_size=fraction, random_state=seed, shuffle=True)
        return np.sort(rest), np.sort(held)
    if mode == "object":
        if len(np.unique(groups)) < 2:
            raise SettingsError("object-wise split needs at least 2 objects, found 1")
        splitter = GroupShuffleSplit(n_splits=1, test_size=fraction, random_state=seed)
        rest, held = next(splitter.split(idx, groups=groups))
        return idx[rest], idx[held]
    # contiguous blocks: the held-out block is the last one, as the reference repositories do
    n_held = max(1, int(round(len(idx) * fraction)))
    return idx[:-n_held], idx[-n_held:]


def split_images(object_ids, mode: str = "image", test_fraction: float = 0.1, val_fraction: float = 0.1,
                 folds: int | None = None, fold: int = 0, seed: int = 0) -> Split:
    """Split images ``0..N-1`` (in dataset order) given one object id per image (-1: unknown).

    ``mode="object"`` keeps every object on one side. Without object ids it falls back to
    contiguous blocks of the sorted images (neighbouring Cornell images mostly show the same
    object), and says so in ``note``. With ``folds`` the test set is fold ``fold`` of a k-fold
    partition; validation is then taken from the remaining images in the same way.
    """
    object_ids = np.asarray(object_ids)
    n = len(object_ids)
    idx = np.arange(n)
    if mode not in ("image", "object"):
        raise SettingsError(f"split must be 'image' or 'object', got {mode!r}")
    kind = mode
    if mode == "object" and (object_ids < 0).any():
        kind = "blocks"
        note = "object-wise split by contiguous blocks of the sorted images (no object-id mapping given)"
        log.warning(note)
    elif mode == "object":
        note = f"object-wise split over {len(np.unique(object_ids))} object ids"
    else:
        note = "image-wise split (shuffled images)"
    if folds is not None:
        if not 0 <= fold < folds:
            raise SettingsError(f"fold must be in 0..{folds - 1}, got {fold}")
        if kind == "image":
            splitter = KFold(folds, shuffle=True, random_state=seed).split(idx)
        elif kind == "object":
            splitter = GroupKFold(folds, shuffle=True, random_state=seed).split(idx, groups=object_ids)
        else:
            splitter = KFold(folds, shuffle=False).split(idx)
        rest, test = list(splitter)[fold]
        note += f", fold {fold} of {folds}"
    else:
        rest, test = _holdout(idx, object_ids, test_fraction, kind, seed)
    # the validation fraction is of the whole set, taken from what the test set left
    val_share = val_fraction * n / max(len(rest), 1)
    train, val = _holdout(np.asarray(rest), object_ids[rest], min(val_share, 0.5), kind, seed + 1)
    return Split(np.sort(train), np.sort(val), np.sort(np.asarray(test)), note)
