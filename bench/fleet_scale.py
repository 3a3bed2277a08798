"""The service at fleet scale (issue 14, item 7): one API process (pinned to one core) with
``--wells`` registered wells (10,000), of which ``--with-models`` (1,000) have a model of their
own: copies of one model trained through the queue, activated in the store as a training would.
The rest are answered by the fleet model. Then cards for random wells are posted at concurrency 16
for ``--seconds``, each with a card_id of its own and a scada key, as SCADA posts them. With far
more models than ``MODEL_SESSIONS`` (512), the sessions' LRU keeps loading and dropping models
all along.

- ``cold_model_load_p99_ms``: the p99 latency of the first card of wells whose model is not
  loaded, posted one at a time (each loads its model's ONNX session);
- ``api_rss_mb``: the API process's resident memory after the load;
- ``single_well_cards_per_second``: the same load on one well, in the same run, as the baseline
  of the rate (the target: within half of it);
- ``training_wells_per_hour``: wells trained through the queue by the stack's two workers,
  ``--trainings`` of them at once.

    .venv/bin/python bench/fleet_scale.py [--wells 10000] [--with-models 1000] [--seconds 20]

Prints one JSON object as its last line.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import secrets
import statistics
import tempfile
import time
from pathlib import Path

import httpx
from redis import Redis

from _stack import ROOT, running_stack, wait_for_job
from diagnose import cards, load, scada_posts, summary

from modelstore import ModelStore, well_digest  # noqa: E402
from rodpump.wells import well_from_dict, well_to_dict  # noqa: E402
from service.settings import Settings  # noqa: E402


async def register(url: str, well_ids: list[str], body: dict, key: str, concurrency: int = 16) -> None:
    """PUT every well, ``concurrency`` at a time."""
    queue = list(well_ids)

    async def client():
        async with httpx.AsyncClient(base_url=url, headers={"X-API-Key": key}, timeout=60) as http:
            while queue:
                well_id = queue.pop()
                (await http.put(f"/v1/wells/{well_id}", json=body)).raise_for_status()

    await asyncio.gather(*(client() for _ in range(concurrency)))


def random_well_cards(wells: list[str], seed: int = 1):
    """A path function for :func:`diagnose.scada_posts`: the cards route of a random well."""
    rng = random.Random(seed)
    return lambda: f"/v1/wells/{rng.choice(wells)}/cards"


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return round(int(line.split()[1]) / 1024, 1)
    return float("nan")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--wells", type=int, default=10_000)
    parser.add_argument("--with-models", type=int, default=1_000)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--trainings", type=int, default=4, help="wells trained at once for the training rate")
    parser.add_argument("--cold", type=int, default=200, help="first cards of wells whose model is not loaded")
    args = parser.parse_args()
    well_data = json.loads((ROOT / "examples" / "wells" / "seed_well_01.json").read_text())
    well = well_from_dict(well_data)
    bodies = cards(well)
    scada, admin = f"bench-scada-{secrets.token_hex(8)}", f"bench-admin-{secrets.token_hex(8)}"
    cpus = sorted(os.sched_getaffinity(0))
    api_cpu, load_cpu = (cpus[0], cpus[1]) if len(cpus) > 1 else (None, None)
    well_ids = [f"w{i:05d}" for i in range(args.wells)]
    with tempfile.TemporaryDirectory() as models, running_stack(
            workers=2, api_cpu=api_cpu, model_dir=Path(models), api_keys=f"{scada}:scada,{admin}:admin") as served:
        url = served.url
        host, port = url.split("//")[1].split(":")
        api_pid = next(c.process.pid for c in served.children if c.name == "the API")
        with httpx.Client(base_url=url, timeout=120, headers={"X-API-Key": admin}) as http:
            started = time.monotonic()
            asyncio.run(register(url, well_ids, well_data, admin))
            register_s = time.monotonic() - started
            # the training rate: --trainings wells at once on the stack's two workers
            started = time.monotonic()
            jobs = [http.post(f"/v1/wells/{w}/models", json={}).json()["job_id"] for w in well_ids[:args.trainings]]
            finished = [wait_for_job(http, j) for j in jobs]
            training_s = time.monotonic() - started
            assert all(j["status"] == "finished" for j in finished), finished
            # copies of the first well's model for the others with a model, as its training stored it
            store = ModelStore(models)
            trained = store.load(well_ids[0], http.get(f"/v1/wells/{well_ids[0]}/models").json()["active"])
            onnx = trained.onnx_path.read_bytes()
            digest = well_digest(well_to_dict(well))
            for well_id in well_ids[args.trainings:args.with_models]:
                copy = store.write_version(well_id, onnx, {**trained.meta, "well_id": well_id, "well_digest": digest})
                store.activate(well_id, copy.version)
        if load_cpu is not None:
            os.sched_setaffinity(0, {load_cpu})
        modelled = well_ids[:args.with_models]
        # cold loads: the first card of wells whose session is not loaded, one at a time
        cold = []
        with httpx.Client(base_url=url, timeout=60, headers={"X-API-Key": scada}) as http:
            for k, well_id in enumerate(modelled[-args.cold:]):
                start = time.perf_counter()
                http.post(f"/v1/wells/{well_id}/cards", json=bodies[k % len(bodies)] | {"card_id": f"cold-{k}"}
                          ).raise_for_status()
                cold.append(time.perf_counter() - start)
        cold.sort()
        # the fleet-scale load, then the one-well baseline of the same run
        asyncio.run(load(host, int(port), scada_posts(random_well_cards(well_ids), bodies, host, scada, "warm"), 2.0))
        latencies, errors = asyncio.run(load(host, int(port), scada_posts(random_well_cards(well_ids), bodies, host,
                                                                          scada, "fleet"), args.seconds))
        fleet = summary(latencies, args.seconds, errors)
        rss = rss_mb(api_pid)
        single_latencies, single_errors = asyncio.run(load(host, int(port), scada_posts(
            f"/v1/wells/{well_ids[0]}/cards", bodies, host, scada, "single"), args.seconds))
        single = summary(single_latencies, args.seconds, single_errors)
        info = Redis.from_url(served.env["REDIS_URL"]).info("memory")
    print(json.dumps({
        "wells": args.wells,
        "wells_with_models": args.with_models,
        "api_rss_mb": rss,
        "cold_model_load_p99_ms": round(1e3 * cold[int(0.99 * (len(cold) - 1))], 2),
        "cold_model_load_p50_ms": round(1e3 * statistics.median(cold), 2),
        "cards_per_second": fleet["per_second"],
        "p99_ms": fleet["p99_ms"],
        "p50_ms": fleet["p50_ms"],
        "errors": fleet["errors"] + single_errors,
        "single_well_cards_per_second": single["per_second"],
        "rate_share_of_single_well": round(fleet["per_second"] / single["per_second"], 3),
        "redis_used_memory_mb": round(info["used_memory"] / 2**20, 1),
        "register_seconds": round(register_s, 1),
        "training_wells_per_hour": round(3600 * args.trainings / training_s, 1),
        "training_seconds": round(training_s, 1),
        "model_sessions": Settings(_env_file=None).model_sessions,  # as the stack's API reads it (environment)
        "api_cpu": api_cpu,
        "load_cpu": load_cpu,
    }))


if __name__ == "__main__":
    main()
