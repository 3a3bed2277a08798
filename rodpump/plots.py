"""Card pictures: a dynamometer card with its static load lines, and a gallery of conditions.

Rendering only: functions build matplotlib figures (object API, no pyplot global state) and
return PNG bytes; writing them anywhere is the caller's business.
"""

from __future__ import annotations

import io
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure

KILO = 1e-3


def _draw_card(ax, position, load, static_max, static_min, title=None, extra=None):
    """One card on ``ax``: position [m], load [N] (drawn in kN), F_smax and F_smin [N]."""
    x = np.append(position, position[:1])
    y = np.append(load, load[:1]) * KILO
    ax.plot(x, y, color="tab:blue", lw=1.4, label="polished rod")
    if extra is not None:
        ex, ey, label = extra
        ax.plot(np.append(ex, ex[:1]), np.append(ey, ey[:1]) * KILO, color="tab:orange", lw=1.0, label=label)
    ax.axhline(static_max * KILO, color="0.4", ls="--", lw=0.8)
    ax.axhline(static_min * KILO, color="0.4", ls=":", lw=0.8)
    if title:
        ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)


def _png(fig: Figure) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100, bbox_inches="tight")
    return buffer.getvalue()


def card_png(
    position: np.ndarray,
    load: np.ndarray,
    static_load_max: float,
    static_load_min: float,
    title: str = "",
    overlay: tuple[np.ndarray, np.ndarray, str] | None = None,
) -> bytes:
    """PNG of one surface card: ``position`` [m], ``load`` [N], static lines F_smax, F_smin [N];
    ``overlay`` (position [m], load [N], label) draws a second card, e.g. a best fit."""
    fig = Figure(figsize=(6, 4))
    ax = fig.add_subplot()
    _draw_card(ax, position, load, static_load_max, static_load_min, title, overlay)
    ax.set_xlabel("polished-rod position [m]")
    ax.set_ylabel("load [kN]")
    ax.text(1.0, static_load_max * KILO, " F_smax", va="center", fontsize=8, transform=ax.get_yaxis_transform())
    ax.text(1.0, static_load_min * KILO, " F_smin", va="center", fontsize=8, transform=ax.get_yaxis_transform())
    if overlay is not None:
        ax.legend(fontsize=8)
    return _png(fig)


def gallery_png(
    titles: Sequence[str],
    positions: np.ndarray,
    loads: np.ndarray,
    static_load_max: np.ndarray,
    static_load_min: np.ndarray,
    suptitle: str = "",
) -> bytes:
    """PNG of many cards on a shared load axis (like the seed's Fig. 7): arrays (n, points) [m], [N]."""
    n = len(titles)
    cols = 4
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=(3.2 * cols, 2.5 * rows))
    axes = fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)
    for i, ax in enumerate(axes.flat):
        if i >= n:
            ax.set_visible(False)
            continue
        _draw_card(ax, positions[i], loads[i], static_load_max[i], static_load_min[i], f"{i + 1}. {titles[i]}")
    for ax in axes[-1]:
        ax.set_xlabel("position [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("load [kN]")
    if suptitle:
        fig.suptitle(suptitle)
    fig.tight_layout()
    return _png(fig)


ENVELOPE_BINS = 20  # position bins per stroke half of the envelope picture


def condition_envelopes_png(field: dict, simulated: dict, percentiles=(10, 50, 90)) -> bytes:
    """PNG of each condition's cards normalised to their bounding box, field against
    simulated: the median load (line) and the ``percentiles`` envelope (band) in
    :data:`ENVELOPE_BINS` position bins of the upstroke and of the downstroke. ``field`` and
    ``simulated`` map a condition id to prepared cards (position [m], load [N]) of shape (B, n)."""
    from .cards import unit_normalise  # noqa: PLC0415
    from .features import branch_profile  # noqa: PLC0415

    names = list(field)
    cols = 4
    rows = int(np.ceil(len(names) / cols))
    fig = Figure(figsize=(3.4 * cols, 2.8 * rows))
    axes = fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)
    centres = (np.arange(ENVELOPE_BINS) + 0.5) / ENVELOPE_BINS
    for ax, name in zip(axes.flat, names):
        for cards, colour, label in ((field[name], "black", "field"), (simulated.get(name), "tab:red", "simulated")):
            if cards is None or len(cards[0]) == 0:
                continue
            profile = branch_profile(unit_normalise(cards[0]), unit_normalise(cards[1]), ENVELOPE_BINS)
            for half in (profile[:, :ENVELOPE_BINS], profile[:, ENVELOPE_BINS:]):
                low, mid, high = np.nanpercentile(half, percentiles, axis=0)
                ax.fill_between(centres, low, high, color=colour, alpha=0.15, lw=0)
                ax.plot(centres, mid, color=colour, lw=1.2, label=label)
                label = None
        ax.set_title(f"{name} (field {len(field[name][0])})", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8, loc="center")
    for ax in axes[-1]:
        ax.set_xlabel("position / stroke")
    for ax in axes[:, 0]:
        ax.set_ylabel("load / range")
    fig.tight_layout()
    return _png(fig)
