"""The stability classifiers: ordinary scikit-learn Pipelines, so that users can cross-validate,
grid-search and compose them with scikit-learn's own tools.

``paper`` models (the settings of the source paper): an RBF SVC with C = 0.03, a 1-nearest-
neighbour classifier with distance weights and the Manhattan distance, an L2 logistic regression
with C = 1, and a soft-voting ensemble that averages the three models' class probabilities.
The SVC's probabilities come from Platt scaling fitted on 5-fold cross-validated decision values
(``CalibratedClassifierCV(..., ensemble=False)``, what the deprecated ``SVC(probability=True)``
did).

``tuned`` models grid-search their hyper-parameters by cross-validation on the data they are
fitted on (inside each training split of a study, so never on its test data), and add a random
forest member to the ensemble.

Every pipeline starts with a StandardScaler (``scale=False`` leaves the readings as they are).
Models are saved with ``skops.io`` and load back only if every type in the file is one of the
scikit-learn / numpy types listed in ``TRUSTED_TYPES``: loading never runs code from the file.
"""

from __future__ import annotations

from pathlib import Path

from sklearn.calibration import CalibratedClassifierCV
from sklearn.ensemble import RandomForestClassifier, VotingClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GridSearchCV, StratifiedKFold
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from ..io.atomic import atomic_path
from ..io.errors import DataFormatError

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


def _member(name: str, seed: int):
    if name == "svc":
        # Platt scaling on 5-fold decision values of an SVC fitted on all the data
        return CalibratedClassifierCV(SVC(kernel="rbf", C=0.03), method="sigmoid", cv=5, ensemble=False)
    if name == "knn":
        return KNeighborsClassifier(n_neighbors=1, weights="distance", p=1)
    if name == "lr":
        return LogisticRegression(C=1.0, max_iter=2000)
    if name == "forest":
        return RandomForestClassifier(n_estimators=100, random_state=seed, n_jobs=1)
    raise ValueError(f"unknown stability model member {name!r}")


def _pipeline(estimator, scale: bool) -> Pipeline:
    return Pipeline([("scale", StandardScaler() if scale else "passthrough"), ("model", estimator)])


def make_model(name: str, scale: bool = True, seed: int = 0, inner_folds: int = 3, n_jobs: int | None = None):
    """A fresh, unfitted estimator by name: ``svc``, ``knn``, ``lr``, ``ensemble`` (the paper's) or
    ``tuned_svc``, ``tuned_knn``, ``tuned_lr``, ``tuned_forest``, ``tuned_ensemble``."""
    if name == "ensemble":
        return _pipeline(VotingClassifier([(m, _member(m, seed)) for m in MEMBERS], voting="soft"), scale)
    if name in MEMBERS:
        return _pipeline(_member(name, seed), scale)
    if name == "tuned_ensemble":
        members = [(m, make_model(m, scale, seed, inner_folds, n_jobs)) for m in TUNED_MEMBERS]
        return VotingClassifier(members, voting="soft")
    if name in TUNED_MEMBERS:
        base = name.removeprefix("tuned_")
        folds = StratifiedKFold(inner_folds, shuffle=True, random_state=seed)
        return GridSearchCV(_pipeline(_member(base, seed), scale), _GRIDS[base], cv=folds, n_jobs=n_jobs)
    raise ValueError(f"unknown stability model {name!r}; choose from {PAPER_MODELS + TUNED_MODELS}")


# ---- saving and loading without running code -----------------------------------------------
TRUSTED_TYPES = [
    "sklearn.pipeline.Pipeline", "sklearn.preprocessing._data.StandardScaler",
    "sklearn.svm._classes.SVC", "sklearn.calibration.CalibratedClassifierCV",
    "sklearn.calibration._CalibratedClassifier", "sklearn.calibration._SigmoidCalibration",
    "sklearn.neighbors._classification.KNeighborsClassifier", "sklearn.neighbors._kd_tree.KDTree",
    "sklearn.neighbors._ball_tree.BallTree", "sklearn.linear_model._logistic.LogisticRegression",
    "sklearn.ensemble._voting.VotingClassifier", "sklearn.ensemble._forest.RandomForestClassifier",
    "sklearn.tree._classes.DecisionTreeClassifier", "sklearn.tree._tree.Tree",
    "sklearn.model_selection._search.GridSearchCV", "sklearn.model_selection._split.StratifiedKFold",
    "sklearn.preprocessing._label.LabelEncoder", "sklearn.utils._bunch.Bunch",
    "numpy.ndarray", "numpy.dtype", "numpy.float64", "numpy.int64", "numpy.ma.core.MaskedArray",
    "numpy.random._generator.Generator", "numpy.random.mtrand.RandomState", "builtins.slice",
]


def save_model(model, path) -> Path:
    """Write a fitted model with ``skops.io`` (atomically)."""
    import skops.io as sio
    path = Path(path)
    with atomic_path(path, suffix=".skops") as tmp:
        sio.dump(model, tmp)
    return path


def load_model(path, trusted: list[str] | None = None):
    """Load a model saved by ``save_model``; a file that names any type outside ``trusted``
    (default ``TRUSTED_TYPES``; a tampered or foreign file) is refused before anything in it is built."""
    import skops.io as sio
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such model file")
    try:
        trusted = TRUSTED_TYPES if trusted is None else trusted
        untrusted = [t for t in sio.get_untrusted_types(file=path) if t not in trusted]
    except Exception as e:                       # not a zip, no schema: not a skops file
        raise DataFormatError(path, f"not a readable skops model file ({type(e).__name__}: {e})") from None
    if untrusted:
        raise DataFormatError(path, f"refused: the file names types that are not trusted: {untrusted}")
    try:
        return sio.load(path, trusted=trusted)
    except Exception as e:
        raise DataFormatError(path, f"could not load the model ({type(e).__name__}: {e})") from None
