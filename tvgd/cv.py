"""Cross-validation that keeps groups apart: the one place the project's studies get their folds.

Wherever rows come in groups that share something a model could memorise (the grasps of one
object, the candidates of one scene), no group may sit on both sides of a split, in the outer
study and in every grid search inside it: a hyper-parameter chosen on folds that share objects
favours memorising objects. ``grouped_splits`` gives the outer folds, ``inner_cv`` what a grid
search inside a training part cross-validates on.
"""

from __future__ import annotations

import numpy as np
from sklearn.model_selection import GroupKFold, KFold, StratifiedKFold

from .errors import SettingsError


def grouped_splits(groups, folds: int, random_state: int, what: str = "groups") -> list[tuple[np.ndarray, np.ndarray]]:
    """Shuffled ``GroupKFold`` (train, test) index pairs over ``groups``: each group on one side."""
    groups = np.asarray(groups)
    n = len(np.unique(groups))
    if n < folds:
        raise SettingsError(f"{folds}-fold cross-validation needs at least {folds} {what}, the data has {n}")
    return list(GroupKFold(folds, shuffle=True, random_state=random_state).split(np.zeros(len(groups)), groups=groups))


def inner_cv(folds: int, groups, random_state: int, classifier: bool = True):
    """The folds of a grid search over the rows it is fitted on: grouped when ``groups`` (one per
    row) has at least ``folds`` groups; otherwise shuffled (stratified for a classifier) k-fold."""
    if groups is not None and len(np.unique(groups)) >= folds:
        return grouped_splits(groups, folds, random_state)
    return (StratifiedKFold if classifier else KFold)(folds, shuffle=True, random_state=random_state)
