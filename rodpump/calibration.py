"""Per-well calibration on the well's own measured cards (issue 12, part 7).

Before a well's training set is simulated, its operating point is fitted to its recent measured
surface cards, so that the simulated cards look like the ones its controller sends:

- the polished-rod motion: the cards' mean position trace against time drives the simulation
  (a ``measured`` pumping unit, :func:`rodpump.kinematics.measured_position`; physics.md
  section 2: a measured card carries its own position trace). It covers any pumping unit,
  including geometries the kinematics do not describe (Mark II, air-balanced, hydraulic);
- the stroke rate: from the cards' sample times (``time_s``), else from the measurement stamps of
  consecutive strokes (``measured_at_epoch``), else the registered one;
- the pump intake pressure: from the pump card's fluid load, the gap between the upper and the
  lower load line of the downhole card (analysis.downhole_card, Gibbs 1963),
  ``dF = A_p (p_d - p_s)`` (seed Eq. 33's fluid load; physics.md section 4's Fo);
- the rod damping: the dimensionless nu at which the simulator's surface card fits the measured
  ones best by the seed's card difference (Eq. 43, :func:`rodpump.inversion.card_difference`),
  a log grid simulated in one batch and a parabola through the best three (seed Fig. 5,
  :func:`rodpump.inversion.parabola_minimum`) -- the inversion's machinery, with the normal
  card's damping as its parameter;
- the load offset: how far the cards' mean load sits from the simulated normal card's
  (:func:`load_offset`), which the training cards then carry as their load cell's offset;
- the model's misfit: what the simulated normal card at the fitted operating point still misses
  of the cards in their first six harmonics (:func:`model_misfit`), which the training cards
  then carry as a random smooth load error of up to that size (``model_misfit`` of
  :data:`rodpump.dataset.MEASUREMENT_ERROR`): where the simulator cannot draw this well's card,
  its normal class must be as wide as the miss;
- the load noise seen in the cards: a robust estimate of white noise from the second
  differences of the load (the median absolute deviation, Donoho & Johnstone 1994, Biometrika
  81(3), applied to the finest-scale differences), as a share of the fluid load -- the unit of
  :data:`rodpump.dataset.MEASUREMENT_ERROR`'s ``noise``.

A cards' set is assumed to be mostly from the well's normal operation; each quantity is a median
over the cards (the damping fits all of them at once), so a few faulty cards move it little.
Pure numpy; SI inside: positions [m], loads [N], times [s], pressures [Pa].
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .analysis import downhole_card
from .card_statistics import ripple
from .cards import measured_cards, prepare_cards, sampled_period
from .conditions import fault_parameters
from .dataset import MODEL_MISFIT_BAND
from .inversion import card_difference, parabola_minimum
from .solver import Perturbation, simulate
from .wells import PumpingUnit, Well

POINTS = 200  # samples per prepared card
#: Damping factors nu searched (log grid; wells.py accepts 0.005 - 2; 0.05-0.15 is typical,
#: physics.md section 1, and vendors use almost none on some wells, issue 12).
DAMPING_GRID = tuple(float(v) for v in np.geomspace(0.005, 0.6, 10))
DAMPING_LIMITS = (0.005, 2.0)
#: A stroke period from consecutive measurement stamps is believed within these shares of the
#: registered one (stamps farther apart are not consecutive strokes).
PERIOD_FROM_STAMPS = (0.6, 1.6)
#: Shares of the plunger's travel over which a load line is read (away from the valve events).
LOAD_LINE_BAND = {"up": (0.3, 0.8), "down": (0.2, 0.6)}


@dataclass(frozen=True)
class Calibration:
    """A well's operating point for its training set and where it came from.

    ``well`` the well to simulate; ``source`` ``"registered"`` (no cards) or ``"cards"``;
    ``values`` the fitted quantities (SI, unit-suffixed keys) and how each was obtained.
    """

    well: Well
    source: str
    values: dict = field(default_factory=dict)

    def as_meta(self) -> dict:
        """The model metadata's record of it: ``calibration_source`` and ``calibration``."""
        return {"calibration_source": self.source, "calibration": self.values or None}


def registered(well: Well) -> Calibration:
    """No cards yet: the registered parameters as they are."""
    return Calibration(well, "registered", {})


def stroke_period(cards: Sequence[Mapping], registered_period: float) -> tuple[float, str]:
    """The stroke period [s] and its source: the median over cards with sample times ``time_s``
    [s] of (last - first + one median step), where at least half the cards have them (a stream
    of timed cards; one timed card among untimed ones is no stream, and a median of one is that
    card alone); else the median gap of consecutive ``measured_at_epoch`` [s] stamps when it is
    one stroke (within :data:`PERIOD_FROM_STAMPS` of ``registered_period`` [s]); else
    ``registered_period``."""
    spans = []
    for card in cards:
        t = card.get("time_s")
        if t is not None and len(t) > 2:
            spans.append(sampled_period(np.sort(np.asarray(t, dtype=float))))
    if spans and 2 * len(spans) >= len(cards):
        return float(np.median(spans)), "time_s"
    stamps = np.sort([c["measured_at_epoch"] for c in cards if c.get("measured_at_epoch") is not None])
    if stamps.size > 1:
        gap = float(np.median(np.diff(stamps)))
        if PERIOD_FROM_STAMPS[0] * registered_period <= gap <= PERIOD_FROM_STAMPS[1] * registered_period:
            return gap, "measured_at"
    return float(registered_period), "registered"


def load_lines(pump_position: np.ndarray, pump_load: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Upper and lower load line [N] of downhole cards (B, n) in time order from bottom dead
    centre (plunger position [m], load [N]): the median load over the middle of the upstroke and
    of the downstroke (:data:`LOAD_LINE_BAND`, shares of the plunger's travel), away from the
    valve events and the stress-wave ringing at the dead points."""
    x, f = np.atleast_2d(pump_position), np.atleast_2d(pump_load)
    low = x.min(axis=1, keepdims=True)
    share = (x - low) / np.maximum(x.max(axis=1, keepdims=True) - low, 1e-9)
    top = np.argmax(x, axis=1)[:, None]
    index = np.arange(x.shape[1])[None, :]
    up = (index <= top) & (share >= LOAD_LINE_BAND["up"][0]) & (share <= LOAD_LINE_BAND["up"][1])
    down = (index > top) & (share >= LOAD_LINE_BAND["down"][0]) & (share <= LOAD_LINE_BAND["down"][1])
    upper = np.array([np.median(row[m]) if m.any() else np.max(row) for row, m in zip(f, up)])
    lower = np.array([np.median(row[m]) if m.any() else np.min(row) for row, m in zip(f, down)])
    return upper, lower


def noise_level(load: np.ndarray) -> np.ndarray:
    """White load noise sigma [N] of cards (B, n) at equal time steps: 1.4826 MAD of the fourth
    differences / sqrt(70) (a fourth difference of white noise has variance 70 sigma^2 and damps
    the card's own stress-wave ripple, 20 harmonics on 200 samples, to a fifteenth; the median
    absolute deviation ignores the few samples at the card's corners where the load itself bends;
    Donoho & Johnstone 1994)."""
    f = np.atleast_2d(np.asarray(load, dtype=float))
    fourth = np.diff(np.concatenate([f[:, -2:], f, f[:, :2]], axis=1), n=4, axis=1)
    mad = np.median(np.abs(fourth - np.median(fourth, axis=1, keepdims=True)), axis=1)
    return 1.4826 * mad / np.sqrt(70.0)


def prepared(cards: Sequence[Mapping], points: int = POINTS) -> tuple[np.ndarray, np.ndarray, int]:
    """The cards (``position_m`` [m], ``load_n`` [N], optional ``time_s`` [s]) checked and put
    right as the intake does (:func:`rodpump.cards.measured_cards`: padding, reverse time order,
    a negated position) and resampled to ``points`` equal time steps from bottom dead centre
    (:func:`rodpump.cards.prepare_cards`): (position (B, points), load (B, points), how many were
    reversed). A card the intake would refuse raises its :class:`rodpump.cards.CardError`."""
    checked, errors = measured_cards([c["position_m"] for c in cards], [c["load_n"] for c in cards],
                                     [c.get("time_s") for c in cards])
    error = next((e for e in errors if e is not None), None)
    if error is not None:
        raise error
    x, f = prepare_cards(checked, points)
    return x, f, int(checked.corrections["reversed"].sum())


def _differences(position: np.ndarray, load: np.ndarray, simulated_load: np.ndarray) -> np.ndarray:
    """Seed Eq. 43 of each simulated load curve (S, n) [N] against measured cards (B, n)
    (position [m], load [N]), averaged over the cards, each curve taken about its own mean: a
    constant load difference (a load cell's offset, the mean of friction the simulator does not
    carry) is the measurement model's, not the damping's."""
    simulated = simulated_load - simulated_load.mean(axis=1, keepdims=True)
    return np.mean([card_difference(x, f - f.mean(), simulated) for x, f in zip(position, load)], axis=0)


def fit_damping(well: Well, position: np.ndarray, load: np.ndarray, grid: Sequence[float] = DAMPING_GRID,
                intake_pressures: Sequence[float] | None = None, **options) -> tuple[float, float, dict]:
    """The damping factor nu [-] whose simulated normal surface card fits the measured cards
    (B, n) (position [m], load [N], equal time steps from bottom dead centre) best by the seed's
    card difference (Eq. 43) averaged over the cards, each load about its mean: ``grid``
    simulated in one batch, each at its own pump intake pressure [Pa] when
    ``intake_pressures`` are given (the one the pump card gives at that damping), then the
    parabola through the best three (in log nu). Returns (nu, the mean Eq. 43 difference [-] at
    the best grid point, the grid and its differences). ``options`` go to
    :func:`rodpump.solver.simulate`."""
    grid = np.asarray(grid, dtype=float)
    faults = fault_parameters(["normal"] * grid.size, np.zeros(grid.size))
    base = well.with_changes(damping=1.0)  # the perturbation carries nu itself
    pert = replace(Perturbation.none(grid.size), damping=grid)
    if intake_pressures is not None:  # each card's intake as a submergence factor of the base's
        head = max(well.pump_intake_pressure - well.casing_pressure, 1e5)
        base = base.with_changes(pump_intake_pressure=well.casing_pressure + head)
        pert = replace(pert, submergence=(np.asarray(intake_pressures, dtype=float) - well.casing_pressure) / head)
    options = {"points": position.shape[1], "max_strokes": 12} | options
    sims = simulate(base, faults, pert, **options)
    errors = _differences(position, load, sims.load)
    nu = float(np.clip(np.exp(parabola_minimum(np.log(grid), errors)), *DAMPING_LIMITS))
    return nu, float(errors.min()), {"damping_grid": grid.round(5).tolist(),
                                     "card_difference_grid": errors.round(5).tolist()}


def normal_card(well: Well, points: int, **options) -> np.ndarray:
    """The simulated normal surface card of ``well``: its loads [N] (points,) at equal time steps
    from bottom dead centre. ``options`` go to :func:`rodpump.solver.simulate`."""
    options = {"points": points, "max_strokes": 12} | options
    return simulate(well, fault_parameters(["normal"], np.zeros(1)), **options).load[0]


def load_offset(load: np.ndarray, simulated: np.ndarray) -> float:
    """How far the measured cards' loads (B, n) [N] at equal time steps sit above the simulated
    normal card's (n,) [N] (:func:`normal_card`): the median over the cards of the difference of
    their means over a stroke (the mean polished-rod load of a stroke is the rods' buoyant weight
    plus the mean pump load; the rods' dynamic loads and the stuffing box's friction average
    out). A load cell's offset, or what the simulator leaves out of the pump's load (plunger
    friction, a rod weight the registered string does not give): either way what this well's
    cards carry, and so what its training cards must carry too."""
    f = np.atleast_2d(np.asarray(load, dtype=float))
    return float(np.median(f.mean(axis=1) - simulated.mean()))


def model_misfit(load: np.ndarray, simulated: np.ndarray, harmonics: int = MODEL_MISFIT_BAND[1]) -> float:
    """RMS over a stroke of what the simulated normal card (n,) [N] misses of the measured cards
    (B, n) [N], both at equal time steps from bottom dead centre, in their first ``harmonics``
    harmonics (the card's shape, not its noise or its stress-wave ripple), each about its mean
    (the offset is fitted apart), the median over the cards [N]."""
    spectrum = np.fft.rfft(np.atleast_2d(load) - simulated[None, :], axis=1)
    spectrum[:, 0] = 0.0
    spectrum[:, harmonics + 1:] = 0.0
    smooth = np.fft.irfft(spectrum, n=load.shape[-1], axis=1)
    return float(np.median(np.sqrt(np.mean(smooth**2, axis=1))))


def _usable(card: Mapping) -> bool:
    """A card with at least 16 samples, a stroke of 5 cm or more and a load that varies."""
    x, f = card.get("position_m"), card.get("load_n")
    if x is None or f is None or len(x) < 16 or len(x) != len(f):
        return False
    return bool(np.ptp(np.asarray(x, dtype=float)) >= 0.05 and np.ptp(np.asarray(f, dtype=float)) > 0)


def calibrate(well: Well, cards: Sequence[Mapping] | None, fit_damping_too: bool = True) -> Calibration:
    """The well's operating point fitted to its recent measured surface ``cards`` (mappings with
    ``position_m`` [m], ``load_n`` [N], optional ``time_s`` [s] and ``measured_at_epoch`` [s]);
    with no usable cards (:func:`_usable`), the registered well. See the module docstring for each quantity.

    Order: the motion and the stroke rate (they fix the downhole card's time base), then the
    damping and the intake pressure together: each damping of the grid simulated at the intake
    pressure the pump card gives at that damping."""
    given = list(cards or [])
    cards = [c for c in given if _usable(c)]
    if not cards:
        return Calibration(well, "registered", {"unusable_cards": len(given)} if given else {})
    x, f, backwards = prepared(cards)
    period, period_source = stroke_period(cards, well.period)
    # equal time steps from bottom dead centre, each card's own bottom at 0; the median, so that
    # a few cards of another stroke move it little
    trace = np.median(x, axis=0)
    stroke = float(np.ptp(trace))
    moving = well.with_changes(unit=PumpingUnit("measured", trace=tuple(np.round(trace, 6).tolist())),
                               stroke_length=stroke, strokes_per_minute=60.0 / period)
    low, high = well.casing_pressure, 0.9 * well.discharge_pressure  # fluid level at the pump .. full
    A_p = well.pump.plunger_area

    def intake(w: Well) -> tuple[float, float]:
        pump = downhole_card(x, f, w)
        upper, lower = load_lines(pump.position, pump.load)
        card_fluid_load = float(np.median(upper - lower))
        return float(np.clip(w.discharge_pressure - card_fluid_load / A_p, low, high)), card_fluid_load

    values: dict = {
        "cards": len(cards),
        "reversed_cards": int(backwards),
        "stroke_length_m": stroke,
        "surface_motion": "measured",
        "strokes_per_minute": 60.0 / period,
        "strokes_per_minute_source": period_source,
        "registered": {"strokes_per_minute": well.strokes_per_minute, "stroke_length_m": well.stroke_length,
                       "damping": well.damping, "pump_intake_pressure_pa": well.pump_intake_pressure,
                       "pumping_unit": well.unit.kind},
    }
    if fit_damping_too:
        # damping and intake pressure jointly: each damping of the grid at the intake pressure its
        # own pump card gives (a lower damping leaves a larger load-line gap downhole)
        intakes = [intake(moving.with_changes(damping=float(nu)))[0] for nu in DAMPING_GRID]
        nu, fit, grid = fit_damping(moving, x, f, DAMPING_GRID, intakes)
        values |= {"damping": nu, "damping_source": "cards: seed Eq. 43 fit", "card_difference": fit, **grid}
    else:
        nu = well.damping
        values |= {"damping": nu, "damping_source": "registered"}
    p_s, card_fluid_load = intake(moving.with_changes(damping=nu))
    calibrated = moving.with_changes(damping=nu, pump_intake_pressure=p_s)
    simulated = normal_card(calibrated, f.shape[1])
    offset, misfit = load_offset(f, simulated), model_misfit(f, simulated)
    static_load_max = calibrated.buoyant_rod_weight + calibrated.fluid_load
    sigma = float(np.median(noise_level(f)))
    # the roughness a white-noise estimate misses: the load's RMS above the 12th harmonic [N]
    rough = float(np.median(ripple(f) * np.ptp(f, axis=1)))
    values |= {
        "pump_intake_pressure_pa": p_s,
        "card_fluid_load_n": card_fluid_load,
        "fluid_load_n": calibrated.fluid_load,
        # the part of the card's fluid load no intake pressure between the casing pressure and a
        # full column explains (friction, a load-cell error or the registered lift)
        "fluid_load_unexplained_n": card_fluid_load - calibrated.fluid_load,
        # shares of the calibrated well's fluid load, by which the training cards' measurement
        # model scales them (rodpump.dataset.measure): positive where the pump card's gap is not
        # (cards that are not a sound pump's, a pound's, say)
        "load_noise_n": sigma,
        "load_noise_share_of_fluid_load": sigma / calibrated.fluid_load,
        "load_ripple_n": rough,
        "load_ripple_share_of_fluid_load": rough / calibrated.fluid_load,
        "load_offset_n": offset,
        "load_offset_share_of_static_max": offset / static_load_max,
        "model_misfit_n": misfit,
        "model_misfit_share_of_fluid_load": misfit / calibrated.fluid_load,
    }
    return Calibration(calibrated, "cards", values)
