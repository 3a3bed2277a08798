"""Classification of a batch whose cards have different models: real ONNX sessions."""

from pathlib import Path

import numpy as np

from rodpump.solver import simulate_conditions
from service.diagnosis import classify
from service.errors import ApiError
from service.registry import LoadedModel, ModelRegistry
from tests.conftest import load_example

FLEET_DIR = Path(__file__).resolve().parents[2] / "models"


class _Cards:  # what classify reads of CheckedCards
    def __init__(self, position, load):
        self.position, self.load = position, load

    def __len__(self):
        return len(self.position)


def test_models_of_one_feature_set_with_and_without_static_loads(tmp_path):
    """A well model trained on the fleet's shape set carries static loads, the fleet model none:
    in one batch, in either order, each card gets its own model's answer."""
    fleet = ModelRegistry(tmp_path, FLEET_DIR).fleet()
    well = LoadedModel("w1", "v0001", {**fleet.meta, "static_loads": {"static_load_min": 2e4, "fluid_load": 4e4}},
                       fleet.session)
    r = simulate_conditions(load_example("seed_well_01"), ["normal", "rod_parting", "gas_lock"], 0.6, points=200)
    cards = _Cards(r.position, r.load)
    alone = [classify([fleet], _Cards(r.position[k:k + 1], r.load[k:k + 1]))[0] for k in range(3)]
    for models in ([well, fleet, well], [fleet, well, fleet]):
        assert classify(models, cards) == alone


def test_an_unservable_model_answers_its_own_cards_only(tmp_path):
    fleet = ModelRegistry(tmp_path, FLEET_DIR).fleet()
    refused = ApiError(503, "model_outdated", "old features")
    r = simulate_conditions(load_example("seed_well_01"), ["normal", "rod_parting"], 0.6, points=200)
    out = classify([refused, fleet], _Cards(r.position, r.load))
    assert out[0] is refused and out[1][0] in fleet.meta["classes"]
    assert np.isclose(sum(out[1][1].values()), 1.0, atol=1e-3)
