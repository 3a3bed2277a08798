"""Card checks and measurable card quantities.

A card is one stroke of polished-rod (or pump) position [m] and load [N] in time order, as
arrays of shape (..., n). Functions vectorise over leading batch axes.
"""

from __future__ import annotations

import numpy as np


def card_area(position: np.ndarray, load: np.ndarray) -> np.ndarray:
    """Enclosed area of the closed card, the work per stroke [J] (shoelace formula; positive
    when the card runs clockwise in the position-load plane, as a pumping card does)."""
    x = np.asarray(position, dtype=float)
    y = np.asarray(load, dtype=float)
    x1, y1 = np.roll(x, -1, axis=-1), np.roll(y, -1, axis=-1)
    return 0.5 * np.sum(y * x1 - x * y1, axis=-1)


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


class CardError(ValueError):
    """A card that cannot be diagnosed; ``field`` names the offending input."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


def validate_card(position, load, time=None) -> None:
    """Raise :class:`CardError` for a card no diagnosis can use: lengths that differ, fewer than
    40 or more than 5,000 points, NaN or infinite values, a constant position, sample times that
    do not increase, absurd loads. ``position`` [m], ``load`` [N], ``time`` [s]."""
    position = np.asarray(position, dtype=float)
    load = np.asarray(load, dtype=float)
    if position.ndim != 1 or load.ndim != 1:
        raise CardError("position", "position and load must be flat lists of numbers")
    if position.size != load.size:
        raise CardError("load", f"has {load.size} points but position has {position.size}")
    if not MIN_POINTS <= position.size <= MAX_POINTS:
        raise CardError("position", f"has {position.size} points; a card needs {MIN_POINTS} to {MAX_POINTS}")
    for name, values in (("position", position), ("load", load)):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise CardError(f"{name}[{bad[0]}]", "is not a finite number")
    if np.ptp(position) <= 1e-6 * max(1.0, float(np.max(np.abs(position)))):
        raise CardError("position", "is constant: the polished rod does not move")
    if np.ptp(load) <= 0:
        raise CardError("load", "is constant")
    if np.max(np.abs(load)) > MAX_LOAD:
        raise CardError("load", f"exceeds {MAX_LOAD / 1e3:.0f} kN: check the load unit")
    if time is not None:
        time = np.asarray(time, dtype=float)
        if time.shape != position.shape:
            raise CardError("time", f"has {time.size} points but position has {position.size}")
        bad = np.flatnonzero(~np.isfinite(time))
        if bad.size:
            raise CardError(f"time[{bad[0]}]", "is not a finite number")
        step = np.diff(time)
        if np.any(step <= 0):
            raise CardError(f"time[{int(np.argmax(step <= 0)) + 1}]", "sample times must increase")


def _drop_closing_point(position, load, time):
    """Drop a repeated first point at the end (many controllers close the loop that way)."""
    span = max(np.ptp(position), 1e-12)
    if abs(position[-1] - position[0]) < 1e-6 * span and abs(load[-1] - load[0]) < 1e-6 * max(np.ptp(load), 1e-12):
        return position[:-1], load[:-1], (None if time is None else time[:-1])
    return position, load, time


def prepare_card(position, load, time=None, points: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """A measured card made ready for features: closed loop without a repeated point, resampled
    to ``points`` samples at equal time steps (by the sample times when given, else taking the
    samples as equally spaced in time), rotated to start at bottom dead centre (lowest position)
    and shifted so that position 0 is the bottom. Returns (position [m], load [N])."""
    position = np.asarray(position, dtype=float)
    load = np.asarray(load, dtype=float)
    time = None if time is None else np.asarray(time, dtype=float)
    position, load, time = _drop_closing_point(position, load, time)
    n = position.size
    if time is None:
        phase = np.arange(n) / n
    else:
        step = np.median(np.diff(time))
        period = time[-1] - time[0] + step
        phase = (time - time[0]) / period
    start = phase[int(np.argmin(position))]
    target = (start + np.arange(points) / points) % 1.0
    x = np.interp(target, phase, position, period=1.0)
    f = np.interp(target, phase, load, period=1.0)
    return x - x.min(), f


def direct_normalise(position: np.ndarray, load: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Seed Eqs. 30-31: position and load each scaled to 0-1 by their own min and max (batched)."""
    position = np.asarray(position, dtype=float)
    load = np.asarray(load, dtype=float)

    def unit(v):
        low = v.min(axis=-1, keepdims=True)
        return (v - low) / np.maximum(v.max(axis=-1, keepdims=True) - low, 1e-12)

    return unit(position), unit(load)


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
    relative = np.where(low < 0, relative - low, relative)
    return np.where(high > 1, relative - high + 1, relative)


def card_quality(position, load, stroke_length=None) -> list[str]:
    """Flags for a usable but suspicious card: ``few_points`` (< 100: a computed downhole card
    distorts), ``not_closed`` (end far from start), ``stroke_mismatch`` (more than 15 % off the
    well's stroke [m]), ``load_offset_suspected`` (minimum load below zero)."""
    position = np.asarray(position, dtype=float)
    load = np.asarray(load, dtype=float)
    flags = []
    if position.size < 100:
        flags.append("few_points")
    span_x, span_f = np.ptp(position), np.ptp(load)
    # a closed card's last point is about one step from its first (mean step of the unit square)
    step = np.mean(np.hypot(np.diff(position) / span_x, np.diff(load) / span_f))
    gap = np.hypot((position[-1] - position[0]) / span_x, (load[-1] - load[0]) / span_f)
    if gap > max(5 * step, 0.05):
        flags.append("not_closed")
    if stroke_length and abs(span_x / stroke_length - 1) > 0.15:
        flags.append("stroke_mismatch")
    if load.min() < 0:
        flags.append("load_offset_suspected")
    return flags
