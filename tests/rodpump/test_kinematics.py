import json
import math
from pathlib import Path

import numpy as np
import pytest

from rodpump import kinematics
from rodpump.wells import BEAM_UNITS, INCH, BeamGeometry, PumpingUnit

# Stroke from the kinematics, physics.md section 2 table [in]; the Mark II's is its stroke setting
# at that crank hole in the vendor's unit record (data/field/well_6679658.json, StrokeLengthSetting).
CATALOG_STROKES = {"C-320D-256-120": 121.05, "C-114D-133-54": 55.5, "C-80D-109-48": 49.5, "M-320D-256-144": 127.9}
# The air-balanced units' strokes at their longest crank hole as their catalogue lists them (wells.py
# BEAM_UNITS names it), two of them at the unit's nominal stroke, 168 and 100 in, to the inch: our
# four-bar linkage through the catalogue's letters gives them to 0.3 %.
AIR_BALANCED_STROKES = {"A-160D-200-74": 74.39, "A-228D-173-100": 100.0, "A-456D-305-144": 144.39,
                        "A-640D-305-168": 168.0}

GEOMETRIES = BEAM_UNITS  # each class's catalogue units, for the kinematics' own checks
AIR_BALANCED = BEAM_UNITS["A-456D-305-144"]
FIELD_WELL = Path(__file__).resolve().parents[2] / "data" / "field" / "well_6679658.json"


@pytest.mark.parametrize("designation", list(CATALOG_STROKES))
def test_catalog_stroke(designation):
    stroke = kinematics.beam_stroke(BEAM_UNITS[designation]) / INCH
    assert stroke == pytest.approx(CATALOG_STROKES[designation], abs=0.1)


@pytest.mark.parametrize("designation", list(AIR_BALANCED_STROKES))
def test_air_balanced_catalogue_stroke(designation):
    g = BEAM_UNITS[designation]
    assert g.geometry_class == "air_balanced" and g.lever_sign == 1
    stroke = kinematics.beam_stroke(g) / INCH
    assert stroke == pytest.approx(AIR_BALANCED_STROKES[designation], rel=0.003)


def test_every_catalogue_unit_has_its_stroke_checked():
    assert set(BEAM_UNITS) == set(CATALOG_STROKES) | set(AIR_BALANCED_STROKES)


@pytest.mark.parametrize("designation", list(GEOMETRIES))
def test_torque_factor_is_derivative_of_position(designation):
    g = GEOMETRIES[designation]
    theta = np.linspace(0, 2 * np.pi, 20001)
    derivative = np.gradient(kinematics.beam_position(theta, g), theta)
    tf = kinematics.beam_torque_factor(theta, g)
    assert np.max(np.abs(tf - derivative)) < 1e-3 * np.max(np.abs(derivative))


@pytest.mark.parametrize("rotation", [1, -1])
def test_beam_motion_spans_the_stroke_from_bottom(rotation):
    unit = PumpingUnit("beam", BEAM_UNITS["C-320D-256-120"], rotation=rotation)
    tau = np.linspace(0, 1, 4001)
    x = kinematics.polished_rod_position(unit, 3.0, tau)
    assert x[0] == pytest.approx(0, abs=1e-9)
    assert x.max() == pytest.approx(3.0, rel=1e-6)
    assert x.min() >= -1e-9
    # A conventional unit's up- and downstroke differ in duration, and rotation swaps them.
    top = tau[np.argmax(x)]
    assert 0.45 < top < 0.55 and top != pytest.approx(0.5, abs=1e-3)


def test_rotation_mirrors_timing():
    g = BEAM_UNITS["C-114D-133-54"]
    tau = np.linspace(0, 1, 2001)
    cw = kinematics.polished_rod_position(PumpingUnit("beam", g, rotation=1), 1.0, tau)
    ccw = kinematics.polished_rod_position(PumpingUnit("beam", g, rotation=-1), 1.0, tau)
    assert np.allclose(cw, ccw[::-1], atol=1e-9)


def test_belt_unit_constant_speed_on_straight_run():
    stroke, radius = 5.8, 0.5
    tau = np.linspace(0, 1, 100001)
    x = kinematics.belt_position(tau, stroke, radius)
    v = np.gradient(x, tau)
    track = 2 * (stroke - 2 * radius) + 2 * np.pi * radius
    straight = (x > radius + 0.01) & (x < stroke - radius - 0.01)
    assert np.allclose(np.abs(v[straight]), track, rtol=1e-3)
    assert x.max() == pytest.approx(stroke) and x.min() == pytest.approx(0.0, abs=1e-12)
    # reversal follows y = r (1 - cos(s / r)) near the bottom
    s = 0.2
    assert kinematics.belt_position(s / track, stroke, radius) == pytest.approx(radius * (1 - np.cos(s / radius)))


def test_measured_trace_is_rotated_to_bottom():
    tau = np.linspace(0, 1, 200, endpoint=False)
    trace = 2.0 + np.cos(2 * np.pi * tau)  # starts at the top
    x = kinematics.measured_position(tau, trace)
    assert x[0] == pytest.approx(0.0) and x.max() == pytest.approx(2.0)


def _world_position(g: BeamGeometry, crank: np.ndarray) -> np.ndarray:
    """Polished-rod position [m] by plain construction, independent of beam_psi: centre bearing at
    the origin, x towards the well, y up; the crankshaft I ahead of the bearing (Class III) or
    behind it (Class I), H - G below it; the crank pin at world angle ``crank`` [rad]; the
    equalizer where the circles |E| = C and |E - pin| = P meet, above the pin; the beam's
    forward angle phi gives the horsehead's arc, PR = A (phi - min phi)."""
    behind = -1.0 if g.geometry_class == "conventional" else 1.0
    shaft = np.array([behind * g.I, -(g.H - g.G)])
    pin = shaft[:, None] + g.R * np.stack([np.cos(crank), np.sin(crank)])
    d = np.hypot(*pin)
    a = (g.C**2 - g.P**2 + d**2) / (2 * d)
    h = np.sqrt(g.C**2 - a**2)
    base = pin / d * a
    normal = np.stack([-pin[1], pin[0]]) / d
    candidates = [base + h * normal, base - h * normal]
    equalizer = np.where(candidates[0][1] > candidates[1][1], candidates[0], candidates[1])
    phi = np.arctan2(behind * equalizer[1], behind * equalizer[0])
    return g.A * (phi - phi.min())


@pytest.mark.parametrize("designation", list(GEOMETRIES))
def test_beam_motion_matches_plain_construction(designation):
    """Each class's motion against the linkage drawn in world coordinates: the same stroke and
    the same position at every crank angle, with the crank angle increasing clockwise (well to
    the right) from the K line."""
    g = GEOMETRIES[designation]
    theta = np.linspace(0, 2 * np.pi, 3601)
    behind = -1.0 if g.geometry_class == "conventional" else 1.0
    k_line = math.atan2(g.H - g.G, -behind * g.I)  # world angle from the crankshaft to the bearing
    world = _world_position(g, k_line - theta)
    ours = kinematics.beam_position(theta, g)
    assert np.ptp(world) == pytest.approx(kinematics.beam_stroke(g), rel=1e-5)
    assert np.max(np.abs(ours - world)) < 1e-4 * kinematics.beam_stroke(g)


def _upstroke_degrees(unit: PumpingUnit) -> float:
    tau = np.arange(36000) / 36000
    x = kinematics.polished_rod_position(unit, 1.0, tau)
    return 360.0 * tau[np.argmax(x)]


def test_mark_ii_upstroke_is_longer():
    """A Mark II turning counter-clockwise (well to the right), as it is built to, takes about
    195 deg of crank for the upstroke (Lufkin; well 6679658's card: 108 of 200 samples, 194 deg);
    turned the other way its upstroke is the short one. An air-balanced unit's equalizer sits
    over its crankshaft, so its up- and downstroke are within a few degrees of 180."""
    mark_ii = BEAM_UNITS["M-320D-256-144"]
    ccw = _upstroke_degrees(PumpingUnit("beam", mark_ii, rotation=-1))
    assert 192.0 < ccw < 198.0
    assert _upstroke_degrees(PumpingUnit("beam", mark_ii, rotation=1)) == pytest.approx(360.0 - ccw, abs=0.02)
    assert abs(_upstroke_degrees(PumpingUnit("beam", AIR_BALANCED, rotation=-1)) - 180.0) < 8.0


def _field_trace() -> np.ndarray:
    """Well 6679658's measured polished-rod position [m] in time order (the export stores the
    card backwards: examples/wells/README.md)."""
    card = json.loads(FIELD_WELL.read_text())["cardData"]
    return np.asarray(card["Position"][::-1], dtype=float) * INCH


def test_mark_ii_reproduces_well_6679658_motion():
    """Well 6679658's letters (A 312, C 258, I 186, K 244.69, P 182.37, R 47.75 in, counter-
    clockwise) give the unit's 127.9 in stroke setting, near the card's 127.42 in span, and its
    measured position over time within 1 % of the stroke RMS, after the best circular time shift;
    only the card's own time order matches (reversed, the error is several times larger)."""
    unit = PumpingUnit("beam", BEAM_UNITS["M-320D-256-144"], rotation=-1)
    stroke = kinematics.beam_stroke(unit.geometry)
    measured = _field_trace()
    assert stroke / INCH == pytest.approx(np.ptp(measured) / INCH, rel=0.005)
    fine = 4000
    motion = kinematics.polished_rod_position(unit, stroke, np.arange(fine) / fine)
    sample = np.arange(measured.size) * fine // measured.size

    def rms(trace):  # best over the time origin, sample times at equal steps over the stroke
        return min(float(np.sqrt(np.mean((motion[(sample + shift) % fine] - trace) ** 2))) for shift in range(fine))

    forward, backward = rms(measured) / stroke, rms(measured[::-1]) / stroke
    assert forward < 0.01
    assert backward > 3 * forward
