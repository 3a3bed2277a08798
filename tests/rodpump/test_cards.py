import numpy as np
import pytest

from rodpump.cards import (CardError, card_qualities, card_quality, direct_normalise, measured_cards,
                           prepare_card, prepare_cards, relative_normalise, validate_card)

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


def _ragged_cards():
    """Cards of different lengths: one closed by a repeated point, one with bunched sample
    times, one short (few points) and one shifted below zero load."""
    rng = np.random.default_rng(3)
    cards = []
    for n, shift in ((120, 10), (201, 57), (333, 0), (90, 30)):
        tau = np.arange(n) / n
        x = np.roll(2.5 * (1 - np.cos(2 * np.pi * tau)), -shift)
        f = np.roll(40e3 + 20e3 * np.sin(2 * np.pi * tau + 0.3), -shift)
        cards.append([x, f, None])
    cards[1][0], cards[1][1] = np.append(cards[1][0], cards[1][0][0]), np.append(cards[1][1], cards[1][1][0])
    t = np.sort(rng.uniform(0, 10, 333))
    cards[2] = [2.5 * (1 - np.cos(2 * np.pi * t / 10)), 40e3 + 20e3 * np.sin(2 * np.pi * t / 10), t]
    cards[3][1] = cards[3][1] - 45e3
    return cards


def test_a_ragged_batch_equals_each_card_alone():
    cards = _ragged_cards()
    batch, errors = measured_cards(*zip(*cards))
    assert errors == [None] * 4 and list(batch.lengths) == [120, 202, 333, 90]
    x, f = prepare_cards(batch, points=150)
    flags = card_qualities(batch, 5.0)
    for i, (position, load, time) in enumerate(cards):
        alone_x, alone_f = prepare_card(position, load, time, points=150)
        assert np.allclose(x[i], alone_x, atol=1e-9) and np.allclose(f[i], alone_f, atol=1e-6)
        assert flags[i] == card_quality(position, load, 5.0)
    assert flags[3] == ["few_points", "load_offset_suspected"]


def test_errors_are_per_card_and_units_convert():
    good_x, good_f = POSITION / 0.0254, LOAD / 4.4482216152605  # inches and pounds-force
    positions = [good_x, good_x[:30], np.where(TAU == TAU[5], np.nan, good_x), good_x, good_x]
    loads = [good_f, good_f[:30], good_f, good_f[:-1], good_f]
    batch, errors = measured_cards(positions, loads, None, 0.0254, 4.4482216152605)
    assert [e and e.field for e in errors] == [None, "position", "position[5]", "load", None]
    assert list(batch.lengths) == [N, N]
    x, f, _ = batch.card(1)
    assert np.allclose(x, POSITION) and np.allclose(f, LOAD)


def test_each_card_has_its_own_units():
    inches, pounds = 0.0254, 4.4482216152605
    batch, errors = measured_cards([POSITION, POSITION / inches, POSITION[:120]], [LOAD, LOAD / pounds, LOAD[:120]],
                                   None, np.array([1.0, inches, 1.0]), np.array([1.0, pounds, 1.0]))
    assert errors == [None] * 3
    first, second, third = (batch.card(i) for i in range(3))
    assert np.allclose(second[0], first[0]) and np.allclose(second[1], first[1])
    assert third[0].size == 120


def test_a_batch_of_only_unusable_cards():
    batch, errors = measured_cards([POSITION[:10], np.ones(N)], [LOAD[:10], LOAD])
    assert [e.field for e in errors] == ["position", "position"] and len(batch) == 0
