"""The wells' models in an S3-compatible bucket (AWS S3, MinIO), shared by API processes and
workers on several machines; the active versions in Redis, which they share already. Layout, under
the prefix::

    <well_id>/onnx/<sha256>.onnx       a version's ONNX model, named by its content
    <well_id>/<version>/meta.json      the version's meta: that it is there makes the version

    Redis  rodpump:model:<bucket>/<prefix><well_id>:active    the active version's name

An S3 PUT replaces an object whole (a reader gets the old object or the new one), so a version is
written as two PUTs: the ONNX object first, then the meta.json that makes the version visible,
with ``If-None-Match: *``: a conditional write, refused (412) where another writer took that
version number meanwhile, which then takes the next number. The ONNX object is named by its
digest, so writers racing for a number never overwrite each other's model.

The active pointer is one Redis key per well: ``SET`` to activate, ``WATCH``/``MULTI`` around
the compare and the set for :meth:`S3Store.activate_if` (docs/models.md says why Redis rather
than a conditional write of a pointer object). Credentials come from boto3's own chain (the
standard ``AWS_ACCESS_KEY_ID``/``AWS_SECRET_ACCESS_KEY`` variables, a profile, an instance role).
"""

from __future__ import annotations

import hashlib
import json
import time
import uuid
from contextlib import contextmanager
from pathlib import PurePosixPath

import boto3
from botocore.config import Config
from botocore.exceptions import BotoCoreError, ClientError
from redis import Redis
from redis.exceptions import WatchError

from . import (ModelStoreError, ModelVersion, Store, VERSION_PATTERN, checked_name, checked_version, next_version,
                parsed_meta)

POINTER = "rodpump:model:{}:active"  # the model's place in the bucket: stores of other buckets or prefixes may share a Redis
# a few seconds to connect, a model's GET well within the read timeout; botocore's standard
# retries for throttling and dropped connections; path-style URLs (MinIO, moto: no bucket DNS)
CLIENT_CONFIG = Config(connect_timeout=3, read_timeout=20, retries={"max_attempts": 4, "mode": "standard"},
                       s3={"addressing_style": "path"}, signature_version="s3v4")
MISSING = {"NoSuchKey", "404", "NotFound"}
TAKEN = {"PreconditionFailed", "412", "ConditionalRequestConflict", "409"}


@contextmanager
def _bucket_errors(what: str):
    """Errors of the bucket (unreachable, refused, throttled) as :class:`ModelStoreError`, so the
    service answers them as it answers a directory it cannot read."""
    try:
        yield
    except ClientError as exc:
        error = exc.response.get("Error", {})
        raise ModelStoreError(f"{what}: {error.get('Code', 'error')} {error.get('Message', '')}".strip()) from None
    except BotoCoreError as exc:
        raise ModelStoreError(f"{what}: {exc}") from None


def _code(exc: ClientError) -> str:
    return str(exc.response.get("Error", {}).get("Code", ""))


class S3Store(Store):
    """Well models in ``bucket`` under ``prefix`` (through ``client``, a boto3 S3 client), their
    active versions in ``redis``."""

    def __init__(self, client, bucket: str, prefix: str, redis: Redis):
        self.client, self.bucket, self.redis = client, bucket, redis
        self.prefix = prefix.strip("/") + "/" if prefix.strip("/") else ""

    @classmethod
    def connect(cls, endpoint_url: str | None, bucket: str, prefix: str, redis: Redis) -> "S3Store":
        """A store on the bucket at ``endpoint_url`` (None: AWS's own endpoint)."""
        client = boto3.session.Session().client("s3", endpoint_url=endpoint_url or None, config=CLIENT_CONFIG)
        return cls(client, bucket, prefix, redis)

    def __repr__(self) -> str:
        return f"S3Store(s3://{self.bucket}/{self.prefix})"

    def _pointer(self, well_id: str) -> str:
        return POINTER.format(f"{self.bucket}/{self._well_prefix(well_id)}".rstrip("/"))

    def _well_prefix(self, well_id: str) -> str:
        return f"{self.prefix}{checked_name(well_id)}/"

    def _meta_key(self, well_id: str, version: str) -> str:
        return f"{self._well_prefix(well_id)}{checked_version(version)}/meta.json"

    def _keys(self, prefix: str, delimiter: str | None = None):
        """Every key (or with ``delimiter``, every common prefix) under ``prefix``, page by page."""
        pages = self.client.get_paginator("list_objects_v2").paginate(
            Bucket=self.bucket, Prefix=prefix, **({"Delimiter": delimiter} if delimiter else {}))
        for page in pages:
            if delimiter:
                yield from (p["Prefix"] for p in page.get("CommonPrefixes", []))
            else:
                yield from (o["Key"] for o in page.get("Contents", []))

    def versions(self, well_id: str) -> list[str]:
        base = self._well_prefix(well_id)
        with _bucket_errors(f"listing {well_id}"):
            names = [p[len(base):].rstrip("/") for p in self._keys(base, "/")]
        return sorted(n for n in names if VERSION_PATTERN.fullmatch(n))

    def write_version(self, well_id: str, onnx_bytes: bytes, meta: dict) -> ModelVersion:
        """The ONNX object, then the version's meta.json (the version visible only with both)."""
        digest = hashlib.sha256(onnx_bytes).hexdigest()
        onnx_key = f"{self._well_prefix(well_id)}onnx/{digest}.onnx"
        with _bucket_errors(f"writing {well_id}"):
            self.client.put_object(Bucket=self.bucket, Key=onnx_key, Body=onnx_bytes,
                                   ContentType="application/octet-stream")
            for _ in range(100):  # another writer may take a version number first
                version = next_version(self.versions(well_id))
                full_meta = {**meta, "well_id": well_id, "version": version, "created_at": time.time(),
                             "onnx_sha256": digest}
                try:
                    self.client.put_object(Bucket=self.bucket, Key=self._meta_key(well_id, version),
                                           Body=json.dumps(full_meta, indent=1).encode(),
                                           ContentType="application/json", IfNoneMatch="*")
                except ClientError as exc:
                    if _code(exc) in TAKEN:
                        continue
                    raise
                return ModelVersion(well_id, version, PurePosixPath(self.bucket, self._well_prefix(well_id), version),
                                    full_meta)
        raise ModelStoreError("could not allocate a version number")

    def load(self, well_id: str, version: str) -> ModelVersion:
        key = self._meta_key(well_id, version)
        with _bucket_errors(f"model {well_id}/{version}"):
            try:
                body = self.client.get_object(Bucket=self.bucket, Key=key)["Body"].read()
            except ClientError as exc:
                if _code(exc) in MISSING:
                    raise ModelStoreError(f"no model version {version!r} for {well_id!r}") from None
                raise
        return ModelVersion(well_id, version, PurePosixPath(self.bucket, key).parent,
                            parsed_meta(body, well_id, version))

    def read_onnx(self, stored: ModelVersion) -> bytes:
        key = f"{self._well_prefix(stored.well_id)}onnx/{stored.meta['onnx_sha256']}.onnx"
        with _bucket_errors(f"model {stored.well_id}/{stored.version}"):
            return self.client.get_object(Bucket=self.bucket, Key=key)["Body"].read()

    def activate(self, well_id: str, version: str) -> None:
        self.load(well_id, version)  # must exist
        self.redis.set(self._pointer(well_id), version)

    def activate_if(self, well_id: str, version: str, expected: str | None) -> bool:
        self.load(well_id, version)
        key = self._pointer(well_id)
        with self.redis.pipeline() as pipe:
            while True:
                try:
                    pipe.watch(key)  # the transaction below fails if the pointer changes after this
                    current = pipe.get(key)
                    if (current.decode() if current is not None else None) != expected:
                        return False
                    pipe.multi()
                    pipe.set(key, version)
                    pipe.execute()
                    return True
                except WatchError:  # changed between the read and the write: compare again
                    continue

    def active_version(self, well_id: str) -> str | None:
        value = self.redis.get(self._pointer(well_id))
        return value.decode() if value else None

    def delete(self, well_id: str) -> bool:
        """The pointer first (readers then take the fleet model), then every object of the model."""
        had_pointer = bool(self.redis.delete(self._pointer(well_id)))
        with _bucket_errors(f"deleting {well_id}"):
            keys = list(self._keys(self._well_prefix(well_id)))
            for start in range(0, len(keys), 1000):  # DeleteObjects takes 1,000 keys a request
                self.client.delete_objects(Bucket=self.bucket, Delete={
                    "Objects": [{"Key": k} for k in keys[start:start + 1000]], "Quiet": True})
        return had_pointer or bool(keys)

    def ensure_bucket(self) -> None:
        """Create the bucket where it is missing (a fresh MinIO)."""
        with _bucket_errors(f"bucket {self.bucket}"):
            try:
                self.client.head_bucket(Bucket=self.bucket)
            except ClientError as exc:
                if _code(exc) not in {"404", "NoSuchBucket", "NotFound"}:
                    raise
                try:
                    self.client.create_bucket(Bucket=self.bucket)
                except ClientError as created:  # another process created it meanwhile
                    if _code(created) not in {"BucketAlreadyOwnedByYou", "BucketAlreadyExists"}:
                        raise

    def probe(self) -> None:
        """The bucket there (created if missing) and taking a write: a small object put and removed."""
        self.ensure_bucket()
        key = f"{self.prefix}.ready-{uuid.uuid4().hex}"
        with _bucket_errors(f"bucket {self.bucket}"):
            self.client.put_object(Bucket=self.bucket, Key=key, Body=b"rodpump readiness probe\n")
            self.client.delete_object(Bucket=self.bucket, Key=key)
