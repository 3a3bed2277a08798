"""Classifiers, their ONNX export (real files through onnxruntime) and a whole training run."""

import numpy as np
import pytest
from sklearn.calibration import CalibratedClassifierCV
from sklearn.svm import SVC

from modelstore import ModelStore
from rodpump.conditions import CONDITION_IDS
from rodpump.dataset import simulated_card_set
from rodpump.features import card_features
from tests.conftest import load_example
from worker import training


@pytest.fixture(scope="module")
def data():
    well = load_example("seed_well_01")
    train = simulated_card_set(well, 12, seed=2)
    valid = simulated_card_set(well, 6, seed=9, spread=1.5)
    index = {c: i for i, c in enumerate(CONDITION_IDS)}
    X = card_features("ifd", train.position, train.load, well.buoyant_rod_weight, well.fluid_load)
    Xv = card_features("ifd", valid.position, valid.load, well.buoyant_rod_weight, well.fluid_load)
    return well, (train, valid), X, np.array([index[c] for c in train.condition]), Xv, \
        np.array([index[c] for c in valid.condition])


@pytest.mark.parametrize("kind", training.CLASSIFIERS)
def test_onnx_export_reproduces_the_model(data, kind):
    _, _, X, y, Xv, yv = data
    model = training.fit(kind, X.astype(np.float32).astype(float), y)
    onnx_bytes = training.to_onnx(kind, model, X.shape[1])
    check = training.verify_export(model, onnx_bytes, Xv)
    assert check["label_mismatches"] == 0 and check["max_probability_difference"] <= 1e-4
    labels, probabilities = training.onnx_session(onnx_bytes).run(None, {"features": Xv.astype(np.float32)})
    assert probabilities.shape == (len(Xv), 16)
    assert (labels == probabilities.argmax(axis=1)).all()  # an answer's condition is its most probable one
    assert training.evaluate(model, Xv, yv)["accuracy"] > 0.7


def test_the_svm_is_one_vs_rest(data):
    """Seed Eq. 38: one SVM per condition, that condition's cards against all the others; the
    shared support vectors give each SVM's own decision value and Platt probability."""
    _, _, X, y, Xv, _ = data
    model = training.fit("svm", X, y)
    Z, Zv = model.scaler_.transform(X), model.scaler_.transform(Xv)
    decisions = np.stack([SVC(C=10.0, random_state=0).fit(Z, y == c).decision_function(Zv) for c in range(16)], axis=1)
    platt = np.stack([CalibratedClassifierCV(SVC(C=10.0, random_state=0), method="sigmoid", cv=5, ensemble=False)
                      .fit(Z, y == c).predict_proba(Zv)[:, 1] for c in range(16)], axis=1)
    assert np.allclose(model.decision_function(Xv), decisions, atol=1e-9)
    assert np.allclose(model.predict_proba(Xv), platt / platt.sum(axis=1, keepdims=True), atol=1e-12)
    # Platt's probability rises with the decision value: a card inside a condition's SVM scores high
    assert (np.argmax(decisions, axis=1) == model.predict(Xv)).mean() > 0.95


def test_the_svm_calibrates_a_condition_with_few_cards(data):
    """The genetic search fits on three quarters of the training set: a condition may keep few."""
    _, _, X, y, Xv, _ = data
    keep = np.concatenate([np.flatnonzero(y != 3), np.flatnonzero(y == 3)[:3]])
    model = training.fit("svm", X[keep], y[keep])
    assert model.predict_proba(Xv).shape == (len(Xv), 16)


def test_a_wrong_export_is_refused(data):
    _, _, X, y, Xv, _ = data
    elm = training.fit("elm", X, y)
    other = training.fit("elm", X, y, {"random_state": 5})
    with pytest.raises(training.ExportMismatch):
        training.verify_export(elm, training.to_onnx("elm", other, X.shape[1]), Xv)


def test_failed_verification_activates_nothing(data, tmp_path, monkeypatch):
    well, sets, *_ = data
    store = ModelStore(tmp_path)
    monkeypatch.setattr(training, "verify_export", lambda *a: (_ for _ in ()).throw(training.ExportMismatch("x")))
    with pytest.raises(training.ExportMismatch):
        training.train_and_store(well, store, "w", card_sets=sets, classifiers=("elm",))
    assert store.versions("w") == [] and store.active_version("w") is None


def test_training_run_stores_an_active_version(data, tmp_path):
    well, sets, *_ = data
    store = ModelStore(tmp_path)
    stages = []
    result = training.train_and_store(well, store, "w", card_sets=sets, classifiers=("elm", "svm"),
                                      feature_sets=("ifd", "icm"), progress=lambda s, f: stages.append(s))
    assert store.active_version("w") == result["version"] == "v0001"
    meta = store.active("w").meta
    assert meta["feature_set"] in ("ifd", "icm") and len(meta["candidates"]) == 4
    assert meta["validation"]["accuracy"] == max(c["validation_accuracy"] for c in meta["candidates"])
    assert ["features", "training", "exporting", "validating", "activating", "done"] == \
        [s for i, s in enumerate(stages) if s != "training" or stages[i - 1] != "training"][:6]


def test_genetic_optimisation_is_compared_with_plain_training(data, tmp_path):
    well, sets, *_ = data
    store = ModelStore(tmp_path)
    result = training.train_and_store(well, store, "w", card_sets=sets, classifiers=("elm", "svm"),
                                      feature_sets=("ifd",), optimise=True)
    modes = {(c["classifier"], c["training"]) for c in result["candidates"]}
    assert modes == {("elm", "plain"), ("elm", "genetic"), ("svm", "plain"), ("svm", "genetic")}
    for c in result["candidates"]:
        if c["training"] == "genetic":
            history = c["ga_history"]
            assert history == sorted(history, reverse=True)  # the elite never gets worse


def test_genetic_search_minimises():
    rng = np.random.default_rng(0)
    best, score, history = training.genetic_search(lambda g: float(np.sum((g - 0.3) ** 2)),
                                                   np.array([[-1.0, 1.0]] * 3), rng, 16, 15)
    assert score < 0.01 and np.allclose(best, 0.3, atol=0.1)


def test_the_svm_answers_a_card_unlike_any_it_was_trained_on(data):
    """Far from every support vector each Platt probability can round to 0: the answer must still
    be a probability vector, the same from ONNX as in memory."""
    _, _, X, y, Xv, _ = data
    model = training.fit("svm", X, y)
    model.intercept_ = model.intercept_ - 60.0  # every SVM's score far below its training range
    far = Xv[:8]
    onnx_bytes = training.to_onnx("svm", model, X.shape[1])
    labels, probabilities = training.onnx_session(onnx_bytes).run(None, {"features": far.astype(np.float32)})
    expected = model.predict_proba(far)
    assert np.isfinite(expected).all() and np.allclose(expected.sum(axis=1), 1.0)
    assert np.allclose(probabilities, expected, atol=1e-6) and (labels == model.predict(far)).all()


def test_the_genetic_search_holds_out_a_quarter_of_each_condition(data):
    _, _, X, y, _, _ = data
    keep = np.concatenate([np.flatnonzero(y == c)[:8] for c in range(16)])  # the smallest training set
    for seed in (100, 1):  # 100: a random quarter of all would leave a condition one card to fit on
        params, history = training.optimised_params("svm", X[keep], y[keep], np.random.default_rng(seed))
        assert params["C"] > 0 and history


def test_an_svm_export_that_moves_a_label_is_made_again_in_double_precision(data, monkeypatch):
    """The single-precision kernel may move a near-tied card's label; the SVM is then exported in
    double precision throughout, which reproduces the model to rounding."""
    _, _, X, y, Xv, _ = data
    model = training.fit("svm", X, y)
    single = training.to_onnx("svm", model, X.shape[1])
    check = training.verify_export

    def moved_once(m, onnx_bytes, features):  # as if the single-precision kernel moved a label
        if onnx_bytes == single:
            raise training.ExportMismatch("1 label")
        return check(m, onnx_bytes, features)

    monkeypatch.setattr(training, "verify_export", moved_once)
    onnx_bytes, result = training.verified_export("svm", model, single, Xv)
    assert onnx_bytes != single and result["kernel"] == "double precision"
    assert result["label_mismatches"] == 0 and result["max_probability_difference"] < 1e-6
    elm, other = training.fit("elm", X, y), training.fit("elm", X, y, {"random_state": 5})
    with pytest.raises(training.ExportMismatch):  # other classifiers get no second try
        training.verified_export("elm", elm, training.to_onnx("elm", other, X.shape[1]), Xv)
