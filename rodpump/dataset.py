"""Training and test sets: cards simulated near a well's operating point (the seed's method,
section 3.1.2), with measurement realism.

Operating-point perturbation and measurement error are data (the tables below); a ``spread``
factor widens the perturbation (validation sets use a wider one than training sets, the accuracy
benchmark 1.5 x).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .cards import MeasuredCards, prepare_cards
from .conditions import CONDITION_IDS, fault_parameters
from .solver import Perturbation, simulate
from .wells import Well

#: Half-widths of the uniform perturbation of the operating point, as fractions of the well's
#: value (Perturbation fields): speed and stroke as a controller varies them, submergence as the
#: fluid level moves, fluid density with water cut, damping as the least known parameter, pump
#: depth as the uncertainty of the string's length.
OPERATING_POINT_SPREAD: dict[str, float] = {
    "speed": 0.05, "stroke": 0.03, "submergence": 0.2, "fluid_density": 0.03, "damping": 0.3, "pump_depth": 0.02,
}

#: Measurement error of a load cell and its controller: white load noise (fraction of Fo), offset
#: (fraction of F_smax), gain error (fraction), the number of samples per card.
MEASUREMENT_ERROR: dict[str, float] = {"noise": 0.005, "offset": 0.02, "gain": 0.02, "points_min": 100, "points_max": 400}

PREPARED_POINTS = 200  # samples per card after preparation (features are taken on these)


@dataclass(frozen=True)
class CardSet:
    """Prepared cards (B, 200) with their labels: ``position`` [m], ``load`` [N], ``condition``
    ids, ``severity`` [0-1]; ``liquid_rate`` [m3/d] and ``fillage`` from the simulator."""

    position: np.ndarray
    load: np.ndarray
    condition: np.ndarray
    severity: np.ndarray
    liquid_rate: np.ndarray
    fillage: np.ndarray


def perturbation(size: int, rng: np.random.Generator, spread: float = 1.0) -> Perturbation:
    """Uniform perturbation of the operating point, ``spread`` times OPERATING_POINT_SPREAD."""
    return Perturbation(**{
        name: 1.0 + rng.uniform(-width * spread, width * spread, size)
        for name, width in OPERATING_POINT_SPREAD.items()
    })


def measure(position: np.ndarray, load: np.ndarray, fluid_load: float, static_load_max: float,
            rng: np.random.Generator, error: dict[str, float] = MEASUREMENT_ERROR) -> tuple[list, list]:
    """What a controller would report for simulated cards: gain and offset error, noise, a random
    number of samples and a random start phase (ragged lists of arrays)."""
    n = position.shape[0]
    gain = 1 + rng.uniform(-error["gain"], error["gain"], n)[:, None]
    offset = rng.uniform(-error["offset"], error["offset"], n)[:, None] * static_load_max
    measured = load * gain + offset + rng.normal(0.0, error["noise"] * fluid_load, load.shape)
    positions, loads = [], []
    phase = np.arange(position.shape[1]) / position.shape[1]
    for i in range(n):
        points = int(rng.integers(error["points_min"], error["points_max"] + 1))
        start = rng.uniform(0, 1)
        t = (start + np.arange(points) / points) % 1.0
        positions.append(np.interp(t, phase, position[i], period=1.0))
        loads.append(np.interp(t, phase, measured[i], period=1.0))
    return positions, loads


def simulated_card_set(
    well: Well,
    per_condition: int,
    seed: int,
    spread: float = 1.0,
    conditions: Sequence[str] = CONDITION_IDS,
    error: dict[str, float] | None = MEASUREMENT_ERROR,
    on_progress: Callable[[float], None] | None = None,
) -> CardSet:
    """``per_condition`` cards of each condition near the well's operating point: severities
    uniform over each condition's range, each card with its own perturbation, then measured and
    prepared as a field card would be."""
    rng = np.random.default_rng(seed)
    ids = [c for c in conditions for _ in range(per_condition)]
    severity = rng.uniform(0.0, 1.0, len(ids))
    faults = fault_parameters(ids, severity, rng)
    result = simulate(well, faults, perturbation(len(ids), rng, spread), points=400,
                      on_stroke=(lambda done, most: on_progress(done / most)) if on_progress else None)
    if error is None:
        positions, loads = list(result.position), list(result.load)
    else:
        positions, loads = measure(result.position, result.load, well.fluid_load,
                                   well.buoyant_rod_weight + well.fluid_load, rng, error)
    prepared_position, prepared_load = prepare_cards(MeasuredCards.from_arrays(positions, loads), PREPARED_POINTS)
    return CardSet(
        position=prepared_position,
        load=prepared_load,
        condition=np.array(ids),
        severity=severity,
        liquid_rate=result.liquid_rate,
        fillage=result.fillage,
    )


#: The fleet model's range of wells (issue 4): pump depth [m], plunger diameter [m], stroke [m],
#: strokes per minute, rod materials (the top taper's; the bottom taper is steel sinker bars).
FLEET_RANGES: dict[str, tuple] = {
    "depth": (500.0, 3000.0),
    "plunger_diameter": (0.028, 0.095),
    "stroke": (1.2, 8.0),
    "strokes_per_minute": (1.0, 12.0),
    "materials": ("steel", "fibreglass", "carbon_fibre"),
    "units": ("beam", "belt", "harmonic"),
}
ROD_DIAMETERS = (0.019, 0.022, 0.025)  # [m]
MAX_ROD_STRESS = 200e6  # [Pa] rod designs above this peak static stress are redrawn


def random_well(rng: np.random.Generator) -> Well:
    """A plausible well drawn from :data:`FLEET_RANGES`: a two-taper string whose top taper is
    of a random material over a steel bottom, a pump speed limited so the string is not driven
    near resonance, and a peak static stress below :data:`MAX_ROD_STRESS`."""
    from .wells import well_from_dict  # noqa: PLC0415

    for _ in range(200):
        depth = rng.uniform(*FLEET_RANGES["depth"])
        plunger = rng.uniform(*FLEET_RANGES["plunger_diameter"])
        stroke = rng.uniform(*FLEET_RANGES["stroke"])
        material = str(rng.choice(FLEET_RANGES["materials"]))
        unit = str(rng.choice(FLEET_RANGES["units"]))
        top_share = rng.uniform(0.5, 0.75) if material != "steel" else rng.uniform(0.3, 0.6)
        diameter = float(rng.choice(ROD_DIAMETERS))
        # N / N0 < 0.5 with N0 = a / 4L [1/s] (RP 11L's dimensionless speed, kept in its range)
        n_limit = 0.5 * 60 * 4968 / (4 * depth) if material == "steel" else 0.5 * 60 * 4000 / (4 * depth)
        spm = rng.uniform(FLEET_RANGES["strokes_per_minute"][0], min(FLEET_RANGES["strokes_per_minute"][1], n_limit))
        data = {
            "name": "fleet-random",
            "pumping_unit": ({"type": "beam", "designation": "C-320D-256-120"} if unit == "beam"
                             else {"type": "belt", "sprocket_radius_m": min(0.5, 0.2 * stroke)} if unit == "belt"
                             else {"type": "harmonic"}),
            "stroke_length_m": stroke,
            "strokes_per_minute": spm,
            "rod_string": [
                {"material": material, "diameter_m": diameter, "length_m": depth * top_share},
                {"material": "steel", "diameter_m": max(diameter, 0.022), "length_m": depth * (1 - top_share)},
            ],
            "pump": {"plunger_diameter_m": plunger, "depth_m": depth},
            "tubing": {"inner_diameter_mm": 76 if plunger > 0.06 else 62},
            "fluid": {"density_kg_m3": rng.uniform(850, 1050)},
            "submergence_m": rng.uniform(50, min(800, 0.5 * depth)),
            "damping": rng.uniform(0.05, 0.2),
        }
        try:
            well = well_from_dict(data)
        except ValueError:
            continue
        top_area = np.pi * diameter**2 / 4
        if (well.buoyant_rod_weight + well.fluid_load) / top_area < MAX_ROD_STRESS:
            return well
    raise RuntimeError("no plausible well found in FLEET_RANGES")


def fleet_card_set(wells: int, per_condition: int, seed: int, spread: float = 1.0,
                   on_progress: Callable[[float], None] | None = None) -> CardSet:
    """Cards of ``wells`` random wells, ``per_condition`` of each condition per well."""
    rng = np.random.default_rng(seed)
    parts = []
    for i in range(wells):
        well = random_well(rng)
        parts.append(simulated_card_set(well, per_condition, int(rng.integers(0, 2**31 - 1)), spread))
        if on_progress:
            on_progress((i + 1) / wells)
    return CardSet(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in CardSet.__dataclass_fields__})
