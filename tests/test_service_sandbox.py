"""The service's forked sandbox: an answer ends when its child has written it, whatever else was forked meanwhile."""
from __future__ import annotations

import os
import threading
import time
from typing import Any

import pytest

import sdt_kg.service.sandbox as sandbox_mod
from sdt_kg.service.sandbox import Sandbox, forkable


@pytest.mark.skipif(not forkable(), reason="the sandbox forks (Linux)")
def test_an_answer_is_not_held_up_by_a_worker_forked_while_its_pipe_was_open(monkeypatch: pytest.MonkeyPatch) -> None:
    sb = Sandbox(max_children=4, memory_bytes=512 << 20, fork_lock=threading.RLock(),
                 to_payload=lambda exc: (500, {"detail": str(exc)}, {}), idle_max=0)
    real_pipe = os.pipe
    workers: list[Any] = []
    racing: list[threading.Thread] = []

    def pipe_then_another_fork() -> tuple[int, int]:
        fds = real_pipe()
        if not racing:  # the run's pipe: another request's thread forks a pooled worker right now, if it may
            t = threading.Thread(target=lambda: workers.append(sb._fork_worker()))
            racing.append(t)
            t.start()
            t.join(0.5)  # it may not while the run holds the fork lock
        return fds

    monkeypatch.setattr(sandbox_mod.os, "pipe", pipe_then_another_fork)
    try:
        t0 = time.monotonic()
        assert sb.run(lambda: 42, 3.0) == 42  # a worker holding the run's write end would have kept EOF away: 408
        assert time.monotonic() - t0 < 2.0
    finally:
        monkeypatch.setattr(sandbox_mod.os, "pipe", real_pipe)
        for t in racing:
            t.join(5)
        for w in workers:
            sb._retire(w)
