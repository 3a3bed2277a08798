"""Bounds on what one request may send: its head's size (431), its body's size (413, before
the body is parsed), its body's encoding (415: JSON as it is, not compressed) and the time its
body may take to arrive (408)."""

from __future__ import annotations

import asyncio
import json
import logging

from .errors import error_response

log = logging.getLogger("rodpump.service")


def _client(scope) -> str:
    client = scope.get("client")
    return f"{client[0]}:{client[1]}" if client else "a client"


class BodyLimitMiddleware:
    """``max_bytes`` for every route, but those of ``limits`` (path -> bytes)."""

    def __init__(self, app, max_bytes: int, limits: dict[str, int] | None = None):
        self.app = app
        self.max_bytes = max_bytes
        self.limits = limits or {}

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        encoding = dict(scope.get("headers") or []).get(b"content-encoding", b"identity").strip().lower()
        if encoding not in (b"", b"identity"):  # the body would be read as JSON as it came
            await self._refuse(send, 415, "unsupported_media_type", f"Content-Encoding {encoding.decode('latin-1')!r}: "
                               "send the body uncompressed (Content-Encoding identity)", "body")
            return
        await self._limited(scope, receive, send, self.limits.get(scope["path"], self.max_bytes))

    @staticmethod
    async def _refuse(send, status: int, code: str, message: str, field: str | None = None):
        error = {"code": code, "message": message} | ({"field": field} if field else {})
        body = json.dumps({"error": error}).encode()
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})

    @classmethod
    async def _reject(cls, send, max_bytes: int):
        await cls._refuse(send, 413, "body_too_large", f"request body exceeds {max_bytes} bytes")

    async def _limited(self, scope, receive, send, max_bytes: int):
        length = dict(scope.get("headers") or []).get(b"content-length")
        if length is not None:
            try:
                too_large = int(length) > max_bytes
            except ValueError:
                too_large = True
            if too_large:
                await self._reject(send, max_bytes)
                return
            await self.app(scope, receive, send)
            return
        # No length given (chunked): read up to the limit, then replay what was read.
        chunks, size, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] != "http.request":  # the client went away: nobody to answer
                log.warning("%s disconnected before sending all of the body of %s %s", _client(scope),
                            scope.get("method"), scope.get("path"))
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > max_bytes:
                await self._reject(send, max_bytes)
                return
            chunks.append(chunk)
            more = message.get("more_body", False)
        replayed = {"done": False}

        async def replay():
            if not replayed["done"]:
                replayed["done"] = True
                return {"type": "http.request", "body": b"".join(chunks), "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


class HeaderLimitMiddleware:
    """A request whose head (request line and headers) exceeds ``max_bytes`` gets 431
    ``header_too_large``, before anything else looks at it. The HTTP parser refuses a larger
    head that arrives in pieces before it is complete (uvicorn's ``h11_max_incomplete_event_size``,
    cli/serve.py); one that arrived whole within one read gets here, and is refused here."""

    def __init__(self, app, max_bytes: int):
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            size = len(scope.get("raw_path") or b"") + len(scope.get("query_string") or b"") + sum(
                len(name) + len(value) + 4 for name, value in scope["headers"])  # ": " and CRLF a header
            if size > self.max_bytes:
                response = error_response(431, "header_too_large", f"request headers exceed {self.max_bytes} bytes",
                                          headers={"Connection": "close"})
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)


class BodyTimeout(Exception):
    """The request's body did not arrive in time (raised by the ``receive`` of
    :class:`BodyTimeoutMiddleware`)."""


class BodyTimeoutMiddleware:
    """A request's body must have arrived ``timeout_s`` [s] after the app got its head: the
    ``receive`` handed on waits for body messages until then only, and a body still trickling
    in gets 408 ``body_timeout`` (with ``Connection: close``: the rest of the body is not read).
    Once the body is complete, ``receive`` is the server's own (it then waits for a disconnect)."""

    def __init__(self, app, timeout_s: float):
        self.app, self.timeout_s = app, timeout_s

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        deadline = asyncio.get_running_loop().time() + self.timeout_s
        state = {"body_done": False, "response_started": False}

        async def timed_receive():
            if state["body_done"]:
                return await receive()
            try:
                async with asyncio.timeout_at(deadline):
                    message = await receive()
            except TimeoutError:
                raise BodyTimeout from None
            if message["type"] != "http.request" or not message.get("more_body", False):
                state["body_done"] = True
            return message

        async def tracked_send(message):
            if message["type"] == "http.response.start":
                state["response_started"] = True
            await send(message)

        try:
            await self.app(scope, timed_receive, tracked_send)
        except BodyTimeout:
            log.warning("%s did not send the body of %s %s within %g s", _client(scope), scope.get("method"),
                        scope.get("path"), self.timeout_s)
            if not state["response_started"]:
                response = error_response(408, "body_timeout", f"the request body did not arrive within "
                                          f"{self.timeout_s:g} s", headers={"Connection": "close"})
                await response(scope, receive, send)
