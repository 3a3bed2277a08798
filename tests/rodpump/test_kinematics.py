import numpy as np
import pytest

from rodpump import kinematics
from rodpump.wells import BEAM_UNITS, INCH, PumpingUnit

# Stroke from the kinematics, physics.md section 2 table [in].
CATALOG_STROKES = {"C-320D-256-120": 121.05, "C-114D-133-54": 55.5, "C-80D-109-48": 49.5}


@pytest.mark.parametrize("designation", list(BEAM_UNITS))
def test_catalog_stroke(designation):
    stroke = kinematics.beam_stroke(BEAM_UNITS[designation]) / INCH
    assert stroke == pytest.approx(CATALOG_STROKES[designation], abs=0.1)


@pytest.mark.parametrize("designation", list(BEAM_UNITS))
def test_torque_factor_is_derivative_of_position(designation):
    g = BEAM_UNITS[designation]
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
