"""ONNX export of every classifier: real graphs through onnxruntime, checked against the model."""

import numpy as np
import pytest

from rodpump import classifiers, onnx_export


@pytest.mark.parametrize("kind", classifiers.CLASSIFIERS)
def test_onnx_export_reproduces_the_model(classifier_data, kind):
    _, _, X, y, Xv, yv = classifier_data
    model = classifiers.fit(kind, X.astype(np.float32).astype(float), y)
    onnx_bytes = onnx_export.to_onnx(kind, model, X.shape[1])
    check = onnx_export.verify_export(model, onnx_bytes, Xv)
    assert check["label_mismatches"] == 0 and check["max_probability_difference"] <= 1e-4
    labels, probabilities = onnx_export.onnx_session(onnx_bytes).run(None, {"features": Xv.astype(np.float32)})
    assert probabilities.shape == (len(Xv), 16)
    assert (labels == probabilities.argmax(axis=1)).all()  # an answer's condition is its most probable one
    assert classifiers.evaluate(model, Xv, yv)["accuracy"] > 0.7


def test_a_wrong_export_is_refused(classifier_data):
    _, _, X, y, Xv, _ = classifier_data
    elm = classifiers.fit("elm", X, y)
    other = classifiers.fit("elm", X, y, {"random_state": 5})
    with pytest.raises(onnx_export.ExportMismatch):
        onnx_export.verify_export(elm, onnx_export.to_onnx("elm", other, X.shape[1]), Xv)


def test_the_svm_answers_a_card_unlike_any_it_was_trained_on(classifier_data):
    """Far from every support vector each Platt probability can round to 0: the answer must still
    be a probability vector, the same from ONNX as in memory."""
    _, _, X, y, Xv, _ = classifier_data
    model = classifiers.fit("svm", X, y)
    model.intercept_ = model.intercept_ - 60.0  # every SVM's score far below its training range
    far = Xv[:8]
    onnx_bytes = onnx_export.to_onnx("svm", model, X.shape[1])
    labels, probabilities = onnx_export.onnx_session(onnx_bytes).run(None, {"features": far.astype(np.float32)})
    expected = model.predict_proba(far)
    assert np.isfinite(expected).all() and np.allclose(expected.sum(axis=1), 1.0)
    assert np.allclose(probabilities, expected, atol=1e-6) and (labels == model.predict(far)).all()


def test_an_svm_export_that_moves_a_label_is_made_again_in_double_precision(classifier_data, monkeypatch):
    """The single-precision kernel may move a near-tied card's label; the SVM is then exported in
    double precision throughout, which reproduces the model to rounding."""
    _, _, X, y, Xv, _ = classifier_data
    model = classifiers.fit("svm", X, y)
    single = onnx_export.to_onnx("svm", model, X.shape[1])
    check = onnx_export.verify_export

    def moved_once(m, onnx_bytes, features):  # as if the single-precision kernel moved a label
        if onnx_bytes == single:
            raise onnx_export.ExportMismatch("1 label")
        return check(m, onnx_bytes, features)

    monkeypatch.setattr(onnx_export, "verify_export", moved_once)
    onnx_bytes, result = onnx_export.verified_export("svm", model, single, Xv)
    assert onnx_bytes != single and result["kernel"] == "double precision"
    assert result["label_mismatches"] == 0 and result["max_probability_difference"] < 1e-6
    elm, other = classifiers.fit("elm", X, y), classifiers.fit("elm", X, y, {"random_state": 5})
    with pytest.raises(onnx_export.ExportMismatch):  # other classifiers get no second try
        onnx_export.verified_export("elm", elm, onnx_export.to_onnx("elm", other, X.shape[1]), Xv)



def test_an_ensemble_is_one_graph_that_averages_its_members(classifier_data):
    """The ensemble's graph answers the mean of its members' probabilities, each member's graph
    inside it as it would be alone."""
    _, _, X, y, Xv, _ = classifier_data
    X = X.astype(np.float32).astype(float)
    members = [(kind, classifiers.fit(kind, X, y)) for kind in classifiers.CLASSIFIERS]
    ensemble = classifiers.Ensemble(members)
    onnx_bytes, check = onnx_export.verified_export("ensemble", ensemble, onnx_export.to_onnx("ensemble", ensemble, X.shape[1]), Xv)
    assert check["label_mismatches"] == 0 and check["max_probability_difference"] <= 1e-4
    labels, probabilities = onnx_export.onnx_session(onnx_bytes).run(None, {"features": Xv.astype(np.float32)})
    alone = [onnx_export.onnx_session(onnx_export.to_onnx(kind, model, X.shape[1])).run(
        ["probabilities"], {"features": Xv.astype(np.float32)})[0] for kind, model in members]
    assert np.allclose(probabilities, np.mean(alone, axis=0), atol=1e-6)
    assert (labels == probabilities.argmax(axis=1)).all()


def test_a_weighted_ensemble_graph_answers_the_weighted_mean(classifier_data):
    """Members of unequal weight (a kind from several random starts): the graph's probabilities
    are the weighted mean of the members', as the in-memory ensemble's."""
    _, _, X, y, Xv, _ = classifier_data
    X = X.astype(np.float32).astype(float)
    members = [("svm", classifiers.fit("svm", X, y))] + [("elm", classifiers.fit("elm", X, y, random_state=s))
                                                         for s in range(3)]
    ensemble = classifiers.Ensemble(members, [1.0, 1 / 3, 1 / 3, 1 / 3])
    assert ensemble.weights == pytest.approx([0.5, 1 / 6, 1 / 6, 1 / 6])
    onnx_bytes, check = onnx_export.verified_export("ensemble", ensemble, onnx_export.to_onnx("ensemble", ensemble, X.shape[1]), Xv)
    assert check["label_mismatches"] == 0 and check["max_probability_difference"] <= 1e-4
    _, probabilities = onnx_export.onnx_session(onnx_bytes).run(None, {"features": Xv.astype(np.float32)})
    alone = [model.predict_proba(Xv) for _, model in members]
    assert np.allclose(probabilities, 0.5 * alone[0] + (alone[1] + alone[2] + alone[3]) / 6, atol=1e-4)
    with pytest.raises(ValueError):
        classifiers.Ensemble(members, [1.0, 0.0, 1.0, 1.0])
