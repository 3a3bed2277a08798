import copy
import json
import math
from dataclasses import replace

import pytest

from rodpump.analysis import static_load_lines
from rodpump.conditions import FaultParameters
from rodpump.solver import simulate
from rodpump.wells import (GRAVITY, MATERIALS, PumpingUnit, WellError, string_and_pump, string_and_pump_from_dict,
                           well_from_dict, well_to_dict)
from tests.conftest import EXAMPLES, load_example

BASE = json.loads((EXAMPLES / "seed_well_01.json").read_text())


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.json")), ids=lambda p: p.stem)
def test_examples_load(path):
    well = well_from_dict(json.loads(path.read_text()))
    assert abs(well.rod_length - well.pump.depth) < 1.0
    assert well.fluid_load > 0 and well.buoyant_rod_weight > 0


def test_field_units_are_converted(rp11l_well):
    assert rp11l_well.pump.depth == pytest.approx(7000 * 0.3048)
    assert rp11l_well.stroke_length == pytest.approx(86 * 0.0254)
    assert rp11l_well.rods[0].youngs_modulus == pytest.approx(30.5e6 * 6894.757, rel=1e-6)
    # API 7/8 in rod with couplings, 2.224 lb/ft: effective density about 8,530 kg/m3 (physics.md)
    assert rp11l_well.rods[0].density == pytest.approx(8530, rel=0.01)
    # RP 11L: Fo = 0.340 G D^2 H [lb]
    assert rp11l_well.fluid_load / 4.44822 == pytest.approx(0.340 * 1.0 * 1.25**2 * 7000, rel=0.01)


def test_round_trip(well_1):
    assert well_from_dict(well_to_dict(well_1)) == well_1


def test_pumping_hours_per_day_are_optional_and_round_trip(well_1):
    """Given, 0 < h <= 24 [h/d], kept and written back; not given, None and not written (so a
    well stored before the field existed keeps its digest)."""
    assert well_1.pumping_hours_per_day is None and "pumping_hours_per_day" not in well_to_dict(well_1)
    on_clock = well_from_dict(BASE | {"pumping_hours_per_day": 20.15})
    assert on_clock.pumping_hours_per_day == 20.15
    assert well_to_dict(on_clock)["pumping_hours_per_day"] == 20.15
    assert well_from_dict(well_to_dict(on_clock)) == on_clock
    assert well_from_dict(BASE | {"pumping_hours_per_day": 24}).pumping_hours_per_day == 24.0


def _mutate(change):
    data = copy.deepcopy(BASE)
    change(data)
    return data


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda d: d["rod_string"][1].update(length_m=500), "rod_string"),
        (lambda d: d["rod_string"][0].update(material="unobtainium"), "rod_string[0].material"),
        (lambda d: d["rod_string"][0].update(diameter_mm=-22), "rod_string[0].diameter_mm"),
        (lambda d: d["pump"].update(plunger_diameter_mm=0), "pump.plunger_diameter_mm"),
        (lambda d: d["pumping_unit"].update(type="jack"), "pumping_unit.type"),
        (lambda d: d.update(pumping_unit={"type": "beam", "designation": "C-999"}), "pumping_unit.designation"),
        (lambda d: d.pop("stroke_length_m"), "stroke_length"),
        (lambda d: d.update(stroke_length_furlong=1), "stroke_length_furlong"),
        (lambda d: d["pump"].update(depth_m="deep"), "pump.depth_m"),
        (lambda d: d.update(submergence_m=5000), "submergence_m"),  # named as sent
        (lambda d: d.update(colour="red"), "colour"),
        (lambda d: d["rod_string"][0].update(diameter_mm=80), "rod_string[0].diameter"),
        (lambda d: d["tubing"].update(inner_diameter_mm=30), "pump.plunger_diameter_mm"),
        (lambda d: d.update(pumping_hours_per_day=0), "pumping_hours_per_day"),
        (lambda d: d.update(pumping_hours_per_day=24.5), "pumping_hours_per_day"),
        (lambda d: d.update(pumping_hours_per_day="all day"), "pumping_hours_per_day"),
    ],
)
def test_invalid_wells_name_the_field(change, field):
    with pytest.raises(WellError) as info:
        well_from_dict(_mutate(change))
    assert info.value.field == field
    assert field in str(info.value)


def test_beam_geometry_by_letters_and_k():
    data = copy.deepcopy(BASE)
    data["pumping_unit"] = {"type": "beam", "geometry_in": {"A": 72, "C": 64, "I": 64, "K": 99.16, "P": 74.5, "R": 24}}
    data["stroke_length_m"] = 1.4
    well = well_from_dict(data)
    assert well.unit.geometry.K == pytest.approx(99.16 * 0.0254)
    # written back by K (it has no G of its own), and read back as the same linkage
    written = well_to_dict(well)["pumping_unit"]["geometry_m"]
    assert set(written) == set("ACIPKR")
    back = well_from_dict(well_to_dict(well)).unit.geometry
    assert [back.K, back.A, back.C, back.I, back.P, back.R] == pytest.approx(
        [well.unit.geometry.K, well.unit.geometry.A, well.unit.geometry.C, well.unit.geometry.I,
         well.unit.geometry.P, well.unit.geometry.R])


def test_open_linkage_is_rejected():
    data = copy.deepcopy(BASE)
    data["pumping_unit"] = {"type": "beam", "geometry_in": {"A": 72, "C": 10, "I": 64, "H": 116, "G": 41, "P": 20, "R": 24}}
    with pytest.raises(WellError, match="does not close"):
        well_from_dict(data)


def test_material_table_is_physical():
    for material in MATERIALS.values():
        assert 1e10 < material.youngs_modulus < 3e11
        assert 1000 < material.density < 9000
    assert load_example("seed_well_01").rods[0].material == "carbon_fibre"


# --- wells as the field describes them: Class III units, API rod grades, a pump below the rods

LB_FT = 4.4482216152605 / 0.3048  # [N/m]
FT = 0.3048


def test_mark_ii_by_letters_and_by_designation():
    data = copy.deepcopy(BASE)
    data["pumping_unit"] = {"type": "beam", "geometry_class": "mark_ii", "crank_offset_deg": 23,
                            "rotation": "counterclockwise",
                            "geometry_in": {"A": 312, "C": 258, "I": 186, "K": 244.69, "P": 182.37, "R": 47.75}}
    data["stroke_length_in"] = 127.9
    data.pop("stroke_length_m")
    well = well_from_dict(data)
    g = well.unit.geometry
    assert g.geometry_class == "mark_ii" and g.crank_offset == pytest.approx(math.radians(23))
    # round trip: written back by K, which returns H to the last bit only
    back = well_from_dict(well_to_dict(well))
    assert back.unit.geometry.H == pytest.approx(g.H, rel=1e-12)
    assert back.unit.geometry == replace(g, H=back.unit.geometry.H)
    assert back.with_changes(unit=well.unit) == well
    # the catalogue unit is the same linkage
    data["pumping_unit"] = {"type": "beam", "designation": "M-320D-256-144", "rotation": "counterclockwise"}
    named = well_from_dict(data).unit.geometry
    assert [named.A, named.C, named.I, named.K, named.P, named.R, named.crank_offset] == pytest.approx(
        [g.A, g.C, g.I, g.K, g.P, g.R, g.crank_offset])
    assert named.geometry_class == "mark_ii"
    # a conventional well is written as before: no new keys, so its stored digest holds
    assert "geometry_class" not in well_to_dict(well_from_dict(BASE))["pumping_unit"]


@pytest.mark.parametrize(
    "unit, field",
    [
        ({"type": "beam", "geometry_class": "mark_iii", "geometry_in": {"A": 72, "C": 64, "I": 64, "H": 116, "G": 41, "P": 74.5, "R": 24}},
         "pumping_unit.geometry_class"),
        ({"type": "beam", "designation": "C-320D-256-120", "geometry_class": "mark_ii"}, "pumping_unit.geometry_class"),
        ({"type": "beam", "designation": "M-320D-256-144", "crank_offset_deg": 10}, "pumping_unit.crank_offset"),
        ({"type": "beam", "geometry_class": "mark_ii", "crank_offset_furlong": 1,
          "geometry_in": {"A": 312, "C": 258, "I": 186, "K": 244.69, "P": 182.37, "R": 47.75}},
         "pumping_unit.crank_offset_furlong"),
    ],
)
def test_bad_beam_class_names_the_field(unit, field):
    data = copy.deepcopy(BASE)
    data["pumping_unit"] = unit
    with pytest.raises(WellError) as info:
        well_from_dict(data)
    assert info.value.field == field


def _graded_well(tapers, depth_ft, **pump):
    data = copy.deepcopy(RP11L)
    data["rod_string"] = tapers
    data["pump"] = {"plunger_diameter_in": 1.25, "depth_ft": depth_ft, **pump}
    return data


RP11L = json.loads((EXAMPLES / "rp11l_example.json").read_text())


def test_api_grade_gives_standard_weight_and_modulus():
    """API RP 11L's 7/8 and 3/4 in rods with couplings, 2.224 and 1.634 lb/ft, E 30.5e6 psi; a
    1-1/2 in sinker bar 6.008 lb/ft (plain bar); an explicit weight still wins."""
    well = well_from_dict(_graded_well([
        {"grade": "D", "diameter_in": 0.875, "length_ft": 2142},
        {"grade": "k", "diameter_in": 0.75, "length_ft": 4558, "weight_per_length_lb_ft": 1.7},
        {"grade": "K", "diameter_in": 1.5, "length_ft": 300, "sinker_bar": True},
    ], 7000))
    weights = [t.density * GRAVITY * t.area / LB_FT for t in well.rods]
    assert weights == pytest.approx([2.224, 1.7, 6.008], rel=1e-9)
    assert all(t.youngs_modulus == pytest.approx(30.5e6 * 6894.757, rel=1e-6) for t in well.rods)
    assert [t.grade for t in well.rods] == ["D", "K", "K"] and well.rods[2].sinker_bar
    assert well_from_dict(well_to_dict(well)) == well


@pytest.mark.parametrize(
    "taper, field",
    [
        ({"grade": "Z", "diameter_in": 0.875, "length_ft": 7000}, "rod_string[0].grade"),
        ({"grade": "D", "diameter_in": 0.8, "length_ft": 7000}, "rod_string[0].diameter"),
        ({"grade": "D", "diameter_in": 1.3, "length_ft": 7000, "sinker_bar": True}, "rod_string[0].diameter"),
        ({"grade": "D", "material": "fibreglass", "diameter_in": 0.875, "length_ft": 7000}, "rod_string[0].grade"),
        ({"grade": "D", "diameter_in": 0.875, "length_ft": 7000, "sinker_bar": "yes"}, "rod_string[0].sinker_bar"),
    ],
)
def test_bad_rod_grade_names_the_field(taper, field):
    with pytest.raises(WellError) as info:
        well_from_dict(_graded_well([taper], 7000))
    assert info.value.field == field


def test_non_standard_rod_with_its_weight_parses():
    well = well_from_dict(_graded_well([{"grade": "D", "diameter_in": 0.8, "length_ft": 7000,
                                         "weight_per_length_lb_ft": 1.9}], 7000))
    assert well.rods[0].density * GRAVITY * well.rods[0].area == pytest.approx(1.9 * LB_FT)


SINKER_WELL = [
    {"grade": "D", "diameter_in": 0.875, "length_ft": 2000},
    {"grade": "D", "diameter_in": 0.75, "length_ft": 4567.19},
    {"grade": "K", "diameter_in": 1.5, "length_ft": 400, "sinker_bar": True},
]  # 6967.19 ft of rods: 10 m above the seating nipple at 7000 ft


def test_pump_below_the_rods():
    """A sinker-bar string ending 10 m above the seating nipple: refused as today without the
    pump's length, accepted with it; the static load lines by hand use the rods' own weights and
    lengths (F_smin = sum w (1 - rho_f / rho_steel) L) and the full pump depth for the fluid load
    (Fo = A_p (p_th + rho_f g D - p_s))."""
    with pytest.raises(WellError) as info:
        well_from_dict(_graded_well(SINKER_WELL, 7000))
    assert info.value.field == "rod_string"
    well = well_from_dict(_graded_well(SINKER_WELL, 7000, rod_to_seating_nipple_m=10))
    assert well.pump.depth - well.rod_length == pytest.approx(10.0, abs=1e-3)
    assert well_from_dict(well_to_dict(well)) == well
    rho_f = 999.0
    wrf = sum(w * LB_FT * (1 - rho_f / MATERIALS["steel"].density) * length * FT
              for w, d, length in ((2.224, 0.875, 2000), (1.634, 0.75, 4567.19), (6.008, 1.5, 400)))
    psi = 6894.757293168
    fo = math.pi * (1.25 * 0.0254) ** 2 / 4 * (100 * psi + rho_f * GRAVITY * 7000 * FT - 100 * psi)
    f_smax, f_smin = static_load_lines(well)
    assert f_smin == pytest.approx(wrf, rel=1e-9)
    assert f_smax == pytest.approx(wrf + fo, rel=1e-9)


def test_pump_below_the_rods_simulates():
    """The string simulated is the rods: the card converges, and at a crawl its load lines sit at
    the static lines of the rods' weight and the pump depth's fluid load (within 3 %)."""
    well = well_from_dict(_graded_well(SINKER_WELL, 7000, rod_to_seating_nipple_m=10))
    slow = well.with_changes(unit=PumpingUnit("harmonic"), strokes_per_minute=0.25)
    result = simulate(slow, FaultParameters.none(1))
    assert bool(result.converged[0])
    f_smax, f_smin = static_load_lines(well)
    assert result.polished_rod_load_max[0] == pytest.approx(f_smax, rel=0.03)
    assert result.polished_rod_load_min[0] == pytest.approx(f_smin, rel=0.03)
    assert bool(simulate(well, FaultParameters.none(1)).converged[0])


SURVEY = {"measured_depth_ft": [0, 1000, 2500, 6400], "inclination_deg": [0, 0, 36, 36], "azimuth_deg": [0, 0, 45, 45]}


def test_survey_in_field_units_round_trips():
    """A survey in ft and deg is read in m and rad, round-trips through well_to_dict, and a well
    without one writes no survey key (its canonical form, hence its digest, is unchanged)."""
    data = copy.deepcopy(BASE)
    data["survey"] = dict(SURVEY, rod_tubing_friction=0.25)
    well = well_from_dict(data)
    assert well.survey.measured_depth[1] == pytest.approx(304.8)
    assert well.survey.inclination[2] == pytest.approx(0.2 * math.pi)
    assert well.survey.rod_tubing_friction == 0.25
    assert well_from_dict(well_to_dict(well)) == well
    assert well.pump_vertical_depth < well.pump.depth
    assert well.buoyant_rod_weight < load_example("seed_well_01").buoyant_rod_weight
    assert "survey" not in well_to_dict(load_example("seed_well_01"))
    assert load_example("seed_well_01").survey is None


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda s: s.update(measured_depth_ft=[10, 1000, 2500, 6400]), "survey.measured_depth_ft"),
        (lambda s: s.update(measured_depth_ft=[0, 1000, 1000, 6400]), "survey.measured_depth_ft"),
        (lambda s: s.update(measured_depth_ft=[0, 1000, 2500, 5000]), "survey.measured_depth_ft"),
        (lambda s: s.update(inclination_deg=[0, 0, 95, 95]), "survey.inclination_deg"),
        (lambda s: s.update(inclination_deg=[0, 0, 36]), "survey.inclination_deg"),
        (lambda s: s.update(azimuth_deg=[0, 0, "NE", 45]), "survey.azimuth_deg"),
        (lambda s: s.pop("azimuth_deg"), "survey.azimuth"),
        (lambda s: s.update(inclination_grad=[0, 0, 40, 40]), "survey.inclination_grad"),
        (lambda s: s.update(rod_tubing_friction=1.5), "survey.rod_tubing_friction"),
    ],
)
def test_invalid_surveys_name_the_field(change, field):
    data = copy.deepcopy(BASE)
    data["survey"] = copy.deepcopy(SURVEY)
    change(data["survey"])
    with pytest.raises(WellError) as info:
        well_from_dict(data)
    assert info.value.field == field


def test_the_buoyant_rod_weight_is_rp11l_wrf():
    """RP 11L's worked example (physics.md section 7): Wrf = Wr L (1 - 0.128 G), rod 76 (30.6 % of
    7/8 in at 2.224 lb/ft, 69.4 % of 3/4 in at 1.634), 7,000 ft, G = 1.0: 11,076 lb. The API
    weights carry the couplings, whose steel displaces the liquid as the rods' does."""
    well = load_example("rp11l_example")
    assert all(t.solid_density == MATERIALS["steel"].density for t in well.rods)
    wrf = (0.306 * 2.224 + 0.694 * 1.634) * 7000 * (1 - 0.128 * 1.0)
    assert well.buoyant_rod_weight / 4.4482216152605 == pytest.approx(wrf, rel=0.003)


def test_a_described_string_and_pump_give_the_static_loads_by_hand():
    """W_rf = sum rho_rod A g L (1 - rho_f / rho_steel) (seed Eq. 33's F_R) and the pumped-off fluid load
    A_p rho_f g L_p, from the parts of a well's dict a card of no registered well may come with,
    in any unit; the same as the registered well's rods give."""
    described = string_and_pump_from_dict({"rod_string": BASE["rod_string"], "pump": BASE["pump"],
                                           "fluid": {"density_kg_m3": 950}})
    well = well_from_dict(BASE)
    rods = sum(t.density * t.area * GRAVITY * t.length * (1 - 950 / (t.solid_density or t.density)) for t in well.rods)
    assert described.buoyant_rod_weight == pytest.approx(rods, rel=1e-12)
    assert described.pumped_off_fluid_load == pytest.approx(
        math.pi * well.pump.plunger_diameter**2 / 4 * 950 * GRAVITY * well.pump.depth, rel=1e-12)
    assert described == replace(string_and_pump(well), fluid_density=950)
    field = string_and_pump_from_dict({
        "rod_string": [{"material": "steel", "diameter_in": 0.875, "length_ft": 3000},
                       {"material": "steel", "diameter_in": 0.75, "length_ft": 4000}],
        "pump": {"plunger_diameter_in": 1.5, "depth_ft": 7000}})
    assert field.fluid_density == 1000.0  # the default liquid
    assert field.pumped_off_fluid_load / 4.44822 == pytest.approx(0.340 * (1000 / 998.2) * 1.5**2 * 7000, rel=0.01)


def test_a_deviated_string_is_weighed_along_its_vertical_extents():
    """A registered deviated well, and the same string and pump described with their survey,
    give the well's own W_rf (each taper's true vertical extent) and a pumped-off fluid load over
    the pump's true vertical depth: a sound card of a deviated well does not sit where a parted
    rod's would."""
    data = json.loads((EXAMPLES / "deviated_build_hold.json").read_text())
    well = well_from_dict(data)
    registered = string_and_pump(well)
    assert registered.buoyant_rod_weight == pytest.approx(well.buoyant_rod_weight, rel=1e-12)
    assert registered.pumped_off_fluid_load == pytest.approx(
        well.pump.plunger_area * well.fluid.density * GRAVITY * well.pump_vertical_depth, rel=1e-12)
    vertical = string_and_pump_from_dict({k: data[k] for k in ("rod_string", "pump")})
    assert vertical.buoyant_rod_weight > 1.1 * registered.buoyant_rod_weight  # measured lengths: too heavy
    described = string_and_pump_from_dict({k: data[k] for k in ("rod_string", "pump", "fluid", "survey")})
    assert described.buoyant_rod_weight == pytest.approx(well.buoyant_rod_weight, rel=1e-12)
    assert described.pumped_off_fluid_load == pytest.approx(registered.pumped_off_fluid_load, rel=1e-12)


@pytest.mark.parametrize("where", ["pump", "well"])
def test_an_integer_beyond_a_float_is_refused_not_raised(where):
    """JSON parsers keep a 400-digit integer as an int, which math.isfinite cannot take."""
    huge = 10**400
    if where == "pump":
        with pytest.raises(WellError) as caught:
            string_and_pump_from_dict({"rod_string": BASE["rod_string"], "pump": {"plunger_diameter_m": 0.05,
                                                                                  "depth_m": huge}})
        assert caught.value.field == "pump.depth_m"
    else:
        with pytest.raises(WellError) as caught:
            well_from_dict({**BASE, "strokes_per_minute": huge})
        assert caught.value.field == "strokes_per_minute"


@pytest.mark.parametrize(("data", "field"), [
    ({"pump": {"plunger_diameter_m": 0.05, "depth_m": 1000}}, "rod_string"),
    ({"rod_string": [{"diameter_m": 0.022, "length_m": 1000}], "pump": {"depth_m": 1000}}, "pump.plunger_diameter"),
    ({"rod_string": [{"diameter_m": 0.022, "length_m": 1000}], "pump": {"plunger_diameter_m": 0.05}}, "pump.depth"),
    ({"rod_string": [{"diameter_m": 0.022, "length_m": 800}], "pump": {"plunger_diameter_m": 0.05, "depth_m": 1000}},
     "rod_string"),
    ({"rod_string": [{"diameter_m": 0.022, "length_m": 1000}], "pump": {"plunger_diameter_m": 0.05, "depth_m": 1000},
      "stroke_length_m": 3}, "stroke_length_m"),
])
def test_a_described_string_and_pump_refuse_what_they_cannot_use(data, field):
    with pytest.raises(WellError) as caught:
        string_and_pump_from_dict(data)
    assert caught.value.field == field


def test_lift_is_checked_on_the_pumps_true_vertical_depth():
    """The liquid columns stand on the pump's true vertical depth: in a deviated hole an intake
    pressure above that column's (but below the measured depth's) lifts nothing and is refused,
    as is a submergence beyond the vertical depth."""
    data = json.loads((EXAMPLES / "deviated_build_hold.json").read_text())
    well = well_from_dict(data)
    assert well.pump_vertical_depth < 0.9 * well.pump.depth
    no_lift = {k: v for k, v in data.items() if k != "pump_intake_pressure_psi"}
    with pytest.raises(WellError) as info:
        well_from_dict(no_lift | {"pump_intake_pressure_pa": well.discharge_pressure + 1e5})
    assert info.value.field == "pump_intake_pressure"
    with pytest.raises(WellError) as info:
        well_from_dict(no_lift | {"submergence_m": well.pump_vertical_depth + 50})
    assert info.value.field == "submergence_m"
    assert well_from_dict(no_lift | {"submergence_m": well.pump_vertical_depth - 50}).fluid_load > 0
