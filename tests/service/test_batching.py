"""The intake's micro-batcher on a real event loop: concurrent cards form one batch, a lone card
waits for nothing, a failing batch fails each of its cards, an unexpected failure only its own;
batches run off the event loop, and a card waits a bounded time."""

import asyncio
import threading
import time

import redis.exceptions

from service.batching import CardBatcher, isolating_failures
from service.errors import ApiError


def run(coroutine):
    return asyncio.run(coroutine)


def test_concurrent_submissions_are_diagnosed_together():
    batches = []

    def handle(items):
        batches.append(list(items))
        return [{"card": item} for item in items]

    async def scenario():
        batcher = CardBatcher(handle, max_batch=8)
        batcher.start()
        results = await asyncio.gather(*(batcher.submit(i) for i in range(20)))
        await batcher.stop()
        return results

    results = run(scenario())
    assert results == [{"card": i} for i in range(20)]  # each caller gets its own answer
    assert [len(b) for b in batches] == [8, 8, 4]  # at most max_batch, in arrival order
    assert [i for b in batches for i in b] == list(range(20))


def test_a_lone_card_is_not_held_back():
    batches = []

    def handle(items):
        batches.append(len(items))
        return items

    timers = []

    async def scenario():
        loop = asyncio.get_running_loop()
        call_at = loop.call_at

        def counted(when, *args, **kwargs):
            timers.append(when - loop.time())
            return call_at(when, *args, **kwargs)

        loop.call_at = counted  # a timed batching window would need timers
        batcher = CardBatcher(handle, timeout_s=30)
        batcher.start()
        for i in range(5):
            assert await batcher.submit(i) == i
        await batcher.stop()

    run(scenario())
    assert batches == [1] * 5 and all(delay > 29 for delay in timers)  # each card's own deadline alone


def outcomes_of(handle, count: int) -> list:
    """What ``count`` concurrent submissions to a batcher with ``handle`` get back."""

    async def scenario():
        batcher = CardBatcher(handle)
        batcher.start()
        outcomes = await asyncio.gather(*(batcher.submit(i) for i in range(count)), return_exceptions=True)
        await batcher.stop()
        return outcomes

    return run(scenario())


def test_a_redis_error_reaches_every_card_of_its_batch():
    calls = []

    def handle(items):
        calls.append(len(items))
        raise redis.exceptions.ConnectionError("redis down")

    outcomes = outcomes_of(handle, 3)
    assert all(isinstance(o, redis.exceptions.ConnectionError) for o in outcomes)
    assert calls == [3]  # not tried again card by card: each would wait on Redis again


def test_an_unexpected_exception_fails_only_its_own_card():
    calls = []

    def handle(items):
        calls.append(len(items))
        if 5 in items:
            raise ZeroDivisionError("a bug that one card's numbers reach")
        return [{"card": item} for item in items]

    outcomes = outcomes_of(handle, 12)
    assert [o for i, o in enumerate(outcomes) if i != 5] == [{"card": i} for i in range(12) if i != 5]
    assert isinstance(outcomes[5], ApiError) and (outcomes[5].status, outcomes[5].code) == (500, "internal_error")
    assert sum(calls) <= 12 * 3  # halving, not every card again and again
    assert isolating_failures(handle, [5])[0].code == "internal_error"


def test_batches_run_off_the_event_loop_and_a_card_waits_a_bounded_time():
    """A handler stuck in a synchronous call (Redis stalled) holds its own thread, not the loop:
    the loop keeps answering, and the stuck card gets its 503 after ``timeout_s``."""
    release = threading.Event()

    def handle(items):
        release.wait(5)  # a synchronous Redis round trip that does not come back
        return items

    async def scenario():
        batcher = CardBatcher(handle, timeout_s=0.5)
        batcher.start()
        stuck = asyncio.ensure_future(batcher.submit(1))
        lags = []
        for _ in range(10):  # the loop's own pace while the batch is stuck
            before = time.perf_counter()
            await asyncio.sleep(0.02)
            lags.append(time.perf_counter() - before - 0.02)
        started = time.perf_counter()
        try:
            await stuck
        except ApiError as exc:
            outcome = exc
        waited = time.perf_counter() - started
        release.set()
        await batcher.stop()
        return lags, outcome, waited

    lags, outcome, waited = run(scenario())
    assert max(lags) < 0.1, lags
    assert (outcome.status, outcome.code) == (503, "intake_timeout") and waited < 1.0


def test_per_card_errors_stay_with_their_card():
    def handle(items):
        return [ValueError(f"card {i}") if i == 1 else i for i in items]

    outcomes = outcomes_of(handle, 3)
    assert outcomes[0] == 0 and outcomes[2] == 2 and str(outcomes[1]) == "card 1"


def test_a_batch_waiting_on_the_store_does_not_hold_the_next_one():
    """With two batches in flight, a batch whose handler is blocked (on Redis, say) leaves the
    next batch to be diagnosed meanwhile; with one, the next waits for it."""
    def scenario(in_flight: int) -> list:
        release, done = threading.Event(), []

        def handle(items):
            if "slow" in items:
                release.wait(5)
            done.extend(items)
            return list(items)

        async def go():
            batcher = CardBatcher(handle, in_flight=in_flight)
            batcher.start()
            slow = asyncio.ensure_future(batcher.submit("slow"))
            await asyncio.sleep(0.05)  # the slow batch has started
            fast = asyncio.ensure_future(batcher.submit("fast"))
            await asyncio.sleep(0.3)
            seen = list(done)
            release.set()
            assert await asyncio.gather(slow, fast) == ["slow", "fast"]
            await batcher.stop()
            return seen

        return run(go())

    assert scenario(2) == ["fast"]
    assert scenario(1) == []
