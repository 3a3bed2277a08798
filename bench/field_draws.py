"""The field figures of the fleet model over its training draws: how much of a figure of
``bench/field.py`` is the simulator and how much the draw of one training set.

The fleet model is rebuilt once per ``--seeds`` value the way ``rodpump train-fleet --model
shape --seed S`` rebuilds it (random wells, their cards, the classifiers, the calibration: all
drawn from the seed), each into a store of its own, and each is scored on the development
cards of data/field/ as ``bench/field.py`` scores them, through ``POST /v1/diagnose`` on a
running stack. The shipped fleet model (models/) is scored in the same run, as the baseline.
Reported per draw and, per figure, the median, lowest and highest over the draws. A change to
the simulator or the features is judged by where the draws' figures lie, not by one draw's: two
draws of the same code have differed by 5 points of accuracy and 17 of the fillage family
(docs/field.md).

Three draws take about 8 minutes on two cores (the training is most of it).

    .venv/bin/python bench/field_draws.py [--seeds 0 1 2] [--jobs 2] [--out DIR] [--wells N] [--per-condition N]

``--out`` keeps the draws' stores (DIR/seed-S), for instance to ship one; ``--wells`` and
``--per-condition`` size each draw's training set as train-fleet's options do (None in the report:
train-fleet's defaults). Prints one JSON object as its last line.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from _stack import stack  # noqa: E402
from field import development_cards, diagnose_all, scores  # noqa: E402

from cli.progress import ProgressBar  # noqa: E402

FIGURES = ("accuracy", "fillage_family_recall", "top_candidate_accuracy", "uncertain_share",
           "accuracy_when_certain", "ece", "macro_recall")


def train_draw(seed: int, store: Path, wells: int | None = None, per_condition: int | None = None) -> None:
    """The fleet model of cards alone rebuilt with ``seed`` into ``store``, by the CLI, on
    ``wells`` random wells of ``per_condition`` cards a condition (None: train-fleet's defaults)."""
    log = store.with_suffix(".log")
    store.parent.mkdir(parents=True, exist_ok=True)
    sizes = ([] if wells is None else ["--wells", str(wells)]) + \
        ([] if per_condition is None else ["--per-condition", str(per_condition)])
    with log.open("w") as out:
        done = subprocess.run([sys.executable, "-m", "cli.main", "train-fleet", "--model", "shape",
                               "--seed", str(seed), "--out", str(store), *sizes],
                              cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
    if done.returncode:
        raise RuntimeError(f"train-fleet --seed {seed} failed; its output is in {log}:\n"
                           + log.read_text()[-2000:])


def field_figures(cards: list[dict], fleet_model_dir: Path | None) -> dict:
    """``bench/field.py``'s scores of the fleet model in ``fleet_model_dir`` (None: the shipped
    one) on the development cards, without its confusion matrix."""
    with stack(workers=0, fleet_model_dir=fleet_model_dir) as base:
        report = scores(cards, diagnose_all(base, cards, lambda *_: None))
    return {k: v for k, v in report.items() if k != "confusion"}


def spread_over(draws: dict[str, dict]) -> dict:
    """Per figure, its median, lowest and highest over the draws."""
    out = {}
    for figure in FIGURES:
        values = np.array([d[figure] for d in draws.values() if d[figure] is not None])
        out[figure] = {"median": round(float(np.median(values)), 4), "min": round(float(values.min()), 4),
                       "max": round(float(values.max()), 4)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds, one draw each")
    parser.add_argument("--jobs", type=int, default=2, help="draws trained at once")
    parser.add_argument("--out", default=None, help="keep the draws' model stores here (DIR/seed-S)")
    parser.add_argument("--wells", type=int, default=None, help="random wells per draw (default: train-fleet's)")
    parser.add_argument("--per-condition", type=int, default=None,
                        help="cards per condition per well (default: train-fleet's)")
    args = parser.parse_args()
    started = time.perf_counter()
    bar = ProgressBar("field-draws")
    cards = development_cards()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out or tmp)
        stores = {seed: out / f"seed-{seed}" for seed in args.seeds}
        bar("training", 0.0)
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            training = {pool.submit(train_draw, seed, store, args.wells, args.per_condition): seed
                        for seed, store in stores.items()}
            for k, done in enumerate(as_completed(training)):
                done.result()
                bar(f"trained seed {training[done]}", 0.8 * (k + 1) / len(training))
        train_seconds = time.perf_counter() - started
        draws = {}
        for k, (seed, store) in enumerate(stores.items()):
            bar(f"scoring seed {seed}", 0.8 + 0.2 * k / (len(stores) + 1))
            draws[str(seed)] = field_figures(cards, store)
        bar("scoring the shipped model", 0.8 + 0.2 * len(stores) / (len(stores) + 1))
        shipped = field_figures(cards, None)
    report = {
        "figure": "field figures over the fleet model's training draws",
        "cards": shipped["cards"],
        "training_set": {"wells": args.wells, "per_condition": args.per_condition},
        "summary": spread_over(draws),
        "shipped": {figure: shipped[figure] for figure in FIGURES},
        "draws": {seed: {figure: d[figure] for figure in FIGURES} | {"per_label_recall": d["per_label_recall"]}
                  for seed, d in draws.items()},
        "train_seconds": round(train_seconds, 1),
        "seconds": round(time.perf_counter() - started, 1),
    }
    bar("done", 1.0)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
