"""Request and response bodies of the HTTP API (separate from the domain types in rodpump)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from rodpump.conditions import CONDITION_IDS

ConditionId = Literal[CONDITION_IDS]  # type: ignore[valid-type]


class WellOut(BaseModel):
    well_id: str
    well: dict[str, Any] = Field(description="the stored well, SI units (keys say which)")
    summary: dict[str, float] = Field(description="derived quantities [N], [m], [Pa]")
    created_at: float
    updated_at: float


class WellPage(BaseModel):
    items: list[WellOut]
    total: int
    offset: int
    limit: int


class SimulationRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    conditions: list[ConditionId] = Field(default_factory=lambda: list(CONDITION_IDS), min_length=1)
    cards_per_condition: int = Field(1, ge=1, le=1000)
    severity: tuple[float, float] = Field((0.0, 1.0), description="[low, high] in 0..1")
    seed: int = Field(0, ge=0, le=2**32 - 1)
    points: int = Field(200, ge=40, le=2000)

    @field_validator("severity")
    @classmethod
    def _severity_range(cls, value: tuple[float, float]) -> tuple[float, float]:
        low, high = value
        if not (0.0 <= low <= high <= 1.0):
            raise ValueError("must be [low, high] with 0 <= low <= high <= 1")
        return value


class JobAccepted(BaseModel):
    job_id: str
    status_url: str


class JobProgress(BaseModel):
    fraction: float
    stage: str


class JobError(BaseModel):
    type: str
    message: str


class JobOut(BaseModel):
    job_id: str
    kind: str | None
    queue: str | None
    status: str
    progress: JobProgress
    enqueued_at: str | None
    started_at: str | None
    ended_at: str | None
    retries_left: int | None
    result: Any = None
    error: JobError | None = None
