"""The real ai2thor 5.0.0 Controller, end to end, against the emulator-backed stand-in (no Unity).

Every Controller here is ai2thor's own: it mkfifos the pipes, launches the stand-in as its
``local_executable_path``, checks sequence ids and raises ValueError itself.
"""
from __future__ import annotations

import contextlib
import copy
import os
import sys
from pathlib import Path
from typing import Any, Iterator

import pytest

from ai2thor.controller import Controller
from ai2thor.server import Event as ThorEvent
from ai2thor.wsgi_server import WsgiServer

from sim.emulator import Emulator
from sim.protocol import SimBackend
from sim.thor_backend import ThorBackend, _pose_rank
from sim.thor_standin import LAUNCHER, write_launcher
from sim.thor_standin.server import StandinServer, classify_dispatch_error

pytestmark = pytest.mark.timeout(120)  # a wedged pipe must fail the test, not hang CI

FRIDGE = "Fridge|-02.10|+00.00|+01.07"
APPLE = "Apple|-00.47|+01.15|+00.48"
MICROWAVE = "Microwave|-00.24|+01.69|-02.53"
BOTTLE = "Bottle|+01.54|+00.89|-02.54"  # 2.8 m from the start pose: out of view
START_TIMEOUT = 30.0


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module", autouse=True)
def thor_home(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """ai2thor writes ~/.ai2thor/{log,releases,tmp}; keep that out of the user's home."""
    home = tmp_path_factory.mktemp("home")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HOME", str(home))
        mp.delenv("AI2THOR_STANDIN_WORLD", raising=False)
        mp.delenv("AI2THOR_VISIBILITY_DISTANCE", raising=False)
        yield home


@pytest.fixture(scope="module")
def launcher(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_launcher(tmp_path_factory.mktemp("launcher"))


def _unity_log(home: Path) -> str:
    log = home / ".ai2thor" / "log" / "unity.log"
    return log.read_text(errors="replace")[-4000:] if log.exists() else "(no unity.log)"


@contextlib.contextmanager
def running_controller(executable: Path, home: Path, **kwargs: Any) -> Iterator[Controller]:
    """A real Controller on the stand-in; always stopped, and its process must be gone afterwards."""
    kwargs.setdefault("scene", "FloorPlan1")
    kwargs.setdefault("x_display", ":0")  # Linux64 launch needs some DISPLAY string; the stand-in ignores it
    try:
        controller = Controller(
            local_executable_path=str(executable),
            server_start_timeout=START_TIMEOUT,
            server_timeout=START_TIMEOUT,
            **kwargs,
        )
    except Exception as exc:  # surface the stand-in's own traceback
        raise AssertionError(f"Controller failed to start the stand-in: {exc}\n{_unity_log(home)}") from exc
    proc = controller.server.unity_proc
    try:
        yield controller
    finally:
        controller.stop()
        assert proc.wait(timeout=5) is not None, "stand-in process survived Controller.stop()"


@pytest.fixture(scope="module")
def controller(launcher: Path, thor_home: Path) -> Iterator[Controller]:
    with running_controller(launcher, thor_home) as c:
        yield c


@pytest.fixture()
def fresh(controller: Controller) -> Controller:
    controller.reset("FloorPlan1")
    return controller


@pytest.fixture(scope="module")
def backend(launcher: Path, thor_home: Path) -> Iterator[ThorBackend]:
    b = ThorBackend.standin("FloorPlan1", launcher_dir=launcher.parent)
    try:
        yield b
    finally:
        b.stop()


def _obj(event: Any, object_id: str) -> dict[str, Any]:
    return next(o for o in event.metadata["objects"] if o["objectId"] == object_id)


# ------------------------------------------------------------- the real Controller, end to end
def test_controller_starts_standin_and_resets_to_the_requested_scene(controller: Controller) -> None:
    event = controller.last_event
    assert isinstance(event, ThorEvent)
    assert event.metadata["sceneName"] == "FloorPlan1_physics"
    assert event.metadata["lastAction"] == "Initialize" and event.metadata["lastActionSuccess"]
    assert controller.server.camera_near_plane == 0.01 and controller.server.camera_far_plane == 20.0


def test_scenes_in_build_lists_all_120_ithor_scenes_with_physics_suffix(controller: Controller) -> None:
    scenes = controller.scenes_in_build
    assert len(scenes) == 120
    assert {"FloorPlan1_physics", "FloorPlan230_physics", "FloorPlan430_physics"} <= scenes


def test_open_fridge_through_fifo_returns_the_emulators_new_state(fresh: Controller) -> None:
    assert _obj(fresh.last_event, FRIDGE)["isOpen"] is False
    event = fresh.step(action="OpenObject", objectId=FRIDGE, forceAction=True)
    assert event.metadata["lastAction"] == "OpenObject" and event.metadata["lastActionSuccess"]
    assert _obj(event, FRIDGE)["isOpen"] is True and _obj(event, FRIDGE)["openness"] == 1.0


def test_pickup_then_put_updates_inventory_and_containment(fresh: Controller) -> None:
    fresh.step(action="OpenObject", objectId=FRIDGE, forceAction=True)
    picked = fresh.step(action="PickupObject", objectId=APPLE, forceAction=True)
    assert picked.metadata["inventoryObjects"] == [{"objectId": APPLE, "objectType": "Apple"}]
    put = fresh.step(action="PutObject", objectId=FRIDGE, forceAction=True)
    assert put.metadata["lastActionSuccess"], put.metadata["errorMessage"]
    assert put.metadata["inventoryObjects"] == []
    assert APPLE in _obj(put, FRIDGE)["receptacleObjectIds"]
    assert FRIDGE in _obj(put, APPLE)["parentReceptacles"]


def test_reset_restores_the_initial_scene_state(fresh: Controller) -> None:
    fresh.step(action="OpenObject", objectId=FRIDGE, forceAction=True)
    event = fresh.reset("FloorPlan1")
    assert _obj(event, FRIDGE)["isOpen"] is False


def test_invalid_action_raises_value_error_from_ai2thors_controller_step(fresh: Controller) -> None:
    with pytest.raises(ValueError, match="^Invalid action: FlyToTheMoon$") as info:
        fresh.step(action="FlyToTheMoon")
    raised_in = Path(info.traceback[-1].path)
    assert raised_in.name == "controller.py" and raised_in.parent.name == "ai2thor"
    assert fresh.last_event.metadata["errorCode"] == "InvalidAction"


def test_unknown_argument_raises_value_error_with_invalid_argument_code(fresh: Controller) -> None:
    with pytest.raises(ValueError, match="called with invalid argument"):
        fresh.step(action="OpenObject", objectId=FRIDGE, bogusArgument=1)
    assert fresh.last_event.metadata["errorCode"] == "InvalidArgument"


def test_missing_argument_raises_value_error_with_missing_arguments_code(fresh: Controller) -> None:
    with pytest.raises(ValueError, match="missing the following arguments: objectId"):
        fresh.step(action="OpenObject")
    assert fresh.last_event.metadata["errorCode"] == "MissingArguments"


def test_plain_action_failure_is_returned_not_raised(fresh: Controller) -> None:
    event = fresh.step(action="PickupObject", objectId=BOTTLE)
    assert event.metadata["lastActionSuccess"] is False
    assert "Target object not found within the specified visibility." in event.metadata["errorMessage"]
    with pytest.raises(RuntimeError, match="Target object not found"):
        fresh.step(action="PickupObject", objectId=BOTTLE, raise_for_failure=True)


def test_unity_global_keys_are_not_passed_to_the_emulator_as_arguments(fresh: Controller) -> None:
    event = fresh.step(action="Pass", renderImage=True, renderInstanceSegmentation=False, agentId=0)
    assert event.metadata["lastActionSuccess"] and event.metadata["lastAction"] == "Pass"


def test_frames_are_blank_images_of_the_requested_size(fresh: Controller) -> None:
    frame = fresh.step(action="Pass").frame
    assert frame is not None and frame.shape == (300, 300, 3) and not frame.any()


def test_reset_with_new_size_sends_change_resolution(launcher: Path, thor_home: Path) -> None:
    with running_controller(launcher, thor_home, width=300, height=300) as c:
        event = c.reset("FloorPlan1", width=200, height=120)
        assert (event.metadata["screenWidth"], event.metadata["screenHeight"]) == (200, 120)
        assert c.step(action="Pass").frame.shape == (120, 200, 3)


def test_headless_launch_sends_no_frames(launcher: Path, thor_home: Path) -> None:
    with running_controller(launcher, thor_home, headless=True) as c:
        event = c.step(action="Pass")
        assert event.frame is None and event.metadata["lastActionSuccess"]


def test_wsgi_server_class_runs_the_same_actions(launcher: Path, thor_home: Path) -> None:
    with running_controller(launcher, thor_home, server_class=WsgiServer) as c:
        event = c.step(action="OpenObject", objectId=FRIDGE, forceAction=True)
        assert _obj(event, FRIDGE)["isOpen"] is True
        with pytest.raises(ValueError, match="Invalid action"):
            c.step(action="FlyToTheMoon")


def test_committed_launcher_is_executable_and_starts_with_the_configured_python(
    thor_home: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert os.access(LAUNCHER, os.X_OK), f"{LAUNCHER} lost its executable bit"
    if any(ch.isspace() for ch in str(LAUNCHER)):
        pytest.skip("ai2thor splits the executable path with shlex; this checkout's path has spaces")
    monkeypatch.setenv("AI2THOR_STANDIN_PYTHON", sys.executable)
    with running_controller(LAUNCHER, thor_home) as c:
        assert c.step(action="Pass").metadata["lastActionSuccess"]


def test_standin_that_cannot_build_its_world_times_out_and_logs_why(
    launcher: Path, thor_home: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The stand-in opens its pipe before building the world, so ai2thor's read times out
    # (after server_start_timeout) instead of blocking forever in open().
    monkeypatch.setenv("AI2THOR_STANDIN_WORLD", "sim.no_such_module:World")
    with pytest.raises(TimeoutError):
        Controller(local_executable_path=str(launcher), scene="FloorPlan1", x_display=":0",
                   server_start_timeout=2.0, server_timeout=2.0)
    assert "No module named 'sim.no_such_module'" in _unity_log(thor_home)


# ------------------------------------------------------------------------------ ThorBackend
def test_thor_backend_satisfies_the_sim_protocol(backend: ThorBackend) -> None:
    assert isinstance(backend, SimBackend)
    assert isinstance(backend.last_event, ThorEvent)


def test_go_to_object_becomes_interactable_pose_plus_teleport(backend: ThorBackend) -> None:
    backend.reset("FloorPlan1")
    assert backend.step("OpenObject", objectId=FRIDGE).metadata["lastActionSuccess"] is False  # too far
    event = backend.step("GoToObject", objectId=FRIDGE)
    assert event.metadata["lastAction"] == "GoToObject" and event.metadata["lastActionSuccess"]
    pose = event.metadata["actionReturn"]
    agent = event.metadata["agent"]
    assert (agent["position"]["x"], agent["position"]["z"]) == (pose["x"], pose["z"])
    assert agent["rotation"]["y"] == pose["rotation"] and agent["cameraHorizon"] == pose["horizon"]
    assert backend.controller.last_event.metadata["lastAction"] == "TeleportFull"  # what really ran
    assert _obj(event, FRIDGE)["visible"] is True
    opened = backend.step("OpenObject", objectId=FRIDGE)  # no forceAction: the pose must really serve
    assert opened.metadata["lastActionSuccess"], opened.metadata["errorMessage"]


def test_go_to_object_picks_the_pose_nearest_the_object(backend: ThorBackend) -> None:
    backend.reset("FloorPlan1")
    poses = backend.controller.step(action="GetInteractablePoses", objectId=MICROWAVE).metadata["actionReturn"]
    target = _obj(backend.last_event, MICROWAVE)["position"]
    nearest = min(((p["x"] - target["x"]) ** 2 + (p["z"] - target["z"]) ** 2) ** 0.5 for p in poses)
    pose = backend.step("GoToObject", objectId=MICROWAVE).metadata["actionReturn"]
    assert ((pose["x"] - target["x"]) ** 2 + (pose["z"] - target["z"]) ** 2) ** 0.5 == pytest.approx(nearest)


def test_go_to_unknown_object_is_a_failure_event_not_an_exception(backend: ThorBackend) -> None:
    backend.reset("FloorPlan1")
    before = backend.last_event.metadata["agent"]["position"]
    event = backend.step("GoToObject", objectId="Unicorn|+01.00|+00.00|+01.00")
    assert event.metadata["lastAction"] == "GoToObject" and event.metadata["lastActionSuccess"] is False
    assert "is not the objectId on any object in the scene" in event.metadata["errorMessage"]
    assert event.metadata["agent"]["position"] == before


def test_go_to_object_argument_errors_raise_value_error(backend: ThorBackend) -> None:
    with pytest.raises(ValueError, match="missing the following arguments: objectId"):
        backend.step("GoToObject")
    with pytest.raises(ValueError, match="invalid argument"):
        backend.step("GoToObject", objectId=FRIDGE, speed=3)


def test_other_actions_pass_through_and_invalid_ones_raise(backend: ThorBackend) -> None:
    backend.reset("FloorPlan1")
    event = backend.step({"action": "OpenObject", "objectId": FRIDGE, "forceAction": True})
    assert _obj(event, FRIDGE)["isOpen"] is True and backend.last_event is event
    with pytest.raises(ValueError, match="Invalid action: Teleportt"):
        backend.step("Teleportt")


def test_reset_to_a_recorded_metadata_dict_starts_from_that_state(backend: ThorBackend) -> None:
    md = copy.deepcopy(dict(backend.reset("FloorPlan1").metadata))
    for o in md["objects"]:
        if o["objectId"] == FRIDGE:
            o["isOpen"], o["openness"] = True, 1.0
    event = backend.reset({"sceneName": "FloorPlan1", "objects": md["objects"]})
    assert _obj(event, FRIDGE)["isOpen"] is True


def test_thor_backend_gives_the_emulators_metadata_for_an_action_sequence(backend: ThorBackend) -> None:
    sequence: list[tuple[str, dict[str, Any]]] = [
        ("OpenObject", {"objectId": FRIDGE, "forceAction": True}),
        ("PickupObject", {"objectId": APPLE, "forceAction": True}),
        ("PutObject", {"objectId": FRIDGE, "forceAction": True}),
        ("CloseObject", {"objectId": FRIDGE, "forceAction": True}),
        ("OpenObject", {"objectId": MICROWAVE, "forceAction": True}),
        ("RotateLeft", {}),
        ("LookDown", {}),
        ("PickupObject", {"objectId": BOTTLE}),  # a failure, compared too
    ]
    emulator = Emulator()
    emulator.reset("FloorPlan1")
    backend.reset("FloorPlan1")
    for action, kwargs in sequence:
        direct = dict(emulator.step(action, **kwargs).metadata)
        via_thor = dict(backend.step(action, **kwargs).metadata)
        assert via_thor.keys() == direct.keys(), action
        diff = [k for k in direct if via_thor[k] != direct[k]]
        assert diff == [], f"{action}: {diff}"


def test_local_build_launches_even_without_any_x_display(
    launcher: Path, thor_home: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # ai2thor would put DISPLAY=None into the child's environment; ThorBackend supplies a placeholder.
    monkeypatch.delenv("DISPLAY", raising=False)
    b = ThorBackend(local_executable_path=str(launcher), scene="FloorPlan1",
                    server_start_timeout=START_TIMEOUT, server_timeout=START_TIMEOUT)
    try:
        assert b.last_event.metadata["sceneName"] == "FloorPlan1_physics"
    finally:
        b.stop()


def test_stop_ends_the_standin_process_and_is_idempotent(launcher: Path, thor_home: Path) -> None:
    b = ThorBackend.standin("FloorPlan1", launcher_dir=launcher.parent)
    proc = b.controller.server.unity_proc
    assert proc.poll() is None
    b.stop()
    b.stop()
    assert proc.wait(timeout=5) is not None


# ----------------------------------------------------------------- without any process
class ScriptedController:
    """Answers GetInteractablePoses with fixed poses; TeleportFull succeeds only for ``reachable``."""

    def __init__(self, poses: list[dict[str, Any]], reachable: set[tuple[float, float]], target: dict[str, float]) -> None:
        self.poses, self.reachable, self.calls = poses, reachable, []
        self.base = {
            "objects": [{"objectId": "Mug|1", "position": target}],
            "agent": {"position": {"x": 0.0, "y": 0.9, "z": 0.0}},
            "screenWidth": 4, "screenHeight": 4, "errorMessage": "", "errorCode": None,
        }
        self.last_event = ThorEvent(dict(self.base, lastAction="Initialize", lastActionSuccess=True, actionReturn=None))

    def step(self, action: str | None = None, **kwargs: Any) -> ThorEvent:
        self.calls.append((action, kwargs))
        if action == "GetInteractablePoses":
            md = dict(self.base, lastAction=action, lastActionSuccess=True, actionReturn=copy.deepcopy(self.poses))
        else:
            ok = (kwargs["position"]["x"], kwargs["position"]["z"]) in self.reachable
            md = dict(self.base, lastAction=action, lastActionSuccess=ok, actionReturn=None,
                      errorMessage="" if ok else "blocked")
        self.last_event = ThorEvent(md)
        return self.last_event

    def stop(self) -> None:
        pass


def _pose(x: float, z: float, rotation: float = 0.0, standing: bool = True, horizon: float = 0.0) -> dict[str, Any]:
    return {"x": x, "y": 0.9, "z": z, "rotation": rotation, "standing": standing, "horizon": horizon}


def test_go_to_object_tries_poses_nearest_first_until_a_teleport_succeeds() -> None:
    poses = [_pose(3.0, 0.0), _pose(1.5, 0.0), _pose(1.0, 0.0)]
    scripted = ScriptedController(poses, reachable={(1.5, 0.0)}, target={"x": 0.5, "y": 1.0, "z": 0.0})
    event = ThorBackend(scripted).step("GoToObject", objectId="Mug|1")
    teleports = [kw["position"]["x"] for a, kw in scripted.calls if a == "TeleportFull"]
    assert teleports == [1.0, 1.5]
    assert event.metadata["lastActionSuccess"] and event.metadata["actionReturn"]["x"] == 1.5
    _, kwargs = scripted.calls[-1]
    assert kwargs["rotation"] == {"x": 0.0, "y": 0.0, "z": 0.0} and kwargs["standing"] is True


def test_go_to_object_with_no_poses_is_a_clear_failure() -> None:
    scripted = ScriptedController([], reachable=set(), target={"x": 0.0, "y": 0.0, "z": 0.0})
    event = ThorBackend(scripted).step("GoToObject", objectId="Mug|1")
    assert event.metadata["lastActionSuccess"] is False
    assert event.metadata["errorMessage"] == "No interactable pose found for object Mug|1."
    assert [a for a, _ in scripted.calls] == ["GetInteractablePoses"]


def test_go_to_object_gives_up_after_max_teleport_tries() -> None:
    poses = [_pose(float(i), 0.0) for i in range(1, 20)]
    scripted = ScriptedController(poses, reachable=set(), target={"x": 0.0, "y": 0.0, "z": 0.0})
    event = ThorBackend(scripted, max_teleport_tries=3).step("GoToObject", objectId="Mug|1")
    assert [a for a, _ in scripted.calls].count("TeleportFull") == 3
    assert event.metadata["lastActionSuccess"] is False and "3 nearest interactable poses" in event.metadata["errorMessage"]


def test_pose_rank_prefers_standing_then_facing_the_object_at_equal_distance() -> None:
    target, agent = {"x": 0.0, "z": 1.0}, {"x": 0.0, "z": 0.0}
    crouched, away, facing = _pose(0, 0, 0.0, standing=False), _pose(0, 0, 180.0), _pose(0, 0, 0.0, horizon=30.0)
    assert sorted([crouched, away, facing], key=lambda p: _pose_rank(p, target, agent)) == [facing, away, crouched]


def test_dispatch_errors_map_to_the_error_codes_controller_step_raises_for() -> None:
    assert classify_dispatch_error(ValueError("Invalid action: Fly")) == "InvalidAction"
    assert classify_dispatch_error(ValueError("action: A is missing the following arguments: x")) == "MissingArguments"
    assert classify_dispatch_error(ValueError("Ambiguous action: A x")) == "AmbiguousAction"
    assert classify_dispatch_error(ValueError("action: A has an invalid argument: p (==v).")) == "InvalidArgument"


def test_standin_server_echoes_unity_owned_fields_over_the_worlds_metadata() -> None:
    server = StandinServer(Emulator(), width=64, height=48)
    md = server.handle({"action": "Pass", "sequenceId": 7})
    assert (md["screenWidth"], md["screenHeight"], md["thirdPartyCameras"]) == (64, 48, [])
    refused = server.handle({"action": "CreateHouse", "house": {"rooms": [], "objects": []}, "sequenceId": 8})
    assert refused["lastActionSuccess"] is False and "ProcTHOR" in refused["errorMessage"]
