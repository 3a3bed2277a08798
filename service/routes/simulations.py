from __future__ import annotations

from fastapi import APIRouter, Request

from ..deps import OperatorAccess, RedisDep, SettingsDep, WellId
from ..schemas import JobAccepted, SimulationRequest
from ..services import start_simulation

router = APIRouter(prefix="/v1/wells", tags=["simulations"])


@router.post("/{well_id}/simulations", status_code=202, response_model=JobAccepted)
def post_simulation(
    well_id: WellId, body: SimulationRequest, request: Request, redis: RedisDep, settings: SettingsDep,
    _: OperatorAccess,
) -> dict:
    """Simulated cards for chosen conditions near the well's operating point, as a job."""
    job_id = start_simulation(redis, settings, well_id, body, request.app.state.metrics)
    return {"job_id": job_id, "status_url": str(request.url_for("get_job", job_id=job_id).path)}
