"""The stability models on onnxruntime: the exported graphs give predict_proba's probabilities."""

import warnings

import numpy as np
import pytest

from tvgd.errors import DataFormatError

from tvgd.stability.deploy import (TOLERANCE, DeployedModel, DeploymentWarning, OnnxPredictor, export_onnx,
                                   onnx_predictor)
from tvgd.stability.models import PAPER_MODELS, TUNED_MODELS, make_model
from tvgd.stability.table import read_tactile_table


def table(n=120, n_features=16, seed=0):
    rng = np.random.default_rng(seed)
    y = rng.integers(0, 2, n)
    x = rng.normal(0, 1, (n, n_features)) * 2000 + 900 * y[:, None]        # pressures in Pa
    return x, y, rng.integers(0, 4, n)


@pytest.mark.parametrize("name", PAPER_MODELS + ("tuned_svc", "tuned_lr", "tuned_forest"))
def test_every_exported_model_gives_predict_probas_probabilities(name):
    x, y, groups = table()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)         # Platt fallbacks on the small folds
        model = make_model(name, groups=groups[:80]).fit(x[:80], y[:80])
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeploymentWarning)    # nothing falls back
        predict = onnx_predictor(model, x[:80])
    assert isinstance(predict, DeployedModel) and predict.on_runtime == (1, 1)     # the whole model on onnxruntime
    expected = model.predict_proba(x[80:])[:, 1]
    np.testing.assert_allclose(predict.proba(x[80:]), expected, atol=TOLERANCE)
    assert predict(x[80]) == pytest.approx(expected[0], abs=TOLERANCE)


def test_a_member_that_does_not_export_exactly_is_named_and_answers_through_predict_proba(tmp_path):
    from sklearn.ensemble import VotingClassifier
    from sklearn.linear_model import LogisticRegression
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler
    x, y, _ = table()
    # skl2onnx's graph of a distance-weighted 5-NN does not give scikit-learn's probabilities
    voting = VotingClassifier([("lr", LogisticRegression(max_iter=2000)),
                               ("knn5", KNeighborsClassifier(5, weights="distance"))], voting="soft",
                              flatten_transform=False)
    model = Pipeline([("scale", StandardScaler()), ("model", voting)]).fit(x[:80], y[:80])
    with pytest.warns(DeploymentWarning, match="member 'knn5'"):
        predict = onnx_predictor(model, x[:80])
    expected = model.predict_proba(x[80:90])[:, 1]
    np.testing.assert_allclose([predict(row) for row in x[80:90]], expected, atol=TOLERANCE)
    # no one graph gives its probabilities, so no file is written
    path, why = predict.write_onnx(tmp_path / "model.onnx")
    assert path is None and "differ from predict_proba" in why and not (tmp_path / "model.onnx").exists()


def test_the_exported_file_runs_on_its_own(tmp_path):
    x, y, _ = table()
    model = make_model("ensemble").fit(x, y)
    path, why = export_onnx(model, x[:50], tmp_path / "model.onnx")
    assert why == "" and path.is_file()
    np.testing.assert_allclose(OnnxPredictor.load(path).proba(x), model.predict_proba(x)[:, 1], atol=TOLERANCE)
    # the deployed model writes the graph it checked: the same file
    again, why = DeployedModel(model, x[:50]).write_onnx(tmp_path / "deployed.onnx")
    assert why == "" and again.read_bytes() == path.read_bytes()
    # a truncated or foreign file is refused in one line naming it, not onnxruntime's raw error
    (tmp_path / "cut.onnx").write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    with pytest.raises(DataFormatError, match=r"cut.onnx: not a stability model onnxruntime can run"):
        OnnxPredictor.load(tmp_path / "cut.onnx")
    import onnx
    from onnx import TensorProto, helper
    identity = helper.make_model(helper.make_graph(
        [helper.make_node("Identity", ["x"], ["y"])], "g",
        [helper.make_tensor_value_info("x", TensorProto.DOUBLE, [None, 3])],
        [helper.make_tensor_value_info("y", TensorProto.DOUBLE, [None, 3])]), opset_imports=[helper.make_opsetid("", 17)])
    identity.ir_version = 8
    (tmp_path / "other.onnx").write_bytes(identity.SerializeToString())
    with pytest.raises(DataFormatError, match=r"other.onnx: .*one input .* two outputs .* has 1 and 1"):
        OnnxPredictor.load(tmp_path / "other.onnx")
    assert onnx.load_from_string(path.read_bytes()).graph.output      # the good file is untouched


def test_the_real_biotac_ensemble_exports_exactly(shared_data, tmp_path):
    path = shared_data / "tactile" / "bts3_palmside" / "biotac-palmside-grasps.csv"
    if not path.is_file():
        pytest.skip("the BioTac table is not present")
    t = read_tactile_table(path, label_column="slipped", group_column="object", positive_label=0)
    model = make_model("ensemble").fit(t.features[:1000], t.stable[:1000])
    saved, why = export_onnx(model, t.features[:1000], tmp_path / "model.onnx")
    assert why == ""
    np.testing.assert_allclose(OnnxPredictor.load(saved).proba(t.features[1000:]),
                               model.predict_proba(t.features[1000:])[:, 1], atol=TOLERANCE)


def test_the_nearest_neighbours_run_as_cache_sized_broadcasts_and_the_deployed_model_pickles():
    import pickle

    import onnx

    from tvgd.stability.deploy import to_onnx_bytes
    x, y, _ = table(n=700, n_features=128)               # 2 pads x 8 x 8 taxels, as the bench's
    model = make_model("ensemble").fit(x[:600], y[:600])
    knn = model.named_steps["model"].estimators_[1]
    ops = [n.op_type for n in onnx.load_from_string(to_onnx_bytes(knn, x.shape[1])).graph.node]
    # 600 stored rows of 128 doubles: three blocks of at most 256 rows (256 KB), then one TopK
    assert "Scan" not in ops and {"Sub", "Abs", "Concat", "TopK"} <= set(ops)
    assert ops.count("ReduceSum") == 3 and ops.count("TopK") == 1
    predict = DeployedModel(model, x[:600])
    again = pickle.loads(pickle.dumps(predict))          # as the closed loop's workers get it
    expected = model.predict_proba(x[600:])[:, 1]
    np.testing.assert_allclose(again.proba(x[600:]), expected, atol=TOLERANCE)
    np.testing.assert_allclose(predict.proba(x[600:]), expected, atol=TOLERANCE)
    assert predict(x[600]) == pytest.approx(expected[0], abs=TOLERANCE)


def test_the_closed_loop_runs_the_model_on_onnxruntime():
    import tvgd.stability.closed_loop as cl
    x, y, _ = table()
    model = make_model("ensemble").fit(x, y)
    assert isinstance(cl.deployed(model, x[:50]), DeployedModel)
    with pytest.raises(ValueError, match="pass check=features"):
        cl.deployed(model, None)
    assert not hasattr(cl, "compile_predictor")       # the predictor that reads private attributes is not used


def test_the_svc_runs_as_matrix_products_in_double_precision():
    import onnx

    from tvgd.stability.deploy import to_onnx_bytes
    x, y, _ = table(n=200, n_features=32)
    model = make_model("svc").fit(x[:150], y[:150])
    graph = to_onnx_bytes(model, x.shape[1])
    ops = {n.op_type for n in onnx.load_from_string(graph).graph.node}
    assert "SVMClassifier" not in ops and "MatMul" in ops
    # skl2onnx's SVMClassifier computes in float32; the matrix products keep float64
    got = OnnxPredictor(graph).proba(x[150:])
    np.testing.assert_allclose(got, model.predict_proba(x[150:])[:, 1], atol=1e-9)
