"""Accuracy on simulated cards: for each of the six example wells (the seed's Table 1 and the
RP 11L example), train a model with the defaults of ``train_and_store`` (cards simulated near
the well's operating point), then test it on 16 x ``--per-condition`` fresh simulated cards. The
figure is accuracy on simulated cards, not on field cards (``bench/field.py`` is that one).

The test cards differ from the training cards only in their seed and in an operating point
perturbed 1.5 times wider; the simulator, the fault-parameter ranges and the measurement model
(noise, load-cell error, resampling) are the training's. The exported ONNX model is what is
tested, through the same feature code the service uses. The fleet model (shipped in models/) is
tested on the same cards.

The stress line tests the same trained models (not retrained) on cards drawn otherwise than
their training cards, one change at a time, each on top of the 1.5 x wider operating point:

- ``noise_4x``: 4 times the white load noise and the load ripple of the measurement model;
- ``offset_10pct``: load-cell offset up to +-10 % of F_smax instead of +-2 %;
- ``other_unit``: the well's pumping unit replaced by the catalogue's beam unit (either
  rotation) whose polished-rod motion differs most from the well's own;
- ``extrapolated_faults``: severities beyond each condition's severe end, up to 25 % of its
  range further; where that would cross into another condition (valve leaks into valve
  failures, a tubing leak's share of lift lost into a travelling-valve failure) the parameter is
  left at its range end, and a gas fraction stays below 0.99.

Stress cards that the simulator did not bring to periodic steady state (``converged`` false) are
redrawn, not used; how many were is reported. Prints one JSON object as its last line.

    .venv/bin/python bench/accuracy.py [--per-condition 50]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import fields, replace
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cli.progress import ProgressBar  # noqa: E402
from modelstore import FLEET, ModelStore  # noqa: E402
from rodpump.cards import MeasuredCards, prepare_cards  # noqa: E402
from rodpump.conditions import CONDITION_IDS, FaultParameters, condition, fault_parameters  # noqa: E402
from rodpump.dataset import (  # noqa: E402
    MEASUREMENT_ERROR,
    PREPARED_POINTS,
    STUFFING_BOX_FRICTION,
    CardSet,
    described_string,
    measure,
    perturbation,
    simulated_card_set,
    stuffing_box_friction,
)
from rodpump.features import card_features  # noqa: E402
from rodpump.kinematics import polished_rod_position  # noqa: E402
from rodpump.onnx_export import onnx_session  # noqa: E402
from rodpump.solver import simulate  # noqa: E402
from rodpump.wells import BEAM_UNITS, PumpingUnit, Well, well_from_dict  # noqa: E402
from worker.training import train_and_store  # noqa: E402

WELLS = ["seed_well_01", "seed_well_06", "seed_well_20", "seed_well_21", "seed_well_31", "rp11l_example"]
FIGURE = "accuracy on simulated cards"
TEST_SPREAD = 1.5  # operating-point perturbation of the test cards, times the training's

NOISE_FACTOR = 4.0  # stress: white load noise and ripple times this
STRESS_OFFSET = (-0.10, 0.10)  # stress: load-cell offset [fraction of F_smax]
#: stress: severities drawn from this range (0 mild, 1 severe: the training's range is [0, 1])
EXTRAPOLATED_SEVERITY = (1.0, 1.25)
#: fault parameters left at their range end, where going further crosses into another condition
HELD_AT_RANGE_END = {
    "standing_valve_leak": ("sv_leak",),  # beyond 4 the relieved share of the load fades: a failure's bar
    "traveling_valve_leak": ("tv_leak",),  # the same for the TV, beyond 3
    "tubing_leak": ("tubing_leak_share",),  # all the lift lost is a TV failure at the surface
}
PHYSICAL_LIMITS = {"gas_fraction": (0.0, 0.99)}
MAX_REDRAWS = 5  # rounds of redrawing unconverged stress cards; still unconverged ones are dropped
#: strokes a redrawn card may take: a leaking chamber that relaxes slowly settles in tens of
#: strokes, and redrawn at the default eight it would be redrawn again and again, and dropped
REDRAW_MAX_STROKES = 40


def onnx_predict(store: ModelStore, name: str, position, load) -> np.ndarray:
    model = store.active(name)
    features = card_features(model.meta["feature_set"], position, load, **model.meta.get("static_loads", {}))
    labels, _ = onnx_session(model.onnx_path.read_bytes()).run(["label", "probabilities"],
                                                                {"features": features.astype(np.float32)})
    return np.array(model.meta["classes"])[labels]


def recalls(truth: np.ndarray, predicted: np.ndarray) -> dict[str, float]:
    return {c: float(np.mean(predicted[truth == c] == c)) for c in CONDITION_IDS if np.any(truth == c)}


# ---------------------------------------------------------------------------------------------
# Stressed test cards


def scaled(spec, factor: float):
    """A MEASUREMENT_ERROR range (``("log", low, high)``, ``(low, high)`` or a constant) times ``factor``."""
    if np.isscalar(spec):
        return spec * factor
    if spec[0] == "log":
        return ("log", spec[1] * factor, spec[2] * factor)
    return (spec[0] * factor, spec[1] * factor)


NOISY_MEASUREMENT = MEASUREMENT_ERROR | {key: scaled(MEASUREMENT_ERROR[key], NOISE_FACTOR) for key in ("noise", "ripple")}
OFFSET_MEASUREMENT = MEASUREMENT_ERROR | {"offset": STRESS_OFFSET}


def extrapolated_faults(ids: list[str], rng: np.random.Generator) -> FaultParameters:
    """Fault parameters beyond each condition's severe end (:data:`EXTRAPOLATED_SEVERITY`),
    but for :data:`HELD_AT_RANGE_END`, kept at the range end, and :data:`PHYSICAL_LIMITS`."""
    severity = rng.uniform(*EXTRAPOLATED_SEVERITY, len(ids))
    at_end = fault_parameters(ids, np.ones(len(ids)), rng)  # fixed fields and sand seeds too
    values = {f.name: getattr(at_end, f.name).copy() for f in fields(FaultParameters)}
    for i, cid in enumerate(ids):
        for name, (mild, severe) in condition(cid).ranges.items():
            if name not in HELD_AT_RANGE_END.get(cid, ()):
                values[name][i] = np.clip(mild + (severe - mild) * severity[i],
                                          *PHYSICAL_LIMITS.get(name, (-np.inf, np.inf)))
    values["sand_count"] = np.round(values["sand_count"])
    return FaultParameters(**values)


def in_range_faults(ids: list[str], rng: np.random.Generator) -> FaultParameters:
    return fault_parameters(ids, rng.uniform(0.0, 1.0, len(ids)), rng)


def other_unit(well: Well) -> tuple[PumpingUnit, str]:
    """The catalogue beam unit and rotation whose polished-rod motion (at the well's stroke, over
    a stroke from bottom dead centre) is farthest, RMS, from the well's own unit's; and its name."""
    tau = np.arange(400) / 400
    own = polished_rod_position(well.unit, well.stroke_length, tau)
    candidates = [PumpingUnit("beam", geometry=g, designation=d, rotation=r)
                  for d, g in BEAM_UNITS.items() for r in (1, -1)]
    distance = [float(np.sqrt(np.mean((polished_rod_position(u, well.stroke_length, tau) - own) ** 2)))
                for u in candidates]
    unit = candidates[int(np.argmax(distance))]
    rotation = "clockwise" if unit.rotation > 0 else "counterclockwise"
    return unit, f"{unit.designation} {rotation} (was {well.unit.designation or well.unit.kind})"


def stressed_card_set(well: Well, per_condition: int, seed: int, *, error: dict = MEASUREMENT_ERROR,
                      faults: Callable[[list[str], np.random.Generator], FaultParameters] = in_range_faults,
                      spread: float = TEST_SPREAD) -> tuple[CardSet, dict]:
    """``simulated_card_set``'s steps (faults, perturbation, simulation, stuffing-box friction,
    measurement, preparation) with a choice of fault parameters, and with cards that did not
    converge redrawn (same condition, new draws, up to :data:`REDRAW_MAX_STROKES` strokes) up to
    :data:`MAX_REDRAWS` times, then dropped.
    Returns the cards and the counts of unconverged draws and of dropped cards."""
    rng = np.random.default_rng(seed)
    ids = np.array([c for c in CONDITION_IDS for _ in range(per_condition)])
    position = np.full((ids.size, 400), np.nan)
    load = np.full((ids.size, 400), np.nan)
    pending, unconverged = np.arange(ids.size), 0
    for redraw in range(1 + MAX_REDRAWS):
        strokes = {"max_strokes": REDRAW_MAX_STROKES} if redraw else {}
        result = simulate(well, faults(list(ids[pending]), rng), perturbation(pending.size, rng, spread), points=400,
                          **strokes)
        done = pending[result.converged]
        position[done], load[done] = result.position[result.converged], result.load[result.converged]
        pending = pending[~result.converged]
        unconverged += pending.size
        if pending.size == 0:
            break
    kept = np.setdiff1d(np.arange(ids.size), pending)
    position, load, ids = position[kept], load[kept], ids[kept]
    load = load + stuffing_box_friction(position, rng.uniform(*STUFFING_BOX_FRICTION, ids.size))
    positions, loads = measure(position, load, well.fluid_load, well.buoyant_rod_weight + well.fluid_load, rng, error)
    prepared_position, prepared_load = prepare_cards(MeasuredCards.from_arrays(positions, loads), PREPARED_POINTS)
    nothing = np.full(ids.size, np.nan)
    rod_weight, pumped_off_fluid_load = described_string(well).static_loads
    cards = CardSet(position=prepared_position, load=prepared_load, condition=ids, severity=nothing,
                    liquid_rate=nothing, fillage=nothing, rod_weight=np.full(ids.size, rod_weight),
                    pumped_off_fluid_load=np.full(ids.size, pumped_off_fluid_load))
    return cards, {"unconverged_redrawn": int(unconverged), "dropped": int(pending.size)}


def stress_sets(well: Well) -> dict[str, dict]:
    """The stress kinds: keyword arguments of :func:`stressed_card_set` and what to report."""
    unit, unit_name = other_unit(well)
    return {
        "noise_4x": {"error": NOISY_MEASUREMENT},
        "offset_10pct": {"error": OFFSET_MEASUREMENT},
        "other_unit": {"well": replace(well, unit=unit), "note": unit_name},
        "extrapolated_faults": {"faults": extrapolated_faults},
    }


def scores(truth: np.ndarray, predicted: np.ndarray) -> dict:
    per_class = recalls(truth, predicted)
    weakest = min(per_class, key=per_class.get)
    return {"macro_accuracy": round(float(np.mean(list(per_class.values()))), 4),
            "min_class_recall": round(per_class[weakest], 4), "min_class": weakest}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--per-condition", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    fleet_store = ModelStore(ROOT / "models")
    report: dict = {"figure": FIGURE, "wells": {}}
    fleet_scores = []
    bar = ProgressBar("accuracy")
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        store = ModelStore(tmp)
        for i, name in enumerate(WELLS):
            well = well_from_dict(json.loads((ROOT / "examples" / "wells" / f"{name}.json").read_text()))
            t0 = time.perf_counter()
            trained = train_and_store(well, store, name, seed=args.seed,
                                      progress=lambda s, f: bar(f"{name[:12]} {s}", (i + 0.5 * f) / len(WELLS)))
            train_seconds = time.perf_counter() - t0
            test = simulated_card_set(well, args.per_condition, seed=10_000 + args.seed + i, spread=TEST_SPREAD)
            bar(f"{name[:12]} testing", (i + 0.55) / len(WELLS))
            predicted = onnx_predict(store, name, test.position, test.load)
            per_class = recalls(test.condition, predicted)
            fleet = recalls(test.condition, onnx_predict(fleet_store, FLEET, test.position, test.load))
            fleet_scores.append(float(np.mean(list(fleet.values()))))
            stress = {}
            kinds = stress_sets(well)
            for k, (kind, options) in enumerate(kinds.items()):
                bar(f"{name[:12]} {kind}", (i + 0.6 + 0.4 * k / len(kinds)) / len(WELLS))
                options = dict(options)
                note = options.pop("note", None)
                cards, counts = stressed_card_set(options.pop("well", well), args.per_condition,
                                                  seed=20_000 + 100 * args.seed + 10 * i + k, **options)
                stress[kind] = scores(cards.condition, onnx_predict(store, name, cards.position, cards.load)) | counts
                if note:
                    stress[kind]["unit"] = note
            report["wells"][name] = {
                "macro_accuracy": round(float(np.mean(list(per_class.values()))), 4),
                "per_class_recall": {c: round(r, 4) for c, r in per_class.items()},
                "model": f"{trained['classifier']}/{trained['feature_set']}",
                "train_seconds": round(train_seconds, 1),
                "fleet_macro_accuracy": round(fleet_scores[-1], 4),
                "stress": stress,
            }
    bar("done", 1.0)
    wells = report["wells"]
    report["mean_macro_accuracy"] = round(float(np.mean([w["macro_accuracy"] for w in wells.values()])), 4)
    report["min_class_recall"] = round(float(min(min(w["per_class_recall"].values()) for w in wells.values())), 4)
    report["fleet_mean_macro_accuracy"] = round(float(np.mean(fleet_scores)), 4)
    report["test_cards_per_well"] = 16 * args.per_condition
    report["stress"] = {}
    for kind in next(iter(wells.values()))["stress"]:
        runs = {name: w["stress"][kind] for name, w in wells.items()}
        weakest = min(runs, key=lambda name: runs[name]["min_class_recall"])
        report["stress"][kind] = {
            "mean_macro_accuracy": round(float(np.mean([r["macro_accuracy"] for r in runs.values()])), 4),
            "min_class_recall": runs[weakest]["min_class_recall"],
            "min_class": f"{runs[weakest]['min_class']} ({weakest})",
            "unconverged_redrawn": sum(r["unconverged_redrawn"] for r in runs.values()),
            "dropped": sum(r["dropped"] for r in runs.values()),
        }
    every = [r for w in wells.values() for r in w["stress"].values()]
    report["stress"]["overall"] = {
        "mean_macro_accuracy": round(float(np.mean([r["macro_accuracy"] for r in every])), 4),
        "min_class_recall": min(r["min_class_recall"] for r in every),
    }
    report["seconds"] = round(time.perf_counter() - started, 1)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
