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
