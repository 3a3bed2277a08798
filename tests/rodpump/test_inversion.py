"""The inversion recovers known fault parameters from noisy synthetic cards."""

from dataclasses import replace

import numpy as np
import pytest

from rodpump.conditions import severity_for
from rodpump.dataset import measure
from rodpump.inversion import FEASIBLE, FITTED_AS, invert, load_calibration, pumping_hours_from_stamps
from rodpump.solver import Perturbation, simulate_conditions
from tests.conftest import load_example

ERROR = {"noise": 0.005, "points_min": 150, "points_max": 300}  # white noise only


# Severity of the synthetic truth: mid-range, but for the valve leaks a leak of 0.64 of the plunger's
# displacement: near 1 the rate falls steeply to nothing with the leak, where 3 % of the rate asks
# more of a card fit than the card holds.
LEAK = 0.64
# Sand is fitted as a sound pump's card (FITTED_AS): a mild sand card here, a severe one below.
SEVERITY = {cid: severity_for(cid, LEAK) for cid in ("standing_valve_leak", "traveling_valve_leak")} | {
    "sand_production": 0.1}


@pytest.mark.parametrize("cid", list(FEASIBLE))
def test_recovers_parameters_and_rate(cid):
    well = load_example("seed_well_01")
    rng = np.random.default_rng(4)
    severity = SEVERITY.get(cid, 0.55)
    truth = simulate_conditions(well, [cid], severity, points=400)
    P, L = measure(truth.position, truth.load, well.fluid_load, 7e4, rng, ERROR)
    result = invert(well, P[0], L[0], cid)
    assert result.liquid_rate == pytest.approx(truth.liquid_rate[0], rel=0.03)
    parameter, low, high = FEASIBLE[cid]
    assert result.value_range[0] <= result.value <= result.value_range[1] or parameter == "damping"
    if parameter != "damping":
        from rodpump.conditions import fault_parameters

        true_value = getattr(fault_parameters([cid], severity), parameter)[0]
        assert result.value == pytest.approx(true_value, abs=0.05 * (high - low))
    # a card fitted as another's keeps what the fit cannot follow (sand's impulses) in its misfit
    assert result.fit_error < (0.03 if cid in FITTED_AS else 0.02) and result.simulations < 80
    assert (result.reason is not None) == (cid in FITTED_AS)


def test_a_sand_card_is_rated_at_the_plunger_stroke_it_gives():
    """Severe sand on a stretchy string (well 31's carbon-fibre rods) rings the string: the plunger
    travels further than a sound pump's at the same operating point, and so does the rate, which
    a sound pump's fit alone would miss; the rate at the plunger stroke the card itself gives
    (its downhole card against the fit's) does not."""
    well = load_example("seed_well_31")
    rng = np.random.default_rng(4)
    truth = simulate_conditions(well, ["sand_production", "normal"], [0.7, 0.0], seed=4, points=400)
    sand_rate, sound_rate = truth.liquid_rate
    assert sand_rate > 1.05 * sound_rate and truth.plunger_stroke[0] > 1.05 * truth.plunger_stroke[1]
    P, L = measure(truth.position[:1], truth.load[:1], well.fluid_load, 7e4, rng, ERROR)
    result = invert(well, P[0], L[0], "sand_production")
    assert result.liquid_rate == pytest.approx(sand_rate, rel=0.03)
    assert result.liquid_rate_range[0] <= result.liquid_rate <= result.liquid_rate_range[1]
    assert "plunger stroke" in result.reason


@pytest.mark.parametrize("cid", ["gas_lock", "standing_valve_failure", "traveling_valve_failure", "pump_sticking",
                                 "rod_parting", "tubing_leak"])
def test_no_production_conditions_give_zero_without_search(cid, well_1):
    r = simulate_conditions(well_1, [cid], 0.5)
    result = invert(well_1, r.position[0], r.load[0], cid)
    assert result.liquid_rate == 0.0 and result.simulations == 0 and result.reason


def test_conditions_without_an_inversion_are_refused(well_1):
    r = simulate_conditions(well_1, ["heavy_oil"], 0.5)
    with pytest.raises(ValueError, match="no production inversion"):
        invert(well_1, r.position[0], r.load[0], "heavy_oil")


def test_load_calibration_is_the_weighted_least_squares_line():
    """Loads read through a gain and an offset give that gain and offset back exactly; a gain
    beyond the limits is held at the limit, with the best offset at that gain."""
    phase = np.arange(200) / 200
    position = 1.5 * (1 - np.cos(2 * np.pi * phase))
    simulated = np.vstack([4e4 + 2e4 * np.sin(2 * np.pi * phase + 0.3) + 3e3 * np.cos(6 * np.pi * phase)] * 2)
    gain, offset = load_calibration(position, 1.04 * simulated[0] - 900.0, simulated)
    assert gain == pytest.approx([1.04, 1.04], rel=1e-12) and offset == pytest.approx([-900.0] * 2, rel=1e-9)
    gain, offset = load_calibration(position, 1.3 * simulated[0], simulated[:1], gain_limits=(0.9, 1.1))
    w = np.abs(np.diff(np.append(position, position[0])))
    assert gain[0] == 1.1
    assert offset[0] == pytest.approx(np.sum(w * 0.2 * simulated[0]) / w.sum(), rel=1e-9)


# A load cell off by a gain and an offset within the measurement model's (+-3 %, +-2 % of
# F_smax), on a well pumping 8 % faster than registered (the card's sample times say so) at a
# damping 6 % off the search grid; white noise of 0.5 % of Fo.
GAIN_CASES = [("normal", 0.5, 1.03, 0.015), ("insufficient_liquid", 0.55, 0.975, -0.02)]


@pytest.mark.parametrize("cid, severity, gain, offset_share", GAIN_CASES)
def test_recovers_load_gain_and_offset_and_the_rate(cid, severity, gain, offset_share, well_1):
    """Tolerances: the gain within 0.01, the offset within 0.5 % of F_smax, the rate within 3 %
    (test_recovers_parameters_and_rate's), the stroke period the card's to 1e-9."""
    speed = 1.08
    static_max = well_1.buoyant_rod_weight + well_1.fluid_load
    truth = simulate_conditions(well_1, [cid], severity, points=400, perturbation=replace(
        Perturbation.none(1), speed=np.array([speed]), damping=np.array([1.06])))
    P, L = measure(truth.position, truth.load, well_1.fluid_load, static_max, np.random.default_rng(9), ERROR)
    measured = gain * L[0] + offset_share * static_max
    time_s = np.arange(P[0].size) * well_1.period / speed / P[0].size
    result = invert(well_1, P[0], measured, cid, time_s)
    assert result.stroke_period == pytest.approx(well_1.period / speed, rel=1e-9)
    assert result.stroke_period_source == "time_s"
    assert result.load_gain == pytest.approx(gain, abs=0.01)
    assert result.load_offset == pytest.approx(offset_share * static_max, abs=0.005 * static_max)
    assert result.liquid_rate == pytest.approx(truth.liquid_rate[0], rel=0.03)
    answer = result.as_dict()
    assert answer["load_gain"] == result.load_gain and answer["load_offset_n"] == result.load_offset
    # the best fit says whether it reached periodic steady state: at this damping it did
    assert answer["converged"] is True


def test_a_best_fit_short_of_steady_state_says_so(well_1):
    """At almost no damping (well 6679658 as registered: its vendor used none) a pound's
    simulation stops before its card settles: the answer says so rather than rate a card still
    changing from stroke to stroke as if it had settled."""
    undamped = load_example("well_6679658")
    truth = simulate_conditions(undamped, ["insufficient_liquid"], 0.2, points=300)
    answer = invert(undamped, truth.position[0], truth.load[0], "insufficient_liquid").as_dict()
    assert answer["converged"] is False
    assert invert(well_1, truth.position[0], truth.load[0], "rod_parting").as_dict()["converged"] is None


def test_the_daily_rate_counts_the_wells_pumping_hours(well_1):
    """The rate at 24 h of pumping (Eq. 29), and the daily rate at the well's 18 h: 18/24 of it;
    a well that gives no hours is reported at 24 h and says so. No sample times: the registered
    stroke rate, and the answer says that too."""
    truth = simulate_conditions(well_1, ["normal"], 0.5, points=300)
    on_clock = invert(well_1.with_changes(pumping_hours_per_day=18.0), truth.position[0], truth.load[0], "normal")
    assert on_clock.stroke_period == pytest.approx(well_1.period) and on_clock.stroke_period_source == "registered"
    answer = on_clock.as_dict()
    assert answer["pumping_hours_per_day"] == 18.0 and answer["pumping_hours_source"] == "well"
    assert answer["liquid_rate_24h_m3_per_day"] == answer["liquid_rate_m3_per_day"] == on_clock.liquid_rate
    assert answer["daily_liquid_rate_m3_per_day"] == pytest.approx(on_clock.liquid_rate * 18 / 24, rel=1e-12)
    assert answer["daily_liquid_rate_bbl_per_day"] == pytest.approx(answer["daily_liquid_rate_m3_per_day"] / 0.158987,
                                                                    rel=1e-5)
    assert answer["daily_oil_rate_m3_per_day"] + answer["daily_water_rate_m3_per_day"] == pytest.approx(
        answer["daily_liquid_rate_m3_per_day"])
    assert answer["daily_water_rate_m3_per_day"] == pytest.approx(answer["water_cut"] * answer["daily_liquid_rate_m3_per_day"])
    assert answer["liquid_rate_24h_bbl_per_day"] == answer["liquid_rate_bbl_per_day"]
    parted = invert(well_1, truth.position[0], truth.load[0], "rod_parting").as_dict()
    assert parted["pumping_hours_per_day"] == 24.0 and parted["pumping_hours_source"] == "default"
    assert parted["daily_liquid_rate_m3_per_day"] == 0.0


def test_the_card_streams_stamps_say_how_long_a_well_pumps():
    """A card every 10 min while the well runs, none while it stands: a well that stood 4 h of the
    day pumped 20; a steady stream is 24 h; a stream too short to tell says nothing."""
    day = 86400.0
    steady = np.arange(0.0, day, 600.0)
    assert pumping_hours_from_stamps(steady, until=steady[-1]) == pytest.approx(24.0)
    stopped = steady[(steady < 6 * 3600) | (steady >= 10 * 3600)]  # stood from 06:00 to 10:00
    assert pumping_hours_from_stamps(stopped, until=stopped[-1]) == pytest.approx(20.0, abs=0.01)
    jittered = stopped + np.random.default_rng(0).uniform(-30, 30, stopped.size)  # posting jitter is no stop
    assert pumping_hours_from_stamps(jittered, until=jittered.max()) == pytest.approx(20.0, abs=0.1)
    assert pumping_hours_from_stamps(steady[:11], until=steady[10]) is None  # too few cards
    assert pumping_hours_from_stamps(steady[:60], until=steady[59]) is None  # 10 h of a day: too little
    # only the day before `until` counts: yesterday's stop is not today's
    two_days = np.concatenate([stopped - day, steady])
    assert pumping_hours_from_stamps(two_days, until=steady[-1]) == pytest.approx(24.0)


def test_the_daily_rate_takes_the_card_streams_hours_where_the_well_gives_none(well_1):
    truth = simulate_conditions(well_1, ["normal"], 0.5, points=300)
    streamed = invert(well_1, truth.position[0], truth.load[0], "normal", stream_pumping_hours=20.0)
    assert streamed.pumping_hours_source == "cards" and streamed.pumping_hours_per_day == 20.0
    assert streamed.daily_liquid_rate == pytest.approx(streamed.liquid_rate * 20 / 24)
    registered = invert(well_1.with_changes(pumping_hours_per_day=18.0), truth.position[0], truth.load[0],
                        "rod_parting", stream_pumping_hours=20.0)
    assert registered.pumping_hours_source == "well" and registered.pumping_hours_per_day == 18.0
