import numpy as np
import pytest

from rodpump.conditions import fault_parameters
from rodpump.cards import direct_normalise
from rodpump.features import (HARMONICS, FEATURE_SETS, LEVEL_LIMIT, _polygon_moments, card_features,
                              fourier_descriptors, load_level, load_line_shares)
from rodpump.solver import simulate
from tests.conftest import load_example

N = 200
TAU = np.arange(N) / N
X = 2.5 * (1 - np.cos(2 * np.pi * TAU))
F = 40e3 + 20e3 * np.sin(2 * np.pi * TAU + 0.3) + 3e3 * np.sin(6 * np.pi * TAU)


def test_fourier_descriptors_ignore_start_and_scale():
    a = fourier_descriptors(X[None] / 5, F[None] / 1e5)
    b = fourier_descriptors(np.roll(X, 40)[None] / 5 * 3, np.roll(F, 40)[None] / 1e5 * 3)
    assert np.allclose(a, b, atol=1e-3)


@pytest.mark.parametrize("kind", FEATURE_SETS)
def test_every_set_is_finite_and_batched(kind):
    batch = np.stack([X, X * 1.1]), np.stack([F, F * 0.9])
    out = card_features(kind, *batch, static_load_min=25e3, fluid_load=35e3)
    assert out.shape[0] == 2 and np.all(np.isfinite(out))
    for i in range(2):  # each row as if computed alone
        single = card_features(kind, batch[0][i:i + 1], batch[1][i:i + 1], static_load_min=25e3, fluid_load=35e3)
        assert np.allclose(single[0], out[i], rtol=1e-9, atol=1e-9)


def test_k1_k2_are_shares():
    k = load_line_shares(np.linspace(0, 1, 50)[None], np.linspace(0, 1, 50)[None])
    assert 0 <= k[0, 0] <= k[0, 1] <= 1


def test_relative_normalisation_keeps_failures_apart():
    """Seed Fig. 3b: directly normalised, SVF, TVF and rod parting bars look alike; the improved
    features keep where each bar sits."""
    well = load_example("seed_well_01")
    ids = ["standing_valve_failure", "traveling_valve_failure", "rod_parting"]
    r = simulate(well, fault_parameters(ids, 0.5))
    improved = card_features("ifd", r.position, r.load, well.buoyant_rod_weight, well.fluid_load)
    mean_relative_load = improved[:, (2 * HARMONICS - 1) + 2]  # after the descriptors and K1, K2
    assert mean_relative_load[0] > mean_relative_load[1] > mean_relative_load[2]
    assert mean_relative_load[0] - mean_relative_load[1] > 0.3  # SVF near F_smax, TVF near F_smin
    # directly normalised, every bar fills the unit square: nothing says where it sits
    x, y = direct_normalise(r.position, r.load)
    assert np.allclose(y.min(axis=1), 0) and np.allclose(y.max(axis=1), 1)


def test_unknown_set_and_missing_well_loads():
    with pytest.raises(ValueError, match="unknown feature set"):
        card_features("wavelets", X[None], F[None])
    for kind in ("ifd", "shape_loads"):
        with pytest.raises(ValueError, match="static_load_min"):
            card_features(kind, X[None], F[None])


def test_load_level_reads_the_card_against_the_static_load_lines():
    """(F - W_rf) / Fo: 0 on the lower static load line, 1 on the upper, not shifted back into
    0-1 as the seed's relative normalisation is; a load in another unit is clipped."""
    rod_weight, fluid_load = 30e3, 20e3
    lines = np.array([[30e3, 50e3, 40e3, 10e3, 3e9]])
    assert np.allclose(load_level(lines, rod_weight, fluid_load), [[0.0, 1.0, 0.5, -1.0, LEVEL_LIMIT]])
    per_card = load_level(np.array([[30e3], [30e3]]), np.array([30e3, 20e3]), np.array([20e3, 10e3]))
    assert np.allclose(per_card, [[0.0], [1.0]])


def test_shape_loads_keep_where_the_failures_sit():
    """Directly normalised, the bars of a parted rod, a failed travelling and a failed standing
    valve fill the unit square alike (the ``shape`` set cannot place them); read against the
    string's static loads (``shape_loads``: the middle load level after the ``shape`` set and the
    lower line), a parted rod hangs below the rods' weight, a failed travelling valve near it and
    a failed standing valve near the fluid load above it; a sound pump spans both lines."""
    well = load_example("seed_well_01")
    ids = ["rod_parting", "traveling_valve_failure", "standing_valve_failure", "normal"]
    r = simulate(well, fault_parameters(ids, 0.5))
    loads = {"static_load_min": well.buoyant_rod_weight, "fluid_load": well.fluid_load}
    shape = card_features("shape", r.position, r.load)
    features = card_features("shape_loads", r.position, r.load, **loads)
    assert np.array_equal(features[:, :shape.shape[1]], shape)
    lower, middle, upper = features[:, shape.shape[1]:shape.shape[1] + 3].T
    parted, travelling, standing, normal = middle
    assert parted < -0.3 < travelling < 0.3 < standing
    assert standing > 0.7
    assert lower[3] < 0.15 and upper[3] > 0.85  # the sound pump's card reaches both lines


def test_polygon_moments_of_a_rectangle():
    # [0, a] x [0, b] traced counter-clockwise, with points along the edges
    a, b = 2.0, 3.0
    t = np.linspace(0, 1, 25, endpoint=False)
    x = np.concatenate([a * t, np.full(25, a), a * (1 - t), np.zeros(25)])[None]
    y = np.concatenate([np.zeros(25), b * t, np.full(25, b), b * (1 - t)])[None]
    m = _polygon_moments(x, y)
    exact = {(0, 0): a * b, (1, 0): a**2 * b / 2, (0, 1): a * b**2 / 2, (2, 0): a**3 * b / 3, (1, 1): a**2 * b**2 / 4,
             (0, 2): a * b**3 / 3, (3, 0): a**4 * b / 4, (2, 1): a**3 * b**2 / 6, (1, 2): a**2 * b**3 / 6,
             (0, 3): a * b**4 / 4}
    for order, value in exact.items():
        assert m[order][0] == pytest.approx(value, rel=1e-12), order
