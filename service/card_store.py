"""Each well's card and diagnosis history in Redis.

A card is one key ``rodpump:card:<well>:<card_id>``, written only where it is not yet (MSETNX,
SET NX) so a re-posted card_id keeps its first diagnosis; ``rodpump:cards:<well>`` is a sorted set
of card ids by measurement time.
The history keeps the newest ``limit`` cards per well, trimmed a tenth of ``limit`` at a time (so
between trims it holds up to 10 % more): each trim is two round trips, rarer trims cost less.

A record's value is its JSON (orjson), a newline, then its card's samples as little-endian int32
counts of 10 um of position and 0.01 N of load (the resolution a record keeps): about half the
bytes of the numbers as JSON text, and a tenth of the time to write. A card whose counts do not
fit int32 keeps its numbers in the JSON, as records written before this format did; both read the
same.
"""

from __future__ import annotations

import numpy as np
import orjson
from redis import Redis

from .store import PREFIX, well_key


def card_key(well_id: str, card_id: str) -> str:
    return f"{PREFIX}:card:{well_id}:{card_id}"


def index_key(well_id: str) -> str:
    return f"{PREFIX}:cards:{well_id}"


POSITION_COUNTS_PER_M = 1e5  # a stored card's position resolution: 10 um
LOAD_COUNTS_PER_N = 1e2  # and its load's: 0.01 N
_INT32 = 2**31 - 1


def encode(record: dict) -> bytes:
    """A record as stored: its card's position_m [m] and load_n [N] as int32 counts after the JSON
    (the card's other entries, such as time_s [s], stay in the JSON)."""
    return encode_records([record])[0]


def encode_records(records: list[dict]) -> list[bytes]:
    """:func:`encode` of many records, the samples of all their cards converted in one pass (per
    card, those numpy calls cost more than the conversion itself)."""
    carded = [k for k, r in enumerate(records) if r.get("card") is not None]
    out = [orjson.dumps(r, option=orjson.OPT_SERIALIZE_NUMPY) if r.get("card") is None else b"" for r in records]
    if not carded:
        return out
    # each card's positions then its loads, end to end, with the factor of each sample
    series = [np.asarray(records[k]["card"][name], dtype=float) for k in carded for name in ("position_m", "load_n")]
    sizes = np.array([s.size for s in series])
    factors = np.tile([POSITION_COUNTS_PER_M, LOAD_COUNTS_PER_N], len(carded))
    counts = np.rint(np.concatenate(series) * np.repeat(factors, sizes))
    ends = np.cumsum(sizes)
    starts = ends - sizes
    # NaN never reaches here (the checks refuse it); a batch beyond int32 is rare: then card by card
    whole_batch_fits = not counts.size or np.abs(counts).max() <= _INT32
    samples = (counts if whole_batch_fits else np.clip(counts, -_INT32, _INT32)).astype("<i4").tobytes()
    for j, k in enumerate(carded):
        card = records[k]["card"]
        rest = {name: v for name, v in card.items() if name not in ("position_m", "load_n")}
        points = int(sizes[2 * j])
        span = slice(starts[2 * j], ends[2 * j + 1])
        if whole_batch_fits or not counts[span].size or np.abs(counts[span]).max() <= _INT32:
            head = orjson.dumps({**records[k], "card": {"points": points} | rest}, option=orjson.OPT_SERIALIZE_NUMPY)
            out[k] = head + b"\n" + samples[4 * span.start:4 * span.stop]
        else:
            numbers = {"position_m": counts[starts[2 * j]:ends[2 * j]] / POSITION_COUNTS_PER_M,
                       "load_n": counts[starts[2 * j + 1]:ends[2 * j + 1]] / LOAD_COUNTS_PER_N}
            out[k] = orjson.dumps({**records[k], "card": numbers | rest}, option=orjson.OPT_SERIALIZE_NUMPY)
    return out


def decode(value: bytes) -> dict:
    """:func:`encode`'s record, its card's numbers as lists (as stored: 10 um, 0.01 N)."""
    head, separator, counts = value.partition(b"\n")  # orjson writes no raw newline
    record = orjson.loads(head)
    if separator:
        rest, samples = record["card"], np.frombuffer(counts, dtype="<i4")
        points = rest.pop("points")
        record["card"] = {"position_m": (samples[:points] / POSITION_COUNTS_PER_M).tolist(),
                          "load_n": (samples[points:] / LOAD_COUNTS_PER_N).tolist()} | rest
    return record


def existing(redis: Redis, cards: list[tuple[str, str]]) -> dict[tuple[str, str], dict]:
    """The stored records of those ``cards`` (well id, card id) that exist, in one round trip."""
    return existing_from(cards, redis.mget([card_key(w, c) for w, c in cards]) if cards else [])


def queue_existing(pipe, cards: list[tuple[str, str]]) -> None:
    """Queue :func:`existing`'s read on a pipeline (nothing for no cards); :func:`existing_from`
    reads its reply."""
    if cards:
        pipe.mget([card_key(w, c) for w, c in cards])


def existing_from(cards: list[tuple[str, str]], values: list) -> dict[tuple[str, str], dict]:
    """:func:`existing` from the values of its MGET (None for a card not stored)."""
    return {card: decode(v) for card, v in zip(cards, values) if v is not None}


def save(redis: Redis, records: list[dict], limit: int, registrations: dict[str, bytes] | None = None
         ) -> list[bool | None]:
    """Store records (each with well_id, card_id, measured_at epoch); returns, per record,
    whether it was new, or None where its well is no longer the registration it was diagnosed
    for (``registrations``: each well's ``created_at`` as read then, :func:`service.store.wells_from`). One
    round trip for the lot (two where a card id was already stored), then trimming of each
    well's history.

    Each write is one MULTI/EXEC: the records and their history entries are kept together or not
    at all (a full Redis refuses the lot, rather than leaving records no history lists). The
    records go in one MSETNX, which writes all or, where one card id is already stored (a
    concurrent post of the same card won), none; then a second transaction writes them card by
    card with SET NX. Sixteen SETs cost the client far more than one MSETNX, and Redis little
    either way. On that second path alone, the first transaction's history entries point at no
    record until the second is done; if the second fails (Redis full or gone in between), they
    stay so until trimmed: a history page leaves them out, its total counts them.

    The same transaction reads each well's registration. A well deleted (and perhaps registered
    again) while its cards were diagnosed has lost them to its deletion, or will: a card written
    before the deletion goes with the well's cards; one written after it, found so here, is taken
    out again, so that a well registered anew starts with no history, as the API says."""
    if not records:
        return []
    values = [(card_key(r["well_id"], r["card_id"]), value) for r, value in zip(records, encode_records(records))]
    by_well: dict[str, dict[str, float]] = {}
    for r in records:  # the first of a card_id posted twice keeps its place, as its record does
        by_well.setdefault(r["well_id"], {}).setdefault(r["card_id"], r["measured_at_epoch"])
    if len(dict(values)) == len(values):  # MSETNX of a key twice would write its last value
        all_new, counts, registered = _write(redis, by_well, lambda pipe: pipe.execute_command(
            "MSETNX", *[part for pair in values for part in pair]))
        if all_new[0]:
            return _kept(redis, records, [True] * len(records), by_well, counts, registered, registrations, limit)
    # SET key value NX, the command as is: redis-py's keyword handling costs more than Redis does
    created, counts, registered = _write(redis, by_well, lambda pipe: [pipe.execute_command("SET", key, value, "NX")
                                                                       for key, value in values])
    return _kept(redis, records, [bool(new) for new in created], by_well, counts, registered, registrations, limit)


def _kept(redis: Redis, records: list[dict], created: list[bool], by_well: dict, counts: list[int],
          registered: dict[str, bytes | None], registrations: dict[str, bytes] | None, limit: int) -> list[bool | None]:
    """:func:`save`'s outcome once written: the records new to a well that was since deleted or
    registered anew taken out again (None), the histories trimmed."""
    gone = set() if registrations is None else \
        {w for w in by_well if w in registrations and registered[w] != registrations[w]}
    if gone:
        mine = [(r["well_id"], r["card_id"]) for r, new in zip(records, created) if new and r["well_id"] in gone]
        with redis.pipeline(transaction=True) as pipe:
            for well_id, card_id in mine:
                pipe.delete(card_key(well_id, card_id))
                pipe.zrem(index_key(well_id), card_id)
            pipe.execute()
    _trim_histories(redis, {w: c for w, c in by_well.items() if w not in gone},
                    [n for w, n in zip(by_well, counts) if w not in gone], limit)
    return [None if r["well_id"] in gone else new for r, new in zip(records, created)]


def _write(redis: Redis, by_well: dict[str, dict[str, float]], queue_records) -> tuple[list, list[int], dict]:
    """One transaction: the commands ``queue_records`` queues, then each well's history entries
    (NX: a re-posted card keeps its place), its length and its registration (``created_at``).
    Returns the records' replies, the lengths and the registrations."""
    with redis.pipeline(transaction=True) as pipe:
        queue_records(pipe)
        for well_id, scores in by_well.items():
            pipe.zadd(index_key(well_id), scores, nx=True)
            pipe.zcard(index_key(well_id))
            pipe.hget(well_key(well_id), "created_at")
        outcome = pipe.execute()
    records = len(outcome) - 3 * len(by_well)
    return outcome[:records], outcome[records + 1::3], dict(zip(by_well, outcome[records + 2::3]))


def _trim_histories(redis: Redis, by_well: dict, counts: list[int], limit: int) -> None:
    for well_id, count in zip(by_well, counts):
        if count > limit + max(1, limit // 10):  # trim in steps of a tenth, not on every card
            _trim(redis, well_id, count, limit)


def _trim(redis: Redis, well_id: str, count: int, limit: int) -> None:
    old = [c.decode() for c in redis.zrange(index_key(well_id), 0, count - limit - 1)]
    with redis.pipeline(transaction=True) as pipe:
        pipe.zrem(index_key(well_id), *old)
        pipe.delete(*[card_key(well_id, c) for c in old])
        pipe.execute()


def get(redis: Redis, well_id: str, card_id: str) -> dict | None:
    value = redis.get(card_key(well_id, card_id))
    return None if value is None else decode(value)


def page(redis: Redis, well_id: str, offset: int, limit: int) -> tuple[list[dict], int]:
    """Newest first."""
    ids = [c.decode() for c in redis.zrevrange(index_key(well_id), offset, offset + limit - 1)]
    records = existing(redis, [(well_id, c) for c in ids])
    return [records[well_id, c] for c in ids if (well_id, c) in records], redis.zcard(index_key(well_id))


def stamps(redis: Redis, well_id: str, since: float, until: float) -> list[float]:
    """The measurement stamps (epoch seconds) of the well's stored cards in (since, until]."""
    return [score for _, score in redis.zrangebyscore(index_key(well_id), f"({since}", until, withscores=True)]


def delete(redis: Redis, well_id: str, card_id: str) -> bool:
    """Remove one card, its record and its history entry together; whether it was stored."""
    with redis.pipeline(transaction=True) as pipe:
        pipe.delete(card_key(well_id, card_id))
        pipe.zrem(index_key(well_id), card_id)
        deleted, unlisted = pipe.execute()
    return bool(deleted or unlisted)


def delete_all(redis: Redis, well_id: str, chunk: int = 1000) -> int:
    """Remove every card of a well and its history; returns how many records there were. The
    records are found by their keys' prefix (SCAN, a chunk at a time), not only through the
    history: a record whose history entry was lost is removed too."""
    deleted = 0
    # a well id has no glob characters (its pattern: letters, digits, . _ -)
    keys = redis.scan_iter(match=card_key(well_id, "*"), count=chunk)
    while True:
        batch = [key for _, key in zip(range(chunk), keys)]
        if not batch:
            break
        deleted += redis.delete(*batch)
    redis.delete(index_key(well_id))
    return deleted


def update(redis: Redis, well_id: str, card_id: str, changes: dict) -> None:
    """Merge ``changes`` into a stored card (e.g. its production result)."""
    key = card_key(well_id, card_id)

    def merge(pipe) -> None:
        value = pipe.get(key)
        if value is None:  # trimmed or deleted: nothing to update, and nothing to bring back
            return
        record = {**decode(value), **changes}
        pipe.multi()
        pipe.set(key, encode(record))

    # redis-py's optimistic transaction: WATCH, read, MULTI/EXEC, again from the read when the key
    # changed in between (a concurrent trim or update), rather than a WatchError to the client
    redis.transaction(merge, key)
