"""Each well's card and diagnosis history in Redis.

A card is one key ``rodpump:card:<well>:<card_id>`` (JSON via orjson: a card's 400 numbers cost 10x less than with json; written with NX so a re-posted
card_id keeps its first diagnosis); ``rodpump:cards:<well>`` is a sorted set of card ids by
measurement time. The history keeps the newest ``limit`` cards per well.
"""

from __future__ import annotations

import orjson
from redis import Redis

from .store import PREFIX


def card_key(well_id: str, card_id: str) -> str:
    return f"{PREFIX}:card:{well_id}:{card_id}"


def index_key(well_id: str) -> str:
    return f"{PREFIX}:cards:{well_id}"


def existing(redis: Redis, cards: list[tuple[str, str]]) -> dict[tuple[str, str], dict]:
    """The stored records of those ``cards`` (well id, card id) that exist, in one round trip."""
    return existing_from(cards, redis.mget([card_key(w, c) for w, c in cards]) if cards else [])


def queue_existing(pipe, cards: list[tuple[str, str]]) -> None:
    """Queue :func:`existing`'s read on a pipeline (nothing for no cards); :func:`existing_from`
    reads its reply."""
    if cards:
        pipe.mget([card_key(w, c) for w, c in cards])


def existing_from(cards: list[tuple[str, str]], values: list) -> dict[tuple[str, str], dict]:
    return {card: orjson.loads(v) for card, v in zip(cards, values) if v is not None}


def save(redis: Redis, records: list[dict], limit: int) -> list[bool]:
    """Store records (each with well_id, card_id, measured_at epoch); returns, per record,
    whether it was new. One round trip for the lot, then trimming of each well's history.
    One MULTI/EXEC: the records and their history entries are kept together or not at all (a
    full Redis refuses the lot, rather than leaving records no history lists)."""
    by_well: dict[str, dict[str, float]] = {}
    with redis.pipeline(transaction=True) as pipe:
        for r in records:
            # SET key value NX, the command as is: redis-py's keyword handling costs more than Redis does
            pipe.execute_command("SET", card_key(r["well_id"], r["card_id"]),
                                 orjson.dumps(r, option=orjson.OPT_SERIALIZE_NUMPY), "NX")
            # the first of a card_id posted twice keeps its place, as SET NX keeps its record
            by_well.setdefault(r["well_id"], {}).setdefault(r["card_id"], r["measured_at_epoch"])
        for well_id, scores in by_well.items():  # NX: a re-posted card keeps its place
            pipe.zadd(index_key(well_id), scores, nx=True)
            pipe.zcard(index_key(well_id))
        outcome = pipe.execute()
    created = [bool(new) for new in outcome[:len(records)]]
    for well_id, count in zip(by_well, outcome[len(records) + 1::2]):
        if count > limit + max(1, limit // 50):  # trim in steps, not on every card
            _trim(redis, well_id, count, limit)
    return created


def _trim(redis: Redis, well_id: str, count: int, limit: int) -> None:
    old = [c.decode() for c in redis.zrange(index_key(well_id), 0, count - limit - 1)]
    with redis.pipeline(transaction=True) as pipe:
        pipe.zrem(index_key(well_id), *old)
        pipe.delete(*[card_key(well_id, c) for c in old])
        pipe.execute()


def get(redis: Redis, well_id: str, card_id: str) -> dict | None:
    value = redis.get(card_key(well_id, card_id))
    return None if value is None else orjson.loads(value)


def page(redis: Redis, well_id: str, offset: int, limit: int) -> tuple[list[dict], int]:
    """Newest first."""
    ids = [c.decode() for c in redis.zrevrange(index_key(well_id), offset, offset + limit - 1)]
    records = existing(redis, [(well_id, c) for c in ids])
    return [records[well_id, c] for c in ids if (well_id, c) in records], redis.zcard(index_key(well_id))


def update(redis: Redis, well_id: str, card_id: str, changes: dict) -> None:
    """Merge ``changes`` into a stored card (e.g. its production result)."""
    key = card_key(well_id, card_id)
    with redis.pipeline(transaction=True) as pipe:
        pipe.watch(key)
        value = pipe.get(key)
        if value is None:
            return
        record = {**orjson.loads(value), **changes}
        pipe.multi()
        pipe.set(key, orjson.dumps(record, option=orjson.OPT_SERIALIZE_NUMPY))
        pipe.execute()
