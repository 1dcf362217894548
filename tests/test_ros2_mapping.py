"""Metrics of a ROS 2 bag (CDR, ros2msg) read through sample_logs/phantom_mapping.toml.

The bag is a Geomagic Touch (Phantom Omni) shared-control session as its
ROS 2 drivers publish it: /phantom/state (omni_msgs/OmniState) and
/phantom/pose at 1 kHz, /phantom/button, and a shared-control node at
100 Hz (alpha, robot command, final command, targets, approach strings),
plus the kinova-ros tool pose. Every expected value below is worked out by
hand from the numbers written into the bag.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from mcap_ros2.writer import Writer

from sbc_cli.cli.metrics import metrics_command
from sbc_cli.config import Config
from sbc_cli.errors import ConfigError
from sbc_cli.metrics.compute import compute_metrics
from sbc_cli.recordings import ros2
from sbc_cli.recordings.mapping import load_mapping, mapping_from_dict
from sbc_cli.recordings.resample import read_mapped

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
MAPPING = ROOT / "sample_logs" / "phantom_mapping.toml"

DEP = ros2.DEPENDENCIES
MSGDEFS = {
    # omni_msgs/OmniState as published by the Geomagic Touch ROS drivers.
    "omni_msgs/msg/OmniState": ros2.definition(
        "std_msgs/Header header\nbool locked\nbool close_gripper\n"
        "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 current\ngeometry_msgs/Vector3 velocity\n",
        *(DEP[t] for t in ("std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose",
                           "geometry_msgs/Point", "geometry_msgs/Quaternion",
                           "geometry_msgs/Vector3"))),
    "omni_msgs/msg/OmniButtonEvent": "int32 grey_button\nint32 white_button\n",
    **ros2.MSGDEFS,
}

T0 = 1_700_000_000 * 10**9  # wall clock of the recording, ns
MS = 1_000_000


def stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def v3(v: tuple[float, float, float]) -> dict[str, float]:
    return {"x": v[0], "y": v[1], "z": v[2]}


# The two approaches, one row per control cycle k (cycle time t_k = 10 k ms).
# Base frame, m and m/s.  Approach 0 (k = 0..4) targets bolt 2 at T_A and
# reaches it at k = 4; approach 1 (k = 5..9) targets bolt 4 at T_B and does not.
T_A = (0.40, 0.00, 0.10)
T_B = (0.40, 0.10, 0.10)
TIP = [(0.30, 0, 0.10), (0.32, 0, 0.10), (0.34, 0, 0.10), (0.36, 0, 0.10), (0.395, 0, 0.10)] \
    + [(0.30, 0.10, 0.10)] * 5
ALPHA = [0.0, 0.2, 0.5, 0.8, 1.0] + [0.5] * 5
Y = [(0.03, 0, 0), (0, 0.03, 0), (0.03, 0.03, 0), (0, 0, 0), (-0.01, 0, 0),
     (0.02, 0, 0)] + [(0, 0.02, 0)] * 4
X = [(0.02, 0, 0), (0.02, 0, 0), (0, 0.02, 0), (0, 0, 0), (0.01, 0.01, 0)] + [(0, 0, 0.01)] * 5
M = [(0.02, 0, 0), (0, 0.02, 0), (0.01, 0.01, 0), (0, 0, 0), (-0.01, 0, 0)] \
    + [(0, 0, 0.01)] * 4 + [(0, 0, -0.01)]

# The human input X as the Phantom reports it: device frame, mm/s. With the
# mapping's rotation (base = (-dev_z, -dev_x, dev_y)) and scale 0.5:
#   base (0.02, 0, 0)    <- device (0, 0, -40) mm/s
#   base (0, 0.02, 0)    <- device (-40, 0, 0)
#   base (0.01, 0.01, 0) <- device (-20, 0, -20)
#   base (0, 0, 0.01)    <- device (0, 20, 0)
DEVICE = [(0, 0, -40), (0, 0, -40), (-40, 0, 0), (0, 0, 0), (-20, 0, -20)] + [(0, 20, 0)] * 5
JUNK = (0.0, -30.0, 0.0)  # every 1 kHz sample the 100 Hz clock must NOT pick


def write_bag(path: Path, with_cmd: bool = True, with_alpha: bool = True,
              with_events: bool = True) -> Path:
    """Write the session; per cycle the node publishes robot_cmd (+0.5 ms),
    cmd (+1.0 ms, header stamp = cycle time) and alpha (+1.5 ms, the clock)."""
    with open(path, "wb") as f:
        w = Writer(f)
        sch = {name: w.register_msgdef(name, text) for name, text in MSGDEFS.items()}
        w.add_metadata("experiment", {"participant": "P07", "policy": "bell",
                                      "intent_tau_s": "5.0", "autonomy_offset_m": "0.01"})
        msgs: list[tuple[int, str, str, dict]] = []

        def put(ns: int, topic: str, typ: str, msg: dict) -> None:
            msgs.append((T0 + ns, topic, typ, msg))

        # Phantom at 1 kHz, samples at -9.7 ms + i ms. The tick of cycle k is at
        # 10 k + 1.5 ms, so the sample held there is i = 10 k + 11 (at 10 k + 1.3 ms).
        for i in range(0, 110):
            ns = -9_700_000 + i * MS
            k, r = divmod(i - 11, 10)
            vel = DEVICE[k] if r == 0 and 0 <= k < 10 else JUNK
            put(ns, "/phantom/state", "omni_msgs/msg/OmniState", {
                "header": {"stamp": stamp(T0 + ns), "frame_id": "phantom"},
                "locked": False, "close_gripper": False,
                "pose": {"position": v3((0.0, 0.0, 0.0)),
                         "orientation": {"x": 0, "y": 0, "z": 0, "w": 1.0}},
                "current": v3((0.0, 0.0, 0.0)), "velocity": v3(vel)})
            put(ns, "/phantom/pose", "geometry_msgs/msg/PoseStamped", {
                "header": {"stamp": stamp(T0 + ns), "frame_id": "phantom"},
                "pose": {"position": v3((0.01, 0.02, 0.03)),
                         "orientation": {"x": 0, "y": 0, "z": 0, "w": 1.0}}})
        put(-5 * MS, "/phantom/button", "omni_msgs/msg/OmniButtonEvent",
            {"grey_button": 1, "white_button": 0})
        put(96 * MS, "/phantom/button", "omni_msgs/msg/OmniButtonEvent",
            {"grey_button": 0, "white_button": 0})

        def point(ns: int, topic: str, p: tuple[float, float, float]) -> None:
            put(ns, topic, "geometry_msgs/msg/PointStamped",
                {"header": {"stamp": stamp(T0 + ns), "frame_id": "base"}, "point": v3(p)})

        point(-20 * MS, "/shared_control/true_target", T_A)
        point(-20 * MS, "/shared_control/nominal_target", (0.40, 0.08, 0.10))
        point(20 * MS, "/shared_control/nominal_target", T_A)
        point(48 * MS, "/shared_control/true_target", T_B)
        point(48 * MS, "/shared_control/nominal_target", T_B)
        if with_events:
            for ns, text in ((0, "start bolt=2"), (45 * MS, "end outcome=success"),
                             (49 * MS, "start bolt=4"), (95 * MS, "end outcome=timeout")):
                put(ns, "/shared_control/approach", "std_msgs/msg/String", {"data": text})

        # One cycle before the first: the tool pose is not published yet, so
        # that tick has no tip sample and is dropped.
        cycles = [(-1, (0.0, 0, 0), (0.0, 0, 0), 0.0)] + \
            [(k, Y[k], M[k], ALPHA[k]) for k in range(10)]
        for k, y, m, a in cycles:
            ns = 10 * k * MS
            if k >= 0:  # kinova driver: end-effector pose, EE z pointing down
                tip = TIP[k]
                put(ns + 300_000, "/m1n6s200_driver/out/tool_pose",
                    "geometry_msgs/msg/PoseStamped", {
                        "header": {"stamp": stamp(T0 + ns), "frame_id": "m1n6s200_link_base"},
                        "pose": {"position": v3((tip[0], tip[1], tip[2] + 0.12)),
                                 "orientation": {"x": 1.0, "y": 0, "z": 0, "w": 0.0}}})
            put(ns + 500_000, "/shared_control/robot_cmd", "geometry_msgs/msg/Twist",
                {"linear": v3(y), "angular": v3((0, 0, 0))})
            if with_cmd:
                put(ns + 1_000_000, "/shared_control/cmd", "geometry_msgs/msg/TwistStamped",
                    {"header": {"stamp": stamp(T0 + ns), "frame_id": "base"},
                     "twist": {"linear": v3(m), "angular": v3((0, 0, 0))}})
            if with_alpha:
                put(ns + 1_500_000, "/shared_control/alpha", "std_msgs/msg/Float64", {"data": a})

        for seq, (ns, topic, typ, msg) in enumerate(sorted(msgs, key=lambda r: r[0])):
            w.write_message(topic, sch[typ], msg, log_time=ns, publish_time=ns, sequence=seq)
        w.finish()
    return path


R2 = math.sqrt(2)
# H_t = alpha cos(y, v_cT); v_cT points along +x at every step of both approaches.
H0 = (0 + 0 + 0.5 / R2 + 0 + 1.0 * -1) / 5     # k=2: 45 deg; k=3: y = 0; k=4: opposite
H1 = (0.5 * 1 + 0 + 0 + 0 + 0) / 5             # k=5 along the target, then perpendicular
# F_t = cos(x, m): 1, 0 (perpendicular), 1/sqrt2, both zero -> 1, 135 deg -> -1/sqrt2.
F0 = (1 + 0 + 1 / R2 + 1 - 1 / R2) / 5
F1 = (1 + 1 + 1 + 1 - 1) / 5


def test_bag_metrics_by_hand(tmp_path):
    bag = write_bag(tmp_path / "session.mcap")
    res = compute_metrics([bag], Config(), load_mapping(MAPPING), per_step=True)
    assert res.skipped == []
    df = res.approaches
    assert list(df["approach"]) == [0, 1]
    assert list(df["bolt"]) == [2, 4]
    assert list(df["n_steps"]) == [5, 5]
    assert list(df["success"]) == [True, False]
    assert df["completion_time"][0] == pytest.approx(0.040, abs=1e-12)
    assert math.isnan(df["completion_time"][1])
    assert df["helpfulness"].tolist() == pytest.approx([H0, H1], abs=1e-12)
    assert df["friendliness"].tolist() == pytest.approx([F0, F1], abs=1e-12)
    assert list(df["sim_outcome"]) == ["success", "timeout"]
    assert list(df["outcome_agrees"]) == [True, True]
    assert list(df["derived"]) == ["", ""]
    assert list(df["participant"]) == ["P07", "P07"]
    assert list(df["policy"]) == ["bell", "bell"]
    assert df["intent_tau_s"].tolist() == [5.0, 5.0]
    assert df["autonomy_offset_m"].tolist() == [0.01, 0.01]
    assert df["intent_level"].isna().all()

    st = res.steps
    # frame + units + scale: the device's (0, 0, -40) mm/s is base (0.02, 0, 0) m/s
    assert st[["x_x", "x_y", "x_z"]].to_numpy()[0].tolist() == pytest.approx([0.02, 0, 0])
    # the tool offset: EE z points down, the tip is 12 cm below the EE origin
    assert st[["tip_x", "tip_y", "tip_z"]].to_numpy()[4].tolist() == \
        pytest.approx([0.395, 0, 0.10])
    # zero-order hold of the nominal target: (0.40, 0.08, 0.10) until 20 ms
    assert st["nominal_y"].tolist()[:5] == pytest.approx([0.08, 0.08, 0.0, 0.0, 0.0])
    assert st["t"].tolist()[:5] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])


def test_missing_final_command_is_derived_and_reported(tmp_path):
    bag = write_bag(tmp_path / "nocmd.mcap", with_cmd=False)
    res = compute_metrics([bag], Config(), load_mapping(MAPPING))
    df = res.approaches
    assert list(df["derived"]) == ["command:blend", "command:blend"]
    assert res.summary["derived"] == {"command:blend": 1}
    # m = (1 - alpha) x + alpha y:
    #   k0 m = x                      -> 1
    #   k1 m = (0.016, 0.006, 0)      -> 16 / sqrt(16^2 + 6^2)
    #   k2 m = (0.015, 0.025, 0)      -> 25 / sqrt(15^2 + 25^2)   (x along +y)
    #   k3 x = y = 0                  -> 1
    #   k4 m = y = (-0.01, 0, 0)      -> -1/sqrt2
    f0 = (1 + 16 / math.hypot(16, 6) + 25 / math.hypot(15, 25) + 1 - 1 / R2) / 5
    # approach 1: x = (0, 0, 0.01), alpha 0.5: m = (0.01, 0, 0.005) or (0, 0.01, 0.005)
    f1 = 1 / math.sqrt(5)
    assert df["friendliness"].tolist() == pytest.approx([f0, f1], abs=1e-12)
    assert df["helpfulness"].tolist() == pytest.approx([H0, H1], abs=1e-12)  # needs no m


def test_command_from_tip_positions(tmp_path):
    bag = write_bag(tmp_path / "nocmd.mcap", with_cmd=False)
    data = tomllib.loads(MAPPING.read_text())
    data["derive"]["command"] = "tip"
    res = compute_metrics([bag], Config(), mapping_from_dict(data))
    df = res.approaches
    assert list(df["derived"]) == ["command:tip", "command:tip"]
    # forward differences of the tip over 10 ms: (2,0,0), (2,0,0), (2,0,0), (3.5,0,0) m/s, and
    # the backward one at the approach's last tick (3.5,0,0); x: +x, +x, +y, 0, (1,1,0)
    f0 = (1 + 1 + 0 - 1 + 1 / R2) / 5
    # approach 1: the tip stands still (m = 0) while x is not zero: -1 at every step; the
    # jump to the next approach's start position is not taken as a command
    assert df["friendliness"].tolist() == pytest.approx([f0, -1.0], abs=1e-12)


def test_without_approach_events_segments_on_true_target(tmp_path):
    bag = write_bag(tmp_path / "noev.mcap", with_events=False)
    res = compute_metrics([bag], Config(), load_mapping(MAPPING))
    df = res.approaches
    # the true target changes between cycle 4 and 5: same split, no recorded outcome
    assert list(df["n_steps"]) == [5, 5]
    assert df["helpfulness"].tolist() == pytest.approx([H0, H1], abs=1e-12)
    assert list(df["sim_outcome"]) == ["", ""]
    assert df["outcome_agrees"].isna().all()
    assert df["bolt"].isna().all()


def test_missing_alpha_leaves_helpfulness_empty_with_the_reason(tmp_path):
    bag = write_bag(tmp_path / "noalpha.mcap", with_alpha=False)
    with pytest.raises(Exception) as e:
        read_mapped(bag, load_mapping(MAPPING))
    # alpha is also the clock here: without a clock the file is refused naming the topic
    assert "/shared_control/alpha" in str(e.value) and str(bag) in str(e.value)

    data = tomllib.loads(MAPPING.read_text())
    data["clock"] = {"rate_hz": 100.0}
    res = compute_metrics([bag], Config(), mapping_from_dict(data))
    assert res.skipped == []
    df = res.approaches
    assert df["helpfulness"].isna().all() and df["friendliness"].notna().all()
    assert list(df["success"]) == [True, False]
    assert (df["measures"] == "success,completion_time,friendliness").all()
    assert df["measures_note"][0] == "helpfulness: missing topic /shared_control/alpha (alpha)"
    assert any("/shared_control/alpha" in w and "helpfulness not computed" in w
               for _, w in res.warnings)


def test_mapping_without_alpha_gives_success_and_time_only():
    data = tomllib.loads(MAPPING.read_text())
    del data["quantities"]["alpha"]
    assert "alpha" not in mapping_from_dict(data).quantities
    del data["quantities"]["tip"]
    with pytest.raises(ConfigError, match="lacks tip"):
        mapping_from_dict(data)


@pytest.mark.parametrize("change, message", [
    (lambda d: d["quantities"]["human_input"].update(units="furlong/s"), "not a velocity unit"),
    (lambda d: d["frames"]["phantom"].update(rotation=[[1, 0, 0], [0, 1, 0], [0, 0, -1]]),
     "not a proper rotation"),
    (lambda d: d["quantities"]["tip"].update(field="pose..position"), "bad field path"),
    (lambda d: d["clock"].update(rate_hz=100.0), "exactly one of topic or rate_hz"),
    (lambda d: d["quantities"]["tip"].update(colour="red"), "unknown key"),
])
def test_bad_mapping_rejected(change, message):
    data = tomllib.loads(MAPPING.read_text())
    change(data)
    with pytest.raises(ConfigError, match=message):
        mapping_from_dict(data)


def test_fixed_rate_clock(tmp_path):
    # A 100 Hz clock from the first moment every quantity has a sample (the first tool pose,
    # 0.3 ms) holds the same cycle values as the alpha clock until each new cycle's messages
    # arrive; with the phase used here ticks fall at 0.3, 10.3, ... ms, i.e. before that
    # cycle's robot_cmd/alpha, so each tick holds the previous cycle's inputs.
    bag = write_bag(tmp_path / "s.mcap")
    data = tomllib.loads(MAPPING.read_text())
    data["clock"] = {"rate_hz": 100.0}
    s = read_mapped(bag, mapping_from_dict(data))
    assert s.t[:3].tolist() == pytest.approx([0.0, 0.01, 0.02])
    # tick at 10.3 ms holds alpha of cycle 0 (published at 1.5 ms), not cycle 1
    assert s.alpha[:3].tolist() == pytest.approx([0.0, 0.0, 0.2])


def test_cli_on_bag(tmp_path):
    (tmp_path / "bags").mkdir()
    bag = write_bag(tmp_path / "bags" / "p07.mcap")
    out = tmp_path / "exp.json"
    r = CliRunner().invoke(metrics_command, [str(tmp_path / "bags"), "--mapping", str(MAPPING),
                                             "--out", str(out), "--format", "json"])
    assert r.exit_code == 0, r.output
    rows = json.loads(out.read_text())
    assert [row["success"] for row in rows] == [True, False]
    assert rows[0]["participant"] == "P07"
    # without the mapping the bag is not an sbc log: skipped, nothing processed -> exit 1
    r = CliRunner().invoke(metrics_command, [str(bag), "--out", str(tmp_path / "x.csv")])
    assert r.exit_code == 1
    assert "not an sbc log" in r.output


def test_json_channels_with_list_fields(tmp_path):
    """A JSON-encoded MCAP: one topic, float-second stamps, list fields, mm, a yawed frame."""
    from mcap.writer import Writer as McapWriter

    # tip (mm), human input in a frame yawed 90 deg (mm/s), robot input (m/s), alpha
    rows = [
        (0.00, (0, 0, 0), (0, -10, 0), (0.01, 0, 0), 0.5),    # x = +x: H = .5, F = 1
        (0.05, (50, 0, 0), (10, 0, 0), (0, 0.01, 0), 0.4),    # x = +y, y perp.: H = 0, F = 1
        (0.10, (95, 0, 0), (0, 0, 0), (-0.01, 0, 0), 1.0),    # 5 mm away; H = -1; x = 0: F = -1
    ]
    path = tmp_path / "teleop.mcap"
    with open(path, "wb") as f:
        w = McapWriter(f)
        w.start()
        ch = w.register_channel("/teleop/state", "json", 0)
        for t, tip, human, robot, alpha in rows:
            msg = {"stamp": t, "human": list(human), "robot": v3(robot), "alpha": alpha,
                   "tip": {"pos": list(tip)}, "target": {"x": 100.0, "y": 0.0, "z": 0.0}}
            ns = T0 + int(t * 1e9) + 7 * MS  # recorded 7 ms late; the stamp is the truth
            w.add_message(ch, ns, json.dumps(msg).encode(), ns)
        w.finish()
    q = {"topic": "/teleop/state", "stamp": "stamp"}
    mapping = mapping_from_dict({
        "clock": {"topic": "/teleop/state", "stamp": "stamp"},
        "frames": {"pad": {"rpy_deg": [0, 0, 90]}},
        "quantities": {
            "human_input": {**q, "field": ["human[0]", "human[1]", "human[2]"],
                            "units": "mm/s", "frame": "pad"},
            "robot_input": {**q, "field": "robot"},
            "alpha": {**q, "field": "alpha"},
            "tip": {**q, "field": "tip.pos", "units": "mm"},
            "true_target": {**q, "field": "target", "units": "mm"},
        },
        "metadata": {"participant": "P01", "success_radius": 0.01},
    })
    res = compute_metrics([path], Config(), mapping, per_step=True)
    assert res.skipped == []
    row = res.approaches.iloc[0]
    assert (row["n_steps"], row["success"], row["participant"]) == (3, True, "P01")
    assert row["completion_time"] == pytest.approx(0.1, abs=1e-9)
    assert row["helpfulness"] == pytest.approx((0.5 + 0 - 1) / 3, abs=1e-12)
    assert row["friendliness"] == pytest.approx((1 + 1 - 1) / 3, abs=1e-12)
    assert row["derived"] == "command:blend"
    assert res.steps[["x_x", "x_y"]].to_numpy()[0].tolist() == pytest.approx([0.01, 0.0])


def test_docs_worked_example_is_the_sample_file():
    text = (ROOT / "docs" / "mapping.md").read_text()
    example = text.split("## Worked example")[1].split("```toml\n")[1].split("```")[0]
    assert tomllib.loads(example) == tomllib.loads(MAPPING.read_text())
