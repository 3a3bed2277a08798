"""Typed dependencies: settings, Redis, and API-key roles."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Header, Path, Request
from redis import Redis

from .errors import ApiError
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
WellId = Annotated[str, Path(pattern=WELL_ID_PATTERN, description="letters, digits, . _ -; at most 64")]


def require(*roles: str):
    """A dependency admitting requests whose API key has one of ``roles`` (any request when the
    service runs without keys). The key comes in ``X-API-Key`` or ``Authorization: Bearer``."""

    async def check(
        settings: SettingsDep,
        x_api_key: Annotated[str | None, Header()] = None,
        authorization: Annotated[str | None, Header()] = None,
    ) -> str | None:
        keys = settings.key_roles()
        if not keys:
            return None
        key = x_api_key
        if key is None and authorization and authorization.lower().startswith("bearer "):
            key = authorization[7:].strip()
        if not key:
            raise ApiError(401, "unauthenticated", "an API key is required (X-API-Key header)")
        role = keys.get(key)
        if role is None:
            raise ApiError(401, "unauthenticated", "unknown API key")
        if role not in roles:
            raise ApiError(403, "forbidden", f"role {role!r} may not do this (needs one of: {', '.join(roles)})")
        return role

    return check


ReadAccess = Annotated[str | None, Depends(require("operator", "admin"))]
OperatorAccess = Annotated[str | None, Depends(require("operator", "admin"))]
AdminAccess = Annotated[str | None, Depends(require("admin"))]
ScadaAccess = Annotated[str | None, Depends(require("scada", "operator", "admin"))]
