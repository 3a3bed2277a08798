"""The OpenAPI document as the service answers.

Routes declare the error statuses they can return with :func:`errors` (their ``responses=``),
each with the service's error model :class:`~service.schemas.ErrorResponse`. A route declaring
its 422 so keeps FastAPI from documenting its own ``HTTPValidationError`` (``{"detail": [...]}``),
which the service never answers; :func:`install_openapi` makes sure no route's document still
refers to it, adds the body models the card intake parses itself, and the API-key schemes.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from pydantic.json_schema import models_json_schema

from .routing import DocumentedRoute
from .schemas import ErrorResponse

REF = "#/components/schemas/"
FASTAPIS_422 = ("HTTPValidationError", "ValidationError")

# status: (what it means, an example of its body's error)
ERRORS: dict[int, tuple[str, dict[str, str]]] = {
    401: ("No API key, or an unknown one (`unauthenticated`).",
          {"code": "unauthenticated", "message": "an API key is required (X-API-Key header)"}),
    403: ("The key's role may not do this (`forbidden`).",
          {"code": "forbidden", "message": "role 'viewer' may not do this (needs one of: admin)"}),
    404: ("Unknown well (`not_found`).", {"code": "not_found", "message": "unknown well 'well-1'"}),
    409: ("A conflict.", {"code": "card_conflict", "message": "card_id 'c-1': another card is already stored under "
                          "this id in the well's history; send a new card_id", "field": "card_id"}),
    413: ("The request body is too large (`body_too_large`).",
          {"code": "body_too_large", "message": "request body exceeds 8388608 bytes"}),
    422: ("Bad input: the error names the field and why (`invalid_request`, `invalid_json`).",
          {"code": "invalid_request", "message": "well_id: String should match pattern "
           "'^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$'", "field": "well_id"}),
    503: ("Redis is unreachable (`redis_unavailable`, with `Retry-After`) or full (`redis_full`): retry later.",
          {"code": "redis_unavailable", "message": "the job store (Redis) is not reachable; retry shortly"}),
}
_HEADERS = {
    401: {"WWW-Authenticate": {"description": "`ApiKey`", "schema": {"type": "string"}}},
    503: {"Retry-After": {"description": "seconds to wait before retrying (Redis unreachable)",
                          "schema": {"type": "integer"}}},
}


def errors(*statuses: int, why: dict[int, str] | None = None,
           examples: dict[int, dict[str, str]] | None = None) -> dict[int | str, dict[str, Any]]:
    """``responses=`` for the error ``statuses`` of a route, each with the error model, its
    meaning (or the route's own, ``why``) and an example body (or the route's own)."""
    why, examples = why or {}, examples or {}
    responses: dict[int | str, dict[str, Any]] = {}
    for status in statuses:
        meaning, example = ERRORS[status]
        response: dict[str, Any] = {
            "model": ErrorResponse, "description": why.get(status, meaning),
            "content": {"application/json": {"example": {"error": examples.get(status, example)}}},
        }
        if status in _HEADERS:
            response["headers"] = _HEADERS[status]
        responses[status] = response
    return responses


def _refs_to(node: Any, name: str) -> bool:
    if isinstance(node, dict):
        return node.get("$ref") == REF + name or any(_refs_to(v, name) for v in node.values())
    if isinstance(node, list):
        return any(_refs_to(v, name) for v in node)
    return False


def _without_fastapis_422(schema: dict) -> None:
    """A route that declared no 422 of its own got FastAPI's (``{"detail": [...]}``): the
    service answers its error model there too."""
    for operations in schema.get("paths", {}).values():
        for operation in operations.values():
            answer = operation.get("responses", {}).get("422")
            if answer is not None and _refs_to(answer, "HTTPValidationError"):
                operation["responses"]["422"] = {
                    "description": ERRORS[422][0],
                    "content": {"application/json": {"schema": {"$ref": REF + "ErrorResponse"},
                                                     "example": {"error": ERRORS[422][1]}}},
                }
    components = schema.get("components", {}).get("schemas", {})
    if any(name in components for name in FASTAPIS_422):
        components.update(_model_schemas(ErrorResponse))
    for name in FASTAPIS_422:
        if name in components and not _refs_to(schema, name):
            del components[name]


def _model_schemas(*models) -> dict:
    _, extra = models_json_schema([(model, "validation") for model in models], ref_template=REF + "{model}")
    return extra.get("$defs", {})


def install_openapi(app: FastAPI) -> None:
    """``app.openapi()``: FastAPI's document, completed once, then cached."""
    from .schemas import CardBatch, CardIn, DiagnoseIn  # noqa: PLC0415

    def openapi() -> dict:
        if app.openapi_schema is None:
            # the card intake's Starlette routes, as FastAPI documents their APIRoute twins (service/routing.py)
            routes = [route.openapi_route if isinstance(route, DocumentedRoute) else route for route in app.routes]
            schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=routes)
            components = schema.setdefault("components", {})
            # the card routes parse their bodies themselves (for speed): their body models
            components.setdefault("schemas", {}).update(_model_schemas(CardIn, DiagnoseIn, CardBatch))
            # the API-key check reads its headers itself (service/deps.py): say so here
            components["securitySchemes"] = {
                "ApiKey": {"type": "apiKey", "in": "header", "name": "X-API-Key"},
                "Bearer": {"type": "http", "scheme": "bearer"},
            }
            schema["security"] = [{"ApiKey": []}, {"Bearer": []}]
            _without_fastapis_422(schema)
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi
