"""The card history in a real Redis: first write wins, newest first, trimmed to its limit; a card's
samples read back at the resolution a record keeps, whichever format wrote them."""

import uuid

import numpy as np
import orjson

from service import card_store


def _record(well_id, card_id, epoch):
    return {"well_id": well_id, "card_id": card_id, "measured_at_epoch": epoch, "condition": "normal"}


def test_a_history_is_trimmed_a_tenth_of_its_limit_at_a_time(redis_server):
    redis = redis_server.client()
    well = f"store-{uuid.uuid4().hex[:8]}"
    assert card_store.save(redis, [_record(well, f"c{i}", float(i)) for i in range(110)], limit=100) == [True] * 110
    assert card_store.page(redis, well, 0, 1)[1] == 110  # up to a tenth over the limit: kept
    card_store.save(redis, [_record(well, "c110", 110.0)], limit=100)
    records, total = card_store.page(redis, well, 0, 200)
    assert total == 100 and records[-1]["card_id"] == "c11" and card_store.get(redis, well, "c10") is None


def test_save_is_idempotent_ordered_and_trimmed(redis_server):
    redis = redis_server.client()
    well_a, well_b = f"store-{uuid.uuid4().hex[:8]}", f"store-{uuid.uuid4().hex[:8]}"
    first = [_record(well_a, f"c{i}", float(i)) for i in range(30)] + [_record(well_b, "only", 5.0)]
    assert card_store.save(redis, first, limit=10) == [True] * 31
    # a re-posted card_id keeps its first diagnosis and its place in the history
    again = _record(well_a, "c29", 99.0) | {"condition": "gas_lock"}
    assert card_store.save(redis, [again, _record(well_a, "c30", 30.0)], limit=10) == [False, True]
    records, total = card_store.page(redis, well_a, 0, 100)
    # trimmed in steps of limit // 10 (at least 1) above the limit, not on every card
    assert total == 11 and [r["card_id"] for r in records] == [f"c{i}" for i in range(30, 19, -1)]
    assert card_store.get(redis, well_a, "c29")["condition"] == "normal"
    assert card_store.get(redis, well_a, "c5") is None  # trimmed away with its index entry
    assert card_store.page(redis, well_b, 0, 10)[1] == 1


def test_a_card_of_a_well_deleted_while_it_was_diagnosed_is_not_kept(redis_server):
    """A card is diagnosed for the well as registered when it arrived; a deletion (and a new
    registration under the same id) before it is saved must not leave it in the new well's
    history. The same registration keeps it; a replaced one (the well re-registered) does not,
    and a gone one neither; another well's cards in the same save are kept."""
    from rodpump.wells import well_from_dict
    from service import store
    from tests.conftest import EXAMPLES

    redis = redis_server.client()
    well = well_from_dict(orjson.loads((EXAMPLES / "seed_well_01.json").read_bytes()))
    ids = [f"store-{uuid.uuid4().hex[:8]}" for _ in range(3)]
    for well_id in ids:
        store.put_well(redis, well_id, well)
    with redis.pipeline(transaction=False) as pipe:
        store.queue_wells(pipe, ids)
        _, registrations = store.wells_from(ids, pipe.execute())
    assert set(registrations) == set(ids)
    kept, renewed, deleted = ids
    store.delete_well(redis, renewed)
    store.put_well(redis, renewed, well)  # the same id, a new registration
    store.delete_well(redis, deleted)
    records = [_record(w, f"c{k}", float(k)) for k, w in enumerate(ids + ids)]
    assert card_store.save(redis, records, limit=10, registrations=registrations) == [True, None, None] * 2
    assert card_store.page(redis, kept, 0, 10)[1] == 2
    for well_id in (renewed, deleted):
        assert card_store.page(redis, well_id, 0, 10) == ([], 0)
        assert not list(redis.scan_iter(match=card_store.card_key(well_id, "*")))
    # and without registrations to check, as before
    assert card_store.save(redis, [_record(renewed, "later", 9.0)], limit=10) == [True]


def test_a_card_id_twice_in_one_save_keeps_the_first_record_and_its_time(redis_server):
    redis = redis_server.client()
    well = f"store-{uuid.uuid4().hex[:8]}"
    twice = [_record(well, "dup", 10.0), _record(well, "dup", 20.0) | {"condition": "gas_lock"}]
    assert card_store.save(redis, twice, limit=10) == [True, False]
    assert card_store.get(redis, well, "dup")["condition"] == "normal"
    assert redis.zscore(card_store.index_key(well), "dup") == 10.0


def _card_record(well_id, card_id, position, load, time=None):
    return _record(well_id, card_id, 1.0) | {"card": {"position_m": position, "load_n": load, "time_s": time}}


def test_a_stored_card_reads_back_at_its_resolution(redis_server):
    """10 um of position and 0.01 N of load, the numbers np.round gives; sample times as sent."""
    redis = redis_server.client()
    well = f"store-{uuid.uuid4().hex[:8]}"
    rng = np.random.default_rng(5)
    position, load = rng.uniform(-0.2, 8.0, 300), rng.uniform(-5e3, 1.9e6, 300)
    time = np.linspace(0.0, 6.0, 300).tolist()
    assert card_store.save(redis, [_card_record(well, "c", position, load, time)], limit=10) == [True]
    card = card_store.get(redis, well, "c")["card"]
    assert card["position_m"] == np.round(position, 5).tolist()
    assert card["load_n"] == np.round(load, 2).tolist()
    assert card["time_s"] == time
    card_store.save(redis, [_card_record(well, "untimed", position, load)], limit=10)
    samples = {"position_m": card["position_m"], "load_n": card["load_n"]}
    # the samples as int32, not as JSON text
    assert len(redis.get(card_store.card_key(well, "untimed"))) < 0.6 * len(orjson.dumps(samples))
    card_store.update(redis, well, "c", {"production_job_id": "j1"})  # the samples are kept as they are
    updated = card_store.get(redis, well, "c")
    assert updated["production_job_id"] == "j1" and updated["card"] == card


def test_records_in_the_json_only_format_read_as_before(redis_server):
    """Records written before the samples went binary, and cards beyond int32 counts."""
    redis = redis_server.client()
    well = f"store-{uuid.uuid4().hex[:8]}"
    old = _card_record(well, "old", [0.0, 1.5, 3.0], [1e4, 2e4, 1.5e4])
    redis.set(card_store.card_key(well, "old"), orjson.dumps(old))
    assert card_store.get(redis, well, "old") == old
    far = _card_record(well, "far", [0.0, 3e4, 1.0], [1e4, 2e4, 1.5e4])  # 30 km: beyond int32 counts of 10 um
    near = _card_record(well, "near", [0.0, 1.5, 3.0], [1e4, 2e4, 1.5e4])  # saved with it, as int32 counts
    assert card_store.save(redis, [near, far], limit=10) == [True, True]
    assert card_store.get(redis, well, "far")["card"]["position_m"] == [0.0, 3e4, 1.0]
    assert card_store.get(redis, well, "near")["card"] == near["card"]
    assert b"[" not in redis.get(card_store.card_key(well, "near")).partition(b"\n")[0]
    assert card_store.existing(redis, [(well, "old"), (well, "far")]) == {
        (well, "old"): old, (well, "far"): card_store.get(redis, well, "far")}


def test_a_card_keeps_what_else_it_carries_and_can_be_replaced(redis_server):
    redis = redis_server.client()
    well = f"store-{uuid.uuid4().hex[:8]}"
    record = _record(well, "c", 1.0) | {"card": {"position_m": [0.0, 1.0, 2.0], "load_n": [1.0, 2.0, 3.0],
                                                 "source": "rtu-7"}}
    card_store.save(redis, [record], limit=10)
    assert card_store.get(redis, well, "c")["card"] == record["card"]  # no time_s added, source kept
    replaced = {"position_m": [0.5, 1.5], "load_n": [4.0, 5.0], "time_s": [0.0, 1.0]}
    card_store.update(redis, well, "c", {"card": replaced})
    assert card_store.get(redis, well, "c")["card"] == replaced


class _ChangesReadDuring:
    """``changes`` for card_store.update that, when update reads them (between its WATCH and its
    EXEC), first lets another client ``interfere`` with the card, once: a concurrent trim or update
    at the worst moment, on a real Redis."""

    def __init__(self, changes: dict, interfere):
        self.changes, self.interfere, self.reads = changes, interfere, 0

    def keys(self):
        self.reads += 1
        if self.reads == 1:
            self.interfere()
        return self.changes.keys()

    def __getitem__(self, key):
        return self.changes[key]


def test_update_under_a_concurrent_trim_does_not_fail_or_resurrect(redis_server):
    redis, other = redis_server.client(), redis_server.client()
    well = f"store-{uuid.uuid4().hex[:8]}"
    card_store.save(redis, [_record(well, "c0", 0.0)], limit=100)
    changes = _ChangesReadDuring({"production_job_id": "j1"},
                                 lambda: other.delete(card_store.card_key(well, "c0")))
    card_store.update(redis, well, "c0", changes)  # today: redis.exceptions.WatchError
    assert changes.reads == 1 and card_store.get(redis, well, "c0") is None


def test_update_under_a_concurrent_update_keeps_both(redis_server):
    redis, other = redis_server.client(), redis_server.client()
    well = f"store-{uuid.uuid4().hex[:8]}"
    card_store.save(redis, [_record(well, "c0", 0.0)], limit=100)
    changes = _ChangesReadDuring({"production_job_id": "j1"},
                                 lambda: card_store.update(other, well, "c0", {"note": "concurrent"}))
    card_store.update(redis, well, "c0", changes)
    stored = card_store.get(redis, well, "c0")
    assert changes.reads == 2 and stored["production_job_id"] == "j1" and stored["note"] == "concurrent"


def test_the_calibration_leaves_out_cards_whose_loads_are_absurd_against_the_well(redis_server):
    """The training's calibration cards (service.services.calibration_cards): the newest stored
    cards, less those flagged with loads absurd against the well (an offset, another unit);
    one of another stroke than registered is what a calibration is for, and stays."""
    from service.services import calibration_cards  # noqa: PLC0415

    redis = redis_server.client()
    well = f"store-{uuid.uuid4().hex[:8]}"
    card = {"position_m": np.linspace(0.0, 3.0, 40), "load_n": np.linspace(2e4, 5e4, 40), "time_s": None}
    flags = {"c0": [], "c1": ["load_offset_suspected"], "c2": ["stroke_mismatch"], "c3": ["load_scale_suspected"]}
    card_store.save(redis, [_record(well, card_id, float(i)) | {"card": card, "quality": quality}
                            for i, (card_id, quality) in enumerate(flags.items())], limit=100)
    kept = calibration_cards(redis, well, 10)
    assert [c["measured_at_epoch"] for c in kept] == [2.0, 0.0]
    assert calibration_cards(redis, well, 0) == []
