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
