"""The classifiers (one-vs-rest SVM, its Platt calibration) and the genetic search."""

import numpy as np
import pytest
from sklearn.calibration import CalibratedClassifierCV
from sklearn.svm import SVC

from rodpump import classifiers


def test_the_svm_is_one_vs_rest(classifier_data):
    """Seed Eq. 38: one SVM per condition, that condition's cards against all the others; the
    shared support vectors give each SVM's own decision value and Platt probability."""
    _, _, X, y, Xv, _ = classifier_data
    model = classifiers.fit("svm", X, y)
    Z, Zv = model.scaler_.transform(X), model.scaler_.transform(Xv)
    decisions = np.stack([SVC(C=10.0, random_state=0).fit(Z, y == c).decision_function(Zv) for c in range(16)], axis=1)
    platt = np.stack([CalibratedClassifierCV(SVC(C=10.0, random_state=0), method="sigmoid", cv=5, ensemble=False)
                      .fit(Z, y == c).predict_proba(Zv)[:, 1] for c in range(16)], axis=1)
    assert np.allclose(model.decision_function(Xv), decisions, atol=1e-9)
    assert np.allclose(model.predict_proba(Xv), platt / platt.sum(axis=1, keepdims=True), atol=1e-12)
    # Platt's probability rises with the decision value: a card inside a condition's SVM scores high
    assert (np.argmax(decisions, axis=1) == model.predict(Xv)).mean() > 0.95


def test_the_svm_calibrates_a_condition_with_few_cards(classifier_data):
    """The genetic search fits on three quarters of the training set: a condition may keep few."""
    _, _, X, y, Xv, _ = classifier_data
    keep = np.concatenate([np.flatnonzero(y != 3), np.flatnonzero(y == 3)[:3]])
    model = classifiers.fit("svm", X[keep], y[keep])
    assert model.predict_proba(Xv).shape == (len(Xv), 16)


def test_genetic_search_minimises():
    rng = np.random.default_rng(0)
    best, score, history = classifiers.genetic_search(lambda g: float(np.sum((g - 0.3) ** 2)),
                                                   np.array([[-1.0, 1.0]] * 3), rng, 16, 15)
    assert score < 0.01 and np.allclose(best, 0.3, atol=0.1)


def test_the_genetic_search_holds_out_a_quarter_of_each_condition(classifier_data):
    _, _, X, y, _, _ = classifier_data
    keep = np.concatenate([np.flatnonzero(y == c)[:8] for c in range(16)])  # the smallest training set
    for seed in (100, 1):  # 100: a random quarter of all would leave a condition one card to fit on
        params, history = classifiers.optimised_params("svm", X[keep], y[keep], np.random.default_rng(seed))
        assert params["C"] > 0 and history


def test_an_ensemble_averages_its_members_probabilities(classifier_data):
    _, _, X, y, Xv, yv = classifier_data
    members = [(kind, classifiers.fit(kind, X, y)) for kind in ("elm", "svm")]
    ensemble = classifiers.Ensemble(members)
    expected = (members[0][1].predict_proba(Xv) + members[1][1].predict_proba(Xv)) / 2
    assert np.allclose(ensemble.predict_proba(Xv), expected)
    assert (ensemble.predict(Xv) == expected.argmax(axis=1)).all() and ensemble.kinds == ["elm", "svm"]
    with pytest.raises(ValueError):
        classifiers.Ensemble([])
