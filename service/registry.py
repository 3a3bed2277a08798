"""ONNX sessions of the model store, cached per (model, version), the ``max_sessions`` most
recently used (an LRU: a session holds its whole graph in memory, and a version no longer served
is dropped once that many others were used since).

Each diagnosis checks the model's ACTIVE pointer (one small file, re-read only when a stat says
it was replaced) and uses the cached session of that version, loading it on first use; a newly
activated version is picked up without a restart, and requests already holding the previous
session finish with it. With a shared store (MODEL_STORE=s3) the pointer is a Redis key, read
again once ``refresh_s`` have passed since this process last read it: an activation by a worker
or another API process is served here within that time, and the session of the version it
replaced is dropped then. A version's ONNX model is fetched from the bucket once, when its
session is made.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import onnxruntime as ort

from modelstore import ACTIVE, FLEET, FLEET_LOADS, DamagedVersion, ModelStore, ModelStoreError, Store, without_paths
from rodpump.conditions import CONDITION_IDS, LOADS_ALIKE, SHAPE_ALIKE
from rodpump.confidence import ood_from_meta
from rodpump.features import DESCRIBED_STATIC_LOADS, FEATURE_VERSION

from .errors import ApiError

log = logging.getLogger("rodpump.service")


@dataclass(frozen=True)
class LoadedModel:
    name: str
    version: str
    meta: dict
    session: ort.InferenceSession
    fleet: bool = False  # the fleet model (from its own store), not the model of a well named so

    @property
    def label(self) -> str:
        """How a diagnosis names the model: the well model's version, or ``fleet``."""
        return "fleet" if self.fleet else self.version

    @cached_property
    def temperature(self) -> float:
        """The calibration temperature of the model's probabilities (1 for a model trained before
        it had one: its probabilities served as they come)."""
        calibration = self.meta.get("probability_calibration") or {}
        return float(calibration.get("temperature", 1.0)) if calibration.get("method") == "temperature" else 1.0

    @cached_property
    def ood(self) -> dict | None:
        """The out-of-distribution score's parameters as arrays (rodpump.confidence.ood_scores),
        made once per loaded version; None for a model trained before it had them."""
        return ood_from_meta(self.meta.get("ood"))

    @cached_property
    def condition_prior(self) -> np.ndarray | None:
        """The prior of the model's classes, in their order (rodpump.confidence.prior_adjusted),
        where its metadata gives one (the fleet model: rodpump.conditions.FIELD_PREVALENCE);
        None for the even prior of its training set."""
        prior = self.meta.get("condition_prior")
        if not prior:
            return None
        return np.array([float(prior.get(c, 1.0)) for c in self.meta.get("classes", CONDITION_IDS)])

    @cached_property
    def alike(self) -> list[list[int]]:
        """The groups of its classes a model whose features carry no static loads (the fleet
        model's ``shape`` set) cannot tell apart, as class indices
        (rodpump.conditions.SHAPE_ALIKE; rodpump.confidence.answered); fewer for one that reads
        each card against its described string's loads (``shape_loads``: LOADS_ALIKE); none for a
        model normalised by its own well's static loads."""
        static = self.meta.get("static_loads")
        groups = SHAPE_ALIKE if not static else LOADS_ALIKE if static == DESCRIBED_STATIC_LOADS else ()
        classes = list(self.meta.get("classes", CONDITION_IDS))
        return [[classes.index(c) for c in group if c in classes] for group in groups]

    def predict(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        labels, probabilities = self.session.run(
            ["label", "probabilities"], {"features": np.asarray(features, dtype=np.float32)}
        )
        return labels.astype(int), probabilities


class ModelRegistry:
    """Well models from ``wells`` (a model store, or the root of a directory store); the fleet
    model from ``fleet_root`` (by default the one shipped with the code), a directory store of its
    own: a well may be named ``fleet``, and its model must not answer for the others. No
    ``fleet_root``: no fleet model. At most ``max_sessions`` versions (and refusals of broken ones)
    are kept, the least recently used dropped first. ``refresh_s`` [s]: how long the active version
    of a shared store's model is taken as read (a directory's pointer is checked on every use)."""

    def __init__(self, wells: Store | Path, fleet_root: Path | None = None, max_sessions: int = 64,
                 refresh_s: float = 2.0):
        self.store = wells if isinstance(wells, Store) else ModelStore(wells)
        if fleet_root is not None and isinstance(self.store, ModelStore) and \
                Path(fleet_root).resolve() == self.store.root.resolve():
            raise ValueError(f"the fleet model's store {fleet_root} must not be the wells' store (MODEL_DIR): "
                             "a well named 'fleet' would take its place")
        self.fleet_store = ModelStore(fleet_root) if fleet_root is not None else None
        if max_sessions < 1:
            raise ValueError("max_sessions must be at least 1")
        self.max_sessions = max_sessions
        self.refresh_s = refresh_s
        self._cache: OrderedDict[tuple[bool, str, str], LoadedModel | ApiError] = OrderedDict()
        self._pointers: dict[tuple[Path, str], tuple[tuple[int, ...], str | None]] = {}
        self._pointer_paths: dict[tuple[Path, str], str] = {}
        self._shared_pointers: dict[str, tuple[float, str | None]] = {}  # well -> (read at [s, monotonic], version)
        self._lock = threading.Lock()
        self._loading: dict[tuple[bool, str, str], threading.Lock] = {}  # a lock per model being loaded

    def _paths_hidden(self, text: str) -> str:
        return without_paths(text, *(s.root for s in (self.store, self.fleet_store) if isinstance(s, ModelStore)))

    def _active_version(self, store: Store, name: str) -> str | None:
        if not isinstance(store, ModelStore):
            return self._shared_active_version(store, name)
        return self._directory_active_version(store, name)

    def _shared_active_version(self, store: Store, name: str) -> str | None:
        """A shared store's pointer, read again once ``refresh_s`` have passed (a Redis round trip
        per well and batch would cost the intake more than the diagnosis); where it moved, the
        sessions of the well's other versions are dropped."""
        now = time.monotonic()
        cached = self._shared_pointers.get(name)
        if cached is not None and now - cached[0] < self.refresh_s:
            return cached[1]
        version = store.active_version(name)
        self._shared_pointers[name] = (now, version)
        if cached is not None and cached[1] != version:
            with self._lock:
                for key in [k for k in self._cache if not k[0] and k[1] == name and k[2] != version]:
                    del self._cache[key]
        return version

    def _directory_active_version(self, store: ModelStore, name: str) -> str | None:
        """``store.active_version(name)``, read again only when the pointer file was replaced
        (activation renames a new file into place: new times, often another inode); a stat costs a
        tenth of reading the file, on every batch of cards."""
        key = (store.root, name)
        path = self._pointer_paths.get(key)
        if path is None:  # pathlib's joins cost ten times the stat itself
            path = self._pointer_paths[key] = os.fspath(store.well_dir(name) / ACTIVE)
        try:
            status = os.stat(path)
        except FileNotFoundError:
            return None
        stamp = (status.st_ino, status.st_mtime_ns, status.st_ctime_ns, status.st_size)
        cached = self._pointers.get(key)
        if cached is not None and cached[0] == stamp:
            return cached[1]
        version = store.active_version(name)  # replaced since the stat: the next stat differs
        self._pointers[key] = (stamp, version)
        return version

    def _session(self, onnx: bytes) -> ort.InferenceSession:
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        # A cold load is paid by the cards waiting on it: onnxruntime's graph rewrites take most of
        # a session's creation (6 ms of 8 for the fleet model) and gain nothing on these small
        # graphs (the same run time, the same outputs).
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
        # Hundreds of sessions stay loaded (MODEL_SESSIONS): without onnxruntime's memory arena and
        # its planned buffers a session holds a third less memory, and these graphs' few small
        # tensors are allocated as fast without them
        options.enable_cpu_mem_arena = False
        options.enable_mem_pattern = False
        return ort.InferenceSession(onnx, options, providers=["CPUExecutionProvider"])

    def get(self, name: str, version: str, fleet: bool = False) -> LoadedModel:
        """Well ``name``'s ``version``, or with ``fleet`` the fleet model's.

        A model not yet loaded is loaded once, however many threads ask for it at once, and
        outside the registry's lock: the other micro-batch in flight is not held up by a load
        it does not need."""
        key = (fleet, name, version)
        with self._lock:  # uncontended, a fraction of a microsecond; the LRU's order needs it
            model = self._cache.get(key)
            if model is not None:
                self._cache.move_to_end(key)
            else:
                loading = self._loading.setdefault(key, threading.Lock())
        if model is None:
            with loading:  # one load per model: those who came meanwhile find it cached
                with self._lock:
                    model = self._cache.get(key)
                if model is None:
                    try:
                        model = self._load(name, version, fleet)
                    except BaseException:
                        with self._lock:
                            self._loading.pop(key, None)
                        raise
                    with self._lock:  # cached as its load lock goes: no one comes between to load it again
                        self._cache[key] = model
                        self._loading.pop(key, None)
                        while len(self._cache) > self.max_sessions:
                            self._cache.popitem(last=False)  # the least recently used
        if isinstance(model, ApiError):
            raise ApiError(model.status, model.code, model.message)  # a fresh one: no growing traceback
        return model

    def _load(self, name: str, version: str, fleet: bool) -> LoadedModel | ApiError:
        """The version read from its store and made a session (:meth:`_loaded`); a store that
        cannot be read raises its 503, not kept: the store may come back."""
        store = self.fleet_store if fleet else self.store
        try:
            stored = store.load(name, version)
            onnx = store.read_onnx(stored) if stored.meta.get("feature_version") == FEATURE_VERSION \
                else b""  # an outdated model is refused by its meta alone (_loaded)
        except DamagedVersion as exc:  # the version cannot serve, whatever the store: kept as such
            log.error("%s", exc)
            return ApiError(503, "model_invalid", f"{exc}; retrain the well or activate another version")
        except (ModelStoreError, OSError) as exc:
            message = self._paths_hidden(str(exc))
            raise ApiError(503, "model_store_unavailable", f"model {name}/{version}: {message}") from None
        return self._loaded(name, version, stored, onnx, fleet)

    def _loaded(self, name: str, version: str, stored, onnx: bytes, fleet: bool) -> LoadedModel | ApiError:
        """The version's session, or the error that keeps it from serving (trained on features
        this service does not compute, or a file onnxruntime cannot run as the meta describes).
        A version's files never change once written, so the error is kept as well: a broken model
        is not checked again for every batch."""
        trained_on = stored.meta.get("feature_version")
        if trained_on != FEATURE_VERSION:
            return ApiError(503, "model_outdated", f"model {name}/{version} was trained on feature version "
                            f"{trained_on}, this service computes {FEATURE_VERSION}")
        try:
            session = self._session(onnx)
        except Exception as exc:  # onnxruntime's own errors: a file that is not a model it can run
            error = ApiError(503, "model_invalid", f"model {name}/{version} cannot be loaded: {exc}")
        else:
            width, expected = session.get_inputs()[0].shape[-1], stored.meta.get("n_features")
            if not isinstance(width, int) or expected in (None, width):
                # the out-of-distribution parameters as arrays at once: as meta.json's lists of
                # Python floats (a covariance of the features, k x k) they would hold several
                # times their size for as long as the version stays loaded
                meta = stored.meta | {"ood": ood_from_meta(stored.meta.get("ood"))}
                return LoadedModel(name, version, meta, session, fleet)
            error = ApiError(503, "model_invalid", f"model {name}/{version} takes {width} features, "
                             f"its meta.json says {expected}")
        log.error("%s", error.message)
        return error

    def forget(self, well_id: str) -> None:
        """Drop the sessions and the pointer of a well's model (it was deleted)."""
        with self._lock:
            for key in [k for k in self._cache if not k[0] and k[1] == well_id]:
                del self._cache[key]
            self.activated(well_id)

    def activated(self, well_id: str) -> None:
        """Forget the well's pointer as read (this process changed it): the next use reads it."""
        self._shared_pointers.pop(well_id, None)
        if isinstance(self.store, ModelStore):
            self._pointers.pop((self.store.root, well_id), None)

    def active(self, well_id: str) -> LoadedModel | None:
        """The well's active model, if it has one."""
        version = self._active_version(self.store, well_id)
        return None if version is None else self.get(well_id, version)

    def _active_fleet(self, name: str = FLEET) -> LoadedModel | None:
        if self.fleet_store is None:
            return None
        version = self._active_version(self.fleet_store, name)
        return None if version is None else self.get(name, version, fleet=True)

    def for_well(self, well_id: str) -> LoadedModel:
        """The well's active model, else the fleet model that reads its cards against its rod
        string and pump (:meth:`fleet` with ``described``)."""
        return self.active(well_id) or self.fleet(described=True, well_id=well_id)

    def fleet(self, described: bool = False, well_id: str | None = None) -> LoadedModel:
        """The fleet model; with ``described`` (the card comes with its well's rod string and pump)
        the one that reads each card against their static loads (FLEET_LOADS), where the fleet's
        store has it."""
        model = (described and self._active_fleet(FLEET_LOADS)) or self._active_fleet()
        if model is None:
            of = f" for well {well_id!r}" if well_id is not None else ""
            raise ApiError(503, "no_model", f"no model{of} and no fleet model in the store (run `rodpump train-fleet`)")
        if not described and model.meta.get("static_loads") == DESCRIBED_STATIC_LOADS:
            # a fleet store whose card model reads loads against a string: this card came without one
            raise ApiError(503, "no_model", f"the fleet model {model.name}/{model.version} reads a card against its "
                           "rod string and pump, which this card did not come with (send `well`)")
        return model
