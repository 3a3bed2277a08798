"""How near each condition's simulated cards come to the development field's cards of its
operators' label, over a grid of its fault parameter: the calibration of the fleet's fault
severities (rodpump.conditions.FLEET_FAULT_RANGES, issue 12).

On ``--wells`` random fleet wells (rodpump.dataset.random_well, measured as the fleet's cards
are), each condition's cards are simulated at every value of its grid. Their ``shape`` features
(the fleet model's), standardised over all the simulated cards, are compared with the features of
the label's development cards (data/field/) by the energy distance
(rodpump.card_statistics.energy_distance), at each grid value and over every contiguous range of
the grid (each value equally weighted). The field cards only calibrate: no classifier is trained
or scored here. Reported per condition: the distance at each value, at the seed's range
(rodpump.conditions.CONDITIONS), at the fleet's, and the nearest range of the grid; and the
distance to a normal card, against which a range is worth little.

    .venv/bin/python bench/fault_ranges.py [--wells 96] [--seed 20261224]

Prints one JSON object as its last line.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from field import development_cards, prepared_field_cards, standardised_over  # noqa: E402

from cli.progress import ProgressBar  # noqa: E402
from rodpump.card_statistics import energy_distance  # noqa: E402
from rodpump.conditions import FLEET_FAULT_RANGES, condition, fault_parameters  # noqa: E402
from rodpump.dataset import FLEET_MEASUREMENT_ERROR, concatenated, faulted_card_set, random_well  # noqa: E402
from rodpump.features import card_features  # noqa: E402

#: Each mapped condition's fault parameter and the grid it is simulated at, mild to severe, wider
#: than the seed's range both ways; a tubing leak's hole sits at mid-depth of its range.
GRIDS: dict[str, tuple[str, list[float]]] = {
    "gas_influence": ("gas_fraction", [0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]),
    "insufficient_liquid": ("liquid_supply", [0.95, 0.9, 0.85, 0.75, 0.65, 0.55, 0.45, 0.35, 0.3, 0.2]),
    "standing_valve_leak": ("sv_leak", [0.3, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0]),
    "traveling_valve_leak": ("tv_leak", [0.3, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0]),
    "top_pump_bump": ("top_overtravel", [0.02, 0.04, 0.08, 0.12, 0.16, 0.24, 0.32, 0.4, 0.5]),
    "bottom_pump_bump": ("bottom_overtravel", [0.02, 0.04, 0.08, 0.12, 0.16, 0.24, 0.32, 0.4, 0.5]),
    "rod_parting": ("parting_fraction", [0.95, 0.85, 0.75, 0.65, 0.55, 0.45, 0.35, 0.25]),
    "tubing_leak": ("tubing_leak_share", [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]),
    "heavy_oil": ("viscosity", [0.05, 0.1, 0.2, 0.3, 0.5, 0.8, 1.2, 1.5, 2.5]),
}
NORMAL_CARDS = 4  # a well's normal cards, against which each label's distance to a normal card is read


def grid_cards(rng: np.random.Generator, wells: int, bar):
    """Every grid value of every condition (and a few normal cards) on each of ``wells`` random
    fleet wells: the card set, and each card's grid value (NaN for the normal cards)."""
    ids = ["normal"] * NORMAL_CARDS + [c for c, (_, grid) in GRIDS.items() for _ in grid]
    value = np.array([np.nan] * NORMAL_CARDS + [v for _, grid in GRIDS.values() for v in grid])
    # each condition's range spans its grid, and each card's severity puts it at its value
    ranges = {c: {p: (grid[0], grid[-1])} for c, (p, grid) in GRIDS.items()}
    ranges["tubing_leak"]["tubing_leak_depth"] = (0.55, 0.55)
    severity = np.zeros(len(ids))
    for c, (_, grid) in GRIDS.items():
        rows = np.array(ids) == c
        severity[rows] = (np.array(grid) - grid[0]) / (grid[-1] - grid[0])
    parts = []
    for i in range(wells):
        well = random_well(rng)
        faults = fault_parameters(ids, severity, rng, ranges=ranges)
        parts.append(faulted_card_set(well, ids, severity, faults, rng, error=FLEET_MEASUREMENT_ERROR))
        bar("simulating", 0.9 * (i + 1) / wells)
    return concatenated(parts), np.tile(value, wells)


def range_distance(field_rows: np.ndarray, simulated: np.ndarray, values: np.ndarray, low: float, high: float) -> float:
    """The energy distance from the field's cards to the simulated cards whose grid value lies in
    [low, high] (either order)."""
    inside = (values >= min(low, high) - 1e-9) & (values <= max(low, high) + 1e-9)
    return round(energy_distance(field_rows, simulated[inside]), 3)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--wells", type=int, default=96, help="random fleet wells")
    parser.add_argument("--seed", type=int, default=20261224)
    args = parser.parse_args()
    started = time.perf_counter()
    bar = ProgressBar("fault-ranges")
    cards, values = grid_cards(np.random.default_rng(args.seed), args.wells, bar)
    field = development_cards()
    field_position, field_load = prepared_field_cards(field)
    simulated, field_features = standardised_over(card_features("shape", cards.position, cards.load),
                                                  card_features("shape", field_position, field_load))
    field_condition = np.array([c["condition"] or "" for c in field])
    normal = simulated[cards.condition == "normal"]
    report: dict = {"wells": args.wells, "seed": args.seed, "conditions": {}}
    for c, (parameter, grid) in GRIDS.items():
        rows = field_features[field_condition == c]
        own, own_values = simulated[cards.condition == c], values[cards.condition == c]
        seed_range = condition(c).ranges[parameter]
        fleet_range = FLEET_FAULT_RANGES.get(c, {}).get(parameter, seed_range)
        contiguous = [(range_distance(rows, own, own_values, grid[i], grid[j]), grid[i], grid[j])
                      for i in range(len(grid)) for j in range(i + 1, len(grid))]
        nearest = min(contiguous)
        report["conditions"][c] = {
            "parameter": parameter,
            "per_value": {str(v): range_distance(rows, own, own_values, v, v) for v in grid},
            "seed_range": [*seed_range, range_distance(rows, own, own_values, *seed_range)],
            "fleet_range": [*fleet_range, range_distance(rows, own, own_values, *fleet_range)],
            "nearest_range": [nearest[1], nearest[2], nearest[0]],
            "normal_card": round(energy_distance(rows, normal), 3),
        }
        bar("distances", 0.9 + 0.1 * len(report["conditions"]) / len(GRIDS))
    report["seconds"] = round(time.perf_counter() - started, 1)
    bar("done", 1.0)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
