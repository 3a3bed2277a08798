"""Production-rate inversion (seed section 3.2): identify the diagnosed condition's fault
parameter (and the damping, a well-calibration parameter) that make the simulator's card match
the measured one, then take the liquid rate from the simulator (Eq. 29).

Objective: the seed's card difference (Eq. 43),
    f(X) = integral |F(t) - L_PRS(X, t)| |dS_A| / (2 S (F_max - F_min)),
over the feasible region narrowed by the diagnosis (Eq. 44). Search: a coarse grid over the
fault parameter x damping, simulated in one batch; a finer grid around the best point, again one
batch; a parabola through the best three values of the refined curve (the seed's Fig. 5 idea of
an analytic approximation of f); one last simulation at the optimum.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from .cards import prepare_card
from .conditions import BY_ID, FaultParameters, fault_parameters
from .solver import Perturbation, simulate
from .wells import Well

BBL = 0.158987294928  # [m3]
POINTS = 200

#: Identified parameter and its feasible range per condition (the seed's X_Ds, Eq. 44); the
#: normal card's own parameter is the damping factor.
FEASIBLE: dict[str, tuple[str, float, float]] = {
    "normal": ("damping", 0.3, 3.0),
    "gas_influence": ("gas_fraction", 0.0, 0.7),
    "insufficient_liquid": ("gas_fraction", 0.02, 0.9),
    "standing_valve_leak": ("sv_leak", 0.0, 1.5),
    "traveling_valve_leak": ("tv_leak", 0.0, 1.5),
}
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
            "fit_error": self.fit_error,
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
    base = fault_parameters([condition] * len(values), np.zeros(len(values)))
    if parameter == "damping":
        return base
    return replace(base, **{parameter: np.asarray(values, dtype=float)})


def _simulate(well, condition, parameter, values, damping):
    faults = _faults(condition, parameter, values)
    n = len(values)
    damping = np.asarray(damping * np.asarray(values) if parameter == "damping" else damping, dtype=float)
    perturbation = replace(Perturbation.none(n), damping=np.broadcast_to(damping, (n,)).astype(float))
    return simulate(well, faults, perturbation, points=POINTS)


def invert(well: Well, position, load, condition: str, time_s=None,
           progress: Callable[[str, float], None] | None = None) -> Inversion:
    """Identify the fault parameter of ``condition`` from a measured card (position [m], load [N],
    optional sample times [s]) and return the liquid rate. Conditions that stop production
    (failures, sticking, rod parting, tubing leak, gas lock) return Q = 0 with the reason."""
    started = time.perf_counter()
    report = progress or (lambda stage, fraction: None)
    spec = BY_ID.get(condition)
    if spec is None:
        raise ValueError(f"condition: unknown {condition!r}")
    if not spec.produces:
        return Inversion(condition, None, None, None, None, 0.0, (0.0, 0.0), None, None, None, 0,
                         time.perf_counter() - started, reason=f"{spec.name}: the pump delivers nothing to surface")
    if condition not in FEASIBLE:
        raise ValueError(f"condition: no production inversion for {condition!r} "
                         f"(invertible: {', '.join(FEASIBLE)})")
    parameter, low, high = FEASIBLE[condition]
    x, f = prepare_card(position, load, time_s, POINTS)

    # 1. coarse grid: parameter x damping, one batch
    report("coarse search", 0.05)
    grid = np.linspace(low, high, 16)
    dampings = (1.0,) if parameter == "damping" else DAMPING_FACTORS
    values = np.tile(grid, len(dampings))
    damping = np.repeat(dampings, len(grid))
    coarse = _simulate(well, condition, parameter, values, damping)
    errors = card_difference(x, f, coarse.load)
    best = int(np.argmin(errors))
    best_damping = float(damping[best])

    # 2. fine grid around the best coarse value at its damping, one batch
    report("refining", 0.5)
    step = grid[1] - grid[0]
    fine = np.linspace(max(low, values[best] - step), min(high, values[best] + step), 13)
    refined = _simulate(well, condition, parameter, fine, best_damping)
    fine_errors = card_difference(x, f, refined.load)

    # 3. parabola through the best three points of the refined curve
    optimum = parabola_minimum(fine, fine_errors)

    # 4. the answer: one simulation at the optimum
    report("simulating the best fit", 0.85)
    final = _simulate(well, condition, parameter, np.array([optimum]), best_damping)
    fit = float(card_difference(x, f, final.load)[0])
    # uncertainty: the refined values whose fit is within 10 % of the best
    near = fine_errors <= max(fit, fine_errors.min()) * 1.10
    rates = np.append(refined.liquid_rate[near], final.liquid_rate[0])
    report("done", 1.0)
    return Inversion(
        condition=condition, parameter=parameter,
        value=optimum * (best_damping if parameter == "damping" else 1.0),
        value_range=(float(min(fine[near].min(), optimum)), float(max(fine[near].max(), optimum))),
        damping_factor=optimum if parameter == "damping" else best_damping,
        liquid_rate=float(final.liquid_rate[0]), liquid_rate_range=(float(rates.min()), float(rates.max())),
        fit_error=fit, best_fit_position=final.position[0], best_fit_load=final.load[0],
        simulations=len(values) + len(fine) + 1, seconds=time.perf_counter() - started,
    )
