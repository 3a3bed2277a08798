"""Production-rate inversion against synthetic truth: for each of normal, gas influence,
insufficient liquid, SV leak and TV leak, 10 random severities on 3 example wells, a simulated
card with measurement noise and resampling, the inversion the `invert` job runs, and the error
of its liquid rate. Prints one JSON object as its last line.

    .venv/bin/python bench/inversion.py [--per-condition 10]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cli.progress import ProgressBar  # noqa: E402
from rodpump.dataset import measure  # noqa: E402
from rodpump.inversion import FEASIBLE, invert  # noqa: E402
from rodpump.solver import simulate_conditions  # noqa: E402
from rodpump.wells import well_from_dict  # noqa: E402

WELLS = ["seed_well_01", "seed_well_06", "seed_well_31"]
NOISE = {"noise": 0.005, "offset": 0.0, "gain": 0.0, "points_min": 150, "points_max": 300}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--per-condition", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    errors, seconds, worst = [], [], []
    by_condition: dict[str, list[float]] = {c: [] for c in FEASIBLE}
    total = len(WELLS) * len(FEASIBLE) * args.per_condition
    bar = ProgressBar("inversion")
    done = 0
    for name in WELLS:
        well = well_from_dict(json.loads((ROOT / "examples" / "wells" / f"{name}.json").read_text()))
        for cid in FEASIBLE:
            severities = rng.uniform(0, 1, args.per_condition)
            truth = simulate_conditions(well, [cid] * args.per_condition, severities,
                                        seed=int(rng.integers(1 << 30)), points=400)
            positions, loads = measure(truth.position, truth.load, well.fluid_load,
                                       well.buoyant_rod_weight + well.fluid_load, rng, NOISE)
            for i in range(args.per_condition):
                result = invert(well, positions[i], loads[i], cid)
                error = abs(result.liquid_rate - truth.liquid_rate[i]) / max(truth.liquid_rate[i], 1e-9)
                errors.append(error)
                by_condition[cid].append(error)
                seconds.append(result.seconds)
                worst.append((error, name, cid, round(float(severities[i]), 3)))
                done += 1
                bar(f"{name[:12]} {cid[:14]}", done / total)
    errors = np.array(errors)
    print(json.dumps({
        "median_rel_error_q": round(float(np.median(errors)), 4),
        "p90_rel_error_q": round(float(np.percentile(errors, 90)), 4),
        "max_rel_error_q": round(float(errors.max()), 4),
        "median_seconds": round(float(np.median(seconds)), 3),
        "max_seconds": round(float(np.max(seconds)), 3),
        "cases": int(errors.size),
        "median_rel_error_q_by_condition": {c: round(float(np.median(v)), 4) for c, v in by_condition.items()},
        "worst": sorted(worst, reverse=True)[:3],
    }))


if __name__ == "__main__":
    main()
