"""The training job calibrates the well on its cards before simulating (worker.jobs.train_model):
with no cards it trains at the registered parameters and the meta says so."""

import numpy as np

import worker.training
from modelstore import well_digest
from rodpump.conditions import fault_parameters
from rodpump.solver import simulate
from rodpump.wells import well_to_dict
from tests.conftest import load_example
from worker.jobs import train_model


def _captured(monkeypatch, tmp_path):
    seen = {}

    def fake_train_and_store(well, store, model_name, **kwargs):
        seen.update(well=well, **kwargs)
        return {"version": "v1"}

    monkeypatch.setenv("MODEL_DIR", str(tmp_path))
    monkeypatch.setattr(worker.training, "train_and_store", fake_train_and_store)
    return seen


def test_no_cards_trains_at_the_registered_parameters(monkeypatch, tmp_path):
    seen = _captured(monkeypatch, tmp_path)
    well = load_example("seed_well_06")
    result = train_model(well_to_dict(well), "w1", {"per_condition": 8})
    assert result["calibration_source"] == "registered"
    assert seen["well"] == well
    assert seen["extra_meta"] == {"calibration_source": "registered", "calibration": None,
                                  "well_digest": well_digest(well_to_dict(well)), "job_id": None}


def test_cards_calibrate_the_training_well(monkeypatch, tmp_path):
    seen = _captured(monkeypatch, tmp_path)
    well = load_example("seed_well_06")
    true = well.with_changes(damping=0.05, strokes_per_minute=well.strokes_per_minute * 1.05)
    sim = simulate(true, fault_parameters(["normal"] * 2, np.zeros(2)), points=200, max_strokes=12)
    cards = [{"position_m": sim.position[i].tolist(), "load_n": sim.load[i].tolist(), "time_s": sim.time[i].tolist(),
              "measured_at_epoch": 1.7e9 + 60 * i} for i in range(2)]
    result = train_model(well_to_dict(well), "w1", {"per_condition": 8}, cards)
    assert result["calibration_source"] == "cards"
    meta = seen["extra_meta"]
    assert meta["calibration_source"] == "cards"
    assert abs(meta["calibration"]["strokes_per_minute"] / true.strokes_per_minute - 1) < 0.005
    assert seen["well"].unit.kind == "measured"
    assert seen["well"].damping == meta["calibration"]["damping"]
    # the training cards carry up to the misfit the cards show against the calibrated normal card
    misfit = meta["calibration"]["model_misfit_share_of_fluid_load"]
    assert 0 < misfit < 0.01  # cards the simulator made itself
    assert seen["measurement_error"]["model_misfit"] == ("log", misfit / 2, misfit)


def test_unusable_cards_fall_back_to_registered(monkeypatch, tmp_path):
    seen = _captured(monkeypatch, tmp_path)
    well = load_example("seed_well_06")
    flat = {"position_m": [0.0] * 50, "load_n": [1.0] * 50, "time_s": None}
    result = train_model(well_to_dict(well), "w1", {}, [flat])
    assert result["calibration_source"] == "registered"
    assert seen["well"] == well
    assert seen["extra_meta"]["calibration"] == {"unusable_cards": 1}
