"""Unity's half of ai2thor's two wire protocols (FIFO and WSGI), for the stand-in.

Mirrors ai2thor 5.0.0 ``fifo_server.py`` / ``wsgi_server.py`` from the other side:

* FIFO: Unity writes ``server.pipe`` and reads ``client.pipe``. Every field is a
  ``struct "!BI"`` header (type, big-endian length) plus body; a message ends with an
  END_OF_MESSAGE header (0xFF, length 0). Metadata goes as msgpack, actions come as JSON.
* WSGI: Unity POSTs ``/train`` with form fields ``metadata`` (JSON) and ``token``; the
  response body is the next action as JSON. An empty action ``{}`` means "stop".

Both send the envelope ``{"agents": [md], "sequenceId", "activeAgentId", "thirdPartyCameras"}``
whose sequenceId echoes the action just answered (0 for the first message).
"""
from __future__ import annotations

import json
import os
import struct
import urllib.parse
import urllib.request
from typing import Any, BinaryIO, Callable

import msgpack

HEADER = struct.Struct("!BI")
METADATA = 1
ACTION = 2
RGB_IMAGE = 4
END_OF_MESSAGE = 0xFF

Handler = Callable[[dict[str, Any]], tuple[dict[str, Any], bytes | None]]


def _plain(obj: Any) -> Any:
    """msgpack/json fallback for numpy scalars and arrays a world may put in metadata."""
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if hasattr(obj, "item"):
        return obj.item()
    raise TypeError(f"cannot serialize {type(obj).__name__} in metadata")


def envelope(agent_metadata: dict[str, Any], sequence_id: int) -> dict[str, Any]:
    """The multi-agent wrapper ai2thor's ``Server.create_event`` unpacks."""
    return {
        "agents": [agent_metadata],
        "sequenceId": int(sequence_id),
        "activeAgentId": 0,
        "thirdPartyCameras": agent_metadata.get("thirdPartyCameras") or [],
    }


class FifoChannel:
    """Unity's end of the two named pipes that ai2thor's FifoServer creates."""

    def __init__(self, server_pipe_path: str, client_pipe_path: str) -> None:
        self.server_pipe_path = server_pipe_path
        self.client_pipe_path = client_pipe_path
        # Open our write end first: Python blocks on opening its read end until we do,
        # so a stand-in that dies afterwards gives Python an EOF instead of a hang.
        self._out: BinaryIO = open(server_pipe_path, "wb")
        self._in: BinaryIO | None = None

    def send(self, metadata: dict[str, Any], sequence_id: int, rgb: bytes | None = None) -> None:
        body = msgpack.packb(envelope(metadata, sequence_id), use_bin_type=True, default=_plain)
        parts = [HEADER.pack(METADATA, len(body)), body]
        if rgb is not None:
            parts += [HEADER.pack(RGB_IMAGE, len(rgb)), rgb]
        parts.append(HEADER.pack(END_OF_MESSAGE, 0))
        self._out.write(b"".join(parts))
        self._out.flush()

    def _read_exact(self, size: int) -> bytes | None:
        assert self._in is not None
        chunks: list[bytes] = []
        while size > 0:
            chunk = self._in.read(size)
            if not chunk:
                return None  # Python closed the pipe
            chunks.append(chunk)
            size -= len(chunk)
        return b"".join(chunks)

    def receive(self) -> dict[str, Any] | None:
        """The next action dict, or None when Python has closed its end."""
        if self._in is None:
            self._in = open(self.client_pipe_path, "rb")
        action: dict[str, Any] | None = None
        while True:
            header = self._read_exact(HEADER.size)
            if header is None:
                return None
            field, length = HEADER.unpack(header)
            if field == END_OF_MESSAGE:
                return action
            body = self._read_exact(length) if length else b""
            if body is None:
                return None
            if field == ACTION:
                action = json.loads(body.decode("utf-8"))

    def close(self) -> None:
        for pipe in (self._out, self._in):
            if pipe is not None:
                try:
                    pipe.close()
                except OSError:  # the reader may already be gone
                    pass


class WsgiChannel:
    """Unity's HTTP client side of ai2thor's WsgiServer (metadata only, no images)."""

    def __init__(self, host: str, port: int, token: str | None, timeout: float = 3600.0) -> None:
        self.url = f"http://{host}:{port}/train"
        self.token = token or ""
        self.timeout = timeout
        self._pending: dict[str, Any] | None = None

    def send(self, metadata: dict[str, Any], sequence_id: int, rgb: bytes | None = None) -> None:
        # The reply to this POST is the next action, so sending and receiving are one request.
        form = {
            "metadata": json.dumps(envelope(metadata, sequence_id), default=_plain),
            "token": self.token,
        }
        data = urllib.parse.urlencode(form).encode("ascii")
        request = urllib.request.Request(self.url, data=data, method="POST")
        request.add_header("Content-Type", "application/x-www-form-urlencoded")
        try:
            with urllib.request.urlopen(request, timeout=self.timeout) as response:
                self._pending = json.loads(response.read().decode("utf-8") or "{}")
        except OSError:
            self._pending = {}  # the controller went away: treat as stop

    def receive(self) -> dict[str, Any] | None:
        action, self._pending = self._pending, None
        return action if action else None  # WsgiServer.stop() answers with {}

    def close(self) -> None:
        pass


def channel_from_env(env: dict[str, str] | None = None) -> FifoChannel | WsgiChannel:
    """Open the channel the AI2THOR_* variables that ai2thor's Controller sets describe."""
    env = dict(os.environ if env is None else env)
    kind = env.get("AI2THOR_SERVER_TYPE", "FIFO").upper()
    if kind == "FIFO":
        try:
            server, client = env["AI2THOR_FIFO_SERVER_PIPE_PATH"], env["AI2THOR_FIFO_CLIENT_PIPE_PATH"]
        except KeyError as exc:
            raise SystemExit(f"ai2thor stand-in: {exc.args[0]} is not set; start it through ai2thor's Controller") from None
        return FifoChannel(server, client)
    if kind == "WSGI":
        return WsgiChannel(env.get("AI2THOR_HOST", "127.0.0.1"), int(env["AI2THOR_PORT"]), env.get("AI2THOR_CLIENT_TOKEN"))
    raise SystemExit(f"ai2thor stand-in: unknown AI2THOR_SERVER_TYPE {kind!r}")


def serve(channel: FifoChannel | WsgiChannel, initial: dict[str, Any], handle: Handler, rgb: bytes | None = None) -> int:
    """Send the initial message, then answer actions until Python hangs up; return the count."""
    channel.send(initial, 0, rgb)  # Controller.start() waits for this one (sequenceId 0)
    answered = 0
    try:
        while True:
            action = channel.receive()
            if action is None:
                return answered
            metadata, frame = handle(action)
            channel.send(metadata, int(action.get("sequenceId", 0)), frame)
            answered += 1
    except BrokenPipeError:  # Python stopped reading: the session is over
        return answered
    finally:
        channel.close()
