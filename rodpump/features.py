"""Card features for diagnosis (seed section 3.1.1; physics.md section 6).

The same code runs when a model is trained and when it serves; a model records
:data:`FEATURE_VERSION` and the feature set it was trained on. All functions take prepared cards
(:func:`rodpump.cards.prepare_card`: equal time steps from bottom dead centre) as arrays of shape
(B, n) and return (B, k) feature matrices.

Feature sets:

- ``fd``, ``cm``, ``fcc``: Fourier descriptors, curve (Hu) moments and Freeman chain code of the
  directly normalised card (Eqs. 30-31): shape only, no well parameters; the fleet model's.
- ``shape``: all of the directly normalised card at once (FD, CM, its outline in position bins
  and its roughness): the richest description that needs no well parameters.
- ``ifd``, ``icm``, ``ifcc``: the same of the relatively normalised card (Eqs. 32-34, using the
  well's static loads), plus K1 and K2 (Eq. 35), where the card sits (mean, spread and range of
  the relative load), its roughness (burrs) and its outline in 8 position bins per stroke half:
  the per-well models' ("improved features").
"""

from __future__ import annotations

import numpy as np

from .cards import direct_normalise, interp_rows, relative_normalise, step_length

FEATURE_VERSION = "2"  # 2: roughness above 45 harmonics as well
FEATURE_SETS = ("fd", "cm", "fcc", "shape", "ifd", "icm", "ifcc")
IMPROVED = ("ifd", "icm", "ifcc")
HARMONICS = 12  # Fourier descriptors: harmonics +-2 .. +-12 and -1, over |Z_1|
ARC_POINTS = 128  # arc-length resampling for shape features
CHAIN_GRID = 32  # Freeman chain code grid cells per axis
CHAIN_SAMPLES = 32  # chain code sampled at this many points along the curve


def arc_length_resample(x: np.ndarray, y: np.ndarray, points: int = ARC_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Resample closed curves (B, n) to ``points`` samples equally spaced along their length."""
    rows = x.shape[0]
    xc = np.concatenate([x, x[:, :1]], axis=1)
    yc = np.concatenate([y, y[:, :1]], axis=1)
    s = np.concatenate([np.zeros((rows, 1)), np.cumsum(step_length(np.diff(xc), np.diff(yc)), axis=1)], axis=1)
    # arc length as a share of each curve's length
    share = (s / np.maximum(s[:, -1:], 1e-300)).ravel()
    query = np.broadcast_to(np.arange(points) / points, (rows, points))
    rx, ry = interp_rows(query, share, np.repeat(np.arange(rows), s.shape[1]), xc.ravel(), yc.ravel())
    return rx, ry


def fourier_descriptors(x: np.ndarray, y: np.ndarray, harmonics: int = HARMONICS) -> np.ndarray:
    """Magnitudes of the closed curve z = x + iy's Fourier coefficients Z_k, k = -1 and +-2..+-K,
    divided by |Z_1| (invariant to where the curve starts and to its scale)."""
    ax, ay = arc_length_resample(x, y)
    Z = np.fft.fft(ax + 1j * ay, axis=1) / ax.shape[1]
    first = np.maximum(np.abs(Z[:, 1:2]), 1e-12)
    ks = [-1, *[k for j in range(2, harmonics + 1) for k in (j, -j)]]
    return np.abs(Z[:, ks]) / first


def _polygon_moments(x: np.ndarray, y: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    """Raw area moments m_pq (p + q <= 3) of closed polygons (B, n) in closed form, summed over
    the edges from (x0, y0) to (x1, y1) with a = x0 y1 - x1 y0 (Green's theorem on straight
    edges; Steger 1996, "On the calculation of arbitrary moments of polygons"). Positive area for
    a counter-clockwise polygon."""
    x0, y0 = x, y
    x1, y1 = np.concatenate([x[:, 1:], x[:, :1]], axis=1), np.concatenate([y[:, 1:], y[:, :1]], axis=1)
    a = x0 * y1 - x1 * y0
    xx, yy, xy = x0 * x1, y0 * y1, x0 * y1 + x1 * y0
    x0s, x1s, y0s, y1s = x0 * x0, x1 * x1, y0 * y0, y1 * y1
    terms = {
        (0, 0): (a, 2),
        (1, 0): (a * (x0 + x1), 6),
        (0, 1): (a * (y0 + y1), 6),
        (2, 0): (a * (x0s + xx + x1s), 12),
        (1, 1): (a * (2 * (x0 * y0 + x1 * y1) + xy), 24),
        (0, 2): (a * (y0s + yy + y1s), 12),
        (3, 0): (a * (x0 + x1) * (x0s + x1s), 20),
        (2, 1): (a * (x0s * (3 * y0 + y1) + 2 * xx * (y0 + y1) + x1s * (y0 + 3 * y1)), 60),
        (1, 2): (a * (y0s * (3 * x0 + x1) + 2 * yy * (x0 + x1) + y1s * (x0 + 3 * x1)), 60),
        (0, 3): (a * (y0 + y1) * (y0s + y1s), 20),
    }
    return {order: value.sum(axis=1) / divisor for order, (value, divisor) in terms.items()}


def curve_moments(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Hu's seven moment invariants of the card's enclosed region (centred, scale-normalised),
    as sign(h) log10(|h|) (Hu 1962); thin cards (bars) are kept apart by their tiny area."""
    raw = _polygon_moments(x, y)
    sign = np.where(raw[(0, 0)] < 0, -1.0, 1.0)  # orientation-independent
    m = {order: sign * value for order, value in raw.items()}
    area = np.maximum(m[(0, 0)], 1e-9)
    cx, cy = m[(1, 0)] / area, m[(0, 1)] / area
    mu20 = m[(2, 0)] - cx * m[(1, 0)]
    mu02 = m[(0, 2)] - cy * m[(0, 1)]
    mu11 = m[(1, 1)] - cx * m[(0, 1)]
    mu30 = m[(3, 0)] - 3 * cx * m[(2, 0)] + 2 * cx**2 * m[(1, 0)]
    mu03 = m[(0, 3)] - 3 * cy * m[(0, 2)] + 2 * cy**2 * m[(0, 1)]
    mu21 = m[(2, 1)] - 2 * cx * m[(1, 1)] - cy * m[(2, 0)] + 2 * cx**2 * m[(0, 1)]
    mu12 = m[(1, 2)] - 2 * cy * m[(1, 1)] - cx * m[(0, 2)] + 2 * cy**2 * m[(1, 0)]

    def eta(mu, p, q):
        return mu / area ** (1 + (p + q) / 2)

    n20, n02, n11 = eta(mu20, 2, 0), eta(mu02, 0, 2), eta(mu11, 1, 1)
    n30, n03, n21, n12 = eta(mu30, 3, 0), eta(mu03, 0, 3), eta(mu21, 2, 1), eta(mu12, 1, 2)
    h = np.stack([
        n20 + n02,
        (n20 - n02) ** 2 + 4 * n11**2,
        (n30 - 3 * n12) ** 2 + (3 * n21 - n03) ** 2,
        (n30 + n12) ** 2 + (n21 + n03) ** 2,
        (n30 - 3 * n12) * (n30 + n12) * ((n30 + n12) ** 2 - 3 * (n21 + n03) ** 2)
        + (3 * n21 - n03) * (n21 + n03) * (3 * (n30 + n12) ** 2 - (n21 + n03) ** 2),
        (n20 - n02) * ((n30 + n12) ** 2 - (n21 + n03) ** 2) + 4 * n11 * (n30 + n12) * (n21 + n03),
        (3 * n21 - n03) * (n30 + n12) * ((n30 + n12) ** 2 - 3 * (n21 + n03) ** 2)
        - (n30 - 3 * n12) * (n21 + n03) * (3 * (n30 + n12) ** 2 - (n21 + n03) ** 2),
    ], axis=1)
    logs = np.sign(h) * np.log10(np.abs(h) + 1e-30)
    return np.concatenate([np.clip(logs, -30, 30), np.log10(area)[:, None]], axis=1)


def freeman_chain_code(x: np.ndarray, y: np.ndarray, grid: int = CHAIN_GRID,
                       samples: int = CHAIN_SAMPLES) -> np.ndarray:
    """Freeman chain code of the card drawn on a ``grid`` x ``grid`` raster of the unit square:
    the curve traced cell to cell, each step one of 8 directions (0 = east, counter-clockwise).
    Features: the direction histogram (8 shares) and the code sampled at ``samples`` points
    along the curve, as (cos, sin) of the direction."""
    ax, ay = arc_length_resample(x, y, points=8 * grid)
    cx = np.clip(np.floor(ax * grid), 0, grid - 1).astype(int)
    cy = np.clip(np.floor(ay * grid), 0, grid - 1).astype(int)
    dx = np.sign(np.diff(np.concatenate([cx, cx[:, :1]], axis=1)))
    dy = np.sign(np.diff(np.concatenate([cy, cy[:, :1]], axis=1)))
    moved = (dx != 0) | (dy != 0)
    direction = np.round(np.arctan2(dy, dx) / (np.pi / 4)).astype(int) % 8
    histogram = np.stack([np.sum(moved & (direction == d), axis=1) for d in range(8)], axis=1).astype(float)
    histogram /= np.maximum(histogram.sum(axis=1, keepdims=True), 1.0)
    # the code at ``samples`` equally spaced ranks among each curve's moves
    count = moved.sum(axis=1)
    rank = (np.arange(samples)[None, :] * (count[:, None] / samples)).astype(int)
    order = np.argsort(~moved, axis=1, kind="stable")  # positions of the moves first, in order
    rows = np.arange(x.shape[0])[:, None]
    codes = np.where(count[:, None] > 0, direction[rows, order[rows, rank]], 0)
    angle = codes * (np.pi / 4)
    return np.concatenate([histogram, np.cos(angle), np.sin(angle)], axis=1)


def load_line_shares(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """K1, K2 (seed Eq. 35): shares of the curve's length whose normalised load exceeds 0.5 and
    0.25."""
    xc = np.concatenate([x, x[:, :1]], axis=1)
    yc = np.concatenate([y, y[:, :1]], axis=1)
    seg = step_length(np.diff(xc), np.diff(yc))
    mid = 0.5 * (yc[:, 1:] + yc[:, :-1])
    total = np.maximum(seg.sum(axis=1), 1e-12)
    return np.stack([np.sum(seg * (mid > 0.5), axis=1) / total, np.sum(seg * (mid > 0.25), axis=1) / total], axis=1)


ROUGHNESS_HARMONICS = (20, 45)


def roughness(y: np.ndarray, cutoffs: tuple[int, ...] = ROUGHNESS_HARMONICS) -> np.ndarray:
    """RMS and largest deviation of the (time-ordered) load from its first harmonics, for each
    cutoff: burrs from sand impulses and bumps stand out of the smooth stress-wave ripple; the
    higher cutoff lies above the damped rod modes of a fast-running string."""
    spectrum = np.fft.rfft(y, axis=1)
    kept = np.arange(spectrum.shape[1]) <= np.asarray(cutoffs)[:, None, None]  # (cutoffs, 1, harmonics)
    residual = y - np.fft.irfft(spectrum * kept, n=y.shape[1], axis=-1)  # (cutoffs, B, n)
    rms, peak = np.sqrt(np.mean(residual**2, axis=-1)), np.max(np.abs(residual), axis=-1)
    return np.stack([rms, peak], axis=1).reshape(2 * len(cutoffs), -1).T


def branch_profile(x: np.ndarray, y: np.ndarray, bins: int = 8) -> np.ndarray:
    """Mean normalised load in ``bins`` position bins of the upstroke and of the downstroke: the
    card's outline at low resolution, which keeps where a feature happens (top or bottom)."""
    rows, n = x.shape
    top = np.argmax(x, axis=1)
    down = (np.arange(n)[None, :] > top[:, None]).astype(int)
    cell = np.clip((x * bins).astype(int), 0, bins - 1) + bins * down + 2 * bins * np.arange(rows)[:, None]
    sums = np.bincount(cell.ravel(), weights=y.ravel(), minlength=2 * bins * rows).reshape(rows, 2 * bins)
    counts = np.bincount(cell.ravel(), minlength=2 * bins * rows).reshape(rows, 2 * bins)
    out = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    # bins a sparse card skips take the branch's mean
    fill = np.nanmean(out.reshape(rows, 2, bins), axis=2).repeat(bins, axis=1)
    return np.where(np.isnan(out), fill, out)


def _position_terms(y_relative: np.ndarray) -> np.ndarray:
    """Where the relatively normalised card sits (the DC term of its descriptors): mean, spread
    and range of the relative load."""
    return np.stack([y_relative.mean(axis=1), y_relative.std(axis=1), y_relative.max(axis=1) - y_relative.min(axis=1)], axis=1)


_SHAPE = {"fd": fourier_descriptors, "cm": curve_moments, "fcc": freeman_chain_code}


def card_features(
    kind: str,
    position: np.ndarray,
    load: np.ndarray,
    static_load_min: float | np.ndarray | None = None,
    fluid_load: float | np.ndarray | None = None,
) -> np.ndarray:
    """Feature matrix (B, k) of prepared cards ``position`` [m], ``load`` [N] of shape (B, n).

    The improved sets (``ifd``, ``icm``, ``ifcc``) need the well's minimum static load F_smin and
    fluid load dF [N] (scalars for one well, or one per card).
    """
    if kind not in FEATURE_SETS:
        raise ValueError(f"unknown feature set {kind!r} (known: {', '.join(FEATURE_SETS)})")
    position = np.atleast_2d(np.asarray(position, dtype=float))
    load = np.atleast_2d(np.asarray(load, dtype=float))
    x, y = direct_normalise(position, load)
    if kind in _SHAPE:
        return _SHAPE[kind](x, y)
    if kind == "shape":
        return np.concatenate([fourier_descriptors(x, y), curve_moments(x, y), load_line_shares(x, y),
                               roughness(y), branch_profile(x, y)], axis=1)
    if static_load_min is None or fluid_load is None:
        raise ValueError(f"feature set {kind!r} needs the well's static_load_min and fluid_load")
    yr = relative_normalise(load, static_load_min, fluid_load)
    shape = _SHAPE[kind[1:]](x, yr)
    return np.concatenate(
        [shape, load_line_shares(x, yr), _position_terms(yr), roughness(yr), branch_profile(x, yr)], axis=1
    )
