"""Diagnosis on real field cards: the fleet model on the development cards of a Chinese oilfield
(data/field/oilfield_cards_dev.jsonl, labelled by its operators), through the path users take
(POST /v1/diagnose on a running stack: its own Redis, RQ workers and the API under uvicorn), and
the per-well path on the US well 6679658 (registered, trained and sent its card as the vendor
file stores it). No field card is in any training set: the models are trained on simulated
cards only.

Besides the scores, the shape statistics of the development cards and of freshly simulated
fleet cards (another seed than the fleet model's training set), side by side: the calibration
of the simulated population against the field, never against its labels; and for each of the
operators' labels the energy distance, in the fleet model's features, from its cards to each
simulated condition's (``label_distances``: its own condition's and the nearest three), how far
the fault shapes as we simulate them are from the field's, with no classifier in between.

Scoring (issue 12): the 10 labels that map onto our conditions; DOUBLE_VALVE_LEAKAGE is right
when answered as either valve leak; an ``uncertain`` answer counts as wrong in ``accuracy`` and
is left out of ``accuracy_when_certain``; ``top_candidate_accuracy`` takes every answer's first
candidate, abstained or not; ``fillage_family_recall`` counts gas influence and
fluid pound as one answer for GAS_EFFECTIVE and LIQUID_NOT_ENOUGH; ``ece`` is the expected
calibration error of the top answer's probability on the scored cards (10 equal-width bins;
:func:`rodpump.confidence.expected_calibration_error`).

    .venv/bin/python bench/field.py [--no-well] [--simulated-wells 256] [--figure docs/field_vs_simulated.png]

Prints one JSON object as its last line.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from _stack import stack  # noqa: E402

from cli.progress import ProgressBar  # noqa: E402
from rodpump.card_statistics import energy_distance, shape_statistics  # noqa: E402
from rodpump.conditions import CONDITION_IDS, INCOMPLETE_FILLAGE  # noqa: E402
from rodpump.confidence import expected_calibration_error  # noqa: E402
from rodpump.cards import measured_cards, prepare_cards  # noqa: E402
from rodpump.dataset import CardSet, fleet_card_set  # noqa: E402
from rodpump.features import card_features  # noqa: E402

FIELD = ROOT / "data" / "field"
LEAKS = ("standing_valve_leak", "traveling_valve_leak")


def development_cards() -> list[dict]:
    return [json.loads(line) for line in (FIELD / "oilfield_cards_dev.jsonl").read_text().splitlines() if line]


def is_right(card: dict, answer: str) -> bool:
    if card["label"] == "DOUBLE_VALVE_LEAKAGE":
        return answer in LEAKS
    return answer == card["condition"]


def scored(cards: list[dict]) -> list[dict]:
    """The cards whose label maps onto our conditions (WORK_WITH_FLOAT has none)."""
    return [c for c in cards if c["condition"] is not None or c["label"] == "DOUBLE_VALVE_LEAKAGE"]


def diagnose_all(base: str, cards: list[dict], bar) -> list[dict]:
    answers = []
    with httpx.Client(base_url=base, timeout=30) as client:
        for i, card in enumerate(cards):
            response = client.post("/v1/diagnose", json={"position": card["position_m"], "load": card["load_kn"],
                                                         "position_unit": "m", "load_unit": "kN"})
            response.raise_for_status()
            answers.append(response.json())
            if i % 20 == 0:
                bar("diagnosing", 0.5 * i / len(cards))
    return answers


def scores(cards: list[dict], answers: list[dict]) -> dict:
    rows = scored(cards)
    answer_of = {id(c): a for c, a in zip(cards, answers)}
    right = np.array([is_right(c, answer_of[id(c)]["condition"]) for c in rows])
    uncertain = np.array([answer_of[id(c)]["condition"] == "uncertain" for c in rows])
    labels = np.array([c["label"] for c in rows])
    per_label = {label: round(float(right[labels == label].mean()), 4) for label in sorted(set(labels))}
    family = np.isin(labels, ["GAS_EFFECTIVE", "LIQUID_NOT_ENOUGH"])
    family_right = np.array([answer_of[id(c)]["condition"] in INCOMPLETE_FILLAGE for c in rows])
    # the calibration of the top answer (the candidates' first when uncertain): rodpump.confidence's
    # ECE, with each card's label its top class where that is right (DOUBLE_VALVE_LEAKAGE has two)
    probabilities = np.array([[answer_of[id(c)]["probabilities"][k] for k in CONDITION_IDS] for c in rows])
    top = probabilities.argmax(axis=1)
    top_right = np.array([is_right(c, CONDITION_IDS[k]) for c, k in zip(rows, top)])
    confusion: dict[str, dict[str, int]] = {}
    for c in rows:
        row = confusion.setdefault(c["label"], {})
        row[answer_of[id(c)]["condition"]] = row.get(answer_of[id(c)]["condition"], 0) + 1
    return {
        "cards": int(len(rows)),
        "accuracy": round(float(right.mean()), 4),
        "fillage_family_recall": round(float(family_right[family].mean()), 4),
        "macro_recall": round(float(np.mean(list(per_label.values()))), 4),
        "per_label_recall": per_label,
        "uncertain_share": round(float(uncertain.mean()), 4),
        "accuracy_when_certain": round(float(right[~uncertain].mean()), 4) if (~uncertain).any() else None,
        # the first candidate whether or not the answer abstained: how well the model ranks, apart
        # from whether it says it is sure
        "top_candidate_accuracy": round(float(top_right.mean()), 4),
        "ece": round(expected_calibration_error(probabilities, np.where(top_right, top, -1)), 4),
        "confusion": {label: dict(sorted(row.items(), key=lambda kv: -kv[1])) for label, row in confusion.items()},
    }


def prepared_field_cards(cards: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """The development cards checked (padding trimmed, orientation put right) and prepared as
    the intake prepares a card."""
    checked, errors = measured_cards([c["position_m"] for c in cards], [c["load_kn"] for c in cards], load_factor=1e3)
    assert not any(errors), "every development card is usable"
    return prepare_cards(checked, 200)


def standardised_over(reference: np.ndarray, *others: np.ndarray) -> list[np.ndarray]:
    """Feature matrices ``reference`` and ``others``, each feature standardised by its mean and
    spread over ``reference`` (the simulated cards, as a model's scaler does)."""
    mean, spread = reference.mean(axis=0), reference.std(axis=0)
    spread = np.where(spread > 0, spread, 1.0)
    return [(features - mean) / spread for features in (reference, *others)]


def label_distances(cards: list[dict], field_position: np.ndarray, field_load: np.ndarray, simulated: CardSet,
                    nearest: int = 3) -> dict:
    """For each of the operators' labels, how far its development cards lie from each condition's
    simulated cards in the fleet model's features (``shape``, each standardised over the
    simulated cards, as a model's scaler does): the energy distance
    (:func:`rodpump.card_statistics.energy_distance`) to its own condition's cards, where it has
    one, and the ``nearest`` conditions'. A view of the fault shapes that no classifier stands
    between: a label whose cards lie nearer another condition than their own is drawn otherwise
    by the simulator than by the field."""
    standardised, field_features = standardised_over(card_features("shape", simulated.position, simulated.load),
                                                     card_features("shape", field_position, field_load))
    labels = np.array([c["label"] for c in cards])
    out = {}
    for label in sorted(set(labels)):
        own = next(c["condition"] for c in cards if c["label"] == label)
        rows = field_features[labels == label]
        distance = {c: round(energy_distance(rows, standardised[simulated.condition == c]), 3)
                    for c in CONDITION_IDS}
        out[label] = {"own": None if own is None else [own, distance[own]],
                      "nearest": sorted(distance.items(), key=lambda kv: kv[1])[:nearest]}
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--no-well", action="store_true", help="leave out well 6679658 (training takes minutes)")
    # one card of each condition per well: on 32 wells a normal card's median pick-up moved from
    # 0.014 to 0.025 of the stroke between draws of the same code, as far as the changes it judged
    parser.add_argument("--simulated-wells", type=int, default=256,
                        help="random fleet wells for the shape statistics and the label distances")
    parser.add_argument("--figure", default=None, help="write the field-against-simulated envelopes to this PNG")
    args = parser.parse_args()
    started = time.perf_counter()
    bar = ProgressBar("field")
    cards = development_cards()
    with stack(workers=0 if args.no_well else 1) as base:
        answers = diagnose_all(base, cards, bar)
        report = scores(cards, answers)
        if not args.no_well:
            from field_well import well_6679658_report  # noqa: PLC0415

            bar("well 6679658", 0.55)
            report["well_6679658"] = well_6679658_report(base)
    bar("simulating", 0.8)
    simulated = fleet_card_set(args.simulated_wells, 1, seed=20261216)
    field_position, field_load = prepared_field_cards(cards)
    labels = np.array([c["condition"] or "" for c in cards])
    report["shape_statistics"] = {
        "field": shape_statistics(field_position, field_load),
        "simulated": shape_statistics(simulated.position, simulated.load),
        "field_normal": shape_statistics(field_position[labels == "normal"], field_load[labels == "normal"]),
        "simulated_normal": shape_statistics(simulated.position[simulated.condition == "normal"],
                                             simulated.load[simulated.condition == "normal"]),
    }
    report["label_distances"] = label_distances(cards, field_position, field_load, simulated)
    if args.figure:
        from rodpump.plots import condition_envelopes_png  # noqa: PLC0415

        field_groups = {c: (field_position[labels == c], field_load[labels == c]) for c in sorted(set(labels) - {""})}
        simulated_groups = {c: (simulated.position[simulated.condition == c], simulated.load[simulated.condition == c])
                            for c in field_groups}
        Path(args.figure).write_bytes(condition_envelopes_png(field_groups, simulated_groups))
    report["seconds"] = round(time.perf_counter() - started, 1)
    bar("done", 1.0)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
