"""Card quantities: static load lines, the downhole (pump) card computed from a surface card,
plunger strokes, pump fillage and production estimates.

The downhole card is computed by the diagnostic wave-equation method in Gibbs' form (Gibbs 1963,
SPE-588-PA; physics.md section 1): the surface position and load, as Fourier series over one
stroke, are carried down each taper of the damped rod string by the exact transfer matrix of
the damped wave equation for each harmonic, the static buoyant weight by the mean term.

In a deviated well the rod-tubing Coulomb drag mu N sign(v) is not linear in the card, so no
transfer matrix carries it. Following Gibbs (1992, SPE-22787; Everitt & Jennings 1992,
SPE-18189-PA do the same in finite differences) the series is carried down segment by segment,
and at each segment boundary the drag of the string around it (half a segment either side) is
taken out of the load: the velocity and tension there, from the series, give N (the soft-string
side force, :func:`rodpump.survey.side_force`) and the sign of the drag, and the load below the
boundary is the load above it less the drag, transformed back into the series.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .solver import taper_nodes, viscous_damping_coefficient
from .survey import ElementBend, element_bend, hanging_tension, is_deviated, side_force, true_vertical_depth
from .wells import Well

HARMONICS = 30  # Fourier harmonics carried down the string (higher ones are noise at the pump)
DRAG_SEGMENTS = 32  # segments over which a deviated string's drag is taken out, at their ends
STICK_SPEED_SHARE = 0.05  # [-] of a node's peak speed below which its drag ramps through zero


def static_load_lines(well: Well) -> tuple[float, float]:
    """(F_smax, F_smin) [N]: the upper and lower static load lines of the polished rod, seed
    Eq. 33: F_smin = F_R - F_rt, F_smax = F_R + Fo + F_rt, with F_rt the rod-tubing drag of a
    deviated well (0 in a vertical one) of the string pulled up under Fo and lowered under none
    (:func:`rodpump.survey.hanging_tension`)."""
    if not is_deviated(well.survey):
        return well.buoyant_rod_weight + well.fluid_load, well.buoyant_rod_weight
    string = _string_segments(well, DRAG_SEGMENTS)
    mu = well.survey.rod_tubing_friction
    upper, lower = (float(hanging_tension(load, string.node_axial_weight, string.node_weight, string.bend, mu, sense))
                    for load, sense in ((well.fluid_load, 1), (0.0, -1)))
    return upper, lower


def damping_per_taper(well: Well, viscosity: float | None = None) -> np.ndarray:
    """Viscous damping coefficient c [1/s] of each taper: the dimensionless nu as
    c = nu pi a_avg / 2L (physics.md section 1) plus the liquid's friction (seed Eq. 2).
    ``viscosity`` [Pa s] overrides the well's."""
    travel = sum(t.length / t.wave_speed for t in well.rods)
    c_nu = well.damping * np.pi * (well.rod_length / travel) / (2 * well.rod_length)
    mu = well.fluid.viscosity if viscosity is None else viscosity
    tubing_area = np.pi * well.tubing.inner_diameter**2 / 4
    return np.array([c_nu + viscous_damping_coefficient(mu, t.area, tubing_area) / (t.density * t.area)
                     for t in well.rods])


@dataclass(frozen=True)
class DownholeCard:
    """``position`` [m] plunger height above its lowest point, ``load`` [N] pump load (tension at
    the bottom of the string), both at the surface card's sample times; ``gross_stroke`` [m].
    Arrays (n,) for one card, (B, n) for a batch."""

    position: np.ndarray
    load: np.ndarray
    gross_stroke: np.ndarray | float


def downhole_card(position: np.ndarray, load: np.ndarray, well: Well, period: float | None = None,
                  harmonics: int = HARMONICS, viscosity: float | None = None) -> DownholeCard:
    """The pump card under surface cards ``position`` [m], ``load`` [N] of shape (n,) or (B, n),
    sampled at equal time steps over one stroke of ``period`` [s] (default: the well's).

    For harmonic k (omega = 2 pi k / T) the damped wave equation rho A u_tt = EA u_xx - c rho A u_t
    gives U'' = lambda^2 U, lambda^2 = (-omega^2 + i omega c) / a^2, and over a taper of length L
    [U, F](L) = [[cosh lL, sinh lL / (EA l)], [EA l sinh lL, cosh lL]] [U, F](0), with F = EA U_x
    the tension and u measured downwards. The mean load loses the taper's buoyant weight.
    """
    position = np.asarray(position, dtype=float)
    load = np.asarray(load, dtype=float)
    single = position.ndim == 1
    position, load = np.atleast_2d(position), np.atleast_2d(load)
    card = _downhole(position, load, [well], np.zeros(position.shape[0], dtype=int),
                     np.array([well.period if period is None else period]), harmonics, viscosity)
    if single:
        return DownholeCard(card.position[0], card.load[0], float(card.gross_stroke[0]))
    return card


def _downhole(position: np.ndarray, load: np.ndarray, wells: list[Well], well_of_card: np.ndarray,
              periods: np.ndarray, harmonics: int, viscosity: float | None) -> DownholeCard:
    """:func:`downhole_card` of cards (B, n) each under its own well, ``wells[well_of_card[b]]``,
    with stroke ``periods`` [s] per well: each card's series carried down its whole string by the
    string's transfer matrix per harmonic (:func:`_string_transfer`)."""
    n = position.shape[1]
    keep = min(harmonics, n // 2)
    deviated = [k for k, w in enumerate(wells) if is_deviated(w.survey)]
    # the downward displacement of the polished rod and its load in one transform, only the
    # harmonics carried down kept (irfft below takes the dropped ones as zero)
    U, F = np.fft.rfft(np.stack([-position, load]), axis=-1)[..., :keep + 1] / n
    strings = [_string_transfer(w, keep, float(p), viscosity) for w, p in zip(wells, periods)]
    matrix = np.array([m for m, _ in strings])[well_of_card]  # (B, 4, keep): m00, m01, m10, m11
    compliance, stretch, weight = np.array([statics for _, statics in strings])[well_of_card].T
    pump = np.empty((2,) + U.shape, dtype=complex)
    pump[0, :, 1:] = matrix[:, 0] * U[:, 1:] + matrix[:, 1] * F[:, 1:]
    pump[1, :, 1:] = matrix[:, 2] * U[:, 1:] + matrix[:, 3] * F[:, 1:]
    # the mean terms: the string's static stretch under the mean load, which loses each taper's
    # buoyant weight on the way down
    pump[0, :, 0] = U[:, 0] + F[:, 0] * compliance - stretch
    pump[1, :, 0] = F[:, 0] - weight
    u_pump, pump_load = np.fft.irfft(pump * n, n=n, axis=-1)
    for k in deviated:  # their strings carry the drag down segment by segment instead
        rows = np.flatnonzero(well_of_card == k)
        if rows.size:
            u_pump[rows], pump_load[rows] = _carry_with_drag(U[rows], F[rows], wells[k], float(periods[k]), n,
                                                             viscosity)
    plunger = -(u_pump - u_pump.max(axis=1, keepdims=True))  # height above the lowest point
    stroke = plunger.max(axis=1) - plunger.min(axis=1)  # np.ptp without its wrappers
    return DownholeCard(plunger, pump_load, stroke)


@dataclass(frozen=True)
class _StringSegments:
    """A rod string cut into segments for the drag: per segment (J,) its ``taper`` index,
    ``length`` [m] and ``axial_weight`` [N] (buoyant weight times cos(alpha)); per segment end (J + 1,) the ``node_weight`` [N] along the path and
    ``node_axial_weight`` [N] (times cos(alpha)) of the string around it (half a segment either
    side) and its ``bend`` (:class:`rodpump.survey.ElementBend`)."""

    taper: np.ndarray
    length: np.ndarray
    axial_weight: np.ndarray
    node_weight: np.ndarray
    node_axial_weight: np.ndarray
    bend: ElementBend


def _string_segments(well: Well, segments: int) -> _StringSegments:
    per_taper = taper_nodes(well, segments)
    taper = np.repeat(np.arange(len(well.rods)), per_taper)
    length = np.array([well.rods[t].length / per_taper[t] for t in taper])
    weight_per_length = np.array([well.rods[t].buoyant_weight_per_length(well.fluid.density) for t in taper])
    ends = np.concatenate([[0.0], np.cumsum(length)])
    vertical = np.diff(true_vertical_depth(well.survey, ends))

    def around(per_segment):  # half of each neighbouring segment's value
        node = np.zeros(per_segment.size + 1)
        node[:-1] += 0.5 * per_segment
        node[1:] += 0.5 * per_segment
        return node

    half = np.concatenate([[0.0], 0.5 * length]), np.concatenate([0.5 * length, [0.0]])
    bend = element_bend(well.survey, ends - half[0], ends + half[1])
    axial = weight_per_length * vertical
    return _StringSegments(taper, length, axial, around(weight_per_length * length), around(axial), bend)


def _taper_transfer(taper, damping: float, length: float, omega: np.ndarray):
    """The damped wave equation's transfer over ``length`` [m] of a taper at angular
    frequencies ``omega`` [1/s], as (ch, upper, lower) of [[ch, upper], [lower, ch]]
    (:func:`downhole_card`); ``damping`` c [1/s]."""
    lam = np.sqrt((-(omega**2) + 1j * omega * damping) / taper.wave_speed**2)
    EA = taper.youngs_modulus * taper.area
    ch, sh = np.cosh(lam * length), np.sinh(lam * length)
    return ch, sh / (EA * lam), EA * lam * sh


def _carry_with_drag(U: np.ndarray, F: np.ndarray, well: Well, period: float, n: int, viscosity: float | None):
    """The pump's displacement and load [m, N] (B, n) under surface series ``U``, ``F`` (B, K + 1)
    (harmonics 0..K of the downward displacement and the load, over ``n`` samples) in a deviated
    well: carried down :func:`_string_segments` by :func:`_taper_transfer`, the drag of the
    string around each segment end taken out of the load there (the module's docstring)."""
    keep = U.shape[1] - 1
    omega = 2 * np.pi * np.arange(1, keep + 1) / period
    string = _string_segments(well, DRAG_SEGMENTS)
    mu = well.survey.rod_tubing_friction
    damping = damping_per_taper(well, viscosity)
    spin = 1j * np.concatenate([[0.0], omega])  # d/dt of each harmonic
    U, F = U.copy(), F.copy()

    def less_drag(U, F, node):
        # below a massless slice, the load is the load above less the friction on it:
        # T_below = T_above + mu N sign(v), v downwards (the drag opposes the motion)
        tension = np.fft.irfft(F * n, n=n, axis=-1)
        velocity = np.fft.irfft(spin * U * n, n=n, axis=-1)
        normal = side_force(tension, string.node_weight[node], ElementBend(
            string.bend.turning[node], string.bend.sag[node], string.bend.across[node]))
        # at the dead centres the string sticks while the series' velocity ripples about zero:
        # the drag ramps through zero over a small share of the node's peak speed instead of
        # flipping with each ripple (5 % halves the error there against 0 on simulated cards)
        creep = STICK_SPEED_SHARE * np.max(np.abs(velocity), axis=-1, keepdims=True)
        return tension + mu * normal * velocity / np.maximum(np.abs(velocity), np.maximum(creep, 1e-12))

    tension = less_drag(U, F, 0)
    for j, (t, length) in enumerate(zip(string.taper, string.length)):
        F = np.fft.rfft(tension, axis=-1)[:, :keep + 1] / n
        taper = well.rods[t]
        ch, upper, lower = _taper_transfer(taper, damping[t], float(length), omega)
        EA = taper.youngs_modulus * taper.area
        axial = string.axial_weight[j]
        U_mean = U[:, 0] + (F[:, 0] - axial / 2) * length / EA
        U[:, 1:], F[:, 1:] = ch * U[:, 1:] + upper * F[:, 1:], lower * U[:, 1:] + ch * F[:, 1:]
        U[:, 0], F[:, 0] = U_mean, F[:, 0] - axial
        tension = less_drag(U, F, j + 1)
    return np.fft.irfft(U * n, n=n, axis=-1), tension


@lru_cache(maxsize=4096)
def _string_transfer(well: Well, harmonics: int, period: float, viscosity: float | None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The well's whole rod string as one transfer per harmonic: (4, K) complex m00, m01, m10, m11
    with [U, F](pump) = [[m00, m01], [m10, m11]] [U, F](surface) for harmonics 1 .. K of a stroke
    of ``period`` [s], the product of the tapers' matrices (top taper first, :func:`downhole_card`);
    and, for the mean terms, (compliance C = sum L / EA [m/N], D = sum (W_above + W / 2) L / EA [m],
    the string's buoyant weight [N]), with W a taper's buoyant weight and W_above that of the
    tapers above it: the pump sits C F - D lower than the polished rod under a mean load F, which
    falls by each taper's weight on the way down. Cached per well: a well's string seldom
    changes, and the intake carries every card down it."""
    omega = 2 * np.pi * np.arange(1, harmonics + 1) / period
    m00, m01 = np.ones(harmonics, dtype=complex), np.zeros(harmonics, dtype=complex)
    m10, m11 = np.zeros(harmonics, dtype=complex), np.ones(harmonics, dtype=complex)
    compliance = stretch = weight = 0.0
    for taper, damping in zip(well.rods, damping_per_taper(well, viscosity)):
        EA = taper.youngs_modulus * taper.area
        ch, upper, lower = _taper_transfer(taper, damping, taper.length, omega)  # [[ch, upper], [lower, ch]]
        m00, m01, m10, m11 = (ch * m00 + upper * m10, ch * m01 + upper * m11,
                              lower * m00 + ch * m10, lower * m01 + ch * m11)
        buoyant = taper.buoyant_weight_per_length(well.fluid.density) * taper.length
        # the taper stretches under the load at its top less half its own buoyant weight
        compliance += taper.length / EA
        stretch += (weight + buoyant / 2) * taper.length / EA
        weight += buoyant
    matrix = np.array([m00, m01, m10, m11])
    statics = np.array([compliance, stretch, weight])
    for array in (matrix, statics):
        array.setflags(write=False)
    return matrix, statics


def _percentiles(values: np.ndarray, shares) -> list[np.ndarray]:
    """np.percentile's linear interpolation along the last axis of (B, n), one sort for all
    (np.percentile's own per-call overhead dominates on 200-point cards)."""
    ordered = np.sort(values, axis=-1)
    out = []
    for share in shares:
        at = share * (values.shape[-1] - 1)
        low = int(np.floor(at))
        high = min(low + 1, values.shape[-1] - 1)
        out.append(ordered[..., low] + (at - low) * (ordered[..., high] - ordered[..., low]))
    return out


def pump_fillage(pump_position: np.ndarray, pump_load: np.ndarray) -> np.ndarray | float:
    """Pump fillage [-] from downhole cards (n,) or (B, n): the share of the downstroke the
    plunger travels before the load falls through the middle between its upper and lower load
    lines (the travelling valve opening on liquid); 1 for a full pump."""
    x = np.atleast_2d(np.asarray(pump_position, dtype=float))
    f = np.atleast_2d(np.asarray(pump_load, dtype=float))
    low = x.min(axis=1)
    fill = _fillage(x, f, low, x.max(axis=1) - low)
    return float(fill[0]) if np.ndim(pump_position) == 1 else fill


def _fillage(x: np.ndarray, f: np.ndarray, low: np.ndarray, stroke: np.ndarray) -> np.ndarray:
    """:func:`pump_fillage` of (B, n) cards whose lowest position ``low`` and stroke (largest
    minus lowest position) [m] are known."""
    rows, n = x.shape
    upper, lower = _percentiles(f, (0.9, 0.1))
    middle = 0.5 * (upper + lower)
    top = np.argmax(x, axis=1)
    falls = (np.arange(n)[None, :] >= top[:, None]) & (f < middle[:, None])  # after the top
    first = np.argmax(falls, axis=1)  # 0 where it falls only after wrapping (no True in the row)
    at = x[np.arange(rows), first]
    # np.minimum/np.maximum: np.clip's wrappers cost more than clipping one number a card
    return np.minimum(np.maximum((at - low) / np.maximum(stroke, 1e-9), 0.0), 1.0)


def effective_stroke(pump_position: np.ndarray, pump_load: np.ndarray):
    """Effective plunger stroke [m] = fillage x gross stroke (the travel that displaces liquid)."""
    return pump_fillage(pump_position, pump_load) * np.ptp(pump_position, axis=-1)


def pump_displacement(well: Well, plunger_stroke):
    """Liquid rate [m3/d] of a full, tight pump: Q = 1440 N A_p S_p (physics.md section 3)."""
    return 1440.0 * well.strokes_per_minute * well.pump.plunger_area * plunger_stroke


def card_analyses(positions: np.ndarray, loads: np.ndarray, well: Well | Sequence[Well]) -> dict[str, np.ndarray]:
    """The card quantities a diagnosis answer carries, for cards (B, n) at equal time steps over
    one stroke under ``well`` (one for all cards, or one per card): one array (B,) per quantity,
    keyed in SI with the unit as suffix."""
    return _analyses(positions, loads, well)[0]


def _analyses(positions, loads, well: Well | Sequence[Well]) -> tuple[dict[str, np.ndarray], DownholeCard]:
    positions, loads = np.atleast_2d(positions), np.atleast_2d(loads)
    rows = loads.shape[0]
    if isinstance(well, Well):
        wells, well_of_card = [well], np.zeros(rows, dtype=int)
    else:  # each distinct well once, in order of first appearance
        distinct = {id(w): w for w in well}
        position_of = {key: p for p, key in enumerate(distinct)}
        wells, well_of_card = list(distinct.values()), np.array([position_of[id(w)] for w in well], dtype=int)
    pump = _downhole(positions, loads, wells, well_of_card, np.array([w.period for w in wells]), HARMONICS, None)
    fill = _fillage(pump.position, pump.load, pump.position.min(axis=1), pump.gross_stroke)
    effective = fill * pump.gross_stroke
    f_smax, f_smin = (np.array(line)[well_of_card] for line in zip(*(static_load_lines(w) for w in wells)))
    # the liquid rate of each card's well per metre of plunger stroke [m3/d/m], and its stroke [m]
    rate_per_metre = np.array([pump_displacement(w, 1.0) for w in wells])[well_of_card]
    stroke_length = np.array([w.stroke_length for w in wells])[well_of_card]
    return {
        "static_load_max_n": f_smax,
        "static_load_min_n": f_smin,
        "polished_rod_load_max_n": loads.max(axis=1),
        "polished_rod_load_min_n": loads.min(axis=1),
        "gross_plunger_stroke_m": pump.gross_stroke,
        "effective_plunger_stroke_m": effective,
        "pump_fillage": fill,
        "theoretical_displacement_m3_per_day": rate_per_metre * stroke_length,
        "liquid_rate_estimate_m3_per_day": rate_per_metre * effective,
    }, pump


def card_analysis(position: np.ndarray, load: np.ndarray, well: Well) -> dict:
    """:func:`card_analyses` of one card (n,) as plain numbers, with its downhole card."""
    columns, pump = _analyses(position, load, well)
    values = {k: float(v[0]) for k, v in columns.items()}
    values["downhole_card"] = {"position_m": np.round(pump.position[0], 4).tolist(),
                               "load_n": np.round(pump.load[0], 1).tolist()}
    return values
