import numpy as np
import pytest

from rodpump.cards import (CardError, card_quality, direct_normalise, prepare_card, relative_normalise,
                           validate_card)

N = 200
TAU = np.arange(N) / N
POSITION = 2.5 * (1 - np.cos(2 * np.pi * TAU))
LOAD = 40e3 + 20e3 * np.sin(2 * np.pi * TAU + 0.3)


@pytest.mark.parametrize(
    "position, load, time, field",
    [
        (POSITION, LOAD[:-1], None, "load"),
        (POSITION[:30], LOAD[:30], None, "position"),
        (np.tile(POSITION, 30), np.tile(LOAD, 30), None, "position"),
        (np.where(TAU == TAU[7], np.nan, POSITION), LOAD, None, "position[7]"),
        (POSITION, np.where(TAU == TAU[3], np.inf, LOAD), None, "load[3]"),
        (np.ones(N), LOAD, None, "position"),
        (POSITION, LOAD * 100, None, "load"),
        (POSITION, LOAD, np.r_[0.0, np.ones(N - 1)], "time[2]"),
        (POSITION, LOAD, np.arange(N - 1.0), "time"),
    ],
)
def test_unusable_cards_name_the_field(position, load, time, field):
    with pytest.raises(CardError) as info:
        validate_card(position, load, time)
    assert info.value.field == field


def test_prepare_rotates_to_bottom_and_resamples():
    shift = 57
    rotated_x, rotated_f = np.roll(POSITION, -shift), np.roll(LOAD, -shift)
    x, f = prepare_card(np.append(rotated_x, rotated_x[0]), np.append(rotated_f, rotated_f[0]), points=100)
    assert x[0] == pytest.approx(0.0, abs=1e-9) and x.size == 100
    assert np.allclose(x, POSITION[::2], atol=1e-9) and np.allclose(f, LOAD[::2], atol=1e-6)


def test_prepare_uses_sample_times():
    # samples bunched in time: resampling by the clock must undo it
    t = np.sort(np.random.default_rng(1).uniform(0, 10, N))
    x, f = 2.5 * (1 - np.cos(2 * np.pi * t / 10)), 40e3 + 20e3 * np.sin(2 * np.pi * t / 10 + 0.3)
    px, pf = prepare_card(x, f, t, points=N)
    assert np.max(np.abs(px - POSITION)) < 0.05 and np.max(np.abs(pf - LOAD)) < 600


def test_normalisations():
    x, y = direct_normalise(POSITION[None], LOAD[None])
    assert x.min() == 0 and x.max() == 1 and y.min() == 0 and y.max() == 1
    # relative: a card between F_smin and F_smin + dF sits in 0.25 .. 0.75
    yr = relative_normalise(np.linspace(20e3, 60e3, 50)[None], 20e3, 40e3)
    assert yr.min() == pytest.approx(0.25) and yr.max() == pytest.approx(0.75)
    assert relative_normalise(np.array([[-20e3, 10e3]]), 20e3, 40e3).min() == pytest.approx(0.0)


def test_quality_flags():
    assert card_quality(POSITION, LOAD, 5.0) == []
    assert "few_points" in card_quality(POSITION[::3], LOAD[::3], 5.0)
    assert "stroke_mismatch" in card_quality(POSITION, LOAD, 8.0)
    assert "load_offset_suspected" in card_quality(POSITION, LOAD - 50e3, 5.0)
    assert "not_closed" in card_quality(POSITION[:120], LOAD[:120], 5.0)
