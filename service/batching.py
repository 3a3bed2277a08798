"""Micro-batching of single-card diagnoses.

Cards posted one per request by many SCADA clients at once are diagnosed together, whatever
their wells: one feature matrix per feature set, one ONNX call per model, one or two Redis
round trips for the lot (the wells not cached and the re-posted card ids, then the records).
Per card, numpy's per-call overhead on tiny arrays is what dominates; batching spreads it.

The batch is whatever is ready when the batcher runs ("natural" batching, as in a database's
group commit): a lone card waits for nothing, and the requests that arrive while one batch is
diagnosed form the next, so under load the batches grow by themselves. Batches run on threads of
their own, never on the event loop: their Redis round trips are synchronous, and a Redis that
stalls (up to the client's socket timeout) must not stall every route with it, ``/healthz``
included. ``in_flight`` batches run at once (two by default): while one waits on its Redis round
trips, the next is checked and diagnosed, rather than the process waiting idle (the diagnosis
holds the GIL, the round trips do not). Two batches may hold the same ``card_id``: the store's
write decides which is first, as it does between API processes. A card not answered within
``timeout_s`` gets a 503.
"""

from __future__ import annotations

import asyncio
import logging
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

import redis.exceptions

from .errors import ApiError

log = logging.getLogger("rodpump.service")


def isolating_failures(handle: Callable[[list], list], items: list) -> list:
    """``handle(items)``, where an unexpected exception fails only the card that raised it: the
    batch is diagnosed again in halves, down to that one card (about 2 log2(n) more calls, on
    ever smaller batches), which gets a 500 ``internal_error``; the others get their answers.
    Redis's errors and ApiErrors raised for the whole batch stay the whole batch's: Redis down,
    diagnosing again would only wait on it again. (A card without a ``card_id`` that failed after
    it was stored would be stored twice: nothing after the store is known to fail.)"""
    try:
        return handle(items)
    except (redis.exceptions.RedisError, ApiError):
        raise
    except Exception:
        if len(items) == 1:
            log.exception("diagnosing one card failed unexpectedly")
            return [ApiError(500, "internal_error", "internal error diagnosing this card; it has been logged")]
        half = len(items) // 2
        return isolating_failures(handle, items[:half]) + isolating_failures(handle, items[half:])


class CardBatcher:
    def __init__(self, handle: Callable[[list], list], max_batch: int = 64, timeout_s: float = 10.0,
                 in_flight: int = 2):
        if in_flight < 1:
            raise ValueError("in_flight must be at least 1")
        self.handle = handle  # items [(well_id, card, started, received)] -> results or exceptions
        self.max_batch = max_batch
        self.timeout_s = timeout_s
        self.in_flight = in_flight
        self.queue: asyncio.Queue | None = None
        self.task: asyncio.Task | None = None
        self.executor: ThreadPoolExecutor | None = None
        self.slots: asyncio.Semaphore | None = None
        self.running: set[asyncio.Task] = set()

    def start(self) -> None:
        self.queue = asyncio.Queue()
        self.slots = asyncio.Semaphore(self.in_flight)
        self.executor = ThreadPoolExecutor(max_workers=self.in_flight, thread_name_prefix="card-batches")
        self.task = asyncio.get_running_loop().create_task(self._run())

    async def stop(self) -> None:
        for task in [self.task, *self.running]:
            if task is not None:
                task.cancel()
                try:
                    await task
                except asyncio.CancelledError:
                    pass
        if self.executor is not None:
            self.executor.shutdown(wait=False, cancel_futures=True)

    async def submit(self, item) -> dict:
        future = asyncio.get_running_loop().create_future()
        self.queue.put_nowait((item, future))
        try:
            result = await asyncio.wait_for(future, self.timeout_s)  # cancels the future: the batcher skips it
        except asyncio.TimeoutError:
            raise ApiError(503, "intake_timeout", f"the card was not diagnosed within {self.timeout_s:g} s "
                           "(the store may be slow); retry with the same card_id") from None
        if isinstance(result, Exception):
            raise result
        return result

    async def _run(self) -> None:
        while True:
            # a free slot first: the cards that arrive while every slot is busy form the next batch
            await self.slots.acquire()
            try:
                batch = [await self.queue.get()]
                # one more loop iteration: requests parsed in the same iteration as the first join
                await asyncio.sleep(0)
                while len(batch) < self.max_batch and not self.queue.empty():
                    batch.append(self.queue.get_nowait())
            except BaseException:
                self.slots.release()
                raise
            task = asyncio.get_running_loop().create_task(self._diagnose(batch))
            self.running.add(task)
            task.add_done_callback(self.running.discard)

    async def _diagnose(self, batch: list) -> None:
        try:
            batch = [(item, future) for item, future in batch if not future.done()]  # not timed out waiting
            if not batch:
                return
            try:
                results = await asyncio.get_running_loop().run_in_executor(
                    self.executor, isolating_failures, self.handle, [item for item, _ in batch])
            except Exception as exc:  # e.g. Redis down: every card of the batch gets the error
                results = [exc] * len(batch)
            for (_, future), result in zip(batch, results):
                if not future.done():
                    future.set_result(result)
        finally:
            self.slots.release()
