"""Run a request's query work where it can be stopped: in forked worker processes.

pyoxigraph cannot cancel a running query, so a thread that runs past its limit runs on.
A forked worker sees the store as it was at the fork (copy-on-write, no copying up front),
computes the answer and sends it back through a pipe. The parent waits at most the time
limit, then kills the worker (SIGKILL: no handler runs in it), so a slow query frees its
slot at once. A worker's address space is capped (``RLIMIT_AS``): a query that allocates
past its memory budget fails there, not in the server. A worker that has computed for a
while is reniced, so cheap queries keep their share of the CPU while slow ones wait for
their deadline.

Read-only queries go to pooled workers (:meth:`Sandbox.run_pooled`), reused until the store
changes (:meth:`Sandbox.bump`), until they were reniced or after 500 tasks; spares are forked
ahead so a request rarely waits for a fork. Work that writes into its copy (a ``/check``
state, an update's dry run) gets a child of its own (:meth:`Sandbox.run`), whose copy
vanishes with it: private to the request and freed by construction.

Where ``os.fork`` is missing (Windows) or the store lives in another process (a SPARQL
server), :func:`forkable` is false and the caller runs the work on a thread instead.
"""
from __future__ import annotations

import faulthandler
import gc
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
                 to_payload: Callable[[BaseException], tuple[int, dict[str, Any], dict[str, str]]], renice_after_s: float = 0.25,
                 idle_max: int = 4) -> None:
        self.slots = threading.BoundedSemaphore(max_children)
        self.max_children = max_children
        self.memory_bytes = memory_bytes
        self.fork_lock = fork_lock
        self.to_payload = to_payload
        self.renice_after_s = renice_after_s
        self.children: set[int] = set()
        # reusable workers for read-only work (queries): forked at store generation ``gen``
        self.handlers: dict[str, Callable[..., Any]] = {}
        self.gen = 0
        self.idle: list[_Worker] = []
        self.idle_max = idle_max
        self.spares = min(2, idle_max)  # idle workers kept forked ahead, so a request rarely waits for a fork
        self._idle_lock = threading.Lock()
        self._want_spares = threading.Event()
        self._spawner: threading.Thread | None = None

    def register(self, name: str, fn: Callable[..., Any]) -> None:
        """A read-only handler pooled workers can run by name (register before the first request)."""
        self.handlers[name] = fn

    def bump(self) -> None:
        """The store changed: workers forked before now hold a stale copy and are retired."""
        with self._idle_lock:
            self.gen += 1
            stale, self.idle = self.idle, []
        for w in stale:
            self._retire(w)
        if self._spawner is not None:
            self._want_spares.set()

    def run_pooled(self, name: str, args: tuple[Any, ...], timeout_s: float, started: float | None = None) -> Any:
        """``handlers[name](*args)`` on a reusable worker (read-only work only): no fork per request.

        The time limit counts from ``started`` (the request's arrival), waiting for a worker included."""
        started = time.monotonic() if started is None else started
        if not self.slots.acquire(timeout=min(timeout_s, 1.0)):
            raise ServiceError(429, f"all {self.max_children} query workers are busy; retry later",
                               {"Retry-After": "1"})
        try:
            w = self._take()
            keep = False
            try:
                data = pickle.dumps((name, args), protocol=pickle.HIGHEST_PROTOCOL)
                _write_all(w.task_w, len(data).to_bytes(8, "big") + data)
                kind, value, w.reniced = self._await(w.pid, w.res_r, timeout_s, framed=True, started=started)
                w.tasks += 1
                # a reniced worker cannot get its priority back; an old one has un-shared much of its copy
                keep = kind == "answered" and not w.reniced and w.tasks < 500
                return self._decode(kind, value, w.pid, timeout_s)
            except BrokenPipeError as exc:
                raise RuntimeError(f"query worker {w.pid} is gone: {exc}") from exc
            finally:
                with self._idle_lock:
                    if keep and w.gen == self.gen and len(self.idle) < self.idle_max:
                        self.idle.append(w)
                        w = None  # type: ignore[assignment]
                if w is not None:
                    self._retire(w)
        finally:
            self.slots.release()

    def _take(self) -> "_Worker":
        if self._spawner is None and self.handlers:
            self._spawner = threading.Thread(target=self._spawn_spares, name="sdt-query-spares", daemon=True)
            self._spawner.start()
        with self._idle_lock:
            while self.idle:
                w = self.idle.pop()
                if w.gen == self.gen:
                    self._want_spares.set()
                    return w
                threading.Thread(target=self._retire, args=(w,), daemon=True).start()
        self._want_spares.set()
        return self._fork_worker()

    def _spawn_spares(self) -> None:
        """Keep ``spares`` idle workers of the current store generation forked ahead of requests."""
        while True:
            self._want_spares.wait()
            self._want_spares.clear()
            while True:
                with self._idle_lock:
                    fresh = sum(1 for w in self.idle if w.gen == self.gen)
                    if fresh >= self.spares or len(self.children) >= self.max_children:
                        break
                w = self._fork_worker()
                with self._idle_lock:
                    if w.gen == self.gen and len(self.idle) < self.idle_max:
                        self.idle.append(w)
                        w = None  # type: ignore[assignment]
                if w is not None:
                    self._retire(w)

    def _fork_worker(self) -> "_Worker":
        parent = os.getpid()
        with self.fork_lock, warnings.catch_warnings():  # the worker's ends stay out of other forks (see _run)
            warnings.simplefilter("ignore", DeprecationWarning)
            task_r, task_w = os.pipe()
            res_r, res_w = os.pipe()
            gen = self.gen
            gc.freeze()  # the child's collector then leaves the inherited heap alone (no copy-on-write storm)
            pid = os.fork()
            if pid:
                gc.unfreeze()  # the server's own collector goes on as before
                os.close(task_r)
                os.close(res_w)
        if pid == 0:
            # a worker that dies of its memory limit is the design; an inherited stack dump would read as the service crashing
            faulthandler.disable()
            os.close(task_w)
            os.close(res_r)
            self._serve(task_r, res_w, parent)
        self.children.add(pid)
        return _Worker(pid, task_w, res_r, gen)

    def _retire(self, w: "_Worker") -> None:
        for fd in (w.task_w, w.res_r):
            try:
                os.close(fd)
            except OSError:
                pass
        try:
            os.kill(w.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        threading.Thread(target=self._reap, args=(w.pid,), daemon=True).start()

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
        parent = os.getpid()
        # the answer ends at EOF, which comes only once every copy of the write end is closed: the pipe is made
        # and the parent's write end closed under the fork lock, so no other fork (a pooled worker) holds a copy
        with self.fork_lock, warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # "multi-threaded fork": the child only computes
            r, w = os.pipe()
            gc.freeze()
            pid = os.fork()
            if pid:
                gc.unfreeze()
                os.close(w)
        if pid == 0:  # the child: never returns
            os.close(r)
            self._child(w, fn, parent)
        self.children.add(pid)
        try:
            kind, value, _ = self._await(pid, r, timeout_s, framed=False)
        finally:
            os.close(r)
        if kind == "answered":  # reap the exiting child off the request's path
            threading.Thread(target=self._reap, args=(pid,), daemon=True).start()
        return self._decode(kind, value, pid, timeout_s)

    def _await(self, pid: int, r: int, timeout_s: float, framed: bool,
               started: float | None = None) -> tuple[str, Any, bool]:
        """Wait for one answer on ``r``: ("answered", bytes), ("killed", None) at the deadline, ("died", None)."""
        start = time.monotonic()
        deadline = (start if started is None else started) + timeout_s
        buf = bytearray()
        reniced = False
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                self.children.discard(pid)
                return "killed", None, reniced
            # a worker that has computed for a while yields the CPU to fresh (mostly cheap) requests; CPU time,
            # not wall time, decides, so a busy machine does not renice (and then retire) every worker
            if not reniced and time.monotonic() - start > self.renice_after_s and _cpu_s(pid) > self.renice_after_s:
                reniced = True
                try:
                    os.setpriority(os.PRIO_PROCESS, pid, 19)
                except OSError:
                    pass
            ready, _, _ = select.select([r], [], [], left if reniced else min(left, self.renice_after_s / 2))
            if not ready:
                continue
            data = os.read(r, 1 << 20)
            if not data:
                if buf and not framed:
                    return "answered", bytes(buf), reniced
                return "died", None, reniced
            buf += data
            if framed and len(buf) >= 8 and len(buf) >= 8 + int.from_bytes(buf[:8], "big"):
                return "answered", bytes(buf[8:]), reniced

    def _decode(self, kind: str, value: Any, pid: int, timeout_s: float) -> Any:
        if kind == "killed":
            raise ServiceError(408, f"the query ran past the time limit of {timeout_s:g} s and was stopped; "
                                    "narrow it (LIMIT, more specific patterns)")
        if kind == "answered":
            what, payload = pickle.loads(value)
            if what == "ok":
                return payload
            if what == "bug":
                raise RuntimeError(f"query worker failed: {payload}")
            status_code, body, headers = payload
            detail = str(body.pop("detail", "error"))
            raise ServiceError(status_code, detail, headers, extra=body)
        _, status = os.waitpid(pid, 0)
        self.children.discard(pid)
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
        if sig in (signal.SIGABRT, signal.SIGKILL, signal.SIGBUS):
            raise ServiceError(413, f"the query needed more than its memory budget of {self.memory_bytes >> 20} MiB "
                                    "and was stopped; narrow it or add a LIMIT")
        if sig == signal.SIGSEGV:
            raise ServiceError(400, "the query crashed the worker that ran it (too deeply nested or too complex); "
                                    "simplify it")
        raise RuntimeError(f"query worker ended with status {status} and no answer")

    def _reap(self, pid: int) -> None:
        try:
            os.waitpid(pid, 0)
        except ChildProcessError:
            pass
        self.children.discard(pid)

    def close(self) -> None:
        """Stop the idle pooled workers (the service is shutting down)."""
        self.spares = 0
        self.bump()

    def _setup_child(self, parent: int) -> None:
        if os.getppid() != parent:
            os._exit(1)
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

    def _outcome(self, fn: Callable[..., Any], *args: Any) -> bytes:
        try:
            out: tuple[str, Any] = ("ok", fn(*args))
        except MemoryError:
            out = ("error", (413, {"detail": f"the query needed more than its memory budget of "
                                             f"{self.memory_bytes >> 20} MiB; narrow it or add a LIMIT"}, {}))
        except BaseException as exc:  # every failure goes back as a status and a message
            try:
                out = ("error", self.to_payload(exc))
            except BaseException:  # a bug: the parent answers 500 with its request id
                out = ("bug", f"{type(exc).__name__}: {exc}")
        return pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)

    def _serve(self, task_r: int, res_w: int, parent: int) -> None:
        """A pooled worker: run tasks until the parent closes the pipe."""
        code = 1
        try:
            self._setup_child(parent)
            while True:
                ready, _, _ = select.select([task_r], [], [], 2.0)
                if not ready:
                    if os.getppid() != parent:  # the server is gone: never outlive it (or hold its port)
                        break
                    continue
                head = _read_exact(task_r, 8)
                if not head:
                    code = 0
                    break
                name, args = pickle.loads(_read_exact(task_r, int.from_bytes(head, "big")))
                data = self._outcome(self.handlers[name], *args)
                _write_all(res_w, len(data).to_bytes(8, "big") + data)
        except BaseException:
            code = 1
        finally:
            os._exit(code)

    def _child(self, w: int, fn: Callable[[], Any], parent: int) -> None:
        code = 1
        try:
            self._setup_child(parent)
            _write_all(w, self._outcome(fn))
            os.close(w)  # the parent has its answer now, before this copy of the address space is torn down
            code = 0
        except BaseException:  # nothing may escape into the copy of the server's stack
            code = 1
        finally:
            os._exit(code)


class _Worker:
    """A pooled worker process: its pid, its task and result pipes, and the store generation it copied."""

    __slots__ = ("pid", "task_w", "res_r", "gen", "reniced", "tasks")

    def __init__(self, pid: int, task_w: int, res_r: int, gen: int) -> None:
        self.pid, self.task_w, self.res_r, self.gen, self.reniced, self.tasks = pid, task_w, res_r, gen, False, 0


_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def _cpu_s(pid: int) -> float:
    """CPU seconds (user + system) a child has used so far (0 if unknown)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / _TICK
    except (OSError, IndexError, ValueError):
        return 0.0


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _read_exact(fd: int, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = os.read(fd, n - len(buf))
        if not chunk:
            return bytes(buf)
        buf += chunk
    return bytes(buf)
