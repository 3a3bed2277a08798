"""LeanRoute answers as FastAPI's own routes do: each case is posted to a LeanRoute endpoint and to
its twin, the same endpoint on an ordinary APIRoute, and the answers must be equal. Routes with
parameter kinds the lean handler does not resolve are refused when they are built."""

from __future__ import annotations

import asyncio
import inspect
from typing import Annotated

import httpx
import pytest
from fastapi import APIRouter, Depends, FastAPI, Header, Path, Query, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel

from service.errors import ApiError, install_handlers
from service.routing import LeanRoute


async def key_check(request: Request) -> str:
    if request.headers.get("x-api-key") != "secret":
        raise ApiError(401, "unauthenticated", "an API key is required")
    return "scada"


async def other_key_check(request: Request) -> str:
    return "override"


Role = Annotated[str, Depends(key_check)]
WellId = Annotated[str, Path(pattern=r"^[a-z0-9-]{1,8}$")]


async def endpoint(well_id: WellId, request: Request, role: Role,
                   quantify: Annotated[bool, Query()] = False, limit: Annotated[int, Query(ge=1)] = 5,
                   ) -> JSONResponse:
    return JSONResponse({"well_id": well_id, "role": role, "quantify": quantify, "limit": limit,
                         "method": request.method})


async def required_query(code: Annotated[str, Query(min_length=2)]) -> JSONResponse:
    return JSONResponse({"code": code})


async def guarded(request: Request) -> JSONResponse:
    return JSONResponse({"method": request.method})


def make_app() -> FastAPI:
    app = FastAPI()
    install_handlers(app)
    lean = APIRouter(route_class=LeanRoute)
    plain = APIRouter()
    for router, prefix in ((lean, "/lean"), (plain, "/plain")):
        router.add_api_route(prefix + "/wells/{well_id}", endpoint, methods=["POST"])
        router.add_api_route(prefix + "/codes", required_query, methods=["GET"])
        router.add_api_route(prefix + "/guarded", guarded, methods=["GET"], dependencies=[Depends(key_check)])
        app.include_router(router)
    return app


class Client:
    """HTTP requests to an app in this process (httpx's ASGI transport)."""

    def __init__(self, app: FastAPI):
        self.app = app

    def request(self, method: str, path: str, **kwargs) -> httpx.Response:
        async def send():
            transport = httpx.ASGITransport(app=self.app)
            async with httpx.AsyncClient(transport=transport, base_url="http://test") as client:
                return await client.request(method, path, **kwargs)

        return asyncio.run(send())

    def post(self, path: str, **kwargs) -> httpx.Response:
        return self.request("POST", path, **kwargs)


@pytest.fixture(scope="module")
def client():
    return Client(make_app())


CASES = [
    ("POST", "/wells/w-1", {}, {"x-api-key": "secret"}),
    ("POST", "/wells/w-1", {"quantify": "true", "limit": "7"}, {"x-api-key": "secret"}),
    ("POST", "/wells/w-1", {"quantify": "1"}, {"x-api-key": "secret"}),
    ("POST", "/wells/w-1", {"quantify": ""}, {"x-api-key": "secret"}),
    ("POST", "/wells/w-1", {"quantify": "maybe"}, {"x-api-key": "secret"}),
    ("POST", "/wells/w-1", {"limit": "0"}, {"x-api-key": "secret"}),
    ("POST", "/wells/BAD_ID!", {}, {"x-api-key": "secret"}),
    ("POST", "/wells/BAD_ID!", {"quantify": "maybe"}, {}),  # the key check comes first: 401
    ("POST", "/wells/w-1", {}, {}),
    ("GET", "/wells/w-1", {}, {"x-api-key": "secret"}),  # 405
    ("GET", "/codes", {}, {}),  # a required query parameter missing
    ("GET", "/codes", {"code": "x"}, {}),
    ("GET", "/codes", {"code": "xy"}, {}),
    ("GET", "/guarded", {}, {}),  # a route's dependencies=[...]: run, not passed
    ("GET", "/guarded", {}, {"x-api-key": "secret"}),
]


@pytest.mark.parametrize("method, path, params, headers", CASES)
def test_a_lean_route_answers_as_fastapis_own(client, method, path, params, headers):
    lean = client.request(method, "/lean" + path, params=params, headers=headers)
    plain = client.request(method, "/plain" + path, params=params, headers=headers)
    assert (lean.status_code, lean.json()) == (plain.status_code, plain.json())


def test_the_lean_route_validates_what_it_declares(client):
    ok = client.post("/lean/wells/w-1", params={"quantify": "yes"}, headers={"x-api-key": "secret"})
    assert ok.json() == {"well_id": "w-1", "role": "scada", "quantify": True, "limit": 5, "method": "POST"}
    bad = client.post("/lean/wells/BAD_ID!", headers={"x-api-key": "secret"}).json()["error"]
    assert bad["code"] == "invalid_request" and bad["field"] == "well_id"
    assert client.post("/lean/wells/BAD_ID!").status_code == 401


def sync_key_check() -> str:
    return "override"


@pytest.mark.parametrize("override", [other_key_check, sync_key_check, lambda: "override"])
def test_dependency_overrides_are_honoured_whatever_their_signature(override):
    app = make_app()
    app.dependency_overrides[key_check] = override
    assert Client(app).post("/lean/wells/w-1").json()["role"] == "override"


runs: list[str] = []


async def counted(request: Request) -> str:
    runs.append(request.url.path)
    return "scada"


async def twice(role: Annotated[str, Depends(counted)]) -> JSONResponse:
    return JSONResponse({"role": role})


def test_a_dependency_declared_twice_runs_once_a_request():
    app = FastAPI()
    router = APIRouter(route_class=LeanRoute)
    router.add_api_route("/twice", twice, methods=["GET"], dependencies=[Depends(counted)])
    app.include_router(router)
    runs.clear()
    assert Client(app).request("GET", "/twice").json() == {"role": "scada"} and runs == ["/twice"]


def test_the_openapi_of_a_lean_route_is_fastapis():
    spec = make_app().openapi()
    lean, plain = spec["paths"]["/lean/wells/{well_id}"]["post"], spec["paths"]["/plain/wells/{well_id}"]["post"]
    assert lean["parameters"] == plain["parameters"]
    assert {p["name"] for p in lean["parameters"]} == {"well_id", "quantify", "limit"}


class Body(BaseModel):
    value: int


async def with_header(x_token: Annotated[str, Header()]) -> JSONResponse:
    return JSONResponse({})


async def with_body(body: Body) -> JSONResponse:
    return JSONResponse({})


def sync_check(request: Request) -> None:
    return None


async def with_sync_dependency(_: Annotated[None, Depends(sync_check)]) -> JSONResponse:
    return JSONResponse({})


async def with_list_query(ids: Annotated[list[str], Query()]) -> JSONResponse:
    return JSONResponse({})


async def with_optional_list_query(ids: Annotated[list[str] | None, Query()] = None) -> JSONResponse:
    return JSONResponse({})


class Filters(BaseModel):
    a: int = 1


async def with_query_model(filters: Annotated[Filters, Query()]) -> JSONResponse:
    return JSONResponse({})


async def with_validated_default(n: Annotated[int, Query(ge=10, validate_default=True)] = 1) -> JSONResponse:
    return JSONResponse({})


async def with_limited_dependency(_: Annotated[str, Depends(key_check, max_concurrency=1)]) -> JSONResponse:
    return JSONResponse({})


def returns_a_dict() -> dict:
    return {}


UNSUPPORTED = [with_header, with_body, with_sync_dependency, with_list_query, with_optional_list_query,
               with_query_model, with_validated_default, returns_a_dict]
if "max_concurrency" in inspect.signature(Depends).parameters:
    UNSUPPORTED.append(with_limited_dependency)


@pytest.mark.parametrize("unsupported", UNSUPPORTED)
def test_parameter_kinds_it_does_not_resolve_are_refused_when_built(unsupported):
    router = APIRouter(route_class=LeanRoute)
    with pytest.raises(TypeError, match="LeanRoute"):
        router.add_api_route("/x", unsupported, methods=["POST"])


def test_an_inclusions_dependencies_are_run():
    app = FastAPI()
    install_handlers(app)
    router = APIRouter(route_class=LeanRoute)
    router.add_api_route("/open", guarded, methods=["GET"])
    app.include_router(router, prefix="/guarded", dependencies=[Depends(key_check)])
    client = Client(app)
    assert client.request("GET", "/guarded/open").status_code == 401
    assert client.request("GET", "/guarded/open", headers={"x-api-key": "secret"}).status_code == 200
