"""The stability classifiers: ordinary scikit-learn Pipelines, so that users can cross-validate,
grid-search and compose them with scikit-learn's own tools.

``paper`` models (the settings of the source paper): an RBF SVC with C = 0.03, a 1-nearest-
neighbour classifier with distance weights and the Manhattan distance, an L2 logistic regression
with C = 1, and a soft-voting ensemble that averages the three models' class probabilities.
The SVC's probabilities come from Platt scaling fitted on 5-fold cross-validated decision values
(``CalibratedClassifierCV(..., ensemble=False)``, what the deprecated ``SVC(probability=True)``
did), guarded for small tables by ``PlattSVC``: on a few dozen rows the cross-validated decision
values can anti-correlate with the labels (leaving a row of one class out of a tiny fold tilts
the fold's SVC towards the other), and the sigmoid then turns every decision around (0-15%
accuracy on a separable 40-row table). When the sigmoid is inverted, or the smaller class has
fewer rows than calibration folds, ``PlattSVC`` warns and fits the sigmoid on the full SVC's own
decision values instead, which keep the SVC's sign.

``tuned`` models grid-search their hyper-parameters by cross-validation on the data they are
fitted on (inside each training split of a study, so never on its test data), and add a random
forest member to the ensemble.

Every pipeline starts with a StandardScaler (``scale=False`` leaves the readings as they are).
Models are saved with ``skops.io`` and load back only if every type in the file is one of the
scikit-learn / numpy types listed in ``TRUSTED_TYPES``: loading never runs code from the file.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from sklearn.base import clone
from sklearn.calibration import CalibratedClassifierCV, _CalibratedClassifier, _SigmoidCalibration
from sklearn.ensemble import RandomForestClassifier, VotingClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GridSearchCV
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from ..cv import inner_cv
from ..io.sklearn_models import COMMON_TRUSTED_TYPES, check_feature_width, load_sklearn_model, save_sklearn_model
from ..errors import SettingsError

MEMBERS = ("svc", "knn", "lr")
PAPER_MODELS = MEMBERS + ("ensemble",)
TUNED_MEMBERS = ("tuned_svc", "tuned_knn", "tuned_lr", "tuned_forest")
TUNED_MODELS = TUNED_MEMBERS + ("tuned_ensemble",)
# which members each ensemble averages (a study fits the members once and averages their
# probabilities, which is exactly what the soft-voting ensemble computes)
ENSEMBLES = {"ensemble": MEMBERS, "tuned_ensemble": TUNED_MEMBERS}

_GRIDS = {
    "svc": {"model__estimator__C": [0.1, 1, 10]},
    "knn": {"model__n_neighbors": [1, 3, 5, 9, 15], "model__p": [1, 2]},
    "lr": {"model__C": [0.01, 0.1, 1, 10]},
    "forest": {"model__min_samples_leaf": [1, 4]},
}


def stable_column(model) -> int:
    """The column of p(stable) in a fitted model's ``predict_proba``."""
    classes = list(model.classes_)
    if sorted(classes) != [0, 1]:
        raise SettingsError(f"a stability model predicts classes 0 and 1, this one {classes}")
    return classes.index(1)


class CalibrationWarning(UserWarning):
    """Platt scaling of the SVC fell back to its in-sample decision values."""


class PlattSVC(CalibratedClassifierCV):
    """``CalibratedClassifierCV(SVC, method="sigmoid", cv=k, ensemble=False)`` that never turns
    the SVC's decisions around: see the module's notes."""

    def fit(self, X, y, sample_weight=None, **fit_params):
        classes, counts = np.unique(np.asarray(y), return_counts=True)
        folds = self.cv if isinstance(self.cv, int) else 5
        if len(classes) == 2 and counts.min() >= folds:
            super().fit(X, y, sample_weight, **fit_params)
            if self.calibrated_classifiers_[0].calibrators[0].a_ < 0:      # p(positive) grows with the decision
                return self
            reason = (f"the sigmoid fitted on {folds}-fold decision values ({counts.min() // folds} rows of the "
                      "smaller class per fold) was inverted")
        elif len(classes) == 2:
            reason = f"the smaller class has {counts.min()} rows, fewer than the {folds} calibration folds"
        else:
            raise ValueError(f"PlattSVC needs two classes in y, got {classes.tolist()}")
        warnings.warn(f"SVC Platt scaling on {len(y)} rows: {reason}; fitting the sigmoid on the SVC's own "
                      "decision values instead", CalibrationWarning, stacklevel=2)
        X = np.asarray(X, dtype=float)
        svc = clone(self.estimator).fit(X, y, sample_weight=sample_weight)
        sigmoid = _SigmoidCalibration().fit(svc.decision_function(X), np.asarray(y) == classes[1], sample_weight)
        self.classes_, self.n_features_in_ = classes, X.shape[1]
        self.calibrated_classifiers_ = [_CalibratedClassifier(svc, [sigmoid], classes=classes, method="sigmoid")]
        return self


def _member(name: str, random_state: int):
    if name == "svc":
        # Platt scaling on 5-fold decision values of an SVC fitted on all the data
        return PlattSVC(SVC(kernel="rbf", C=0.03), method="sigmoid", cv=5, ensemble=False)
    if name == "knn":
        return KNeighborsClassifier(n_neighbors=1, weights="distance", p=1)
    if name == "lr":
        return LogisticRegression(C=1.0, max_iter=2000)
    if name == "forest":
        return RandomForestClassifier(n_estimators=100, random_state=random_state, n_jobs=1)
    raise SettingsError(f"unknown stability model member {name!r}")


def _pipeline(estimator, scale: bool) -> Pipeline:
    return Pipeline([("scale", StandardScaler() if scale else "passthrough"), ("model", estimator)])


def make_model(name: str, scale: bool = True, random_state: int = 0, inner_folds: int = 3,
               n_jobs: int | None = None, groups=None):
    """A fresh, unfitted estimator by name: ``svc``, ``knn``, ``lr``, ``ensemble`` (the paper's) or
    ``tuned_svc``, ``tuned_knn``, ``tuned_lr``, ``tuned_forest``, ``tuned_ensemble``. ``groups``
    (the object of each row the model will be fitted on) makes a tuned model's grid search
    cross-validate over objects, so it never picks settings on folds that share an object."""
    if name == "ensemble":
        return _pipeline(VotingClassifier([(m, _member(m, random_state)) for m in MEMBERS], voting="soft", flatten_transform=False), scale)
    if name in MEMBERS:
        return _pipeline(_member(name, random_state), scale)
    if name == "tuned_ensemble":
        members = [(m, make_model(m, scale, random_state, inner_folds, n_jobs, groups)) for m in TUNED_MEMBERS]
        return VotingClassifier(members, voting="soft", flatten_transform=False)
    if name in TUNED_MEMBERS:
        base = name.removeprefix("tuned_")
        folds = inner_cv(inner_folds, groups, random_state)
        return GridSearchCV(_pipeline(_member(base, random_state), scale), _GRIDS[base], cv=folds, n_jobs=n_jobs)
    raise SettingsError(f"unknown stability model {name!r}; choose from {PAPER_MODELS + TUNED_MODELS}")


# ---- saving and loading without running code -----------------------------------------------
# every type a fitted stability model can hold. KNN (and the forest's trees) keep a KD- or ball
# tree with its distance metric: which tree and metric depend on the feature count and on `p`, so
# each one the models and their grids can reach is listed.
_DISTANCES = [f"sklearn.metrics._dist_metrics.{m}Distance{bits}"
              for m in ("Euclidean", "Manhattan", "Minkowski", "Chebyshev") for bits in (64, 32)]
TRUSTED_TYPES = COMMON_TRUSTED_TYPES + _DISTANCES + [
    "sklearn.pipeline.Pipeline", "sklearn.preprocessing._data.StandardScaler",
    "sklearn.svm._classes.SVC", "sklearn.calibration.CalibratedClassifierCV", "tvgd.stability.models.PlattSVC",
    "sklearn.calibration._CalibratedClassifier", "sklearn.calibration._SigmoidCalibration",
    "sklearn.neighbors._classification.KNeighborsClassifier", "sklearn.neighbors._kd_tree.KDTree",
    "sklearn.neighbors._ball_tree.BallTree", "sklearn.linear_model._logistic.LogisticRegression",
    "sklearn.ensemble._voting.VotingClassifier", "sklearn.ensemble._forest.RandomForestClassifier",
    "sklearn.tree._classes.DecisionTreeClassifier", "sklearn.tree._tree.Tree",
    "sklearn.model_selection._search.GridSearchCV", "sklearn.model_selection._split.StratifiedKFold",
    "sklearn.metrics._scorer._PassthroughScorer",       # a GridSearchCV scored by the estimator's own score
    "sklearn.preprocessing._label.LabelEncoder",
]


def save_model(model, path) -> Path:
    """Write a fitted stability model with ``skops.io`` (atomically)."""
    return save_sklearn_model(model, path)


def load_model(path, trusted: list[str] | None = None, features: int | None = None):
    """Load a model saved by ``save_model``; a file that names any type outside ``trusted``
    (default ``TRUSTED_TYPES``; a tampered or foreign file) is refused before anything in it is built,
    one with NaN in its fitted arrays on load, and, with ``features``, one fitted on another width."""
    model = load_sklearn_model(path, TRUSTED_TYPES if trusted is None else trusted)
    if features is not None:
        check_feature_width(model, features, path)
    return model
