import json
from pathlib import Path

import numpy as np
import pytest

from rodpump.cards import (CardError, card_area, card_qualities, card_quality, direct_normalise, measured_cards,
                           prepare_card, prepare_cards, relative_normalise, validate_card)
from rodpump.conditions import CONDITION_IDS
from rodpump.dataset import measure
from rodpump.solver import simulate_conditions
from tests.conftest import load_example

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
        (POSITION * 1e4, LOAD, None, "position"),  # mm sent as m, twice over
        (np.r_[POSITION[:-1], POSITION.max() + 0.01], LOAD, None, f"position[{N - 1}]"),  # a spike at either end
        (np.r_[POSITION.max() + 0.01, POSITION[1:]], LOAD, None, "position[0]"),
        (POSITION, LOAD, np.r_[0.0, np.ones(N - 1)], "time[2]"),
        (POSITION, LOAD, np.arange(N - 1.0), "time"),
        (POSITION, LOAD, np.arange(N) * 60.0, "time"),  # a 12 s stroke in milliseconds, taken as seconds
        (POSITION, LOAD, np.arange(N) * 1e300, "time"),
        (POSITION, LOAD, np.arange(N) * 1e-300, "time"),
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
    assert "load_offset_suspected" not in card_quality(POSITION, LOAD - 25e3, 5.0)  # 1/8 of its range below 0


def test_a_stuck_plunger_dipping_below_zero_is_no_offset(well_1):
    """The simulator's severe stuck plunger and plunger out of the barrel put the rods in
    compression at the surface (a tenth of the card's range below zero): their cards are what
    they are, not offset, and are diagnosed (rodpump.cards.MISFIT_FLAGS); an offset of a third of
    the range is one."""
    r = simulate_conditions(well_1, ["pump_sticking", "plunger_out_of_barrel"], 0.9, points=300)
    static_max = well_1.buoyant_rod_weight + well_1.fluid_load
    assert np.all(r.load.min(axis=1) < 0)
    for x, f in zip(r.position, r.load):
        assert "load_offset_suspected" not in card_quality(x, f, well_1.stroke_length, static_max)
        assert "load_offset_suspected" in card_quality(x, f - 0.3 * np.ptp(f), well_1.stroke_length, static_max)
    assert "not_closed" in card_quality(POSITION[:120], LOAD[:120], 5.0)
    # a 12 s stroke by its sample times: as the well's 12 s, or 20 % slower than its 10 s
    timed = np.arange(N) * 12.0 / N
    assert card_quality(POSITION, LOAD, 5.0, time=timed, period=12.0) == []
    assert card_quality(POSITION, LOAD, 5.0, time=timed, period=13.5) == []  # within 15 %
    assert card_quality(POSITION, LOAD, 5.0, time=timed, period=10.0) == ["rate_mismatch"]
    assert card_quality(POSITION, LOAD, 5.0, period=10.0) == []  # no times: nothing to compare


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


# ---------------------------------------------------------------------------------------------
# Intake checks that real card streams need: each on real cards (the Chinese field's development
# cards, the US well 6679658) and on simulated ones

FIELD = Path(__file__).resolve().parents[2] / "data" / "field"
INCH, POUND = 0.0254, 4.4482216152605
NEW_FLAGS = {"padded", "reversed", "position_inverted", "counter_clockwise", "load_scale_suspected"}


@pytest.fixture(scope="module")
def field_cards():
    """The development cards in SI: (index, label, position [m], load [N])."""
    lines = (FIELD / "oilfield_cards_dev.jsonl").read_text().splitlines()
    return [(c["index"], c["label"], np.array(c["position_m"]), 1e3 * np.array(c["load_kn"]))
            for c in map(json.loads, lines)]


def _field_card(cards, label, length=200):
    return next((x, f) for _, lab, x, f in cards if lab == label and x.size == length)


@pytest.fixture(scope="module")
def simulated_wells():
    """Cards of all 16 conditions (400 samples from bottom dead centre) of two wells: the seed's
    well 1# (belt unit, carbon fibre over steel) and the RP 11L example (beam unit, steel)."""
    wells = [load_example("seed_well_01"), load_example("rp11l_example")]
    return [(well, simulate_conditions(well, CONDITION_IDS, 0.5, seed=2, points=400)) for well in wells]


@pytest.fixture(scope="module")
def simulated(simulated_wells):
    """A normal card of seed well 1# and its well."""
    well, r = simulated_wells[0]
    return r.position[0], r.load[0], well


def _static_max(well):
    return well.buoyant_rod_weight + well.fluid_load


def _checked(position, load, time=None, **well):
    """One card through the intake: (the card as put right, its flags)."""
    cards, (error,) = measured_cards([position], [load], [time])
    assert error is None
    return cards, card_qualities(cards, **well)[0]


def test_padded_cards_are_trimmed(field_cards, simulated):
    x, f = _field_card(field_cards, "PUMP_DOWN_BANG", 250)  # 200 samples padded with 50 (0, 0)
    assert np.all(x[200:] == 0) and np.all(f[200:] == 0)
    cards, flags = _checked(x, f)
    assert flags == ["padded"] and list(cards.lengths) == [200]
    assert np.array_equal(cards.position, x[:200]) and np.array_equal(cards.load, f[:200])
    x, f, _ = simulated
    padded_x, padded_f = np.r_[np.zeros(3), x, np.zeros(60)], np.r_[np.zeros(3), f, np.zeros(60)]
    times = np.arange(padded_x.size) * 0.02
    cards, flags = _checked(padded_x, padded_f, times)
    assert flags == ["padded"] and np.array_equal(cards.load, f) and np.array_equal(cards.time[0], times[3:403])
    # the features see the stroke alone
    px, pf = prepare_cards(cards)
    alone_x, alone_f = prepare_card(x, f, times[3:403])
    assert np.allclose(px[0], alone_x) and np.allclose(pf[0], alone_f)
    # a card padded to fewer than 40 real points is refused
    with pytest.raises(CardError, match="padding"):
        validate_card(np.r_[x[::20], np.zeros(40)], np.r_[f[::20], np.zeros(40)])


def test_a_spike_in_the_position_is_refused_and_named(field_cards, simulated):
    """No polished rod jumps a third of its stroke between two samples: such a sample is a spike,
    and a spike at either end of a card leaves it no downstroke for its features to describe. The
    error names it, on a real card and a simulated one; the real cards as they come, the garbled
    ones among them, all pass."""
    x, f = _field_card(field_cards, "REGULAR_WORK", 200)
    for position, load in ((x, f), simulated[:2]):
        for spike in (0, position.size // 3, position.size - 1):
            spiked = position.copy()
            # to the far side of the stroke from where the card is at that sample
            low = position[spike] < np.median(position)
            spiked[spike] = position.max() + 0.01 * np.ptp(position) if low else position.min() - 0.01 * np.ptp(position)
            error = measured_cards([spiked], [load])[1][0]
            assert error is not None and error.field == f"position[{spike}]"
    assert not any(measured_cards([c[2] for c in field_cards], [c[3] for c in field_cards])[1])


def test_a_card_padded_down_to_one_sample_last_in_a_batch_is_refused_alone():
    """The jump check reads each sample's neighbours within its own card: a card of one real
    sample, last in the batch, has none past the end to read."""
    lone_x, lone_f = np.r_[np.zeros(45), 3.0], np.r_[np.zeros(45), 5e4]
    _, errors = measured_cards([POSITION, lone_x], [LOAD, lone_f])
    assert errors[0] is None and "padding" in str(errors[1])


def test_a_card_without_an_upstroke_is_refused():
    """A position that falls over all but a few of its samples and rises back in steps short of a
    spike is no pumping stroke: its features would have no upstroke to describe."""
    n = 400
    falling = np.r_[0.0, 1.25, 2.5, 3.75, np.linspace(5.0, 0.02, n - 4)]
    load = 40e3 + 20e3 * np.sin(2 * np.pi * np.arange(n) / n)
    error = measured_cards([falling], [load])[1][0]
    assert error is not None and error.field == "position" and "not one pumping stroke" in str(error)


def test_real_zero_samples_are_not_padding(field_cards):
    """A heavy-oil card unloads to zero and a parted rod's hangs at zero: they reach bottom dead
    centre at (0, 0) as real samples, which stay."""
    for index in (278, 301, 320, 590):
        x, f = next((x, f) for i, _, x, f in field_cards if i == index)
        assert (x[-1], f[-1]) == (0, 0)
        cards, flags = _checked(x, f)
        assert "padded" not in flags and cards.lengths[0] == x.size


def test_reversed_cards_are_put_in_time_order(simulated):
    well = json.loads((FIELD / "well_6679658.json").read_text())
    x, f = INCH * np.array(well["cardData"]["Position"]), POUND * np.array(well["cardData"]["Load"])
    assert card_area(x, f) < 0  # the vendor stores it backwards
    cards, flags = _checked(x, f)
    assert flags == ["reversed"]
    assert np.array_equal(cards.position, x[::-1]) and np.array_equal(cards.load, f[::-1])
    assert cards.signed_area()[0] > 0.5 * np.ptp(x) * np.ptp(f)
    x, f, _ = simulated
    cards, flags = _checked(x[::-1], f[::-1])
    assert flags == ["reversed"] and np.array_equal(cards.load, f)
    # sample times are the order: a timed card is never reversed, only flagged
    times = np.arange(x.size) * 0.02
    cards, flags = _checked(x[::-1], f[::-1], times)
    assert flags == ["counter_clockwise"] and np.array_equal(cards.load, f[::-1])


@pytest.mark.parametrize("label", ["ROD_BROKEN", "OIL_TO_DENSE", "DOUBLE_VALVE_LEAKAGE"])
def test_near_line_cards_are_not_reversed(field_cards, label):
    """Cards that enclose next to nothing (a parted rod, heavy oil's figure-eights, leaking valves)
    keep their order however their loop turns."""
    for _, lab, x, f in field_cards:
        if lab == label:
            assert "reversed" not in _checked(x, f)[1]


def test_inverted_position_is_negated(field_cards, simulated):
    for x, f in (_field_card(field_cards, "REGULAR_WORK"), simulated[:2]):
        cards, flags = _checked(-x, f)
        assert flags == ["position_inverted"] and np.array_equal(cards.position, x)
        # measured from the top of the stroke (x - S) it runs clockwise: right as it is
        cards, flags = _checked(x - x.max(), f)
        assert not NEW_FLAGS & set(flags)
        assert np.allclose(prepare_cards(cards)[0], prepare_card(x, f)[0])


def test_wrong_load_unit_and_offset_against_the_well(field_cards, simulated):
    # the field's wells are not known: a well of about the same static loads (F_smax 51 kN) stands in
    x, f = _field_card(field_cards, "REGULAR_WORK")
    field_well = load_example("seed_well_21")
    sim_x, sim_f, sim_well = simulated
    for x, f, well in ((x, f, field_well), (sim_x, sim_f, sim_well)):
        known = {"stroke_length": np.ptp(x), "static_load_max": _static_max(well)}
        assert not NEW_FLAGS & set(_checked(x, f, **known)[1])
        assert "load_offset_suspected" not in _checked(x, f, **known)[1]
        assert "load_scale_suspected" in _checked(x, f / 1e3, **known)[1]  # kN sent as N
        assert "load_scale_suspected" in _checked(x, f * 9.80665, **known)[1]  # N sent as kgf
        offset = _checked(x, f + 300e3, **known)[1]
        assert "load_offset_suspected" in offset and "load_scale_suspected" not in offset
        # no well to compare with: nothing to flag
        assert _checked(x, f / 1e3)[1] == [] and _checked(x, f + 300e3)[1] == []


def test_the_development_cards_flags(field_cards):
    """Over all 596 development cards: every card padded with 50 (0, 0) samples is trimmed, none
    other; none is reversed or has its position inverted (the field stores them in time order)."""
    batch, errors = measured_cards([x for *_, x, _ in field_cards], [f for *_, f in field_cards])
    assert errors == [None] * len(field_cards)
    flags = card_qualities(batch)
    padded = {i for (i, _, x, f), q in zip(field_cards, flags) if "padded" in q}
    assert padded == {i for i, _, x, f in field_cards if x.size == 250 and not np.any(x[200:]) and not np.any(f[200:])}
    assert len(padded) == 68
    assert sum(bool({"reversed", "position_inverted", "counter_clockwise"} & set(q)) for q in flags) == 0
    assert all(not NEW_FLAGS & set(q) for (_, label, *_), q in zip(field_cards, flags) if label == "REGULAR_WORK")


def test_simulated_forward_cards_raise_no_new_flag(simulated_wells):
    """The false-positive guard: forward cards of all 16 conditions, as they are and as a
    controller reports them (noise, ripple, random start, partial strokes), against their well."""
    for seed, (well, r) in enumerate(simulated_wells):
        positions, loads = measure(r.position, r.load, well.fluid_load, _static_max(well), np.random.default_rng(seed))
        batch, errors = measured_cards([*r.position, *positions], [*r.load, *loads])
        assert errors == [None] * 2 * len(CONDITION_IDS)
        flags = card_qualities(batch, well.stroke_length, _static_max(well))
        for cid, q in zip(2 * CONDITION_IDS, flags):
            assert not NEW_FLAGS & set(q), (cid, q)
