"""Tactile tables: one row per grasp, a stability label, an optional group (the object) and the
taxel readings, read from CSV or HDF5 with errors that name the file, the line and the column.

CSV (UTF-8, a byte-order mark is ignored): a header line of distinct names, then one line per
grasp. By default every column other than the label and the group that holds a number is a
taxel, and then every one of its cells must be a finite number within float32's range; a column
with no number at all (a note, a date) is not a taxel. ``feature_columns`` takes a list of names
or a glob pattern (``"*_biotac_*"``) instead; it may not name the label or the group.

HDF5: 1-D datasets named like the columns, or a ``features`` dataset of shape (N, ...) holding
the taxels (flattened into columns, ``map_shape`` kept), as ``build_stability_dataset`` writes.
Every dataset the table uses is checked for its rank and length before it is read, and a
declared size no tactile array has (or far beyond what the file stores) is refused before
anything is allocated.

Nothing is dropped or replaced silently: a table is read exactly, or refused with a
``DataFormatError`` that names the file and the line, column or dataset.

The label says stable or not; ``positive_label`` is the value that means stable (``1`` for a
``stable`` column, ``0`` for a ``slipped`` one).
"""

from __future__ import annotations

import csv
import fnmatch
import io
import math
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io._text import FLOAT32_MAX, parse_number, read_utf8
from ..io.atomic import atomic_path
from ..io.errors import DataFormatError, SettingsError
from ..io.limits import check_hdf5_declared

log = logging.getLogger(__name__)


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
            raise SettingsError(f"{self.source}: features {self.features.shape}, labels ({n},) and groups must agree")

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


# more taxels per grasp than any tactile array has: a file that declares more is refused unread
MAX_TAXELS = 1 << 16


def _number(text: str) -> float | None:
    try:
        return parse_number(text.strip())
    except ValueError:
        return None


def _select_features(names: list[str], candidates: list[str], feature_columns, path,
                     reserved=()) -> list[str]:
    if feature_columns is None:
        return candidates
    if isinstance(feature_columns, str):
        chosen = [n for n in names if fnmatch.fnmatchcase(n, feature_columns) and n not in reserved]
        if not chosen:
            raise DataFormatError(path, f"no column matches the feature pattern {feature_columns!r}")
        return chosen
    chosen = list(feature_columns)
    taken = [c for c in chosen if c in reserved]
    if taken:
        raise DataFormatError(path, f"feature columns {taken} are the label or group column; a model must not "
                                    "read its own label")
    missing = [c for c in chosen if c not in names]
    if missing:
        raise DataFormatError(path, f"feature columns {missing} not found; the columns are {names[:12]}"
                                    f"{' ...' if len(names) > 12 else ''}")
    repeated = sorted({c for c in chosen if chosen.count(c) > 1})
    if repeated:
        raise DataFormatError(path, f"feature columns {repeated} are named more than once")
    return chosen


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
    if feature_columns is not None and not isinstance(feature_columns, str):
        feature_columns = [str(c) for c in feature_columns]
    if path.suffix.lower() in (".h5", ".hdf5"):
        table = _read_hdf5(path, label_column, group_column, feature_columns, positive_label)
    else:
        table = _read_csv(path, label_column, group_column, feature_columns, positive_label)
    for line in table_oddities(table):
        log.warning("%s: %s", path, line)
    return table


def table_oddities(table: TactileTable) -> list[str]:
    """What a table may hold by mistake, said but not refused (a real array has dead taxels, and a
    grasp can repeat another's readings): taxel columns that are zero in every grasp, and grasps
    whose readings repeat another's exactly."""
    out = []
    zero = [table.feature_names[j] for j in np.flatnonzero(~table.features.any(axis=0))]
    if zero:
        out.append(f"{len(zero)} taxel column(s) are zero in every grasp ({', '.join(zero[:5])}"
                   f"{', ...' if len(zero) > 5 else ''}): dead taxels, or columns that are not taxels")
    if len(table):
        _, counts = np.unique(table.features, axis=0, return_counts=True)
        repeated = int((counts - 1).sum())
        if repeated:
            out.append(f"{repeated} grasp(s) repeat another grasp's readings exactly (duplicated rows?)")
    return out


def _read_csv(path: Path, label_column, group_column, feature_columns, positive_label) -> TactileTable:
    try:
        rows = list(csv.reader(io.StringIO(read_utf8(path), newline="")))
    except csv.Error as e:
        raise DataFormatError(path, f"not a readable CSV table ({e})") from None
    if len(rows) < 2:
        raise DataFormatError(path, "expected a header line and at least one grasp per line")
    names = [n.strip() for n in rows[0]]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise DataFormatError(path, f"column names {repeated} appear more than once in the header; "
                                    "each column needs its own name", line=1)
    for column in (label_column, group_column):
        if column is not None and column not in names:
            raise DataFormatError(path, f"no column {column!r}; the columns are {names[:12]}"
                                        f"{' ...' if len(names) > 12 else ''}", line=1)
    body = rows[1:]
    for i, row in enumerate(body):
        if len(row) != len(names):
            raise DataFormatError(path, f"{len(row)} cells where the header has {len(names)}", line=i + 2)
    index = {n: k for k, n in enumerate(names)}
    reserved = tuple(c for c in (label_column, group_column) if c is not None)
    # a column is a taxel when it holds a number in any row, not only the first
    numeric = [n for n in names if n not in reserved and any(_number(row[index[n]]) is not None for row in body)]
    chosen = _select_features(names, numeric, feature_columns, path, reserved)
    if not chosen:
        raise DataFormatError(path, "no numeric taxel columns besides the label and the group")
    features = np.empty((len(body), len(chosen)))
    for j, name in enumerate(chosen):
        for i, row in enumerate(body):
            cell = row[index[name]]
            value = _number(cell)
            if value is None:
                raise DataFormatError(path, f"column {name!r}: {cell!r} is not a number (every cell of a taxel "
                                            "column must be; name the taxels with feature_columns to leave a "
                                            "column out)", line=i + 2)
            if not math.isfinite(value) or abs(value) > FLOAT32_MAX:
                what = "is not finite" if not math.isfinite(value) else "is outside float32's finite range"
                raise DataFormatError(path, f"column {name!r}: {cell!r} {what}", line=i + 2)
            features[i, j] = value
    raw_labels = [row[index[label_column]].strip() for row in body]
    numbers = [_number(v) for v in raw_labels]
    if all(v is not None for v in numbers):
        bad = [i for i, v in enumerate(numbers) if not math.isfinite(v)]
        if bad:
            raise DataFormatError(path, f"label {raw_labels[bad[0]]!r} is not finite", line=bad[0] + 2)
        labels = np.array(numbers, dtype=float)
    else:
        empty = [i for i, v in enumerate(raw_labels) if v == ""]
        if empty:
            raise DataFormatError(path, f"empty {label_column!r} cell", line=empty[0] + 2)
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
        label_ds = f[label_column]
        if label_ds.ndim != 1:
            raise DataFormatError(path, f"dataset {label_column!r} (the label) has shape {label_ds.shape}; "
                                        "expected one value per grasp, shape (N,)")
        n = label_ds.shape[0]
        reserved = tuple(c for c in (label_column, group_column) if c is not None)
        for column in reserved:
            if f[column].shape != (n,):
                raise DataFormatError(path, f"dataset {column!r} has shape {f[column].shape}; expected ({n},), "
                                            f"one value per grasp like {label_column!r}")
            check_hdf5_declared(path, column, f[column])
        map_shape = None
        if feature_columns is None and "features" in names:
            ds = f["features"]
            if ds.ndim < 2 or ds.shape[0] != n:
                raise DataFormatError(path, f"dataset 'features' has shape {ds.shape}; expected ({n}, taxels...), "
                                            f"one row per grasp of {label_column!r}")
            taxels = int(np.prod(ds.shape[1:]))
            if taxels > MAX_TAXELS:
                raise DataFormatError(path, f"dataset 'features' declares {taxels} taxels per grasp (shape "
                                            f"{ds.shape}); a tactile table has at most {MAX_TAXELS}: not read")
            check_hdf5_declared(path, "features", ds)
            if not np.issubdtype(ds.dtype, np.number):
                raise DataFormatError(path, f"dataset 'features' holds {ds.dtype}, not numbers")
            map_shape = tuple(ds.shape[1:])
            features = ds[()].reshape(n, -1).astype(np.float64)
            chosen = [f"features_{k}" for k in range(features.shape[1])]
        else:
            numeric = [k for k in names if k not in reserved and np.issubdtype(f[k].dtype, np.number)]
            chosen = _select_features(names, numeric, feature_columns, path, reserved)
            for k in chosen:
                if f[k].shape != (n,):
                    raise DataFormatError(path, f"dataset {k!r} has shape {f[k].shape}; a taxel column needs ({n},), "
                                                f"one value per grasp like {label_column!r} (name the taxels with "
                                                "feature_columns to leave it out)")
                if not np.issubdtype(f[k].dtype, np.number):
                    raise DataFormatError(path, f"dataset {k!r} holds {f[k].dtype}, not numbers")
            if not chosen:
                raise DataFormatError(path, "no numeric taxel datasets besides the label and the group")
            if len(chosen) > MAX_TAXELS:
                raise DataFormatError(path, f"{len(chosen)} taxel datasets; a tactile table has at most {MAX_TAXELS}")
            features = np.stack([f[k][()] for k in chosen], axis=1).astype(np.float64)
        labels = label_ds[()]
        groups = None if group_column is None else f[group_column].asstr()[()] \
            if f[group_column].dtype.kind in "OS" else f[group_column][()].astype(str)
        feature_names = _attr_names(f, len(chosen)) or chosen
    bad = np.argwhere(~np.isfinite(features) | (np.abs(features) > FLOAT32_MAX))
    if len(bad):
        what = "is not finite" if not np.isfinite(features[tuple(bad[0])]) else "is outside float32's finite range"
        raise DataFormatError(path, f"row {bad[0][0]} column {feature_names[bad[0][1]]!r} {what}")
    if np.issubdtype(labels.dtype, np.number):
        labels = labels.astype(float)
        if not np.isfinite(labels).all():
            raise DataFormatError(path, f"label {label_column!r} row {int(np.flatnonzero(~np.isfinite(labels))[0])} "
                                        "is not finite")
    else:
        labels = np.array([v.decode() if isinstance(v, bytes) else str(v) for v in labels])
    return TactileTable(features, _labels(labels, positive_label, path, label_column),
                        None if groups is None else np.asarray(groups).astype(str), feature_names, str(path), map_shape)


def _attr_names(f, count: int) -> list[str]:
    """The taxel names stored in the file's ``feature_names`` attribute, when it names each column."""
    import json
    raw = f.attrs.get("feature_names", "[]")
    try:
        names = json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise DataFormatError(f.filename, "attribute 'feature_names' is not a JSON list of names") from None
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise DataFormatError(f.filename, "attribute 'feature_names' is not a JSON list of names")
    return names if len(names) == count else []


def written_tactile_csv(path, label_column: str = "stable", group_column: str = "object") -> bool:
    """Whether ``path`` starts as ``write_tactile_csv`` writes (the group and label columns, then
    taxels): the builder replaces its own earlier table, never another file."""
    try:
        with open(path, encoding="utf-8", newline="") as f:
            header = next(csv.reader([f.readline()]), [])
    except (OSError, UnicodeDecodeError):
        return False
    return header[:2] == [group_column, label_column] and len(header) > 2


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
