from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, Request, Response

from ..deps import AdminAccess, Limit, Offset, OperatorAccess, ReadAccess, RedisDep, SettingsDep, WellId
from ..examples import WELL_EXAMPLES
from ..openapi import errors
from ..schemas import WellOut, WellPage
from ..services import delete_well, list_wells, read_well, register_well

router = APIRouter(prefix="/v1/wells", tags=["wells"])

WELL_422 = ("Bad input, naming the field: a well that is no well (`invalid_well`: a missing or unknown key, a "
            "value out of range, an unknown unit), `invalid_request`, `invalid_json`.")


@router.put("/{well_id}", response_model=WellOut, responses={
    200: {"description": "Replaced: the well as stored now (its models are kept; cards are answered by the fleet "
                         "model until the well's model is retrained)."},
    201: {"model": WellOut, "description": "Created: the well as stored."},
    **errors(401, 403, 413, 422, 503, why={422: WELL_422})})
def put_well(
    well_id: WellId,
    response: Response,
    redis: RedisDep,
    _: AdminAccess,
    body: Annotated[dict[str, Any], Body(openapi_examples=WELL_EXAMPLES, description="well JSON; keys carry units")],
) -> dict:
    """Create or replace a well. Field units (in, ft, psi, ...) are accepted as key suffixes; the
    answer is what was stored, in SI."""
    stored, created = register_well(redis, well_id, body)
    response.status_code = 201 if created else 200
    return stored


@router.get("/{well_id}", response_model=WellOut, responses=errors(401, 403, 404, 422, 503))
def get_well(well_id: WellId, redis: RedisDep, _: ReadAccess) -> dict:
    return read_well(redis, well_id)


@router.delete("/{well_id}", status_code=204, response_class=Response,
                responses=errors(401, 403, 404, 422, 503))
def remove_well(well_id: WellId, request: Request, redis: RedisDep, settings: SettingsDep,
                _: OperatorAccess) -> Response:
    """Remove a well (a decommissioned one) with its card history and its models; its running
    training is stopped. 404 for a well not registered."""
    delete_well(redis, request.app.state.registry, settings, well_id)
    return Response(status_code=204)


@router.get("", response_model=WellPage, responses=errors(401, 403, 422, 503))
def get_wells(
    redis: RedisDep,
    _: ReadAccess,
    offset: Offset = 0,
    limit: Limit = 50,
) -> dict:
    return list_wells(redis, offset, limit)
