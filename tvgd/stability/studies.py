"""The paper's studies of the stability classifiers, on any tactile table.

- ``cross_validated_accuracy``: image-wise (shuffled, stratified 10-fold) and object-wise
  (``GroupKFold`` over objects: no object on both sides of a split) accuracy of each model.
- ``ratio_study``: accuracy vs training ratio (0.1 ... 0.9), repeated stratified random splits,
  on the whole table and on each object's grasps alone (the paper's Figure 9 and Table 1), with
  and without normalisation (Table 2).

Each split fits every member model once; an ensemble's probabilities are the mean of its
members' (what soft voting computes), so the ensemble costs no extra fit. Splits run in parallel
processes and come back in a fixed order: the same seed gives the same numbers.

The tuned models' grid searches cross-validate over objects when the table has them
(``tvgd.cv.inner_cv``). On small training parts (per object, low ratios) the SVC's Platt
scaling falls back to its in-sample decision values (``models.PlattSVC``); the studies expect
that and do not warn per split.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.model_selection import StratifiedKFold, StratifiedShuffleSplit

from ..cv import grouped_splits
from ..parallel import ordered_map
from .models import CalibrationWarning, ENSEMBLES, make_model
from .table import TactileTable
from ..errors import SettingsError

log = logging.getLogger(__name__)

RATIOS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
MIN_PER_CLASS = 5     # the SVC's probability calibration cross-validates in 5 folds


def members_of(models) -> list[str]:
    """The member models to fit for ``models`` (ensembles replaced by their members)."""
    out = []
    for name in models:
        for m in ENSEMBLES.get(name, (name,)):
            if m not in out:
                out.append(m)
    return out


def soft_vote(probabilities) -> np.ndarray:
    """p(stable) of a soft-voting ensemble: the mean of its members' p(stable)."""
    return np.mean(np.stack(list(probabilities)), axis=0)


def split_accuracies(X, y, train, test, models, scale: bool = True, seed: int = 0, groups=None) -> dict[str, float]:
    """Fit each member on ``train``, score every model of ``models`` on ``test``; ``groups`` (the
    object of each row) keeps the tuned models' grid searches grouped by object."""
    p_stable = {}
    for name in members_of(models):
        with warnings.catch_warnings():
            # logistic regression on raw (unscaled) readings stops at max_iter; that is part of
            # what the with / without normalisation table shows, not a fault to report per split
            warnings.simplefilter("ignore", ConvergenceWarning)
            # small training parts (the per-object ratio study) make the SVC's Platt scaling fall
            # back to its in-sample decision values: expected there, and said once in the study's docs
            warnings.simplefilter("ignore", CalibrationWarning)
            model = make_model(name, scale=scale, random_state=seed,
                               groups=None if groups is None else groups[train]).fit(X[train], y[train])
        p_stable[name] = model.predict_proba(X[test])[:, list(model.classes_).index(1)]
    for name, members in ENSEMBLES.items():
        if name in models:
            p_stable[name] = soft_vote(p_stable[m] for m in members)
    return {name: float(np.mean((p_stable[name] > 0.5) == y[test])) for name in models}


def _split_task(task) -> dict[str, float]:
    X, y, train, test, models, scale, seed, groups = task
    return split_accuracies(X, y, train, test, models, scale, seed, groups)


def _mean_std(values) -> dict:
    v = np.asarray(values, dtype=float)
    return {"mean": float(v.mean()), "std": float(v.std()), "n": int(v.size)} if v.size else None


@dataclass(frozen=True)
class StudySettings:
    models: tuple = ("svc", "knn", "lr", "ensemble")
    folds: int = 10                 # image-wise k-fold
    object_folds: int = 10          # at most this many GroupKFold folds (fewer objects: one per object)
    ratios: tuple = RATIOS
    repeats: int = 10               # random splits per training ratio
    table1_ratio: float = 0.6
    table2_ratio: float = 0.5
    scale: bool = True
    per_object: bool = True         # the ratio study on each object's grasps alone too
    seed: int = 0
    workers: int | None = None
    progress: bool = True

    def __post_init__(self):
        if self.folds < 2 or self.object_folds < 2 or self.repeats < 1:
            raise SettingsError(f"folds and object_folds must be at least 2 and repeats at least 1, got "
                                f"{self.folds}, {self.object_folds}, {self.repeats}")
        if not all(0 < r < 1 for r in self.ratios) or not self.ratios:
            raise SettingsError(f"training ratios must lie in (0, 1), got {list(self.ratios)}")
        for r in (self.table1_ratio, self.table2_ratio):
            if r not in self.ratios:
                raise SettingsError(f"the table ratios ({self.table1_ratio}, {self.table2_ratio}) must be among the "
                                    f"study's ratios {list(self.ratios)}")


def _check_classes(y: np.ndarray, where: str, need: int) -> None:
    counts = np.bincount(y, minlength=2)
    if counts.min() < need:
        raise SettingsError(f"{where}: {counts[1]} stable and {counts[0]} unstable grasps; a study needs at least "
                            f"{need} of each")


def image_wise_splits(table: TactileTable, s: StudySettings) -> list:
    """Shuffled, stratified ``s.folds``-fold (train, test) index pairs."""
    return list(StratifiedKFold(s.folds, shuffle=True, random_state=s.seed).split(table.features, table.stable))


def object_wise_splits(table: TactileTable, s: StudySettings) -> list:
    """GroupKFold over the objects (one fold per object when there are fewer than
    ``s.object_folds``): no object has grasps on both sides. Folds whose training part lacks
    ``MIN_PER_CLASS`` grasps of a class are left out. Empty without groups."""
    if table.groups is None or len(table.group_names) < 2:
        return []
    out = []
    for tr, te in grouped_splits(table.groups, min(s.object_folds, len(table.group_names)), s.seed, "objects"):
        if np.bincount(table.stable[tr], minlength=2).min() >= MIN_PER_CLASS:
            out.append((tr, te))
        else:
            log.warning("an object-wise fold's training part lacks stable or unstable grasps: skipped")
    return out


def cross_validated_accuracy(table: TactileTable, s: StudySettings, models=None) -> dict:
    """``{model: {"image_wise_accuracy": {mean, std, n}, "object_wise_accuracy": {...} or None}}``."""
    models = tuple(models or s.models)
    X, y = table.features, table.stable
    _check_classes(y, table.source, max(s.folds, MIN_PER_CLASS * 2))
    tasks, kinds = [], []
    for kind, splits in (("image_wise_accuracy", image_wise_splits(table, s)),
                         ("object_wise_accuracy", object_wise_splits(table, s))):
        for tr, te in splits:
            tasks.append((X, y, tr, te, models, s.scale, s.seed, table.groups))
            kinds.append(kind)
    results = list(ordered_map(_split_task, tasks, s.workers, desc="cross-validation", unit="fold",
                               progress=s.progress))
    out = {}
    for name in models:
        out[name] = {kind: _mean_std([r[name] for r, k in zip(results, kinds) if k == kind])
                     for kind in ("image_wise_accuracy", "object_wise_accuracy")}
    return out


def ratio_study(table: TactileTable, s: StudySettings) -> list[dict]:
    """One row per (dataset, scale, ratio, repeat, model) with its test accuracy; ``dataset`` is
    ``"all"`` or an object's name. The unnormalised runs are made at ``table2_ratio`` only."""
    datasets = [("all", table)]
    if s.per_object and table.groups is not None:
        datasets += [(g, table.subset(table.groups == g)) for g in table.group_names]
    plan = [(r, s.scale) for r in s.ratios] + [(s.table2_ratio, not s.scale)]
    tasks, keys = [], []
    for name, part in datasets:
        X, y = part.features, part.stable
        for ratio, scale in plan:
            n_train = int(round(ratio * len(y)))
            counts = np.bincount(y, minlength=2)
            # every split keeps the class balance; each class needs MIN_PER_CLASS grasps in training
            if min(np.floor(counts * ratio)) < MIN_PER_CLASS or len(y) - n_train < 2:
                log.info("ratio study: %s has too few grasps per class for ratio %.1f: skipped", name, ratio)
                continue
            splits = StratifiedShuffleSplit(s.repeats, train_size=ratio, random_state=s.seed)
            for k, (tr, te) in enumerate(splits.split(X, y)):
                tasks.append((X, y, tr, te, tuple(s.models), scale, s.seed, part.groups))
                keys.append((name, scale, ratio, k))
    rows = []
    for (name, scale, ratio, k), acc in zip(keys, ordered_map(_split_task, tasks, s.workers, desc="ratio study",
                                                               unit="split", progress=s.progress)):
        rows += [{"dataset": name, "scale": scale, "ratio": ratio, "repeat": k, "model": m, "accuracy": a}
                 for m, a in acc.items()]
    return rows


def summarise_ratio_study(rows: list[dict]) -> list[dict]:
    """Mean and std over the repeats: one row per (dataset, scale, ratio, model)."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["dataset"], r["scale"], r["ratio"], r["model"]), []).append(r["accuracy"])
    return [{"dataset": d, "scale": sc, "ratio": ra, "model": m, **_mean_std(v)}
            for (d, sc, ra, m), v in groups.items()]


def _cell(summary: dict, dataset, scale, ratio, model) -> dict | None:
    for r in summary:
        if (r["dataset"], r["scale"], r["ratio"], r["model"]) == (dataset, scale, ratio, model):
            return r
    return None


def _fmt(cell) -> str:
    return "–" if cell is None else f"{100 * cell['mean']:.1f} ± {100 * cell['std']:.1f}"


def table1(summary: list[dict], s: StudySettings) -> tuple[str, dict]:
    """Accuracy (%) per dataset and model at ``table1_ratio``: Markdown and JSON."""
    datasets = list(dict.fromkeys(r["dataset"] for r in summary))
    lines = [f"| dataset (training ratio {s.table1_ratio}) | " + " | ".join(s.models) + " |",
             "|---|" + "---|" * len(s.models)]
    data = {}
    for d in datasets:
        cells = [_cell(summary, d, s.scale, s.table1_ratio, m) for m in s.models]
        lines.append(f"| {d} | " + " | ".join(_fmt(c) for c in cells) + " |")
        data[d] = {m: c for m, c in zip(s.models, cells)}
    return "\n".join(lines) + "\n", data


def table2(summary: list[dict], s: StudySettings) -> tuple[str, dict]:
    """Accuracy (%) with and without normalisation at ``table2_ratio``, on all grasps."""
    lines = [f"| model (training ratio {s.table2_ratio}, all grasps) | normalised | raw readings |", "|---|---|---|"]
    data = {}
    for m in s.models:
        on, off = (_cell(summary, "all", scale, s.table2_ratio, m) for scale in (True, False))
        lines.append(f"| {m} | {_fmt(on)} | {_fmt(off)} |")
        data[m] = {"normalised": on, "raw": off}
    return "\n".join(lines) + "\n", data


def cv_table(cv: dict) -> str:
    lines = ["| model | image-wise accuracy (%) | object-wise accuracy (%) |", "|---|---|---|"]
    for name, r in cv.items():
        lines.append(f"| {name} | {_fmt(r['image_wise_accuracy'])} | {_fmt(r['object_wise_accuracy'])} |")
    return "\n".join(lines) + "\n"
