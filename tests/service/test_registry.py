"""The registry of ONNX sessions: the ACTIVE pointer is followed, however fast it moves."""

import shutil
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from modelstore import FLEET, FLEET_LOADS, ModelStore
from rodpump.confidence import ood_from_meta
from service.errors import ApiError
from service.registry import ModelRegistry

FLEET_DIR = Path(__file__).resolve().parents[2] / "models"


@pytest.fixture()
def store(tmp_path):
    fleet = ModelStore(FLEET_DIR).active(FLEET)
    store = ModelStore(tmp_path)
    for note in ("first", "second"):
        store.write_version("w1", fleet.onnx_path.read_bytes(), {**fleet.meta, "note": note})
    return store


def test_every_activation_is_seen_at_once(store, tmp_path):
    registry = ModelRegistry(tmp_path, FLEET_DIR)
    # nothing active yet: the shipped fleet model that reads the well's cards against its string's loads
    assert registry.for_well("w1").name == FLEET_LOADS
    versions = store.versions("w1")
    assert len(versions) == 2
    for version in [*versions, *versions, versions[0]]:  # back and forth within microseconds
        store.activate("w1", version)
        model = registry.for_well("w1")
        assert (model.name, model.version) == ("w1", version)
        assert registry.for_well("w1") is model  # the session is cached, not reloaded


def test_no_model_anywhere_is_a_503(tmp_path):
    registry = ModelRegistry(tmp_path / "models", tmp_path / "no-fleet")
    with pytest.raises(ApiError) as raised:
        registry.for_well("w1")
    assert raised.value.status == 503


def test_a_broken_version_is_refused_and_remembered(store, tmp_path, monkeypatch):
    fleet = ModelStore(FLEET_DIR).active(FLEET)
    broken = store.write_version("w2", b"not an onnx model", fleet.meta)
    wrong_width = store.write_version("w3", fleet.onnx_path.read_bytes(), {**fleet.meta, "n_features": 3})
    registry = ModelRegistry(tmp_path, FLEET_DIR)
    for name, version in (("w2", broken.version), ("w3", wrong_width.version)):
        store.activate(name, version)
        with pytest.raises(ApiError) as raised:
            registry.for_well(name)
        assert (raised.value.status, raised.value.code) == (503, "model_invalid")
    loads = []
    monkeypatch.setattr(registry, "_session", lambda path: loads.append(path))
    for _ in range(3):
        with pytest.raises(ApiError):
            registry.for_well("w2")
    assert loads == []  # not loaded again for every batch


def test_a_damaged_version_is_model_invalid_not_a_store_outage(store, tmp_path):
    """A version whose meta.json was truncated, or whose model.onnx went missing, cannot serve:
    503 model_invalid naming it, as an unreadable model.onnx is; the store is not said to be down."""
    registry = ModelRegistry(tmp_path, FLEET_DIR)
    first, second = store.versions("w1")
    (tmp_path / "w1" / first / "meta.json").write_text('{"feature_version": ')
    (tmp_path / "w1" / second / "model.onnx").unlink()
    for version, what in ((first, "meta.json"), (second, "model.onnx")):
        (tmp_path / "w1" / "ACTIVE").write_text(version)  # as it was when activated, before the damage
        with pytest.raises(ApiError) as raised:
            registry.for_well("w1")
        assert (raised.value.status, raised.value.code) == (503, "model_invalid")
        assert f"w1/{version}" in raised.value.message and what in raised.value.message


def test_a_well_named_fleet_does_not_take_over_the_fleet_model(tmp_path):
    """The fleet model has a store of its own: a well named ``fleet`` is a well like the others."""
    fleet = ModelStore(FLEET_DIR).active(FLEET)
    store = ModelStore(tmp_path)
    version = store.write_version(FLEET, fleet.onnx_path.read_bytes(), {**fleet.meta, "note": "the well 'fleet'"})
    store.activate(FLEET, version.version)
    registry = ModelRegistry(tmp_path, FLEET_DIR)
    for model in (registry.fleet(), registry.for_well("other")):
        assert model.fleet and model.label == "fleet" and "note" not in model.meta  # the shipped fleet model
    own = registry.for_well(FLEET)
    assert not own.fleet and own.label == version.version and own.meta["note"] == "the well 'fleet'"


def test_the_fleet_model_of_described_cards_falls_back_to_the_shape_model(tmp_path):
    """A fleet store without FLEET_LOADS (one trained before it, or with ``--model shape``) still
    answers every card, by shape; one with it reads described cards and registered wells by it."""
    shutil.copytree(FLEET_DIR / FLEET, tmp_path / "fleet-only" / FLEET)
    registry = ModelRegistry(tmp_path / "models", tmp_path / "fleet-only")
    assert {registry.fleet().name, registry.fleet(described=True).name, registry.for_well("w1").name} == {FLEET}
    shipped = ModelRegistry(tmp_path / "models", FLEET_DIR)
    assert (shipped.fleet().name, shipped.fleet(described=True).name) == (FLEET, FLEET_LOADS)
    assert shipped.fleet(described=True).meta["feature_set"] == "shape_loads"


def test_a_fleet_model_of_described_cards_does_not_take_a_card_without_its_string(tmp_path):
    """A fleet store whose card model is a ``shape_loads`` one (trained so by hand) cannot read a
    card that came without its rod string and pump: a 503 saying so, not NaN features."""
    loads = ModelStore(FLEET_DIR).active(FLEET_LOADS)
    store = ModelStore(tmp_path / "fleet-store")
    store.activate(FLEET, store.write_version(FLEET, loads.onnx_path.read_bytes(), loads.meta).version)
    registry = ModelRegistry(tmp_path / "models", tmp_path / "fleet-store")
    assert registry.fleet(described=True).meta["feature_set"] == "shape_loads"
    with pytest.raises(ApiError) as raised:
        registry.fleet()
    assert (raised.value.status, raised.value.code) == (503, "no_model") and "well" in raised.value.message


def test_the_fleet_store_cannot_be_the_wells_store(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="fleet"):
        ModelRegistry(tmp_path, tmp_path / ".")
    monkeypatch.chdir(FLEET_DIR.parent)  # where `make run` starts: the defaults are apart
    from service.settings import Settings

    defaults = Settings(_env_file=None)
    ModelRegistry(defaults.model_dir, defaults.fleet_model_dir)


def test_sessions_are_an_lru_of_max_sessions(tmp_path):
    """Every version ever served stayed in memory for good; now the least recently used of more
    than ``max_sessions`` is dropped (and loaded again if it is asked for again)."""
    fleet = ModelStore(FLEET_DIR).active(FLEET)
    store = ModelStore(tmp_path)
    for name in ("w1", "w2", "w3"):
        store.activate(name, store.write_version(name, fleet.onnx_path.read_bytes(), fleet.meta).version)
    registry = ModelRegistry(tmp_path, FLEET_DIR, max_sessions=2)
    first = registry.for_well("w1")
    second = registry.for_well("w2")
    assert registry.for_well("w1") is first  # used again: now the most recent
    registry.for_well("w3")  # a third: w2, the least recently used, is dropped
    assert len(registry._cache) == 2
    assert registry.for_well("w1") is first
    again = registry.for_well("w2")
    assert again is not second and again.version == second.version  # loaded anew
    with pytest.raises(ValueError):
        ModelRegistry(tmp_path, FLEET_DIR, max_sessions=0)


def test_a_model_loads_once_and_holds_up_no_other(store, tmp_path, monkeypatch):
    """Threads asking at once for a model being loaded wait for that one load; a thread wanting a
    model already loaded gets it meanwhile (the other micro-batch in flight is not held up)."""
    store.activate("w1", store.versions("w1")[0])
    registry = ModelRegistry(tmp_path, FLEET_DIR)
    fleet = registry.fleet()  # loaded before
    started, release = threading.Event(), threading.Event()
    sessions = []
    real_session = registry._session

    def slow_session(onnx):
        sessions.append(onnx)
        started.set()
        assert release.wait(10), "the test's release never came"
        return real_session(onnx)

    monkeypatch.setattr(registry, "_session", slow_session)
    with ThreadPoolExecutor(4) as pool:
        loads = [pool.submit(registry.for_well, "w1") for _ in range(3)]
        assert started.wait(10)
        assert pool.submit(registry.fleet).result(timeout=5) is fleet  # not behind the load
        release.set()
        models = [load.result(timeout=10) for load in loads]
    assert len(sessions) == 1 and all(m is models[0] for m in models)
    assert registry._loading == {}


def test_the_api_sizes_the_lru_by_model_sessions(tmp_path):
    from service.app import create_app
    from service.settings import Settings

    app = create_app(Settings(_env_file=None, model_dir=tmp_path, model_sessions=3))
    assert app.state.registry.max_sessions == 3


def test_only_a_model_without_static_loads_has_alike_conditions():
    """The fleet model (``shape``: no static loads) answers gas influence and pound as one family;
    a well's model normalised by its static loads tells them apart."""
    from rodpump.conditions import CONDITION_IDS
    from service.registry import LoadedModel

    fleet = LoadedModel(FLEET, "v0001", {"static_loads": {}, "classes": list(CONDITION_IDS)}, None, fleet=True)
    assert [CONDITION_IDS[k] for k in fleet.alike[0]] == ["gas_influence", "insufficient_liquid"]
    well = LoadedModel("w", "v0001", {"static_loads": {"static_load_min": 1e4, "fluid_load": 2e4}}, None)
    assert well.alike == []


def test_a_loaded_model_keeps_its_distance_parameters_as_arrays(tmp_path):
    """meta.json's out-of-distribution parameters are lists of Python floats (a k x k covariance);
    a loaded version holds them as arrays, the same numbers, not the lists as well."""
    fleet = ModelRegistry(tmp_path, FLEET_DIR).fleet()
    stored = ModelStore(FLEET_DIR).active(FLEET).meta["ood"]
    assert isinstance(stored["whitening"], list)
    for name, value in ood_from_meta(stored).items():
        assert isinstance(fleet.meta["ood"][name], type(value))
        assert np.array_equal(fleet.meta["ood"][name], value) and np.array_equal(fleet.ood[name], value)
