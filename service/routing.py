"""The SCADA card intake's routes: plain Starlette routes, documented by FastAPI.

The card intake (``service/routes/cards.py``) is the one hot path of the API. Served by
FastAPI's route handler, an endpoint with declared path, query and dependency parameters costs
about 150 us a request here, one of the request alone still about 105 us; a Starlette route
about 55 us (``docs/architecture.md``). So the intake's routes are Starlette's
:class:`~starlette.routing.Route`, and their endpoints do what FastAPI would: check the API key
first (calling the dependency function, as FastAPI runs dependencies before any parameter),
then read each parameter with a :class:`Parameter`: pydantic validates the raw text with the
same ``Annotated`` type a declared parameter would have, and errors are FastAPI's own
``RequestValidationError`` with FastAPI's locations, so the answer is the service's usual 422.
A :class:`DocumentedRoute` carries the ``APIRoute`` FastAPI would have made of the same endpoint
and options, for the OpenAPI document only (``service/openapi.py``).
Only public API: pydantic's ``TypeAdapter``, Starlette's ``Route``, FastAPI's ``APIRoute`` and
``openapi_extra``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, get_args

from fastapi.exceptions import RequestValidationError
from fastapi.routing import APIRoute
from pydantic import TypeAdapter, ValidationError
from pydantic.fields import FieldInfo
from starlette.requests import Request
from starlette.routing import Match, Route

REQUIRED = object()  # no default: the parameter must be given


@dataclass(frozen=True)
class Parameter:
    """One path or query parameter: ``annotation`` is its ``Annotated[type, Path(...)]`` or
    ``Annotated[type, Query(...)]``, ``default`` what a query parameter not given takes."""

    name: str
    location: Literal["path", "query"]
    annotation: Any
    default: Any = REQUIRED
    adapter: TypeAdapter = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "adapter", TypeAdapter(self.annotation))

    @property
    def required(self) -> bool:
        return self.location == "path" or self.default is REQUIRED

    def _errors(self, errors: list[dict]) -> RequestValidationError:
        return RequestValidationError([{**e, "loc": (self.location, self.name, *e["loc"])} for e in errors])

    def value(self, request: Request) -> Any:
        """The parameter's value in ``request``, validated (422 otherwise)."""
        source = request.path_params if self.location == "path" else request.query_params
        raw = source.get(self.name)
        if raw is None:
            if self.required:
                raise self._errors([{"type": "missing", "loc": (), "msg": "Field required", "input": None}])
            return self.default
        try:
            return self.adapter.validate_python(raw)
        except ValidationError as exc:
            raise self._errors(exc.errors(include_url=False)) from None

    def openapi(self) -> dict:
        """Its OpenAPI parameter object, as FastAPI documents a declared one."""
        info = next((m for m in get_args(self.annotation)[1:] if isinstance(m, FieldInfo)), None)
        schema = {**self.adapter.json_schema(), "title": self.name.replace("_", " ").title()}
        if not self.required:
            schema["default"] = self.default
        document: dict[str, Any] = {"name": self.name, "in": self.location, "required": self.required,
                                    "schema": schema}
        if info is not None and info.description:
            document["description"] = info.description
        examples = getattr(info, "openapi_examples", None)
        if examples:
            document["examples"] = examples
        return document


class DocumentedRoute(Route):
    """A Starlette route for ``endpoint`` (an ``async def`` of the request, returning a
    ``Response``), and in :attr:`openapi_route` the ``APIRoute`` FastAPI would make of it with
    the ``documented`` options (``response_model``, ``responses``, ``openapi_extra``, ``tags``
    ...), which documents it and never serves."""

    def __init__(self, path: str, endpoint, *, methods: list[str], **documented):
        super().__init__(path, endpoint, methods=methods)
        self.openapi_route = APIRoute(path, endpoint, methods=methods, **documented)

    def matches(self, scope):
        match, child_scope = super().matches(scope)
        if match != Match.NONE:  # as FastAPI's routes do: the route, whose template the metrics count by
            child_scope["route"] = self
        return match, child_scope
