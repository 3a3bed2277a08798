"""Enqueueing slow work on RQ and reading jobs back by id.

The service names job functions by their import path (``worker.jobs.*``) and never imports the
worker: the two meet only in Redis. Job payloads, meta and results are JSON (``SERIALIZER``, the
workers' too), never pickles: whoever can write to Redis must not run code in the API or a worker.
"""

from __future__ import annotations

import uuid

from redis import Redis
from rq import Queue, Retry
from rq.exceptions import NoSuchJobError
from rq.job import Job
from rq.registry import StartedJobRegistry
from rq.serializers import JSONSerializer

from modelstore import without_paths

from .errors import ApiError, NotFound
from .settings import Settings
from .timestamps import iso_utc

QUEUES = ("train", "invert", "simulate")
#: Why the service stopped or cancelled a job (its well deleted), kept beside it as long as its
#: result would be (RESULT_TTL_S): RQ's own record of a stopped job says only that it was stopped
STOP_REASON = "rodpump:job:{}:stopped"
SERIALIZER = JSONSerializer  # every queue, registry and job fetch of the service; worker.main's too


def queue(redis: Redis, name: str) -> Queue:
    return Queue(name, connection=redis, serializer=SERIALIZER)


def job_by_id(redis: Redis, job_id: str) -> Job:
    """The job ``job_id`` read with the JSON serializer (NoSuchJobError if there is none)."""
    return Job.fetch(job_id, connection=redis, serializer=SERIALIZER)


def enqueue(redis: Redis, settings: Settings, queue_name: str, func: str, *args, kind: str, timeout: int,
            meta: dict | None = None, job_id: str | None = None) -> Job:
    """Enqueue ``func`` (an import path) with explicit timeout, retries on worker death, and the
    initial progress ``queued``, under ``job_id`` or a new one of 32 hex digits, as every id the
    service makes (RQ's own has dashes); 503 ``queue_full`` (with ``Retry-After``) while the queue
    already holds ``MAX_QUEUED_JOBS`` jobs waiting for a worker."""
    target = queue(redis, queue_name)
    waiting = target.count
    if waiting >= settings.max_queued_jobs:
        raise ApiError(503, "queue_full", f"the {queue_name} queue already holds {waiting} jobs waiting for a worker "
                       f"(MAX_QUEUED_JOBS {settings.max_queued_jobs}); retry later",
                       headers={"Retry-After": str(settings.queue_full_retry_after_s)})
    return target.enqueue(
        func, *args, job_timeout=timeout, result_ttl=settings.result_ttl_s, failure_ttl=settings.result_ttl_s,
        retry=Retry(max=settings.job_retries) if settings.job_retries else None,
        meta={"kind": kind, "progress": {"fraction": 0.0, "stage": "queued"}, **(meta or {})},
        description=kind, job_id=job_id or uuid.uuid4().hex,
    )


def fetch_job(redis: Redis, job_id: str) -> Job:
    try:
        job = job_by_id(redis, job_id)
    except NoSuchJobError:
        raise NotFound("job", job_id) from None
    if "kind" not in job.meta:  # not enqueued by the service (its meta unreadable as JSON, or none)
        raise NotFound("job", job_id)
    if job.get_status() == "started" and job.origin:
        # A worker may have died under it: let RQ retry or fail it once its heartbeat expired.
        StartedJobRegistry(job.origin, connection=redis, serializer=SERIALIZER).cleanup()
        job.refresh()
    return job


def _error(job: Job) -> dict:
    if "error" in job.meta:  # the worker's record (worker.jobs.reports_errors), paths already out
        error = job.meta["error"]
        return {**error, "message": without_paths(str(error.get("message", "")))}
    result = job.latest_result()
    text = (result.exc_string if result is not None else None) or ""
    last = text.strip().splitlines()[-1] if text.strip() else "job failed"
    kind, _, message = last.partition(": ")
    if "AbandonedJobError" in last:
        return {"type": "AbandonedJobError", "message": "the worker running this job died; no retries left"}
    return {"type": kind if message else "JobFailed", "message": without_paths(message or last)}


def describe_job(job: Job) -> dict:
    """The job as ``GET /v1/jobs/{id}`` shows it. A job the service stopped is ``stopped``
    whether it was running (RQ: stopped) or still queued (RQ: canceled), and so is its progress's
    stage; a job that has not ended has no end time (a retried job keeps its last attempt's)."""
    status = job.get_status(refresh=False)
    status = status.value if hasattr(status, "value") else str(status)
    if status == "canceled":
        status = "stopped"
    progress = job.meta.get("progress", {"fraction": 0.0, "stage": status})
    if status == "stopped":
        progress = {**progress, "stage": "stopped"}
    body = {
        "job_id": job.id,
        "kind": job.meta.get("kind"),
        "queue": job.origin,
        "status": status,
        "progress": progress,
        "enqueued_at": iso_utc(job.enqueued_at),
        "started_at": iso_utc(job.started_at),
        "ended_at": iso_utc(job.ended_at) if status in ("finished", "failed", "stopped") else None,
        "retries_left": job.retries_left,
        "result": None,
        "error": None,
    }
    if status == "finished":
        body["result"] = job.return_value()
    elif status == "failed":
        body["error"] = _error(job)
    elif status == "stopped":
        reason = job.connection.get(STOP_REASON.format(job.id))
        body["error"] = {"type": "JobStopped", "message": reason.decode() if reason else f"the job was {status}"}
    return body


def record_stop(redis: Redis, job_id: str, reason: str, ttl: int) -> None:
    """Say why the service stops or cancels job ``job_id``, for its status to tell
    (:func:`describe_job`), for ``ttl`` [s]."""
    redis.set(STOP_REASON.format(job_id), reason, ex=ttl)
