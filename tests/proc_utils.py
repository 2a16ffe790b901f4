"""Stopping a server process a test started, without leaving it behind."""
from __future__ import annotations

import contextlib
import subprocess
from typing import Any, Iterator


def stop(proc: subprocess.Popen) -> None:
    """Terminate ``proc``; kill it if it has not exited within 10 s."""
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)


def free_port() -> int:
    """A free TCP port on loopback."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def served_in_thread(app: Any, timeout: float = 20.0) -> Iterator[str]:
    """Serve an ASGI ``app`` with uvicorn in a thread on loopback; yield its base URL once /health answers."""
    import threading
    import time

    import httpx
    import pytest
    import uvicorn

    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if httpx.get(url + "/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            time.sleep(0.05)
    else:
        server.should_exit = True
        pytest.fail(f"the test server did not start within {timeout:g} s")
    try:
        yield url
    finally:
        server.should_exit = True
        thread.join(10)


def oxigraph_binary() -> str | None:
    """``oxigraph`` on PATH, else next to this interpreter (a virtualenv's bin/ need not be on PATH)."""
    import os
    import shutil
    import sys
    from pathlib import Path

    found = shutil.which("oxigraph")
    if found:
        return found
    local = Path(sys.executable).parent / ("oxigraph.exe" if os.name == "nt" else "oxigraph")
    return str(local) if local.exists() else None


@contextlib.contextmanager
def oxigraph_served(location: Any, *args: str) -> Iterator[tuple[str, subprocess.Popen]]:
    """A real ``oxigraph serve --location LOCATION ARGS`` on a free loopback port: (URL, process).

    Skips the test when the binary is missing; fails it when the server does not answer in 30 s.
    """
    import time
    from pathlib import Path

    import httpx
    import pytest

    binary = oxigraph_binary()
    if binary is None:
        pytest.skip("the `oxigraph` server binary is not installed (pip install oxigraph, part of the test extras)")
    port = free_port()
    log_path = Path(location).parent / f"oxigraph-{port}.log"
    log = open(log_path, "wb")
    proc = subprocess.Popen([binary, "serve", "--location", str(location), "--bind", f"127.0.0.1:{port}", *args],
                            stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 30
        while True:
            if proc.poll() is not None:
                pytest.fail(f"oxigraph serve exited with {proc.returncode}: {log_path.read_text()}")
            try:
                if httpx.get(url + "/query", params={"query": "ASK {}"}, timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                pytest.fail("oxigraph serve did not answer within 30 s")
            time.sleep(0.1)
        yield url, proc
    finally:
        stop(proc)
        log.close()
