"""service.head_timeout.RequestFramer: where request heads begin and end in a connection's bytes
(the timeout itself over real HTTP: tests/service/test_limits.py)."""

from __future__ import annotations

from service.head_timeout import MAX_FRAMED_HEAD, RequestFramer


def fed(*parts: bytes) -> RequestFramer:
    framer = RequestFramer()
    for part in parts:
        framer.feed(part)
    return framer


def test_a_connection_owes_a_head_from_its_start():
    assert RequestFramer().in_head


def test_a_head_split_anywhere_ends_at_its_empty_line():
    head = b"GET /healthz HTTP/1.1\r\nHost: t\r\n\r\n"
    for cut in range(1, len(head)):
        framer = fed(head[:cut])
        assert framer.in_head
        framer.feed(head[cut:])
        assert not framer.in_head and framer.state == "idle", cut


def test_a_body_by_length_is_not_a_head_and_the_next_request_is():
    framer = fed(b"POST /v1/diagnose HTTP/1.1\r\nContent-Length: 10\r\n\r\n01234")
    assert framer.state == "body" and not framer.in_head
    framer.feed(b"56789")
    assert framer.state == "idle"
    framer.feed(b"GET / HTT")
    assert framer.in_head


def test_chunks_with_extensions_and_trailers_end_where_the_body_does():
    framer = fed(b"POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n", b"5;x=1\r\nab", b"cde\r\n",
                 b"a\r\n0123456789\r\n0\r\nX-T: 1\r\n", b"\r\n")
    assert framer.state == "idle"
    framer.feed(b"G")
    assert framer.in_head


def test_pipelined_requests_in_one_read():
    framer = fed(b"POST / HTTP/1.1\r\ncontent-length: 2\r\n\r\nokGET / HTTP/1.1\r\n\r\nGET /x HTTP/1.1\r\nHo")
    assert framer.in_head  # the third head has begun


def test_what_it_cannot_frame_it_leaves_to_the_parser():
    assert fed(b"POST / HTTP/1.1\r\nContent-Length: ten\r\n\r\n").state == "unframed"
    assert fed(b"GET / HTTP/1.1\r\nX: " + b"a" * (MAX_FRAMED_HEAD + 1)).state == "unframed"
    assert not fed(b"POST / HTTP/1.1\r\nContent-Length: ten\r\n\r\n").in_head


def test_many_chunks_in_one_read_are_framed():
    chunks = b"".join(b"3\r\nabc\r\n" for _ in range(20000))
    framer = fed(b"POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n" + chunks + b"0\r\n\r\nGET")
    assert framer.in_head
