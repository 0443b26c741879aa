"""A fitted stability model on a supported runtime: exported with skl2onnx, run with onnxruntime.

The closed loop asks for p(stable) once per 20 ms control cycle, one grasp at a time.
scikit-learn's ``predict_proba`` checks its input and dispatches through the Pipeline, the
VotingClassifier and the calibration wrapper on every call (about 2 ms for the paper's
ensemble). An ONNX graph of the same model, run by onnxruntime on one thread, computes the same
probabilities without that overhead, and reads no private scikit-learn attribute.

``DeployedModel(model, check=X)`` (or ``onnx_predictor``) exports the model in float64 and
checks it on the rows ``check``: its probabilities must equal ``predict_proba``'s within
``TOLERANCE``. A soft-voting ensemble whose whole graph cannot be exported is exported member by
member; a member that cannot be exported exactly (a converter missing, or probabilities off) is
named in a warning and answered by its own ``predict_proba``. The closed loop runs it.
``DeployedModel.write_onnx`` (or ``export_onnx`` from a fitted model) writes the checked graph to a
file (``model.onnx`` beside ``model.skops`` in the stability experiment), and ``OnnxPredictor``
runs a saved one.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from sklearn.ensemble import VotingClassifier
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import Pipeline

from ..io.atomic import atomic_path
from ..errors import DataFormatError, first_line
from .models import PlattSVC, stable_column

TOLERANCE = 1e-5            # largest difference from predict_proba allowed for an exported model
_BLOCK_BYTES = 256 * 1024   # the k-NN graph's stored rows per distance block, in bytes
_MATMUL_SVC = True          # False: skl2onnx's own SVC graph (the decision benchmark's earlier graph)
_REGISTERED = False


class DeploymentWarning(UserWarning):
    """A model, or an ensemble member, runs through ``predict_proba`` instead of onnxruntime."""


def _graph_writers(scope, container):
    """``constant(base, array, kind)`` adds an initialiser, ``node(kind, inputs, **attrs)`` a node
    with one output; both return the new name."""
    from onnx import TensorProto

    def constant(base, array, kind=TensorProto.INT64):
        n = scope.get_unique_variable_name(base)
        container.add_initializer(n, kind, list(np.shape(array)), np.ravel(array).tolist())
        return n

    def node(kind, inputs, **attrs):
        out = scope.get_unique_variable_name(kind.lower())
        container.add_node(kind, inputs, [out], name=scope.get_unique_operator_name(kind), **attrs)
        return out
    return constant, node


def _matmul_rbf_svc(scope, operator, container) -> None:
    """A binary RBF SVC's decision values, as the calibration above it asks for them (raw scores),
    in float64 through one matrix product: |x - s|^2 = |x|^2 - 2 x.s + |s|^2 for all support
    vectors s at once, then exp(-gamma |x - s|^2) . dual coefficients + intercept.
    skl2onnx's own converter runs the ``SVMClassifier`` operator, which loops over the support
    vectors in float32: the member's graph took 0.17 ms against 0.13 ms this way for 1,405 of
    them on one core, and was 4e-7 from ``predict_proba`` against 2e-15. Anything else goes to it."""
    from onnx import TensorProto
    from skl2onnx.operator_converters.support_vector_machines import convert_sklearn_svm_classifier
    op = operator.raw_operator
    raw_scores = container.get_options(op, dict(raw_scores=False))["raw_scores"]
    double_input = operator.inputs[0].type.to_onnx_type().tensor_type.elem_type == TensorProto.DOUBLE
    if not (_MATMUL_SVC and raw_scores and double_input and op.kernel == "rbf" and len(op.classes_) == 2
            and np.issubdtype(np.asarray(op.classes_).dtype, np.integer)):
        return convert_sklearn_svm_classifier(scope, operator, container)
    constant, node = _graph_writers(scope, container)
    double = TensorProto.DOUBLE
    # the fitted gamma (``gamma="scale"`` resolved at fit) is read as skl2onnx's converter reads
    # it; the export is checked against predict_proba
    vectors = np.asarray(op.support_vectors_, dtype=np.float64)
    x = operator.inputs[0].full_name
    x_sq = node("ReduceSum", [node("Mul", [x, x]), constant("axis1", [1])], keepdims=1)            # (N, 1)
    cross = node("MatMul", [x, constant("vectors_t", vectors.T, double)])                           # (N, S)
    dist = node("Add", [node("Sub", [x_sq, node("Mul", [cross, constant("two", [2.0], double)])]),
                        constant("vectors_sq", (vectors ** 2).sum(1)[None], double)])              # (N, S)
    kernel = node("Exp", [node("Mul", [dist, constant("minus_gamma", [-float(op._gamma)], double)])])
    decision = node("Add", [node("MatMul", [kernel, constant("dual_coef", np.asarray(op.dual_coef_[0])[:, None], double)]),
                            constant("intercept", [float(op.intercept_[0])], double)])            # (N, 1)
    container.add_node("Concat", [node("Neg", [decision]), decision], [operator.outputs[1].full_name], axis=1,
                       name=scope.get_unique_operator_name("Concat"))
    # decision > 0 is classes_[1], as in scikit-learn
    positive = node("Cast", [node("Greater", [decision, constant("zero", [0.0], double)])], to=TensorProto.INT64)
    container.add_node("Gather", [constant("classes", np.asarray(op.classes_, dtype=np.int64)),
                                  node("Squeeze", [positive, constant("axis1b", [1])])],
                       [operator.outputs[0].full_name], name=scope.get_unique_operator_name("Gather"))


def _vectorised_knn(scope, operator, container) -> None:
    """k-nearest neighbours (uniform weights, or one neighbour; Manhattan or Euclidean distance)
    as one broadcast: the distances from each row to every stored one in a single Sub / Abs (or
    square) / ReduceSum, then TopK, the neighbours' classes and their share per class.
    skl2onnx's own converter runs a ``Scan`` over the stored rows, one small step each (4.7 ms
    for 1,800 rows on one core); its ``CDist`` variant has no Manhattan kernel in onnxruntime.
    Anything else goes to skl2onnx's converter."""
    from onnx import TensorProto
    from skl2onnx.operator_converters.nearest_neighbours import convert_nearest_neighbors_classifier
    op = operator.raw_operator
    metric, params = op.effective_metric_, op.effective_metric_params_ or {}
    p = {"manhattan": 1, "euclidean": 2}.get(metric, params.get("p") if metric == "minkowski" else None)
    double_input = operator.inputs[0].type.to_onnx_type().tensor_type.elem_type == TensorProto.DOUBLE
    # with one neighbour, weighting by distance gives it the whole vote, as uniform weights do
    one_vote_each = op.weights == "uniform" or op.n_neighbors == 1
    if not (one_vote_each and p in (1, 2) and double_input and np.issubdtype(np.asarray(op.classes_).dtype, np.integer)):
        return convert_nearest_neighbors_classifier(scope, operator, container)
    name = scope.get_unique_variable_name
    constant, node = _graph_writers(scope, container)
    # the stored rows and their class indices are read here, at export; the export is then
    # checked against predict_proba, so a change in scikit-learn's storage cannot pass unseen
    stored = np.asarray(op._fit_X, dtype=np.float64)
    labels = np.asarray(op._y, dtype=np.int64)
    classes = np.asarray(op.classes_, dtype=np.int64)

    rows = node("Unsqueeze", [operator.inputs[0].full_name, constant("axis1", [1])])           # (N, 1, D)
    # the stored rows in blocks whose one-row difference fits a core's L2 cache: a single
    # broadcast over all 1,800 rows streams 1.8 MB through memory three times (Sub, Abs,
    # ReduceSum) and takes 1.5x as long (0.38 against 0.25 ms median for 8 blocks of 225 rows)
    per_block = max(1, _BLOCK_BYTES // (8 * stored.shape[1]))
    blocks = []
    for start in range(0, len(stored), per_block):
        diff = node("Sub", [rows, constant("stored", stored[start:start + per_block], TensorProto.DOUBLE)])  # (N, m, D)
        size = node("Abs", [diff]) if p == 1 else node("Mul", [diff, diff])
        blocks.append(node("ReduceSum", [size, constant("axis2", [2])], keepdims=0))          # (N, m)
    dist = blocks[0] if len(blocks) == 1 else node("Concat", blocks, axis=1)                    # (N, M)
    topk = [name("top_dist"), name("top_index")]
    container.add_node("TopK", [dist, constant("k", [op.n_neighbors])], topk, largest=0, sorted=1,
                       name=scope.get_unique_operator_name("TopK"))
    neighbour = node("Gather", [constant("labels", labels), topk[1]])                          # (N, k)
    same = node("Equal", [node("Unsqueeze", [neighbour, constant("axis2b", [2])]),
                          constant("class_index", np.arange(len(classes)))])                   # (N, k, C)
    container.add_node("ReduceMean", [node("Cast", [same], to=TensorProto.DOUBLE)], [operator.outputs[1].full_name],
                       axes=[1], keepdims=0, name=scope.get_unique_operator_name("ReduceMean"))
    best = node("ArgMax", [operator.outputs[1].full_name], axis=1, keepdims=0)
    container.add_node("Gather", [constant("classes", classes), best], [operator.outputs[0].full_name],
                       name=scope.get_unique_operator_name("Gather"))


def _register_converters() -> None:
    """``PlattSVC`` is a ``CalibratedClassifierCV``: convert it with that class's converter; the
    SVC inside it with ``_matmul_rbf_svc``, the k-nearest neighbours with ``_vectorised_knn``."""
    global _REGISTERED
    if _REGISTERED:
        return
    from skl2onnx import update_registered_converter
    from skl2onnx.operator_converters.calibrated_classifier_cv import convert_sklearn_calibrated_classifier_cv
    from skl2onnx.shape_calculators.linear_classifier import calculate_linear_classifier_output_shapes
    from skl2onnx.shape_calculators.support_vector_machines import calculate_sklearn_svm_output_shapes
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.svm import SVC
    update_registered_converter(SVC, "SklearnSVC", calculate_sklearn_svm_output_shapes, _matmul_rbf_svc,
                                options={"zipmap": [True, False, "columns"], "nocl": [True, False],
                                         "output_class_labels": [False, True], "raw_scores": [True, False]})
    update_registered_converter(PlattSVC, "TvgdPlattSVC", calculate_linear_classifier_output_shapes,
                                convert_sklearn_calibrated_classifier_cv,
                                options={"zipmap": [True, False, "columns"], "nocl": [True, False]})
    update_registered_converter(KNeighborsClassifier, "SklearnKNeighborsClassifier",
                                calculate_linear_classifier_output_shapes, _vectorised_knn,
                                options={"zipmap": [True, False, "columns"], "nocl": [True, False],
                                         "raw_scores": [True, False], "output_class_labels": [False, True],
                                         "optim": [None, "cdist"]})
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
        n_in, n_out = len(self.session.get_inputs()), len(self.session.get_outputs())
        if n_in != 1 or n_out != 2:
            raise ValueError("a stability model's graph has one input (the features) and two outputs (label, "
                             f"probabilities), this one has {n_in} and {n_out}")
        self.column = list(classes).index(1)
        self._input = self.session.get_inputs()[0].name
        self._output = self.session.get_outputs()[1].name

    def proba(self, x: np.ndarray, batch: int = 32) -> np.ndarray:
        """p(stable) of each row of ``x`` (N, features), ``batch`` rows at a time (the nearest
        neighbours' graph holds rows x stored rows x features at once)."""
        x = np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64)
        parts = [self.session.run([self._output], {self._input: x[a:a + batch]})[0][:, self.column]
                 for a in range(0, len(x), batch)]
        return np.concatenate(parts) if parts else np.zeros(0)

    def __call__(self, features: np.ndarray) -> float:
        row = np.ascontiguousarray(np.reshape(features, (1, -1)), dtype=np.float64)
        return float(self.session.run([self._output], {self._input: row})[0][0, self.column])

    @property
    def features(self) -> int | None:
        """The feature width the graph takes (None where it leaves it open)."""
        shape = self.session.get_inputs()[0].shape
        return shape[1] if len(shape) == 2 and isinstance(shape[1], int) else None

    @classmethod
    def load(cls, path, classes=(0, 1), features: int | None = None) -> "OnnxPredictor":
        """A graph written by ``write_onnx``; with ``features``, one that takes another width is
        refused here, in one line, not inside onnxruntime at the first prediction."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such ONNX model")
        try:
            predictor = cls(path.read_bytes(), classes)
        except Exception as e:              # onnxruntime's own (InvalidProtobuf, Fail, ...), raw otherwise
            raise DataFormatError(path, f"not a stability model onnxruntime can run ({first_line(e, 160)}); "
                                        "write it again with the stability experiment") from None
        if features is not None and predictor.features not in (None, features):
            raise DataFormatError(path, f"the graph takes {predictor.features} features, but this pipeline gives it "
                                        f"{features} (a model fitted on another sensor or feature set)")
        return predictor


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


class DeployedModel:
    """``features -> p(stable)`` for one row: the model's ONNX graph on onnxruntime, checked on
    construction to give ``predict_proba``'s probabilities on the rows ``check``. A soft-voting
    ensemble whose whole graph does not is deployed member by member, and a member that cannot be
    exported exactly is named in a ``DeploymentWarning`` and answered by its own
    ``predict_proba``. It pickles (the graphs as bytes), so worker processes can run it: each
    process opens its onnxruntime sessions on the first call."""

    def __init__(self, model, check: np.ndarray):
        check = np.asarray(check, dtype=np.float64)
        self.front = None                        # the ensemble's scaler, when deployed member by member
        runtime, why = _exact(model, check)
        self.why_not_one_graph = why             # "" when the whole model runs as one checked graph
        if runtime is not None:
            self.parts = [(runtime.graph, tuple(model.classes_), None)]
        else:
            front, voting = _members(model)
            if voting is None or voting.voting != "soft" or voting.weights is not None:
                warnings.warn(f"{type(model).__name__}: {why}; p(stable) comes from predict_proba", DeploymentWarning)
                self.parts = [(None, None, model)]
            else:
                self.front = front
                inner = check if front is None else front.transform(check)
                self.parts = []
                for name, member in zip([n for n, _ in voting.estimators], voting.estimators_):
                    member_runtime, member_why = _exact(member, inner)
                    if member_runtime is None:
                        warnings.warn(f"ensemble member {name!r}: {member_why}; it answers through predict_proba",
                                      DeploymentWarning)
                        self.parts.append((None, None, member))
                    else:
                        self.parts.append((member_runtime.graph, tuple(member.classes_), None))
        self._runtimes = None

    @property
    def on_runtime(self) -> tuple[int, int]:
        """(parts on onnxruntime, parts in all)."""
        return sum(graph is not None for graph, _, _ in self.parts), len(self.parts)

    def write_onnx(self, path) -> tuple[Path | None, str]:
        """Write the whole model's checked graph to ``path`` (atomically), what a robot's controller
        loads: ``(path, "")``; ``(None, why not)`` and no file when the model is not one graph."""
        if self.why_not_one_graph:
            return None, self.why_not_one_graph
        return _write_graph(self.parts[0][0], path), ""

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_runtimes"] = None                # sessions do not pickle: opened again where it runs
        return state

    def _open(self) -> list:
        if self._runtimes is None:
            self._runtimes = [OnnxPredictor(graph, classes) if graph is not None else
                              (lambda x, m=model, c=stable_column(model): float(m.predict_proba(x)[0, c]))
                              for graph, classes, model in self.parts]
        return self._runtimes

    def __call__(self, features: np.ndarray) -> float:
        row = np.atleast_2d(np.asarray(features, dtype=np.float64))
        if self.front is not None:
            row = self.front.transform(row)
        return float(np.mean([part(row) for part in self._open()]))    # soft voting: the members' mean

    def proba(self, x: np.ndarray) -> np.ndarray:
        """p(stable) of each row of ``x`` (N, features)."""
        return np.array([self(row) for row in np.atleast_2d(x)])


def onnx_predictor(model, check: np.ndarray) -> DeployedModel:
    """``features -> p(stable)`` for one row on onnxruntime (``DeployedModel``)."""
    return DeployedModel(model, check)


def export_onnx(model, check: np.ndarray, path) -> tuple[Path | None, str]:
    """Write the model's ONNX graph to ``path`` (atomically) when it runs exactly on the rows
    ``check``: ``(path, "")``; else ``(None, why not)`` and no file."""
    check = np.asarray(check, dtype=np.float64)
    runtime, why = _exact(model, check)
    if runtime is None:
        return None, why
    return _write_graph(runtime.graph, path), ""       # the graph just checked


def _write_graph(graph: bytes, path) -> Path:
    path = Path(path)
    with atomic_path(path, suffix=".onnx") as tmp:
        Path(tmp).write_bytes(graph)
    return path
