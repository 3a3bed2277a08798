"""Training and test sets: cards simulated near a well's operating point (the seed's method,
section 3.1.2), with measurement realism.

Operating-point perturbation and measurement error are data (the tables below); a ``spread``
factor widens the perturbation (validation sets use a wider one than training sets, the accuracy
benchmark 1.5 x).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Mapping, Sequence

import numpy as np

from .cards import MeasuredCards, prepare_cards
from .conditions import CONDITION_IDS, FLEET_FAULT_RANGES, FaultParameters, fault_parameters
from .solver import Perturbation, simulate
from .wells import FLUID_DEFAULTS, StringAndPump, Well, buoyant_weight_per_length, string_and_pump

#: Half-widths of the uniform perturbation of the operating point, as fractions of the well's
#: value (Perturbation fields): speed and stroke as a controller varies them, submergence as the
#: fluid level moves, fluid density with water cut, damping as the least known parameter, pump
#: depth as the uncertainty of the string's length.
OPERATING_POINT_SPREAD: dict[str, float] = {
    "speed": 0.05, "stroke": 0.03, "submergence": 0.2, "fluid_density": 0.03, "damping": 0.3, "pump_depth": 0.02,
}

#: Measurement model of a load cell, a position sensor and their controller, as real controllers
#: record cards (issue 12; ranges calibrated on the development field cards' roughness spectrum
#: and load resolution, not their labels). Ranges are drawn per card, ``log`` ones log-uniformly:
#: - ``noise``: white load noise [fraction of Fo];
#: - ``ripple``: band-limited load ripple between the ``ripple_band`` harmonics of the stroke,
#:   amplitude falling as 1/k (structure and load-cell vibration) [RMS, fraction of Fo];
#: - ``load_step``: the controller's load resolution [fraction of Fo], for a share
#:   ``quantised`` of the cards (the field's stair-stepped cards: 0.1 kN on 6-40 kN spans);
#: - ``position_step`` [fraction of the stroke], position resolution (the field's 1 cm);
#: - ``position_noise`` [fraction of the stroke];
#: - ``offset`` [fraction of F_smax] and ``gain`` [fraction] of the load cell's calibration;
#: - ``points_min``, ``points_max``: samples per card;
#: - ``partial``: share of the cards that miss the last ``partial_missing`` share of the stroke;
#: - ``model_misfit``: not the controller's but the simulator's error, what a real well's card
#:   differs by from the best simulated card of its operating point (Kennedy & O'Hagan 2001,
#:   "Bayesian calibration of computer models", J. R. Stat. Soc. B 63(3), section 2.1: the model
#:   inadequacy function), drawn as a smooth random load error in the ``model_misfit_band``
#:   harmonics of the stroke, amplitude falling as 1/k [RMS, fraction of Fo]. None in this table
#:   (a registered well's misfit is not known until its cards come:
#:   :func:`measurement_error_at`); the fleet's, :data:`FLEET_MEASUREMENT_ERROR`.
MEASUREMENT_ERROR: dict[str, tuple | float] = {
    "noise": ("log", 0.002, 0.015), "ripple": ("log", 0.003, 0.02), "ripple_band": (8, 40),
    "load_step": ("log", 0.002, 0.015), "quantised": 0.5, "position_step": ("log", 0.001, 0.005),
    "position_noise": (0.0, 0.002), "offset": (-0.02, 0.02), "gain": (-0.03, 0.03),
    "points_min": 100, "points_max": 400, "partial": 0.05, "partial_missing": (0.03, 0.12),
}


#: Harmonics of the stroke the model misfit lies in: a card's shape, below the rods' stress-wave
#: ripple (``ripple_band``) and the noise.
MODEL_MISFIT_BAND = (1, 6)
#: The largest model misfit a calibrated well's training cards carry [RMS, fraction of Fo]: twice
#: the fleet's top (:data:`FLEET_MEASUREMENT_ERROR`). Cards farther than that from the simulated
#: normal card are not a sound pump's, whatever the simulator leaves out (the calibration takes a
#: well's recent cards to be mostly normal), and teaching that miss would blur every class.
MAX_MODEL_MISFIT = 0.2


def measurement_error_at(noise: float, ripple: float | None = None, offset: float | None = None,
                         misfit: float | None = None) -> dict:
    """:data:`MEASUREMENT_ERROR` around what a well's own cards show: white load noise ``noise``
    [fraction of Fo] drawn from half to twice it, and, where given, the roughness ``ripple``
    above the 12th harmonic [RMS, fraction of Fo] as the band-limited ripple, from a third of it
    to it (the simulated card carries its own stress waves), each within the table's range
    widened 2x; and, where given, the load ``offset`` its cards carry [fraction of F_smax]
    (rodpump.calibration.load_offset) as the centre of the table's offset range; and, where
    given, the ``misfit`` of the simulated normal card against its cards
    (rodpump.calibration.model_misfit) [RMS, fraction of Fo] as the model misfit, from half of
    it to it, at most :data:`MAX_MODEL_MISFIT`. A well calibrated on its cards trains on the
    roughness, the load level and the simulator's misfit that its cards show."""
    low, high = MEASUREMENT_ERROR["noise"][1:]
    centre = float(np.clip(noise, low / 2, 2 * high))
    error = MEASUREMENT_ERROR | {"noise": ("log", centre / 2, centre * 2)}
    if ripple is not None:
        low, high = MEASUREMENT_ERROR["ripple"][1:]
        top = float(np.clip(ripple, low / 2, 2 * high))
        error["ripple"] = ("log", top / 3, top)
    if offset is not None:
        low, high = MEASUREMENT_ERROR["offset"]
        error["offset"] = (offset + low, offset + high)
    if misfit is not None and misfit > 0:
        top = min(float(misfit), MAX_MODEL_MISFIT)
        error["model_misfit"] = ("log", top / 2, top)
    return error


#: The fleet's measurement model: the development field cards are about twice as rough as the
#: table's cards at every harmonic from the 4th to the 48th (``bench/field.py``'s
#: ``ripple_spectrum``), so the fleet, which diagnoses cards of wells it knows nothing of, trains
#: on noise and ripple up to twice the table's. A well's own model trains on what its cards show.
#: And on a model misfit of 2 to 10 % of Fo: the one real well with all its data
#: (data/field/well_6679658.json) differs from its calibrated normal card by 10.6 % of Fo in the
#: first six harmonics, and no damping, intake pressure, stroke rate, gain or offset brings the
#: whole card nearer than 11 % (docs/field.md). A fleet model that knows nothing of a well's
#: string is taught that a card's shape may be that far from the simulator's and still be what
#: it is.
FLEET_MEASUREMENT_ERROR: dict[str, tuple | float] = MEASUREMENT_ERROR | {
    "noise": ("log", 0.003, 0.03), "ripple": ("log", 0.006, 0.04), "model_misfit": ("log", 0.02, 0.1)}
#: The fleet model's calibration cards (the example wells' cards, on which its temperature is
#: fitted, rodpump.confidence.fit_confidence's ``shifted``): drawn otherwise than its training
#: cards in their wells and in their roughness too, half again as rough as
#: :data:`FLEET_MEASUREMENT_ERROR`, as the field's cards are against the fleet's training cards
#: above the 12th harmonic (0.028 of the load range against 0.018, median; ``bench/field.py``'s
#: ``ripple``), and their model misfit as well. A temperature fitted where the field is, not
#: where the training set is.
FLEET_CALIBRATION_MEASUREMENT_ERROR: dict[str, tuple | float] = FLEET_MEASUREMENT_ERROR | {
    "noise": ("log", 0.0045, 0.045), "ripple": ("log", 0.009, 0.06), "model_misfit": ("log", 0.03, 0.15)}

#: No measurement error at all: what a table given to :func:`measure` leaves out is taken from here.
PERFECT_MEASUREMENT: dict[str, tuple | float] = {
    "noise": 0.0, "ripple": 0.0, "ripple_band": (8, 40), "load_step": 0.0, "quantised": 0.0,
    "position_step": 0.0, "position_noise": 0.0, "offset": 0.0, "gain": 0.0,
    "points_min": 200, "points_max": 200, "partial": 0.0, "partial_missing": 0.0,
    "model_misfit": 0.0, "model_misfit_band": MODEL_MISFIT_BAND,
}

#: Friction of the polished rod in the stuffing box [N], drawn uniformly per card: about 45 to
#: 270 lbf, within the 100-500 lbf allowance rod-pump design makes for it at its lower end, as
#: the development field's parted-rod cards show it (their load band is 0.78 of its peak, median;
#: a larger friction opens the band). It turns a parted rod's thin loop into the full rectangle
#: that field cards show.
STUFFING_BOX_FRICTION: tuple[float, float] = (200.0, 1200.0)

PREPARED_POINTS = 200  # samples per card after preparation (features are taken on these)
#: Cards per condition of a well's training set (1,024 in all, as the seed's). More are more
#: accurate on the example wells' simulated cards (bench/accuracy.py, seeds 0 and 1: mean 0.970
#: and 0.965, weakest class 0.80 and 0.57; at 96, 0.972 and 0.974, 0.83 and 0.77; at 128, 0.980
#: and 0.977, 0.87 and 0.70), but each loaded model then holds more memory (bench/fleet_scale.py,
#: 512 sessions: about 810 MB at 64, 1,010-1,020 MB at 96 and 128), and a job takes 1.3-1.6 times
#: as long. A well's training request may ask for up to 256.
TRAINING_PER_CONDITION = 64


@dataclass(frozen=True)
class CardSet:
    """Prepared cards (B, 200) with their labels: ``position`` [m], ``load`` [N], ``condition``
    ids, ``severity`` [0-1]; ``liquid_rate`` [m3/d] and ``fillage`` from the simulator; and the
    static loads [N] of each card's well as its rod string and pump alone give them
    (:func:`described_string`): ``rod_weight`` and ``pumped_off_fluid_load``."""

    position: np.ndarray
    load: np.ndarray
    condition: np.ndarray
    severity: np.ndarray
    liquid_rate: np.ndarray
    fillage: np.ndarray
    rod_weight: np.ndarray
    pumped_off_fluid_load: np.ndarray

    @property
    def described_static_loads(self) -> dict[str, np.ndarray]:
        """The static loads of :func:`rodpump.features.card_features` for a feature set normalised by
        what a card's rod string and pump give (``shape_loads``), one per card [N]."""
        return {"static_load_min": self.rod_weight, "fluid_load": self.pumped_off_fluid_load}


def described_string(well: Well) -> StringAndPump:
    """``well``'s rod string and pump as a card of no registered well describes them, the liquid
    at the default density (:class:`rodpump.wells.StringAndPump`; a client seldom knows its well's
    mixture density). The training sets' cards carry its static loads, so that a model reads a
    card against the loads it will be given, not the simulator's exact ones. (A registered well's
    card is read at the well's own density: the case of a training card whose liquid is at the
    default, which the population's 850 to 1,050 kg/m3 hold.)"""
    return replace(string_and_pump(well), fluid_density=FLUID_DEFAULTS.density)


def stuffing_box_friction(position: np.ndarray, friction: np.ndarray | float) -> np.ndarray:
    """Load [N] (B, n) that the stuffing box's Coulomb friction ``friction`` [N] (B,) adds to the
    polished-rod load of cards ``position`` [m] (B, n, equal time steps over a stroke): +friction
    while the rod rises, -friction while it falls, smoothed over the turning points (tanh of
    the velocity over a twentieth of its peak). The polished rod's motion is prescribed by the
    unit, so a friction at the surface changes the load it reads, not the string's motion."""
    velocity = np.roll(position, -1, axis=-1) - np.roll(position, 1, axis=-1)  # central, periodic
    scale = 0.05 * np.max(np.abs(velocity), axis=-1, keepdims=True)
    return np.asarray(friction, dtype=float)[..., None] * np.tanh(velocity / np.maximum(scale, 1e-12))


def perturbation(size: int, rng: np.random.Generator, spread: float = 1.0) -> Perturbation:
    """Uniform perturbation of the operating point, ``spread`` times OPERATING_POINT_SPREAD."""
    return Perturbation(**{
        name: 1.0 + rng.uniform(-width * spread, width * spread, size)
        for name, width in OPERATING_POINT_SPREAD.items()
    })


def _draw_many(rng: np.random.Generator, spec, size: int) -> np.ndarray:
    """``size`` draws of a range (uniform), a ``("log", low, high)`` range or a constant."""
    if np.isscalar(spec):
        return np.full(size, float(spec))
    if spec[0] == "log":
        return np.exp(rng.uniform(np.log(spec[1]), np.log(spec[2]), size))
    return rng.uniform(spec[0], spec[1], size)


def load_ripple(rng: np.random.Generator, size: int, points: int, band: tuple[int, int]) -> np.ndarray:
    """Band-limited ripple (size, points) of unit RMS over one stroke: harmonics ``band`` of the
    stroke with amplitudes falling as 1/k and random phases."""
    k = np.arange(band[0], band[1] + 1)
    phase = rng.uniform(0, 2 * np.pi, (size, k.size))
    t = np.arange(points) / points
    ripple = np.einsum("bk,bkt->bt", np.ones((size, 1)) / k, np.cos(2 * np.pi * k[None, :, None] * t + phase[..., None]))
    return ripple / np.sqrt(np.mean(ripple**2, axis=1, keepdims=True))


def measure(position: np.ndarray, load: np.ndarray, fluid_load: float, static_load_max: float,
            rng: np.random.Generator, error: dict = MEASUREMENT_ERROR) -> tuple[list, list]:
    """What a controller would report for simulated cards ``position`` [m], ``load`` [N] (B, n)
    of a well with fluid load ``fluid_load`` [N] and F_smax ``static_load_max`` [N]: gain and
    offset error, white noise, ripple, position noise, the controller's resolution, a random
    number of samples, a random start phase and now and then a partial stroke (ragged lists of
    arrays). ``error``: :data:`MEASUREMENT_ERROR` or a table of some of its keys (the others
    taken from :data:`PERFECT_MEASUREMENT`)."""
    error = PERFECT_MEASUREMENT | dict(error)
    n, samples = position.shape
    draw = lambda spec: _draw_many(rng, spec, n)  # noqa: E731
    # what the load cell feeds the controller: calibration error and vibration, smooth in time
    felt = load * (1 + draw(error["gain"]))[:, None] + (draw(error["offset"]) * static_load_max)[:, None]
    felt = felt + load_ripple(rng, n, samples, error["ripple_band"]) * (draw(error["ripple"]) * fluid_load)[:, None]
    # none in the table, none drawn: the random streams of the tables without it stay as they were
    if not np.isscalar(error["model_misfit"]) or error["model_misfit"] > 0:
        felt = felt + load_ripple(rng, n, samples, error["model_misfit_band"]) * (
            draw(error["model_misfit"]) * fluid_load)[:, None]
    # what the controller records at its own sample times: noise and its resolution
    noise, position_noise = draw(error["noise"]) * fluid_load, draw(error["position_noise"])
    quantised = rng.uniform(0, 1, n) < error["quantised"]
    load_step, position_step = draw(error["load_step"]) * fluid_load, draw(error["position_step"])
    covered = np.where(rng.uniform(0, 1, n) < error["partial"], 1 - draw(error["partial_missing"]), 1.0)
    positions, loads = [], []
    phase = np.arange(samples) / samples
    for i in range(n):
        points = int(rng.integers(error["points_min"], error["points_max"] + 1))
        t = (rng.uniform(0, 1) + covered[i] * np.arange(points) / points) % 1.0
        stroke = np.ptp(position[i])
        x = np.interp(t, phase, position[i], period=1.0) + rng.normal(0.0, position_noise[i] * stroke, points)
        f = np.interp(t, phase, felt[i], period=1.0) + rng.normal(0.0, noise[i], points)
        if quantised[i] and load_step[i] > 0:
            f = np.round(f / load_step[i]) * load_step[i]
        if quantised[i] and position_step[i] > 0:
            x = np.round(x / (position_step[i] * stroke)) * (position_step[i] * stroke)
        positions.append(x)
        loads.append(f)
    return positions, loads


def simulated_card_set(
    well: Well,
    per_condition: int,
    seed: int,
    spread: float = 1.0,
    conditions: Sequence[str] = CONDITION_IDS,
    error: dict[str, float] | None = MEASUREMENT_ERROR,
    on_progress: Callable[[float], None] | None = None,
    fault_ranges: Mapping[str, Mapping[str, tuple[float, float]]] | None = None,
) -> CardSet:
    """``per_condition`` cards of each condition near the well's operating point: severities
    uniform over each condition's range (or ``fault_ranges``' where it names one:
    :data:`rodpump.conditions.FLEET_FAULT_RANGES`), each card with its own perturbation, then
    measured and prepared as a field card would be."""
    rng = np.random.default_rng(seed)
    ids = [c for c in conditions for _ in range(per_condition)]
    severity = rng.uniform(0.0, 1.0, len(ids))
    faults = fault_parameters(ids, severity, rng, ranges=fault_ranges)
    return faulted_card_set(well, ids, severity, faults, rng, spread, error, on_progress)


def faulted_card_set(
    well: Well,
    condition_ids: Sequence[str],
    severity: np.ndarray,
    faults: FaultParameters,
    rng: np.random.Generator,
    spread: float = 1.0,
    error: dict[str, float] | None = MEASUREMENT_ERROR,
    on_progress: Callable[[float], None] | None = None,
) -> CardSet:
    """The cards of ``faults`` (one per entry of ``condition_ids``, at ``severity`` [0-1]) on the
    well, each with its own perturbation of the operating point and stuffing-box friction, then
    measured as ``error`` says (None: as simulated) and prepared as a field card would be."""
    ids = list(condition_ids)
    result = simulate(well, faults, perturbation(len(ids), rng, spread), points=400,
                      on_stroke=(lambda done, most: on_progress(done / most)) if on_progress else None)
    load = result.load + stuffing_box_friction(result.position, rng.uniform(*STUFFING_BOX_FRICTION, len(ids)))
    if error is None:
        positions, loads = list(result.position), list(load)
    else:
        positions, loads = measure(result.position, load, well.fluid_load,
                                   well.buoyant_rod_weight + well.fluid_load, rng, error)
    prepared_position, prepared_load = prepare_cards(MeasuredCards.from_arrays(positions, loads), PREPARED_POINTS)
    rod_weight, pumped_off_fluid_load = described_string(well).static_loads
    return CardSet(
        position=prepared_position,
        load=prepared_load,
        condition=np.array(ids),
        severity=np.asarray(severity, dtype=float),
        liquid_rate=result.liquid_rate,
        fillage=result.fillage,
        rod_weight=np.full(len(ids), rod_weight),
        pumped_off_fluid_load=np.full(len(ids), pumped_off_fluid_load),
    )


#: The fleet model's population of wells, as the fleets whose cards it diagnoses are (issue 12):
#: slow, steel-rod beam wells, whose cards are near-static rectangles. Each entry is a range to
#: draw from uniformly, ``log`` ranges log-uniformly, tuples of choices with their weights.
#: Calibrated against the distribution statistics of the development field cards' shapes (the
#: upstroke load swing, fullness, ripple, corner sharpness and minimum-to-peak load ratio of
#: ``bench/field.py``, and the load band of normal and parted-rod cards), never against a
#: classifier's score on them:
#: - ``dimensionless_speed`` N/No, No = a / 4L the string's first free-fixed mode [strokes/s]
#:   (RP 11L's abscissa): the field's stress-wave ripple peaks near the 20th harmonic of the
#:   stroke, N/No about 0.05; RP 11L's wells run up to about 0.3;
#: - ``stroke`` the polished-rod stroke, drawn over the development cards' strokes (their
#:   position range: 2.7 to 5.0 m, 10-90 %; the fields' long-stroke beam units), uniformly
#:   (2.7 to 5.0 m, 10-90 %, as theirs; median 3.8 against their 3.1, which pile at 3 m);
#:   RP 11L's other abscissa, the rod stretch under the fluid load over the stroke Fo / (S kr),
#:   follows from it and the string: the load pick-up it sets is 0.017 of the stroke, median,
#:   as the field's. (Until the thirteenth session a drawn Fo / (S kr) set the stroke, clipped
#:   to 1.5-5.5 m: two wells in five sat on a clip, half the strokes were below 2 m);
#: - ``fluid_to_rod_weight`` Fo / W_rf: rod strings are designed for their pump, so the fluid
#:   load stays below the buoyant rod weight (the field's normal cards have a minimum-to-peak
#:   load ratio of 0.58, median, 0.4 to 0.7; 0.1 to 0.4 gives 0.61 with the friction and the
#:   dynamic loads); it sets the plunger bore given the string;
#: - ``damping`` the dimensionless nu: field cards are damped more than a water-only string's
#:   0.05 (viscous oil-water mixtures, couplings, paraffin), their stress waves still visible;
#: - depths, strokes and submergences of the fields' beam wells; plunger bores of API 11AX's
#:   sizes; rods of API 11B's sizes, 2 or 3 steel tapers (7/8 - 3/4 - 5/8 in, 1 - 7/8 - 3/4 in),
#:   one well in ten with a fibreglass or carbon-fibre top taper.
FLEET_POPULATION: dict[str, tuple] = {
    "depth": (600.0, 2400.0),  # [m]
    "stroke": (2.5, 5.2),  # [m]
    "dimensionless_speed": ("log", 0.03, 0.1),
    "fluid_to_rod_weight": ("log", 0.1, 0.4),
    "damping": ("log", 0.15, 0.5),
    "submergence": (30.0, 600.0),  # [m], at most half the depth
    "fluid_density": (850.0, 1050.0),  # [kg/m3]
    "plunger_diameters": (0.028, 0.032, 0.038, 0.044, 0.051, 0.057, 0.070, 0.083),  # [m]
    "rod_designs": (((0.022, 0.019, 0.016), 0.45), ((0.025, 0.022, 0.019), 0.35), ((0.022, 0.019), 0.2)),
    "top_materials": (("steel", 0.9), ("fibreglass", 0.05), ("carbon_fibre", 0.05)),
    "units": (("beam", 0.8), ("belt", 0.1), ("harmonic", 0.1)),
}
#: Beam units drawn for the fleet: conventional units (API 11E C) of two sizes from the built-in catalogue.
FLEET_BEAM_UNITS = ("C-320D-256-120", "C-114D-133-54")
MAX_ROD_STRESS = 200e6  # [Pa] rod designs above this peak static stress are redrawn


def _draw(rng: np.random.Generator, spec: tuple) -> float:
    """One draw of a range (:func:`_draw_many`)."""
    return float(_draw_many(rng, spec, 1)[0])


def _choose(rng: np.random.Generator, weighted: tuple):
    choices, weights = zip(*weighted)
    return choices[int(rng.choice(len(choices), p=np.array(weights) / np.sum(weights)))]


def random_well(rng: np.random.Generator) -> Well:
    """A plausible well of :data:`FLEET_POPULATION`: depth, rod design and stroke drawn, then the
    speed from the dimensionless speed N/No and the plunger (the nearest API bore) from Fo / W_rf;
    redrawn until its peak static rod stress is below
    :data:`MAX_ROD_STRESS`."""
    from .wells import GRAVITY, MATERIALS, well_from_dict  # noqa: PLC0415

    p = FLEET_POPULATION
    bores = np.array(p["plunger_diameters"])
    for _ in range(200):
        depth = _draw(rng, p["depth"])
        design = _choose(rng, p["rod_designs"])
        material = _choose(rng, p["top_materials"])
        shares = rng.dirichlet(np.full(len(design), 4.0))
        density = _draw(rng, p["fluid_density"])
        submergence = min(_draw(rng, p["submergence"]), 0.5 * depth)
        unit = _choose(rng, p["units"])
        rods = [{"material": material if i == 0 else "steel", "diameter_m": d, "length_m": depth * s}
                for i, (d, s) in enumerate(zip(design, shares))]
        # the speed from N / No with No = a / 4L, a the string's travel-time mean wave speed, and
        # the plunger from Fo / W_rf, each taper of its own material
        tapers = [(r["length_m"], np.pi * r["diameter_m"] ** 2 / 4, MATERIALS[r["material"]]) for r in rods]
        wave_speed = depth / sum(length / np.sqrt(m.youngs_modulus / m.density) for length, _, m in tapers)
        spm = 60 * _draw(rng, p["dimensionless_speed"]) * wave_speed / (4 * depth)
        rod_weight = sum(length * buoyant_weight_per_length(m.density, area, density, m.density)
                         for length, area, m in tapers)
        lift = density * GRAVITY * (depth - submergence) + 0.5e6  # [Pa] with a typical tubing-head pressure
        area = _draw(rng, p["fluid_to_rod_weight"]) * rod_weight / lift
        plunger = float(bores[np.argmin(np.abs(np.pi * bores**2 / 4 - area))])
        stroke = _draw(rng, p["stroke"])
        data = {
            "name": "fleet-random",
            "pumping_unit": ({"type": "beam", "designation": str(rng.choice(FLEET_BEAM_UNITS))} if unit == "beam"
                             else {"type": "belt", "sprocket_radius_m": min(0.5, 0.2 * stroke)} if unit == "belt"
                             else {"type": "harmonic"}),
            "stroke_length_m": stroke,
            "strokes_per_minute": float(np.clip(spm, 0.8, 12.0)),
            "rod_string": rods,
            "pump": {"plunger_diameter_m": plunger, "depth_m": depth},
            "tubing": {"inner_diameter_mm": 76 if plunger > 0.06 else 62},
            "fluid": {"density_kg_m3": density},
            "submergence_m": submergence,
            "damping": _draw(rng, p["damping"]),
        }
        try:
            well = well_from_dict(data)
        except ValueError:
            continue
        top_area = np.pi * design[0] ** 2 / 4
        if (well.buoyant_rod_weight + well.fluid_load) / top_area < MAX_ROD_STRESS:
            return well
    raise RuntimeError("no plausible well found in FLEET_POPULATION")


def fleet_card_set(wells: int, per_condition: int, seed: int, spread: float = 1.0,
                   on_progress: Callable[[float], None] | None = None) -> CardSet:
    """Cards of ``wells`` random wells, ``per_condition`` of each condition per well, at the
    fleet's fault severities (:data:`rodpump.conditions.FLEET_FAULT_RANGES`), measured as
    :data:`FLEET_MEASUREMENT_ERROR` says."""
    rng = np.random.default_rng(seed)
    parts = []
    for i in range(wells):
        well = random_well(rng)
        parts.append(simulated_card_set(well, per_condition, int(rng.integers(0, 2**31 - 1)), spread,
                                        error=FLEET_MEASUREMENT_ERROR, fault_ranges=FLEET_FAULT_RANGES))
        if on_progress:
            on_progress((i + 1) / wells)
    return concatenated(parts)


def wells_card_set(wells: Sequence[Well], per_condition: int, seed: int, spread: float = 1.5,
                   error: dict = FLEET_MEASUREMENT_ERROR,
                   on_progress: Callable[[float], None] | None = None,
                   fault_ranges: Mapping[str, Mapping[str, tuple[float, float]]] | None = FLEET_FAULT_RANGES,
                   ) -> CardSet:
    """Cards of the given ``wells``, ``per_condition`` of each condition per well, at the
    fleet's fault severities unless ``fault_ranges`` says otherwise, measured as ``error`` says:
    the held-out cards of wells a model was not trained on (the fleet model's calibration,
    :func:`rodpump.confidence.fit_confidence`'s ``shifted``)."""
    rng = np.random.default_rng(seed)
    parts = []
    for i, well in enumerate(wells):
        parts.append(simulated_card_set(well, per_condition, int(rng.integers(0, 2**31 - 1)), spread, error=error,
                                        fault_ranges=fault_ranges))
        if on_progress:
            on_progress((i + 1) / len(wells))
    return concatenated(parts)


def concatenated(parts: Sequence[CardSet]) -> CardSet:
    """One card set of several, in order."""
    return CardSet(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in CardSet.__dataclass_fields__})
