"""Entry point: ``python -m sim.thor_standin`` plays the Unity build ai2thor's Controller launches.

The Controller runs ``<local_executable_path> -screen-... `` (or ``-batchmode -nographics``)
with the AI2THOR_* variables set; see ``sim/thor_standin/__init__.py`` for the launcher.
"""
from __future__ import annotations

import importlib
import os
import sys
from typing import Any, Callable

from sim.thor_standin.transport import channel_from_env, serve

DEFAULT_WORLD = "sim.emulator:Emulator"


def parse_unity_args(argv: list[str]) -> dict[str, Any]:
    """Read the Unity player flags ai2thor's ``Controller.unity_command`` passes."""
    opts: dict[str, Any] = {"width": 300, "height": 300, "headless": False}
    i = 0
    while i < len(argv):
        flag = argv[i]
        if flag in ("-screen-width", "-screen-height") and i + 1 < len(argv):
            opts["width" if flag == "-screen-width" else "height"] = int(argv[i + 1])
            i += 1
        elif flag in ("-batchmode", "-nographics"):
            opts["headless"] = True
        i += 1
    return opts


def load_world_factory(spec: str) -> Callable[[], Any]:
    """``"package.module:Name"`` → the callable that builds the world."""
    module_name, _, attr = spec.partition(":")
    factory = getattr(importlib.import_module(module_name), attr or "Emulator")
    if not callable(factory):
        raise TypeError(f"{spec} is not callable")
    return factory


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    opts = parse_unity_args(argv)
    channel = channel_from_env()  # first, so Python sees EOF rather than a hang if we fail below
    try:
        from sim.thor_standin.server import StandinServer

        world = load_world_factory(os.environ.get("AI2THOR_STANDIN_WORLD", DEFAULT_WORLD))()
        server = StandinServer(world, width=opts["width"], height=opts["height"])
    except BaseException:
        channel.close()
        raise
    # Unity renders a frame per step unless Python asked for no server-side screenshots.
    screenshots = os.environ.get("AI2THOR_SERVER_SIDE_SCREENSHOT", "True") == "True" and not opts["headless"]

    def frame_for(action: dict[str, Any] | None) -> bytes | None:
        if not screenshots or (action is not None and action.get("renderImage") is False):
            return None
        return bytes(server.width * server.height * 3)  # a blank (black) RGB frame

    def handle(action: dict[str, Any]) -> tuple[dict[str, Any], bytes | None]:
        return server.handle(action), frame_for(action)

    print(f"ai2thor stand-in: serving {type(world).__name__} {opts}", file=sys.stderr, flush=True)
    answered = serve(channel, server.metadata, handle, frame_for(None))
    print(f"ai2thor stand-in: controller closed the connection after {answered} actions", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
