from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from ..deps import RedisDep, SettingsDep
from ..schemas import Readiness
from ..services import readiness

router = APIRouter(tags=["health"])
OPEN = {"security": []}  # OpenAPI: no API key needed (the rest of the API needs one)


@router.head("/healthz", include_in_schema=False)  # as some load balancers probe
@router.get("/healthz", openapi_extra=OPEN)
async def healthz() -> dict:
    """The process is up (answered on the event loop: a liveness probe needs no thread)."""
    return {"status": "ok"}


@router.get("/readyz", openapi_extra=OPEN, responses={
    200: {"model": Readiness, "description": "Ready."},
    503: {"model": Readiness, "description": "Not ready: the checks name the part that is not."}})
def readyz(request: Request, redis: RedisDep, settings: SettingsDep):
    """Redis reachable and the model store writable; 503 naming the part that is not."""
    checks = readiness(redis, settings, request.app.state.registry.store)
    ready = all(v == "ok" for v in checks.values())
    return JSONResponse({"ready": ready, "checks": checks}, status_code=200 if ready else 503)
