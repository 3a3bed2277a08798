"""Card shape statistics on cards whose answer is known: a rectangle, an ellipse, a slanted card."""

import numpy as np
import pytest

from rodpump import kinematics

from rodpump.card_statistics import (
    corner_sharpness,
    energy_distance,
    fullness,
    load_line_tilt,
    motion_distortion,
    pickup_position,
    ripple,
    shape_statistics,
    unloading_span,
    upstroke_load_swing,
)
from rodpump.wells import BEAM_UNITS, PumpingUnit

N = 400


def rectangle(pickup=0.02):
    """A card from bottom dead centre: load picked up over ``pickup`` of the stroke, flat upper
    line, dropped at the top, flat lower line; equal time steps."""
    t = np.arange(N) / N
    position = 0.5 * (1 - np.cos(2 * np.pi * t))
    up = t < 0.5
    load = np.where(up, np.clip(position / pickup, 0, 1), np.clip((position - (1 - pickup)) / pickup, 0, 1))
    return position[None, :], 1e4 + 2e4 * load[None, :]


def ellipse():
    t = np.arange(N) / N
    return 0.5 * (1 - np.cos(2 * np.pi * t))[None, :], (1e4 + 1e4 * np.sin(2 * np.pi * t))[None, :]


def test_rectangle():
    position, load = rectangle()
    assert fullness(position, load)[0] == pytest.approx(0.98, abs=0.02)
    assert upstroke_load_swing(position, load)[0] == pytest.approx(0.0, abs=1e-9)
    assert corner_sharpness(position, load)[0] == pytest.approx(1.0, abs=1e-9)
    assert pickup_position(position, load)[0] == pytest.approx(0.01, abs=0.005)


def test_ellipse():
    position, load = ellipse()
    assert fullness(position, load)[0] == pytest.approx(np.pi / 4, rel=0.01)
    assert corner_sharpness(position, load)[0] < 0.9


def test_a_slanted_upper_line_swings():
    position, load = rectangle()
    slanted = load - 5e3 * position  # the upper line falls by a quarter of the fluid load
    assert upstroke_load_swing(position, slanted)[0] == pytest.approx(0.4 * 5e3 / np.ptp(slanted), rel=0.05)


def test_inertia_tilts_both_load_lines_alike():
    position, load = rectangle()
    assert load_line_tilt(position, load)[0] == pytest.approx([0.0, 0.0], abs=1e-9)
    # a load falling with position, as m a does on harmonic motion: both lines by the same slope
    tilted = load - 4e3 * position
    assert load_line_tilt(position, tilted)[0] == pytest.approx([-4e3 / np.ptp(tilted)] * 2, rel=1e-6)


def test_motion_distortion_tells_a_beam_units_motion_from_a_harmonic_one():
    tau = np.arange(N) / N
    harmonic = kinematics.polished_rod_position(PumpingUnit("harmonic"), 3.0, tau)
    conventional = kinematics.polished_rod_position(
        PumpingUnit("beam", BEAM_UNITS["C-320D-256-120"], "C-320D-256-120"), 3.0, tau)
    assert motion_distortion(harmonic[None, :])[0] == pytest.approx(0.0, abs=1e-9)
    # the crank and pitman's quick return: a few hundredths, as a crank-slider's R / 4L or so
    assert 0.03 < motion_distortion(conventional[None, :])[0] < 0.15
    assert motion_distortion(2 * conventional[None, :] + 1)[0] == pytest.approx(motion_distortion(conventional[None, :])[0])


def test_a_pound_holds_its_load_and_drops_it_where_the_plunger_meets_the_liquid():
    position, load = rectangle()
    assert unloading_span(position, load)[0] == pytest.approx([0.005, 0.016], abs=0.01)
    # a barrel 60 % full: the load held over the top 40 % of the downstroke, then dropped over 2 %
    t = np.arange(N) / N
    x = position[0]
    held = np.where((t >= 0.5) & (x > 0.4), 1.0, np.clip((x - 0.38) / 0.02, 0, 1))
    pounding = np.where(t < 0.5, (load[0] - 1e4) / 2e4, held)
    assert unloading_span(position, 1e4 + 2e4 * pounding[None, :])[0] == pytest.approx([0.61, 0.62], abs=0.01)


def test_ripple_sees_only_the_high_harmonics():
    position, load = ellipse()
    t = np.arange(N) / N
    rough = load + 0.02 * 2e4 * np.sin(2 * np.pi * 30 * t)
    assert ripple(load)[0] == pytest.approx(0.0, abs=1e-9)
    assert ripple(rough)[0] == pytest.approx(0.02 / np.sqrt(2) * 2e4 / np.ptp(rough), rel=0.02)


def test_shape_statistics_summarises_a_set():
    position, load = rectangle()
    stats = shape_statistics(np.repeat(position, 3, axis=0), np.repeat(load, 3, axis=0))
    assert set(stats) >= {"upstroke_load_swing", "fullness", "ripple", "corner_sharpness", "ripple_spectrum"}
    assert len(stats["fullness"]) == 3


def test_energy_distance_is_nil_between_alike_sets_and_grows_with_their_difference():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(200, 3))
    assert energy_distance(a, a) == pytest.approx(0.0, abs=1e-12)
    alike, shifted, wider = rng.normal(size=(200, 3)), rng.normal(1.0, 1.0, (200, 3)), rng.normal(0.0, 3.0, (200, 3))
    assert energy_distance(a, shifted) == pytest.approx(energy_distance(shifted, a))
    # a set drawn from the same distribution is near; one moved by a standard deviation, or spread
    # three times as wide about the same mean (which a comparison of means misses), is not
    assert 0.0 <= energy_distance(a, alike) < 0.1
    assert energy_distance(a, shifted) > 5 * energy_distance(a, alike)
    assert energy_distance(a, wider) > 5 * energy_distance(a, alike)
