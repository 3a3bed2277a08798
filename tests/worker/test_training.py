"""A whole training run: candidates compared, the best exported, checked, stored and activated."""

import numpy as np
import pytest

from modelstore import ModelStore
from rodpump import onnx_export
from rodpump.dataset import simulated_card_set
from tests.conftest import load_example
from worker import training


@pytest.fixture(scope="module")
def data():
    well = load_example("seed_well_01")
    return well, (simulated_card_set(well, 12, seed=2), simulated_card_set(well, 6, seed=9, spread=1.5))


def test_failed_verification_activates_nothing(data, tmp_path, monkeypatch):
    well, sets, *_ = data
    store = ModelStore(tmp_path)
    monkeypatch.setattr(onnx_export, "verify_export", lambda *a: (_ for _ in ()).throw(onnx_export.ExportMismatch("x")))
    with pytest.raises(onnx_export.ExportMismatch):
        training.train_and_store(well, store, "w", card_sets=sets, classifiers=("elm",))
    assert store.versions("w") == [] and store.active_version("w") is None


def test_training_run_stores_an_active_version(data, tmp_path):
    well, sets, *_ = data
    store = ModelStore(tmp_path)
    stages = []
    result = training.train_and_store(well, store, "w", card_sets=sets, classifiers=("elm", "svm"),
                                      feature_sets=("ifd", "icm"), progress=lambda s, f: stages.append(s),
                                      initialisations=1)
    assert store.active_version("w") == result["version"] == "v0001"
    meta = store.active("w").meta
    # four single classifiers and the ensemble of each feature set's two; the most accurate
    # ensemble is served, as one ONNX graph
    assert meta["feature_set"] in ("ifd", "icm") and len(meta["candidates"]) == 6
    ensembles = [c for c in meta["candidates"] if c["classifier"] == "ensemble"]
    assert len(ensembles) == 2 and all(c["members"] == [{"classifier": "elm", "training": "plain"},
                                                        {"classifier": "svm", "training": "plain"}] for c in ensembles)
    assert meta["classifier"] == "ensemble" and meta["members"] == ensembles[0]["members"]
    assert meta["validation"]["accuracy"] == max(c["validation_accuracy"] for c in ensembles)
    # calibrated on the validation cards, with a distance to the training cards for the service
    calibration, ood = meta["probability_calibration"], meta["ood"]
    assert calibration["method"] == "temperature" and calibration["temperature"] == result["temperature"] > 0
    assert calibration["cards"] == meta["validation_set"]["cards"]
    assert calibration["nll_after"] <= calibration["nll_before"] + 1e-9
    assert ood["threshold"] == result["ood_threshold"] > 0 and ood["feature_set"] == meta["feature_set"]
    assert np.array(ood["whitening"]).shape == (meta["n_features"],) * 2
    assert np.array(ood["centroids"]).shape == (16, meta["n_features"])
    assert ["features", "training", "exporting", "validating", "activating", "done"] == \
        [s for i, s in enumerate(stages) if s != "training" or stages[i - 1] != "training"][:6]


def test_the_served_ensemble_averages_several_random_starts(data, tmp_path):
    """Each plain member of the served ensemble is trained from INITIALISATIONS random starts, all
    of them members of the one exported (and verified) graph."""
    well, sets, *_ = data
    store = ModelStore(tmp_path)
    result = training.train_and_store(well, store, "w", card_sets=sets, classifiers=("elm", "svm"),
                                      feature_sets=("ifd",), initialisations=3)
    meta = store.active("w").meta
    # the ELM from three starts, each a third of its share; the SVM once (no random start)
    assert [m["classifier"] for m in meta["members"]] == ["elm", "svm", "elm", "elm"]
    assert [m["weight"] for m in meta["members"]] == pytest.approx([1 / 6, 1 / 2, 1 / 6, 1 / 6], abs=1e-6)
    assert meta["export_check"]["label_mismatches"] == 0 and meta["export_check"]["cards"] == len(sets[1].condition)
    assert result["validation_accuracy"] == meta["validation"]["accuracy"]
    assert training.INITIALISATIONS == 3  # the training job's default


def test_genetic_optimisation_is_compared_with_plain_training(data, tmp_path):
    well, sets, *_ = data
    store = ModelStore(tmp_path)
    result = training.train_and_store(well, store, "w", card_sets=sets, classifiers=("elm", "svm"),
                                      feature_sets=("ifd",), optimise=True)
    modes = {(c["classifier"], c["training"]) for c in result["candidates"] if c["classifier"] != "ensemble"}
    assert modes == {("elm", "plain"), ("elm", "genetic"), ("svm", "plain"), ("svm", "genetic")}
    # the ensemble takes the more accurate run of each classifier
    (ensemble,) = [c for c in result["candidates"] if c["classifier"] == "ensemble"]
    for member in ensemble["members"]:
        runs = {c["training"]: c["validation_accuracy"] for c in result["candidates"]
                if c["classifier"] == member["classifier"]}
        assert runs[member["training"]] == max(runs.values())
    for c in result["candidates"]:
        if c["training"] == "genetic" and c["classifier"] != "ensemble":
            history = c["ga_history"]
            assert history == sorted(history, reverse=True)  # the elite never gets worse


def test_the_fleet_model_of_described_cards_reads_each_against_its_own_wells_loads(tmp_path):
    """Without a well (the fleet), ``shape_loads`` reads each card against the loads its own
    well's rod string and pump give (the card set's), and the model says so: the service then
    takes them from each card, and the parted rod and the valve failures are told apart."""
    from rodpump.dataset import described_string, fleet_card_set
    from rodpump.features import DESCRIBED_STATIC_LOADS, card_features

    sets = fleet_card_set(3, 3, seed=4), fleet_card_set(2, 2, seed=5, spread=1.5)
    assert np.unique(sets[0].rod_weight).size == 3  # one per well
    store = ModelStore(tmp_path)
    training.train_and_store(None, store, "fleet-loads", feature_sets=("shape_loads",), classifiers=("svm",),
                             card_sets=sets)
    stored = store.active("fleet-loads")
    assert stored.meta["static_loads"] == DESCRIBED_STATIC_LOADS and stored.meta["feature_set"] == "shape_loads"
    # the exported graph answers the features of each card taken with its own well's loads
    session = onnx_export.onnx_session(store.read_onnx(stored))
    X = card_features("shape_loads", sets[1].position, sets[1].load, **sets[1].described_static_loads)
    assert session.run(["probabilities"], {"features": X.astype(np.float32)})[0].shape == (len(X), 16)
    # the loads a card set carries are its wells' described ones, at the default liquid density
    well = load_example("seed_well_01")
    one = simulated_card_set(well, 1, seed=0, conditions=("normal",))
    assert (one.rod_weight[0], one.pumped_off_fluid_load[0]) == described_string(well).static_loads
