"""Synchronous card diagnosis: check, prepare, features, the well's ONNX model."""

from __future__ import annotations

import time
import uuid
from dataclasses import dataclass
from datetime import datetime, timezone

import numpy as np

from rodpump.analysis import card_analyses
from rodpump.cards import MeasuredCards, card_qualities, measured_cards, prepare_cards
from rodpump.conditions import CONDITION_IDS, condition
from rodpump.features import FEATURE_VERSION, card_features
from rodpump.wells import UNITS

from .errors import ApiError
from .registry import LoadedModel

PREPARED_POINTS = 200  # as the training sets (rodpump.dataset.PREPARED_POINTS)
POSITION_FACTORS = {unit: UNITS["length"][unit] for unit in ("m", "mm", "cm", "in", "ft")}
LOAD_FACTORS = {unit: UNITS["force"][unit.lower()] for unit in ("N", "kN", "lbf", "klbf", "kgf")}


@dataclass
class CheckedCards:
    """The usable cards of one group, in SI units: as measured (end to end, ``measured``),
    prepared for features (``position`` [m], ``load`` [N], (B, PREPARED_POINTS)), and flagged."""

    card_ids: list[str]
    measured: MeasuredCards
    measured_at: list[datetime]
    position: np.ndarray
    load: np.ndarray
    quality: list[list[str]]

    def __len__(self) -> int:
        return len(self.card_ids)


def check_cards(cards: list, stroke_length: float | None, received: datetime
                ) -> tuple[CheckedCards, list[ApiError | None]]:
    """Validate all ``cards`` at once (a CardError becomes a 422 naming the field), convert them
    to SI, prepare and flag the usable ones. Returns those and, per card, None or its error."""
    measured, card_errors = measured_cards(
        [c.position for c in cards], [c.load for c in cards], [c.time for c in cards],
        np.array([POSITION_FACTORS[c.position_unit] for c in cards]),
        np.array([LOAD_FACTORS[c.load_unit] for c in cards]),
    )
    usable = [c for c, e in zip(cards, card_errors) if e is None]
    errors = [None if e is None else ApiError(422, "invalid_card", str(e), e.field) for e in card_errors]
    stamps = []
    for card in usable:
        stamp = card.measured_at or received
        stamps.append(stamp.replace(tzinfo=timezone.utc) if stamp.tzinfo is None else stamp)
    position, load = prepare_cards(measured, PREPARED_POINTS) if usable else (np.empty((0, PREPARED_POINTS)),) * 2
    checked = CheckedCards(
        card_ids=[c.card_id or uuid.uuid4().hex for c in usable], measured=measured, measured_at=stamps,
        position=position, load=load, quality=card_qualities(measured, stroke_length) if usable else [],
    )
    return checked, errors


def classify(model: LoadedModel, cards: CheckedCards) -> list[tuple[str, dict[str, float]]]:
    """One feature matrix and one ONNX call for all ``cards`` (same model)."""
    meta = model.meta
    if meta.get("feature_version") != FEATURE_VERSION:
        raise ApiError(503, "model_outdated", f"model {model.name}/{model.version} was trained on feature "
                       f"version {meta.get('feature_version')}, this service computes {FEATURE_VERSION}")
    features = card_features(meta["feature_set"], cards.position, cards.load, **meta.get("static_loads", {}))
    labels, probabilities = model.predict(features)
    classes = meta.get("classes", list(CONDITION_IDS))
    return [(classes[label], dict(zip(classes, row)))
            for label, row in zip(labels.tolist(), np.round(probabilities.astype(float), 5).tolist())]


def analyses(cards: CheckedCards, well) -> list[dict | None]:
    """The card quantities of every diagnosis answer, for a group of one well's cards at once
    (the downhole card itself is in the card's detail view, not in each answer)."""
    if well is None:
        return [None] * len(cards)
    columns = {k: np.round(v, 4).tolist() for k, v in card_analyses(cards.position, cards.load, well).items()}
    return [dict(zip(columns, row)) for row in zip(*columns.values())]


def records(cards: CheckedCards, well_id: str | None, model: LoadedModel, results: list, analyses: list,
            started: float, received: datetime) -> list[dict]:
    """The stored diagnoses of ``cards``, each with its card as measured (SI)."""
    position = np.round(cards.measured.position, 5)
    load = np.round(cards.measured.load, 2)
    starts, lengths = cards.measured.starts, cards.measured.lengths
    received_at = received.isoformat().replace("+00:00", "Z")
    latency_ms = round(1e3 * (time.perf_counter() - started), 3)
    out = []
    for k, ((condition_id, probabilities), analysis) in enumerate(zip(results, analyses)):
        span = slice(starts[k], starts[k] + lengths[k])
        measured_at = cards.measured_at[k]
        out.append({
            "card_id": cards.card_ids[k],
            "well_id": well_id,
            "condition": condition_id,
            "condition_name": condition(condition_id).name,
            "probabilities": probabilities,
            "model": model.label,
            "feature_set": model.meta["feature_set"],
            "quality": cards.quality[k],
            "analysis": analysis,
            "measured_at": measured_at.isoformat().replace("+00:00", "Z"),
            "measured_at_epoch": measured_at.timestamp(),
            "received_at": received_at,
            "latency_ms": latency_ms,
            "card": {"position_m": position[span], "load_n": load[span], "time_s": cards.measured.time[k]},
        })
    return out


def public(record: dict, stored: bool) -> dict:
    """A stored record as the intake answers it (the card itself left out)."""
    return {k: v for k, v in record.items() if k not in ("card", "measured_at_epoch", "received_at")} | {
        "stored": stored}
