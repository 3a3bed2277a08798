"""A lean route class for the SCADA card intake, the one hot path of the API.

FastAPI's generic request handling (telemetry hooks, the dependency solver's per-request
introspection, exit stacks per dependency) costs about as much per posted card as the card's
diagnosis does. :class:`LeanRoute` is FastAPI's documented extension point, a custom
``APIRoute`` with its own route handler: the endpoint keeps its declared parameters (so
OpenAPI, the security schemes and the error answers stay what FastAPI makes of them), and the
handler resolves just the kinds the intake uses, in FastAPI's order: the dependencies first
(the API-key check, each once a request), then path and query parameters, validated by
FastAPI's own fields. A route with any other kind of parameter is refused when it is built, not
served differently. While ``app.dependency_overrides`` replaces one of a route's dependencies
(in tests), the route is served by FastAPI's own handler. FastAPI's telemetry spans for
dependencies and endpoint are not made for these routes.
"""

from __future__ import annotations

import inspect
import types
from typing import Any, Callable, Coroutine, Union, get_args, get_origin, get_type_hints

from fastapi import Request, Response
from fastapi.dependencies.models import Dependant
from fastapi.exceptions import RequestValidationError
from fastapi.routing import APIRoute
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

try:  # FastAPI >= 0.16x builds an included route's handler with its router's context (prefix, dependencies)
    from fastapi.routing import _effective_route_context_var
except ImportError:  # older FastAPI copies included routes: the route itself is the context
    _effective_route_context_var = None

_UNSUPPORTED = ("header_params", "cookie_params", "body_params", "websocket_param_name",
                "http_connection_param_name", "response_param_name", "background_tasks_param_name",
                "security_scopes_param_name")
_SEQUENCES = (list, set, tuple, frozenset)


def _takes_many(annotation: Any) -> bool:
    """A sequence or a model (query parameter models), alone or in a union (``list[str] | None``)."""
    if annotation in _SEQUENCES or get_origin(annotation) in _SEQUENCES:
        return True
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return True
    if get_origin(annotation) in (Union, types.UnionType):
        return any(_takes_many(arg) for arg in get_args(annotation))
    return False


def _check_supported(dependant: Dependant, where: str) -> None:
    kinds = [kind for kind in _UNSUPPORTED if getattr(dependant, kind, None)]
    if kinds:
        raise TypeError(f"LeanRoute {where}: unsupported parameter kinds {kinds}")
    for field in [*dependant.path_params, *dependant.query_params]:
        if _takes_many(field.field_info.annotation) or field.field_info.validate_default:
            raise TypeError(f"LeanRoute {where}: parameter {field.name} is a sequence or a model, or validates "
                            "its default")


def _missing(loc: tuple[str, str]) -> dict:
    return {"type": "missing", "loc": loc, "msg": "Field required", "input": None}


class LeanRoute(APIRoute):
    """Endpoints ``async def`` returning a ``Response`` (nothing is serialised for them), with a
    ``Request``, path and scalar query parameters, and dependencies that are ``async def`` of the
    request alone."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        context = _effective_route_context_var.get() if _effective_route_context_var is not None else None
        route = context if context is not None and context.original_route is self else self
        dependant = route.dependant
        _check_supported(dependant, self.path)
        returns = get_type_hints(self.endpoint).get("return")
        if not inspect.iscoroutinefunction(self.endpoint) or not (
                isinstance(returns, type) and issubclass(returns, Response)):
            raise TypeError(f"LeanRoute {self.path}: the endpoint must be an async def returning a Response")
        for sub in dependant.dependencies:
            _check_supported(sub, f"{self.path} dependency {sub.name}")
            if (sub.path_params or sub.query_params or sub.dependencies or not sub.request_param_name
                    or getattr(sub, "scope", None) == "lifespan" or getattr(sub, "concurrency", None) is not None
                    or not inspect.iscoroutinefunction(sub.call)):
                raise TypeError(f"LeanRoute {self.path}: dependency {sub.name} must be an async def of the "
                                "request alone")
        dependencies = [(sub.name, sub.call, sub.request_param_name, sub.use_cache) for sub in dependant.dependencies]
        calls = {call for _, call, _, _ in dependencies}
        overrides = route.dependency_overrides_provider
        stock = super().get_route_handler()  # FastAPI's own, for overridden dependencies
        path_fields = [(field, ("path", field.alias)) for field in dependant.path_params]
        query_fields = [(field, ("query", field.alias)) for field in dependant.query_params]
        request_name = dependant.request_param_name
        endpoint = dependant.call

        async def handler(request: Request) -> Response:
            if overrides is not None and overrides.dependency_overrides and not calls.isdisjoint(
                    overrides.dependency_overrides):
                return await stock(request)
            values: dict[str, Any] = {}
            solved: dict = {}
            for name, call, request_param, use_cache in dependencies:  # FastAPI's order: dependencies first
                if use_cache and call in solved:
                    value = solved[call]
                else:
                    value = solved[call] = await call(**{request_param: request})
                if name is not None:  # a route's or router's dependencies=[...] are run, not passed
                    values[name] = value
            errors: list = []
            for field, loc in path_fields:
                value, field_errors = field.validate(request.path_params[field.alias], loc=loc)
                values[field.name] = value
                errors += field_errors or []  # FastAPI < 0.12x answers None for no errors
            if query_fields:
                query = request.query_params if request.scope.get("query_string") else {}
                for field, loc in query_fields:
                    raw = query.get(field.alias, PydanticUndefined)
                    if raw is PydanticUndefined:
                        if field.field_info.is_required():
                            errors.append(_missing(loc))
                        else:
                            values[field.name] = field.get_default()
                        continue
                    value, field_errors = field.validate(raw, loc=loc)
                    values[field.name] = value
                    errors += field_errors or []
            if errors:
                raise RequestValidationError(errors)
            if request_name:
                values[request_name] = request
            return await endpoint(**values)

        return handler
