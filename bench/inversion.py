"""Production-rate inversion against synthetic truth, honestly (issue 15), and on the real well
6679658 against its well test. Prints one JSON object as its last line.

    .venv/bin/python bench/inversion.py [--per-condition 5] [--nominal-per-condition 2] [--train-per-condition 64]

For each of 3 example wells a model of the well is trained first, by the training job's own
code (worker.training.train_and_store, ``--train-per-condition`` cards a condition: by default
the training job's own 64, so that the diagnosis is the one the service would give). Then, for each
of the conditions the inversion covers (normal, gas influence, insufficient liquid, SV and TV leaks, top and
bottom pump bumps, sand: rodpump.inversion.FEASIBLE), ``--per-condition`` truth cards:

- the severity uniform over the condition's range, as before;
- the operating point perturbed: stroke rate, intake pressure (its submergence), fluid density
  each uniform within +-10 %, the damping 2-10 % above or below the well's (off the inversion's
  damping grid, whose factors are 0.7, 1 and 1.4), plus the stuffing box's friction
  (rodpump.dataset.STUFFING_BOX_FRICTION), as the training cards carry it;
- the card as a controller reports it: rodpump.dataset.measure at the measurement model's levels
  (MEASUREMENT_ERROR: noise, ripple, resolution, load-cell gain +-3 % and offset +-2 % of F_smax,
  100-400 samples), with its sample times at the truth's stroke period; no partial strokes (a
  card missing part of its stroke is not one stroke, and its sample times would say a shorter one);
- the condition inverted is the one the well's model diagnoses (its likeliest class: the
  production job's condition for an ``uncertain`` answer too). A card diagnosed as a condition
  that stops production gets Q = 0 (error 1), one diagnosed as a condition without an
  inversion (heavy oil, a plunger out of barrel: the service refuses it) gets no rate and
  counts as an error of 1.

``rel_error_q`` is |Q - Q_true| / Q_true at 24 h of pumping, both at the truth's own stroke rate,
where Q_true is at least ``NEAR_ZERO`` (5 %) of the pump's displacement 1440 N A_p S; below that
(a severe valve leak, whose pump delivers little or nothing) the
error is taken over 5 % of the displacement, an operator's scale for a well that makes almost
nothing, and the case is counted in ``near_zero_truth``. ``misdiagnosed`` counts the cards diagnosed as another condition. ``nominal_*``: the old bench's
case, kept for comparison (truth at the nominal operating point, white noise only, no load-cell
error, the condition given), ``--nominal-per-condition`` cards a condition and well.

``baseline_simulation_seconds``: in the same run, before the cases and after them, the median
of three simulations of one batch as large as the inversion's coarse grid (48 normal cards of
the first well); ``median_seconds_in_baselines`` is ``median_seconds`` over it, the figure to
compare across machines (this machine is shared and its speed varies from session to session).

``field.6679658``: the real well's card (bench/field_well.py's files, in time order) inverted as a
normal card (the vendor's analysis: 98 % fillage), the daily rate at the well test's 20.15 pumping
hours (the well's ``pumping_hours_per_day``) against the well test's liquid.
"""

from __future__ import annotations

import argparse
import inspect
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from accuracy import onnx_predict  # noqa: E402
from field_well import BBL, EXAMPLE, FIELD, LBF, ROOT  # noqa: E402

from cli.progress import ProgressBar  # noqa: E402
from modelstore import ModelStore  # noqa: E402
from rodpump.cards import measured_cards, prepare_cards  # noqa: E402
from rodpump.conditions import BY_ID, fault_parameters  # noqa: E402
from rodpump.dataset import MEASUREMENT_ERROR, PREPARED_POINTS, STUFFING_BOX_FRICTION, measure, stuffing_box_friction  # noqa: E402
from rodpump.inversion import FEASIBLE, invert  # noqa: E402
from rodpump.solver import Perturbation, simulate, simulate_conditions  # noqa: E402
from rodpump.wells import INCH, Well, well_from_dict  # noqa: E402
from worker.training import train_and_store  # noqa: E402

WELLS = ["seed_well_01", "seed_well_06", "seed_well_31"]
NOMINAL_NOISE = {"noise": 0.005, "offset": 0.0, "gain": 0.0, "points_min": 150, "points_max": 300}
TRUTH_ERROR = MEASUREMENT_ERROR | {"partial": 0.0}
OPERATING_POINT = 0.10  # +- share of stroke rate, submergence and fluid density
DAMPING_OFF_GRID = (0.02, 0.10)  # share of the well's damping the truth's is above or below
NEAR_ZERO = 0.05  # share of the pump's displacement below which a rate error is over that share


def load_example(name: str) -> Well:
    return well_from_dict(json.loads((ROOT / "examples" / "wells" / f"{name}.json").read_text()))


def truth_perturbation(size: int, rng: np.random.Generator) -> Perturbation:
    """Each case's operating point: +-10 % stroke rate, submergence, fluid density; the damping off
    the search grid; stroke and pump depth as registered."""
    spread = lambda: 1.0 + rng.uniform(-OPERATING_POINT, OPERATING_POINT, size)  # noqa: E731
    damping = 1.0 + rng.choice([-1.0, 1.0], size) * rng.uniform(*DAMPING_OFF_GRID, size)
    return Perturbation(speed=spread(), stroke=np.ones(size), submergence=spread(), fluid_density=spread(),
                        damping=damping, pump_depth=np.ones(size))


def honest_cases(well: Well, name: str, store: ModelStore, per_condition: int, rng, bar) -> list[dict]:
    """The truth cards of one well, diagnosed by its model and inverted as the production job does."""
    ids = [c for c in FEASIBLE for _ in range(per_condition)]
    pert = truth_perturbation(len(ids), rng)
    truth = simulate(well, fault_parameters(ids, rng.uniform(0, 1, len(ids)), rng), pert, points=400)
    load = truth.load + stuffing_box_friction(truth.position, rng.uniform(*STUFFING_BOX_FRICTION, len(ids)))
    positions, loads = measure(truth.position, load, truth.fluid_load, truth.static_load_max, rng, TRUTH_ERROR)
    periods = well.period / pert.speed
    times = [np.arange(x.size) * period / x.size for x, period in zip(positions, periods)]
    cards, errors = measured_cards(positions, loads, times)
    assert not any(errors), errors
    x, f = prepare_cards(cards, PREPARED_POINTS)
    diagnosed = onnx_predict(store, name, x, f)
    cases = []
    for i, (cid, condition) in enumerate(zip(ids, diagnosed)):
        bar(f"{name[:12]} {cid[:14]}", (i + 1) / len(ids))
        if condition in FEASIBLE or not BY_ID[condition].produces:
            result = invert(well, positions[i], loads[i], condition, times[i])
            rate, seconds, fit = result.liquid_rate, result.seconds, result.fit_error
        else:  # the service refuses it (422 not_invertible): no rate
            rate, seconds, fit = None, None, None
        q = truth.liquid_rate[i]
        scale = rate_scale(well, q, pert.speed[i])
        cases.append({"well": name, "condition": cid, "diagnosed": str(condition),
                      "error": 1.0 if rate is None else abs(rate - q) / scale, "near_zero": bool(scale > q),
                      "seconds": seconds, "fit_error": fit, "rate": rate, "truth": float(q)})
    return cases


def rate_scale(well: Well, rate: float, speed: float = 1.0) -> float:
    """What a rate error is relative to [m3/d]: the true ``rate`` [m3/d], at least NEAR_ZERO of the
    pump's displacement at ``speed`` times the well's stroke rate."""
    displacement = 1440 * well.strokes_per_minute * speed * well.pump.plunger_area * well.stroke_length
    return max(float(rate), NEAR_ZERO * displacement)


def nominal_cases(well: Well, name: str, per_condition: int, rng) -> list[dict]:
    """The old bench's case: the truth at the nominal operating point, white noise only, the
    condition given."""
    cases = []
    for cid in FEASIBLE:
        severities = rng.uniform(0, 1, per_condition)
        truth = simulate_conditions(well, [cid] * per_condition, severities, seed=int(rng.integers(1 << 30)), points=400)
        positions, loads = measure(truth.position, truth.load, well.fluid_load,
                                   well.buoyant_rod_weight + well.fluid_load, rng, NOMINAL_NOISE)
        for i in range(per_condition):
            result = invert(well, positions[i], loads[i], cid)
            scale = rate_scale(well, truth.liquid_rate[i])
            cases.append({"error": abs(result.liquid_rate - truth.liquid_rate[i]) / scale,
                          "near_zero": bool(scale > truth.liquid_rate[i]), "seconds": result.seconds,
                          "fit_error": result.fit_error})
    return cases


def field_well_6679658() -> dict:
    """The real card in time order, inverted as normal, at the well test's pumping hours."""
    field = json.loads(FIELD.read_text())
    test = field["WellTestData"]
    well = well_from_dict(json.loads(EXAMPLE.read_text()) | {"pumping_hours_per_day": test["WellTestRuntime"]})
    x = np.array(field["cardData"]["Position"])[::-1] * INCH  # the export stores it reversed
    f = np.array(field["cardData"]["Load"])[::-1] * LBF
    result = invert(well, x - x.min(), f, "normal")
    rate, well_test = result.daily_liquid_rate / BBL, test["OilRate"] + test["WaterRate"]
    return {"rate_bbl_d": round(rate, 2), "well_test_bbl_d": round(well_test, 2),
            "rel_error": round(rate / well_test - 1, 4), "pumping_hours_per_day": result.pumping_hours_per_day,
            "rate_24h_bbl_d": round(result.liquid_rate / BBL, 2), "load_gain": round(result.load_gain, 4),
            "load_offset_n": round(result.load_offset, 1), "fit_error": round(result.fit_error, 4)}


BASELINE_CARDS = 48  # the coarse grid's batch: 16 parameter values x 3 dampings (rodpump.inversion)


def baseline_seconds(well: Well, repeats: int = 3) -> float:
    """Median wall time [s] of one forward simulation of :data:`BASELINE_CARDS` normal cards."""
    faults = fault_parameters(["normal"] * BASELINE_CARDS)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(well, faults)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def summary(cases: list[dict], prefix: str = "") -> dict:
    errors = np.array([c["error"] for c in cases])
    seconds = [c["seconds"] for c in cases if c["seconds"] is not None]
    fits = [c["fit_error"] for c in cases if c["fit_error"] is not None]
    return {f"{prefix}cases": int(errors.size),
            f"{prefix}median_rel_error_q": round(float(np.median(errors)), 4),
            f"{prefix}p90_rel_error_q": round(float(np.percentile(errors, 90)), 4),
            f"{prefix}max_rel_error_q": round(float(errors.max()), 4),
            f"{prefix}median_fit_error": round(float(np.median(fits)), 4),
            f"{prefix}median_seconds": round(float(np.median(seconds)), 3),
            f"{prefix}max_seconds": round(float(np.max(seconds)), 3),
            f"{prefix}near_zero_truth": int(sum(c["near_zero"] for c in cases))}


#: The training job's own training-set size (worker.training.train_and_store's default).
TRAINING_PER_CONDITION = inspect.signature(train_and_store).parameters["per_condition"].default


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--per-condition", type=int, default=5)
    parser.add_argument("--nominal-per-condition", type=int, default=2)
    parser.add_argument("--train-per-condition", type=int, default=TRAINING_PER_CONDITION)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    bar = ProgressBar("inversion")
    started = time.perf_counter()
    cases, nominal = [], []
    baselines = [baseline_seconds(load_example(WELLS[0]))]
    with tempfile.TemporaryDirectory() as tmp:
        store = ModelStore(tmp)
        for k, name in enumerate(WELLS):
            well = load_example(name)
            train_and_store(well, store, name, per_condition=args.train_per_condition,
                            validation_per_condition=max(4, min(24, args.train_per_condition // 2)), seed=args.seed,
                            progress=lambda stage, fraction: bar(f"{name[:12]} training", (k + 0.4 * fraction) / len(WELLS)))
            cases += honest_cases(well, name, store, args.per_condition, rng,
                                  lambda stage, fraction: bar(stage, (k + 0.4 + 0.5 * fraction) / len(WELLS)))
            nominal += nominal_cases(well, name, args.nominal_per_condition, rng)
    baselines.append(baseline_seconds(load_example(WELLS[0])))
    bar("well 6679658", 0.99)
    field = field_well_6679658()
    bar("done", 1.0)
    errors = {c: [x["error"] for x in cases if x["condition"] == c] for c in FEASIBLE}
    worst = sorted(cases, key=lambda c: -c["error"])[:3]
    baseline = float(np.median(baselines))
    result = summary(cases)
    print(json.dumps({
        **result,
        "baseline_simulation_seconds": round(baseline, 3),
        "median_seconds_in_baselines": round(result["median_seconds"] / baseline, 2),
        "misdiagnosed": int(sum(c["diagnosed"] != c["condition"] for c in cases)),
        "no_rate": sum(c["rate"] is None for c in cases),
        "field": {"6679658": field},
        **summary(nominal, "nominal_"),
        "median_rel_error_q_by_condition": {c: round(float(np.median(v)), 4) for c, v in errors.items()},
        "worst": [[round(c["error"], 4), c["well"], c["condition"], c["diagnosed"], round(c["truth"], 3)] for c in worst],
        "train_per_condition": args.train_per_condition,
        "total_seconds": round(time.perf_counter() - started, 1),
    }))


if __name__ == "__main__":
    main()
