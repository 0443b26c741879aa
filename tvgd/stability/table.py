"""Tactile tables: one row per grasp, a stability label, an optional group (the object) and the
taxel readings, read from CSV or HDF5 with errors that name the file, the line and the column.

CSV: a header line, then one line per grasp. By default every numeric column other than the
label and the group is a taxel; ``feature_columns`` takes a list of names or a glob pattern
(``"*_biotac_*"``) instead. A column whose first row is not a number (a note, a date) is not a
taxel; one that starts numeric and later holds text is an error.

HDF5: 1-D datasets named like the columns, or a ``features`` dataset of shape (N, ...) holding
the taxels (flattened into columns, ``map_shape`` kept), as ``build_stability_dataset`` writes.

The label says stable or not; ``positive_label`` is the value that means stable (``1`` for a
``stable`` column, ``0`` for a ``slipped`` one).
"""

from __future__ import annotations

import csv
import fnmatch
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..io.errors import DataFormatError


@dataclass
class TactileTable:
    features: np.ndarray                # (N, F) float64 taxel readings
    stable: np.ndarray                  # (N,) int 1 = stable, 0 = not
    groups: np.ndarray | None           # (N,) str object of each grasp, or None
    feature_names: list = field(default_factory=list)
    source: str = ""
    map_shape: tuple | None = None      # shape of one row's taxels as a map, e.g. (2, 8, 8), when known

    def __post_init__(self):
        n = len(self.stable)
        if self.features.ndim != 2 or len(self.features) != n or (self.groups is not None and len(self.groups) != n):
            raise ValueError(f"{self.source}: features {self.features.shape}, labels ({n},) and groups must agree")

    def __len__(self) -> int:
        return len(self.stable)

    @property
    def group_names(self) -> list[str]:
        return [] if self.groups is None else sorted(set(self.groups.tolist()))

    def subset(self, mask) -> "TactileTable":
        return TactileTable(self.features[mask], self.stable[mask], None if self.groups is None else self.groups[mask],
                            self.feature_names, self.source, self.map_shape)

    def summary(self) -> dict:
        return {"source": self.source, "grasps": len(self), "taxels": self.features.shape[1],
                "stable": int(self.stable.sum()), "unstable": int(len(self) - self.stable.sum()),
                "groups": len(self.group_names)}


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _select_features(names: list[str], candidates: list[str], feature_columns, path) -> list[str]:
    if feature_columns is None:
        return candidates
    if isinstance(feature_columns, str):
        chosen = [n for n in names if fnmatch.fnmatchcase(n, feature_columns)]
        if not chosen:
            raise DataFormatError(path, f"no column matches the feature pattern {feature_columns!r}")
        return chosen
    missing = [c for c in feature_columns if c not in names]
    if missing:
        raise DataFormatError(path, f"feature columns {missing} not found; the columns are {names[:12]}"
                                    f"{' ...' if len(names) > 12 else ''}")
    return list(feature_columns)


def _labels(raw: np.ndarray, positive_label, path, column: str) -> np.ndarray:
    values = sorted(set(raw.tolist()))
    if len(values) < 2:
        raise DataFormatError(path, f"label column {column!r} holds a single class ({values[0]!r}): "
                                    "a stability model needs stable and unstable grasps")
    if len(values) > 2:
        raise DataFormatError(path, f"label column {column!r} must hold two classes, found {len(values)}: "
                                    f"{values[:6]}")
    positive = _number(str(positive_label)) if isinstance(raw[0], float) else str(positive_label)
    if positive not in values:
        raise DataFormatError(path, f"positive_label {positive_label!r} (the value meaning stable) is not in "
                                    f"column {column!r}, which holds {values}")
    return (raw == positive).astype(np.int64)


def read_tactile_table(path, label_column: str = "stable", group_column: str | None = None,
                       feature_columns=None, positive_label=1) -> TactileTable:
    """Read a tactile table (``.csv`` or ``.h5`` / ``.hdf5``); see the module notes."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such tactile table")
    if path.suffix.lower() in (".h5", ".hdf5"):
        return _read_hdf5(path, label_column, group_column, feature_columns, positive_label)
    return _read_csv(path, label_column, group_column, feature_columns, positive_label)


def _read_csv(path: Path, label_column, group_column, feature_columns, positive_label) -> TactileTable:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2:
        raise DataFormatError(path, "expected a header line and at least one grasp per line")
    names = [n.strip() for n in rows[0]]
    for column in (label_column, group_column):
        if column is not None and column not in names:
            raise DataFormatError(path, f"no column {column!r}; the columns are {names[:12]}"
                                        f"{' ...' if len(names) > 12 else ''}", line=1)
    body = rows[1:]
    for i, row in enumerate(body):
        if len(row) != len(names):
            raise DataFormatError(path, f"{len(row)} cells where the header has {len(names)}", line=i + 2)
    first = body[0]
    numeric = [n for n, v in zip(names, first) if _number(v) is not None and n not in (label_column, group_column)]
    chosen = _select_features(names, numeric, feature_columns, path)
    if not chosen:
        raise DataFormatError(path, "no numeric taxel columns besides the label and the group")
    index = {n: k for k, n in enumerate(names)}
    cols = [index[n] for n in chosen]
    features = np.empty((len(body), len(cols)))
    for i, row in enumerate(body):
        for j, c in enumerate(cols):
            value = _number(row[c])
            if value is None or not math.isfinite(value):
                what = "is not a number" if value is None else "is not finite"
                raise DataFormatError(path, f"column {chosen[j]!r}: {row[c]!r} {what}", line=i + 2)
            features[i, j] = value
    raw_labels = [row[index[label_column]].strip() for row in body]
    numbers = [_number(v) for v in raw_labels]
    if all(v is not None for v in numbers):
        bad = [i for i, v in enumerate(numbers) if not math.isfinite(v)]
        if bad:
            raise DataFormatError(path, f"label {raw_labels[bad[0]]!r} is not finite", line=bad[0] + 2)
        labels = np.array(numbers, dtype=float)
    else:
        labels = np.array(raw_labels, dtype=object).astype(str)
    groups = None
    if group_column is not None:
        groups = np.array([row[index[group_column]].strip() for row in body]).astype(str)
        empty = np.flatnonzero(groups == "")
        if len(empty):
            raise DataFormatError(path, f"empty {group_column!r} cell", line=int(empty[0]) + 2)
    return TactileTable(features, _labels(labels, positive_label, path, label_column), groups, chosen, str(path))


def _read_hdf5(path: Path, label_column, group_column, feature_columns, positive_label) -> TactileTable:
    import h5py
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise DataFormatError(path, f"not a readable HDF5 file ({e})") from None
    with f:
        names = [k for k in f.keys() if isinstance(f[k], h5py.Dataset)]
        for column in (label_column, group_column):
            if column is not None and column not in names:
                raise DataFormatError(path, f"no dataset {column!r}; it holds {names}")
        n = f[label_column].shape[0]
        map_shape = None
        if feature_columns is None and "features" in names:
            block = f["features"][()]
            map_shape = tuple(block.shape[1:])
            features = block.reshape(len(block), -1).astype(np.float64)
            chosen = [f"features_{k}" for k in range(features.shape[1])]
        else:
            numeric = [k for k in names if k not in (label_column, group_column) and f[k].ndim == 1
                       and f[k].shape[0] == n and np.issubdtype(f[k].dtype, np.number)]
            chosen = _select_features(names, numeric, feature_columns, path)
            features = np.stack([f[k][()] for k in chosen], axis=1).astype(np.float64)
        labels = f[label_column][()]
        groups = None if group_column is None else f[group_column].asstr()[()] \
            if f[group_column].dtype.kind in "OS" else f[group_column][()].astype(str)
        feature_names = _attr_names(f, len(chosen)) or chosen
    if len(features) != n or (groups is not None and len(groups) != n):
        raise DataFormatError(path, f"datasets disagree in length: label {n}, features {len(features)}")
    bad = np.argwhere(~np.isfinite(features))
    if len(bad):
        raise DataFormatError(path, f"row {bad[0][0]} column {feature_names[bad[0][1]]!r} is not finite")
    labels = labels.astype(float) if np.issubdtype(labels.dtype, np.number) else labels.astype(str)
    return TactileTable(features, _labels(labels, positive_label, path, label_column),
                        None if groups is None else np.asarray(groups).astype(str), feature_names, str(path), map_shape)


def _attr_names(f, count: int) -> list[str]:
    import json
    names = json.loads(f.attrs.get("feature_names", "[]"))
    return names if len(names) == count else []


def write_tactile_csv(table: TactileTable, path, label_column: str = "stable", group_column: str = "object") -> Path:
    """The table as CSV (``group, label, taxels...``), readable by ``read_tactile_table``; written
    atomically."""
    path = Path(path)
    with atomic_path(path, suffix=".csv") as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([group_column, label_column, *table.feature_names])
        groups = table.groups if table.groups is not None else np.full(len(table), "")
        for g, y, row in zip(groups, table.stable, table.features):
            w.writerow([g, int(y), *(f"{v:.6g}" for v in row)])
    return path
