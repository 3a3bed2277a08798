from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Path, Request, Response

from ..deps import OperatorAccess, ReadAccess, RedisDep, SettingsDep, WellId
from ..examples import TRAINING_EXAMPLES
from ..openapi import errors
from ..schemas import JobAccepted, TrainingRequest
from ..services import activate_model, model_versions, start_training

router = APIRouter(prefix="/v1/wells", tags=["models"])


@router.post("/{well_id}/models", status_code=202, response_model=JobAccepted, responses=errors(
    401, 403, 404, 409, 413, 422, 503, why={409: "The running training job could not be started or found "
                                               "(`training_conflict`): retry."},
    examples={409: {"code": "training_conflict", "message": "could not start or find the training job; retry"}}))
def post_model(
    well_id: WellId, request: Request, response: Response, redis: RedisDep, settings: SettingsDep,
    _: OperatorAccess, body: Annotated[TrainingRequest | None, Body(openapi_examples=TRAINING_EXAMPLES)] = None,
) -> dict:
    """Train the well's classifier on cards simulated near its operating point (a job: simulating,
    features, training, exporting, validating, activating). While one runs, the same job is
    returned."""
    job_id, _created = start_training(redis, settings, request.app.state.registry.store, well_id,
                                      body or TrainingRequest(), request.app.state.metrics)
    return {"job_id": job_id, "status_url": str(request.url_for("get_job", job_id=job_id).path)}


@router.get("/{well_id}/models", responses=errors(401, 403, 404, 422, 503))
def get_models(well_id: WellId, request: Request, redis: RedisDep, _: ReadAccess) -> dict:
    """The well's model versions, which is active, whether each was trained for the well as it is
    registered now, and their validation metrics."""
    return model_versions(request.app.state.registry, redis, well_id)


@router.post("/{well_id}/models/{version}/activate", responses=errors(
    401, 403, 404, 409, 422, 503, why={404: "Unknown well or model version (`not_found`).",
                                       409: "The version cannot serve (`model_invalid`: damaged files; "
                                            "`model_outdated`: trained on older features; "
                                            "`model_for_replaced_well`: trained for the well as registered "
                                            "before a PUT replaced it): not activated."},
    examples={409: {"code": "model_invalid", "message": "version: model w1/v0002: meta.json is not JSON; "
                                                        "not activated", "field": "version"}}))
def post_activate(
    well_id: WellId, version: Annotated[str, Path(pattern=r"^v\d{4}$")], request: Request, redis: RedisDep,
    _: OperatorAccess,
) -> dict:
    """Make a stored version the active one (e.g. a rollback)."""
    return activate_model(request.app.state.registry, redis, well_id, version)
