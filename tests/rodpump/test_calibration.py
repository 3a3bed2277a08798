"""Per-well calibration on the well's own cards (rodpump.calibration), and the real well 6679658
as an example well (examples/wells/well_6679658.json) against its vendor's downhole card."""

import json
from pathlib import Path

import numpy as np
import pytest

from rodpump.analysis import downhole_card, pump_fillage
from rodpump.calibration import calibrate, prepared, registered
from rodpump.conditions import fault_parameters
from rodpump.solver import simulate
from rodpump.wells import INCH, WellError, well_from_dict, well_to_dict
from tests.conftest import load_example

FIELD = Path(__file__).resolve().parents[2] / "data" / "field" / "well_6679658.json"
LBF = 4.4482216152605  # [N]


def _measured_cards(well, count=4, noise=0.01, points=240, seed=1):
    """Normal cards of ``well`` as a controller would send them: noise (share of Fo), each
    starting elsewhere in the stroke, sample times, a minute apart."""
    sim = simulate(well, fault_parameters(["normal"] * count, np.zeros(count)), points=points, max_strokes=12)
    rng = np.random.default_rng(seed)
    cards = []
    for i in range(count):
        load = sim.load[i] + rng.normal(0.0, noise * well.fluid_load, points)
        shift = 37 * i
        cards.append({"position_m": np.roll(sim.position[i], shift).tolist(), "load_n": np.roll(load, shift).tolist(),
                      "time_s": (100.0 * i + sim.time[i]).tolist(), "measured_at_epoch": 1.7e9 + 60.0 * i})
    return cards


@pytest.mark.parametrize("name", ["rp11l_example", "seed_well_06"])
def test_recovers_damping_stroke_rate_noise_and_intake(name):
    registered_well = load_example(name)  # registered at nu 0.1
    true = registered_well.with_changes(damping=0.05, strokes_per_minute=registered_well.strokes_per_minute * 1.08)
    calibration = calibrate(registered_well, _measured_cards(true))
    values = calibration.values
    assert calibration.source == "cards"
    assert values["strokes_per_minute_source"] == "time_s"
    assert values["strokes_per_minute"] == pytest.approx(true.strokes_per_minute, rel=0.005)
    assert values["damping"] == pytest.approx(0.05, rel=0.2)
    assert values["load_noise_n"] == pytest.approx(0.01 * true.fluid_load, rel=0.25)
    assert calibration.well.fluid_load == pytest.approx(true.fluid_load, rel=0.03)
    assert calibration.well.stroke_length == pytest.approx(true.stroke_length, rel=0.01)
    assert calibration.well.unit.kind == "measured"
    assert calibration.well.damping == values["damping"]


def test_recovers_a_load_offset_and_the_training_cards_carry_it():
    """Cards read 3 kN high (a load cell's offset): the calibration finds it; without one it
    finds about none; the training set's measurement model is centred on it."""
    from rodpump.dataset import MEASUREMENT_ERROR, measurement_error_at

    true = load_example("seed_well_06").with_changes(damping=0.05)
    clean = calibrate(true, _measured_cards(true)).values
    cards = [c | {"load_n": (np.array(c["load_n"]) + 3000.0).tolist()} for c in _measured_cards(true)]
    offset = calibrate(true, cards).values
    assert abs(clean["load_offset_n"]) < 0.01 * true.fluid_load
    assert offset["load_offset_n"] == pytest.approx(3000.0, abs=0.01 * true.fluid_load)
    static_max = true.buoyant_rod_weight + true.fluid_load
    assert offset["load_offset_share_of_static_max"] == pytest.approx(offset["load_offset_n"] / static_max, rel=0.05)
    low, high = measurement_error_at(0.01, None, offset["load_offset_share_of_static_max"])["offset"]
    assert (low + high) / 2 == pytest.approx(offset["load_offset_share_of_static_max"])
    assert high - low == pytest.approx(MEASUREMENT_ERROR["offset"][1] - MEASUREMENT_ERROR["offset"][0])


def test_the_models_misfit_is_the_shape_the_simulator_does_not_give():
    """Cards of the registered well itself are fitted to about their noise in the first six
    harmonics; cards with a load the simulator has no term for (a smooth bump of 4 % of Fo in the
    2nd harmonic, as a missing friction or fluid inertia might make) show it as the misfit."""
    well = load_example("seed_well_06")
    cards = _measured_cards(well, noise=0.002)
    sound = calibrate(well, cards, fit_damping_too=False).values
    assert sound["model_misfit_share_of_fluid_load"] < 0.01
    added = []
    for c in cards:
        phase = 2 * np.pi * (np.array(c["time_s"]) - c["time_s"][0]) / well.period
        added.append(c | {"load_n": (np.array(c["load_n"]) + 0.04 * np.sqrt(2) * well.fluid_load
                                     * np.cos(2 * phase)).tolist()})
    bent = calibrate(well, added, fit_damping_too=False).values
    assert bent["model_misfit_share_of_fluid_load"] == pytest.approx(0.04, rel=0.15)


def test_pounding_cards_give_shares_of_the_calibrated_fluid_load():
    """Pounding cards (the calibration takes cards to be mostly normal): their pump card's
    load-line gap comes out below zero, yet the noise, ripple and misfit are shares of the
    calibrated well's fluid load, which the training cards are scaled by: finite, and the misfit
    large, as it is (the training carries at most rodpump.dataset.MAX_MODEL_MISFIT of it)."""
    from rodpump.solver import simulate_conditions

    well = load_example("seed_well_06")
    sim = simulate_conditions(well, ["insufficient_liquid"] * 3, np.full(3, 0.5), points=240)
    cards = [{"position_m": sim.position[i].tolist(), "load_n": sim.load[i].tolist(), "time_s": sim.time[i].tolist()}
             for i in range(3)]
    values = calibrate(well, cards).values
    fluid_load = values["fluid_load_n"]
    assert fluid_load > 0
    for name in ("load_noise", "load_ripple", "model_misfit"):
        assert values[f"{name}_share_of_fluid_load"] == pytest.approx(values[f"{name}_n"] / fluid_load)
    assert values["load_noise_share_of_fluid_load"] < 0.05
    assert values["model_misfit_share_of_fluid_load"] > 0.2


def test_reversed_cards_and_stamps():
    true = load_example("seed_well_06").with_changes(damping=0.05)
    cards = _measured_cards(true, count=3)
    forward = cards[0]
    x, f, backwards = prepared([{"position_m": forward["position_m"][::-1], "load_n": forward["load_n"][::-1]}])
    x0, f0, _ = prepared([{"position_m": forward["position_m"], "load_n": forward["load_n"]}])
    assert backwards == 1 and np.allclose(x, x0) and np.allclose(f, f0)
    # no sample times: the stroke rate from consecutive strokes' stamps
    stamped = [{k: v for k, v in c.items() if k != "time_s"} | {"measured_at_epoch": 1e9 + i * true.period * 1.05}
               for i, c in enumerate(cards)]
    calibration = calibrate(true, stamped, fit_damping_too=False)
    assert calibration.values["strokes_per_minute_source"] == "measured_at"
    assert calibration.values["strokes_per_minute"] == pytest.approx(true.strokes_per_minute / 1.05, rel=1e-6)


def test_one_timed_card_among_untimed_ones_does_not_set_the_stroke_rate():
    """A stream of untimed cards with one whose times are another rate's (a controller's clock
    wrong once): no stream of sample times, so the stroke rate comes from the stamps; nor does
    one card of half the stroke move the measured motion: it is the cards' median."""
    true = load_example("seed_well_06").with_changes(damping=0.05)
    cards = [{k: v for k, v in c.items() if k != "time_s"} | {"measured_at_epoch": 1e9 + i * true.period}
             for i, c in enumerate(_measured_cards(true, count=5))]
    cards[2] = cards[2] | {"time_s": np.linspace(0.0, 100.0, len(cards[2]["position_m"])).tolist(),
                           "position_m": (0.5 * np.asarray(cards[2]["position_m"])).tolist()}
    calibration = calibrate(true, cards, fit_damping_too=False)
    assert calibration.values["strokes_per_minute_source"] == "measured_at"
    assert calibration.values["strokes_per_minute"] == pytest.approx(true.strokes_per_minute, rel=1e-6)
    assert calibration.well.stroke_length == pytest.approx(true.stroke_length, rel=0.01)


def test_no_cards_means_registered():
    well = load_example("seed_well_06")
    for cards in (None, []):
        calibration = calibrate(well, cards)
        assert calibration.well is well
        assert calibration.as_meta() == {"calibration_source": "registered", "calibration": None}
    assert registered(well).source == "registered"


def test_measured_unit_round_trips_and_validates():
    well = load_example("well_6679658")
    assert well.unit.kind == "measured" and len(well.unit.trace) == 200
    assert well_from_dict(well_to_dict(well)) == well
    data = json.loads((Path(__file__).resolve().parents[2] / "examples/wells/well_6679658.json").read_text())
    data["pumping_unit"]["position_in"] = [1.0] * 20
    with pytest.raises(WellError) as err:
        well_from_dict(data)
    assert err.value.field == "pumping_unit.position_in"


def test_well_6679658_downhole_card_matches_the_vendors():
    """The example well's downhole card, computed at the vendor's zero damping from the measured
    card put in time order, is within 3 % (RMS, of the vendor's load range) of the vendor's; the
    fillage near the vendor's 97.9 %; the example's unit is the measured motion."""
    field = json.loads(FIELD.read_text())
    well = load_example("well_6679658")
    position = np.array(field["cardData"]["Position"])[::-1] * INCH  # stored in reverse time order
    load = np.array(field["cardData"]["Load"])[::-1] * LBF
    assert np.allclose(np.array(well.unit.trace) / INCH, np.round(position / INCH, 2))
    vendor = np.array(field["downholeCard"]["Load"]) * LBF  # the vendor's samples at the same times
    card = downhole_card(position - position.min(), load, well.with_changes(damping=0.0))
    share = np.sqrt(np.mean((card.load - vendor) ** 2)) / np.ptp(vendor)
    assert share < 0.03
    vendor_position = np.array(field["downholeCard"]["Position"]) * INCH
    assert np.sqrt(np.mean((card.position - (vendor_position - vendor_position.min())) ** 2)) < 0.01 * np.ptp(vendor_position)
    assert pump_fillage(card.position, card.load) == pytest.approx(0.9792, abs=0.03)
