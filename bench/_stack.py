"""Benchmark helper: ``rodpump serve``'s own stack (a Redis of its own, RQ workers, the API
under uvicorn) on free ports in a temporary directory, torn down afterwards."""

from __future__ import annotations

import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cli.serve import Stack, free_port  # noqa: E402


@contextmanager
def running_stack(workers: int = 0, api_cpu: int | None = None, model_dir: Path | None = None,
                  api_keys: str | None = None, fleet_model_dir: Path | None = None):
    """Yield the started :class:`cli.serve.Stack` (its ``url``, and its children's ``env`` with
    the ``REDIS_URL`` it chose). ``api_cpu`` pins the API process to one core; ``model_dir``: the
    model store (default: a temporary one); ``api_keys``: the API's ``API_KEYS``
    (``key:role,...``; default none: an open API); ``fleet_model_dir``: the fleet models' store
    (default: the settings', the shipped models/)."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        served = Stack("127.0.0.1", free_port(), workers, tmp / "var", api_cpu=api_cpu)
        for name in ("REDIS_URL", "API_KEYS"):  # its own Redis, no keys
            served.env.pop(name, None)
        served.env["MODEL_DIR"] = str(model_dir or tmp / "models")
        if api_keys:
            served.env["API_KEYS"] = api_keys
        if fleet_model_dir:
            served.env["FLEET_MODEL_DIR"] = str(fleet_model_dir)
        try:
            served.start()
            yield served
        finally:
            served.stop()


@contextmanager
def stack(workers: int = 0, api_cpu: int | None = None, model_dir: Path | None = None, api_keys: str | None = None,
          fleet_model_dir: Path | None = None):
    """Yield the API's base URL of :func:`running_stack`."""
    with running_stack(workers, api_cpu, model_dir, api_keys, fleet_model_dir) as served:
        yield served.url


def wait_for_job(http, job_id: str, timeout_s: float = 1800.0) -> dict:
    """Poll ``GET /v1/jobs/{job_id}`` through ``http`` (an httpx.Client on the API) until the job
    ends (finished, failed, stopped, canceled) or ``timeout_s`` [s] passes; its last state."""
    started = time.monotonic()
    while True:
        job = http.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in ("finished", "failed", "stopped", "canceled") or time.monotonic() - started > timeout_s:
            return job
        time.sleep(0.25)
