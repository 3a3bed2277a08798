"""Solver speed: 1,024 cards (16 conditions x 64, the seed's training-set size) for the seed's
well 1#, each with its own severity and a small perturbation of the operating point, as a
training set is made. Prints one JSON object as its last line.

    .venv/bin/python bench/solver.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rodpump.conditions import CONDITION_IDS, fault_parameters  # noqa: E402
from rodpump.solver import Perturbation, simulate  # noqa: E402
from rodpump.wells import well_from_dict  # noqa: E402

WELL = Path(__file__).resolve().parent.parent / "examples" / "wells" / "seed_well_01.json"


def training_batch(per_condition: int, rng: np.random.Generator):
    ids = [c for c in CONDITION_IDS for _ in range(per_condition)]
    n = len(ids)
    faults = fault_parameters(ids, None, rng)

    def around(width):
        return 1 + rng.uniform(-width, width, n)

    perturbation = Perturbation(
        speed=around(0.05), stroke=around(0.03), submergence=around(0.2),
        fluid_density=around(0.03), damping=around(0.2), pump_depth=around(0.02),
    )
    return faults, perturbation


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--per-condition", type=int, default=64)
    args = parser.parse_args()
    well = well_from_dict(json.loads(WELL.read_text()))
    rng = np.random.default_rng(2024)
    faults, perturbation = training_batch(args.per_condition, rng)

    batch_seconds = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        result = simulate(well, faults, perturbation)
        batch_seconds.append(time.perf_counter() - start)
    single_seconds = []
    single = fault_parameters(["normal"], 0.5)
    for _ in range(max(5, args.repeats)):
        start = time.perf_counter()
        simulate(well, single)
        single_seconds.append(time.perf_counter() - start)

    seconds = statistics.median(batch_seconds)
    report = {
        "well": well.name,
        "cards": faults.size,
        "seconds": round(seconds, 3),
        "seconds_all": [round(s, 3) for s in batch_seconds],
        "cards_per_second": round(faults.size / seconds, 1),
        "single_card_ms": round(1e3 * statistics.median(single_seconds), 1),
        "nodes": result.nodes,
        "steps_per_stroke": result.steps_per_stroke,
        "strokes_max": int(result.strokes.max()),
        "strokes_median": float(np.median(result.strokes)),
        "converged_fraction": float(result.converged.mean()),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }
    print(json.dumps(report))


if __name__ == "__main__":
    main()
