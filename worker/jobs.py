"""RQ job functions. Each takes plain JSON-able arguments (a snapshot of the well as it was when
the job was asked for), reports progress through ``job.meta["progress"]`` and returns a small
JSON-able result. Re-running a job gives the same result (idempotent): results depend on the
arguments and the seed only.
"""

from __future__ import annotations

import functools
import json

import numpy as np
from rq import get_current_job

from rodpump.solver import card_record, simulate_conditions
from rodpump.wells import well_from_dict, well_to_dict


def report_progress(stage: str, fraction: float) -> None:
    """Publish ``{"fraction", "stage"}`` on the running job (no-op outside a worker). Within an
    attempt the fraction never goes back (a stage may start its own count at 0). A job retried
    after its worker died starts again from the beginning, and its progress with it: RQ puts the
    job back as its worker last saved it, and ``retries_left`` says that it is a retry."""
    job = get_current_job()
    if job is None:
        return
    reached = float((job.meta.get("progress") or {}).get("fraction", 0.0))
    fraction = max(float(min(max(fraction, 0.0), 1.0)), reached)
    job.meta["progress"] = {"fraction": round(fraction, 3), "stage": stage}
    job.save_meta()


def reports_errors(func):
    """Record a failing job's error type and message in its meta for the job API (without the
    absolute paths of the model store or any other file), then re-raise so RQ marks it failed."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except Exception as exc:
            job = get_current_job()
            if job is not None:
                from modelstore import without_paths  # noqa: PLC0415
                from service.settings import get_settings  # noqa: PLC0415

                message = without_paths(str(exc), get_settings().model_dir)
                job.meta["error"] = {"type": type(exc).__name__, "message": message[:500]}
                job.save_meta()
            raise

    return wrapper


def simulation_severities(request: dict) -> tuple[list[str], np.ndarray]:
    """Condition id and severity of every card a simulation request asks for, in order."""
    ids = [c for c in request["conditions"] for _ in range(request["cards_per_condition"])]
    low, high = request["severity"]
    rng = np.random.default_rng(request["seed"])
    return ids, rng.uniform(low, high, len(ids))


@reports_errors
def simulate_cards(well: dict, request: dict) -> dict:
    """Simulated cards for chosen conditions: the result of ``POST /v1/wells/{id}/simulations``."""
    report_progress("simulating", 0.0)
    ids, severity = simulation_severities(request)
    result = simulate_conditions(
        well_from_dict(well), ids, severity, seed=request["seed"], points=request["points"],
        on_stroke=lambda done, most: report_progress("simulating", 0.9 * done / most),
    )
    report_progress("summarising", 0.95)
    cards = []
    for i, cid in enumerate(ids):
        record = card_record(result, i, cid, decimals=4)
        record["severity"] = round(float(severity[i]), 6)
        cards.append(record)
    rates = np.array([c["liquid_rate_m3_per_day"] for c in cards])
    report_progress("done", 1.0)
    return {
        "cards": cards,
        "summary": {
            "cards": len(cards),
            "conditions": sorted(set(ids)),
            "nodes": result.nodes,
            "steps_per_stroke": result.steps_per_stroke,
            "converged": int(result.converged.sum()),
            "liquid_rate_m3_per_day": {"min": float(rates.min()), "max": float(rates.max())},
        },
    }


@reports_errors
def train_model(well: dict, well_id: str, options: dict, cards: list[dict] | None = None,
                guard: dict | None = None) -> dict:
    """Fit the well's operating point to its recent measured ``cards`` where it has any
    (:func:`rodpump.calibration.calibrate`: motion, stroke rate, damping, intake pressure, noise;
    none: the registered parameters), simulate a training set there, train and compare the
    candidate classifiers, export the best to ONNX, verify the export, store and activate it
    (``POST /v1/wells/{id}/models``). The model's meta records ``calibration_source``
    (``registered`` or ``cards``) and the fitted values, the digest of the registered ``well``
    (:func:`modelstore.well_digest`) and the job's id.

    ``guard``, what the service saw when the training was asked for: ``active_version`` (None for
    none) and ``well_key``, the Redis hash of the registered well. The new version is activated
    only if the well is still the one trained for and the active version still that one;
    otherwise it is stored, not activated, and the result says why. A retry of a job whose
    worker died after it stored its version trains nothing again: it answers with that version."""
    from modelstore import well_digest, wells_store  # noqa: PLC0415
    from service.settings import get_settings  # noqa: PLC0415

    from rodpump.calibration import calibrate  # noqa: PLC0415
    from rodpump.calibration import registered as registered_calibration  # noqa: PLC0415
    from rodpump.dataset import TRAINING_PER_CONDITION, measurement_error_at  # noqa: PLC0415

    from .training import train_and_store, training_result  # noqa: PLC0415

    job = get_current_job()
    # the API's settings (environment, then .env): its directory, or the bucket it shares
    store = wells_store(get_settings(), None if job is None else job.connection)
    registered = well_from_dict(well)
    digest = well_digest(well_to_dict(registered))
    activate = True if guard is None else _guarded_activation(store, well_id, digest, guard, job)
    earlier = None if job is None else _version_of_job(store, well_id, job.id)
    if earlier is not None:  # an earlier attempt stored it, then its worker died
        # its progress reaches "done" after the activation or its refusal: then that was decided
        decided = job.meta.get("progress", {}).get("stage") == "done"
        activated, refused = _activate_earlier(store, well_id, earlier.version, activate, decided)
        report_progress("done", 1.0)
        return {**training_result(earlier.meta, activated, refused),
                "calibration_source": earlier.meta.get("calibration_source")}
    report_progress("calibrating", 0.0)
    try:
        calibration = calibrate(registered, cards)
    except ValueError as exc:  # cards the calibration cannot use (CardError is one): train as registered
        calibration = registered_calibration(registered)
        calibration.values["error"] = f"{type(exc).__name__}: {exc}"[:300]
    report_progress("simulating", 0.0)
    noise = calibration.values.get("load_noise_share_of_fluid_load")
    result = train_and_store(
        calibration.well, store, well_id,
        measurement_error=None if noise is None else measurement_error_at(
            noise, calibration.values.get("load_ripple_share_of_fluid_load"),
            calibration.values.get("load_offset_share_of_static_max"),
            calibration.values.get("model_misfit_share_of_fluid_load")),
        per_condition=options.get("per_condition", TRAINING_PER_CONDITION), seed=options.get("seed", 0),
        optimise=options.get("optimise", False), progress=report_progress, activate=activate,
        extra_meta={**calibration.as_meta(), "well_digest": digest, "job_id": None if job is None else job.id},
    )
    return {**result, "calibration_source": calibration.source}


def _version_of_job(store, well_id: str, job_id: str):
    """The version an earlier attempt of job ``job_id`` stored, or None."""
    from modelstore import DamagedVersion  # noqa: PLC0415

    for version in reversed(store.versions(well_id)):
        try:
            stored = store.load(well_id, version)
        except DamagedVersion:  # not this job's (it writes whole versions): it does not stop the training
            continue
        if stored.meta.get("job_id") == job_id:
            return stored
    return None


def _activate_earlier(store, well_id: str, version: str, activate, decided: bool) -> tuple[bool, str | None]:
    """Whether an earlier attempt's ``version`` is active (and why not, where this attempt was
    refused), activated as this job activates unless that attempt already ``decided``."""
    if decided or store.active_version(well_id) == version:
        return store.active_version(well_id) == version, None
    if callable(activate):
        refused = activate(version)
        return refused is None, refused
    store.activate(well_id, version)
    return True, None


def _guarded_activation(store, well_id: str, digest: str, guard: dict, job):
    """The training job's activation (worker.training.train_and_store's ``activate``): a version
    activated only while the registered well has ``digest`` and the active version is still the
    guard's; None when activated, else why not."""
    from modelstore import well_digest  # noqa: PLC0415

    def activate(version: str) -> str | None:
        if job is not None:
            data = job.connection.hget(guard["well_key"], "data")
            if data is None or well_digest(well_to_dict(well_from_dict(json.loads(data)))) != digest:
                return "the well was replaced or deleted after this training was asked for: this version is " \
                       "trained for its former parameters"
        if not store.activate_if(well_id, version, guard["active_version"]):
            return f"the active version changed after this training was asked for (from " \
                   f"{guard['active_version'] or 'none'} to {store.active_version(well_id) or 'none'}: a rollback " \
                   "or another training); it is left active"
        return None

    return activate


@reports_errors
def invert_production(well: dict, card: dict, condition: str, stream_pumping_hours: float | None = None) -> dict:
    """Production-rate inversion of one stored card (``POST .../cards/{id}/production``): the
    diagnosed condition's fault parameter fitted to the card, and the liquid rate;
    ``stream_pumping_hours`` [h/d] those of the well's card stream, for a well that gives none."""
    from rodpump.inversion import invert  # noqa: PLC0415

    report_progress("searching", 0.0)
    result = invert(well_from_dict(well), np.asarray(card["position_m"]), np.asarray(card["load_n"]), condition,
                    None if card.get("time_s") is None else np.asarray(card["time_s"]),
                    progress=report_progress, stream_pumping_hours=stream_pumping_hours)
    return result.as_dict()
