"""Live teleoperation and the experiment protocol, without a display or a device.

SDL runs on its dummy video driver; the devices are the keyboard (posted key
events), SDL's virtual joystick and the scripted stand-in.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from click.testing import CliRunner
from mcap.reader import make_reader

from sbc_cli.cli import main
from sbc_cli.config import Config, TeleopConfig, config_from_dict
from sbc_cli.errors import OutputExistsError
from sbc_cli.logs.reader import read_session
from sbc_cli.teleop.control import CameraFrame, human_command
from sbc_cli.teleop.devices import DeviceError, shape_axes

pygame = pytest.importorskip("pygame")
pytest.importorskip("foxglove")

FAST = {"estimate": {"calibration_sets": 2}}


@pytest.fixture(autouse=True)
def headless(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")


def _toml(tmp_path, text=""):
    path = tmp_path / "cfg.toml"
    path.write_text("[estimate]\ncalibration_sets = 2\n" + text)
    return str(path)


def test_shape_axes_maps_inverts_and_applies_the_dead_zone():
    cfg = TeleopConfig(axis_x=2, axis_y=0, invert_y=True, dead_zone=0.2)
    assert shape_axes([0.1, 0.0, 0.1], cfg) == (0.0, 0.0)  # inside the dead zone
    ax, ay = shape_axes([-1.0, 0.0, 0.0], cfg)
    assert (ax, ay) == pytest.approx((0.0, 1.0))  # axis 0 inverted is camera Y
    ax, ay = shape_axes([0.0, 0.9, 0.6], cfg)  # axis 1 unused
    assert ax == pytest.approx((0.6 - 0.2) / 0.8) and ay == 0.0
    assert np.hypot(*shape_axes([1.0, 0.0, 1.0], cfg)) == pytest.approx(1.0)  # unit disk
    with pytest.raises(DeviceError, match="has 2 axes"):
        shape_axes([0.0, 0.0], cfg)


def test_human_command_moves_in_the_camera_plane_and_follows_depth():
    cam = CameraFrame(x=np.array([1.0, 0, 0]), y=np.array([0, 0, 1.0]),
                      forward=np.array([0, 1.0, 0]))
    tip, true = np.zeros(3), np.array([0.1, 0.004, 0.0])
    x = human_command((1.0, 0.0), cam, tip, true, 0.025, "none", 20.0)
    assert np.allclose(x, [0.025, 0, 0])
    x = human_command((0.0, 0.0), cam, tip, true, 0.025, "follow", 20.0)
    # depth gap 4 mm closes at 25 mm/s: 1.25 mm a step, never overshooting
    assert np.allclose(x, [0, 0.025, 0])
    x = human_command((0.0, 0.0), cam, tip, np.array([0, 0.0005, 0]), 0.025, "follow", 20.0)
    assert np.allclose(x, [0, 0.0005 * 20, 0])


def test_camera_frame_agrees_with_the_view_projection():
    from sbc_cli.scene.mico import MicoScene
    from sbc_cli.teleop.view import Projector

    with MicoScene(Config().scene) as scene:
        view, proj = scene.camera(640, 480)
        cam = CameraFrame.from_view(view)
        project = Projector(view, proj, 640, 480)
        p = scene.bolts[0]
        (u0, v0), (u1, _), (_, v2) = project([p, p + 0.05 * cam.x, p + 0.05 * cam.y])
    assert u1 > u0 + 10 and v2 < v0 - 10  # X is right, Y is up on screen
    assert abs(cam.x @ cam.y) < 1e-6 and abs(cam.x @ cam.forward) < 1e-6


def _post(*keys):
    pygame.display.init()
    for key in keys:
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key))


def test_keyboard_trial_logs_the_key_as_camera_x(tmp_path):
    cfg = _toml(tmp_path, "[experiment]\ntime_limit = 1.0\nstuck_window = 0.5\n")
    _post(pygame.K_RIGHT)
    out = tmp_path / "kb.mcap"
    result = CliRunner().invoke(main, ["teleop", "--out", str(out), "--device", "keyboard",
                                       "--bolts", "1", "--no-live", "--no-realtime",
                                       "--foxglove", "--config", cfg])
    assert result.exit_code == 0, result.output
    session = read_session(out)
    meta = session.metadata
    assert (meta["source"], meta["session_kind"], meta["device"]) == (
        "sbc teleop", "teleop", "keyboard")
    assert json.loads(meta["bolts_in_trial"]) == [1] and meta["condition"] == "LL"
    from sbc_cli.scene.mico import MicoScene

    with MicoScene(Config().scene) as scene:
        cam = CameraFrame.from_view(scene.camera()[0])
    speed = Config().human.speed
    assert np.allclose(session.x @ cam.x, speed) and np.allclose(session.x @ cam.y, 0.0)
    with open(out, "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert {"/tf", "/sbc/arm", "/sbc/scene"} <= topics


def test_escape_stops_the_trial_without_a_log(tmp_path):
    _post(pygame.K_ESCAPE)
    out = tmp_path / "esc.mcap"
    result = CliRunner().invoke(main, ["teleop", "--out", str(out), "--device", "keyboard",
                                       "--no-live", "--no-realtime", "--config",
                                       _toml(tmp_path)])
    assert result.exit_code == 1
    assert "no log written" in result.output
    assert list(tmp_path.glob("*.mcap")) == [] and list(tmp_path.glob(".*tmp")) == []


def test_missing_devices_are_one_line_errors(tmp_path):
    for device, text in (("joystick", "no joystick 0"), ("spacemouse", "SpaceMouse")):
        result = CliRunner().invoke(main, ["teleop", "--out", str(tmp_path / "x.mcap"),
                                           "--device", device, "--no-live", "--config",
                                           _toml(tmp_path)])
        assert result.exit_code == 1, result.output
        assert text in result.output and "Traceback" not in result.output


def test_orders_and_draws_are_seeded_and_shared():
    from sbc_cli.teleop.protocol import condition_plans, experiment_conditions, trial_order

    # Pinned: a recorded session's order and draws must come out the same on every
    # machine and version, so a change of stream or seeding fails here.
    assert trial_order(0, "P01", 12) == [11, 4, 10, 3, 7, 5, 2, 9, 8, 6, 0, 1]
    assert trial_order(1, "P01", 12) == [6, 0, 7, 9, 11, 1, 5, 3, 10, 4, 8, 2]
    assert trial_order(0, "P01", 12) != trial_order(0, "P02", 12)
    cfg = Config()
    bolts = np.arange(18, dtype=float).reshape(6, 3)
    cond = experiment_conditions(cfg)[3]
    a = condition_plans(cfg, bolts, 0, cond)
    assert [(p.bolt, p.wrong_id) for p in a] == [(0, 3), (3, 0), (1, 5)]
    assert [p.bolt for p in condition_plans(cfg, bolts, 1, cond)] == [3, 2, 0]
    assert all(p.wrong_id is not None and p.tau == 10.0 for p in a)
    assert np.allclose(np.linalg.norm(a[0].perceived - bolts, axis=1), 0.03)


def test_live_trials_end_by_the_experimenters_rules(tmp_path):
    """`sbc teleop` and `sbc experiment` run their approaches under `Config.for_experiment()`."""
    from sbc_cli.teleop.protocol import run_experiment, run_teleop
    from sbc_cli.teleop.session import LiveSession

    # [trial]'s own limit would let the scripted stand-in run for 60 s; the
    # experimenter's 0.5 s ends every approach first (no bolt is 0.5 s away)
    config = config_from_dict({**FAST, "teleop": {"device": "scripted"},
                               "experiment": {"time_limit": 0.5},
                               "protocol": {"policies": ["bell"], "bolts_per_trial": 2}})
    assert config.trial.time_limit == 60.0

    def factory():
        return LiveSession(config, view=False, realtime=False)

    res = run_teleop(tmp_path / "t.mcap", config, factory)
    assert res.outcomes == ("timeout", "timeout") and res.durations == (0.5, 0.5)
    done = run_experiment(tmp_path / "P01", "P01", config, factory).done
    assert len(done) == 4 and all(r["outcomes"] == ["timeout"] * 2 and
                                  r["durations"] == [0.5, 0.5] for r in done)


def _small_config():
    return config_from_dict({**FAST, "experiment": {
        "conditions": ["LL", "HH"], "condition_intent_s": [5.0, 10.0],
        "condition_autonomy_m": [0.01, 0.03]},
        "protocol": {"policies": ["negative", "bell"], "bolts_per_trial": 1},
        "teleop": {"device": "scripted"}})


def test_interrupt_resumes_at_a_trial_boundary(tmp_path):
    from sbc_cli.teleop.protocol import run_experiment
    from sbc_cli.teleop.session import LiveSession, SessionInterruptedError

    config = _small_config()
    asked = []

    class Questioner:
        def __init__(self, stop_at=None):
            self.stop_at = stop_at

        def ask(self, statements, low, high, title):
            if len(asked) + 1 == self.stop_at:
                raise SessionInterruptedError("operator stop")
            asked.append(title)
            return [low + (k % (high - low + 1)) for k in range(len(statements))]

    def factory():
        return LiveSession(config, view=False, realtime=False)

    out = tmp_path / "P03"
    with pytest.raises(SessionInterruptedError):
        run_experiment(out, "P03", config, factory, seed=1, questioner=lambda s: Questioner(2))
    manifest = json.loads((out / "manifest.json").read_text())
    assert [r["questionnaire"] for r in manifest["done"]] == [True, False]
    first = {r["path"]: r["sha256"] for r in manifest["done"]}
    with pytest.raises(OutputExistsError, match="participant 'P03'"):
        run_experiment(out, "P04", config, factory, seed=1, questioner=lambda s: Questioner())
    res = run_experiment(out, "P03", config, factory, seed=1, questioner=lambda s: Questioner())
    assert res.resumed_from == 2 and res.complete and len(asked) == 4
    manifest = json.loads((out / "manifest.json").read_text())
    assert all(manifest["done"][k]["sha256"] == first[p] for k, p in
               enumerate(first))  # recorded trials are not rerun
    assert sorted(r["trial"] for r in manifest["done"]) == [0, 1, 2, 3]
    with open(out / "questionnaire.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 * 8 and {r["participant"] for r in rows} == {"P03"}


def _pilot_joystick(monkeypatch, stick):
    """Let the scripted stand-in move the virtual stick, read back through SDL."""
    from sbc_cli.teleop import devices

    pilot = devices.ScriptedDevice()
    real_poll = devices.JoystickDevice.poll

    def poll(self, obs):
        ax, ay = pilot.poll(obs).axes
        scale = 1.0 / 0.9  # undo the 0.1 dead zone's rescaling, roughly
        stick.set_axes([ax * scale, -ay * scale, 0.0, 0.0])  # SDL up is negative
        return real_poll(self, obs)

    monkeypatch.setattr(devices.JoystickDevice, "poll", poll)


@pytest.mark.slow
def test_virtual_joystick_experiment_feeds_metrics_compare_and_report(tmp_path, monkeypatch):
    from _sdl_virtual import VirtualJoystick

    stick = VirtualJoystick()
    try:
        _pilot_joystick(monkeypatch, stick)
        out = tmp_path / "P01"
        answers = "".join(f"{1 + (k % 5)}\n" for k in range(12 * 8))
        result = CliRunner().invoke(main, [
            "experiment", "--participant", "P01", "--out", str(out), "--device", "joystick",
            "--no-live", "--no-realtime", "--config", _toml(tmp_path)], input=answers)
    finally:
        stick.detach()
    assert result.exit_code == 0, result.output
    assert "12 trial(s) recorded, complete" in result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["format"] == "sbc-experiment-session" and manifest["complete"]
    order = [c["trial"] for c in manifest["order"]]
    assert sorted(order) == list(range(12)) and order != list(range(12))
    logs = sorted((out / "logs").glob("*.mcap"))
    assert len(logs) == 12
    meta = read_session(logs[0]).metadata
    for key in ("source", "session_kind", "participant", "condition", "trial", "trial_order",
                "policy", "intent_tau_s", "autonomy_offset_m", "rate_hz", "success_radius",
                "bolts", "config", "config_digest", "device", "bolts_in_trial"):
        assert key in meta, key
    assert meta["device"].startswith("sdl:") and meta["session_kind"] == "experiment"
    assert not {"intent_level", "autonomy_level", "set"} & set(meta)
    with open(out / "questionnaire.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 96 and set(rows[0]) == {"participant", "condition", "policy", "trial",
                                                 "statement", "agreement"}
    runner = CliRunner()
    table = tmp_path / "m.csv"
    r = runner.invoke(main, ["metrics", str(out), "--out", str(table)])
    assert r.exit_code == 0, r.output
    with open(table, newline="") as f:
        approaches = list(csv.DictReader(f))
    assert len(approaches) == 36 and {a["participant"] for a in approaches} == {"P01"}
    # the stand-in reaches bolts (17 of 36 in the tool-down world of docs/world.md, where
    # the approach from home is mostly downward, across the camera plane)
    assert sum(a["success"] == "True" for a in approaches) >= 12
    r = runner.invoke(main, ["compare", str(table), "--out", str(tmp_path / "c.csv")])
    assert r.exit_code == 0, r.output
    r = runner.invoke(main, ["report", str(out), "--out", str(tmp_path / "r.html")])
    assert r.exit_code in (0, 3), r.output
    assert "36 approaches" in r.output


def test_live_stream_reaches_a_foxglove_client(tmp_path):
    """A WebSocket client on localhost sees sbc's channels and receives the step records."""
    import struct

    ws = pytest.importorskip("websockets.sync.client")
    from sbc_cli.teleop.protocol import run_teleop
    from sbc_cli.teleop.session import LiveSession

    config = config_from_dict({**FAST, "teleop": {"device": "scripted"},
                               "experiment": {"time_limit": 1.0}})
    session = LiveSession(config, view=False, live_port=0, realtime=False)
    with ws.connect(f"ws://127.0.0.1:{session.live.port}",
                    subprotocols=["foxglove.sdk.v1"]) as client:
        channels = {}
        while "/sbc/step" not in channels:
            msg = json.loads(client.recv(timeout=5))
            if msg.get("op") == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        assert {"/tf", "/sbc/arm", "/sbc/scene", "/sbc/commands", "/sbc/approach"} <= set(
            channels)
        assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
        client.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 7, "channelId": channels["/sbc/step"]["id"]}]}))
        import time
        time.sleep(0.3)  # let the server take the subscription before the trial starts
        res = run_teleop(tmp_path / "live.mcap", config, lambda: session, bolts=(2,))
        steps = []
        while len(steps) < res.n_steps:
            frame = client.recv(timeout=5)
            if isinstance(frame, bytes) and frame[0] == 1:
                sub, = struct.unpack_from("<I", frame, 1)
                assert sub == 7
                steps.append(json.loads(frame[13:]))
    assert [s["t"] for s in steps] == pytest.approx([i / 20 for i in range(res.n_steps)])
    assert all(0.0 <= s["alpha"] <= 1.0 for s in steps)


def test_spacemouse_path_with_a_stand_in_library(monkeypatch):
    import sys
    import types

    from sbc_cli.teleop.devices import Observation, SpaceMouseDevice

    class State:
        x, y, z, buttons = 0.5, 0.8, 0.3, [0, 0]

    class Dev:
        name = "SpaceMouse Compact"

        def read(self):
            return State()

        def close(self):
            pass

    monkeypatch.setitem(sys.modules, "pyspacemouse", types.SimpleNamespace(open=lambda: Dev()))
    dev = SpaceMouseDevice(TeleopConfig(invert_y=False, dead_zone=0.0))
    z = np.zeros(3)
    polled = dev.poll(Observation(0.0, z, z, z, z))
    assert polled.axes == pytest.approx((0.5, 0.8))  # x, y used; z (depth) is not
    assert not polled.quit and dev.name == "spacemouse:SpaceMouse Compact"
    State.buttons = [0, 1]
    assert dev.poll(Observation(0.0, z, z, z, z)).quit


def test_window_questionnaire_takes_number_keys():
    from sbc_cli.teleop.questionnaire import WindowQuestioner
    from sbc_cli.teleop.session import LiveSession

    with LiveSession(config_from_dict({**FAST, "teleop": {"device": "scripted"}}),
                     view=True, realtime=False) as session:
        for key in (pygame.K_4, pygame.K_9, pygame.K_2, pygame.K_5):  # 9 is off the scale
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key))
        answers = WindowQuestioner(session.view, session.events).ask(
            ["a", "b", "c"], 1, 5, "trial 1")
        picture = session.view.frame_rgb()
    assert answers == [4, 2, 5]
    assert picture.shape == (480, 640, 3) and picture.std() > 0  # the statement was drawn
