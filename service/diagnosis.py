"""Synchronous diagnosis of a batch of cards of any wells: check, prepare, features, each well's ONNX
model, card quantities, the records to store."""

from __future__ import annotations

import hashlib
import logging
import os
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import NamedTuple, Sequence

import numpy as np
import orjson

from rodpump.analysis import card_analyses
from rodpump.cards import MISFIT_FLAGS, MeasuredCards, card_qualities, measured_cards, prepare_cards
from rodpump.conditions import CONDITION_IDS, condition
from rodpump.confidence import (UNCERTAIN, UNCERTAIN_NAME, abstains, answered, calibrated_probabilities,
                                ood_scores, prior_adjusted, top_candidates)
from rodpump.features import DESCRIBED_STATIC_LOADS, card_features
from rodpump.wells import UNITS, StringAndPump, string_and_pump

from .errors import ApiError
from .timestamps import iso_utc

log = logging.getLogger("rodpump.service")

PREPARED_POINTS = 200  # as the training sets (rodpump.dataset.PREPARED_POINTS)
POSITION_FACTORS = {unit: UNITS["length"][unit] for unit in ("m", "mm", "cm", "in", "ft")}
LOAD_FACTORS = {unit: UNITS["force"][unit.lower()] for unit in ("N", "kN", "lbf", "klbf", "kgf")}


@dataclass
class CheckedCards:
    """The usable cards of a batch, in SI units: as measured (end to end, ``measured``),
    prepared for features (``position`` [m], ``load`` [N], (B, PREPARED_POINTS)), and flagged;
    with, per card, its well (None for a card of no well), when its request arrived and the
    static loads its rod string and pump give (``described_loads`` (B, 2): the buoyant rod
    weight and the pumped-off fluid load [N], rodpump.wells.StringAndPump; NaN for a card of
    no well that came without them)."""

    card_ids: list[str]
    well_ids: list[str | None]
    measured: MeasuredCards
    measured_at: list[datetime]
    received: list[datetime]
    position: np.ndarray
    load: np.ndarray
    quality: list[list[str]]
    digests: list[str | None]
    described_loads: np.ndarray

    def __len__(self) -> int:
        return len(self.card_ids)


def check_cards(cards: list, well_ids: list[str | None], wells: dict, received: list[datetime],
                described: list[StringAndPump | None] | None = None) -> tuple[CheckedCards, list[ApiError | None]]:
    """Validate all ``cards`` at once (a CardError becomes a 422 naming the field), convert them
    to SI, put right what their samples show to be wrong (padding, reverse time order, a negated
    position: :func:`rodpump.cards.measured_cards`), prepare and flag the usable ones, each
    against its own well's stroke and static loads; ``wells`` maps each card's well id to its
    Well; ``described``, per card, the rod string and pump a card of no well came with (or None).
    Returns those and, per card, None or its error. The cards stored are the ones put
    right: the history, the production inversion and the well's calibration see the stroke as
    it happened."""
    measured, card_errors = measured_cards(
        [c.position for c in cards], [c.load for c in cards], [c.time for c in cards],
        np.array([POSITION_FACTORS[c.position_unit] for c in cards]),
        np.array([LOAD_FACTORS[c.load_unit] for c in cards]),
    )
    usable = [k for k, e in enumerate(card_errors) if e is None]
    errors = [None if e is None else ApiError(422, "invalid_card", str(e), e.field) for e in card_errors]
    stamps = []
    for k in usable:
        stamp = cards[k].measured_at or received[k]
        stamps.append(stamp.replace(tzinfo=timezone.utc) if stamp.tzinfo is None else stamp)
    usable_wells = [well_ids[k] for k in usable]
    # each well's stroke [m], F_smax [N] (rods' buoyant weight + fluid load) and period [s], once per well
    known = {w: (wells[w].stroke_length, wells[w].buoyant_rod_weight + wells[w].fluid_load, wells[w].period)
             for w in dict.fromkeys(usable_wells) if w is not None}
    strokes, static_max, periods = np.array([known.get(w, (np.nan,) * 3) for w in usable_wells]).reshape(-1, 3).T
    strings = {w: _string_loads(string_and_pump(wells[w])) for w in dict.fromkeys(usable_wells) if w is not None}
    described_loads = np.array([strings[w] if w is not None else _string_loads(described[k] if described else None)
                                for k, w in zip(usable, usable_wells)]).reshape(-1, 2)
    # a card of no well checked against its described string's loads (F_smax at most W_rf plus
    # the pumped-off fluid load, so a load check flags no more than against the well's own)
    static_max = np.where(np.isnan(static_max), described_loads.sum(axis=1), static_max)
    position, load = prepare_cards(measured, PREPARED_POINTS) if usable else (np.empty((0, PREPARED_POINTS)),) * 2
    new_ids = iter(_new_card_ids(sum(not cards[k].card_id for k in usable)))
    checked = CheckedCards(
        card_ids=[cards[k].card_id or next(new_ids) for k in usable], well_ids=usable_wells, measured=measured,
        measured_at=stamps, received=[received[k] for k in usable], position=position, load=load,
        quality=card_qualities(measured, strokes, static_max, periods) if usable else [],
        digests=[card_digest(cards[k]) if cards[k].card_id else None for k in usable],
        described_loads=described_loads,
    )
    return checked, errors


def _string_loads(string: StringAndPump | None) -> tuple[float, float]:
    """A described string and pump's static loads [N] (NaN for none)."""
    return (np.nan, np.nan) if string is None else string.static_loads


def card_digest(card) -> str:
    """A digest of a posted card's samples and units, kept with the record of a card posted with a
    ``card_id``: a re-post of the same card (a SCADA retry) returns the stored answer, a different
    card under that id (a controller's counter reset or rolled over) is a conflict."""
    samples = orjson.dumps([card.position_unit, card.load_unit, card.position, card.load, card.time])
    return hashlib.blake2b(samples, digest_size=16).hexdigest()


def stored_answer(record: dict, card) -> dict | ApiError:
    """The stored answer to a re-post of ``card`` under its record's card id, or the 409
    ``card_conflict`` when the stored card is another (records from before digests were kept
    are taken to be the same card)."""
    digest = record.get("card_digest")
    if digest is not None and digest != card_digest(card):
        return ApiError(409, "card_conflict", f"card_id {record['card_id']!r}: another card is already stored "
                       "under this id in the well's history; send a new card_id", "card_id")
    return public(record, stored=False)


def _new_card_ids(count: int) -> list[str]:
    """``count`` random 128-bit card ids, 32 hex digits each as uuid4().hex, from one read of the
    system's random source (uuid4 reads it once per id)."""
    digits = os.urandom(16 * count).hex()
    return [digits[32 * i:32 * (i + 1)] for i in range(count)]


def _groups(keys: list) -> dict:
    """Row indices per distinct key, in first-seen order."""
    rows: dict = {}
    for k, key in enumerate(keys):
        rows.setdefault(key, []).append(k)
    return rows


class Answer(NamedTuple):
    """A card's answer by its model: the condition id (or ``uncertain``), the calibrated
    probabilities of all classes, the likeliest few [{condition, probability}], the card's
    out-of-distribution score (None for a model without one), its likeliest answer
    (:func:`rodpump.confidence.answered`, a group of alike conditions counting as one), which is
    its condition unless it abstains: what its production inversion fits; and ``one_of``, where
    the condition answers for a group of alike conditions (LoadedModel.alike) that the card alone
    does not tell apart, that group's condition ids (else none)."""

    condition: str
    probabilities: dict
    candidates: list
    ood_score: float | None
    likeliest: str
    one_of: list


def classify(models: list, cards: CheckedCards, min_probability: float = 0.0, ood_scale: float = 1.0) -> list:
    """Each card's :class:`Answer` by its model (``models``, one per card: a LoadedModel, or the
    ApiError that keeps its well from being served, which becomes the card's answer). One
    feature matrix per feature set (each card with its own well's static loads) and one ONNX
    call per model; a model that fails fails its own cards only.

    The probabilities are calibrated by the model's temperature and put under the model's
    condition prior where it has one (the fleet model: how common each condition is); a card is
    answered as its likeliest answer, or ``uncertain`` (rodpump.confidence) when that answer's
    probability (for a model that cannot tell some conditions apart, a group of them counts as
    one answer, their summed probability: LoadedModel.alike) is below ``min_probability`` or its
    out-of-distribution score above the model's threshold times ``ood_scale`` (models trained
    before they had these: temperature 1, no distance check), or when its quality flags say it
    does not fit its well as registered (rodpump.cards.MISFIT_FLAGS)."""
    out: list = [m if isinstance(m, ApiError) else None for m in models]
    served = [k for k, m in enumerate(models) if not isinstance(m, ApiError)]

    def feature_inputs(k):  # the set, and the static loads it is normalised by (improved sets)
        static = models[k].meta.get("static_loads", {})
        return models[k].meta["feature_set"], static if static == DESCRIBED_STATIC_LOADS else tuple(sorted(static))

    for (feature_set, static_names), rows in _groups([feature_inputs(k) for k in served]).items():
        rows = [served[j] for j in rows]
        if static_names == DESCRIBED_STATIC_LOADS:  # each card's own (its well's or its described string's)
            loads = dict(zip(("static_load_min", "fluid_load"), cards.described_loads[rows].T))
        else:
            loads = {name: np.array([models[k].meta["static_loads"][name] for k in rows]) for name in static_names}
        features = card_features(feature_set, cards.position[rows], cards.load[rows], **loads)
        # a card the intake's checks let through whose shape still has no finite description is
        # refused, not answered with NaN probabilities (and stored so)
        finite = np.isfinite(features).all(axis=1)
        for j in np.flatnonzero(~finite).tolist():
            out[rows[j]] = ApiError(422, "invalid_card", "position: the card's shape cannot be described (a "
                                    "degenerate stroke): its features are not finite numbers", "position")
        keep = np.flatnonzero(finite)
        rows, features = [rows[j] for j in keep], features[keep]
        for members in _groups([id(models[k]) for k in rows]).values():
            model = models[rows[members[0]]]
            try:
                _, probabilities = model.predict(features[members])
            except Exception as exc:  # onnxruntime's errors: this model's cards fail, not the batch
                log.error("model %s/%s failed: %s", model.name, model.version, exc)
                for j in members:
                    out[rows[j]] = ApiError(503, "model_failed", f"model {model.name}/{model.version} failed: {exc}")
                continue
            classes = model.meta.get("classes", list(CONDITION_IDS))
            probabilities = calibrated_probabilities(probabilities, model.temperature)
            if model.condition_prior is not None:
                probabilities = prior_adjusted(probabilities, model.condition_prior)
            # the likeliest answer, a group of alike conditions counting as one (a prior may
            # reorder what the graph's label says)
            labels, support = answered(probabilities, model.alike)
            ood = model.ood
            scores = None if ood is None else ood_scores(features[members], ood)
            abstain = abstains(support, scores, min_probability,
                               None if ood is None else ood["threshold"] * ood_scale).tolist()
            # a card that does not fit its well as registered is read against the wrong stroke or
            # loads: whatever its probabilities, it is no diagnosis
            abstain = [away or any(flag in MISFIT_FLAGS for flag in cards.quality[rows[j]])
                       for j, away in zip(members, abstain)]
            group_of = {k: [classes[i] for i in group] for group in model.alike if len(group) > 1 for k in group}
            top = top_candidates(probabilities).tolist()
            rounded = np.round(probabilities, 5).tolist()
            score_list = [None] * len(members) if scores is None else \
                np.round(np.minimum(scores, np.finfo(float).max), 4).tolist()  # JSON has no infinity
            for j, label, row, best, away, score in zip(members, labels.tolist(), rounded, top, abstain, score_list):
                out[rows[j]] = Answer(UNCERTAIN if away else classes[label], dict(zip(classes, row)),
                                      [{"condition": classes[c], "probability": row[c]} for c in best], score,
                                      classes[label], [] if away else group_of.get(label, []))
    return out


def analyses(cards: CheckedCards, wells: dict) -> list[dict | None]:
    """The card quantities of every diagnosis answer (None for a card of no well), for all cards
    at once, each under its own well (the downhole card itself is in the card's detail view,
    not in each answer)."""
    out: list = [None] * len(cards)
    rows = [k for k, w in enumerate(cards.well_ids) if w is not None]
    if rows:
        columns = card_analyses(cards.position[rows], cards.load[rows], [wells[cards.well_ids[k]] for k in rows])
        # rounded as one array, one row per card
        values = np.round(np.stack(list(columns.values()), axis=1), 4).tolist()
        for k, row in zip(rows, values):
            out[k] = dict(zip(columns, row))
    return out


def records(cards: CheckedCards, models: list, results: list, analyses: list,
            started: list[float]) -> list[dict | None]:
    """The stored diagnoses of ``cards``, each with its card as measured (SI); None where the
    result is an ApiError. ``started``: when each card's request arrived (perf_counter [s])."""
    position, load = cards.measured.position, cards.measured.load  # the store keeps 10 um, 0.01 N
    starts, lengths = cards.measured.starts, cards.measured.lengths
    now = time.perf_counter()
    out = []
    for k, (result, analysis) in enumerate(zip(results, analyses)):
        if isinstance(result, ApiError):
            out.append(None)
            continue
        condition_id = result.condition
        span = slice(starts[k], starts[k] + lengths[k])
        measured_at, received = cards.measured_at[k], cards.received[k]
        received_at = iso_utc(received)  # a card without its own time stamp is measured when received
        out.append({
            "card_id": cards.card_ids[k],
            "well_id": cards.well_ids[k],
            "condition": condition_id,
            "condition_name": UNCERTAIN_NAME if condition_id == UNCERTAIN else condition(condition_id).name,
            "one_of": result.one_of,
            "probabilities": result.probabilities,
            "candidates": result.candidates,
            "ood_score": result.ood_score,
            "likeliest": result.likeliest,
            "model": models[k].label,
            "feature_set": models[k].meta["feature_set"],
            "quality": cards.quality[k],
            "analysis": analysis,
            "measured_at": received_at if measured_at is received else iso_utc(measured_at),
            "measured_at_epoch": measured_at.timestamp(),
            "received_at": received_at,
            "latency_ms": round(1e3 * (now - started[k]), 3),
            "card": {"position_m": position[span], "load_n": load[span], "time_s": cards.measured.time[k]},
            "card_digest": cards.digests[k],
        })
    return out


def shown(record: dict, hidden: Sequence[str]) -> dict:
    """A stored record without its ``hidden`` keys, as a view shows it: a record stored before
    answers carried ``one_of`` answers none."""
    view = {k: v for k, v in record.items() if k not in hidden}
    view.setdefault("one_of", [])
    return view


def public(record: dict, stored: bool) -> dict:
    """A stored record as the intake answers it (the card itself left out)."""
    return shown(record, INTERNAL) | {"stored": stored}


#: A record's keys for the service's own use, in no view: the measurement's epoch and the card's
#: digest (the history's order, a repost's check), and the answer an uncertain card abstained
#: from (what its production inversion fits: services.diagnosed_condition)
PRIVATE = ("measured_at_epoch", "card_digest", "likeliest")
INTERNAL = ("card", "received_at", *PRIVATE)  # kept, not in an answer (the card view shows these two)
