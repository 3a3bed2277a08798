"""The fleet model on cards of wells it was not trained on, answered through ``POST /v1/diagnose``
twice: the card alone (the ``shape`` model), and the card with its well's rod string and pump
(``well``: the ``shape_loads`` model, which reads the card against the rods' buoyant weight and
the pumped-off fluid load; issue 12's "partial well data" for rod parting and tubing leak).

A figure on simulated cards, named so. Its test cards are not drawn as the fleet's training
cards were: wells of the fleet's population from another seed, their liquid redrawn beyond the
population's densities (800 to 1,150 kg/m3; the description sent gives none, so the service
takes the default 1,000), each card's operating point perturbed 1.5 times as widely, its fault at
the severities of the condition table (rodpump.conditions.CONDITIONS), not the fleet's own
(FLEET_FAULT_RANGES: gas, pounds and bottom bumps as the field's), measured as the fleet's
measurement model says. Unconverged simulations are dropped and counted.

Scoring: an answer is right when it names the simulated condition (``uncertain`` is wrong);
``load_level_recall`` is the mean recall of the four conditions a shape alone cannot place
(rodpump.conditions.LOAD_BAND: rod parting, both valve failures, tubing leak).

    .venv/bin/python bench/fleet_loads.py [--wells 12] [--per-condition 6] [--seed 20261223]

Prints one JSON object as its last line.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from _stack import stack  # noqa: E402

from cli.progress import ProgressBar  # noqa: E402
from rodpump.conditions import CONDITION_IDS, LOAD_BAND, fault_parameters  # noqa: E402
from rodpump.dataset import (FLEET_MEASUREMENT_ERROR, STUFFING_BOX_FRICTION, measure, perturbation,  # noqa: E402
                             random_well, stuffing_box_friction)
from rodpump.solver import simulate  # noqa: E402
from rodpump.wells import Well, well_to_dict  # noqa: E402

TEST_DENSITY = (800.0, 1150.0)  # [kg/m3] beyond the fleet population's 850 to 1,050
SPREAD = 1.5
MODES = ("shape", "shape_loads")


def test_wells(count: int, rng: np.random.Generator) -> list[Well]:
    """Wells of the fleet's population (another seed), their liquid redrawn beyond its densities."""
    wells = []
    for _ in range(count):
        well = random_well(rng)
        wells.append(replace(well, fluid=replace(well.fluid, density=float(rng.uniform(*TEST_DENSITY)))))
    return wells


def described(well: Well) -> dict:
    """What a client sends of the well: its rod string and pump, no liquid."""
    data = well_to_dict(well)
    return {"rod_string": data["rod_string"],
            "pump": {"plunger_diameter_m": well.pump.plunger_diameter, "depth_m": well.pump.depth}}


def measured_cards(well: Well, per_condition: int, rng: np.random.Generator) -> tuple[list, list, list, int]:
    """Cards of every condition, measured as a controller records them: (positions [m], loads [N],
    conditions, unconverged dropped)."""
    ids = [c for c in CONDITION_IDS for _ in range(per_condition)]
    faults = fault_parameters(ids, rng.uniform(0.0, 1.0, len(ids)), rng)
    result = simulate(well, faults, perturbation(len(ids), rng, SPREAD), points=400)
    kept = np.flatnonzero(result.converged)
    position = result.position[kept]
    load = result.load[kept] + stuffing_box_friction(position, rng.uniform(*STUFFING_BOX_FRICTION, kept.size))
    positions, loads = measure(position, load, well.fluid_load, well.buoyant_rod_weight + well.fluid_load, rng,
                               FLEET_MEASUREMENT_ERROR)
    return positions, loads, [ids[k] for k in kept], len(ids) - kept.size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--wells", type=int, default=12)
    parser.add_argument("--per-condition", type=int, default=6)
    parser.add_argument("--seed", type=int, default=20261223)
    args = parser.parse_args()
    started = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    bar = ProgressBar("fleet_loads")
    cards, dropped = [], 0
    wells = test_wells(args.wells, rng)
    for i, well in enumerate(wells):
        positions, loads, ids, unconverged = measured_cards(well, args.per_condition, rng)
        dropped += unconverged
        cards += [(well, p, f, c) for p, f, c in zip(positions, loads, ids)]
        bar("simulating", 0.6 * (i + 1) / len(wells))
    answers: dict[str, list[dict]] = {mode: [] for mode in MODES}
    with stack() as base, httpx.Client(base_url=base, timeout=30) as client:
        for i, (well, position, load, _) in enumerate(cards):
            card = {"position": np.round(position, 4).tolist(), "load": np.round(load, 1).tolist()}
            for mode, body in (("shape", card), ("shape_loads", card | {"well": described(well)})):
                response = client.post("/v1/diagnose", json=body)
                response.raise_for_status()
                answers[mode].append(response.json())
            if i % 20 == 0:
                bar("diagnosing", 0.6 + 0.4 * i / len(cards))
    bar("done", 1.0)
    truth = np.array([c for *_, c in cards])
    served = {mode: {a["feature_set"] for a in answers[mode]} for mode in MODES}
    right = {mode: np.array([a["condition"] for a in answers[mode]]) == truth for mode in MODES}
    recall = {c: {mode: round(float(right[mode][truth == c].mean()), 4) for mode in MODES} for c in CONDITION_IDS}
    answered = {mode: np.array([a["condition"] for a in answers[mode]]) for mode in MODES}
    # each condition's commonest wrong answer with its rod string and pump (uncertain included)
    mistaken_for = {c: Counter(answered["shape_loads"][(truth == c) & ~right["shape_loads"]]).most_common(1)
                    for c in CONDITION_IDS}
    print(json.dumps({
        "figure": "fleet model on simulated cards of wells it was not trained on, card alone vs with rod string and pump",
        "wells": len(wells), "cards": len(cards), "unconverged_dropped": dropped,
        "feature_sets": {mode: sorted(served[mode]) for mode in MODES},
        "accuracy": {mode: round(float(right[mode].mean()), 4) for mode in MODES},
        "load_level_recall": {mode: round(float(np.mean([recall[c][mode] for c in LOAD_BAND])), 4)
                              for mode in MODES},
        "uncertain": {mode: round(float(np.mean([a["condition"] == "uncertain" for a in answers[mode]])), 4)
                      for mode in MODES},
        "recall": recall,
        "shape_loads_mistaken_for": {c: [str(m[0][0]), m[0][1]] for c, m in mistaken_for.items() if m},
        "seconds": round(time.perf_counter() - started, 1),
    }))


if __name__ == "__main__":
    main()
