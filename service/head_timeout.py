"""A read timeout on request heads, which uvicorn lacks (issue 13, item 16).

uvicorn bounds a request head's size (h11's ``h11_max_incomplete_event_size``) and the time
between a response and the next request (``timeout_keep_alive``, cancelled by every byte that
arrives), but not the time a head takes to arrive: a client sending a byte a second, or a
connection that never sends anything, is held open for good. :class:`HeadTimeoutProtocol` is
the HTTP protocol ``rodpump api`` gives uvicorn (its public ``--http module:Class`` option): the
protocol ``HTTP_PARSER`` names, unchanged, with the bytes it receives watched by a
:class:`RequestFramer`. From a connection's start, and from the first byte of each later request,
the whole head must arrive within ``HEADER_TIMEOUT_S``; otherwise the connection is closed, as
nginx's ``client_header_timeout`` does (no answer is written: the head that would say where one
may go never came). A body's time is the app's bound (``BODY_TIMEOUT_S``,
:class:`service.limits.BodyTimeoutMiddleware`); a connection idle between requests is uvicorn's.
"""

from __future__ import annotations

import asyncio
import importlib
import logging

from uvicorn.config import HTTP_PROTOCOLS

from .settings import get_settings

log = logging.getLogger("rodpump.service")

HEAD_END = b"\r\n\r\n"
#: what of a head the framer keeps to read its body's length; a longer head is refused by the
#: parser (h11) or the app (431) anyway, and its connection is no longer framed
MAX_FRAMED_HEAD = 256 * 1024
LINE_READ = 4096  # bytes looked at at once for a chunk-size or trailer line's end


class RequestFramer:
    """Where the requests a connection receives begin and end (RFC 9112, sections 2-7): each
    head up to its empty line, then its body by ``Content-Length`` or as chunks. It only frames
    the bytes, for :class:`HeadTimeoutProtocol`; the HTTP parser still reads them.

    ``in_head`` is True while a head has begun and is not complete (and before a connection's
    first byte). A head it cannot frame (too long, or a length it cannot read) leaves the
    connection unframed: ``in_head`` stays False, and the parser answers it."""

    def __init__(self) -> None:
        self.state = "head"  # head | body | chunk-size | chunk-data | trailers | idle | unframed
        self.head = bytearray()
        self.left = 0  # body or chunk bytes still to come (chunk data: with its CRLF)
        self.line = bytearray()  # a chunk-size or trailer line being read

    @property
    def in_head(self) -> bool:
        return self.state == "head"

    def feed(self, data: bytes) -> None:
        view = memoryview(data)
        while view.nbytes and self.state != "unframed":
            if self.state == "idle":
                self.state = "head"
            if self.state == "head":
                view = self._head(view)
            elif self.state in ("body", "chunk-data"):
                used = min(self.left, view.nbytes)
                self.left -= used
                view = view[used:]
                if self.left == 0:
                    self.state = "idle" if self.state == "body" else "chunk-size"
            else:
                view = self._line(view)

    def _head(self, view: memoryview) -> memoryview:
        start = max(0, len(self.head) - 3)  # the empty line may straddle two reads
        self.head += view
        end = self.head.find(HEAD_END, start)
        if end < 0:
            if len(self.head) > MAX_FRAMED_HEAD:
                self.state = "unframed"
            return view[:0]
        used = end + 4 - (len(self.head) - view.nbytes)  # of this read's bytes, those of the head
        self._body_of(bytes(self.head[:end]))
        self.head.clear()
        return view[used:]

    def _body_of(self, head: bytes) -> None:
        fields = {}
        for line in head.split(b"\r\n")[1:]:
            name, _, value = line.partition(b":")
            fields[name.strip().lower()] = value.strip().lower()
        if b"chunked" in fields.get(b"transfer-encoding", b""):
            self.state = "chunk-size"
        elif b"content-length" in fields:
            try:
                self.left = int(fields[b"content-length"])
            except ValueError:
                self.state = "unframed"
                return
            self.state = "body" if self.left > 0 else "idle"
        else:
            self.state = "idle"

    def _line(self, view: memoryview) -> memoryview:
        # a line at most LINE_READ at a time: a read may hold many chunks, and copying all of
        # what is left of it for each chunk's size line would cost its square
        data = bytes(view[:LINE_READ])
        end = data.find(b"\n")
        if end < 0:
            self.line += data
            if len(self.line) > MAX_FRAMED_HEAD:
                self.state = "unframed"
            return view[len(data):]
        line = bytes(self.line + data[:end]).rstrip(b"\r")
        self.line.clear()
        if self.state == "trailers":
            if not line:
                self.state = "idle"
        else:
            try:
                size = int(line.split(b";")[0].strip(), 16)
            except ValueError:
                self.state = "unframed"
                return view[:0]
            self.state, self.left = ("trailers", 0) if size == 0 else ("chunk-data", size + 2)
        return view[end + 1:]


class HeadTimeoutProtocol(asyncio.Protocol):
    """uvicorn's protocol for ``HTTP_PARSER``, with every request head due within
    ``HEADER_TIMEOUT_S`` (module docstring). It hands every event to that protocol as it comes,
    and closes the transport when a head is late."""

    def __init__(self, config, server_state, app_state, _loop: asyncio.AbstractEventLoop | None = None):
        settings = get_settings()
        module, _, name = HTTP_PROTOCOLS[settings.http_parser].partition(":")
        protocol = getattr(importlib.import_module(module), name)
        self.inner = protocol(config=config, server_state=server_state, app_state=app_state, _loop=_loop)
        self.loop = _loop or asyncio.get_event_loop()
        self.timeout = settings.header_timeout_s
        self.framer = RequestFramer()
        self.transport: asyncio.Transport | None = None
        self.deadline: asyncio.TimerHandle | None = None

    def _watch(self) -> None:
        if self.framer.in_head and self.deadline is None:
            self.deadline = self.loop.call_later(self.timeout, self._late)
        elif not self.framer.in_head and self.deadline is not None:
            self.deadline.cancel()
            self.deadline = None

    def _late(self) -> None:
        self.deadline = None
        if self.transport is not None and not self.transport.is_closing():
            peer = self.transport.get_extra_info("peername")
            log.info("closed a connection from %s: no request head within %g s", peer, self.timeout)
            self.transport.close()

    def connection_made(self, transport) -> None:
        self.transport = transport
        self.inner.connection_made(transport)
        self._watch()  # a new connection owes its first head

    def data_received(self, data: bytes) -> None:
        self.framer.feed(data)
        self._watch()
        self.inner.data_received(data)

    def eof_received(self):
        return self.inner.eof_received()

    def connection_lost(self, exc: Exception | None) -> None:
        if self.deadline is not None:
            self.deadline.cancel()
            self.deadline = None
        self.inner.connection_lost(exc)

    def pause_writing(self) -> None:
        self.inner.pause_writing()

    def resume_writing(self) -> None:
        self.inner.resume_writing()
