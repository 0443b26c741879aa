"""p(stable) of a fitted stability model for one grasp at a time, from its fitted parameters: the
reference the decision benchmark compares onnxruntime with. The closed loop does not use it
(it runs ``tvgd.stability.deploy.DeployedModel``): it reads private scikit-learn attributes,
which a minor scikit-learn release may rename.

scikit-learn's ``predict_proba`` checks its input and dispatches through the Pipeline, the
VotingClassifier and the calibration wrapper at every call: ~1.5 ms for the paper's ensemble on
one row, most of it overhead. ``compile_predictor`` reads the fitted parameters of the paper's
model types (StandardScaler, RBF SVC with sigmoid calibration, k-nearest neighbours with a
Minkowski distance, binary logistic regression, soft voting over them) and evaluates the same
formulas on one row with numpy and scipy's distance kernels. Other models fall back to ``predict_proba``. The tests check
that both give the same probabilities.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.spatial.distance import cdist
from scipy.special import expit
from sklearn.calibration import CalibratedClassifierCV, _SigmoidCalibration
from sklearn.ensemble import VotingClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from .models import stable_column


def _scaler(step) -> Callable | None:
    if step == "passthrough" or step is None:
        return lambda x: x
    if isinstance(step, StandardScaler):
        mean = step.mean_ if step.with_mean else 0.0
        scale = step.scale_ if step.with_std else 1.0
        return lambda x: (x - mean) / scale
    return None


def _svc(model: CalibratedClassifierCV) -> Callable | None:
    if model.ensemble or len(model.calibrated_classifiers_) != 1:
        return None
    calibrated = model.calibrated_classifiers_[0]
    svc, (calibrator,) = calibrated.estimator, calibrated.calibrators
    if not isinstance(svc, SVC) or svc.kernel != "rbf" or not isinstance(calibrator, _SigmoidCalibration):
        return None
    sv, coef, b, gamma = svc.support_vectors_, svc.dual_coef_[0], svc.intercept_[0], svc._gamma
    a_, b_ = calibrator.a_, calibrator.b_
    # binary SVC: decision > 0 means classes_[1]; the calibrator maps it to p(classes_[1])
    flip = stable_column(model) == 0

    def proba(x):
        decision = np.exp(-gamma * cdist(x[None], sv, "sqeuclidean")[0]) @ coef + b
        p = float(expit(-(a_ * decision + b_)))
        return 1 - p if flip else p
    return proba


def _knn(model: KNeighborsClassifier) -> Callable | None:
    if model.effective_metric_ not in ("minkowski", "manhattan", "euclidean") or callable(model.weights):
        return None
    p = {"manhattan": 1, "euclidean": 2}.get(model.effective_metric_, model.effective_metric_params_.get("p", 2))
    X, y, k = model._fit_X, model._y, model.n_neighbors
    stable = stable_column(model)

    def proba(x):
        dist = cdist(x[None], X, "minkowski", p=p)[0]
        idx = np.argpartition(dist, k - 1)[:k] if k < len(dist) else np.arange(len(dist))
        d = dist[idx]
        if model.weights == "distance":
            # scikit-learn: a neighbour at distance 0 takes all the weight
            w = (d == 0).astype(float) if (d == 0).any() else 1.0 / d
        else:
            w = np.ones_like(d)
        return float(w[y[idx] == stable].sum() / w.sum())
    return proba


def _lr(model: LogisticRegression) -> Callable | None:
    if model.coef_.shape[0] != 1:
        return None
    w, b = model.coef_[0], model.intercept_[0]
    flip = stable_column(model) == 0

    def proba(x):
        p = float(expit(x @ w + b))
        return 1 - p if flip else p
    return proba


def _compile(model) -> Callable | None:
    if isinstance(model, Pipeline):
        *pre, (_, last) = model.steps
        scalers = [_scaler(step) for _, step in pre]
        inner = _compile(last)
        if inner is None or any(s is None for s in scalers):
            return None

        def proba(x):
            for s in scalers:
                x = s(x)
            return inner(x)
        return proba
    if isinstance(model, VotingClassifier):
        if model.voting != "soft" or model.weights is not None:
            return None
        members = [_compile(m) for m in model.estimators_]
        if any(m is None for m in members) or list(model.le_.classes_) != [0, 1]:
            return None
        return lambda x: float(np.mean([m(x) for m in members]))
    if isinstance(model, CalibratedClassifierCV):
        return _svc(model)
    if isinstance(model, KNeighborsClassifier):
        return _knn(model)
    if isinstance(model, LogisticRegression):
        return _lr(model)
    return None


def compile_predictor(model) -> Callable[[np.ndarray], float]:
    """A function from one grasp's features (F,) to p(stable), equal to the fitted ``model``'s
    ``predict_proba``; fast for the paper's model types, ``predict_proba`` itself otherwise."""
    fast = _compile(model)
    if fast is not None:
        return lambda x: fast(np.asarray(x, dtype=np.float64).ravel())
    stable = stable_column(model)
    return lambda x: float(model.predict_proba(np.asarray(x, dtype=np.float64).reshape(1, -1))[0, stable])
