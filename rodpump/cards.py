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
