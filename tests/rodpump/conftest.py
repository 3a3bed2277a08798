"""Shared fixtures of the core's tests: a small simulated training and validation set."""

import numpy as np
import pytest

from rodpump.conditions import CONDITION_IDS
from rodpump.dataset import simulated_card_set
from rodpump.features import card_features
from tests.conftest import load_example


@pytest.fixture(scope="module")
def classifier_data():
    """A seed well's cards (12 per condition, 6 for validation at 1.5 x spread) and their ifd features."""
    well = load_example("seed_well_01")
    # a light, fixed measurement error: these tests are about the classifiers, not the field's noise
    error = {"noise": 0.005, "offset": (-0.02, 0.02), "gain": (-0.02, 0.02), "points_min": 100, "points_max": 400}
    train = simulated_card_set(well, 12, seed=2, error=error)
    valid = simulated_card_set(well, 6, seed=9, spread=1.5, error=error)
    index = {c: i for i, c in enumerate(CONDITION_IDS)}
    X = card_features("ifd", train.position, train.load, well.buoyant_rod_weight, well.fluid_load)
    Xv = card_features("ifd", valid.position, valid.load, well.buoyant_rod_weight, well.fluid_load)
    return well, (train, valid), X, np.array([index[c] for c in train.condition]), Xv, \
        np.array([index[c] for c in valid.condition])
