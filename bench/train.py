"""Training wall time: one training job for the seed's well 1# through the real queue (own
Redis, one RQ worker, the API over HTTP), from POST /v1/wells/{id}/models to the job finished.
Prints one JSON object as its last line.

    .venv/bin/python bench/train.py
"""

from __future__ import annotations

import json
import time

import httpx

from _stack import ROOT, stack


def main() -> None:
    well = json.loads((ROOT / "examples" / "wells" / "seed_well_01.json").read_text())
    with stack(workers=1) as url, httpx.Client(base_url=url, timeout=30) as http:
        http.put("/v1/wells/bench-1", json=well).raise_for_status()
        started = time.perf_counter()
        job_id = http.post("/v1/wells/bench-1/models", json={}).json()["job_id"]
        stages = {}
        while True:
            job = http.get(f"/v1/jobs/{job_id}").json()
            stages.setdefault(job["progress"]["stage"], round(time.perf_counter() - started, 2))
            if job["status"] in ("finished", "failed"):
                break
            time.sleep(0.1)
        seconds = time.perf_counter() - started
    result = job.get("result") or {}
    print(json.dumps({
        "seconds": round(seconds, 2),
        "status": job["status"],
        "stage_started_at_s": stages,
        "model": f"{result.get('classifier')}/{result.get('feature_set')}",
        "validation_accuracy": result.get("validation_accuracy"),
        "target_seconds": 60,
    }))


if __name__ == "__main__":
    main()
