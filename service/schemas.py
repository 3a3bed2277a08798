"""Request and response bodies of the HTTP API (separate from the domain types in rodpump)."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from rodpump.conditions import CONDITION_IDS
from rodpump.dataset import TRAINING_PER_CONDITION

from .examples import PRODUCTION_RESULT

ConditionId = Literal[CONDITION_IDS]  # type: ignore[valid-type]


class WellOut(BaseModel):
    well_id: str
    well: dict[str, Any] = Field(description="the stored well, SI units (keys say which)")
    summary: dict[str, float] = Field(description="derived quantities [N], [m], [Pa]")
    created_at: str = Field(description="when the well was first registered (ISO 8601, UTC)",
                            examples=["2026-01-15T06:30:00.000Z"])
    updated_at: str = Field(description="when it was last written (ISO 8601, UTC)", examples=["2026-01-15T06:30:00.000Z"])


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


class ProductionResult(BaseModel):
    """A production job's result (rodpump.inversion.Inversion.as_dict): the liquid rate at 24 h of
    pumping (seed Eq. 29) and the daily rate at the well's pumping hours, what the fit used of the
    card (its stroke period, the load cell's fitted gain and offset) and the best-fit card. Keys
    a result of an earlier version lacks are null."""

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [PRODUCTION_RESULT]})

    condition: str = Field(description="the condition fitted: the card's diagnosis (an uncertain card's top candidate)")
    parameter: str | None = Field(None, description="the fault parameter identified (null: no search)")
    value: float | None = None
    value_range: list[float] | None = None
    damping_factor: float | None = Field(None, description="the fitted damping over the well's [-]")
    liquid_rate_m3_per_day: float = Field(description="liquid rate at 24 h of pumping [m3/d] (Eq. 29)")
    liquid_rate_bbl_per_day: float = Field(description="the same [bbl/d]")
    liquid_rate_range_m3_per_day: list[float] | None = None
    liquid_rate_24h_m3_per_day: float | None = Field(None, description="liquid rate at 24 h of pumping [m3/d]")
    liquid_rate_24h_bbl_per_day: float | None = Field(None, description="the same [bbl/d]")
    daily_liquid_rate_m3_per_day: float | None = Field(
        None, description="liquid rate over the well's pumping hours of a day [m3/d]: the 24 h rate x hours / 24")
    daily_liquid_rate_bbl_per_day: float | None = Field(None, description="the same [bbl/d]")
    water_cut: float | None = Field(None, description="the well's registered water cut [-]")
    daily_oil_rate_m3_per_day: float | None = Field(None, description="the daily rate's oil, at the water cut [m3/d]")
    daily_water_rate_m3_per_day: float | None = Field(None, description="the daily rate's water [m3/d]")
    pumping_hours_per_day: float | None = Field(None, description="the pumping hours of the daily rate [h/d]")
    pumping_hours_source: Literal["well", "cards", "default"] | None = Field(
        None, description="well: the well's pumping_hours_per_day; cards: the stamps of the well's cards in the day "
        "before this one (a card posted at a steady interval while the well runs, none while it stands; gaps over "
        "two intervals are stops); default: neither, 24 h")
    stroke_period_s: float | None = Field(None, description="the stroke period simulated [s]")
    stroke_period_source: Literal["time_s", "registered"] | None = Field(
        None, description="time_s: the card's sample times; registered: the well's strokes_per_minute")
    load_gain: float | None = Field(None, description="the load cell's fitted gain [-]: measured ~= gain x simulated + offset")
    load_offset_n: float | None = Field(None, description="the load cell's fitted offset [N]")
    fit_error: float | None = Field(None, description="seed Eq. 43's card difference at the optimum [-]")
    converged: bool | None = Field(
        None, description="the best fit reached periodic steady state; false: its card, and so the rate, still "
                          "changed from stroke to stroke when the simulation stopped (a well of almost no damping)")
    best_fit_card: dict[str, list[float]] | None = Field(
        None, description="the best-fit simulated card as the load cell reads it (position_m, load_n)")
    simulations: int
    seconds: float | None = None
    reason: str | None = Field(None, description="why Q = 0 without a search, for a condition that stops "
                                                 "production; or what a card was fitted as, where not as its "
                                                 "own condition (sand: as a sound pump)")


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
    # a production job's result by its schema; any other job's as it comes
    result: ProductionResult | dict[str, Any] | list | None = Field(None, union_mode="left_to_right")
    error: JobError | None = None


MAX_CLOCK_AHEAD = timedelta(days=1)  # a controller's clock may be off, not by more
#: No controller recorded a card before the Unix epoch: an earlier stamp is a clock never set
#: (year 1, 1900), which the history would keep at its bottom for good
EARLIEST_MEASURED_AT = datetime(1970, 1, 1, tzinfo=timezone.utc)
PositionUnit = Literal["m", "mm", "cm", "in", "ft"]
LoadUnit = Literal["N", "kN", "lbf", "klbf", "kgf"]


class CardIn(BaseModel):
    """One dynamometer card as a controller reports it."""

    model_config = ConfigDict(extra="forbid")

    position: list[float] = Field(description="polished-rod position, one stroke in time order")
    load: list[float] = Field(description="polished-rod load, same length as position")
    position_unit: PositionUnit = "m"
    load_unit: LoadUnit = "N"
    time: list[float] | None = Field(None, description="sample times [s], increasing (optional)")
    measured_at: datetime | None = Field(None, description="the controller's time stamp (ISO 8601)")
    card_id: str | None = Field(None, min_length=1, max_length=100, pattern=r"^[A-Za-z0-9._:-]+$",
                                description="idempotency key: re-posting it with the same card returns the stored "
                                "result; another card under a stored id is 409 card_conflict")

    @field_validator("measured_at")
    @classmethod
    def _on_a_set_clock(cls, value: datetime | None) -> datetime | None:
        # the history is newest first: a card stamped far ahead would stay on top of it for good
        if value is not None:
            aware = value.replace(tzinfo=timezone.utc) if value.tzinfo is None else value  # naive: UTC, as stored
            if aware > datetime.now(timezone.utc) + MAX_CLOCK_AHEAD:
                raise ValueError(f"more than {MAX_CLOCK_AHEAD.days} day ahead of the server's clock")
            if aware < EARLIEST_MEASURED_AT:  # compared as aware times: no conversion to overflow
                raise ValueError("before 1970: the controller's clock is not set")
        return value


class DiagnoseIn(CardIn):
    """A card of no registered well, optionally with what is known of its well."""

    well: dict[str, Any] | None = Field(
        None, description="the well's rod string and pump, where known: `rod_string` (tapers, top to bottom), "
        "`pump.depth`, `pump.plunger_diameter`, optionally `pump.rod_to_seating_nipple`, `fluid` and, for a deviated "
        "hole, `survey` (no other key: what is not used is refused), keyed as in a "
        "registered well (PUT /v1/wells/{well_id}: units in the key, `depth_m`, `depth_ft`, ...). The card is then "
        "read against the rods' buoyant weight and the fluid load of a pumped-off pump, which tells a parted rod, "
        "a failed valve and a tubing leak apart where the card's shape alone cannot")


class BatchCardIn(CardIn):
    well_id: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")


class CardBatch(BaseModel):
    model_config = ConfigDict(extra="forbid")

    cards: list[BatchCardIn] = Field(min_length=1)


class Candidate(BaseModel):
    condition: ConditionId
    probability: float


class Diagnosis(BaseModel):
    card_id: str | None
    well_id: str | None
    condition: str = Field(description="one of the 16 condition ids, or `uncertain` when the card is far from "
                           "anything the model was trained on or no condition is likely enough")
    condition_name: str
    one_of: list[str] = Field(default_factory=list, description="where the model cannot tell the answer from "
                              "other conditions by the card alone (the fleet model: a card's shape does not say where "
                              "its loads sit against the well's static load lines), the conditions it stands for, "
                              "`condition` the likeliest of them: read the answer as one of these; empty when the "
                              "answer is its condition alone, and for `uncertain`")
    probabilities: dict[str, float] = Field(description="all 16, calibrated")
    candidates: list[Candidate] = Field(default_factory=list, description="the three likeliest conditions, "
                                        "likeliest first (in every answer, uncertain or not)")
    ood_score: float | None = Field(None, description="the card's distance to the model's training cards "
                                    "(Mahalanobis, to the nearest condition's centroid); null for a model without one")
    model: str
    feature_set: str
    quality: list[str]
    analysis: dict[str, float] | None = Field(None, description="static load lines, peak loads, plunger strokes, "
                                              "fillage, theoretical and estimated rate [N], [m], [m3/d]")
    measured_at: str | None
    latency_ms: float
    stored: bool = Field(description="true when the card was diagnosed now and stored in the well's history; "
                         "false when its card_id was already stored (the stored result is returned) and for "
                         "POST /v1/diagnose, which stores nothing")


class TrainingRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    per_condition: int = Field(TRAINING_PER_CONDITION, ge=8, le=256, description="training cards per condition")
    seed: int = Field(0, ge=0, le=2**31 - 1)
    optimise: bool = Field(False, description="the seed's genetic-algorithm optimisation (slower)")
    calibrate: bool = Field(True, description="fit the well's operating point (motion, stroke rate, damping, "
                            "intake pressure, noise) to its recent stored cards first, where it has any")


class ErrorDetail(BaseModel):
    code: str = Field(description="machine-readable: `invalid_request`, `invalid_card`, `invalid_well`, `not_found`, "
                      "`card_conflict`, `body_too_large`, `unauthenticated`, `forbidden`, `redis_unavailable`, ...",
                      examples=["not_found"])
    message: str = Field(description="what went wrong, for a person", examples=["unknown well 'well-1'"])
    field: str | None = Field(None, description="the request's part at fault (`position`, `rod_string[0].diameter_mm`, "
                              "`cards[3].load`, `limit`); absent when the error is about no one field")


class ErrorResponse(BaseModel):
    """Every error the service answers (4xx, 5xx): never a traceback."""

    error: ErrorDetail


class Readiness(BaseModel):
    ready: bool
    checks: dict[str, str] = Field(description="`ok` or the reason, for `redis` and `model_store`",
                                   examples=[{"redis": "ok", "model_store": "ok"}])


class BatchItemError(BaseModel):
    index: int
    well_id: str | None
    error: ErrorDetail


class BatchDiagnosis(Diagnosis):
    index: int


class BatchResult(BaseModel):
    results: list[BatchDiagnosis | BatchItemError] = Field(description="one per card, in order: its diagnosis, or "
                                                           "its own error (a bad card fails alone)")
    diagnosed: int
    failed: int
    latency_ms: float
