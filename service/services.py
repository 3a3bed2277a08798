"""Plain service functions behind the routes: no HTTP types in, JSON-able dicts out."""

from __future__ import annotations

import os
import tempfile
from typing import Any

from redis import Redis

from rodpump.wells import well_from_dict

from . import store
from .errors import ApiError, NotFound
from .jobs import enqueue
from .schemas import SimulationRequest
from .settings import Settings


def well_summary(well) -> dict[str, float]:
    """Derived quantities a reader wants next to the well: loads [N], lengths [m], pressures [Pa]."""
    return {
        "rod_length_m": well.rod_length,
        "fluid_load_n": well.fluid_load,
        "buoyant_rod_weight_n": well.buoyant_rod_weight,
        "static_load_max_n": well.buoyant_rod_weight + well.fluid_load,
        "static_load_min_n": well.buoyant_rod_weight,
        "discharge_pressure_pa": well.discharge_pressure,
        "pump_intake_pressure_pa": well.pump_intake_pressure,
        "submergence_m": well.submergence,
        "full_pump_displacement_m3_per_day": 1440 * well.strokes_per_minute * well.pump.plunger_area * well.stroke_length,
    }


def _out(stored: store.StoredWell) -> dict:
    return {**stored.as_dict(), "summary": well_summary(stored.well)}


def register_well(redis: Redis, well_id: str, body: dict[str, Any]) -> tuple[dict, bool]:
    """Validate (WellError -> 422 naming the field) and store; nothing is written if invalid."""
    well = well_from_dict(body)
    stored, created = store.put_well(redis, well_id, well)
    return _out(stored), created


def read_well(redis: Redis, well_id: str) -> dict:
    stored = store.get_well(redis, well_id)
    if stored is None:
        raise NotFound("well", well_id)
    return _out(stored)


def list_wells(redis: Redis, offset: int, limit: int) -> dict:
    wells, total = store.list_wells(redis, offset, limit)
    return {"items": [_out(w) for w in wells], "total": total, "offset": offset, "limit": limit}


def start_simulation(redis: Redis, settings: Settings, well_id: str, request: SimulationRequest, metrics) -> str:
    stored = store.get_well(redis, well_id)
    if stored is None:
        raise NotFound("well", well_id)
    cards = len(request.conditions) * request.cards_per_condition
    if cards > settings.max_simulation_cards:
        raise ApiError(
            422, "too_many_cards",
            f"cards_per_condition: {cards} cards requested ({len(request.conditions)} conditions x "
            f"{request.cards_per_condition}); "
            f"at most {settings.max_simulation_cards} per job",
            "cards_per_condition",
        )
    job = enqueue(
        redis, settings, "simulate", "worker.jobs.simulate_cards",
        stored.as_dict()["well"], request.model_dump(mode="json"),
        kind="simulation", timeout=settings.simulate_timeout_s, meta={"well_id": well_id},
    )
    metrics.jobs_enqueued.labels(queue="simulate").inc()
    return job.id


def readiness(redis: Redis, settings: Settings) -> dict[str, str]:
    """``ok`` or the reason, for Redis and for the model store."""
    checks = {}
    try:
        redis.ping()
        checks["redis"] = "ok"
    except Exception as exc:  # any failure means not ready; the reason is reported
        checks["redis"] = f"unreachable: {type(exc).__name__}"
    try:
        settings.model_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=settings.model_dir, prefix=".ready-"):
            pass
        checks["model_store"] = "ok" if os.access(settings.model_dir, os.W_OK) else "not writable"
    except OSError as exc:
        checks["model_store"] = f"not writable: {exc.strerror or type(exc).__name__}"
    return checks
