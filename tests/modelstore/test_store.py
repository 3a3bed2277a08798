import json
import os

import pytest

from modelstore import DamagedVersion, InvalidName, ModelStore, ModelStoreError


def test_versions_are_written_whole_and_activated_atomically(tmp_path):
    store = ModelStore(tmp_path)
    v1 = store.write_version("w", b"onnx-1", {"a": 1})
    v2 = store.write_version("w", b"onnx-2", {"a": 2})
    assert (v1.version, v2.version) == ("v0001", "v0002")
    assert store.versions("w") == ["v0001", "v0002"]
    assert store.active_version("w") is None
    store.activate("w", "v0002")
    assert store.active("w").meta["a"] == 2 and store.active("w").onnx_path.read_bytes() == b"onnx-2"
    store.activate("w", "v0001")
    assert store.active_version("w") == "v0001"
    with pytest.raises(ModelStoreError):
        store.activate("w", "v0042")
    # no staging directories or temporary pointer files are left behind
    assert sorted(os.listdir(tmp_path / "w")) == ["ACTIVE", "v0001", "v0002"]
    assert json.loads((tmp_path / "w" / "v0001" / "meta.json").read_text())["version"] == "v0001"


def test_every_activation_changes_the_pointers_stat(tmp_path):
    """The API caches the ACTIVE pointer by its stat: each replacement, however quick, must differ
    from the one before (its mtime grows strictly, even within one tick of the file clock)."""
    store = ModelStore(tmp_path)
    for _ in range(2):
        store.write_version("w", b"onnx", {})
    stamps = []
    for k in range(200):
        store.activate("w", ("v0001", "v0002")[k % 2])
        status = os.stat(tmp_path / "w" / "ACTIVE")
        stamps.append(status.st_mtime_ns)
    assert all(later > earlier for earlier, later in zip(stamps, stamps[1:]))


def test_a_failed_write_leaves_nothing(tmp_path, monkeypatch):
    store = ModelStore(tmp_path)

    def broken(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "rename", broken)
    with pytest.raises(OSError):
        store.write_version("w", b"x", {})
    assert store.versions("w") == [] and os.listdir(tmp_path / "w") == []


BAD_NAMES = ["", ".", "..", "../x", "x/..", "a/b", "/etc", "a\0b", "x\n", "-x", ".hidden", "é", "x" * 65, None, 5]


@pytest.mark.parametrize("name", BAD_NAMES, ids=repr)
def test_every_name_is_checked_by_the_store_itself(tmp_path, name):
    root = tmp_path / "store"
    store = ModelStore(root)
    calls = (lambda: store.versions(name), lambda: store.write_version(name, b"onnx", {}),
             lambda: store.load(name, "v0001"), lambda: store.activate(name, "v0001"),
             lambda: store.active_version(name), lambda: store.active(name), lambda: store.well_dir(name))
    for call in calls:
        with pytest.raises(InvalidName):
            call()
    assert not root.exists() and sorted(os.listdir(tmp_path)) == []  # nothing written anywhere


@pytest.mark.parametrize("version", ["../v0001", "v0001/..", "v0001\n", "v\u0661\u0662\u0663\u0664", "..", None])
def test_versions_are_checked_too(tmp_path, version):
    store = ModelStore(tmp_path)
    store.write_version("w", b"onnx", {})
    for call in (lambda: store.load("w", version), lambda: store.activate("w", version)):
        with pytest.raises(InvalidName):
            call()
    assert store.active_version("w") is None


def test_a_wells_digest_is_its_parameters_not_its_name():
    from modelstore import well_digest
    from rodpump.wells import well_to_dict
    from tests.conftest import load_example

    well = well_to_dict(load_example("seed_well_01"))
    assert well_digest(well) == well_digest({**well, "name": "renamed"})
    assert well_digest(well) != well_digest({**well, "stroke_length_m": well["stroke_length_m"] * 1.01})


def test_a_damaged_version_is_told_from_a_missing_one(tmp_path):
    """The store writes versions whole; damage from outside (a truncated or foreign meta.json, a
    version directory with nothing in it, a model.onnx gone) is DamagedVersion, a version that
    is not there a plain ModelStoreError."""
    store = ModelStore(tmp_path)
    versions = [store.write_version("w1", b"onnx", {"feature_version": "4"}).version for _ in range(4)]
    base = tmp_path / "w1"
    (base / versions[0] / "meta.json").write_text('{"feature_version": "4", "trunc')
    (base / versions[1] / "meta.json").write_text("[1, 2]")
    (base / versions[2] / "model.onnx").unlink()
    (base / "v0009").mkdir()
    for version in (versions[0], versions[1], "v0009"):
        with pytest.raises(DamagedVersion, match=f"w1/{version}"):
            store.load("w1", version)
    with pytest.raises(DamagedVersion, match="model.onnx"):
        store.read_onnx(store.load("w1", versions[2]))
    assert store.load("w1", versions[3]).meta["feature_version"] == "4"
    with pytest.raises(ModelStoreError) as missing:
        store.load("w1", "v0042")
    assert not isinstance(missing.value, DamagedVersion)
