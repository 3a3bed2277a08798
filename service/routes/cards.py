from __future__ import annotations

import time
from datetime import datetime, timezone
from typing import Annotated

import orjson
from fastapi import APIRouter, Path, Query, Request, Response
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError
from pydantic_core import from_json
from starlette.concurrency import run_in_threadpool

from rodpump.wells import WellError, string_and_pump_from_dict

from ..deps import Limit, Offset, OperatorAccess, ReadAccess, RedisDep, SettingsDep, WellId, require, scada_intake
from ..routing import DocumentedRoute, Parameter
from ..errors import validation_error
from ..examples import BATCH_EXAMPLES, CARD_EXAMPLES, DIAGNOSE_EXAMPLES
from ..openapi import errors
from ..schemas import BatchCardIn, BatchResult, CardBatch, CardIn, DiagnoseIn, Diagnosis, JobAccepted
from ..services import (RefusedCard, SubmittedCard, card_detail, card_history, card_plot, delete_card,
                        diagnose_batch, start_production)

# The SCADA card intake (posting cards), many requests a second all day: Starlette routes whose
# endpoints read their parameters themselves (service/routing.py). The card views are ordinary
# FastAPI routes.
intake_routes: list[DocumentedRoute] = []
router = APIRouter(tags=["cards"])
operator_check = require("operator", "admin")
WELL_PARAMETER = Parameter("well_id", "path", WellId)
QUANTIFY_PARAMETER = Parameter("quantify", "query", Annotated[bool, Query(
    description="also start the production inversion")], default=False)


def intake_post(path: str, **documented):
    """Adds the decorated endpoint to :data:`intake_routes`, POST ``path``, documented with the
    options of FastAPI's ``@router.post``."""

    def add(endpoint):
        intake_routes.append(DocumentedRoute(path, endpoint, methods=["POST"], tags=["cards"], **documented))
        return endpoint

    return add


def _openapi(name: str, examples: dict, *parameters: Parameter) -> dict:
    """An intake route's ``openapi_extra``: the body it parses itself, and its parameters."""
    extra: dict = {"requestBody": {"required": True, "content": {"application/json": {
        "schema": {"$ref": f"#/components/schemas/{name}"}, "examples": examples}}}}
    if parameters:
        extra["parameters"] = [parameter.openapi() for parameter in parameters]
    return extra


# what each card route can answer besides its success (service/openapi.py)
UNKNOWN_CARD = {404: "Unknown well or card (`not_found`)."}
CARD_422 = ("Bad input, naming the field: a card that is no card (`invalid_card`: lengths that differ, fewer than "
            "40 or more than 5,000 points, NaN, a constant position, non-increasing times, absurd loads), "
            "`invalid_request`, `invalid_json`.")
INTAKE_503 = ("Redis unreachable (`redis_unavailable`, with `Retry-After`) or full (`redis_full`); the card not "
              "diagnosed in time (`intake_timeout`: retry with its `card_id`); no usable model (`no_model`, "
              "`model_invalid`, `model_outdated`, `model_failed`, `model_store_unavailable`).")


def parse_body(model, body: bytes):
    """A card body parsed by pydantic's JSON parser in one pass: FastAPI's generic body handling
    costs about as much as the diagnosis itself. Errors become FastAPI's own 422s."""
    try:
        return model.model_validate_json(body)
    except ValidationError as exc:
        raise RequestValidationError([{**e, "loc": ("body", *e["loc"])} for e in exc.errors()]) from None


def parse_batch(body: bytes) -> list:
    """A batch's cards, parsed in one pass; where some items do not parse, each item on its own,
    so that an item with a wrongly typed value fails alone (a RefusedCard), not the whole call.
    The call itself fails (422) only for a body that is no batch: not JSON, no ``cards`` list,
    an empty one, another key."""
    try:
        return parse_body(CardBatch, body).cards
    except RequestValidationError as exc:
        in_items = all(len(e["loc"]) >= 3 and e["loc"][1] == "cards" and isinstance(e["loc"][2], int)
                       for e in exc.errors())
        try:  # parsed as pydantic parses JSON: NaN and Infinity are numbers, which the card checks refuse
            raw = from_json(body, allow_inf_nan=True)["cards"] if in_items else None
        except (ValueError, TypeError, KeyError):
            raw = None
        if not isinstance(raw, list):
            raise
    cards = []
    for index, item in enumerate(raw):
        try:
            cards.append(BatchCardIn.model_validate(item))
        except ValidationError as exc:
            well_id = item.get("well_id") if isinstance(item, dict) else None
            cards.append(RefusedCard(well_id if isinstance(well_id, str) else None,
                                     validation_error({**exc.errors()[0], "loc": ("body", "cards", index,
                                                                                  *exc.errors()[0]["loc"])})))
    return cards


CardId = Annotated[str, Path(max_length=100, pattern=r"^[A-Za-z0-9._:-]+$")]


# Single cards go through the app's micro-batcher (service/batching.py): concurrent posts are
# diagnosed together, which is what makes the intake fast.
@intake_post(
    "/v1/wells/{well_id}/cards", response_model=Diagnosis,
    openapi_extra=_openapi("CardIn", CARD_EXAMPLES, WELL_PARAMETER, QUANTIFY_PARAMETER),
    responses=errors(401, 403, 404, 409, 413, 422, 503, why={
        403: "The key's role may not post cards, or (`?quantify=true`) start an inversion (`forbidden`).",
        409: "Another card is already stored under this `card_id` (`card_conflict`).",
        422: CARD_422 + " With `?quantify=true`: `not_invertible` (the card is diagnosed and stored all the same).",
        503: INTAKE_503}),
)
async def post_card(request: Request) -> Response:
    """Diagnose one measured card with the well's model (the fleet model until it has one) and
    store it in the well's history. Re-posting a ``card_id`` with the same card returns the stored
    result; another card under a stored ``card_id`` is 409 ``card_conflict``.
    ``?quantify=true`` also enqueues the production-rate inversion and returns its job id (the
    operator role, as ``POST .../production``; 422 ``not_invertible`` for a condition the inversion
    does not cover, the card diagnosed and stored all the same)."""
    started = time.perf_counter()
    intake = await scada_intake(request)  # the key first, as FastAPI runs dependencies before parameters
    well_id, quantify = WELL_PARAMETER.value(request), QUANTIFY_PARAMETER.value(request)
    if quantify:  # the inversion is slow work, as POST .../production is: an operator's to ask for
        await operator_check(request)
    card = parse_body(CardIn, await request.body())
    result = await intake.batcher.submit(SubmittedCard(well_id, card, started, datetime.now(timezone.utc)))
    if quantify:  # Redis round trips: off the event loop, as the diagnosis itself
        result["production_job_id"] = await run_in_threadpool(start_production, intake.redis, intake.settings,
                                                              well_id, result["card_id"], intake.metrics,
                                                              field="quantify")
    return Response(orjson.dumps(result), media_type="application/json")


@router.post("/v1/wells/{well_id}/cards/{card_id}/production", status_code=202, response_model=JobAccepted,
             responses=errors(401, 403, 404, 422, 503, why={**UNKNOWN_CARD, 422: (
                 "Bad input (`invalid_request`), or a card whose condition the inversion does not cover "
                 "(`not_invertible`).")}))
def post_production(well_id: WellId, card_id: CardId, request: Request, redis: RedisDep, settings: SettingsDep,
                    _: OperatorAccess) -> dict:
    """The production-rate inversion of a stored card, as a job: the diagnosed condition's fault
    parameter fitted to the card (seed Eqs. 43-44), the liquid rate (Eq. 29) and the best fit."""
    job_id = start_production(redis, settings, well_id, card_id, request.app.state.metrics)
    return {"job_id": job_id, "status_url": str(request.url_for("get_job", job_id=job_id).path)}


@intake_post(
    "/v1/cards:batch", response_model=BatchResult, openapi_extra=_openapi("CardBatch", BATCH_EXAMPLES),
    responses=errors(401, 403, 413, 422, 503, why={
        413: "The body is too large (`body_too_large`), or it holds more than `MAX_BATCH_CARDS` cards "
             "(`too_many_cards`).",
        422: "A body that is no batch (`invalid_request`, `invalid_json`: not JSON, no `cards` list, an empty one, "
             "another key). A card that is no valid card fails its own item only.",
        503: INTAKE_503}),
)
async def post_batch(request: Request) -> Response:
    """Many cards of many wells in one call; per-item results or errors, in order."""
    intake = await scada_intake(request)
    cards = parse_batch(await request.body())
    result = await run_in_threadpool(diagnose_batch, intake.redis, intake.registry, intake.settings, intake.metrics,
                                     cards)
    return Response(orjson.dumps(result), media_type="application/json")


@intake_post(
    "/v1/diagnose", response_model=Diagnosis, openapi_extra=_openapi("DiagnoseIn", DIAGNOSE_EXAMPLES),
    responses=errors(401, 403, 413, 422, 503, why={422: CARD_422, 503: INTAKE_503}),
)
async def post_diagnose(request: Request) -> Response:
    """A card of no registered well: the fleet model's answer, by the card's shape, or, where the
    card comes with its well's rod string and pump (``well``), by its shape and its loads against
    their static loads. Not stored."""
    started = time.perf_counter()
    intake = await scada_intake(request)
    card = parse_body(DiagnoseIn, await request.body())
    described = None
    if card.well is not None:
        try:
            described = string_and_pump_from_dict(card.well)
        except WellError as exc:  # named as the body's field
            raise WellError(f"well.{exc.field}", exc.message) from None
    result = await intake.batcher.submit(SubmittedCard(None, card, started, datetime.now(timezone.utc), described))
    return Response(orjson.dumps(result), media_type="application/json")


@router.get("/v1/wells/{well_id}/cards", responses=errors(401, 403, 404, 422, 503))
def get_cards(well_id: WellId, redis: RedisDep, _: ReadAccess, offset: Offset = 0, limit: Limit = 50) -> dict:
    """The well's diagnosis history, newest first."""
    return card_history(redis, well_id, offset, limit)


@router.get("/v1/wells/{well_id}/cards/{card_id}", responses=errors(401, 403, 404, 422, 503, why=UNKNOWN_CARD))
def get_card(well_id: WellId, card_id: CardId, redis: RedisDep, _: ReadAccess) -> dict:
    return card_detail(redis, well_id, card_id)


@router.delete("/v1/wells/{well_id}/cards/{card_id}", status_code=204, response_class=Response,
               responses=errors(401, 403, 404, 422, 503, why=UNKNOWN_CARD))
def remove_card(well_id: WellId, card_id: CardId, redis: RedisDep, _: OperatorAccess) -> Response:
    """Remove one card (its diagnosis and history entry); a card posted again under its id later
    is diagnosed anew."""
    delete_card(redis, well_id, card_id)
    return Response(status_code=204)


@router.get("/v1/wells/{well_id}/cards/{card_id}/plot.png", response_class=Response, responses={
    200: {"description": "The plot.", "content": {"image/png": {"schema": {"type": "string", "format": "binary"}}}},
    **errors(401, 403, 404, 422, 503, why=UNKNOWN_CARD)})
def get_card_plot(well_id: WellId, card_id: CardId, redis: RedisDep, _: ReadAccess) -> Response:
    """The card with the static load lines F_smax, F_smin and its diagnosis."""
    return Response(card_plot(redis, well_id, card_id), media_type="image/png")
