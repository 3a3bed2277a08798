"""The well registry in Redis.

Each well is one key ``rodpump:well:<id>`` holding its canonical SI JSON and timestamps; the
sorted set ``rodpump:wells`` (all scores 0, so ordered by id) indexes them for paging. Writes go
through one MULTI/EXEC so the index and the record never disagree.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from redis import Redis

from rodpump.wells import Well, well_from_dict, well_to_dict

PREFIX = "rodpump"
WELLS_INDEX = f"{PREFIX}:wells"


def well_key(well_id: str) -> str:
    return f"{PREFIX}:well:{well_id}"


@dataclass(frozen=True)
class StoredWell:
    well_id: str
    well: Well
    created_at: float
    updated_at: float

    def as_dict(self) -> dict:
        return {"well_id": self.well_id, "well": well_to_dict(self.well),
                "created_at": self.created_at, "updated_at": self.updated_at}


def put_well(redis: Redis, well_id: str, well: Well) -> tuple[StoredWell, bool]:
    """Create or replace a well; returns the stored record and whether it was created."""
    key = well_key(well_id)
    now = time.time()
    previous = redis.hget(key, "created_at")
    created_at = float(previous) if previous is not None else now
    with redis.pipeline(transaction=True) as pipe:
        pipe.hset(key, mapping={"data": json.dumps(well_to_dict(well)), "created_at": created_at, "updated_at": now})
        pipe.zadd(WELLS_INDEX, {well_id: 0})
        pipe.execute()
    return StoredWell(well_id, well, created_at, now), previous is None


_parsed: dict[str, tuple[bytes, Well]] = {}  # well id -> (stored JSON, parsed well): skip re-validation


def _parsed_well(well_id: str, data: bytes) -> Well:
    cached = _parsed.get(well_id)
    if cached is None or cached[0] != data:
        cached = (data, well_from_dict(json.loads(data)))
        _parsed[well_id] = cached
    return cached[1]


def get_well(redis: Redis, well_id: str) -> StoredWell | None:
    record = redis.hgetall(well_key(well_id))
    if not record:
        return None
    return StoredWell(well_id, _parsed_well(well_id, record[b"data"]), float(record[b"created_at"]),
                      float(record[b"updated_at"]))


def delete_well(redis: Redis, well_id: str) -> bool:
    """Remove a well's record and its index entry together; whether it was registered."""
    with redis.pipeline(transaction=True) as pipe:
        pipe.delete(well_key(well_id))
        pipe.zrem(WELLS_INDEX, well_id)
        deleted, unlisted = pipe.execute()
    _parsed.pop(well_id, None)
    return bool(deleted or unlisted)


def queue_wells(pipe, well_ids: list[str]) -> None:
    """Queue the reads of ``well_ids`` on a pipeline; :func:`wells_from` reads their replies."""
    for well_id in well_ids:
        pipe.hmget(well_key(well_id), "data", "created_at")


def wells_from(well_ids: list[str], replies: list) -> tuple[dict[str, Well | None], dict[str, bytes]]:
    """The wells of ``well_ids`` (None where there is none) from :func:`queue_wells`' replies,
    and the registration of each that is: its ``created_at`` as stored, which a well registered
    anew after a deletion has another of (service.card_store.save keeps no card of the old one)."""
    wells = {w: None if d is None else _parsed_well(w, d) for w, (d, _) in zip(well_ids, replies)}
    return wells, {w: created for w, (d, created) in zip(well_ids, replies) if d is not None}


def list_wells(redis: Redis, offset: int, limit: int) -> tuple[list[StoredWell], int]:
    """One page of wells ordered by id, and the total count."""
    ids = [i.decode() for i in redis.zrange(WELLS_INDEX, offset, offset + limit - 1)]
    total = redis.zcard(WELLS_INDEX)
    wells = [w for w in (get_well(redis, i) for i in ids) if w is not None]
    return wells, total
