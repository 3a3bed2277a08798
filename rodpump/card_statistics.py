"""Shape statistics of cards, for comparing simulated populations with field cards.

These are the distribution statistics that calibrate the simulated fleet against the field's
cards (issue 12): what a petroleum engineer sees at a glance on a card (how flat its load lines
are, how full and square it is, how rough), measured on cards normalised to their bounding box.
They are not classifier features; ``bench/field.py`` prints them side by side.

All functions take prepared cards (:func:`rodpump.cards.prepare_cards`: equal time steps from
bottom dead centre) ``position`` [m] and ``load`` [N] of shape (B, n) and return (B,) arrays.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

from .cards import card_area, unit_normalise, upstroke_mask
from .features import load_ratio, roughness

MID_STROKE = (0.3, 0.7)  # share of the stroke whose load swing is measured
RIPPLE_HARMONIC = 12  # ripple: what lies above this harmonic of the stroke
CORNER = (0.1, 0.2)  # share of the stroke just after the load pick-up


def _normalised(position, load):
    return unit_normalise(np.atleast_2d(position)), unit_normalise(np.atleast_2d(load))


def _branch_mean(y, mask):
    return np.sum(np.where(mask, y, 0.0), axis=1) / np.maximum(mask.sum(axis=1), 1)


def upstroke_load_swing(position: np.ndarray, load: np.ndarray) -> np.ndarray:
    """Range of the normalised load over the middle of the upstroke [-]: near 0 on a
    near-static card's flat upper line, large on a slanted or oscillating one."""
    x, y = _normalised(position, load)
    mask = upstroke_mask(x) & (x > MID_STROKE[0]) & (x < MID_STROKE[1])
    return np.where(mask, y, -np.inf).max(axis=1) - np.where(mask, y, np.inf).min(axis=1)


def fullness(position: np.ndarray, load: np.ndarray) -> np.ndarray:
    """Enclosed area of the normalised card over its bounding box's [-]: 1 for a rectangle."""
    x, y = _normalised(position, load)
    return np.abs(card_area(x, y))


def ripple(load: np.ndarray, harmonic: int = RIPPLE_HARMONIC) -> np.ndarray:
    """RMS of the normalised load above ``harmonic`` harmonics of the stroke [-]."""
    return roughness(unit_normalise(np.atleast_2d(load)), (harmonic,))[:, 0]


def ripple_spectrum(load: np.ndarray, harmonics=(4, 8, 12, 16, 24, 32, 48)) -> np.ndarray:
    """Amplitude of the normalised load at each of ``harmonics`` [-] (B, len(harmonics)): the
    roughness spectrum, from the stress-wave ripple (near N0 / N) to sensor noise."""
    y = unit_normalise(np.atleast_2d(load))
    return np.abs(np.fft.rfft(y, axis=1))[:, list(harmonics)] / y.shape[1]


def corner_sharpness(position: np.ndarray, load: np.ndarray) -> np.ndarray:
    """Mean normalised load just after the pick-up (``CORNER`` of the stroke) over the mean of
    the middle of the upstroke [-]: about 1 for a square corner, below for a rounded one, above
    where the load overshoots."""
    x, y = _normalised(position, load)
    up = upstroke_mask(x)
    corner = _branch_mean(y, up & (x > CORNER[0]) & (x < CORNER[1]))
    middle = _branch_mean(y, up & (x > MID_STROKE[0]) & (x < MID_STROKE[1]))
    return corner / np.maximum(middle, 1e-9)


def _branch_slope(x, y, mask):
    """Least-squares slope of y on x over the masked samples of each card (B,) [-]."""
    x_mean, y_mean = _branch_mean(x, mask), _branch_mean(y, mask)
    dx, dy = np.where(mask, x - x_mean[:, None], 0.0), np.where(mask, y - y_mean[:, None], 0.0)
    return np.sum(dx * dy, axis=1) / np.maximum(np.sum(dx * dx, axis=1), 1e-12)


def load_line_tilt(position: np.ndarray, load: np.ndarray) -> np.ndarray:
    """Slopes of the upper and the lower load line over the middle of the stroke, normalised
    load per normalised position [-] (B, 2): (upstroke, downstroke). The rods' inertia tilts
    both lines alike (m a, with a polished-rod acceleration that falls across the stroke: about
    -(W_rf / g) w^2 S / (F_max - F_min) on harmonic motion), so a card whose span is mostly its
    fluid load has flat lines, and one whose span is mostly dynamics a slanted parallelogram."""
    x, y = _normalised(position, load)
    middle = (x > MID_STROKE[0]) & (x < MID_STROKE[1])
    up = upstroke_mask(x)
    return np.stack([_branch_slope(x, y, up & middle), _branch_slope(x, y, ~up & middle)], axis=1)


def _first_position(x, mask, never: float):
    """Position of each card's first masked sample (B,) [-], ``never`` where none is."""
    return np.where(mask.any(axis=1), x[np.arange(x.shape[0]), np.argmax(mask, axis=1)], never)


def pickup_position(position: np.ndarray, load: np.ndarray) -> np.ndarray:
    """Share of the stroke the polished rod has risen when the load first passes half its range
    [-]: about Fo / (2 S kr) on a static card."""
    x, y = _normalised(position, load)
    return _first_position(x, upstroke_mask(x) & (y > 0.5), never=1.0)


UNLOADING = (0.8, 0.2)  # shares of the load range between which the downstroke's unloading is read


def unloading_span(position: np.ndarray, load: np.ndarray) -> np.ndarray:
    """Where the downstroke's unloading starts and ends, as shares of the stroke travelled down
    from the top [-] (B, 2): the first downstroke sample at which the normalised load falls
    below ``UNLOADING[0]`` and below ``UNLOADING[1]`` (1 where it never does). Near 0 and a few
    hundredths on a normal card; a fluid pound holds its load until the plunger meets the liquid
    and then drops it over a short span, gas influence starts at once and spreads the drop as the
    gas compresses (its end is about 1 - fillage either way)."""
    x, y = _normalised(position, load)
    down = ~upstroke_mask(x)
    return np.stack([1.0 - _first_position(x, down & (y < level), never=0.0) for level in UNLOADING], axis=1)


def motion_distortion(position: np.ndarray) -> np.ndarray:
    """Amplitude of the polished-rod position's second harmonic over its first [-]: 0 on
    simple harmonic motion, about 0.07 on a conventional beam unit (the crank and pitman's
    quick return), the mark of how a card's position was made. A controller that derives the
    position from a crank angle on a sinusoid, or a unit that moves as one, gives near 0."""
    x = unit_normalise(np.atleast_2d(position))
    harmonics = np.abs(np.fft.rfft(x - x.mean(axis=1, keepdims=True), axis=1))
    return harmonics[:, 2] / np.maximum(harmonics[:, 1], 1e-12)


STATISTICS = {
    "upstroke_load_swing": upstroke_load_swing,
    "fullness": fullness,
    "ripple": lambda position, load: ripple(load),
    "corner_sharpness": corner_sharpness,
    "pickup_position": pickup_position,
    "load_ratio": lambda position, load: load_ratio(np.atleast_2d(load))[:, 0],
    "upper_line_tilt": lambda position, load: load_line_tilt(position, load)[:, 0],
    "lower_line_tilt": lambda position, load: load_line_tilt(position, load)[:, 1],
    "unloading_start": lambda position, load: unloading_span(position, load)[:, 0],
    "unloading_end": lambda position, load: unloading_span(position, load)[:, 1],
    "motion_distortion": lambda position, load: motion_distortion(position),
}


def shape_statistics(position: np.ndarray, load: np.ndarray, percentiles=(10, 50, 90)) -> dict[str, list[float]]:
    """Each of :data:`STATISTICS` over a set of cards as its ``percentiles``, and the median
    roughness spectrum (``ripple_spectrum``)."""
    out = {name: np.percentile(f(position, load), percentiles).round(4).tolist() for name, f in STATISTICS.items()}
    out["ripple_spectrum"] = np.median(ripple_spectrum(load), axis=0).round(5).tolist()
    return out


def energy_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Energy distance between two sets of cards described by feature vectors ``a`` (n, k) and
    ``b`` (m, k) [the features' unit]: 2 E|A - B| - E|A - A'| - E|B - B'|, with the Euclidean
    norm and the means over all pairs (V-statistics, so it is never negative). It is nil only
    where the two sets are alike as distributions, in their spread and shape as well as their
    means (Székely and Rizzo 2013, "Energy statistics: a class of statistics based on
    distances", J. Statist. Plann. Inference 143(8), 1249-1272; the form without the square root
    that scipy.stats.energy_distance takes). Here: how far a label's field cards lie from a
    condition's simulated ones in the features a model reads (``bench/field.py``'s
    ``label_distances``)."""
    a, b = np.atleast_2d(np.asarray(a, dtype=float)), np.atleast_2d(np.asarray(b, dtype=float))

    def mean_distance(u, v):  # the pairs' distances (n, m), not their (n, m, k) differences
        return float(cdist(u, v).mean())

    return 2 * mean_distance(a, b) - mean_distance(a, a) - mean_distance(b, b)
