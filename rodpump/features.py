"""Card features for diagnosis (seed section 3.1.1; physics.md section 6).

The same code runs when a model is trained and when it serves; a model records
:data:`FEATURE_VERSION` and the feature set it was trained on. All functions take prepared cards
(:func:`rodpump.cards.prepare_card`: equal time steps from bottom dead centre) as arrays of shape
(B, n) and return (B, k) feature matrices.

Feature sets:

- ``fd``, ``cm``, ``fcc``: Fourier descriptors, curve (Hu) moments and Freeman chain code of the
  directly normalised card (Eqs. 30-31): shape only, no well parameters; the fleet model's.
- ``shape``: all of the directly normalised card at once (FD, CM, its outline in position bins
  and its roughness) and the minimum-to-peak load ratio: the richest description that needs no
  well parameters.
- ``shape_loads``: the ``shape`` set and where the card sits against static loads that a card
  of an unregistered well may come with (its rod string and pump: the buoyant rod weight and a
  pumped-off fluid load, :class:`rodpump.wells.StringAndPump`): its lower, middle and upper load
  levels (:func:`load_level`) and their outline in 8 position bins per stroke half. A parted rod hangs below the
  rods' weight, a tubing leak's upper line below the fluid load, which a shape alone cannot tell.
- ``ifd``, ``icm``, ``ifcc``: the same of the relatively normalised card (Eqs. 32-34, using the
  well's static loads), plus K1 and K2 (Eq. 35), where the card sits (mean, spread and range of
  the relative load), its roughness (burrs) and its outline in 8 position bins per stroke half:
  the per-well models' ("improved features").
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from .cards import interp_rows, relative_normalise, step_length, unit_normalise, upstroke_mask

FEATURE_VERSION = "4"  # 2: roughness above 45 harmonics as well; 3: the load ratio in ``shape``; 4: the
# simulator the features are learnt from slips, loses pressure at its valves and pounds at the intake
# pressure (issue 15): a model learnt from the old cards is retrained, not served
FEATURE_SETS = ("fd", "cm", "fcc", "shape", "shape_loads", "ifd", "icm", "ifcc")
IMPROVED = ("ifd", "icm", "ifcc")
NEEDS_STATIC_LOADS = (*IMPROVED, "shape_loads")  # the sets normalised by static loads
#: A model's ``static_loads`` when each card comes with its own, from its well's described rod
#: string and pump (the fleet's ``shape_loads``), rather than the one well's it was trained for
DESCRIBED_STATIC_LOADS = "described"
HARMONICS = 12  # Fourier descriptors: harmonics +-2 .. +-12 and -1, over |Z_1|
ARC_POINTS = 128  # arc-length resampling for shape features
CHAIN_GRID = 32  # Freeman chain code grid cells per axis
CHAIN_SAMPLES = 32  # chain code sampled at this many points along the curve

def _constant(values) -> np.ndarray:
    """A read-only module-level table (shared by every call)."""
    array = np.asarray(values)
    array.setflags(write=False)
    return array


def _descriptor_harmonics(harmonics: int) -> list[int]:
    """Z_k of the Fourier descriptors: 1 (the scale), then -1 and +-2 .. +-K."""
    return [1, -1, *[k for j in range(2, harmonics + 1) for k in (j, -j)]]


# Freeman direction (0 = east, counter-clockwise) of a step with signs (dx, dy), at index
# 3 (dy + 1) + (dx + 1): a table lookup instead of arctan2 and rounding for every step. The
# no-move step (0, 0) gets code 8, which the direction histogram leaves out.
_SIGNS = np.array([(dx, dy) for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
_CHAIN_DIRECTION = _constant(np.where(
    (_SIGNS != 0).any(axis=1), np.round(np.arctan2(_SIGNS[:, 1], _SIGNS[:, 0]) / (np.pi / 4)).astype(int) % 8, 8))
_CHAIN_COS = _constant(np.cos(np.arange(8) * (np.pi / 4)))  # of each direction code's angle
_CHAIN_SIN = _constant(np.sin(np.arange(8) * (np.pi / 4)))


class _Curve:
    """Closed curves (B, n) as the shape features walk them: ``xc``, ``yc`` (B, n + 1) with the
    first point repeated at the end, ``seg`` (B, n) the length of each step and ``share`` (B, n + 1)
    the arc length up to each point as a share of the whole. Computed once per feature matrix:
    the arc-length resampling and K1, K2 all need them."""

    def __init__(self, x: np.ndarray, y: np.ndarray):
        self.rows = x.shape[0]
        self.xc = np.concatenate([x, x[:, :1]], axis=1)
        self.yc = np.concatenate([y, y[:, :1]], axis=1)
        self.seg = step_length(self.xc[:, 1:] - self.xc[:, :-1], self.yc[:, 1:] - self.yc[:, :-1])

    @cached_property
    def share(self) -> np.ndarray:
        s = np.zeros(self.xc.shape)
        np.cumsum(self.seg, axis=1, out=s[:, 1:])
        return s / np.maximum(s[:, -1:], 1e-300)

    def resample(self, points: int) -> tuple[np.ndarray, np.ndarray]:
        """The curves at ``points`` samples equally spaced along their length, (B, points) each."""
        query = np.broadcast_to(np.arange(points) / points, (self.rows, points))
        rx, ry = interp_rows(query, self.share.ravel(), np.repeat(np.arange(self.rows), self.share.shape[1]),
                             self.xc.ravel(), self.yc.ravel())
        return rx, ry


def arc_length_resample(x: np.ndarray, y: np.ndarray, points: int = ARC_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Resample closed curves (B, n) to ``points`` samples equally spaced along their length."""
    return _Curve(x, y).resample(points)


def fourier_descriptors(x: np.ndarray, y: np.ndarray, harmonics: int = HARMONICS) -> np.ndarray:
    """Magnitudes of the closed curve z = x + iy's Fourier coefficients Z_k, k = -1 and +-2..+-K,
    divided by |Z_1| (invariant to where the curve starts and to its scale)."""
    return _fourier_descriptors(_Curve(x, y), harmonics)


def _fourier_descriptors(curve: _Curve, harmonics: int = HARMONICS) -> np.ndarray:
    ax, ay = curve.resample(ARC_POINTS)
    # only the coefficients used are scaled by 1/n and taken the magnitude of
    magnitude = np.abs(np.fft.fft(ax + 1j * ay, axis=1)[:, _descriptor_harmonics(harmonics)] / ax.shape[1])
    return magnitude[:, 1:] / np.maximum(magnitude[:, :1], 1e-12)


_MOMENT_ORDERS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3))
_MOMENT_DIVISORS = _constant(np.array([2, 6, 6, 12, 24, 12, 20, 60, 60, 20])[:, None])


def _polygon_moments(x: np.ndarray, y: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    """Raw area moments m_pq (p + q <= 3) of closed polygons (B, n) in closed form, summed over
    the edges from (x0, y0) to (x1, y1) with a = x0 y1 - x1 y0 (Green's theorem on straight
    edges; Steger 1996, "On the calculation of arbitrary moments of polygons"). Positive area for
    a counter-clockwise polygon."""
    return dict(zip(_MOMENT_ORDERS, _moment_sums(x, y)))


def _moment_sums(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """:func:`_polygon_moments` as one array (10, B) in the order of ``_MOMENT_ORDERS``: the
    edge terms are written into one (10, B, n) array and summed in one call."""
    x0, y0 = x, y
    x1, y1 = np.concatenate([x[:, 1:], x[:, :1]], axis=1), np.concatenate([y[:, 1:], y[:, :1]], axis=1)
    a = x0 * y1 - x1 * y0
    xx, yy, xy = x0 * x1, y0 * y1, x0 * y1 + x1 * y0
    x0s, x1s, y0s, y1s = x0 * x0, x1 * x1, y0 * y0, y1 * y1
    terms = np.empty((len(_MOMENT_ORDERS),) + x.shape)
    terms[0] = a
    np.multiply(a, x0 + x1, out=terms[1])
    np.multiply(a, y0 + y1, out=terms[2])
    np.multiply(a, x0s + xx + x1s, out=terms[3])
    np.multiply(a, 2 * (x0 * y0 + x1 * y1) + xy, out=terms[4])
    np.multiply(a, y0s + yy + y1s, out=terms[5])
    np.multiply(terms[1], x0s + x1s, out=terms[6])  # a (x0 + x1) (x0^2 + x1^2)
    np.multiply(a, x0s * (3 * y0 + y1) + 2 * xx * (y0 + y1) + x1s * (y0 + 3 * y1), out=terms[7])
    np.multiply(a, y0s * (3 * x0 + x1) + 2 * yy * (x0 + x1) + y1s * (x0 + 3 * x1), out=terms[8])
    np.multiply(terms[2], y0s + y1s, out=terms[9])  # a (y0 + y1) (y0^2 + y1^2)
    return terms.sum(axis=2) / _MOMENT_DIVISORS


def curve_moments(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Hu's seven moment invariants of the card's enclosed region (centred, scale-normalised),
    as sign(h) log10(|h|) (Hu 1962); thin cards (bars) are kept apart by their tiny area."""
    raw = _moment_sums(x, y)
    m00, m10, m01, m20, m11, m02, m30, m21, m12, m03 = np.where(raw[0] < 0, -1.0, 1.0) * raw  # orientation-independent
    area = np.maximum(m00, 1e-9)
    cx, cy = m10 / area, m01 / area
    mu20 = m20 - cx * m10
    mu02 = m02 - cy * m01
    mu11 = m11 - cx * m01
    mu30 = m30 - 3 * cx * m20 + 2 * cx**2 * m10
    mu03 = m03 - 3 * cy * m02 + 2 * cy**2 * m01
    mu21 = m21 - 2 * cx * m11 - cy * m20 + 2 * cx**2 * m01
    mu12 = m12 - 2 * cy * m11 - cx * m02 + 2 * cy**2 * m10

    # eta_pq = mu_pq / area^(1 + (p + q) / 2)
    second, third = area ** 2.0, area ** 2.5
    n20, n02, n11 = mu20 / second, mu02 / second, mu11 / second
    n30, n03, n21, n12 = mu30 / third, mu03 / third, mu21 / third, mu12 / third
    # the sums and differences Hu's invariants share
    s30, s03 = n30 + n12, n21 + n03
    d30, d03 = n30 - 3 * n12, 3 * n21 - n03
    s30s, s03s = s30**2, s03**2
    h = np.empty((x.shape[0], 7))
    h[:, 0] = n20 + n02
    h[:, 1] = (n20 - n02) ** 2 + 4 * n11**2
    h[:, 2] = d30**2 + d03**2
    h[:, 3] = s30s + s03s
    h[:, 4] = d30 * s30 * (s30s - 3 * s03s) + d03 * s03 * (3 * s30s - s03s)
    h[:, 5] = (n20 - n02) * (s30s - s03s) + 4 * n11 * s30 * s03
    h[:, 6] = d03 * s30 * (s30s - 3 * s03s) - d30 * s03 * (3 * s30s - s03s)
    out = np.empty((x.shape[0], 8))
    # np.minimum/np.maximum: np.clip's wrappers cost more than the clipping of 7 numbers a card
    out[:, :7] = np.minimum(np.maximum(np.sign(h) * np.log10(np.abs(h) + 1e-30), -30), 30)
    out[:, 7] = np.log10(area)
    return out


def freeman_chain_code(x: np.ndarray, y: np.ndarray, grid: int = CHAIN_GRID,
                       samples: int = CHAIN_SAMPLES) -> np.ndarray:
    """Freeman chain code of the card drawn on a ``grid`` x ``grid`` raster of the unit square:
    the curve traced cell to cell, each step one of 8 directions (0 = east, counter-clockwise).
    Features: the direction histogram (8 shares) and the code sampled at ``samples`` points
    along the curve, as (cos, sin) of the direction."""
    return _freeman_chain_code(_Curve(x, y), grid, samples)


def _freeman_chain_code(curve: _Curve, grid: int = CHAIN_GRID, samples: int = CHAIN_SAMPLES) -> np.ndarray:
    ax, ay = curve.resample(8 * grid)
    rows, points = ax.shape
    # cells of the resampled curve, closed (first cell repeated at the end)
    cx = np.clip(np.floor(ax * grid), 0, grid - 1).astype(int)
    cy = np.clip(np.floor(ay * grid), 0, grid - 1).astype(int)
    cx = np.concatenate([cx, cx[:, :1]], axis=1)
    cy = np.concatenate([cy, cy[:, :1]], axis=1)
    step = 3 * np.sign(cy[:, 1:] - cy[:, :-1]) + np.sign(cx[:, 1:] - cx[:, :-1]) + 4
    direction = _CHAIN_DIRECTION[step]  # 8: no move
    moved = direction != 8
    # moves per row and direction in one count (the no-move column 8 dropped)
    histogram = np.bincount((direction + 9 * np.arange(rows)[:, None]).ravel(),
                            minlength=9 * rows).reshape(rows, 9)[:, :8]
    count = histogram.sum(axis=1)
    histogram = histogram / np.maximum(count[:, None], 1.0)
    # the code at ``samples`` equally spaced ranks among each curve's moves
    rank = (np.arange(samples)[None, :] * (count[:, None] / samples)).astype(int)
    order = np.argsort(~moved, axis=1, kind="stable")  # positions of the moves first, in order
    index = np.arange(rows)[:, None]
    codes = np.where(count[:, None] > 0, direction[index, order[index, rank]], 0)
    return np.concatenate([histogram, _CHAIN_COS[codes], _CHAIN_SIN[codes]], axis=1)


def load_line_shares(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """K1, K2 (seed Eq. 35): shares of the curve's length whose normalised load exceeds 0.5 and
    0.25."""
    return _load_line_shares(_Curve(x, y))


_LOAD_LINES = _constant(np.array([0.5, 0.25])[:, None, None])


def _load_line_shares(curve: _Curve) -> np.ndarray:
    seg, yc = curve.seg, curve.yc
    mid = 0.5 * (yc[:, 1:] + yc[:, :-1])
    total = np.maximum(seg.sum(axis=1), 1e-12)
    return (np.sum(seg * (mid > _LOAD_LINES), axis=2) / total).T  # both load lines at once


ROUGHNESS_HARMONICS = (20, 45)


def roughness(y: np.ndarray, cutoffs: tuple[int, ...] = ROUGHNESS_HARMONICS) -> np.ndarray:
    """RMS and largest deviation of the (time-ordered) load from its first harmonics, for each
    cutoff: burrs from sand impulses and bumps stand out of the smooth stress-wave ripple; the
    higher cutoff lies above the damped rod modes of a fast-running string."""
    spectrum = np.fft.rfft(y, axis=1)
    kept = np.arange(spectrum.shape[1]) <= np.asarray(cutoffs)[:, None, None]  # (cutoffs, 1, harmonics)
    n = y.shape[1]
    residual = y - np.fft.irfft(spectrum * kept, n=n, axis=-1)  # (cutoffs, B, n)
    # the mean of the squares as np.mean computes it (sum, then divide), without its wrappers
    rms, peak = np.sqrt(np.sum(residual * residual, axis=-1) / n), np.max(np.abs(residual), axis=-1)
    return np.stack([rms, peak], axis=1).reshape(2 * len(cutoffs), -1).T


def branch_profile(x: np.ndarray, y: np.ndarray, bins: int = 8) -> np.ndarray:
    """Mean normalised load in ``bins`` position bins of the upstroke and of the downstroke: the
    card's outline at low resolution, which keeps where a feature happens (top or bottom)."""
    rows = x.shape[0]
    down = (~upstroke_mask(x)).astype(int)
    # np.minimum/np.maximum rather than np.clip, whose wrappers cost more than the clipping
    position_bin = np.minimum(np.maximum((x * bins).astype(int), 0), bins - 1)
    cell = (position_bin + bins * down + 2 * bins * np.arange(rows)[:, None]).ravel()
    sums = np.bincount(cell, weights=y.ravel(), minlength=2 * bins * rows).reshape(rows, 2 * bins)
    counts = np.bincount(cell, minlength=2 * bins * rows).reshape(rows, 2 * bins)
    filled = counts > 0
    out = np.where(filled, sums / np.maximum(counts, 1), 0.0)
    # bins a sparse card skips take the branch's mean over its filled bins: np.nanmean's sum and
    # count, without its NaN passes (NaN for a branch without samples, as nanmean gives)
    branch_filled = filled.reshape(rows, 2, bins).sum(axis=2)
    branch_mean = out.reshape(rows, 2, bins).sum(axis=2) / np.maximum(branch_filled, 1)
    fill = np.where(branch_filled > 0, branch_mean, np.nan).repeat(bins, axis=1)
    return np.where(filled, out, fill)


def load_ratio(load: np.ndarray) -> np.ndarray:
    """Minimum over peak load of each card (B, 1) [-] (RP 11L's MPRL / PPRL), clipped to -1..1:
    a ratio of loads, so it needs no unit and no well data, yet it tells a parted rod or a lost
    fluid load (high ratio: a thin band of load) from a pumping card, whose shape alone does not."""
    low, high = load.min(axis=1), load.max(axis=1)
    return np.clip(low / np.where(np.abs(high) > 0, high, 1.0), -1.0, 1.0)[:, None]


LEVEL_QUANTILES = (0.05, 0.5, 0.95)  # the lower load line, the middle, the upper load line
LEVEL_LIMIT = 5.0  # [fluid loads] beyond it a card is in another unit, not a pumping card


def load_level(load: np.ndarray, rod_weight, fluid_load) -> np.ndarray:
    """The load over the rods' buoyant weight W_rf, in fluid loads Fo: (F - W_rf) / Fo [-] of
    cards (B, n), ``rod_weight`` and ``fluid_load`` [N] scalars or (B,); clipped to
    +-LEVEL_LIMIT. A sound pump's card lies between 0 and 1 (seed Eq. 33's static load lines),
    a parted rod's below 0, a failed travelling valve's about 0, a failed standing valve's about
    1, a tubing leak's upper line below 1. Unlike the seed's relative normalisation (Eqs. 32-34,
    :func:`rodpump.cards.relative_normalise`), not shifted back into 0-1: where the card sits is
    what is read."""
    rod_weight = np.asarray(rod_weight, dtype=float)[..., None] if np.ndim(rod_weight) else rod_weight
    fluid_load = np.asarray(fluid_load, dtype=float)[..., None] if np.ndim(fluid_load) else fluid_load
    return np.clip((np.asarray(load, dtype=float) - rod_weight) / fluid_load, -LEVEL_LIMIT, LEVEL_LIMIT)


def _position_terms(y_relative: np.ndarray) -> np.ndarray:
    """Where the relatively normalised card sits (the DC term of its descriptors): mean, spread
    and range of the relative load."""
    n = y_relative.shape[1]
    # mean and (population) standard deviation as np.mean and np.std compute them, sharing the mean
    mean = y_relative.sum(axis=1) / n
    deviation = y_relative - mean[:, None]
    terms = np.empty((y_relative.shape[0], 3))  # filled column by column: np.stack's checks cost more
    terms[:, 0] = mean
    terms[:, 1] = np.sqrt(np.sum(deviation * deviation, axis=1) / n)
    terms[:, 2] = y_relative.max(axis=1) - y_relative.min(axis=1)
    return terms


_SHAPE = {"fd": fourier_descriptors, "cm": curve_moments, "fcc": freeman_chain_code}


def card_features(
    kind: str,
    position: np.ndarray,
    load: np.ndarray,
    static_load_min: float | np.ndarray | None = None,
    fluid_load: float | np.ndarray | None = None,
) -> np.ndarray:
    """Feature matrix (B, k) of prepared cards ``position`` [m], ``load`` [N] of shape (B, n).

    The sets of :data:`NEEDS_STATIC_LOADS` need the well's minimum static load F_smin and fluid
    load dF [N] (scalars for one well, or one per card).
    """
    if kind not in FEATURE_SETS:
        raise ValueError(f"unknown feature set {kind!r} (known: {', '.join(FEATURE_SETS)})")
    position = np.atleast_2d(np.asarray(position, dtype=float))
    load = np.atleast_2d(np.asarray(load, dtype=float))
    x = unit_normalise(position)  # Eqs. 30-31; the directly normalised load only where used below
    if kind in _SHAPE:
        return _SHAPE[kind](x, unit_normalise(load))
    if kind in ("shape", "shape_loads"):
        y = unit_normalise(load)
        curve = _Curve(x, y)
        shape = np.concatenate([_fourier_descriptors(curve), curve_moments(x, y), _load_line_shares(curve),
                                roughness(y), branch_profile(x, y), load_ratio(load)], axis=1)
        if kind == "shape":
            return shape
    if static_load_min is None or fluid_load is None:
        raise ValueError(f"feature set {kind!r} needs the well's static_load_min and fluid_load")
    if kind == "shape_loads":
        level = load_level(load, static_load_min, fluid_load)
        return np.concatenate([shape, np.quantile(level, LEVEL_QUANTILES, axis=1).T, branch_profile(x, level)], axis=1)
    yr = relative_normalise(load, static_load_min, fluid_load)
    if kind == "icm":
        shape, shares = curve_moments(x, yr), load_line_shares(x, yr)
    else:  # the resampling and K1, K2 walk the same closed curve
        curve = _Curve(x, yr)
        shape = (_fourier_descriptors if kind == "ifd" else _freeman_chain_code)(curve)
        shares = _load_line_shares(curve)
    return np.concatenate([shape, shares, _position_terms(yr), roughness(yr), branch_profile(x, yr)], axis=1)
