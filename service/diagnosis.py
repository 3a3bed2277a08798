"""Synchronous card diagnosis: check, prepare, features, the well's ONNX model."""

from __future__ import annotations

import time
import uuid
from dataclasses import dataclass
from datetime import datetime, timezone

import numpy as np

from rodpump.analysis import card_analyses
from rodpump.cards import CardError, card_quality, prepare_card, validate_card
from rodpump.conditions import CONDITION_IDS, condition
from rodpump.features import FEATURE_VERSION, card_features
from rodpump.wells import UNITS

from .errors import ApiError
from .registry import LoadedModel

PREPARED_POINTS = 200  # as the training sets (rodpump.dataset.PREPARED_POINTS)
POSITION_FACTORS = {unit: UNITS["length"][unit] for unit in ("m", "mm", "cm", "in", "ft")}
LOAD_FACTORS = {unit: UNITS["force"][unit.lower()] for unit in ("N", "kN", "lbf", "klbf", "kgf")}


@dataclass
class PreparedCard:
    card_id: str
    position: np.ndarray  # [m] as measured, SI
    load: np.ndarray  # [N]
    time: np.ndarray | None
    measured_at: datetime
    prepared: tuple[np.ndarray, np.ndarray]
    quality: list[str]


def to_si(card) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    position = np.asarray(card.position, dtype=float) * POSITION_FACTORS[card.position_unit]
    load = np.asarray(card.load, dtype=float) * LOAD_FACTORS[card.load_unit]
    times = None if card.time is None else np.asarray(card.time, dtype=float)
    return position, load, times


def check_card(card, stroke_length: float | None, received: datetime) -> PreparedCard:
    """Validate (CardError -> 422 naming the field), convert to SI, prepare, flag quality."""
    position, load, times = to_si(card)
    try:
        validate_card(position, load, times)
    except CardError as exc:
        raise ApiError(422, "invalid_card", str(exc), exc.field) from None
    measured = card.measured_at or received
    if measured.tzinfo is None:
        measured = measured.replace(tzinfo=timezone.utc)
    return PreparedCard(
        card_id=card.card_id or uuid.uuid4().hex,
        position=position, load=load, time=times, measured_at=measured,
        prepared=prepare_card(position, load, times, PREPARED_POINTS),
        quality=card_quality(position, load, stroke_length),
    )


def classify(model: LoadedModel, cards: list[PreparedCard]) -> list[tuple[str, dict[str, float]]]:
    """One feature matrix and one ONNX call for all ``cards`` (same model)."""
    meta = model.meta
    if meta.get("feature_version") != FEATURE_VERSION:
        raise ApiError(503, "model_outdated", f"model {model.name}/{model.version} was trained on feature "
                       f"version {meta.get('feature_version')}, this service computes {FEATURE_VERSION}")
    position = np.stack([c.prepared[0] for c in cards])
    load = np.stack([c.prepared[1] for c in cards])
    features = card_features(meta["feature_set"], position, load, **meta.get("static_loads", {}))
    labels, probabilities = model.predict(features)
    classes = meta.get("classes", list(CONDITION_IDS))
    return [
        (classes[label], {c: round(float(p), 5) for c, p in zip(classes, row)})
        for label, row in zip(labels, probabilities)
    ]


def analyses(cards: list[PreparedCard], well) -> list[dict | None]:
    """The card quantities of every diagnosis answer, for a group of one well's cards at once
    (the downhole card itself is in the card's detail view, not in each answer)."""
    if well is None:
        return [None] * len(cards)
    values = card_analyses(np.stack([c.prepared[0] for c in cards]), np.stack([c.prepared[1] for c in cards]), well)
    return [{k: round(v, 4) for k, v in v_.items()} for v_ in values]


def record(card: PreparedCard, well_id: str | None, model: LoadedModel, result, started: float,
           received: datetime, analysis: dict | None = None) -> dict:
    condition_id, probabilities = result
    return {
        "card_id": card.card_id,
        "well_id": well_id,
        "condition": condition_id,
        "condition_name": condition(condition_id).name,
        "probabilities": probabilities,
        "model": model.label,
        "feature_set": model.meta["feature_set"],
        "quality": card.quality,
        "analysis": analysis,
        "measured_at": card.measured_at.isoformat().replace("+00:00", "Z"),
        "measured_at_epoch": card.measured_at.timestamp(),
        "received_at": received.isoformat().replace("+00:00", "Z"),
        "latency_ms": round(1e3 * (time.perf_counter() - started), 3),
        "card": {"position_m": np.round(card.position, 5), "load_n": np.round(card.load, 2),
                 "time_s": card.time},
    }


def public(record: dict, stored: bool) -> dict:
    """A stored record as the intake answers it (the card itself left out)."""
    return {k: v for k, v in record.items() if k not in ("card", "measured_at_epoch", "received_at")} | {
        "stored": stored}
