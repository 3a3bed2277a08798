"""Error responses: always ``{"error": {"code", "message", "field"?}}``, never a traceback.

422 bad input (naming the field and why), 404 unknown resource, 409 conflict, 413 body too large,
401/403 auth, 503 when Redis or the model store is unavailable (or Redis is full).
"""

from __future__ import annotations

import logging

import redis.exceptions
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.requests import ClientDisconnect

from rodpump.wells import WellError

log = logging.getLogger("rodpump.service")


class ApiError(Exception):
    """An error with its HTTP status, machine-readable code and, for bad input, the field."""

    def __init__(self, status: int, code: str, message: str, field: str | None = None,
                 headers: dict[str, str] | None = None):
        super().__init__(message)
        self.status, self.code, self.message, self.field = status, code, message, field
        self.headers = headers


class NotFound(ApiError):
    def __init__(self, what: str, ident: str):
        super().__init__(404, "not_found", f"unknown {what} {ident!r}")


class Unavailable(ApiError):
    def __init__(self, part: str, message: str):
        super().__init__(503, f"{part}_unavailable", message)


def error_body(code: str, message: str, field: str | None = None) -> dict:
    error = {"code": code, "message": message}
    if field:
        error["field"] = field
    return {"error": error}


def error_response(status: int, code: str, message: str, field: str | None = None, headers=None) -> JSONResponse:
    return JSONResponse(error_body(code, message, field), status_code=status, headers=headers)


def _field_path(loc) -> str:
    """'body.rod_string.0.diameter_mm' -> 'rod_string[0].diameter_mm' (the location in the body)."""
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header"):
        source, parts = parts[0], parts[1:]
    else:
        source = "body"
    text = ""
    for p in parts:
        text += f"[{p}]" if p.isdigit() else (f".{p}" if text else p)
    return text or source


def validation_error(error: dict) -> ApiError:
    """The 422 of one of pydantic's (or FastAPI's) validation errors, naming its field."""
    field = _field_path(error.get("loc", ()))
    return ApiError(422, "invalid_request", f"{field}: {error.get('msg')}", field)


def install_handlers(app: FastAPI) -> None:
    @app.exception_handler(ApiError)
    async def _api_error(request: Request, exc: ApiError):
        headers = {"WWW-Authenticate": "ApiKey"} if exc.status == 401 else exc.headers
        return error_response(exc.status, exc.code, exc.message, exc.field, headers)

    @app.exception_handler(WellError)
    async def _well_error(request: Request, exc: WellError):
        return error_response(422, "invalid_well", str(exc), exc.field)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        first = exc.errors()[0]
        if first.get("type") == "json_invalid":
            return error_response(422, "invalid_json", f"request body is not valid JSON: {first.get('msg')}", "body")
        error = validation_error(first)
        return error_response(error.status, error.code, error.message, error.field)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        if exc.status_code == 400 and isinstance(exc.__cause__, (ValueError, RecursionError)):
            # a body the JSON decoder gave up on without a decode error: an integer of thousands of
            # digits (ValueError), nesting deeper than the interpreter recurses: bad input all the same
            return error_response(422, "invalid_json", f"request body could not be read as JSON ({exc.__cause__})",
                                  "body")
        code = {404: "not_found", 405: "method_not_allowed"}.get(exc.status_code, "http_error")
        # the exception's own headers (a 405's Allow: the methods the path takes) go out with it
        return error_response(exc.status_code, code, str(exc.detail), headers=getattr(exc, "headers", None))

    @app.exception_handler(ClientDisconnect)
    async def _gone(request: Request, exc: ClientDisconnect):
        # the client went away before its body was read: nobody to answer, nothing went wrong here
        client = f"{request.client.host}:{request.client.port}" if request.client else "a client"
        log.warning("%s disconnected before sending all of the body of %s %s", client, request.method, request.url.path)
        return error_response(400, "client_disconnected", "the request body was not received in full")

    @app.exception_handler(redis.exceptions.ConnectionError)
    @app.exception_handler(redis.exceptions.TimeoutError)
    async def _redis_down(request: Request, exc: Exception):
        return error_response(503, "redis_unavailable", "the job store (Redis) is not reachable; retry shortly",
                              headers={"Retry-After": "2"})

    @app.exception_handler(redis.exceptions.OutOfMemoryError)
    async def _redis_full(request: Request, exc: Exception):
        log.error("Redis is full (%s): nothing more can be stored", exc)
        return error_response(503, "redis_full", "the store (Redis) is full: nothing stored was lost, but nothing "
                              "new can be kept until it has more memory or CARD_HISTORY_LIMIT is lowered")

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception):
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return error_response(500, "internal_error", "internal error; it has been logged")
