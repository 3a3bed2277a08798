"""The card history in a real Redis: first write wins, newest first, trimmed to its limit."""

import uuid

from service import card_store


def _record(well_id, card_id, epoch):
    return {"well_id": well_id, "card_id": card_id, "measured_at_epoch": epoch, "condition": "normal"}


def test_save_is_idempotent_ordered_and_trimmed(redis_server):
    redis = redis_server.client()
    well_a, well_b = f"store-{uuid.uuid4().hex[:8]}", f"store-{uuid.uuid4().hex[:8]}"
    first = [_record(well_a, f"c{i}", float(i)) for i in range(30)] + [_record(well_b, "only", 5.0)]
    assert card_store.save(redis, first, limit=10) == [True] * 31
    # a re-posted card_id keeps its first diagnosis and its place in the history
    again = _record(well_a, "c29", 99.0) | {"condition": "gas_lock"}
    assert card_store.save(redis, [again, _record(well_a, "c30", 30.0)], limit=10) == [False, True]
    records, total = card_store.page(redis, well_a, 0, 100)
    # trimmed in steps of limit // 50 (at least 1) above the limit, not on every card
    assert total == 11 and [r["card_id"] for r in records] == [f"c{i}" for i in range(30, 19, -1)]
    assert card_store.get(redis, well_a, "c29")["condition"] == "normal"
    assert card_store.get(redis, well_a, "c5") is None  # trimmed away with its index entry
    assert card_store.page(redis, well_b, 0, 10)[1] == 1


def test_a_card_id_twice_in_one_save_keeps_the_first_record_and_its_time(redis_server):
    redis = redis_server.client()
    well = f"store-{uuid.uuid4().hex[:8]}"
    twice = [_record(well, "dup", 10.0), _record(well, "dup", 20.0) | {"condition": "gas_lock"}]
    assert card_store.save(redis, twice, limit=10) == [True, False]
    assert card_store.get(redis, well, "dup")["condition"] == "normal"
    assert redis.zscore(card_store.index_key(well), "dup") == 10.0
