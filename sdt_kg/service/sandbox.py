"""Run one request's query work where it can be stopped: a forked child process per request.

pyoxigraph cannot cancel a running query, so a thread that runs past its limit runs on.
A forked child sees the store as it was at the fork (copy-on-write, no copying up front),
computes the answer, sends it back through a pipe and exits. The parent waits at most the
time limit, then kills the child (SIGKILL: no handler runs in the child), so a slow query
frees its worker at once. The child's address space is capped (``RLIMIT_AS``): a query that
allocates past its memory budget fails there, not in the server. Whatever the child writes
into its copy (a ``/check`` state, an update's dry run) vanishes with it, so it is private
to the request and freed by construction. A child that has run for a while is reniced, so
cheap queries keep their share of the CPU while slow ones wait for their deadline.

Where ``os.fork`` is missing (Windows) or the store lives in another process (a SPARQL
server), :func:`forkable` is false and the caller runs the work on a thread instead.
"""
from __future__ import annotations

import logging
import os
import pickle
import select
import signal
import sys
import threading
import time
import warnings
from typing import Any, Callable

from .errors import ServiceError

log = logging.getLogger("sdt_kg.service")

__all__ = ["Sandbox", "forkable"]


def forkable() -> bool:
    """Whether this platform can fork request children (Linux; macOS forks badly with threads)."""
    return hasattr(os, "fork") and sys.platform.startswith("linux")


def _vm_size() -> int:
    """This process's virtual size in bytes (the base the memory budget is added to)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


class Sandbox:
    """Forks one child per call, bounded in number, time and memory.

    ``fork_lock`` is held for the instant of the fork, so no store write of the parent is
    half-done in the child's copy. ``to_payload(exc)`` turns an exception raised in the child
    into ``(status, json-able body)``, which the parent answers as a :class:`ServiceError`.
    """

    def __init__(self, *, max_children: int, memory_bytes: int, fork_lock: threading.RLock,
                 to_payload: Callable[[BaseException], tuple[int, dict[str, Any], dict[str, str]]], renice_after_s: float = 0.25) -> None:
        self.slots = threading.BoundedSemaphore(max_children)
        self.max_children = max_children
        self.memory_bytes = memory_bytes
        self.fork_lock = fork_lock
        self.to_payload = to_payload
        self.renice_after_s = renice_after_s
        self.children: set[int] = set()

    def run(self, fn: Callable[[], Any], timeout_s: float) -> Any:
        """``fn()`` in a child; its picklable return value, or a :class:`ServiceError` (408, 413, 4xx of ``fn``)."""
        if not self.slots.acquire(timeout=min(timeout_s, 1.0)):
            raise ServiceError(429, f"all {self.max_children} query workers are busy; retry later",
                               {"Retry-After": "1"})
        try:
            return self._run(fn, timeout_s)
        finally:
            self.slots.release()

    def _run(self, fn: Callable[[], Any], timeout_s: float) -> Any:
        r, w = os.pipe()
        with self.fork_lock, warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # "multi-threaded fork": the child only computes
            pid = os.fork()
        if pid == 0:  # the child: never returns
            os.close(r)
            self._child(w, fn)
        os.close(w)
        self.children.add(pid)
        start = time.monotonic()
        deadline = start + timeout_s
        chunks: list[bytes] = []
        reniced = False
        killed = False
        try:
            while True:
                left = deadline - time.monotonic()
                if left <= 0:
                    os.kill(pid, signal.SIGKILL)
                    killed = True
                    break
                if not reniced and time.monotonic() - start > self.renice_after_s:
                    reniced = True
                    try:  # a slow child yields the CPU to fresh (mostly cheap) requests
                        os.setpriority(os.PRIO_PROCESS, pid, 19)
                    except OSError:
                        pass
                wait = min(left, self.renice_after_s) if not reniced else left
                ready, _, _ = select.select([r], [], [], wait)
                if ready:
                    data = os.read(r, 1 << 20)
                    if not data:
                        break
                    chunks.append(data)
        finally:
            os.close(r)
            _, status = os.waitpid(pid, 0)
            self.children.discard(pid)
        if killed:
            raise ServiceError(408, f"the query ran past the time limit of {timeout_s:g} s and was stopped; "
                                    "narrow it (LIMIT, more specific patterns)")
        if chunks:
            kind, value = pickle.loads(b"".join(chunks))
            if kind == "ok":
                return value
            status_code, body, headers = value
            detail = str(body.pop("detail", "error"))
            raise ServiceError(status_code, detail, headers, extra=body)
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
        if sig in (signal.SIGABRT, signal.SIGKILL, signal.SIGBUS):
            raise ServiceError(413, f"the query needed more than its memory budget of {self.memory_bytes >> 20} MiB "
                                    "and was stopped; narrow it or add a LIMIT")
        if sig == signal.SIGSEGV:
            raise ServiceError(400, "the query crashed the worker that ran it (too deeply nested or too complex); "
                                    "simplify it")
        raise RuntimeError(f"query worker ended with status {status} and no answer")

    def _child(self, w: int, fn: Callable[[], Any]) -> None:
        code = 1
        try:
            os.environ["RUST_BACKTRACE"] = "0"  # an allocation failure says one line, not a backtrace
            for s in (signal.SIGINT, signal.SIGTERM):
                signal.signal(s, signal.SIG_DFL)  # the parent's handlers (uvicorn's) must not run here
            try:
                signal.set_wakeup_fd(-1)  # and must not poke the parent's event loop
            except (ValueError, OSError):
                pass
            try:
                import resource

                base = _vm_size()
                if base:
                    _, hard = resource.getrlimit(resource.RLIMIT_AS)
                    soft = base + self.memory_bytes
                    resource.setrlimit(resource.RLIMIT_AS, (soft if hard == resource.RLIM_INFINITY else min(soft, hard), hard))
            except (ImportError, ValueError, OSError):
                pass
            try:
                out: tuple[str, Any] = ("ok", fn())
            except MemoryError:
                out = ("error", (413, {"detail": f"the query needed more than its memory budget of "
                                                 f"{self.memory_bytes >> 20} MiB; narrow it or add a LIMIT"}, {}))
            except BaseException as exc:  # every failure goes back as a status and a message
                out = ("error", self.to_payload(exc))
            data = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
            view = memoryview(data)
            while view:
                n = os.write(w, view)
                view = view[n:]
            code = 0
        except BaseException:  # nothing may escape into the copy of the server's stack
            code = 1
        finally:
            os._exit(code)

