"""The model store: what the workers (who write models) and the API (which serves them) share.
Two backends with one contract (:class:`Store`): the directory below (:class:`ModelStore`, the
embedded default of ``rodpump serve``), and an S3-compatible bucket for API processes and workers on
several machines (:class:`modelstore.s3.S3Store`); :func:`wells_store` picks one by the settings.

The directory's layout::

    <root>/<well_id>/<version>/model.onnx
    <root>/<well_id>/<version>/meta.json
    <root>/<well_id>/ACTIVE              the active version's name

The fleet model is kept the same way (name ``fleet``) in a store of its own, never in the wells'
store: a well may be named ``fleet``. Every name is checked here (a well id's pattern: no ``..``,
``/`` or NUL, nothing outside the root), whatever the caller checked before.

A version is written into a temporary directory and renamed into place, so a reader never sees
half a model; the ACTIVE pointer is replaced atomically (write a temporary file, fsync, rename).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import re
import shutil
import tempfile
import time
from abc import ABC, abstractmethod
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

FLEET = "fleet"
FLEET_LOADS = "fleet-loads"  # the fleet model for cards that come with their rod string and pump
ACTIVE = "ACTIVE"
VERSION_PATTERN = re.compile(r"v[0-9]{4}")
# the HTTP API's well id (service.deps.WELL_ID_PATTERN): a letter or digit first, so never "." or
# "..", and no "/" or NUL anywhere: one directory right under the root
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")


class ModelStoreError(Exception):
    pass


class InvalidName(ModelStoreError, ValueError):
    """A well id or version the store refuses to make a path of."""


class DamagedVersion(ModelStoreError):
    """A stored version that is not whole: its meta.json unreadable as a model's (not JSON, not
    an object) or missing, or its model.onnx missing. The store writes every version whole and
    never changes it, so this is damage from outside (a disk, a hand): the version cannot serve,
    and the store itself may still be fine."""


def parsed_meta(raw: bytes | str, well_id: str, version: str) -> dict:
    """A version's meta.json as the dict it must be, else :class:`DamagedVersion`."""
    try:
        meta = json.loads(raw)
    except ValueError as exc:  # JSONDecodeError, and bytes that are no UTF-8
        raise DamagedVersion(f"model {well_id}/{version}: meta.json is not JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise DamagedVersion(f"model {well_id}/{version}: meta.json is not an object")
    return meta


def checked_name(well_id) -> str:
    """``well_id`` if the store may make a path or a key of it, else :class:`InvalidName`."""
    if not isinstance(well_id, str) or not NAME_PATTERN.fullmatch(well_id):
        raise InvalidName(f"not a model name: {well_id!r} (letters, digits, . _ -; a letter or digit first)")
    return well_id


def checked_version(version) -> str:
    if not isinstance(version, str) or not VERSION_PATTERN.fullmatch(version):
        raise InvalidName(f"not a model version: {version!r}")
    return version


def next_version(existing: list[str]) -> str:
    """The version name after the newest of ``existing`` (sorted), ``v0001`` for none."""
    return f"v{int(existing[-1][1:]) + 1 if existing else 1:04d}"


@dataclass(frozen=True)
class ModelVersion:
    well_id: str
    version: str
    path: Path | PurePosixPath  # the version's directory, or its key prefix in a bucket
    meta: dict

    @property
    def onnx_path(self) -> Path:
        """The ONNX file of a directory store's version (any store: :meth:`Store.read_onnx`)."""
        return self.path / "model.onnx"


class Store(ABC):
    """What the service and the workers ask of a model store, whichever the backend. Every well
    id and version is checked by the store itself (:func:`checked_name`, :func:`checked_version`).
    A version is visible (in :meth:`versions`, to :meth:`load`) only once whole, and never
    changes after; the active version is one pointer per model, replaced in one step."""

    @abstractmethod
    def versions(self, well_id: str) -> list[str]:
        """The model's versions, oldest first."""

    @abstractmethod
    def write_version(self, well_id: str, onnx_bytes: bytes, meta: dict) -> ModelVersion:
        """Store a new version (the next number); it is not activated."""

    @abstractmethod
    def load(self, well_id: str, version: str) -> ModelVersion:
        """The version with its meta; :class:`ModelStoreError` when there is none."""

    @abstractmethod
    def read_onnx(self, stored: ModelVersion) -> bytes:
        """The ONNX model of a version :meth:`load` gave."""

    @abstractmethod
    def activate(self, well_id: str, version: str) -> None:
        """Make an existing version the active one."""

    @abstractmethod
    def activate_if(self, well_id: str, version: str, expected: str | None) -> bool:
        """Activate ``version`` only if the active version is still ``expected`` (None: none was
        active); returns whether it did. A training job's activation: an operator's rollback or
        another activation since the job started is not undone."""

    @abstractmethod
    def active_version(self, well_id: str) -> str | None:
        """The active version's name, None when none is."""

    @abstractmethod
    def delete(self, well_id: str) -> bool:
        """Remove every version of a model and its pointer; whether there was any."""

    @abstractmethod
    def probe(self) -> None:
        """Raise (OSError or :class:`ModelStoreError`) unless the store takes a write now."""

    def active(self, well_id: str) -> ModelVersion | None:
        version = self.active_version(well_id)
        return self.load(well_id, version) if version else None


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        os.fchmod(fd, 0o644)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            # later than the file it replaces, even within one tick of the file system's clock
            # (inodes are reused): a reader that caches by stat sees every replacement
            try:
                previous = os.stat(path).st_mtime_ns
            except FileNotFoundError:
                previous = -1
            stamp = max(time.time_ns(), previous + 1)
            os.utime(handle.fileno(), ns=(stamp, stamp))
            os.fsync(handle.fileno())
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


READY_PROBE = b"rodpump readiness probe\n" * 200  # 4.6 KB: more than a block, as a model write takes


def probe_write(directory) -> None:
    """Write, flush to disk and remove a probe file in ``directory``: raises OSError where the
    store cannot take a write. An empty file is not enough: a full disk still makes one."""
    fd, path = tempfile.mkstemp(dir=directory, prefix=".ready-")
    try:
        view = memoryview(READY_PROBE)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)
        os.unlink(path)


class ModelStore(Store):
    """The directory store (the layout above)."""

    def __init__(self, root: Path | str):
        self.root = Path(root)

    def well_dir(self, well_id: str) -> Path:
        return self.root / checked_name(well_id)

    def probe(self) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        probe_write(self.root)

    def read_onnx(self, stored: ModelVersion) -> bytes:
        try:
            return stored.onnx_path.read_bytes()
        except FileNotFoundError:  # its meta is there: the version is damaged, not the store
            raise DamagedVersion(f"model {stored.well_id}/{stored.version}: model.onnx is missing") from None

    def versions(self, well_id: str) -> list[str]:
        base = self.well_dir(well_id)
        if not base.is_dir():
            return []
        return sorted(p.name for p in base.iterdir() if p.is_dir() and VERSION_PATTERN.fullmatch(p.name))

    def write_version(self, well_id: str, onnx_bytes: bytes, meta: dict) -> ModelVersion:
        """Write a new version (model.onnx + meta.json) atomically; it is not activated."""
        base = self.well_dir(well_id)
        base.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=base, prefix=".staging-"))
        os.chmod(staging, 0o755)  # mkdtemp makes it private; API and workers may run as other users
        try:
            (staging / "model.onnx").write_bytes(onnx_bytes)
            with open(staging / "model.onnx", "rb") as handle:
                os.fsync(handle.fileno())
            for _ in range(100):  # another writer may take a version number first
                existing = self.versions(well_id)
                version = next_version(existing)
                full_meta = {**meta, "well_id": well_id, "version": version, "created_at": time.time()}
                (staging / "meta.json").write_text(json.dumps(full_meta, indent=1))
                try:
                    os.rename(staging, base / version)
                except OSError:
                    if (base / version).exists():  # taken meanwhile: take the next number
                        continue
                    raise
                _fsync_dir(base)
                return ModelVersion(well_id, version, base / version, full_meta)
            raise ModelStoreError("could not allocate a version number")
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise

    def load(self, well_id: str, version: str) -> ModelVersion:
        path = self.well_dir(well_id) / checked_version(version)
        meta_path = path / "meta.json"
        if not meta_path.exists():
            if path.is_dir():  # a version directory appears whole (renamed into place), meta and all
                raise DamagedVersion(f"model {well_id}/{version}: meta.json is missing")
            raise ModelStoreError(f"no model version {version!r} for {well_id!r}")
        return ModelVersion(well_id, version, path, parsed_meta(meta_path.read_bytes(), well_id, version))

    def activate(self, well_id: str, version: str) -> None:
        self.load(well_id, version)  # must exist
        with self._activation(well_id):
            _atomic_write(self.well_dir(well_id) / ACTIVE, version.encode())

    def activate_if(self, well_id: str, version: str, expected: str | None) -> bool:
        self.load(well_id, version)
        with self._activation(well_id):
            if self.active_version(well_id) != expected:
                return False
            _atomic_write(self.well_dir(well_id) / ACTIVE, version.encode())
            return True

    @contextmanager
    def _activation(self, well_id: str):
        """Activations of a model one at a time across processes (an exclusive lock on its
        directory), so that :meth:`activate_if`'s check and write are one step."""
        fd = os.open(self.well_dir(well_id), os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            os.close(fd)  # releases the lock

    def delete(self, well_id: str) -> bool:
        """Remove every version of a model and its ACTIVE pointer; whether there was any. The
        directory is first renamed out of the way (one step: a reader finds the whole model or
        none), then removed."""
        base = self.well_dir(well_id)
        doomed = self.root / f".deleted-{well_id}-{os.getpid()}-{time.time_ns()}"
        try:
            os.rename(base, doomed)
        except FileNotFoundError:
            return False
        shutil.rmtree(doomed, ignore_errors=True)
        return True

    def active_version(self, well_id: str) -> str | None:
        try:
            text = (self.well_dir(well_id) / ACTIVE).read_text().strip()
        except FileNotFoundError:
            return None
        return text or None


def wells_store(settings, redis=None) -> Store:
    """The wells' model store that ``settings`` (service.settings.Settings) name: the directory
    ``MODEL_DIR``, or with ``MODEL_STORE=s3`` the bucket (its active pointers in ``redis``, by
    default a client of ``REDIS_URL``). The fleet model is never here: it has a directory of its own."""
    if settings.model_store == "dir":
        return ModelStore(settings.model_dir)
    from .s3 import S3Store  # noqa: PLC0415  (boto3 is imported only where a bucket is used)

    if redis is None:
        if not settings.redis_url:
            raise ValueError("MODEL_STORE=s3 keeps the active versions in Redis: set REDIS_URL")
        from redis import Redis  # noqa: PLC0415

        redis = Redis.from_url(settings.redis_url, socket_connect_timeout=1.0, socket_timeout=5.0,
                               health_check_interval=5)
    return S3Store.connect(settings.s3_endpoint_url, settings.s3_bucket, settings.s3_prefix, redis)


# an absolute path in a message: a "/" that starts no URL's host and follows no word
_ABSOLUTE_PATH = re.compile(r"(?<![\w.~:/-])/[^\s'\"():,;]+")


def without_paths(text: str, *roots: Path | str) -> str:
    """``text`` (an error's message, for a client) without absolute paths: a path in one of the
    stores ``roots`` shown relative to its store (``w1/v0001``), any other by its last part. Where
    the service's files lie is nothing a client needs to know."""
    for root in roots:
        for form in {os.fspath(root), os.fspath(Path(root).resolve())}:
            if os.path.isabs(form) and form != "/":
                text = text.replace(form.rstrip("/") + "/", "").replace(form, ".")
    return _ABSOLUTE_PATH.sub(lambda m: os.path.basename(m.group().rstrip("/")) or "/", text)


def well_digest(well: dict) -> str:
    """A digest of the well a model is trained for, in its canonical SI form
    (:func:`rodpump.wells.well_to_dict`), its name left out: a model's meta records it, and a model
    whose well's registered parameters no longer give this digest is not the well's model."""
    physics = {k: v for k, v in well.items() if k != "name"}
    return hashlib.sha256(json.dumps(physics, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
