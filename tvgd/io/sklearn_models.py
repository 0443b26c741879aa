"""scikit-learn models saved and loaded with ``skops.io``, never with pickle.

A saved file lists the types it holds; ``load_sklearn_model`` refuses the file before anything
in it is built when one of them is outside the caller's trusted list, so a crafted file cannot run
code. Each method keeps its own list (``tvgd.stability.models.TRUSTED_TYPES``,
``tvgd.height.regression.TRUSTED_TYPES``); the types every fitted estimator holds are below.
"""

from __future__ import annotations

from pathlib import Path

from .atomic import atomic_path
from .errors import DataFormatError

# numpy and builtins that fitted estimators hold as attributes
COMMON_TRUSTED_TYPES = [
    "numpy.ndarray", "numpy.dtype", "numpy.float64", "numpy.int64", "numpy.ma.core.MaskedArray",
    "numpy.random._generator.Generator", "numpy.random.mtrand.RandomState", "builtins.slice", "builtins.tuple",
    "sklearn.utils._bunch.Bunch",
]


def save_sklearn_model(model, path) -> Path:
    """Write a fitted estimator with ``skops.io``, atomically (a temporary file, then a rename)."""
    import skops.io as sio
    path = Path(path)
    with atomic_path(path, suffix=".skops") as tmp:
        sio.dump(model, tmp)
    return path


def load_sklearn_model(path, trusted: list[str]):
    """Load an estimator saved by ``save_sklearn_model``. A file that names any type outside
    ``trusted`` (a tampered or foreign file) is refused, naming the types, before anything is built."""
    import skops.io as sio
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such model file")
    try:
        untrusted = [t for t in sio.get_untrusted_types(file=path) if t not in trusted]
    except Exception as e:                       # not a zip, no schema: not a skops file
        raise DataFormatError(path, f"not a readable skops model file ({type(e).__name__}: {e})") from None
    if untrusted:
        raise DataFormatError(path, f"refused: the file names types that are not trusted: {untrusted}")
    try:
        model = sio.load(path, trusted=list(trusted))
    except Exception as e:
        raise DataFormatError(path, f"could not load the model ({type(e).__name__}: {e})") from None
    check_fitted_numbers(model, path)
    return model


def check_fitted_numbers(model, path) -> None:
    """Every fitted array of ``model`` and the estimators inside it (``coef_``, ``support_vectors_``,
    a scaler's ``scale_``, ...) finite: a NaN-poisoned model is refused on load, naming the array,
    instead of failing, or predicting NaN, later."""
    import numpy as np
    seen = set()

    def visit(obj, where, depth):
        if id(obj) in seen or depth > 8:
            return
        seen.add(id(obj))
        if isinstance(obj, (list, tuple)):
            for i, v in enumerate(obj):
                visit(v, f"{where}[{i}]", depth + 1)
            return
        if isinstance(obj, dict):
            for k, v in obj.items():
                visit(v, f"{where}[{k!r}]", depth + 1)
            return
        if not hasattr(obj, "get_params"):            # only estimators carry fitted arrays here
            return
        for name, value in vars(obj).items():
            if isinstance(value, np.ndarray) and value.dtype.kind == "f" and not np.isfinite(value).all():
                raise DataFormatError(path, f"{where}.{name} holds NaN or infinite values: the model cannot predict")
            if isinstance(value, (list, tuple, dict)) or hasattr(value, "get_params"):
                visit(value, f"{where}.{name}", depth + 1)
    visit(model, type(model).__name__, 0)


def check_feature_width(model, features: int, path) -> None:
    """The model takes ``features`` columns, the width its pipeline gives it (one line, at load)."""
    n = getattr(model, "n_features_in_", None)
    if n is not None and int(n) != int(features):
        raise DataFormatError(path, f"the model takes {n} features, but this pipeline gives it {features} "
                                    "(a model fitted on another sensor or feature set)")
