"""Foxglove replay channels: foxglove-sdk's schemas, a proper tf tree, the arm from the URDF."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from scipy.spatial.transform import Rotation

from sbc_cli.config import Config
from sbc_cli.scene.urdf import LINK_NAMES, mico_urdf
from sbc_cli.scene.visuals import urdf_model
from sbc_cli.sim.design import Condition
from sbc_cli.sim.sweep import simulate

fm = pytest.importorskip("foxglove.messages")
mcap_protobuf = pytest.importorskip("mcap_protobuf.decoder")


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    out = tmp_path_factory.mktemp("fx")
    cfg = Config()
    plain = simulate(out / "plain", cfg, sets=1, seed=3, conditions=[Condition(1, 1)],
                     policies=("bell",), jobs=1)
    fox = simulate(out / "fox", cfg, sets=1, seed=3, conditions=[Condition(1, 1)],
                   policies=("bell",), foxglove=True, jobs=1)
    return plain.out / plain.trials[0].path, fox.out / fox.trials[0].path


def _decoded(path, topics):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True,
                             decoder_factories=[mcap_protobuf.DecoderFactory()])
        return [(c.topic, m.log_time, d) for _, c, m, d in
                reader.iter_decoded_messages(topics=topics)]


def test_channels_use_the_sdk_schemas(logs):
    with open(logs[1], "rb") as f:
        summary = make_reader(f).get_summary()
    by_topic = {c.topic: (c, summary.schemas[c.schema_id]) for c in summary.channels.values()}
    for topic, cls in (("/tf", fm.FrameTransforms), ("/sbc/arm", fm.SceneUpdate),
                       ("/sbc/scene", fm.SceneUpdate)):
        channel, schema = by_topic[topic]
        sdk = cls.get_schema()
        assert (schema.name, schema.encoding, schema.data) == (sdk.name, sdk.encoding,
                                                               bytes(sdk.data))
        assert channel.message_encoding == "protobuf"
    counts = summary.statistics.channel_message_counts
    n = {topic: counts[c.id] for topic, (c, _) in by_topic.items()}
    assert n["/tf"] == n["/sbc/step"] and n["/sbc/arm"] == 1
    # at each approach start and at the switch from the wrong to the true bolt
    assert 6 <= n["/sbc/scene"] <= 12


def test_tf_tree_is_the_urdf_tree_and_reaches_the_logged_tip(logs):
    parents = urdf_model(mico_urdf(Config().scene.tool_length)).parents
    import json
    with open(logs[1], "rb") as f:
        steps = {m.log_time: json.loads(m.data) for _, _, m in
                 make_reader(f).iter_messages(topics=["/sbc/step"])}
    tfs = _decoded(logs[1], ["/tf"])
    assert len(tfs) == len(steps)
    for _, ns, msg in tfs[::97]:
        links = {t.child_frame_id: t for t in msg.transforms}
        assert set(links) == set(LINK_NAMES[1:])
        for t in msg.transforms:
            assert t.parent_frame_id != t.child_frame_id
            assert t.parent_frame_id == parents[t.child_frame_id]
            assert t.timestamp.seconds * 10**9 + t.timestamp.nanos == ns
        # Walk base -> tool_tip: the composed frame origin is the logged tip.
        pos, rot, link = np.zeros(3), Rotation.identity(), "tool_tip"
        chain = []
        while link != "base":
            chain.append(links[link])
            link = links[link].parent_frame_id
        for t in reversed(chain):
            pos = pos + rot.apply([t.translation.x, t.translation.y, t.translation.z])
            rot = rot * Rotation.from_quat([t.rotation.x, t.rotation.y, t.rotation.z,
                                            t.rotation.w])
        tip = steps[ns]["tip"]
        assert np.allclose(pos, [tip["x"], tip["y"], tip["z"]], atol=1e-6)


def test_arm_links_bolts_and_targets_are_drawn(logs):
    (_, ns, arm), = _decoded(logs[1], ["/sbc/arm"])
    assert ns == 0
    ents = {e.id: e for e in arm.entities}
    assert all(ents[f"arm/{link}"].frame_id == link for link in ("base", "link_3", "tool_tip"))
    assert {f"arm/link_{i}" for i in range(1, 7)} <= set(ents)
    assert len(ents["arm/link_3"].cylinders) == 2  # the tube and the actuator ring
    env = ents["environment"]
    assert env.frame_id == "base" and len(env.cylinders) == 6 and len(env.cubes) == 2
    assert sum(len(e.cylinders) + len(e.spheres) + len(e.cubes) for e in arm.entities) > 20
    _, _, first = _decoded(logs[1], ["/sbc/scene"])[0]
    (targets,) = first.entities
    assert targets.id == "targets" and len(targets.spheres) == 2


def test_foxglove_size_per_trial(logs):
    plain, fox = (p.stat().st_size for p in logs)
    # Measured on this project's default scene: 2.5x (it was 5.1x with one JSON
    # FrameTransform per link per step); docs/teleop.md records the numbers.
    assert fox < 3.0 * plain


def test_shipped_layout_is_the_generated_one():
    import json

    from sbc_cli.logs.foxglove_layout import foxglove_layout, shipped_layout

    assert shipped_layout() == foxglove_layout()
    layout = json.loads(shipped_layout())
    three_d = layout["content"]["items"][0]["content"]
    assert three_d["panelType"] == "ThreeDee"
    assert set(three_d["config"]["topics"]) == {"/sbc/arm", "/sbc/scene", "/sbc/commands"}
