"""The height-correction regressors and their study (the source paper's Figure 11).

Features: the VAE's latent mean of each grasp patch. Target: the best height's correction
z_c - z_i, in metres, at every function here. Six regressors, each a scikit-learn Pipeline
(StandardScaler, model) grid-searched inside every training split, wrapped in a
``TransformedTargetRegressor`` that trains it on the correction in centimetres (the grids are
set in cm: an SVR's epsilon of 0.1 cm, say) and predicts metres: SVR, Random Forest, AdaBoost, Gaussian Process, Linear
Regression and an MLP. Outer k-fold (default 4) cross-validation groups the candidates of a scene
together (they share one object), so no object instance is in both training and test.
"""

from __future__ import annotations

import numpy as np
from sklearn.ensemble import AdaBoostRegressor, RandomForestRegressor
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
from sklearn.linear_model import LinearRegression
from sklearn.compose import TransformedTargetRegressor
from sklearn.model_selection import GridSearchCV
from sklearn.neural_network import MLPRegressor
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVR

from ..cv import grouped_splits, inner_cv
from ..io.sklearn_models import COMMON_TRUSTED_TYPES
from ..errors import SettingsError

REGRESSOR_NAMES = ("svr", "random_forest", "adaboost", "gaussian_process", "linear", "mlp")


def metres_to_cm(y):
    return 100.0 * np.asarray(y)           # the target's own dtype


def cm_to_metres(y):
    return np.asarray(y) / 100.0           # the prediction's own dtype


def in_metres(regressor) -> TransformedTargetRegressor:
    """``regressor`` (set up for a target in cm) as an estimator of a target in metres."""
    return TransformedTargetRegressor(regressor=regressor, func=metres_to_cm, inverse_func=cm_to_metres,
                                      check_inverse=False)


def make_regressor(name: str, random_state: int = 0, inner_folds: int = 3, groups=None) -> GridSearchCV:
    """A grid-searched Pipeline for ``name`` (one of ``REGRESSOR_NAMES``) of the correction in cm,
    scored by MAE; ``in_metres`` wraps it for metres. With ``groups`` (the scene of each row it
    will be fitted on) the grid search's folds keep scenes apart."""
    kernel = ConstantKernel(1.0) * RBF(length_scale=3.0) + WhiteKernel(0.5)
    models = {
        "svr": (SVR(), {"model__C": [0.3, 1, 3], "model__epsilon": [0.1, 0.3], "model__gamma": ["scale", 0.03]}),
        "random_forest": (RandomForestRegressor(n_estimators=100, random_state=random_state, n_jobs=1),
                          {"model__max_depth": [4, 8, None], "model__min_samples_leaf": [1, 5]}),
        "adaboost": (AdaBoostRegressor(random_state=random_state),
                     {"model__n_estimators": [50, 100], "model__learning_rate": [0.1, 0.5, 1.0]}),
        "gaussian_process": (GaussianProcessRegressor(kernel=kernel, normalize_y=True, random_state=random_state),
                             {"model__alpha": [1e-6, 1e-2]}),
        "linear": (LinearRegression(), {"model__fit_intercept": [True]}),
        "mlp": (MLPRegressor(max_iter=800, early_stopping=True, random_state=random_state),
                {"model__hidden_layer_sizes": [(32,), (64, 32)], "model__alpha": [1e-4, 1e-2]}),
    }
    if name not in models:
        raise SettingsError(f"unknown regressor {name!r}; choose from {', '.join(REGRESSOR_NAMES)}")
    model, grid = models[name]
    return GridSearchCV(Pipeline([("scale", StandardScaler()), ("model", model)]), grid,
                        scoring="neg_mean_absolute_error", n_jobs=1,
                        cv=inner_cv(inner_folds, groups, random_state, classifier=False))


def outer_folds(groups: np.ndarray, folds: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    return grouped_splits(groups, folds, seed, "scenes")


def _fold_task(task) -> dict:
    name, fold, x, y, groups, train, test, seed = task
    fitted = in_metres(make_regressor(name, random_state=seed, groups=groups[train])).fit(x[train], y[train])
    search = fitted.regressor_
    error = np.abs(fitted.predict(x[test]) - y[test])
    # the grid search's own cross-validated MAE on this fold's training part (cm -> m): what the
    # nested choice of a regressor may look at, since it never saw the fold's test scenes
    return {"regressor": name, "fold": fold, "mae": float(error.mean()), "inner_mae": -float(search.best_score_) / 100.0,
            "best_params": {
        k.removeprefix("model__"): v if isinstance(v, (int, float, str, type(None))) else str(v)
        for k, v in search.best_params_.items()}}


def regressor_study(x: np.ndarray, y: np.ndarray, groups: np.ndarray, names=REGRESSOR_NAMES, folds: int = 4,
                    seed: int = 0, workers: int | None = None, progress: bool = True) -> dict:
    """MAE per regressor and fold (m, as the target ``y``), and a baseline that predicts the
    training median (the constant with the least absolute error):
    ``{"folds": [...], "mean": {name: mae}, "baseline": {"folds": [...], "mean": mae}}``."""
    from ..parallel import ordered_map
    splits = outer_folds(groups, folds, seed)
    tasks = [(n, k, x, y, np.asarray(groups), tr, te, seed) for n in names for k, (tr, te) in enumerate(splits)]
    rows = list(ordered_map(_fold_task, tasks, workers, desc="height regressors", unit="fit", progress=progress))
    baseline = [float(np.abs(y[te] - np.median(y[tr])).mean()) for tr, te in splits]
    return {"folds": rows, "mean": {n: float(np.mean([r["mae"] for r in rows if r["regressor"] == n])) for n in names},
            "nested": nested_choice(rows, len(splits)),
            "baseline": {"folds": baseline, "mean": float(np.mean(baseline))}, "n": int(len(y)), "k": folds}


def nested_choice(rows: list[dict], folds: int) -> dict:
    """The regressor chosen inside each outer fold's training part (the lowest inner
    cross-validated MAE) and its MAE on that fold's test scenes: the study's figure for "the best
    regressor" with no choice made on the scenes it is reported on. ``{"folds": [{"fold", "chosen",
    "mae"}], "mean": mae}``."""
    chosen = []
    for k in range(folds):
        mine = [r for r in rows if r["fold"] == k]
        pick = min(mine, key=lambda r: r["inner_mae"])
        chosen.append({"fold": k, "chosen": pick["regressor"], "mae": pick["mae"]})
    return {"folds": chosen, "mean": float(np.mean([c["mae"] for c in chosen]))}


def markdown(study: dict) -> str:
    k = study["k"]
    lines = [f"| regressor | {' | '.join(f'fold {i + 1}' for i in range(k))} | mean MAE (cm) |",
             "|---|" + "---|" * (k + 1)]
    for name, mean in study["mean"].items():
        per = [100 * r["mae"] for r in study["folds"] if r["regressor"] == name]
        lines.append(f"| {name} | {' | '.join(f'{v:.3f}' for v in per)} | {100 * mean:.3f} |")
    nested = study.get("nested")
    if nested:
        per = [f"{100 * c['mae']:.3f} ({c['chosen']})" for c in nested["folds"]]
        lines.append(f"| chosen inside each training fold (nested) | {' | '.join(per)} | {100 * nested['mean']:.3f} |")
    b = study["baseline"]
    lines.append(f"| training median (baseline) | {' | '.join(f'{100 * v:.3f}' for v in b['folds'])} | "
                 f"{100 * b['mean']:.3f} |")
    return "\n".join(lines) + "\n"


def fold_figure(study: dict, out_png):
    """Figure 11: each regressor's MAE per fold, with the baseline."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.figures import save_figure
    names, k = list(study["mean"]), study["k"]
    fig, ax = plt.subplots(figsize=(7, 3.4))
    width = 0.8 / k
    for fold in range(k):
        values = [100 * next(r["mae"] for r in study["folds"] if r["regressor"] == n and r["fold"] == fold)
                  for n in names]
        ax.bar(np.arange(len(names)) + (fold - (k - 1) / 2) * width, values, width, label=f"fold {fold + 1}")
    ax.axhline(100 * study["baseline"]["mean"], color="k", ls="--", lw=1, label="predict the training median")
    ax.set_xticks(np.arange(len(names)), names, rotation=20, fontsize=8)
    ax.set_ylabel("MAE of z_c - z_i (cm)")
    ax.legend(fontsize=7, ncol=k + 1)
    ax.set_title(f"height-correction error per fold ({study['n']} grasps, {k}-fold, grouped by scene)", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out_png)


# what a saved height regressor may contain (``load_sklearn_model`` refuses anything else)
TRUSTED_TYPES = COMMON_TRUSTED_TYPES + [
    "sklearn.pipeline.Pipeline", "sklearn.preprocessing._data.StandardScaler", "sklearn.svm._classes.SVR",
    "sklearn.ensemble._forest.RandomForestRegressor", "sklearn.tree._classes.DecisionTreeRegressor",
    "sklearn.tree._tree.Tree", "sklearn.ensemble._weight_boosting.AdaBoostRegressor",
    "sklearn.gaussian_process._gpr.GaussianProcessRegressor", "sklearn.gaussian_process.kernels.Sum",
    "sklearn.gaussian_process.kernels.Product", "sklearn.gaussian_process.kernels.ConstantKernel",
    "sklearn.gaussian_process.kernels.RBF", "sklearn.gaussian_process.kernels.WhiteKernel",
    "sklearn.linear_model._base.LinearRegression", "sklearn.neural_network._multilayer_perceptron.MLPRegressor",
    "sklearn.neural_network._stochastic_optimizers.AdamOptimizer",
    "sklearn.compose._target.TransformedTargetRegressor", "tvgd.height.regression.metres_to_cm",
    "tvgd.height.regression.cm_to_metres",
]
