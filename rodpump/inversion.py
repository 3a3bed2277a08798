"""Production-rate inversion (seed section 3.2): identify the diagnosed condition's fault
parameter (and the damping, a well-calibration parameter) that make the simulator's card match
the measured one, then take the liquid rate from the simulator (Eq. 29).

Objective: the seed's card difference (Eq. 43),
    f(X) = integral |F(t) - L_PRS(X, t)| |dS_A| / (2 S (F_max - F_min)),
over the feasible region narrowed by the diagnosis (Eq. 44). Search: a coarse grid over the
fault parameter x damping, simulated in one batch; a finer grid around the best point, again one
batch; a parabola through the best three values of the refined curve (the seed's Fig. 5 idea of
an analytic approximation of f); one last simulation at the optimum.

What the card itself says is used rather than what the well's registration says (issue 15,
item 6): the stroke period from the card's sample times (a 10 % speed error is a 10 % rate
error), the card's own polished-rod position trace as the simulated string's surface motion
(so the unit's kinematics need not be right), and the load cell's gain and offset as nuisance
parameters, fitted per candidate in closed form before the card difference is taken
(:func:`load_calibration`: a 2 % gain error moves Q by 8 % otherwise).

The rate (Eq. 29: 1440 N V per day) is for 24 h of pumping; the daily rate an operator counts is
that times the well's pumping hours per day over 24 (issue 15, item 8).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from .analysis import downhole_card
from .cards import prepare_card
from .conditions import BY_ID, FaultParameters, fault_parameters
from .kinematics import MEASURED_TRACE_HARMONICS, measured_position
from .solver import Perturbation, simulate
from .wells import Well

BBL = 0.158987294928  # [m3]
POINTS = 200
#: Samples of the band-limited surface trace handed to the simulator (as a measured unit's motion
#: is evaluated, rodpump.kinematics.polished_rod_position: fine enough that its linear
#: interpolation at the simulator's time steps adds no kinks of its own).
TRACE_SAMPLES = 2048
#: Plausible load-cell gains [-]: a calibrated cell reads within a few per cent (the measurement
#: model's +-3 %, rodpump.dataset.MEASUREMENT_ERROR); a fit beyond these would trade the card's
#: shape (the fault) for its scale.
LOAD_GAIN_LIMITS = (0.9, 1.1)
HOURS_PER_DAY = 24.0  # [h] the rate of Eq. 29 is a day of pumping

#: Identified parameter and its feasible range per condition (the seed's X_Ds, Eq. 44); the
#: normal card's own parameter is the damping factor. A pump that tags its stop at the top or
#: the bottom of the stroke still fills and delivers as a sound one: its card is fitted by the
#: overtravel (the tag's load spike), and its rate is that pump's. A valve leak is searched up to
#: 1.5 of the plunger's displacement, short of its training range's severe end
#: (rodpump.conditions): from 1.1 to about pi/2, depending on the well, the pump delivers
#: nothing (the other valve no longer opens; within 0.5 % of a sound pump's rate at 1.5 on the
#: example wells), so a stronger leak's card is fitted at that bound with the same rate, nil.
FEASIBLE: dict[str, tuple[str, float, float]] = {
    "normal": ("damping", 0.3, 3.0),
    "gas_influence": ("gas_fraction", 0.0, 0.7),
    "insufficient_liquid": ("liquid_supply", 0.2, 1.0),
    "standing_valve_leak": ("sv_leak", 0.0, 1.5),
    "traveling_valve_leak": ("tv_leak", 0.0, 1.5),
    "top_pump_bump": ("top_overtravel", 0.0, 0.45),
    "bottom_pump_bump": ("bottom_overtravel", 0.0, 0.45),
    "sand_production": ("damping", 0.3, 3.0),
}
#: Conditions whose card is fitted as another's. Sand's impulses land where the stroke's grains
#: happen to, which no fit follows; they jolt the load but leave the pump filling and delivering
#: as a sound one, so its card is fitted as the sound pump's, the impulses left in the misfit.
#: The impulses do change how far the plunger travels (they set the string ringing: up to 16 %
#: further on a stretchy string), which the sound pump's fit cannot: the rate is taken at the
#: plunger stroke the card itself gives (:func:`_measured_stroke_share`).
FITTED_AS: dict[str, str] = {"sand_production": "normal"}
DAMPING_FACTORS = (0.7, 1.0, 1.4)  # coarse damping calibration around the well's nu


@dataclass(frozen=True)
class Inversion:
    condition: str
    parameter: str | None
    value: float | None
    value_range: tuple[float, float] | None
    damping_factor: float | None
    liquid_rate: float  # [m3/d]
    liquid_rate_range: tuple[float, float]
    fit_error: float | None
    best_fit_position: np.ndarray | None
    best_fit_load: np.ndarray | None
    simulations: int
    seconds: float
    reason: str | None = None
    stroke_period: float | None = None  # [s]
    stroke_period_source: str | None = None  # "time_s" (the card's sample times) or "registered"
    load_gain: float | None = None  # [-] measured ~= gain x simulated + offset
    load_offset: float | None = None  # [N]
    pumping_hours_per_day: float = HOURS_PER_DAY  # [h/d]
    pumping_hours_source: str = "default"  # "well" (its pumping_hours_per_day), "cards" (its card stream) or "default" (24 h)
    water_cut: float | None = None  # [-] the well's, for the daily oil and water rates
    converged: bool | None = None  # the best fit at periodic steady state (None: nothing simulated)

    @property
    def daily_liquid_rate(self) -> float:
        """The liquid rate [m3/d] over the well's pumping hours of a day: the 24 h rate times
        hours / 24 (issue 15, item 8: what a well test counts)."""
        return self.liquid_rate * self.pumping_hours_per_day / HOURS_PER_DAY

    def as_dict(self) -> dict:
        return {
            "condition": self.condition,
            "parameter": self.parameter,
            "value": self.value,
            "value_range": self.value_range,
            "damping_factor": self.damping_factor,
            "liquid_rate_m3_per_day": self.liquid_rate,
            "liquid_rate_bbl_per_day": self.liquid_rate / BBL,
            "liquid_rate_range_m3_per_day": self.liquid_rate_range,
            # the same 24 h rate under a name that says so, and the daily rate at the well's hours
            "liquid_rate_24h_m3_per_day": self.liquid_rate,
            "liquid_rate_24h_bbl_per_day": self.liquid_rate / BBL,
            "daily_liquid_rate_m3_per_day": self.daily_liquid_rate,
            "daily_liquid_rate_bbl_per_day": self.daily_liquid_rate / BBL,
            "pumping_hours_per_day": self.pumping_hours_per_day,
            "pumping_hours_source": self.pumping_hours_source,
            # the daily liquid split at the registered water cut, as a well test reports it
            "water_cut": self.water_cut,
            "daily_oil_rate_m3_per_day": None if self.water_cut is None else self.daily_liquid_rate * (1 - self.water_cut),
            "daily_water_rate_m3_per_day": None if self.water_cut is None else self.daily_liquid_rate * self.water_cut,
            "stroke_period_s": self.stroke_period,
            "stroke_period_source": self.stroke_period_source,
            "load_gain": self.load_gain,
            "load_offset_n": self.load_offset,
            "fit_error": self.fit_error,
            "converged": self.converged,
            "best_fit_card": None if self.best_fit_position is None else {
                "position_m": np.round(self.best_fit_position, 4).tolist(),
                "load_n": np.round(self.best_fit_load, 1).tolist()},
            "simulations": self.simulations,
            "seconds": round(self.seconds, 3),
            "reason": self.reason,
        }


def card_difference(position: np.ndarray, load: np.ndarray, simulated_load: np.ndarray) -> np.ndarray:
    """Seed Eq. 43 between a measured card (position [m], load [N]) and simulated loads (B, n) at
    the same equal time steps from bottom dead centre: |F - L| weighted by |dS|, over 2 S (Fmax - Fmin)."""
    ds = np.abs(np.diff(np.append(position, position[0])))
    span = 2 * max(np.ptp(position), 1e-9) * max(np.ptp(load), 1e-9)
    return np.sum(np.abs(simulated_load - load[None, :]) * ds[None, :], axis=1) / span


def load_calibration(position: np.ndarray, load: np.ndarray, simulated_load: np.ndarray,
                     gain_limits: tuple[float, float] = LOAD_GAIN_LIMITS) -> tuple[np.ndarray, np.ndarray]:
    """The load cell's gain g [-] and offset o [N] (B,) that make simulated loads (B, n) [N] read
    as a measured card (position [m], load [N], same equal time steps): measured ~= g L + o, by
    weighted least squares with the weights of seed Eq. 43 (|dS|, the card's position steps), in
    closed form (the normal equations of a straight-line fit); g held within ``gain_limits`` [-],
    o then the best offset at that g. Least squares rather than Eq. 43's L1 norm: it has a
    closed form, and a card's noise is what it averages well."""
    w = np.abs(np.diff(np.append(position, position[0])))
    w = w / max(w.sum(), 1e-12)
    mean_sim = simulated_load @ w
    mean_measured = float(load @ w)
    centred = simulated_load - mean_sim[:, None]
    variance = (centred**2) @ w
    covariance = centred @ (w * (load - mean_measured))
    gain = np.clip(covariance / np.maximum(variance, 1e-12), *gain_limits)
    return gain, mean_measured - gain * mean_sim


def parabola_minimum(values: np.ndarray, errors: np.ndarray) -> float:
    """The minimum of the parabola through the best grid point of ``errors`` over increasing
    ``values`` and its two neighbours (the seed's Fig. 5: an analytic approximation of the
    objective instead of more simulations), kept between those neighbours; the best point itself
    where the three do not curve upwards. ``values`` in the unit of the searched parameter."""
    values, errors = np.asarray(values, dtype=float), np.asarray(errors, dtype=float)
    k = int(np.clip(np.argmin(errors), 1, len(values) - 2))
    a, b, _ = np.polyfit(values[k - 1:k + 2], errors[k - 1:k + 2], 2)
    return float(np.clip(-b / (2 * a), values[k - 1], values[k + 1])) if a > 0 else float(values[k])


def _faults(condition: str, parameter: str, values: np.ndarray) -> FaultParameters:
    base = fault_parameters([FITTED_AS.get(condition, condition)] * len(values), np.zeros(len(values)))
    if parameter == "damping":
        return base
    return replace(base, **{parameter: np.asarray(values, dtype=float)})


@dataclass(frozen=True)
class _Motion:
    """The surface motion a card gives: its stroke rate and stroke as factors on the well's
    (``speed``, ``stroke`` [-], Perturbation's) and its band-limited position trace [m]."""

    speed: float
    stroke: float
    trace: np.ndarray


def _card_motion(well: Well, position: np.ndarray, period: float) -> _Motion:
    """The card's polished-rod motion (position [m] at equal time steps from bottom dead centre)
    at stroke period ``period`` [s]: its trace band-limited as a measured unit's is (the samples'
    noise and encoder steps would shake the simulated string), and its stroke."""
    trace = measured_position(np.arange(TRACE_SAMPLES) / TRACE_SAMPLES, position, MEASURED_TRACE_HARMONICS)
    return _Motion(well.period / period, float(np.ptp(trace)) / well.stroke_length, trace)


def _simulate(well, condition, parameter, values, damping, motion: _Motion):
    faults = _faults(condition, parameter, values)
    n = len(values)
    damping = np.asarray(damping * np.asarray(values) if parameter == "damping" else damping, dtype=float)
    perturbation = replace(Perturbation.none(n), damping=np.broadcast_to(damping, (n,)).astype(float),
                           speed=np.full(n, motion.speed), stroke=np.full(n, motion.stroke))
    return simulate(well, faults, perturbation, points=POINTS, surface_trace=motion.trace)


def _measured_stroke_share(well: Well, period: float, x: np.ndarray, f: np.ndarray,
                           fitted_position: np.ndarray, fitted_load: np.ndarray) -> float:
    """The plunger stroke under the measured surface card (``x`` [m], ``f`` [N]) over the one under
    its best-fit card (``fitted_position`` [m], ``fitted_load`` [N], read through the same load
    cell), each the range of the pump position of its downhole card (Gibbs 1963,
    :func:`rodpump.analysis.downhole_card`) at stroke ``period`` [s]: the same computation on
    both, so that what it leaves out cancels. A pump that fills and delivers as a sound one
    moves liquid in proportion to its plunger's stroke (seed Eq. 29, 1440 N A_p S_p)."""
    strokes = np.ptp(downhole_card(np.stack([x, fitted_position]), np.stack([f, fitted_load]), well, period).position,
                     axis=1)
    return float(strokes[0] / max(strokes[1], 1e-9))


def _fitted(x, f, simulated_load, gain_limits):
    """Card differences (Eq. 43) of simulated loads (B, n) [N] read through their best load-cell
    calibration, with that gain [-] and offset [N]."""
    gain, offset = load_calibration(x, f, simulated_load, gain_limits)
    return card_difference(x, f, gain[:, None] * simulated_load + offset[:, None]), gain, offset


#: What the card stream must hold before its stamps say how long a well pumps: cards at least
#: this many, over at least this share of the day before the card.
STREAM_MIN_CARDS = 12
STREAM_MIN_SPAN_SHARE = 0.5
#: A gap between consecutive cards longer than this many posting intervals is a stop.
STREAM_STOP_GAP = 2.0
SECONDS_PER_DAY = 86400.0


def pumping_hours_from_stamps(stamps, until: float, window: float = SECONDS_PER_DAY) -> float | None:
    """The hours per day [h/d] a well pumped, from the measurement stamps [s] of the cards it sent
    in the ``window`` [s] up to ``until`` [s] (issue 15, item 8: the card stream's timestamps).

    A controller posts a card at a steady interval while its well runs and none while the well
    stands (a pump-off controller's idle time, a shut-in): the posting interval is the median gap
    between consecutive cards, and each gap longer than :data:`STREAM_STOP_GAP` intervals is a
    stop of the gap less one interval. The hours are the running share of the time the stamps
    cover (first card to last, plus one interval) times 24. None where the stream says too
    little (fewer than :data:`STREAM_MIN_CARDS` cards, or covering less than
    :data:`STREAM_MIN_SPAN_SHARE` of the window)."""
    t = np.sort(np.asarray(stamps, dtype=float))
    t = t[(t > until - window) & (t <= until)]
    if t.size < STREAM_MIN_CARDS:
        return None
    gaps = np.diff(t)
    interval = float(np.median(gaps))
    covered = float(t[-1] - t[0] + interval)
    if interval <= 0 or covered < STREAM_MIN_SPAN_SHARE * window:
        return None
    stopped = float(np.sum(gaps[gaps > STREAM_STOP_GAP * interval] - interval))
    return float(np.clip(HOURS_PER_DAY * (1.0 - stopped / covered), 0.0, HOURS_PER_DAY))


def _pumping_hours(well: Well, from_cards: float | None = None) -> tuple[float, str]:
    """The well's pumping hours per day [h/d] and their source: its own; else those of its card
    stream (``from_cards``, :func:`pumping_hours_from_stamps`); else 24 h."""
    if well.pumping_hours_per_day is not None:
        return well.pumping_hours_per_day, "well"
    if from_cards is not None and from_cards > 0:
        return from_cards, "cards"
    return HOURS_PER_DAY, "default"


def invert(well: Well, position, load, condition: str, time_s=None,
           progress: Callable[[str, float], None] | None = None,
           gain_limits: tuple[float, float] = LOAD_GAIN_LIMITS,
           stream_pumping_hours: float | None = None) -> Inversion:
    """Identify the fault parameter of ``condition`` from a measured card (position [m], load [N],
    optional sample times ``time_s`` [s]) and return the liquid rate. Conditions that stop
    production (failures, sticking, rod parting, tubing leak, gas lock) return Q = 0 with the reason.

    The simulated cards run at the card's own stroke period (from ``time_s``, else the
    registered one), are driven by the card's own position trace, and are compared with the card
    through their best load-cell gain (within ``gain_limits`` [-]) and offset
    (:func:`load_calibration`). The daily rate is over the well's pumping hours, else those of
    its card stream (``stream_pumping_hours`` [h/d], :func:`pumping_hours_from_stamps`)."""
    from .calibration import stroke_period  # noqa: PLC0415 - calibration imports this module

    started = time.perf_counter()
    report = progress or (lambda stage, fraction: None)
    hours, hours_source = _pumping_hours(well, stream_pumping_hours)
    spec = BY_ID.get(condition)
    if spec is None:
        raise ValueError(f"condition: unknown {condition!r}")
    if not spec.produces:
        return Inversion(condition, None, None, None, None, 0.0, (0.0, 0.0), None, None, None, 0,
                         time.perf_counter() - started, reason=f"{spec.name}: the pump delivers nothing to surface",
                         pumping_hours_per_day=hours, pumping_hours_source=hours_source,
                         water_cut=well.fluid.water_cut)
    if condition not in FEASIBLE:
        raise ValueError(f"condition: no production inversion for {condition!r} "
                         f"(invertible: {', '.join(FEASIBLE)})")
    parameter, low, high = FEASIBLE[condition]
    x, f = prepare_card(position, load, time_s, POINTS)
    period, period_source = stroke_period([] if time_s is None else [{"time_s": time_s}], well.period)
    motion = _card_motion(well, x, period)

    # 1. coarse grid: parameter x damping, one batch
    report("coarse search", 0.05)
    grid = np.linspace(low, high, 16)
    dampings = (1.0,) if parameter == "damping" else DAMPING_FACTORS
    values = np.tile(grid, len(dampings))
    damping = np.repeat(dampings, len(grid))
    coarse = _simulate(well, condition, parameter, values, damping, motion)
    errors = _fitted(x, f, coarse.load, gain_limits)[0]
    best = int(np.argmin(errors))
    best_damping = float(damping[best])

    # 2. fine grid around the best coarse value at its damping, one batch
    report("refining", 0.5)
    step = grid[1] - grid[0]
    fine = np.linspace(max(low, values[best] - step), min(high, values[best] + step), 13)
    refined = _simulate(well, condition, parameter, fine, best_damping, motion)
    fine_errors = _fitted(x, f, refined.load, gain_limits)[0]

    # 3. parabola through the best three points of the refined curve
    optimum = parabola_minimum(fine, fine_errors)

    # 4. the answer: one simulation at the optimum
    report("simulating the best fit", 0.85)
    final = _simulate(well, condition, parameter, np.array([optimum]), best_damping, motion)
    fits, gain, offset = _fitted(x, f, final.load, gain_limits)
    fit = float(fits[0])
    best_fit_load = gain[0] * final.load[0] + offset[0]  # as the load cell would read it
    # uncertainty: the refined values whose fit is within 10 % of the best
    near = fine_errors <= max(fit, fine_errors.min()) * 1.10
    rates = np.append(refined.liquid_rate[near], final.liquid_rate[0])
    if condition in FITTED_AS:
        rates = rates * _measured_stroke_share(well.with_changes(damping=well.damping * best_damping * optimum),
                                               period, x, f, final.position[0], best_fit_load)
    report("done", 1.0)
    return Inversion(
        condition=condition, parameter=parameter,
        value=optimum * (best_damping if parameter == "damping" else 1.0),
        value_range=(float(min(fine[near].min(), optimum)), float(max(fine[near].max(), optimum))),
        damping_factor=optimum if parameter == "damping" else best_damping,
        liquid_rate=float(rates[-1]), liquid_rate_range=(float(rates.min()), float(rates.max())),
        # the best-fit card as the load cell would read it, to overlay on the measured one
        fit_error=fit, best_fit_position=final.position[0], best_fit_load=best_fit_load,
        simulations=len(values) + len(fine) + 1, seconds=time.perf_counter() - started,
        stroke_period=period, stroke_period_source=period_source,
        load_gain=float(gain[0]), load_offset=float(offset[0]),
        pumping_hours_per_day=hours, pumping_hours_source=hours_source, water_cut=well.fluid.water_cut,
        converged=bool(final.converged[0]),
        reason=f"fitted as a {BY_ID[FITTED_AS[condition]].name} pump's card, at the plunger stroke the card gives"
        if condition in FITTED_AS else None,
    )
