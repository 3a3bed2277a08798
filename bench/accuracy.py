"""Diagnosis accuracy: for each of the six example wells (the seed's Table 1 and the RP 11L
example), train a model with the defaults, then test it on 16 x 50 fresh simulated cards made
with another seed, the operating point perturbed 1.5 times wider than in training, with noise,
load-cell error and resampling. The exported ONNX model is what is tested, through the same
feature code the service uses. The fleet model (shipped in models/) is tested on the same cards.
Prints one JSON object as its last line.

    .venv/bin/python bench/accuracy.py [--per-condition 50]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cli.progress import ProgressBar  # noqa: E402
from modelstore import FLEET, ModelStore  # noqa: E402
from rodpump.conditions import CONDITION_IDS  # noqa: E402
from rodpump.dataset import simulated_card_set  # noqa: E402
from rodpump.features import card_features  # noqa: E402
from rodpump.onnx_export import onnx_session  # noqa: E402
from rodpump.wells import well_from_dict  # noqa: E402
from worker.training import train_and_store  # noqa: E402

WELLS = ["seed_well_01", "seed_well_06", "seed_well_20", "seed_well_21", "seed_well_31", "rp11l_example"]


def onnx_predict(store: ModelStore, name: str, position, load) -> np.ndarray:
    model = store.active(name)
    features = card_features(model.meta["feature_set"], position, load, **model.meta.get("static_loads", {}))
    labels, _ = onnx_session(model.onnx_path.read_bytes()).run(["label", "probabilities"],
                                                                {"features": features.astype(np.float32)})
    return np.array(model.meta["classes"])[labels]


def recalls(truth: np.ndarray, predicted: np.ndarray) -> dict[str, float]:
    return {c: float(np.mean(predicted[truth == c] == c)) for c in CONDITION_IDS}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--per-condition", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    fleet_store = ModelStore(ROOT / "models")
    report = {"wells": {}}
    fleet_scores = []
    bar = ProgressBar("accuracy")
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        store = ModelStore(tmp)
        for i, name in enumerate(WELLS):
            well = well_from_dict(json.loads((ROOT / "examples" / "wells" / f"{name}.json").read_text()))
            t0 = time.perf_counter()
            trained = train_and_store(well, store, name, seed=args.seed,
                                      progress=lambda s, f: bar(f"{name[:12]} {s}", (i + 0.7 * f) / len(WELLS)))
            train_seconds = time.perf_counter() - t0
            test = simulated_card_set(well, args.per_condition, seed=10_000 + args.seed + i, spread=1.5)
            bar(f"{name[:12]} testing", (i + 0.9) / len(WELLS))
            predicted = onnx_predict(store, name, test.position, test.load)
            per_class = recalls(test.condition, predicted)
            fleet = recalls(test.condition, onnx_predict(fleet_store, FLEET, test.position, test.load))
            fleet_scores.append(float(np.mean(list(fleet.values()))))
            report["wells"][name] = {
                "macro_accuracy": round(float(np.mean(list(per_class.values()))), 4),
                "per_class_recall": {c: round(r, 4) for c, r in per_class.items()},
                "model": f"{trained['classifier']}/{trained['feature_set']}",
                "train_seconds": round(train_seconds, 1),
                "fleet_macro_accuracy": round(fleet_scores[-1], 4),
            }
    bar("done", 1.0)
    wells = report["wells"].values()
    report["mean_macro_accuracy"] = round(float(np.mean([w["macro_accuracy"] for w in wells])), 4)
    report["min_class_recall"] = round(float(min(min(w["per_class_recall"].values()) for w in wells)), 4)
    report["fleet_mean_macro_accuracy"] = round(float(np.mean(fleet_scores)), 4)
    report["test_cards_per_well"] = 16 * args.per_condition
    report["seconds"] = round(time.perf_counter() - started, 1)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
