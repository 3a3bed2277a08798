"""The card intake's well cache: what it reuses, for how long, and what a PUT undoes."""

from service.store import WellCache
from tests.conftest import load_example


def test_a_put_during_a_read_is_not_undone_by_the_read():
    """A batch reads the old well; a PUT replaces it and forgets it; the batch's read must not
    put the old well back (the PUT applies at once on its process)."""
    old, new = load_example("seed_well_01"), load_example("seed_well_06")
    clock = [0.0]
    cache = WellCache(1.0, clock=lambda: clock[0])
    stamp = cache.stamp(["w"])
    cache.forget("w")  # the PUT, while the read is on its way
    cache.remember({"w": old}, stamp)
    assert cache.fresh(["w"]) == {}
    cache.remember({"w": new}, cache.stamp(["w"]))  # the next batch's read
    assert cache.fresh(["w"]) == {"w": new}


def test_a_well_is_reused_for_max_age_from_when_it_was_asked_for():
    well = load_example("seed_well_01")
    clock = [10.0]
    cache = WellCache(1.0, clock=lambda: clock[0])
    stamp = cache.stamp(["w", "unknown"])
    clock[0] = 10.4  # the read took this long
    cache.remember({"w": well, "unknown": None}, stamp)
    clock[0] = 10.9
    assert cache.fresh(["w", "unknown"]) == {"w": well}  # an unknown well is not remembered
    clock[0] = 11.05  # a second after the read was asked for, though less after its answer
    assert cache.fresh(["w"]) == {}
