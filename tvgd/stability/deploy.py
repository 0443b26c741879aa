"""A fitted stability model on a supported runtime: exported with skl2onnx, run with onnxruntime.

The closed loop asks for p(stable) once per 20 ms control cycle, one grasp at a time.
scikit-learn's ``predict_proba`` checks its input and dispatches through the Pipeline, the
VotingClassifier and the calibration wrapper on every call (about 2 ms for the paper's
ensemble). An ONNX graph of the same model, run by onnxruntime on one thread, computes the same
probabilities without that overhead, and reads no private scikit-learn attribute.

``onnx_predictor(model, check=X)`` exports the model in float64 and checks it on the rows
``check``: its probabilities must equal ``predict_proba``'s within ``TOLERANCE``. A soft-voting
ensemble whose whole graph cannot be exported is exported member by member; a member that
cannot be exported exactly (a converter missing, or probabilities off) is named in a warning
and answered by its own ``predict_proba``. ``export_onnx`` writes the graph to a file
(``model.onnx`` beside ``model.skops`` in the stability experiment), and ``OnnxPredictor`` runs a
saved one.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Callable

import numpy as np
from sklearn.ensemble import VotingClassifier
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import Pipeline

from ..io.atomic import atomic_path
from .models import PlattSVC, stable_column

TOLERANCE = 1e-5            # largest difference from predict_proba allowed for an exported model
_REGISTERED = False


class DeploymentWarning(UserWarning):
    """A model, or an ensemble member, runs through ``predict_proba`` instead of onnxruntime."""


def _register_converters() -> None:
    """``PlattSVC`` is a ``CalibratedClassifierCV``: convert it with that class's converter."""
    global _REGISTERED
    if _REGISTERED:
        return
    from skl2onnx import update_registered_converter
    from skl2onnx.operator_converters.calibrated_classifier_cv import convert_sklearn_calibrated_classifier_cv
    from skl2onnx.shape_calculators.linear_classifier import calculate_linear_classifier_output_shapes
    update_registered_converter(PlattSVC, "TvgdPlattSVC", calculate_linear_classifier_output_shapes,
                                convert_sklearn_calibrated_classifier_cv,
                                options={"zipmap": [True, False, "columns"], "nocl": [True, False]})
    _REGISTERED = True


def _plain(model):
    """The fitted estimator to export: a grid search's refitted best estimator."""
    return model.best_estimator_ if isinstance(model, GridSearchCV) else model


def to_onnx_bytes(model, n_features: int) -> bytes:
    """The model's ONNX graph (float64 input ``x`` of ``n_features`` columns; outputs the label
    and the (N, 2) probabilities)."""
    from skl2onnx import to_onnx
    from skl2onnx.common.data_types import DoubleTensorType
    _register_converters()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # skl2onnx's notes on opsets and unused initialisers
        model = _plain(model)
        final = model.steps[-1][1] if isinstance(model, Pipeline) else model
        # probabilities as one (N, 2) tensor, not a list of {class: p} maps
        graph = to_onnx(model, initial_types=[("x", DoubleTensorType([None, n_features]))],
                        options={id(final): {"zipmap": False}}, target_opset={"": 17, "ai.onnx.ml": 3})
    return graph.SerializeToString()


class OnnxPredictor:
    """p(stable) of one row (or many) from an ONNX graph made by ``to_onnx_bytes``."""

    def __init__(self, graph: bytes, classes=(0, 1)):
        import onnxruntime as ort
        self.graph = graph
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1            # one decision at a time: threads cost more than they give
        options.inter_op_num_threads = 1
        options.log_severity_level = 3
        self.session = ort.InferenceSession(graph, options, providers=["CPUExecutionProvider"])
        self.column = list(classes).index(1)
        self._input = self.session.get_inputs()[0].name
        self._output = self.session.get_outputs()[1].name

    def proba(self, x: np.ndarray) -> np.ndarray:
        """p(stable) of each row of ``x`` (N, features)."""
        x = np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64)
        return self.session.run([self._output], {self._input: x})[0][:, self.column]

    def __call__(self, features: np.ndarray) -> float:
        return float(self.proba(features)[0])

    @classmethod
    def load(cls, path, classes=(0, 1)) -> "OnnxPredictor":
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such ONNX model")
        return cls(path.read_bytes(), classes)


def _exact(model, check: np.ndarray) -> tuple[OnnxPredictor | None, str]:
    """The model on onnxruntime if its export matches ``predict_proba`` on ``check``, else why not."""
    try:
        runtime = OnnxPredictor(to_onnx_bytes(model, check.shape[1]), model.classes_)
    except Exception as e:                       # a converter missing for one of its types
        return None, f"not exportable ({type(e).__name__}: {str(e)[:120]})"
    diff = float(np.abs(runtime.proba(check) - model.predict_proba(check)[:, stable_column(model)]).max())
    if diff > TOLERANCE:
        return None, f"exported, but its probabilities differ from predict_proba by {diff:.1e}"
    return runtime, ""


def _members(model):
    """(scaler or None, fitted VotingClassifier) when ``model`` is a soft-voting ensemble."""
    if isinstance(model, Pipeline) and isinstance(model.steps[-1][1], VotingClassifier):
        return Pipeline(model.steps[:-1]) if len(model.steps) > 1 else None, model.steps[-1][1]
    if isinstance(model, VotingClassifier):
        return None, model
    return None, None


def onnx_predictor(model, check: np.ndarray) -> Callable[[np.ndarray], float]:
    """``features -> p(stable)`` for one row, on onnxruntime wherever the export is exact on the
    rows ``check`` (some of the model's training rows, say), else through ``predict_proba``
    with a ``DeploymentWarning`` naming what could not be exported."""
    check = np.asarray(check, dtype=np.float64)
    runtime, why = _exact(model, check)
    if runtime is not None:
        return runtime
    front, voting = _members(model)
    if voting is None or voting.voting != "soft" or voting.weights is not None:
        warnings.warn(f"{type(model).__name__}: {why}; p(stable) comes from predict_proba", DeploymentWarning)
        column = stable_column(model)
        return lambda x: float(model.predict_proba(np.atleast_2d(x))[0, column])
    inner = check if front is None else front.transform(check)
    parts = []
    for name, member in zip([n for n, _ in voting.estimators], voting.estimators_):
        member_runtime, member_why = _exact(member, inner)
        if member_runtime is None:
            warnings.warn(f"ensemble member {name!r}: {member_why}; it answers through predict_proba",
                          DeploymentWarning)
            column = stable_column(member)
            parts.append(lambda x, m=member, c=column: float(m.predict_proba(x)[0, c]))
        else:
            parts.append(member_runtime)

    def predict(x):                      # soft voting: the members' mean p(stable)
        row = np.atleast_2d(np.asarray(x, dtype=np.float64))
        if front is not None:
            row = front.transform(row)
        return float(np.mean([part(row) for part in parts]))
    return predict


def export_onnx(model, check: np.ndarray, path) -> tuple[Path | None, str]:
    """Write the model's ONNX graph to ``path`` (atomically) when it runs exactly on the rows
    ``check``: ``(path, "")``; else ``(None, why not)`` and no file."""
    check = np.asarray(check, dtype=np.float64)
    runtime, why = _exact(model, check)
    if runtime is None:
        return None, why
    path = Path(path)
    with atomic_path(path, suffix=".onnx") as tmp:
        Path(tmp).write_bytes(runtime.graph)          # the graph just checked
    return path, ""
