"""Micro-batching of single-card diagnoses.

Cards posted one per request by many SCADA clients at once are gathered for at most
``max_wait`` seconds (or ``max_batch`` cards) and diagnosed together: one feature matrix and one
ONNX call per well, one Redis round trip for the lot. Per card, numpy's per-call overhead on tiny
arrays is what dominates; batching spreads it. A lone card waits ``max_wait`` at most.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Callable

log = logging.getLogger("rodpump.service")


class CardBatcher:
    def __init__(self, handle: Callable[[list], list], max_batch: int = 64, max_wait: float = 0.001):
        self.handle = handle  # items [(well_id, card, started, received)] -> results or exceptions
        self.max_batch = max_batch
        self.max_wait = max_wait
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
        await self.queue.put((item, future))
        result = await future
        if isinstance(result, Exception):
            raise result
        return result

    async def _run(self) -> None:
        while True:
            batch = [await self.queue.get()]
            deadline = asyncio.get_running_loop().time() + self.max_wait
            while len(batch) < self.max_batch:
                timeout = deadline - asyncio.get_running_loop().time()
                if timeout <= 0:
                    break
                try:
                    batch.append(await asyncio.wait_for(self.queue.get(), timeout))
                except asyncio.TimeoutError:
                    break
            try:
                results = self.handle([item for item, _ in batch])
            except Exception as exc:  # e.g. Redis down: every card of the batch gets the error
                results = [exc] * len(batch)
            for (_, future), result in zip(batch, results):
                if not future.done():
                    future.set_result(result)
