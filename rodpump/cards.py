"""Card checks and measurable card quantities.

A card is one stroke of polished-rod (or pump) position [m] and load [N] in time order, as
arrays of shape (..., n); functions on such arrays vectorise over leading batch axes. Measured
cards come with any number of points, so the checks and preparation of measured cards take a
batch of them end to end (:class:`MeasuredCards`), one card or many.

Real card streams carry mistakes that a card's own samples reveal: (0, 0) padding, samples in
reverse time order, a position of the wrong sign. :func:`measured_cards` puts these right at
intake, before anything else sees the card, and records what it did (``corrections``), so
that the card stored, prepared and fed to the features is the stroke as it happened.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from itertools import chain

import numpy as np


def card_area(position: np.ndarray, load: np.ndarray) -> np.ndarray:
    """Enclosed area of the closed card, the work per stroke [J] (shoelace formula; positive
    when the card runs clockwise in the position-load plane, as a pumping card does)."""
    x = np.asarray(position, dtype=float)
    y = np.asarray(load, dtype=float)
    x1, y1 = np.roll(x, -1, axis=-1), np.roll(y, -1, axis=-1)
    return 0.5 * np.sum(y * x1 - x * y1, axis=-1)


def step_length(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Length of steps (dx, dy) in the card's plane [units of dx, dy]: sqrt(dx^2 + dy^2).
    np.hypot's guard against overflow is needless at card scales and costs five times as much,
    which shows on the intake's hot path."""
    return np.sqrt(dx * dx + dy * dy)


def interp_rows(query: np.ndarray, grid: np.ndarray, grid_rows: np.ndarray, *values: np.ndarray) -> list[np.ndarray]:
    """np.interp row by row, in one call per value array: ``query`` (B, P) in [0, 1], row i
    interpolated on the points of ``grid`` (N,) whose ``grid_rows`` (N,) is i (increasing over
    [0, 1] within each row) with ``values`` (N,) each. The rows are shifted 2 apart so that they
    never overlap; one call for all rows is what makes short rows cheap."""
    rows = query.shape[0]
    shifted_grid = grid + 2.0 * grid_rows
    shifted_query = (query + 2.0 * np.arange(rows)[:, None]).ravel()
    return [np.interp(shifted_query, shifted_grid, v).reshape(query.shape) for v in values]


def upstroke_mask(position: np.ndarray) -> np.ndarray:
    """True for the samples of a card (starting at bottom dead centre) before the top dead centre."""
    position = np.asarray(position, dtype=float)
    top = np.argmax(position, axis=-1)
    index = np.arange(position.shape[-1])
    return index <= np.expand_dims(top, -1)


def high_frequency_content(load: np.ndarray) -> np.ndarray:
    """RMS of the load's second difference over the load range [-]: burrs and impulses raise it,
    smooth stress-wave ripples hardly do."""
    load = np.asarray(load, dtype=float)
    second = np.diff(np.concatenate([load[..., -1:], load, load[..., :1]], axis=-1), n=2, axis=-1)
    span = np.ptp(load, axis=-1)
    return np.sqrt(np.mean(second**2, axis=-1)) / np.maximum(span, 1e-9)


# ---------------------------------------------------------------------------------------------
# Checks and preparation of measured cards

MIN_POINTS = 40
MAX_POINTS = 5000
MAX_LOAD = 2.0e6  # [N] about 450,000 lbf: beyond any pumping unit's structure rating
MAX_STROKE = 20.0  # [m] twice the longest long-stroke unit's (about 10 m): a wider position is another unit
#: [s] the shortest and longest stroke that sample times may span: 60 to 0.2 strokes a minute,
#: beyond the 1 to 20 that rod pumps run at; outside it the times are in another unit
STROKE_PERIOD = (1.0, 300.0)
#: A sample farther than this share of its card's stroke from both its neighbours (from the one
#: at either end of a card) is a spike: no polished rod jumps there and back (the development
#: field's cards: at most 0.03 of the stroke). A step is not a spike: four garbled heavy-oil cards
#: of the development set step by 0.6 of their stroke once, and are diagnosed as they come.
MAX_POSITION_JUMP = 1 / 3
#: Share of a card's samples from its lowest position to its highest (its upstroke), or back, that
#: no pumping stroke goes below: a unit rises and falls over about half a stroke each (the
#: development field's cards: 0.44 to 0.56, the garbled ones 0.9). A card without one of its
#: halves has no downstroke (or upstroke) for its features to describe.
MIN_STROKE_HALF = 0.02
#: A loop that encloses this share of its bounding box running counter-clockwise runs backwards
#: in time. Forward field cards enclose 0.26-0.9 of it clockwise, their figure-eights (heavy oil,
#: valves that barely open) and near-lines (parted rods, failed valves) a few hundredths either
#: way: those are left as they come.
REVERSED_AREA = 0.25


class CardError(ValueError):
    """A card that cannot be diagnosed; ``field`` names the offending input."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


@dataclass(frozen=True)
class MeasuredCards:
    """A batch of measured cards of any lengths, stored end to end: ``position`` [m] and
    ``load`` [N] of shape (N,), card ``i`` being the ``lengths[i]`` samples from ``starts[i]``;
    ``time`` [s] per card (an array, or None for a card sampled at a fixed rate);
    ``corrections``: what :func:`measured_cards` put right, a quality flag's name to one bool
    per card (empty for cards that did not come through it).

    Controllers report anything from 100 to a few thousand points per card; holding a batch end
    to end lets every check run as a handful of numpy calls for the whole batch, where per-card
    calls on 200-point arrays would be all overhead.
    """

    position: np.ndarray
    load: np.ndarray
    lengths: np.ndarray
    time: tuple[np.ndarray | None, ...]
    corrections: dict[str, np.ndarray] = field(default_factory=dict, compare=False)

    @classmethod
    def from_arrays(cls, positions, loads, times=None) -> MeasuredCards:
        """Cards given one array each (unchecked: see :func:`measured_cards`)."""
        positions = [np.asarray(x, dtype=float) for x in positions]
        times = (None,) * len(positions) if times is None else tuple(
            None if t is None else np.asarray(t, dtype=float) for t in times)
        return cls(np.concatenate(positions), np.concatenate([np.asarray(f, dtype=float) for f in loads]),
                   np.array([x.size for x in positions]), times)

    @cached_property
    def starts(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(int)

    def __len__(self) -> int:
        return len(self.lengths)

    def segment_min(self, values: np.ndarray) -> np.ndarray:
        return np.minimum.reduceat(values, self.starts)

    def segment_max(self, values: np.ndarray) -> np.ndarray:
        return np.maximum.reduceat(values, self.starts)

    def segment_span(self, values: np.ndarray) -> np.ndarray:
        """Largest minus smallest value of each card."""
        return self.segment_max(values) - self.segment_min(values)

    @cached_property
    def position_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Each card's smallest and largest position [m]. Cached: the checks, the preparation
        and the quality flags of a batch all need them, and each is a pass over the samples."""
        return self.segment_min(self.position), self.segment_max(self.position)

    @cached_property
    def load_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Each card's smallest and largest load [N] (cached, as :attr:`position_bounds`)."""
        return self.segment_min(self.load), self.segment_max(self.load)

    def segment_argmin(self, values: np.ndarray, lowest: np.ndarray | None = None) -> np.ndarray:
        """Index within each card of its first smallest value (``lowest``: each card's smallest
        value, when already known)."""
        starts = self.starts
        lowest = np.repeat(self.segment_min(values) if lowest is None else lowest, self.lengths)
        index = np.arange(values.size)
        return np.minimum.reduceat(np.where(values == lowest, index, values.size), starts) - starts

    def signed_area(self) -> np.ndarray:
        """Each card's :func:`card_area` [J] (positive clockwise), closing each loop on itself."""
        x, f, starts = self.position, self.load, self.starts
        last = starts + self.lengths - 1
        # the shoelace terms of all steps of the batch end to end; each card's sum takes in the
        # step from its last sample to the next card's first, which is swapped for its closing one
        terms = f[:-1] * x[1:] - x[:-1] * f[1:]
        area = np.add.reduceat(terms, np.minimum(starts, terms.size - 1)) if terms.size else np.zeros(1)
        area[:-1] -= terms[last[:-1]]
        area += f[last] * x[starts] - x[last] * f[starts]
        return 0.5 * area

    def card(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        start = int(self.starts[i])
        stop = start + int(self.lengths[i])
        return self.position[start:stop], self.load[start:stop], self.time[i]


def _flat(values, cards: list[int], count: int) -> np.ndarray:
    if not cards:
        return np.empty(0)
    return np.fromiter(chain.from_iterable(values[i] for i in cards), dtype=float, count=count)


def measured_cards(positions, loads, times=None, position_factor=1.0, load_factor=1.0
                   ) -> tuple[MeasuredCards, list[CardError | None]]:
    """Check a batch of measured cards, put right what a card's own samples show to be wrong,
    and gather the usable ones end to end.

    ``positions``, ``loads`` (and ``times`` [s], per card an array or None): one sequence of
    numbers per card, in the units whose SI factors ``position_factor`` [m per unit] and
    ``load_factor`` [N per unit] give (scalars, or one per card). Returns the usable cards in SI
    units, in input order, and per input card None or the :class:`CardError` of the first check
    it fails: lengths that differ, fewer than 40 or more than 5,000 points (also once its
    padding is removed), NaN or infinite values, a constant position, sample times that do not
    increase, absurd loads.

    What is put right, in this order, each recorded in the cards' ``corrections`` under its
    quality flag (see :func:`_without_padding` and :func:`_oriented` for the reasoning):
    ``padded`` (leading or trailing (0, 0) samples removed), ``position_inverted`` (position
    negated), ``reversed`` (samples put back in time order); ``counter_clockwise`` flags a
    card whose sample times say it runs forward though its loop runs backwards.
    """
    count = len(positions)
    times = [None] * count if times is None else list(times)
    errors: list[CardError | None] = [None] * count
    for i in range(count):
        n, m = len(positions[i]), len(loads[i])
        if getattr(positions[i], "ndim", 1) != 1 or getattr(loads[i], "ndim", 1) != 1:
            errors[i] = CardError("position", "position and load must be flat lists of numbers")
        elif m != n:
            errors[i] = CardError("load", f"has {m} points but position has {n}")
        elif not MIN_POINTS <= n <= MAX_POINTS:
            errors[i] = CardError("position", f"has {n} points; a card needs {MIN_POINTS} to {MAX_POINTS}")
        elif times[i] is not None and len(times[i]) != n:
            errors[i] = CardError("time", f"has {len(times[i])} points but position has {n}")
    sized = [i for i in range(count) if errors[i] is None]
    lengths = np.array([len(positions[i]) for i in sized], dtype=int)
    total = int(lengths.sum())
    position = _flat(positions, sized, total) * _per_sample(position_factor, sized, lengths)
    load = _flat(loads, sized, total) * _per_sample(load_factor, sized, lengths)
    cards = MeasuredCards(position, load, lengths, tuple(None if times[i] is None else np.asarray(times[i], float)
                                                         for i in sized))
    cards, padded = _without_padding(cards)
    if sized:
        (low_x, high_x), (low_f, high_f) = cards.position_bounds, cards.load_bounds
        # each card's largest |value|, from its bounds; NaN and inf carry into the bounds, so a card
        # is non-finite exactly when this is (no pass over the samples for that)
        largest_x = np.maximum(high_x, -low_x)
        largest_f = np.maximum(high_f, -low_f)
        bad_position = ~np.isfinite(largest_x)
        bad_load = ~np.isfinite(largest_f)
        # a span over NaNs is NaN and fails no comparison below; those cards are already flagged
        span_x, span_f = high_x - low_x, high_f - low_f
        constant_x = span_x <= 1e-6 * np.maximum(1.0, largest_x)
        constant_f = span_f <= 0
        absurd = largest_f > MAX_LOAD
        too_long = span_x > MAX_STROKE
        jumps = _position_jumps(cards)
        spiked = cards.segment_max(jumps) > MAX_POSITION_JUMP * span_x
        # each card's share of samples from its lowest position to its highest, cyclically
        rise = ((cards.segment_argmin(-cards.position, -high_x) - cards.segment_argmin(cards.position, low_x))
                % cards.lengths) / cards.lengths
        one_sided = (rise < MIN_STROKE_HALF) | (rise > 1 - MIN_STROKE_HALF)
        short = cards.lengths < MIN_POINTS  # only a padded card can be, once its padding is off
        timed = np.array([t is not None for t in cards.time])
        # the checks of the cards that fail one (or have sample times), in order
        for k in np.flatnonzero(bad_position | bad_load | constant_x | constant_f | absurd | too_long | spiked
                                | one_sided | short | timed):
            i = sized[k]
            x, f, t = cards.card(k)
            if short[k]:
                errors[i] = CardError("position", f"has {x.size} points once its (0, 0) padding is removed; "
                                      f"a card needs {MIN_POINTS} to {MAX_POINTS}")
            elif bad_position[k]:
                errors[i] = CardError(f"position[{np.flatnonzero(~np.isfinite(x))[0]}]", "is not a finite number")
            elif bad_load[k]:
                errors[i] = CardError(f"load[{np.flatnonzero(~np.isfinite(f))[0]}]", "is not a finite number")
            elif constant_x[k]:
                errors[i] = CardError("position", "is constant: the polished rod does not move")
            elif constant_f[k]:
                errors[i] = CardError("load", "is constant")
            elif absurd[k]:
                errors[i] = CardError("load", f"exceeds {MAX_LOAD / 1e3:.0f} kN: check the load unit")
            elif too_long[k]:
                errors[i] = CardError("position", f"spans {span_x[k]:.4g} m, beyond any pumping unit's stroke "
                                      f"({MAX_STROKE:.0f} m): check the position unit")
            elif spiked[k]:
                spike = int(np.argmax(jumps[cards.starts[k]:cards.starts[k] + cards.lengths[k]]))
                errors[i] = CardError(f"position[{spike}]", "lies more than a third of the stroke from both samples "
                                      "next to it: a spike, not the polished rod's motion")
            elif one_sided[k]:
                errors[i] = CardError("position", f"rises from its lowest to its highest value in "
                                      f"{round(rise[k] * x.size)} of its {x.size} samples: not one pumping stroke, "
                                      "which rises over about half its samples and falls over the rest")
            elif t is not None:
                errors[i] = _time_error(t)
    usable = np.array([errors[i] is None for i in sized], dtype=bool)
    if not usable.all():
        keep = np.repeat(usable, cards.lengths)
        cards = MeasuredCards(cards.position[keep], cards.load[keep], cards.lengths[usable],
                              tuple(t for t, ok in zip(cards.time, usable) if ok))
        padded = padded[usable]
    return _oriented(cards, padded), errors


def _without_padding(cards: MeasuredCards) -> tuple[MeasuredCards, np.ndarray]:
    """The cards without the runs of exact (0, 0) samples that some controllers pad a short card
    with (a tenth of a Chinese field's cards are 200 points padded to 250), and per card whether
    it was trimmed. A run at either end counts as padding only where the real samples next to
    it carry a tenth of the card's peak load or more: no polished rod drops from that to exactly
    zero load and position from one sample to the next, while a card whose load does fall to
    zero (a heavy-oil card's unloaded stretch, a parted rod) reaches bottom dead centre at zero
    load with real (0, 0) samples, which are kept."""
    trimmed = np.zeros(len(cards), dtype=bool)
    if not len(cards):
        return cards, trimmed
    x, f, starts, n = cards.position, cards.load, cards.starts, cards.lengths
    ends = starts + n - 1
    # only a card that starts or ends on (0, 0) can be padded: a look at two samples per card, and
    # a closer one at those (rare: a tenth of the cards where a controller pads)
    candidates = np.flatnonzero(((x[starts] == 0) & (f[starts] == 0)) | ((x[ends] == 0) & (f[ends] == 0)))
    first, last = starts.copy(), ends.copy()  # each card's first and last real sample
    for k in candidates.tolist():
        card = slice(starts[k], ends[k] + 1)
        real = np.flatnonzero((x[card] != 0) | (f[card] != 0))
        if real.size:  # a card of nothing but zeros is left to the checks
            a, b = starts[k] + real[0], starts[k] + real[-1]
            # NaN loads fail the comparison: such a card is not trimmed, and fails its check as it is
            if min(f[a], f[b]) >= 0.1 * f[card].max():
                trimmed[k], first[k], last[k] = True, a, b
    if not trimmed.any():
        return cards, trimmed
    keep = np.ones(x.size, dtype=bool)
    for k in np.flatnonzero(trimmed).tolist():
        keep[starts[k]:first[k]] = False
        keep[last[k] + 1:ends[k] + 1] = False
    time = tuple(t if t is None or not cut else t[a - s:b - s + 1]
                 for t, cut, a, b, s in zip(cards.time, trimmed, first, last, starts))
    return MeasuredCards(x[keep], f[keep], np.where(trimmed, last - first + 1, n), time), trimmed


def _oriented(cards: MeasuredCards, padded: np.ndarray) -> MeasuredCards:
    """The cards with their position's sign and their time order put right, and ``padded`` and
    what was put right here as their ``corrections``.

    A surface card runs clockwise in the (position, load) plane when time runs forward: the
    rods take the fluid load on the upstroke and give it back on the downstroke, so the upper
    line is the upstroke's. A counter-clockwise loop (enclosing more than
    :data:`REVERSED_AREA` of its bounding box) has one of two mirrors applied to it, which the
    loop alone cannot tell apart: its samples are in reverse time order, or its position has
    the wrong sign (-x: the rod's travel from bottom dead centre counted downwards). The values tell:
    a position at or below zero with its top at zero (within 5 % of the stroke) is a negated
    one, and negating it restores the clockwise loop (``position_inverted``); any other
    counter-clockwise card is reversed (``reversed``). A card at or below zero that runs
    clockwise is a position measured from the top of the stroke (x - S): right as it is, and
    :func:`prepare_cards` shifts it to the bottom. Sample times, where given, are the order:
    such a card is never reversed, only flagged (``counter_clockwise``: a load or position
    channel in an unexpected convention). What stays ambiguous: a negated position in reverse
    time order runs clockwise and reads as measured from the top; and a position measured
    downwards from the top (S - x, positive) reads as a reversed card. Both come out as the
    card's mirror image, right only with sample times or the controller's convention.
    """
    timed = np.array([t is not None for t in cards.time], dtype=bool)
    if not len(cards):
        none = np.zeros(0, dtype=bool)
        return MeasuredCards(cards.position, cards.load, cards.lengths, cards.time,
                             {"padded": none, "position_inverted": none, "reversed": none,
                              "counter_clockwise": none})
    (low_x, high_x), (low_f, high_f) = cards.position_bounds, cards.load_bounds
    span_x = high_x - low_x
    backwards = cards.signed_area() < -REVERSED_AREA * span_x * (high_f - low_f)
    below = np.abs(high_x) <= 0.05 * span_x
    inverted = backwards & below
    reversed_ = backwards & ~below & ~timed
    x, f = cards.position, cards.load
    if inverted.any():
        x = np.where(np.repeat(inverted, cards.lengths), -x, x)
    if reversed_.any():
        starts, n = cards.starts, cards.lengths
        order = np.arange(x.size)
        samples = np.repeat(reversed_, n)
        order[samples] = np.repeat(2 * starts + n - 1, n)[samples] - order[samples]
        x, f = x[order], f[order]
    corrections = {"padded": padded, "position_inverted": inverted, "reversed": reversed_,
                   "counter_clockwise": backwards & ~below & timed}
    out = MeasuredCards(x, f, cards.lengths, cards.time, corrections)
    # the bounds are known already (a negated card's are its old ones negated and swapped): the
    # checks took them, and the preparation and the flags need them again
    out.__dict__.update(starts=cards.starts, load_bounds=cards.load_bounds,
                        position_bounds=(np.where(inverted, -high_x, low_x), np.where(inverted, -low_x, high_x)))
    return out


def _per_sample(factor, cards: list[int], lengths: np.ndarray):
    """A unit factor (scalar, or one per input card) for each sample of the ``cards`` kept."""
    factor = np.asarray(factor, dtype=float)
    return factor if factor.ndim == 0 else np.repeat(factor[cards], lengths)


def _position_jumps(cards: MeasuredCards) -> np.ndarray:
    """How far each sample's position lies from the nearer of its neighbours in its card [m], end
    to end (at either end of a card, from the one next to it: a card need not close, a partial
    stroke): large only for a sample off both sides, a spike, not for a step."""
    x = cards.position
    if x.size < 2:
        return np.zeros(x.size)
    before, after = np.r_[x[:1], x[:-1]], np.r_[x[1:], x[-1:]]
    first, last = cards.starts, cards.starts + cards.lengths - 1
    # an end's only neighbour, on both sides (a card of one sample is its own)
    before[first], after[last] = x[np.minimum(first + 1, last)], x[np.maximum(last - 1, first)]
    return np.minimum(np.abs(x - before), np.abs(x - after))


def sampled_period(time: np.ndarray) -> float:
    """The stroke [s] that a card's increasing sample ``time`` [s] spans: its first to its last
    sample and one more step (the one back to the first sample of the next stroke)."""
    return float(time[-1] - time[0] + np.median(np.diff(time)))


def _time_error(time: np.ndarray) -> CardError | None:
    bad = np.flatnonzero(~np.isfinite(time))
    if bad.size:
        return CardError(f"time[{bad[0]}]", "is not a finite number")
    step = np.diff(time)
    if np.any(step <= 0):
        return CardError(f"time[{int(np.argmax(step <= 0)) + 1}]", "sample times must increase")
    period = sampled_period(time)
    if not STROKE_PERIOD[0] <= period <= STROKE_PERIOD[1]:
        return CardError("time", f"spans a stroke of {period:.4g} s; a pumping stroke takes {STROKE_PERIOD[0]:.0f} to "
                         f"{STROKE_PERIOD[1]:.0f} s: check that the times are in seconds")
    return None


def validate_card(position, load, time=None) -> None:
    """Raise the :class:`CardError` :func:`measured_cards` finds for one card ``position`` [m],
    ``load`` [N], ``time`` [s]."""
    error = measured_cards([np.asarray(position, float)], [np.asarray(load, float)],
                           [None if time is None else np.asarray(time, float)])[1][0]
    if error is not None:
        raise error


def _without_closing_point(cards: MeasuredCards) -> MeasuredCards:
    """Drop a repeated first point at the end (many controllers close the loop that way)."""
    starts = cards.starts
    last = starts + cards.lengths - 1
    x, f = cards.position, cards.load
    (low_x, high_x), (low_f, high_f) = cards.position_bounds, cards.load_bounds
    span_x = np.maximum(high_x - low_x, 1e-12)
    span_f = np.maximum(high_f - low_f, 1e-12)
    closing = (np.abs(x[last] - x[starts]) < 1e-6 * span_x) & (np.abs(f[last] - f[starts]) < 1e-6 * span_f)
    if not closing.any():
        return cards
    keep = np.ones(x.size, dtype=bool)
    keep[last[closing]] = False
    time = tuple(t if t is None or not c else t[:-1] for t, c in zip(cards.time, closing))
    return MeasuredCards(x[keep], f[keep], cards.lengths - closing, time)


def prepare_cards(cards: MeasuredCards, points: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Measured cards made ready for features: closed loops without a repeated point, resampled
    to ``points`` samples at equal time steps (by the sample times when given, else taking the
    samples as equally spaced in time), rotated to start at bottom dead centre (lowest position)
    and shifted so that position 0 is the bottom. Returns (position [m], load [N]), (B, points)."""
    cards = _without_closing_point(cards)
    n, starts = cards.lengths, cards.starts
    rows = len(cards)
    # phase of each sample within its stroke, 0 <= phase < 1
    phase = (np.arange(cards.position.size) - np.repeat(starts, n)) / np.repeat(n, n)
    for i, t in enumerate(cards.time):
        if t is not None:
            phase[starts[i]:starts[i] + n[i]] = (t - t[0]) / sampled_period(t)
    start = phase[starts + cards.segment_argmin(cards.position, cards.position_bounds[0])]
    target = start[:, None] + np.arange(points) / points
    target -= target >= 1.0  # modulo 1, exactly (x - 1 is exact for 1 <= x < 2), without fmod's cost
    # periodic interpolation: each card's first sample repeated at phase 1, after its last one
    # (what np.insert(v, starts + n, first) gives, with the slots worked out once for all three)
    closing = starts + n + np.arange(rows)
    samples = np.ones(cards.position.size + rows, dtype=bool)
    samples[closing] = False

    def closed(values, first):
        out = np.empty(samples.size)
        out[closing] = first
        out[samples] = values
        return out

    x, f = interp_rows(target, closed(phase, 1.0), np.repeat(np.arange(rows), n + 1),
                       closed(cards.position, cards.position[starts]), closed(cards.load, cards.load[starts]))
    return x - x.min(axis=1, keepdims=True), f


def prepare_card(position, load, time=None, points: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """:func:`prepare_cards` of one card ``position`` [m], ``load`` [N], ``time`` [s]."""
    x, f = prepare_cards(MeasuredCards.from_arrays([position], [load], [time]), points)
    return x[0], f[0]


def direct_normalise(position: np.ndarray, load: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Seed Eqs. 30-31: position and load each scaled to 0-1 by their own min and max (batched)."""
    return unit_normalise(position), unit_normalise(load)


def unit_normalise(values: np.ndarray) -> np.ndarray:
    """``values`` scaled to 0-1 by their own min and max along the last axis (Eqs. 30-31)."""
    v = np.asarray(values, dtype=float)
    low = v.min(axis=-1, keepdims=True)
    return (v - low) / np.maximum(v.max(axis=-1, keepdims=True) - low, 1e-12)


def relative_normalise(load: np.ndarray, static_load_min, fluid_load) -> np.ndarray:
    """Seed Eqs. 32-34: load relative to the well's static loads, F_r = (F - (F_smin - dF/2)) / 2dF
    with dF the fluid load [N] (Coulomb friction zero: vertical wells), then shifted into 0-1
    only where it leaves that range. ``static_load_min``, ``fluid_load`` [N], scalars or (B,)."""
    load = np.asarray(load, dtype=float)
    f_min = np.asarray(static_load_min, dtype=float)[..., None] if np.ndim(static_load_min) else static_load_min
    d_f = np.asarray(fluid_load, dtype=float)[..., None] if np.ndim(fluid_load) else fluid_load
    relative = (load - (f_min - 0.5 * d_f)) / (2 * d_f)
    low = relative.min(axis=-1, keepdims=True)
    high = relative.max(axis=-1, keepdims=True)
    # the shifts on the rows that need them only (most cards need none): np.where over the whole
    # batch computed both branches for every sample
    below, above = (low < 0)[..., 0], (high > 1)[..., 0]
    if below.any():
        relative[below] = relative[below] - low[below]
    if above.any():
        relative[above] = relative[above] - high[above] + 1
    return relative


#: Quality flags of a card that does not fit its well as registered (a stroke, a load level or a
#: load unit other than the well's): a model reads such a card against the wrong stroke or static
#: loads, so its answer is no diagnosis; the service answers it ``uncertain``.
MISFIT_FLAGS = ("stroke_mismatch", "load_offset_suspected", "load_scale_suspected")
#: Of those, the flags of loads absurd against the well's: such a card is no record of its
#: operation (a calibration leaves it out).
ABSURD_LOAD_FLAGS = ("load_offset_suspected", "load_scale_suspected")
#: How far below zero a card's lowest load may dip, as a share of its load range, before the
#: card is taken as offset (card_qualities).
NEGATIVE_LOAD_SHARE = 0.2


def card_qualities(cards: MeasuredCards, stroke_length: float | np.ndarray | None = None,
                   static_load_max: float | np.ndarray | None = None,
                   period: float | np.ndarray | None = None) -> list[list[str]]:
    """Flags for usable but suspicious cards: first what :func:`measured_cards` put right
    (``padded``, ``position_inverted``, ``reversed``, ``counter_clockwise``: see there), then
    ``few_points`` (< 100: a computed downhole card distorts), ``not_closed`` (end far from
    start), ``stroke_mismatch`` (more than 15 % off the well's stroke),
    ``load_offset_suspected`` (loads shifted: see below), ``load_scale_suspected`` (loads in
    another unit than declared), ``rate_mismatch`` (a card whose sample times span a stroke more
    than 15 % off the well's ``period``: the registered stroke rate is not the one pumped, and a
    model trained at it reads the card at another speed; retraining calibrates on the cards'
    own). ``stroke_length`` [m], ``static_load_max`` [N] (the well's F_smax = W_rf + Fo) and
    ``period`` [s]: the well's, one for all cards or one per card (None, 0 or NaN where none is
    known: such cards are not flagged by the checks that need them).

    The load checks against the well rest on what any pumping card does. On the downstroke the
    rods carry their buoyant weight less dynamics and friction, so a card's lowest load stays
    below F_smax (simulated cards of all 16 conditions: at most 0.98 F_smax), and its peak
    stays within 2.2 F_smax with a free plunger, 3.5 F_smax with a stuck one stretching the
    rods over the stroke. A card whose lowest load is above 1.5 F_smax or whose peak is above
    4 F_smax is off: by an offset if its span is one a pumping card can have (up to 1.5 F_smax),
    by a scale if its span grew with its level (N sent as lbf: x4.45, as kgf: x9.81). Too
    light: a peak under F_smax / 300 is kN sent as N (or klbf as N); a parted rod still hangs
    the rods above its break, 0.01 F_smax and more even parted in the string's top tenth.
    Smaller factors (lbf or kgf sent as N: / 4.45, / 9.81) are not flagged: such a card is
    what a rod parted part-way down draws. A minimum load below zero by more than
    :data:`NEGATIVE_LOAD_SHARE` of the card's load range is an offset whatever the well (the
    simulator's own stuck plungers and plungers out of the barrel dip to 0.13 of theirs: rods
    in compression at the surface, where a real clamp would lift off the carrier bar and read
    nothing)."""
    x, f, n = cards.position, cards.load, cards.lengths
    starts = cards.starts
    last = starts + n - 1
    (low_x, high_x), (low_f, high_f) = cards.position_bounds, cards.load_bounds
    span_x, span_f = high_x - low_x, high_f - low_f
    stroke = np.asarray(np.nan if stroke_length is None else stroke_length, dtype=float)
    stroke = np.where(stroke > 0, stroke, np.nan)  # None, 0 or NaN: none to compare with, never flagged
    static_max = np.asarray(np.nan if static_load_max is None else static_load_max, dtype=float)
    static_max = np.where(static_max > 0, static_max, np.nan)
    # a closed card's last point is about one step from its first (mean step of the unit square)
    steps = np.zeros(x.size)  # the step after each sample; none after the last one
    steps[:-1] = step_length((x[1:] - x[:-1]) / np.repeat(span_x, n)[:-1],
                             (f[1:] - f[:-1]) / np.repeat(span_f, n)[:-1])
    steps[last] = 0.0  # the step from one card to the next
    step = np.add.reduceat(steps, starts) / (n - 1)
    gap = step_length((x[last] - x[starts]) / span_x, (f[last] - f[starts]) / span_f)
    # NaN (a card of no known well) fails the comparisons: not flagged
    heavy = (low_f > 1.5 * static_max) | (high_f > 4 * static_max)
    scaled = (heavy & (span_f > 1.5 * static_max)) | (high_f < static_max / 300)
    registered = np.broadcast_to(np.asarray(np.nan if period is None else period, dtype=float), n.shape)
    pumped = np.array([np.nan if t is None else sampled_period(t) for t in cards.time]) \
        if any(t is not None for t in cards.time) else np.full(n.shape, np.nan)
    flags = {name: raised for name, raised in cards.corrections.items() if raised.any()}
    flags.update({
        "few_points": n < 100,
        "not_closed": gap > np.maximum(5 * step, 0.05),
        "stroke_mismatch": np.abs(span_x / stroke - 1) > 0.15,
        "load_offset_suspected": (low_f < -NEGATIVE_LOAD_SHARE * span_f) | (heavy & ~scaled),
        "load_scale_suspected": scaled,
        "rate_mismatch": np.abs(pumped / np.where(registered > 0, registered, np.nan) - 1) > 0.15,
    })
    qualities: list[list[str]] = [[] for _ in range(len(n))]
    for name, raised in flags.items():  # flags are rare: visit the cards that have one
        for i in np.flatnonzero(raised).tolist():
            qualities[i].append(name)
    return qualities


def card_quality(position, load, stroke_length=None, static_load_max=None, time=None, period=None) -> list[str]:
    """:func:`card_qualities` of one card ``position`` [m], ``load`` [N], ``time`` [s] as
    :func:`measured_cards` takes it in (raising its :class:`CardError` for an unusable card);
    ``stroke_length`` [m], ``static_load_max`` [N], ``period`` [s]."""
    cards, (error,) = measured_cards([np.asarray(position, float)], [np.asarray(load, float)],
                                     [None if time is None else np.asarray(time, float)])
    if error is not None:
        raise error
    return card_qualities(cards, stroke_length, static_load_max, period)[0]
