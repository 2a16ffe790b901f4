"""The remote store's HTTP/1.1 client against canned answers: framing, reuse, time limits, cancellation.

A loopback server thread answers each request with the next canned byte string, so every
framing the protocol allows (length, chunks with trailers, 100 Continue, close-delimited)
and every way a server can misbehave is exercised without an Oxigraph server.
"""
from __future__ import annotations

import socket
import threading
import time
from typing import Iterator

import pytest

from sdt_kg.errors import QueryTimeout, RemoteStoreError, SDTError, SDTQueryError
from sdt_kg.remote_store import RemoteStore

ASK_TRUE = b'{"head":{},"boolean":true}'


def _head(extra: str = "") -> bytes:
    return f"HTTP/1.1 200 OK\r\ncontent-type: application/sparql-results+json\r\n{extra}".encode()


class Canned:
    """A one-connection-at-a-time server: each request gets the next answer (None: hang; b"": close)."""

    def __init__(self, answers: list[bytes | None], close_each: bool = False) -> None:
        self.answers = list(answers)
        self.close_each = close_each  # close the connection after every answer
        self.requests: list[bytes] = []
        self.connections = 0
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.url = f"http://127.0.0.1:{self.sock.getsockname()[1]}"
        self.stop = threading.Event()
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while not self.stop.is_set() and self.answers:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.connections += 1
            with conn:
                while self.answers:
                    data = b""
                    while b"\r\n\r\n" not in data:
                        chunk = conn.recv(65536)
                        if not chunk:
                            break
                        data += chunk
                    if not data:
                        break
                    head, _, body = data.partition(b"\r\n\r\n")
                    length = int(next(l.split(b":")[1] for l in head.split(b"\r\n") if l.lower().startswith(b"content-length")))
                    while len(body) < length:
                        body += conn.recv(65536)
                    self.requests.append(head + b"\r\n\r\n" + body)
                    answer = self.answers.pop(0)
                    if answer is None:  # hang until the client goes away
                        conn.recv(1)
                        break
                    if answer == b"":
                        break
                    conn.sendall(answer)
                    if self.close_each or b"connection: close" in answer.lower() or answer.startswith(b"HTTP/1.0"):
                        break  # the end of the connection ends the answer

    def close(self) -> None:
        self.stop.set()
        self.sock.close()


@pytest.fixture
def canned() -> Iterator[type[Canned]]:
    made: list[Canned] = []

    def make(answers: list[bytes | None], close_each: bool = False) -> Canned:
        c = Canned(answers, close_each)
        made.append(c)
        return c

    yield make  # type: ignore[misc]
    for c in made:
        c.close()


def _store(url: str, **kw: object) -> RemoteStore:
    return RemoteStore(url + "/query", url + "/update", None, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("answer", [
    _head(f"content-length: {len(ASK_TRUE)}\r\n\r\n") + ASK_TRUE,
    _head("transfer-encoding: chunked\r\n\r\n") + b"5\r\n" + ASK_TRUE[:5] + b"\r\n" +
    f"{len(ASK_TRUE) - 5:x};ext=1\r\n".encode() + ASK_TRUE[5:] + b"\r\n0\r\nx-trailer: 1\r\n\r\n",
    b"HTTP/1.1 100 Continue\r\n\r\n" + _head(f"content-length: {len(ASK_TRUE)}\r\n\r\n") + ASK_TRUE,
], ids=["length", "chunked-with-trailer", "100-continue"])
def test_every_framing_is_read_and_the_connection_reused(canned, answer: bytes) -> None:  # type: ignore[no-untyped-def]
    srv = canned([answer, answer])
    st = _store(srv.url)
    assert st.ask("ASK {}") is True and st.ask("ASK {}") is True
    assert srv.connections == 1
    first = srv.requests[0]
    assert first.startswith(b"POST /query") and b"Host: 127.0.0.1:" in first and first.endswith(b"ASK {}")


def test_an_answer_delimited_by_closing_is_read_and_the_connection_not_reused(canned) -> None:  # type: ignore[no-untyped-def]
    srv = canned([b"HTTP/1.0 200 OK\r\ncontent-type: application/sparql-results+json\r\n\r\n" + ASK_TRUE + b"\r\n",
                  _head(f"content-length: {len(ASK_TRUE)}\r\n\r\n") + ASK_TRUE])
    st = _store(srv.url)
    assert st.ask("ASK {}") is True
    time.sleep(0.1)
    assert st.ask("ASK {}") is True
    assert srv.connections == 2


def test_a_kept_alive_connection_closed_by_the_server_is_replaced_once(canned) -> None:  # type: ignore[no-untyped-def]
    ok = _head(f"content-length: {len(ASK_TRUE)}\r\n\r\n") + ASK_TRUE
    srv = canned([ok, b"", ok])  # the second request finds its connection closed under it
    st = _store(srv.url, max_idle_s=60)
    assert st.ask("ASK {}") is True
    assert st.ask("ASK {}") is True
    assert srv.connections == 2


@pytest.mark.parametrize("answer", [
    b"HTTP/1.1 200 OK\r\ncontent-length: 50\r\n\r\n{\"head\"",  # shorter than announced, then closed
    b"HTTP/1.1 abc\r\n\r\n",
    b"HTTP/1.1 200 OK\r\ntransfer-encoding: chunked\r\n\r\nzz\r\n",
    b"HTTP/1.1 200 OK\r\nno colon here\r\n\r\n",
], ids=["short-body", "bad-status", "bad-chunk-size", "bad-header"])
def test_a_broken_answer_is_a_remote_store_error(canned, answer: bytes) -> None:  # type: ignore[no-untyped-def]
    srv = canned([answer, answer], close_each=True)  # also when sent again on a new connection
    st = _store(srv.url)
    with pytest.raises(RemoteStoreError):
        st.ask("ASK {}")


def test_a_5xx_is_the_servers_failure_and_a_4xx_the_querys(canned) -> None:  # type: ignore[no-untyped-def]
    srv = canned([b"HTTP/1.1 503 Busy\r\ncontent-length: 4\r\n\r\nbusy",
                  b"HTTP/1.1 400 Bad Request\r\ncontent-length: 3\r\n\r\nbad"])
    st = _store(srv.url)
    with pytest.raises(RemoteStoreError):
        st.ask("ASK {}")
    with pytest.raises(SDTQueryError) as info:
        st.ask("ASK {}")
    assert not isinstance(info.value, QueryTimeout) and "bad" in info.value.message


def test_a_server_that_never_answers_ends_at_the_time_limit_without_a_retry(canned) -> None:  # type: ignore[no-untyped-def]
    srv = canned([None, None])
    st = _store(srv.url)
    t0 = time.monotonic()
    with pytest.raises(QueryTimeout), st.time_limit(0.5):
        st.ask("ASK {}")
    assert 0.45 < time.monotonic() - t0 < 1.5
    time.sleep(0.1)
    assert len(srv.requests) == 1  # a timed-out query is not sent again


def test_cancel_from_another_thread_ends_the_wait_at_once_and_later_calls_too(canned) -> None:  # type: ignore[no-untyped-def]
    srv = canned([None])
    st = _store(srv.url)
    with st.time_limit(30) as limit:
        threading.Timer(0.3, limit.cancel).start()
        t0 = time.monotonic()
        with pytest.raises(QueryTimeout):
            st.ask("ASK {}")
        assert time.monotonic() - t0 < 1.5
        with pytest.raises(QueryTimeout):
            st.ask("ASK {}")  # still cancelled: nothing is sent
    assert len(srv.requests) == 1


def test_header_values_with_line_breaks_are_refused() -> None:
    with pytest.raises(SDTError):
        RemoteStore("http://127.0.0.1:1/query", headers={"Authorization": "Bearer x\r\nX-Evil: 1"})
