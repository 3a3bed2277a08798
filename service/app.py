"""The FastAPI application factory."""

from __future__ import annotations

import gc
import logging
from contextlib import asynccontextmanager

from fastapi import FastAPI
from redis import Redis

from modelstore import wells_store

from .batching import CardBatcher
from .deps import AuthenticationMiddleware, Intake
from .errors import install_handlers
from .limits import BodyLimitMiddleware, BodyTimeoutMiddleware, HeaderLimitMiddleware
from .metrics import Metrics, MetricsMiddleware
from .openapi import install_openapi
from .registry import ModelRegistry
from .routes import cards, docs, health, jobs, metrics, models, simulations, wells
from .services import diagnose_submitted
from .settings import Settings, get_settings

log = logging.getLogger("rodpump.service")


def connect_redis(url: str) -> Redis:
    """A client that fails fast while Redis is down and reconnects by itself when it is back."""
    return Redis.from_url(url, socket_connect_timeout=1.0, socket_timeout=5.0, health_check_interval=5)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        if not settings.redis_url:
            raise RuntimeError("REDIS_URL is not set (rodpump serve sets it after starting its own Redis)")
        app.state.redis = connect_redis(settings.redis_url)
        app.state.batcher = CardBatcher(lambda items: diagnose_submitted(
            app.state.redis, app.state.registry, settings, app.state.metrics, items),
            timeout_s=settings.intake_timeout_s, in_flight=settings.intake_batches_in_flight)
        app.state.batcher.start()
        app.state.intake = Intake(app.state.batcher, app.state.redis, settings, app.state.registry, app.state.metrics)
        # Everything imported and built so far lives as long as the process. Left to the cyclic
        # garbage collector, every full collection walks all of it again (about 50 ms here, once
        # a second under load: the intake's whole p99); frozen, the collector skips it.
        if hasattr(app.state.registry.store, "ensure_bucket"):
            try:  # a fresh MinIO has no bucket yet; readiness says so if it cannot be made
                app.state.registry.store.ensure_bucket()
            except Exception as exc:  # noqa: BLE001  (logged; /readyz answers 503 until it can)
                log.warning("model store: %s", exc)
        gc.collect()
        gc.freeze()
        if not settings.key_roles:
            log.warning("*** NO API KEYS CONFIGURED: the API is OPEN to anyone who can reach it. "
                        "Set API_KEYS=key:role,... (roles scada, viewer, operator, admin). ***")
        try:
            yield
        finally:
            await app.state.batcher.stop()
            app.state.redis.close()

    app = FastAPI(
        title="rodpump",
        version="1",
        description="Online diagnosis of sucker-rod pumped wells: wells, simulations, jobs.",
        lifespan=lifespan,
        docs_url=None,  # /docs and /redoc with the package's own assets (service/routes/docs.py)
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.metrics = Metrics(app)
    install_handlers(app)
    # the wells' store: MODEL_DIR, or a bucket shared with other machines (its pointers in Redis:
    # a client of its own, made here since the registry is; it connects on first use)
    well_models = wells_store(settings, connect_redis(settings.redis_url) if settings.model_store == "s3" and
                              settings.redis_url else None)
    app.state.registry = ModelRegistry(well_models, settings.fleet_model_dir, settings.model_sessions,
                                       settings.model_refresh_s)
    # routes are matched in order: the probes and the SCADA card intake, the hot paths, first
    app.include_router(health.router)
    app.router.routes.extend(cards.intake_routes)  # Starlette routes (service/routing.py)
    for router in (cards.router, wells.router, models.router, simulations.router, jobs.router, metrics.router,
                   docs.router):
        app.include_router(router)
    docs.mount_assets(app)
    install_openapi(app)
    # Middleware added last runs first: headers (size, then the key) are checked before anything
    # reads the body, whose time and then size are bounded as it is read.
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes,
                       limits={"/v1/cards:batch": settings.batch_body_bytes})
    app.add_middleware(BodyTimeoutMiddleware, timeout_s=settings.body_timeout_s)
    # the probes and the API's documentation (its pages, their assets, the document) need no key
    open_paths = {"/healthz", "/readyz", "/docs", "/redoc", app.openapi_url} | (
        set() if settings.metrics_require_key else {"/metrics"})
    app.add_middleware(AuthenticationMiddleware, key_roles=settings.key_roles, open_paths=open_paths - {None},
                       open_prefixes=(docs.ASSETS_PATH + "/",))
    app.add_middleware(HeaderLimitMiddleware, max_bytes=settings.max_header_bytes)
    app.add_middleware(MetricsMiddleware, metrics=app.state.metrics)
    return app
