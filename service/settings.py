"""Settings of every rodpump process (the API, the workers, ``rodpump serve``), from the
environment and an optional ``.env`` file in the working directory (the environment wins).

Every setting, its environment variable and default is listed in the README.
"""

from __future__ import annotations

from functools import cached_property, lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

ROLES = ("scada", "viewer", "operator", "admin")
EXAMPLE_KEY_PREFIX = "change-me"  # the placeholder keys of .env.example
# a batch card's share of the body: 400 points of position and load at 16 characters a number
# (a comma included; "1234.5678901234," ), and 200 bytes of the rest of the card (well_id, units, ...)
BATCH_CARD_BYTES = 400 * 2 * 16 + 200


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_file=".env", env_file_encoding="utf-8", extra="ignore")

    redis_url: str | None = Field(None, description="Redis to use; unset: `rodpump serve` starts its own")
    model_dir: Path = Field(Path("var/models"), description="the wells' model store directory (under var/, beside "
                            "Redis's data: not the source tree's models/, the fleet model's own store)")
    fleet_model_dir: Path = Field(
        Path(__file__).resolve().parent.parent / "models",
        description="the fleet model's own store (by default the one shipped with the code); never MODEL_DIR, "
        "where a well may be named fleet",
    )
    model_store: Literal["dir", "s3"] = Field(
        "dir", description="where the wells' models are kept: `dir`, the directory MODEL_DIR (one machine); `s3`, "
        "the bucket S3_BUCKET at S3_ENDPOINT_URL, shared by API processes and workers on several machines (active "
        "versions in Redis; credentials from the standard AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY variables)")
    s3_endpoint_url: str | None = Field(None, description="the S3-compatible endpoint of MODEL_STORE=s3 (MinIO: "
                                        "`http://minio:9000`); unset: AWS S3 itself")
    s3_bucket: str = Field("rodpump-models", description="the bucket of MODEL_STORE=s3 (the API creates it if missing)")
    s3_prefix: str = Field("wells", description="the key prefix of the wells' models in S3_BUCKET")
    model_refresh_s: float = Field(
        2.0, gt=0, le=300, description="with MODEL_STORE=s3, each API process reads a well's active version again "
        "after this long: an activation anywhere is served everywhere within it [s]")
    model_sessions: int = Field(
        512, ge=1, description="ONNX sessions (model versions) each API process keeps loaded, the least recently "
        "used dropped first")
    card_history_limit: int = Field(5000, ge=10, description="cards kept per well in the history (oldest dropped)")
    max_batch_cards: int = Field(5000, ge=1, description="most cards in one POST /v1/cards:batch (more: 413); "
                                 "its body may be this many times BATCH_CARD_BYTES, at least MAX_BODY_BYTES")
    intake_batches_in_flight: int = Field(
        2, ge=1, le=8, description="micro-batches of posted cards diagnosed at once: while one waits on Redis, "
        "the next is diagnosed")
    intake_timeout_s: float = Field(10.0, gt=0, description="a card posted alone and not answered within this "
                                    "(Redis stalled) gets 503 intake_timeout [s]")
    min_probability: float = Field(
        0.4, ge=0, le=1, description="a card whose top calibrated probability is below this is answered "
        "`uncertain` with its candidates")
    ood_threshold_scale: float = Field(
        1.0, gt=0, description="a card whose out-of-distribution score is above its model's threshold times this "
        "is answered `uncertain`; larger answers more far cards")
    calibration_cards: int = Field(
        16, ge=0, le=200, description="newest stored cards a training job fits the well's operating point to "
        "(rodpump.calibration); 0: train at the registered parameters")
    train_timeout_s: int = Field(900, ge=30, description="RQ timeout of a training job [s]")
    invert_timeout_s: int = Field(300, ge=10, description="RQ timeout of a production inversion [s]")
    var_dir: Path = Field(Path("var"), description="embedded Redis data (append-only file) and logs")
    host: str = Field("127.0.0.1", description="the address `rodpump serve` has its API listen on (--host overrides)")
    port: int = Field(8000, ge=1, le=65535, description="the port `rodpump serve` has its API listen on "
                      "(--port overrides)")
    api_keys: str = Field(
        "", description="comma-separated key:role pairs (roles scada, viewer, operator, admin); empty: open"
    )
    local_development: bool = Field(
        False, description="a development machine: the example keys of .env.example (change-me-*) are accepted")
    metrics_require_key: bool = Field(
        False, description="GET /metrics needs an API key of role viewer, operator or admin (as the read routes)")
    workers: int = Field(2, ge=0, le=64, description="RQ worker processes `rodpump serve` starts")
    max_body_bytes: int = Field(8 * 1024 * 1024, ge=1024, description="largest request body [bytes]")
    max_header_bytes: int = Field(
        16 * 1024, ge=1024, le=256 * 1024, description="largest request head, its request line and headers "
        "[bytes]: the h11 parser refuses a larger one arriving in pieces (400, connection closed), the app one "
        "that came whole, or any with httptools (431)")
    http_parser: Literal["h11", "httptools"] = Field(
        "h11", description="the API's HTTP/1.1 parser: h11 bounds a request head to MAX_HEADER_BYTES as it "
        "arrives; httptools is faster but reads a head of any size before the app refuses it (behind a proxy "
        "that bounds heads)")
    header_timeout_s: float = Field(
        10.0, gt=0, description="a request's head must have arrived this long after the connection opened, or "
        "after the first byte of a later request, else the connection is closed [s]")
    body_timeout_s: float = Field(
        30.0, gt=0, description="a request's body must have arrived this long after its head, else 408 "
        "body_timeout and the connection closed [s]")
    keep_alive_timeout_s: int = Field(
        5, ge=1, description="an idle keep-alive connection is closed this long after its last response [s]")
    max_connections: int = Field(
        1000, ge=1, description="open connections (and requests in progress) each API process takes; more: 503. "
        "Bounds how many slow clients are held while HEADER_TIMEOUT_S and BODY_TIMEOUT_S run")
    max_simulation_cards: int = Field(400, ge=1, description="most cards one simulation job may make")
    simulate_timeout_s: int = Field(300, ge=10, description="RQ timeout of a simulation job [s]")
    max_queued_jobs: int = Field(
        100, ge=1, description="jobs each queue (train, invert, simulate) may hold waiting for a worker; more: 503 "
        "queue_full with Retry-After")
    queue_full_retry_after_s: int = Field(30, ge=1, description="the Retry-After of a 503 queue_full [s]")
    job_retries: int = Field(2, ge=0, le=10, description="retries of a job whose worker died")
    result_ttl_s: int = Field(7 * 24 * 3600, ge=60, description="how long finished job results are kept [s]")
    job_monitoring_interval_s: int = Field(5, ge=1, description="worker heartbeat while a job runs [s]")

    @field_validator("api_keys")
    @classmethod
    def _check_keys(cls, value: str) -> str:
        for pair in filter(None, (p.strip() for p in value.split(","))):
            key, _, role = pair.partition(":")
            if not key or role not in ROLES:
                raise ValueError(f"API_KEYS entries must be key:role with role in {ROLES}")
        return value

    @model_validator(mode="after")
    def _no_example_keys(self) -> "Settings":
        # a copied .env.example must not put a service on the network with keys everyone can read
        if not self.local_development and any(key.startswith(EXAMPLE_KEY_PREFIX) for key in self.key_roles):
            raise ValueError(f"API_KEYS holds the example keys of .env.example ({EXAMPLE_KEY_PREFIX}-*): set keys "
                             "of your own, or LOCAL_DEVELOPMENT=true on a development machine")
        return self

    @property
    def batch_body_bytes(self) -> int:
        """The largest body of POST /v1/cards:batch: room for MAX_BATCH_CARDS cards of 400 points,
        so that the two limits agree (a lower MAX_BATCH_CARDS lowers it, down to MAX_BODY_BYTES)."""
        return max(self.max_body_bytes, self.max_batch_cards * BATCH_CARD_BYTES)

    @cached_property
    def key_roles(self) -> dict[str, str]:
        """API key -> role (parsed once: every request looks its key up here)."""
        pairs = (p.strip().partition(":") for p in self.api_keys.split(",") if p.strip())
        return {key: role for key, _, role in pairs}


@lru_cache
def get_settings() -> Settings:
    return Settings()
