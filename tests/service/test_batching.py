"""The intake's micro-batcher on a real event loop: concurrent cards form one batch, a lone card
waits for nothing, and a failing batch fails each of its cards."""

import asyncio

from service.batching import CardBatcher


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

        def counted(*args, **kwargs):
            timers.append(args)
            return call_at(*args, **kwargs)

        loop.call_at = counted  # a timed batching window would need timers
        batcher = CardBatcher(handle)
        batcher.start()
        for i in range(5):
            assert await batcher.submit(i) == i
        await batcher.stop()

    run(scenario())
    assert batches == [1] * 5 and timers == []


def outcomes_of(handle, count: int) -> list:
    """What ``count`` concurrent submissions to a batcher with ``handle`` get back."""

    async def scenario():
        batcher = CardBatcher(handle)
        batcher.start()
        outcomes = await asyncio.gather(*(batcher.submit(i) for i in range(count)), return_exceptions=True)
        await batcher.stop()
        return outcomes

    return run(scenario())


def test_an_error_reaches_every_card_of_its_batch():
    def handle(items):
        raise ConnectionError("redis down")

    outcomes = outcomes_of(handle, 3)
    assert all(isinstance(o, ConnectionError) for o in outcomes)


def test_per_card_errors_stay_with_their_card():
    def handle(items):
        return [ValueError(f"card {i}") if i == 1 else i for i in items]

    outcomes = outcomes_of(handle, 3)
    assert outcomes[0] == 0 and outcomes[2] == 2 and str(outcomes[1]) == "card 1"
