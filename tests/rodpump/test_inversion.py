"""The inversion recovers known fault parameters from noisy synthetic cards."""

import numpy as np
import pytest

from rodpump.dataset import measure
from rodpump.inversion import FEASIBLE, invert
from rodpump.solver import simulate_conditions
from tests.conftest import load_example

ERROR = {"noise": 0.005, "points_min": 150, "points_max": 300}  # white noise only


# Severity of the synthetic truth: mid-range, but for the valve leaks a leak of 0.64 of the plunger's
# displacement (severity 0.15 of 0.5 -> 1.45): near 1 the rate falls steeply to nothing with the
# leak, where 3 % of the rate asks more of a card fit than the card holds.
SEVERITY = {"standing_valve_leak": 0.15, "traveling_valve_leak": 0.15}


@pytest.mark.parametrize("cid", list(FEASIBLE))
def test_recovers_parameters_and_rate(cid):
    well = load_example("seed_well_01")
    rng = np.random.default_rng(4)
    severity = SEVERITY.get(cid, 0.55)
    truth = simulate_conditions(well, [cid], severity, points=400)
    P, L = measure(truth.position, truth.load, well.fluid_load, 7e4, rng, ERROR)
    result = invert(well, P[0], L[0], cid)
    assert result.liquid_rate == pytest.approx(truth.liquid_rate[0], rel=0.03)
    assert result.value_range[0] <= result.value <= result.value_range[1] or cid == "normal"
    if cid != "normal":
        parameter, low, high = FEASIBLE[cid]
        from rodpump.conditions import fault_parameters

        true_value = getattr(fault_parameters([cid], severity), parameter)[0]
        assert result.value == pytest.approx(true_value, abs=0.05 * (high - low))
    assert result.fit_error < 0.02 and result.simulations < 80


@pytest.mark.parametrize("cid", ["gas_lock", "standing_valve_failure", "traveling_valve_failure", "pump_sticking",
                                 "rod_parting", "tubing_leak"])
def test_no_production_conditions_give_zero_without_search(cid, well_1):
    r = simulate_conditions(well_1, [cid], 0.5)
    result = invert(well_1, r.position[0], r.load[0], cid)
    assert result.liquid_rate == 0.0 and result.simulations == 0 and result.reason


def test_conditions_without_an_inversion_are_refused(well_1):
    r = simulate_conditions(well_1, ["sand_production"], 0.5)
    with pytest.raises(ValueError, match="no production inversion"):
        invert(well_1, r.position[0], r.load[0], "sand_production")
