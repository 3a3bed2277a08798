"""Benchmark helper: a real stack (own Redis, API under uvicorn, optional RQ workers) on free
ports, torn down afterwards."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cli.serve import free_port, kill_tree, start_redis  # noqa: E402


@contextmanager
def stack(workers: int = 0, api_cpu: int | None = None):
    """Yield the API's base URL. ``api_cpu`` pins the API process to one core (taskset)."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        port = free_port()
        redis = start_redis(tmp / "var", port)
        env = dict(os.environ, REDIS_URL=f"redis://127.0.0.1:{port}/0", MODEL_DIR=str(tmp / "models"))
        env.pop("API_KEYS", None)
        processes = []
        api_port = free_port()
        command = [sys.executable, "-m", "uvicorn", "service.asgi:app", "--host", "127.0.0.1", "--port",
                   str(api_port), "--no-access-log", "--log-level", "warning"]
        if api_cpu is not None:
            command = ["taskset", "-c", str(api_cpu), *command]
        processes.append(subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                                          stderr=(tmp / "api.log").open("wb")))
        for _ in range(workers):
            processes.append(subprocess.Popen([sys.executable, "-m", "cli", "worker"], cwd=ROOT, env=env,
                                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        url = f"http://127.0.0.1:{api_port}"
        try:
            deadline = time.monotonic() + 30
            while True:
                try:
                    if httpx.get(url + "/readyz", timeout=0.5).status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                if time.monotonic() > deadline:
                    raise RuntimeError((tmp / "api.log").read_text())
                time.sleep(0.2)
            yield url
        finally:
            for p in processes:
                p.terminate()
            for p in processes:
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    kill_tree(p.pid)
            redis.terminate()
            redis.wait(timeout=5)
