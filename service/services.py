"""Plain service functions behind the routes: no HTTP types in, JSON-able dicts out."""

from __future__ import annotations

import hashlib
import time
import uuid
from dataclasses import dataclass
from datetime import datetime, timezone
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np
import orjson
from redis import Redis

from modelstore import DamagedVersion, ModelStore, ModelStoreError, Store, well_digest

from rodpump.analysis import card_analysis, pump_displacement, static_load_lines
from rodpump.cards import prepare_card
from rodpump.conditions import BY_ID
from rodpump.cards import ABSURD_LOAD_FLAGS
from rodpump.confidence import UNCERTAIN
from rodpump.inversion import FEASIBLE, SECONDS_PER_DAY, pumping_hours_from_stamps
from rodpump.wells import StringAndPump, well_from_dict, well_to_dict

from . import card_store, diagnosis, store
from .batching import isolating_failures
from .errors import ApiError, NotFound
from .jobs import describe_job, enqueue, fetch_job, job_by_id, record_stop
from .schemas import SimulationRequest
from .settings import Settings
from .timestamps import iso_utc


def well_summary(well) -> dict[str, float]:
    """Derived quantities a reader wants next to the well: loads [N], lengths [m], pressures [Pa]."""
    static_max, static_min = static_load_lines(well)
    return {
        "rod_length_m": well.rod_length,
        "fluid_load_n": well.fluid_load,
        "buoyant_rod_weight_n": well.buoyant_rod_weight,
        "static_load_max_n": static_max,
        "static_load_min_n": static_min,
        "discharge_pressure_pa": well.discharge_pressure,
        "pump_intake_pressure_pa": well.pump_intake_pressure,
        "submergence_m": well.submergence,
        "full_pump_displacement_m3_per_day": pump_displacement(well, well.stroke_length),
    }


def _out(stored: store.StoredWell) -> dict:
    return {**stored.as_dict(), "created_at": iso_utc(stored.created_at), "updated_at": iso_utc(stored.updated_at),
            "summary": well_summary(stored.well)}


MAX_WELL_NAME = 200  # [characters]


def register_well(redis: Redis, well_id: str, body: dict[str, Any]) -> tuple[dict, bool]:
    """Validate (WellError -> 422 naming the field) and store; nothing is written if invalid. A
    name is a label for people, shown in every listing: at most MAX_WELL_NAME characters."""
    name = body.get("name") if isinstance(body, dict) else None
    if isinstance(name, str) and len(name) > MAX_WELL_NAME:
        raise ApiError(422, "invalid_well", f"name: at most {MAX_WELL_NAME} characters ({len(name)} given)", "name")
    well = well_from_dict(body)
    stored, created = store.put_well(redis, well_id, well)
    return _out(stored), created


def registered_well(redis: Redis, well_id: str) -> store.StoredWell:
    """The well as registered, else 404 ``not_found``."""
    stored = store.get_well(redis, well_id)
    if stored is None:
        raise NotFound("well", well_id)
    return stored


def read_well(redis: Redis, well_id: str) -> dict:
    return _out(registered_well(redis, well_id))


def list_wells(redis: Redis, offset: int, limit: int) -> dict:
    wells, total = store.list_wells(redis, offset, limit)
    return {"items": [_out(w) for w in wells], "total": total, "offset": offset, "limit": limit}


def delete_well(redis: Redis, registry, settings: Settings, well_id: str) -> None:
    """Remove a well with its cards and its models. The well goes first, so that cards posted
    meanwhile are refused (404) rather than stored; a training running for it is stopped (and
    could not activate its version anyway: its well is gone)."""
    if not store.delete_well(redis, well_id):
        raise NotFound("well", well_id)
    stop_training(redis, well_id, settings.result_ttl_s)
    card_store.delete_all(redis, well_id)
    registry.store.delete(well_id)
    registry.forget(well_id)


def delete_card(redis: Redis, well_id: str, card_id: str) -> None:
    registered_well(redis, well_id)
    if not card_store.delete(redis, well_id, card_id):
        raise NotFound("card", f"{well_id}/{card_id}")


def start_simulation(redis: Redis, settings: Settings, well_id: str, request: SimulationRequest, metrics) -> str:
    stored = registered_well(redis, well_id)
    cards = len(request.conditions) * request.cards_per_condition
    if cards > settings.max_simulation_cards:
        raise ApiError(
            422, "too_many_cards",
            f"cards_per_condition: {cards} cards requested ({len(request.conditions)} conditions x "
            f"{request.cards_per_condition}); "
            f"at most {settings.max_simulation_cards} per job",
            "cards_per_condition",
        )
    well, asked = stored.as_dict()["well"], request.model_dump(mode="json")

    def start(job_id: str) -> None:
        enqueue(redis, settings, "simulate", "worker.jobs.simulate_cards", well, asked, kind="simulation",
                timeout=settings.simulate_timeout_s, meta={"well_id": well_id}, job_id=job_id)
        metrics.jobs_enqueued.labels(queue="simulate").inc()

    # the same request for the same well (as registered now) while its job is queued or running:
    # that job, not another one making the same cards
    digest = hashlib.sha256(orjson.dumps([well, asked], option=orjson.OPT_SORT_KEYS)).hexdigest()[:32]
    ttl = (settings.job_retries + 1) * (settings.simulate_timeout_s + ATTEMPT_MARGIN_S)
    return single_job(redis, SIMULATION_LOCK.format(well_id, digest), ttl, start, "simulation")[0]


def readiness(redis: Redis, settings: Settings, models: Store | None = None) -> dict[str, str]:
    """``ok`` or the reason, for Redis and for the wells' model store ``models`` (by default the
    directory MODEL_DIR)."""
    checks = {}
    try:
        redis.ping()
        checks["redis"] = "ok"
    except Exception as exc:  # any failure means not ready; the reason is reported
        checks["redis"] = f"unreachable: {type(exc).__name__}"
    try:
        (models or ModelStore(settings.model_dir)).probe()
        checks["model_store"] = "ok"
    except OSError as exc:
        checks["model_store"] = f"not writable: {exc.strerror or type(exc).__name__}"
    except ModelStoreError as exc:
        checks["model_store"] = f"unavailable: {exc}"
    return checks


# ---------------------------------------------------------------------------------------------
# Models


TRAINING_LOCK = "rodpump:training:{}"
SIMULATION_LOCK = "rodpump:simulation:{}:{}"  # well id, digest of the well and the request
ACTIVE_STATES = {"queued", "started", "deferred", "scheduled"}
# [s] per attempt beyond its timeout: RQ kills an overrunning job 60 s after it, and a dead
# worker's job is noticed once its heartbeat expires (worker.main) and a registry cleanup runs
ATTEMPT_MARGIN_S = 120


def training_lock_ttl(settings: Settings) -> int:
    """How long a training job holds its well's lock [s]: every attempt it may take (its retries
    after a worker died) at its full timeout."""
    return (settings.job_retries + 1) * (settings.train_timeout_s + ATTEMPT_MARGIN_S)


def start_training(redis: Redis, settings: Settings, models, well_id: str, request, metrics) -> tuple[str, bool]:
    """Enqueue a training job, or return the one already running for this well. Returns
    (job id, whether a new job was created). The job activates its model only if the well is
    still the one it was asked for and ``models`` (the model store) still has the version
    active that it has now."""
    stored = registered_well(redis, well_id)

    def start(job_id: str) -> None:
        cards = calibration_cards(redis, well_id, settings.calibration_cards if request.calibrate else 0)
        guard = {"active_version": models.active_version(well_id), "well_key": store.well_key(well_id)}
        enqueue(redis, settings, "train", "worker.jobs.train_model", stored.as_dict()["well"], well_id,
                request.model_dump(), cards, guard, kind="training", timeout=settings.train_timeout_s,
                meta={"well_id": well_id}, job_id=job_id)
        metrics.jobs_enqueued.labels(queue="train").inc()

    return single_job(redis, TRAINING_LOCK.format(well_id), training_lock_ttl(settings), start, "training")


def single_job(redis: Redis, lock: str, ttl: int, start, what: str) -> tuple[str, bool]:
    """The job that Redis key ``lock`` names while it is queued or running, or a new one:
    ``start(job_id)`` enqueues it (the lock freed again if that fails, e.g. 503 queue_full).
    Returns (job id, whether it is new)."""
    for _ in range(3):
        job_id = uuid.uuid4().hex
        if redis.set(lock, job_id, nx=True, ex=ttl):
            try:
                start(job_id)
            except BaseException:
                _delete_if(redis, lock, job_id)
                raise
            return job_id, True
        running = redis.get(lock)
        if running is None:
            continue
        running = running.decode()
        try:
            status = job_by_id(redis, running).get_status()
        except Exception:  # the job expired or was never written: the lock is stale
            status = None
        if status is not None and str(getattr(status, "value", status)) in ACTIVE_STATES:
            return running, False
        _delete_if(redis, lock, running)  # stale: then try again
    raise ApiError(409, f"{what}_conflict", f"could not start or find the {what} job; retry")


def _delete_if(redis: Redis, key: str, value: str) -> None:
    """Compare-and-delete: ``key`` is deleted only while it still holds ``value``."""
    with redis.pipeline() as pipe:
        pipe.watch(key)
        if pipe.get(key) == value.encode():
            pipe.multi()
            pipe.delete(key)
            pipe.execute()


def stop_training(redis: Redis, well_id: str, reason_ttl: int) -> None:
    """Cancel the well's queued training job or stop its running one, saying why in its status
    for ``reason_ttl`` [s] (its well was deleted), and free its lock."""
    from rq.command import send_stop_job_command  # noqa: PLC0415
    from rq.exceptions import InvalidJobOperation, NoSuchJobError  # noqa: PLC0415
    from rq.job import Job  # noqa: PLC0415

    job_id = redis.getdel(TRAINING_LOCK.format(well_id))
    if job_id is None:
        return
    try:
        job = Job.fetch(job_id.decode(), connection=redis)
        status = str(getattr(job.get_status(), "value", job.get_status()))
        if status in ACTIVE_STATES:
            record_stop(redis, job.id, "stopped: its well was deleted", reason_ttl)
        if status == "started":
            send_stop_job_command(redis, job.id)
        elif status in ACTIVE_STATES:
            job.cancel()
    except (NoSuchJobError, InvalidJobOperation):  # gone or finished meanwhile: nothing to stop
        pass


def calibration_cards(redis: Redis, well_id: str, count: int) -> list[dict]:
    """The well's ``count`` newest stored cards as the training job's calibration takes them
    (rodpump.calibration.calibrate): ``position_m`` [m], ``load_n`` [N], ``time_s`` [s] or None,
    ``measured_at_epoch`` [s]; none for ``count`` 0. A card whose loads are absurd against the
    well's (flagged ``load_offset_suspected`` or ``load_scale_suspected``) is no record of its
    operation and is left out; one of another stroke or rate than registered is what the
    calibration is for, and is kept."""
    if count <= 0:
        return []
    records, _ = card_store.page(redis, well_id, 0, count)
    return [{"position_m": r["card"]["position_m"], "load_n": r["card"]["load_n"],
             "time_s": r["card"].get("time_s"), "measured_at_epoch": r.get("measured_at_epoch")}
            for r in records if r.get("card") and not set(r.get("quality") or ()) & set(ABSURD_LOAD_FLAGS)]


def model_versions(registry, redis: Redis, well_id: str) -> dict:
    """The well's versions with what their metas say; a damaged version (modelstore.DamagedVersion)
    listed as such, with what is wrong with it, so that one does not hide the others; and whether
    each was trained for the well as registered now (``for_registered_well``: false for one trained
    before a PUT replaced it, which cannot serve; None where its meta does not say)."""
    stored = registered_well(redis, well_id)
    versions = []
    for version in registry.store.versions(well_id):
        try:
            meta, damaged = registry.store.load(well_id, version).meta, None
        except DamagedVersion as exc:
            meta, damaged = {}, str(exc)
        validation = meta.get("validation") or {}
        versions.append({
            "version": version,
            "damaged": damaged,
            "for_registered_well": trained_for(meta, stored.well),
            "created_at": iso_utc(meta.get("created_at")),
            "classifier": meta.get("classifier"),
            "feature_set": meta.get("feature_set"),
            "feature_version": meta.get("feature_version"),
            "training_set": meta.get("training_set"),
            "validation": {k: validation.get(k) for k in ("accuracy", "macro_accuracy", "per_class_recall",
                                                          "confusion_matrix")},
            "candidates": meta.get("candidates", []),
        })
    return {"well_id": well_id, "active": registry.store.active_version(well_id), "versions": versions}


def activate_model(registry, redis: Redis, well_id: str, version: str) -> dict:
    """Make a stored version the active one, once it is known to serve: a damaged version, one
    trained on features this service no longer computes, or one trained for the well as it was
    registered before a ``PUT`` replaced it (its cards would go to the fleet model) is refused
    (409 with the reason), not made the version every card of the well then fails on or passes by."""
    stored = registered_well(redis, well_id)
    if version not in registry.store.versions(well_id):
        raise NotFound("model version", f"{well_id}/{version}")
    try:
        model = registry.get(well_id, version)
    except ApiError as exc:
        if exc.status != 503 or exc.code == "model_store_unavailable":
            raise
        raise ApiError(409, exc.code, f"version: {exc.message}; not activated", "version") from None
    if trained_for(model.meta, stored.well) is False:
        raise ApiError(409, "model_for_replaced_well", f"version: {well_id}/{version} was trained for the well "
                       "as registered before it was replaced; not activated (train the well as it is now)", "version")
    registry.store.activate(well_id, version)
    registry.activated(well_id)  # this process serves it at once; the others within MODEL_REFRESH_S
    return {"well_id": well_id, "active": version}


# ---------------------------------------------------------------------------------------------
# Card intake


OUTDATED = "well_model_outdated"  # the quality flag of a card answered by the fleet for that reason


class SubmittedCard(NamedTuple):
    """A card as the intake hands it on: its well (None: a card of no well), the card (a CardIn),
    when its request arrived (perf_counter [s] and the clock), and the rod string and pump a card
    of no well may come with."""

    well_id: str | None
    card: Any
    started: float
    received: datetime
    described: StringAndPump | None = None


def _models(registry, keys, wells: dict) -> tuple[dict, set]:
    """The model of each (well id, described) key, or the ApiError that keeps its cards from being
    diagnosed: a well's own, else the fleet model that reads the well's cards against its string's
    static loads; for a card of no well (None) the fleet model, that one where the card came with
    its string (``described``). And the wells whose own model was trained for other parameters than
    those registered now (the well was replaced by a PUT): those are answered by the fleet model,
    which needs no model of theirs, rather than refused."""
    models: dict = {}
    outdated = set()
    for well_id, described in keys:
        try:
            model = registry.fleet(described) if well_id is None else registry.for_well(well_id)
            if not model.fleet and trained_for(model.meta, wells[well_id]) is False:
                model = registry.fleet(described=True, well_id=well_id)
                outdated.add(well_id)
            models[well_id, described] = model
        except ApiError as exc:
            models[well_id, described] = exc
    return models, outdated


def trained_for(meta: dict, well) -> bool | None:
    """Whether the model of ``meta`` was trained for ``well`` as it is registered now (its
    :func:`modelstore.well_digest`); None for a model from before that was recorded."""
    digest = meta.get("well_digest")
    return None if digest is None else digest == registered_digest(well)


@lru_cache(maxsize=4096)
def registered_digest(well) -> str:
    """:func:`modelstore.well_digest` of a registered well (a Well, frozen: cached per value)."""
    return well_digest(well_to_dict(well))


def _wells_and_stored(redis, well_ids: list[str], cards: list[tuple[str, str]]) -> tuple[dict, dict, dict]:
    """The wells, their registrations (store.wells_from) and the stored records of re-posted
    card ids (well id, card id), in one round trip (none when there is nothing to read: cards of
    no well)."""
    if not well_ids and not cards:
        return {}, {}, {}
    with redis.pipeline(transaction=False) as pipe:
        store.queue_wells(pipe, well_ids)
        card_store.queue_existing(pipe, cards)
        replies = pipe.execute()
    stored = replies[len(well_ids):]
    wells, registrations = store.wells_from(well_ids, replies[:len(well_ids)])
    return wells, registrations, card_store.existing_from(cards, stored[0] if stored else [])


def diagnose_submitted(redis, registry, settings, metrics, items: list) -> list:
    """Diagnose cards submitted one by one (the micro-batcher's handler): items are
    SubmittedCards; returns a result dict or an exception per item.

    The batch is diagnosed as one, whatever the number of wells: one check of all cards, one
    feature matrix per feature set, one ONNX call per model, the card quantities of all wells
    in one pass, and at most two Redis round trips: the wells with the re-posted card ids, then
    the new records. A well whose model cannot serve
    fails its own cards only."""
    results: list = [None] * len(items)
    registered = list(dict.fromkeys(item.well_id for item in items if item.well_id is not None))
    keyed = [(item.well_id, item.card.card_id) for item in items if item.well_id is not None and item.card.card_id]
    wells, registrations, known = _wells_and_stored(redis, registered, keyed)
    for i, (well_id, card, *_) in enumerate(items):
        if well_id is not None and wells[well_id] is None:
            results[i] = NotFound("well", well_id)
        elif card.card_id and (well_id, card.card_id) in known:
            results[i] = diagnosis.stored_answer(known[well_id, card.card_id], card)
    fresh = [i for i, r in enumerate(results) if r is None]
    if not fresh:
        metrics.observe_intake(results, [])
        return results
    checked, errors = diagnosis.check_cards([items[i].card for i in fresh], [items[i].well_id for i in fresh], wells,
                                            [items[i].received for i in fresh], [items[i].described for i in fresh])
    for i, error in zip(fresh, errors):
        results[i] = error  # a bad card is a 422 whatever its well's model
    todo = [i for i, error in zip(fresh, errors) if error is None]
    model_keys = [(items[i].well_id, items[i].described is not None) for i in todo]
    models, outdated = _models(registry, dict.fromkeys(model_keys), wells)
    card_models = [models[key] for key in model_keys]
    for k, well_id in enumerate(checked.well_ids):
        if well_id in outdated:
            checked.quality[k].append(OUTDATED)
    classified = diagnosis.classify(card_models, checked, settings.min_probability, settings.ood_threshold_scale)
    quantities = diagnosis.analyses(checked, wells)
    records = diagnosis.records(checked, card_models, classified, quantities, [items[i].started for i in todo])
    for i, outcome in zip(todo, classified):
        if isinstance(outcome, ApiError):
            results[i] = outcome
    new = [(i, r) for i, r in zip(todo, records) if r is not None]  # (item, record) of each new diagnosis
    # cards of no well (POST /v1/diagnose) are answered, not stored
    to_store = [(i, r) for i, r in new if r["well_id"] is not None]
    created = card_store.save(redis, [r for _, r in to_store], settings.card_history_limit,
                              registrations) if to_store else []
    # a card whose well was deleted while it was diagnosed is not kept: the well is not found
    gone = {i for (i, _), is_new in zip(to_store, created) if is_new is None}
    for i in gone:
        results[i] = NotFound("well", items[i].well_id)
    new = [(i, r) for i, r in new if i not in gone]
    lost = {i for (i, _), is_new in zip(to_store, created) if is_new is False}
    # each answer's latency is its own, from when its request arrived
    now = time.perf_counter()
    for i, record in new:
        if i in lost:  # a concurrent post of the same card_id won: answer with what is stored
            results[i] = diagnosis.stored_answer(card_store.get(redis, record["well_id"], record["card_id"]),
                                                 items[i].card)
        else:
            results[i] = diagnosis.public(record, stored=record["well_id"] is not None)
            results[i]["latency_ms"] = round(1e3 * (now - items[i].started), 3)
    metrics.observe_intake(results, [record for i, record in new if i not in lost])
    return results


@dataclass(frozen=True)
class RefusedCard:
    """An item of a batch that is no valid card: its error, and the well id it names (None if it
    names none that is a string)."""

    well_id: str | None
    error: ApiError


def _item_error(error: ApiError, index: int) -> dict:
    """A batch item's error, its field named within the batch (``cards[3].load``), as a wrongly
    typed item's is, whichever check found it."""
    field = error.field
    if not field:
        return {"code": error.code, "message": error.message}
    named = field if field.startswith("cards[") else f"cards[{index}].{field}"
    message = f"{named}{error.message[len(field):]}" if error.message.startswith(field) else error.message
    return {"code": error.code, "message": message, "field": named}


def diagnose_batch(redis, registry, settings, metrics, cards: list) -> dict:
    """The cards of a batch (each a BatchCardIn, or a RefusedCard that fails its own item only)
    diagnosed as one; an unexpected failure fails its own card only."""
    started = time.perf_counter()
    received = datetime.now(timezone.utc)
    if len(cards) > settings.max_batch_cards:
        raise ApiError(413, "too_many_cards", f"cards: {len(cards)} cards; at most {settings.max_batch_cards}", "cards")
    results: list = [c.error if isinstance(c, RefusedCard) else None for c in cards]
    valid = [i for i, r in enumerate(results) if r is None]
    diagnosed = isolating_failures(
        lambda items: diagnose_submitted(redis, registry, settings, metrics, items),
        [SubmittedCard(cards[i].well_id, cards[i], started, received) for i in valid]) if valid else []
    for i, result in zip(valid, diagnosed):
        results[i] = result
    items = []
    for i, r in enumerate(results):
        if isinstance(r, ApiError):
            items.append({"index": i, "well_id": cards[i].well_id, "error": _item_error(r, i)})
        else:
            items.append({"index": i, **r})
    failed = sum("error" in item for item in items)
    return {"results": items, "diagnosed": len(items) - failed, "failed": failed,
            "latency_ms": round(1e3 * (time.perf_counter() - started), 3)}


def invertible(condition: str) -> bool:
    """Whether rodpump.inversion.invert answers ``condition``: by a fit of its fault parameter, or
    with Q = 0 for a condition that stops production."""
    return condition in FEASIBLE or (condition in BY_ID and not BY_ID[condition].produces)


def start_production(redis, settings, well_id: str, card_id: str, metrics, field: str | None = None) -> str:
    """Enqueue the production-rate inversion of a stored card; the card remembers the job. A card
    whose condition the inversion does not cover is 422 ``not_invertible`` (naming ``field``, the
    request's part that asked for it). A card whose inversion is queued, running or done is
    answered with that job: a client's retry, or a card posted again with ``?quantify=true``,
    queues no second inversion of the same card (one that failed, was stopped or has expired is
    run again)."""
    stored = registered_well(redis, well_id)
    record = card_store.get(redis, well_id, card_id)
    if record is None:
        raise NotFound("card", f"{well_id}/{card_id}")
    earlier = record.get("production_job_id")
    if earlier:
        try:
            status = fetch_job(redis, earlier).get_status()
            status = str(getattr(status, "value", status))
        except NotFound:
            status = None
        if status in ACTIVE_STATES or status == "finished":
            return earlier
    condition = diagnosed_condition(record)
    if not invertible(condition):  # a job that can only fail, as many times as it has retries
        raise ApiError(422, "not_invertible", f"card {card_id!r} is diagnosed {condition!r}, which the production "
                       f"inversion does not cover (it fits {', '.join(FEASIBLE)}; conditions that stop production "
                       "give Q = 0)", field)
    # the hours the well pumped in the day before the card, from the stamps of its card stream
    # (used where the well gives no pumping_hours_per_day)
    until = record.get("measured_at_epoch")
    stream_hours = None if until is None else pumping_hours_from_stamps(
        card_store.stamps(redis, well_id, until - SECONDS_PER_DAY, until), until)
    job = enqueue(redis, settings, "invert", "worker.jobs.invert_production", stored.as_dict()["well"],
                  record["card"], condition, stream_hours, kind="production", timeout=settings.invert_timeout_s,
                  meta={"well_id": well_id, "card_id": card_id})
    metrics.jobs_enqueued.labels(queue="invert").inc()
    card_store.update(redis, well_id, card_id, {"production_job_id": job.id})
    return job.id


def diagnosed_condition(record: dict) -> str:
    """The condition a card's production inversion fits: its diagnosis, or, for an ``uncertain``
    answer, the answer it abstained from (the inversion needs a fault to fit; its result says
    which): the likeliest answer where a group of alike conditions counts as one, as a certain
    answer is chosen, so that a card split between gas and a pound is fitted as the likelier of
    the two even when a single condition is its top candidate. A card stored before answers kept
    it is fitted as its top candidate."""
    if record["condition"] == UNCERTAIN:
        if record.get("likeliest"):
            return record["likeliest"]
        if record.get("candidates"):
            return record["candidates"][0]["condition"]
    return record["condition"]


def _production(redis, record: dict) -> dict | None:
    """The card's production result (or its job's state) for the card views."""
    job_id = record.get("production_job_id")
    if not job_id:
        return None
    try:
        job = describe_job(fetch_job(redis, job_id))
    except NotFound:
        return {"job_id": job_id, "status": "expired"}
    return {"job_id": job_id, "status": job["status"], "result": job["result"], "error": job["error"]}


def card_history(redis, well_id: str, offset: int, limit: int) -> dict:
    registered_well(redis, well_id)
    records, total = card_store.page(redis, well_id, offset, limit)
    return {"items": [diagnosis.public(r, stored=True) for r in records], "total": total,
            "offset": offset, "limit": limit}


def card_detail(redis, well_id: str, card_id: str) -> dict:
    record = card_store.get(redis, well_id, card_id)
    if record is None:
        raise NotFound("card", f"{well_id}/{card_id}")
    detail = diagnosis.shown(record, diagnosis.PRIVATE)
    stored = registered_well(redis, well_id)
    detail["analysis"] = answered_analysis(record, stored.well)
    detail["production"] = _production(redis, record)
    return detail


def answered_analysis(record: dict, well) -> dict:
    """A stored card's quantities as its answer gave them, with its downhole card: the card prepared
    as the diagnosis prepared it (equal time steps from bottom dead centre), so that the downhole
    card is the one those quantities were taken from."""
    card = record["card"]
    position, load = prepare_card(card["position_m"], card["load_n"], card.get("time_s"), diagnosis.PREPARED_POINTS)
    return card_analysis(position, load, well) | (record.get("analysis") or {})


def diagnosis_caption(record: dict) -> str:
    """A stored diagnosis in words, as the card plot's title gives it: its condition and that
    answer's probability (an uncertain card's: of the answer it abstained from); for an answer
    that stands for a group of conditions its card does not tell apart (``one_of``), the group
    and its members' probability together."""
    group = record.get("one_of") or []
    if group:
        together = sum(record["probabilities"][c] for c in group)
        return f"one of {', '.join(BY_ID[c].name for c in group)} ({together:.0%} together, model {record['model']})"
    probability = record["probabilities"][diagnosed_condition(record)]
    return f"{record['condition_name']} ({probability:.0%}, model {record['model']})"


def card_plot(redis, well_id: str, card_id: str) -> bytes:
    from rodpump import plots  # noqa: PLC0415 - matplotlib only when a plot is asked for

    record = card_detail(redis, well_id, card_id)
    title = f"{well_id} {record['measured_at']}: {diagnosis_caption(record)}"
    position = np.asarray(record["card"]["position_m"])
    overlay = None
    production = (record.get("production") or {}).get("result") or {}
    if production.get("best_fit_card"):
        fit = production["best_fit_card"]
        overlay = (np.asarray(fit["position_m"]), np.asarray(fit["load_n"]),
                   f"best-fit simulation, Q {production['liquid_rate_m3_per_day']:.2f} m3/d")
    analysis = record["analysis"]  # card_detail read the well once already
    return plots.card_png(position - position.min(), np.asarray(record["card"]["load_n"]),
                          analysis["static_load_max_n"], analysis["static_load_min_n"], title, overlay)
