"""Micro-batching of single-card diagnoses.

Cards posted one per request by many SCADA clients at once are diagnosed together, whatever
their wells: one feature matrix per feature set, one ONNX call per model, one or two Redis
round trips for the lot (the wells not cached and the re-posted card ids, then the records).
Per card, numpy's per-call overhead on tiny arrays is what dominates; batching spreads it.

The batch is whatever is ready when the batcher runs ("natural" batching, as in a database's
group commit): while one batch is diagnosed, the event loop cannot run, so the requests that
arrive meanwhile wait in their sockets; the next loop iteration parses them all and they form
the next batch. A lone card waits for nothing, and under load the batches grow by themselves.
A timed wait would not help: the requests it waits for need the very loop it holds.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Callable

log = logging.getLogger("rodpump.service")


class CardBatcher:
    def __init__(self, handle: Callable[[list], list], max_batch: int = 64):
        self.handle = handle  # items [(well_id, card, started, received)] -> results or exceptions
        self.max_batch = max_batch
        self.queue: asyncio.Queue | None = None
        self.task: asyncio.Task | None = None

    def start(self) -> None:
        self.queue = asyncio.Queue()
        self.task = asyncio.get_running_loop().create_task(self._run())

    async def stop(self) -> None:
        if self.task is not None:
            self.task.cancel()
            try:
                await self.task
            except asyncio.CancelledError:
                pass

    async def submit(self, item) -> dict:
        future = asyncio.get_running_loop().create_future()
        self.queue.put_nowait((item, future))
        result = await future
        if isinstance(result, Exception):
            raise result
        return result

    async def _run(self) -> None:
        while True:
            batch = [await self.queue.get()]
            # one more loop iteration: requests parsed in the same iteration as the first join
            await asyncio.sleep(0)
            while len(batch) < self.max_batch and not self.queue.empty():
                batch.append(self.queue.get_nowait())
            try:
                results = self.handle([item for item, _ in batch])
            except Exception as exc:  # e.g. Redis down: every card of the batch gets the error
                results = [exc] * len(batch)
            for (_, future), result in zip(batch, results):
                if not future.done():
                    future.set_result(result)
