"""Typed dependencies: settings, Redis, and API-key roles."""

from __future__ import annotations

import hmac
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Path, Query, Request
from redis import Redis
from starlette.datastructures import Headers

from .batching import CardBatcher
from .errors import ApiError, error_response
from .metrics import Metrics
from .registry import ModelRegistry
from .settings import Settings

WELL_ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$"


# Dependencies are async so FastAPI runs them on the event loop: a plain def would cost a
# thread-pool hand-off each, on every request.
async def get_app_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_redis(request: Request) -> Redis:
    return request.app.state.redis


SettingsDep = Annotated[Settings, Depends(get_app_settings)]
RedisDep = Annotated[Redis, Depends(get_redis)]
WellId = Annotated[str, Path(pattern=WELL_ID_PATTERN, description="letters, digits, . _ -; at most 64",
                             openapi_examples={"well-1": {"value": "well-1"}})]
# RQ's own job id alphabet (rq.job.JOB_ID_PATTERN): anything else is no job, and RQ raises on it
JobId = Annotated[str, Path(pattern=r"^[A-Za-z0-9_-]{1,100}$", description="as POST answers gave it")]
# Redis ranges are int64 (offset + limit must fit): far beyond any history or registry, and bounded
MAX_OFFSET = 10**9
Offset = Annotated[int, Query(ge=0, le=MAX_OFFSET)]
Limit = Annotated[int, Query(ge=1, le=500)]


API_KEY_HEADER = "x-api-key"


def role_of(key: str, key_roles: dict[str, str]) -> str | None:
    """The role of ``key`` (None for no known key). It is compared with every configured key, each
    in constant time (hmac.compare_digest), so how long the check takes tells a caller neither how
    much of a key was right nor which key came close."""
    given = key.encode()
    role = None
    for known, known_role in key_roles.items():
        if hmac.compare_digest(given, known.encode()):
            role = known_role
    return role


def key_of(headers) -> str | None:
    """The API key of a request: ``X-API-Key``, else ``Authorization: Bearer`` (an empty
    ``X-API-Key``, as some clients send when none is configured, counts as none)."""
    key = (headers.get(API_KEY_HEADER) or "").strip() or None
    authorization = headers.get("authorization")
    if key is None and authorization and authorization.lower().startswith("bearer "):
        key = authorization[7:].strip()
    return key or None


class AuthenticationMiddleware:
    """Every request but those to ``open_paths`` (or under ``open_prefixes``) needs a known key
    (401 otherwise), checked from its headers before anything reads its body: an unauthenticated
    request is answered 401, not 422 for a body it should not have sent, and costs no parsing.
    The role (403) is each route's own dependency (:func:`require`)."""

    def __init__(self, app, key_roles: dict[str, str], open_paths: set[str], open_prefixes: tuple[str, ...] = ()):
        self.app, self.key_roles, self.open_paths, self.open_prefixes = app, key_roles, open_paths, open_prefixes

    def _open(self, path: str) -> bool:
        return path in self.open_paths or path.startswith(self.open_prefixes)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or not self.key_roles or self._open(scope["path"]):
            await self.app(scope, receive, send)
            return
        key = key_of(Headers(scope=scope))
        if key is not None and role_of(key, self.key_roles) is not None:
            await self.app(scope, receive, send)
            return
        message = "an API key is required (X-API-Key header)" if key is None else "unknown API key"
        response = error_response(401, "unauthenticated", message, headers={"WWW-Authenticate": "ApiKey",
                                                                            "Connection": "close"})
        await response(scope, receive, send)


def require(*roles: str):
    """A dependency admitting requests whose API key has one of ``roles`` (any request when the
    service runs without keys). The key comes in ``X-API-Key`` or ``Authorization: Bearer``
    (documented as the OpenAPI security schemes ``ApiKey`` and ``Bearer``). The headers are read
    from the request itself: declared as header parameters they would cost FastAPI more than
    the check does, on every request."""

    async def check(request: Request) -> str | None:
        keys = request.app.state.settings.key_roles
        if not keys:
            return None
        key = key_of(request.headers)
        if not key:
            raise ApiError(401, "unauthenticated", "an API key is required (X-API-Key header)")
        role = role_of(key, keys)
        if role is None:
            raise ApiError(401, "unauthenticated", "unknown API key")
        if role not in roles:
            raise ApiError(403, "forbidden", f"role {role!r} may not do this (needs one of: {', '.join(roles)})")
        return role

    return check


READ_ROLES = ("viewer", "operator", "admin")  # viewer: reads only
ReadAccess = Annotated[str | None, Depends(require(*READ_ROLES))]
OperatorAccess = Annotated[str | None, Depends(require("operator", "admin"))]
AdminAccess = Annotated[str | None, Depends(require("admin"))]
_read_check = require(*READ_ROLES)


async def metrics_access(request: Request) -> None:
    """``GET /metrics``: open, or, with ``METRICS_REQUIRE_KEY``, as the read routes."""
    if request.app.state.settings.metrics_require_key:
        await _read_check(request)


MetricsAccess = Annotated[None, Depends(metrics_access)]


@dataclass(frozen=True)
class Intake:
    """What the card intake routes use, gathered once at start-up (batcher, Redis, settings,
    models, metrics)."""

    batcher: CardBatcher
    redis: Redis
    settings: Settings
    registry: ModelRegistry
    metrics: Metrics


def intake_for(*roles: str):
    """An async function of the request admitting ``roles`` (as :func:`require`) and giving the
    card intake; the intake's endpoints call it themselves, first (service/routing.py)."""
    check = require(*roles)

    async def intake(request: Request) -> Intake:
        await check(request)
        return request.app.state.intake

    return intake


scada_intake = intake_for("scada", "operator", "admin")
