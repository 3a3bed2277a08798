"""The fleet's simulated population, the measurement model and the stuffing-box friction: each
asserted on what it claims to produce."""

import numpy as np
import pytest

from rodpump.cards import card_area
from rodpump.dataset import (
    FLEET_POPULATION,
    MEASUREMENT_ERROR,
    measure,
    random_well,
    stuffing_box_friction,
)


@pytest.fixture(scope="module")
def population():
    rng = np.random.default_rng(11)
    return [random_well(rng) for _ in range(60)]


def test_population_runs_at_the_drawn_dimensionless_speed(population):
    low, high = FLEET_POPULATION["dimensionless_speed"][1:]
    # N / No with No = a / 4L, a the string's travel-time mean wave speed
    def first_mode(w):  # No [strokes/min]
        return 60 / (4 * sum(t.length / t.wave_speed for t in w.rods))

    ratio = np.array([w.strokes_per_minute / first_mode(w) for w in population])
    assert np.all(ratio > 0.999 * low) and np.all(ratio < 1.001 * high)
    assert np.median(ratio) < 0.1  # the field's wells are slow: a near-static card is the common one


def test_population_fluid_load_stays_near_the_rod_weight(population):
    low, high = FLEET_POPULATION["fluid_to_rod_weight"][1:]
    steel = [w for w in population if all(t.material == "steel" for t in w.rods)]
    assert len(steel) > 0.7 * len(population)
    ratio = np.array([w.fluid_load / w.buoyant_rod_weight for w in steel])  # (composite rods weigh less)
    # the nearest API bore to the drawn area: a bore step is at most about 40 % in area
    assert np.all(ratio > 0.5 * low) and np.all(ratio < 1.6 * high)


def test_population_rod_stretch_is_a_small_share_of_the_stroke(population):
    stretch = np.array([w.fluid_load * w.rod_compliance / w.stroke_length for w in population])  # Fo / (S kr)
    assert np.all(stretch < 0.6)
    assert 0.03 < np.median(stretch) < 0.2
    low, high = FLEET_POPULATION["depth"]
    assert all(low <= w.pump.depth <= high for w in population)


def test_population_strokes_spread_over_the_fields_range(population):
    # drawn, not clipped from a drawn Fo / (S kr): no pile of wells at either end of the range
    low, high = FLEET_POPULATION["stroke"]
    stroke = np.array([w.stroke_length for w in population])
    assert np.all((stroke >= low) & (stroke <= high))
    assert np.mean(np.isclose(stroke, low, atol=0.01) | np.isclose(stroke, high, atol=0.01)) < 0.05
    assert low + 0.25 * (high - low) < np.median(stroke) < high - 0.25 * (high - low)


def _flat_cards(rows=400, samples=400, level=1e4):
    position = np.tile(0.5 * (1 - np.cos(2 * np.pi * np.arange(samples) / samples)), (rows, 1))
    return position, np.full((rows, samples), level)


def test_measurement_noise_spans_its_range():
    position, load = _flat_cards()
    fluid_load = 1e4
    error = {"noise": MEASUREMENT_ERROR["noise"], "points_min": 400, "points_max": 400}
    _, loads = measure(position, load, fluid_load, 2e4, np.random.default_rng(1), error)
    rms = np.array([np.std(f) for f in loads]) / fluid_load
    low, high = MEASUREMENT_ERROR["noise"][1:]
    assert np.all(rms > 0.8 * low) and np.all(rms < 1.2 * high)
    assert np.percentile(rms, 25) < 3 * low and np.percentile(rms, 75) > high / 3  # spread over the range


def test_quantised_cards_sit_on_their_resolution():
    position, load = _flat_cards(rows=200)
    load = load + np.linspace(0, 5e3, load.shape[1])  # a ramp crosses many steps
    error = {"load_step": (0.01, 0.01), "quantised": 0.5, "points_min": 400, "points_max": 400}
    _, loads = measure(position, load, 1e4, 2e4, np.random.default_rng(2), error)
    # a resolution of 1 % of Fo: 100 N steps
    stepped = np.mean([np.allclose(f / 100.0, np.round(f / 100.0)) for f in loads])
    assert 0.35 < stepped < 0.65


def test_sample_counts_and_partial_strokes():
    position, load = _flat_cards(rows=400)
    error = {"points_min": 100, "points_max": 400, "partial": 0.5, "partial_missing": (0.1, 0.1)}
    positions, _ = measure(position, load, 1e4, 2e4, np.random.default_rng(3), error)
    counts = np.array([p.size for p in positions])
    assert counts.min() >= 100 and counts.max() <= 400
    # a partial stroke misses a tenth of the stroke: the gap between its last and first phase
    # shows as an end far from its start on a cosine stroke for most start phases
    gaps = np.array([abs(p[-1] - p[0]) for p in positions])
    assert 0.3 < np.mean(gaps > 0.02) < 0.7


def test_stuffing_box_friction_does_work_twice_its_force_times_the_stroke():
    samples, stroke = 800, 3.0
    position = 0.5 * stroke * (1 - np.cos(2 * np.pi * np.arange(samples) / samples))[None, :]
    load = np.full((1, samples), 2e4)
    friction = stuffing_box_friction(position, np.array([1500.0]))
    up = np.arange(samples) < samples // 2
    assert np.all(friction[0, up][20:-20] > 0) and np.all(friction[0, ~up][20:-20] < 0)
    work = card_area(position, load + friction) - card_area(position, load)
    # Coulomb friction's work per stroke is 2 F S; the smoothing at the turning points costs a little
    assert work[0] == pytest.approx(2 * 1500.0 * stroke, rel=0.05)


def test_model_misfit_is_a_smooth_load_error_of_its_size_and_costs_no_draws_where_there_is_none():
    """The model-discrepancy term: a random smooth load error in harmonics 1-6 of the stroke of
    the drawn RMS share of Fo; a table without it measures the same cards with the same draws."""
    from rodpump.dataset import PERFECT_MEASUREMENT, measure

    samples, fluid_load = 400, 2e4
    t = np.arange(samples) / samples
    position = np.repeat((0.5 * 3.0 * (1 - np.cos(2 * np.pi * t)))[None, :], 8, axis=0)
    load = np.full((8, samples), 5e4)
    _, loads = measure(position, load, fluid_load, 8e4, np.random.default_rng(3),
                       PERFECT_MEASUREMENT | {"model_misfit": 0.05, "points_min": samples, "points_max": samples})
    for f in loads:
        error = f - 5e4
        assert np.sqrt(np.mean(error**2)) == pytest.approx(0.05 * fluid_load, rel=0.05)
        spectrum = np.abs(np.fft.rfft(error))
        assert np.sum(spectrum[7:] ** 2) < 1e-3 * np.sum(spectrum[1:7] ** 2)  # shape, not ripple
    same = [measure(position, load, fluid_load, 8e4, np.random.default_rng(4), table)[1]
            for table in (MEASUREMENT_ERROR, MEASUREMENT_ERROR | {"model_misfit": 0.0})]
    assert all(np.array_equal(a, b) for a, b in zip(*same))


def test_a_calibrated_wells_measurement_model_centres_on_what_its_cards_show():
    from rodpump.dataset import measurement_error_at

    error = measurement_error_at(0.004, 0.03)
    assert error["noise"] == ("log", 0.002, 0.008)
    assert error["ripple"] == ("log", pytest.approx(0.01), 0.03)
    assert error["points_min"] == MEASUREMENT_ERROR["points_min"]  # the rest is the table's
    assert measurement_error_at(0.004)["ripple"] == MEASUREMENT_ERROR["ripple"]
    # the shape no operating point of the simulator gives it: up to the misfit its cards show
    assert measurement_error_at(0.004, misfit=0.08)["model_misfit"] == ("log", 0.04, 0.08)
    assert "model_misfit" not in measurement_error_at(0.004)
    # cards this far from a sound pump's are not the simulator's miss: the training carries at most
    assert measurement_error_at(0.004, misfit=0.6)["model_misfit"] == ("log", 0.1, 0.2)
    # a wild estimate is kept within the table's range widened twice
    assert measurement_error_at(1.0)["noise"][2] == pytest.approx(4 * MEASUREMENT_ERROR["noise"][2])
