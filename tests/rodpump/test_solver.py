"""Physics checks of the finite-difference rod-string and pump model (physics.md section 4)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from rodpump.cards import card_area
from rodpump.conditions import FaultParameters, fault_parameters
from rodpump.solver import Perturbation, plunger_slippage_coefficient, simulate, valve_pressure_drop
from rodpump.wells import PumpingUnit
from tests.conftest import load_example

LB = 4.4482216152605
INCH = 0.0254


def normal(well, **options):
    return simulate(well, FaultParameters.none(1), **options)


def tight(well):
    """The well with a plunger that does not slip (zero clearance): the ideal pump that RP 11L's
    displacement, the quasi-static limit and the volume checks assume."""
    return well.with_changes(pump=replace(well.pump, clearance=0.0))


def test_quasi_static_limit(rp11l_well):
    """N -> 0, full pump: PPRL -> Wrf + Fo, MPRL -> Wrf (within 1 %: at 0.25 spm the rods' inertia
    still moves them by half that), and the stroke lost to the rods' stretch S - Sp -> Fo sum(L /
    EA) within 1 % of that stretch."""
    well = tight(rp11l_well).with_changes(unit=PumpingUnit("harmonic"), strokes_per_minute=0.25)
    r = normal(well)
    wrf, fo = well.buoyant_rod_weight, well.fluid_load
    assert r.polished_rod_load_max[0] == pytest.approx(wrf + fo, rel=0.01)
    assert r.polished_rod_load_min[0] == pytest.approx(wrf, rel=0.01)
    assert well.stroke_length - r.plunger_stroke[0] == pytest.approx(fo * well.rod_compliance, rel=0.01)
    # and the pump card's load lines sit at Fo (upstroke) and 0 (downstroke)
    assert np.percentile(r.pump_load[0], 90) == pytest.approx(fo, rel=0.01)
    assert abs(np.percentile(r.pump_load[0], 10)) < 0.01 * fo


def test_unanchored_tubing_costs_its_stretch(rp11l_well):
    slow = tight(rp11l_well).with_changes(unit=PumpingUnit("harmonic"), strokes_per_minute=0.25)
    anchored = normal(slow)
    loose = normal(slow.with_changes(tubing=slow.tubing.__class__(slow.tubing.inner_diameter, slow.tubing.outer_diameter, anchored=False)))
    tubing_stretch = slow.fluid_load * slow.pump.depth / (slow.tubing.youngs_modulus * slow.tubing.metal_area)
    loss = anchored.plunger_stroke[0] - loose.plunger_stroke[0]
    assert loss == pytest.approx(tubing_stretch, rel=0.1)


@pytest.mark.parametrize("name", ["well_1", "rp11l_well"])
def test_full_pump_volume_is_plunger_displacement(name, request):
    """Full, tight pump: volume per stroke = A_p S_p. With a (nearly) rigid liquid within 1 %;
    with the real bulk modulus K the liquid's compression costs (V_clearance + A_p S_p) dp / K,
    and the model matches that to 0.3 %."""
    well = tight(request.getfixturevalue(name))
    rigid = normal(well.with_changes(fluid=replace(well.fluid, bulk_modulus=1e13)))
    assert rigid.volume_per_stroke[0] == pytest.approx(well.pump.plunger_area * rigid.plunger_stroke[0], rel=0.01)
    r = normal(well)
    swept = well.pump.plunger_area * r.plunger_stroke[0]
    lift = well.discharge_pressure - well.pump_intake_pressure
    clearance = well.pump.plunger_area * well.pump.spacing
    expected = swept - (clearance + swept) * lift / well.fluid.bulk_modulus
    assert r.volume_per_stroke[0] == pytest.approx(expected, rel=0.003)
    assert r.liquid_rate[0] == pytest.approx(1440 * well.strokes_per_minute * r.volume_per_stroke[0])
    assert r.fillage[0] == pytest.approx(1.0, abs=0.015)


@pytest.mark.parametrize("name", ["well_1", "rp11l_well"])
def test_energy_balance(name, request):
    """Card area = pump work + damping loss, the balance closed within 2 % of the damping loss
    (on seed well 1 that loss is 4 % of the card's work: a looser test would let a damping term
    wrong by half pass); pump work = (p_d - p_s) V_out within 1.5 % (a tight pump: every litre the
    plunger lifts reaches the surface, less what the liquid's compression costs)."""
    well = tight(request.getfixturevalue(name))
    r = normal(well, track_energy=True, points=2000)
    e = {k: v[0] for k, v in r.energy.items()}
    assert abs(e["polished_rod"] - e["pump"] - e["damping"]) < 0.02 * e["damping"]
    assert card_area(r.position[0], r.load[0]) == pytest.approx(e["polished_rod"], rel=0.005)
    lift = well.discharge_pressure - well.pump_intake_pressure
    assert e["pump"] == pytest.approx(lift * r.volume_per_stroke[0], rel=0.015)


@pytest.mark.parametrize("name", ["seed_well_01", "rp11l_example", "fibreglass_steel"])
def test_grid_independence_of_peak_loads(name):
    """Peak loads change by < 0.5 % between M and 2M segments (steel, carbon fibre, fibreglass):
    the rod string's discretisation, on a tight pump (the slippage's own convergence in time is
    test_slippage_converges_with_the_time_step)."""
    well = tight(load_example(name))
    coarse = normal(well, nodes=16)
    fine = normal(well, nodes=32)
    assert fine.nodes >= 2 * coarse.nodes - 2
    for peak in ("polished_rod_load_max", "polished_rod_load_min"):
        a, b = getattr(coarse, peak)[0], getattr(fine, peak)[0]
        assert abs(a - b) / b < 0.005, peak


def test_periodic_steady_state_is_measured(well_1):
    r = normal(well_1)
    assert r.converged[0] and r.stroke_change[0] < 0.005
    longer = normal(well_1, min_strokes=6, max_strokes=6)
    assert longer.strokes[0] == 6
    drift = np.max(np.abs(longer.load[0] - r.load[0])) / well_1.buoyant_rod_weight
    assert drift < 0.005


def test_rp11l_worked_example(rp11l_well):
    """Guo et al. RP 11L sheet: PPRL 17,558 lb (+/-8 %), MPRL 8,460 lb (+/-15 %), Sp 74.64 in
    (+/-10 %); RP 11L's displacement assumes a tight pump."""
    r = normal(tight(rp11l_well))
    assert r.polished_rod_load_max[0] / LB == pytest.approx(17558, rel=0.08)
    assert r.polished_rod_load_min[0] / LB == pytest.approx(8460, rel=0.15)
    assert r.plunger_stroke[0] / INCH == pytest.approx(74.64, rel=0.10)
    # PD = 0.1166 Sp N D^2 [bbl/d] at 100 % volumetric efficiency
    pd = 0.1166 * (r.plunger_stroke[0] / INCH) * rp11l_well.strokes_per_minute * 1.25**2
    assert r.liquid_rate[0] / 0.158987 == pytest.approx(pd, rel=0.02)


def test_plunger_slippage_is_eq16(rp11l_well):
    """Seed Eq. 16 by hand for the RP 11L well's pump (1.25 in plunger, 1.2 m long, 0.1 mm
    diametral clearance, water at 1 mPa s): xi_p = pi D (c/2)^3 / (12 mu l)."""
    pump = rp11l_well.pump
    by_hand = math.pi * 0.03175 * (0.05e-3) ** 3 / (12 * 1e-3 * 1.2)
    assert by_hand == pytest.approx(8.66e-13, rel=0.01)
    assert plunger_slippage_coefficient(pump.plunger_diameter, pump.clearance, pump.plunger_length,
                                        rp11l_well.fluid.viscosity) == pytest.approx(by_hand, rel=1e-9)


def test_a_sound_pump_slips_what_eq16_says(rp11l_well):
    """The volume a sound pump loses per stroke is xi_p times the pressure difference across the
    plunger integrated over the stroke, xi_p / A_p * integral of the pump load dt (within 2 %), and
    the card's fillage still reads full. A (nearly) rigid liquid keeps the comparison exact: with
    a compressible one, what slips in while the chamber is compressed opens the TV earlier and
    wins part of it back."""
    well = rp11l_well.with_changes(fluid=replace(rp11l_well.fluid, bulk_modulus=1e13))
    leaky, ideal = normal(well, points=2000), normal(tight(well), points=2000)
    pump = well.pump
    xi = plunger_slippage_coefficient(pump.plunger_diameter, pump.clearance, pump.plunger_length,
                                      well.fluid.viscosity)
    dt = leaky.time[0, 1] - leaky.time[0, 0]
    slipped = xi / pump.plunger_area * np.sum(leaky.pump_load[0]) * dt
    lost = ideal.volume_per_stroke[0] * leaky.plunger_stroke[0] / ideal.plunger_stroke[0] - leaky.volume_per_stroke[0]
    assert lost == pytest.approx(slipped, rel=0.02)
    assert 0.02 < lost / ideal.volume_per_stroke[0] < 0.10  # a few per cent, as field pumps slip
    assert leaky.fillage[0] == pytest.approx(1.0, abs=0.015)


def test_slippage_converges_with_the_time_step(rp11l_well):
    """The slippage is integrated with the step: the rate changes < 0.2 % from M to 2M segments."""
    coarse, fine = normal(rp11l_well, nodes=16), normal(rp11l_well, nodes=32)
    assert abs(coarse.liquid_rate[0] - fine.liquid_rate[0]) / fine.liquid_rate[0] < 0.002


def test_faster_pumping_widens_the_card(rp11l_well):
    slow, fast = (normal(rp11l_well.with_changes(strokes_per_minute=n)) for n in (5.0, 11.0))
    assert fast.polished_rod_load_max[0] > slow.polished_rod_load_max[0]
    assert fast.polished_rod_load_min[0] < slow.polished_rod_load_min[0]


def test_batch_matches_single_cards(well_1):
    """Vectorising over cards changes nothing: a card in a mixed batch equals the card alone."""
    ids = ["normal", "gas_influence", "standing_valve_leak", "rod_parting", "top_pump_bump", "sand_production"]
    faults = fault_parameters(ids, 0.6, np.random.default_rng(3))
    pert = Perturbation.none(len(ids))
    batch = simulate(well_1, faults, pert, min_strokes=4, max_strokes=4)
    for i in (0, 1, 4, 5):
        alone = simulate(well_1, faults.subset([i]), min_strokes=4, max_strokes=4)
        assert np.allclose(alone.load[0], batch.load[i], rtol=0, atol=1e-6 * well_1.buoyant_rod_weight)


def test_perturbation_moves_the_operating_point(well_1):
    pert = Perturbation(
        speed=np.array([1.0, 1.2]), stroke=np.array([1.0, 0.9]), submergence=np.ones(2),
        fluid_density=np.ones(2), damping=np.ones(2), pump_depth=np.array([1.0, 1.1]),
    )
    r = simulate(well_1, FaultParameters.none(2), pert)
    assert np.ptp(r.position[1]) == pytest.approx(0.9 * well_1.stroke_length, rel=1e-3)
    assert r.time[1, -1] < r.time[0, -1]
    assert r.static_load_min[1] == pytest.approx(1.1 * r.static_load_min[0], rel=1e-6)
    assert r.fluid_load[1] > r.fluid_load[0]


def test_measured_surface_trace_drives_the_model(rp11l_well):
    tau = np.arange(300) / 300
    trace = rp11l_well.stroke_length * 0.5 * (1 - np.cos(2 * np.pi * tau))
    by_trace = simulate(rp11l_well, FaultParameters.none(1), surface_trace=trace)
    by_unit = normal(rp11l_well.with_changes(unit=PumpingUnit("harmonic")))
    assert by_trace.polished_rod_load_max[0] == pytest.approx(by_unit.polished_rod_load_max[0], rel=0.01)


def _with_survey(well, depths, inclinations_deg, azimuth_deg=45.0, friction=0.2):
    from rodpump.survey import Survey

    rad = np.pi / 180
    return well.with_changes(survey=Survey(tuple(depths), tuple(a * rad for a in inclinations_deg),
                                           tuple(azimuth_deg * rad for _ in depths), friction))


def test_vertical_survey_gives_todays_cards_exactly(rp11l_well):
    """A survey that never leaves the vertical changes nothing, bit for bit, faults included."""
    vertical = _with_survey(rp11l_well, [0.0, 1000.0, rp11l_well.rod_length + 5], [0.0, 0.0, 0.0])
    faults = fault_parameters(["normal", "gas_influence", "rod_parting", "tubing_leak"], 0.5, np.random.default_rng(1))
    today, surveyed = (simulate(w, faults, track_energy=True) for w in (rp11l_well, vertical))
    for name in ("load", "pump_load", "position", "pump_position", "static_load_max", "static_load_min", "liquid_rate"):
        assert np.array_equal(getattr(today, name), getattr(surveyed, name)), name
    assert np.array_equal(surveyed.energy["friction"], np.zeros(4))


def test_friction_work_in_a_slant_well(rp11l_well):
    """Straight hole at 20 deg, slow stroke: every element presses mu w sin(alpha) per metre
    whatever its tension, so the friction's work is 2 mu sin(alpha) integral of w(s) x the
    travel of the rod at s (the stroke less the stretch change Fo + twice the drag below s
    makes between the up- and downstroke), within 2 %; the loads are seed Eq. 33's static lines
    with F_rt = mu sin(alpha) sum w L, and the energy balance closes with the friction term."""
    alpha, mu = np.radians(20.0), 0.2
    well = _with_survey(tight(rp11l_well), [0.0, rp11l_well.rod_length + 5], [20.0, 20.0], friction=mu).with_changes(
        unit=PumpingUnit("harmonic"), strokes_per_minute=0.25)
    r = normal(well, track_energy=True, points=2000)
    e = {k: v[0] for k, v in r.energy.items()}
    s = np.linspace(0.0, well.rod_length, 20001)
    bottoms = np.cumsum([t.length for t in well.rods])
    taper = np.minimum(np.searchsorted(bottoms, s, side="left"), len(well.rods) - 1)
    # each taper's weight in the liquid: in air, less the liquid its steel displaces (Archimedes)
    w = np.array([t.density * t.area * 9.80665 * (1 - well.fluid.density / (t.solid_density or t.density))
                  for t in well.rods])[taper]
    EA = np.array([t.youngs_modulus * t.area for t in well.rods])[taper]
    drag = mu * np.sin(alpha) * w  # [N/m]
    drag_below = np.trapezoid(drag, s) - np.concatenate([[0.0], np.cumsum(0.5 * (drag[1:] + drag[:-1]) * np.diff(s))])
    strain = (well.fluid_load + 2 * drag_below) / EA
    travel = well.stroke_length - np.concatenate([[0.0], np.cumsum(0.5 * (strain[1:] + strain[:-1]) * np.diff(s))])
    assert e["friction"] == pytest.approx(2 * np.trapezoid(drag * travel, s), rel=0.02)
    assert r.plunger_stroke[0] == pytest.approx(travel[-1], rel=0.02)
    f_r, f_rt = np.trapezoid(w, s) * np.cos(alpha), np.trapezoid(drag, s)
    assert r.polished_rod_load_max[0] == pytest.approx(f_r + well.fluid_load + f_rt, rel=0.02)
    assert r.polished_rod_load_min[0] == pytest.approx(f_r - f_rt, rel=0.02)
    assert (r.static_load_max[0], r.static_load_min[0]) == pytest.approx((f_r + well.fluid_load + f_rt, f_r - f_rt), rel=1e-4)
    assert e["polished_rod"] == pytest.approx(e["pump"] + e["damping"] + e["friction"], rel=0.03)


def test_energy_balance_of_a_deviated_well():
    """Build and hold at full speed: card area = pump work + damping loss + friction work
    (closed within 2 % of the two losses, as for a vertical well), the pump lifts the true
    vertical column, and the friction costs a real share of the polished rod's work (a tight pump,
    so that the pump's work is the lift times what reaches the surface)."""
    well = tight(load_example("deviated_build_hold"))
    r = normal(well, track_energy=True, points=2000)
    e = {k: v[0] for k, v in r.energy.items()}
    assert abs(e["polished_rod"] - e["pump"] - e["damping"] - e["friction"]) < 0.02 * (e["damping"] + e["friction"])
    assert card_area(r.position[0], r.load[0]) == pytest.approx(e["polished_rod"], rel=0.005)
    lift = well.discharge_pressure - well.pump_intake_pressure
    assert e["pump"] == pytest.approx(lift * r.volume_per_stroke[0], rel=0.015)
    assert e["friction"] > 0.1 * e["polished_rod"]


def test_valve_pressure_drop_by_hand():
    """Water through a 20 mm seat at 1 L/s: v = 3.183 m/s, (rho / 2)(v / 0.6)^2 = 14,058 Pa plus
    32 mu v / d = 5.1 Pa."""
    v = 1e-3 / (math.pi * 0.02**2 / 4)
    assert v == pytest.approx(3.183, rel=1e-3)
    assert valve_pressure_drop(1e-3, 0.02, 999.0, 1e-3) == pytest.approx(0.5 * 999 * (v / 0.6) ** 2 + 32e-3 * v / 0.02)
    assert valve_pressure_drop(-1e-3, 0.02, 999.0, 1e-3) == valve_pressure_drop(1e-3, 0.02, 999.0, 1e-3)


def test_valve_losses_fatten_the_pump_card(rp11l_well):
    """Seed Eqs. 9 and 11: through a narrow seat the pump card's upper line rises by the SV's drop
    and its lower line falls below zero by the TV's, A_p Delta p(A_p v_p) at the plunger's fastest
    (within 10 %); the default seat costs well under 1 % of Fo."""
    pump = rp11l_well.pump
    narrow = rp11l_well.with_changes(pump=replace(pump, valve_seat_diameter=0.25 * pump.plunger_diameter))
    r = normal(narrow, points=2000)
    t, z = r.time[0], r.pump_position[0]
    speed = np.gradient(z, t)
    drop = valve_pressure_drop(pump.plunger_area * speed, narrow.pump.seat_diameter, narrow.fluid.density,
                               narrow.fluid.viscosity)
    assert -r.pump_load[0].min() == pytest.approx(pump.plunger_area * drop[speed < 0].max(), rel=0.10)
    assert r.pump_load[0].max() - r.fluid_load[0] == pytest.approx(pump.plunger_area * drop[speed > 0].max(), rel=0.10)
    default = normal(rp11l_well)
    assert -default.pump_load[0].min() < 0.01 * default.fluid_load[0]


def test_a_registered_fluid_level_is_simulated_as_registered(well_1):
    """A fluid level far up the hole leaves little lift: the simulated card still carries the
    well's own fluid load and static lines, not an intake moved to keep some lift."""
    high = well_1.with_changes(pump_intake_pressure=well_1.casing_pressure + well_1.fluid.density * 9.80665
                               * 0.95 * well_1.pump_vertical_depth)
    assert high.fluid_load < 0.1 * well_1.fluid_load
    r = normal(high)
    assert r.fluid_load[0] == pytest.approx(high.fluid_load, rel=1e-9)
    assert r.static_load_max[0] == pytest.approx(high.buoyant_rod_weight + high.fluid_load, rel=1e-9)


def test_a_tubing_leak_that_takes_all_the_lift_is_still_a_card(rp11l_well):
    """A hole below the fluid level that takes all the lift (p_d = p_s at the pump): the pump
    card is finite and the pump delivers nothing, its leaks scaled on the sound pump's lift."""
    faults = replace(fault_parameters(["tubing_leak"], 1.0), tubing_leak_share=np.array([1.0]),
                     tubing_leak_depth=np.array([0.99]))
    shallow = rp11l_well.with_changes(pump_intake_pressure=rp11l_well.casing_pressure
                                      + rp11l_well.fluid.density * 9.80665 * 400)
    r = simulate(shallow, faults)
    assert np.all(np.isfinite(r.load)) and np.all(np.isfinite(r.pump_load))
    assert r.liquid_rate[0] == 0.0 and r.converged[0]


def test_a_slowly_relaxing_chamber_is_not_called_settled():
    """A standing-valve leak's chamber relaxes slowly (seed well 6, severity 0.8: its card changes
    the same way stroke after stroke, by a ratio of about 0.92): one stroke's change passes the
    tolerance after nine strokes, 4 % of W_rf off the settled card. Its geometric tail does not,
    so the card is not converged within the default strokes; given enough it is, within the
    tolerance of the settled card."""
    well = load_example("seed_well_06")
    faults = fault_parameters(["standing_valve_leak"], 0.8, np.random.default_rng(0))
    settled = simulate(well, faults, min_strokes=90, max_strokes=90)
    short = simulate(well, faults)
    assert not short.converged[0] and short.stroke_change[0] < 0.01
    long = simulate(well, faults, max_strokes=90)
    assert long.converged[0] and long.strokes[0] < 90
    assert np.max(np.abs(long.load[0] - settled.load[0])) < 0.005 * well.buoyant_rod_weight
