"""tf trees in the mapping: the chain composed by hand, and tf against PoseStamped.

A quantity `tip = { tf = "base_link -> tool_frame" }` is the tool frame's
origin in base_link, composed from /tf and /tf_static, interpolated in time
(linear translation, slerp rotation); other publishers' frames are ignored.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import _lab_bags as lab  # noqa: E402

from sbc_cli.config import Config  # noqa: E402
from sbc_cli.errors import ConfigError  # noqa: E402
from sbc_cli.metrics.compute import compute_metrics  # noqa: E402
from sbc_cli.recordings.mapping import load_mapping, mapping_from_dict, quat_matrix  # noqa: E402
from sbc_cli.recordings.tf import TfCollector, TfError  # noqa: E402

S = 1_000_000_000


def _tf(parent: str, child: str, ns: int, p: tuple[float, ...], q: tuple[float, ...]) -> dict:
    return {"header": {"stamp": {"sec": ns // S, "nanosec": ns % S}, "frame_id": parent},
            "child_frame_id": child,
            "transform": {"translation": dict(zip("xyz", p, strict=True)),
                          "rotation": dict(zip("xyzw", q, strict=True))}}


def _axis(axis: str, deg: float) -> tuple[float, float, float, float]:
    h = math.radians(deg) / 2
    v = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}[axis]
    return (v[0] * math.sin(h), v[1] * math.sin(h), v[2] * math.sin(h), math.cos(h))


def _slerp(q0: np.ndarray, q1: np.ndarray, u: float) -> np.ndarray:
    """The textbook formula, by hand."""
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    th = math.acos(min(1.0, d))
    return (math.sin((1 - u) * th) * q0 + math.sin(u * th) * q1) / math.sin(th)


def test_a_chain_is_composed_and_interpolated_as_by_hand():
    tf = TfCollector()
    # base -> a: at 0 s and 1 s; a -> b: at 0.25 s and 0.75 s (another node, other times);
    # b -> tool static; a camera on the same topic
    qa0, qa1 = _axis("z", 0.0), _axis("z", 90.0)
    qb0, qb1 = _axis("x", 10.0), _axis("x", 50.0)
    tf.add({"transforms": [_tf("base", "a", 0, (0.1, 0.0, 0.3), qa0)]}, 0, False)
    tf.add({"transforms": [_tf("base", "a", S, (0.3, 0.2, 0.3), qa1),
                           _tf("world", "camera", S // 2, (5.0, 5.0, 5.0), qa1)]}, S, False)
    tf.add({"transforms": [_tf("a", "b", S // 4, (0.0, 0.2, 0.0), qb0)]}, S // 4, False)
    tf.add({"transforms": [_tf("a", "b", 3 * S // 4, (0.0, 0.4, 0.0), qb1)]}, 3 * S // 4,
           False)
    tf.add({"transforms": [_tf("/b", "tool", 0, (0.0, 0.0, 0.12), _axis("y", 30.0))]}, 0,
           True)
    got = tf.compose(("base", "tool"))
    # only where both dynamic links have samples on both sides: 0.25 s and 0.75 s
    assert list(got.times) == [S // 4, 3 * S // 4]
    for k, t in enumerate((0.25, 0.75)):
        qa = _slerp(np.array(qa0), np.array(qa1), t)
        pa = np.array([0.1, 0.0, 0.3]) + t * np.array([0.2, 0.2, 0.0])
        qb, pb = (np.array(qb0), np.array([0.0, 0.2, 0.0])) if k == 0 else \
            (np.array(qb1), np.array([0.0, 0.4, 0.0]))
        Ra, Rb = quat_matrix(qa / np.linalg.norm(qa)), quat_matrix(qb)
        tip = pa + Ra @ (pb + Rb @ np.array([0.0, 0.0, 0.12]))
        np.testing.assert_allclose(got.position[k], tip, atol=1e-12)
        R = Ra @ Rb @ quat_matrix(np.array(_axis("y", 30.0)))
        np.testing.assert_allclose(quat_matrix(got.quaternion[k]), R, atol=1e-12)


def test_named_intermediate_frames_and_a_broken_chain():
    tf = TfCollector()
    tf.add({"transforms": [_tf("base", "a", 0, (0, 0, 0), (0, 0, 0, 1)),
                           _tf("a", "b", 0, (1, 0, 0), (0, 0, 0, 1))]}, 0, True)
    assert tf.compose(("base", "a", "b")).position.tolist() == [[1.0, 0.0, 0.0]]
    with pytest.raises(TfError, match="no transform has 'base' as its child"):
        tf.compose(("x", "b"))
    tf.add({"transforms": [_tf("other", "b", 0, (0, 0, 0), (0, 0, 0, 1))]}, 0, True)
    with pytest.raises(TfError, match="'b' has 2 parents on the tf topics \\(a, other\\)"):
        tf.compose(("base", "b"))


def test_a_tf_quantity_in_the_mapping_is_checked():
    base = {"clock": {"rate_hz": 10}, "quantities": {
        "true_target": {"topic": "/t", "field": "point"}}}
    m = mapping_from_dict({**base, "quantities": {**base["quantities"], "tip": {
        "tf": "/base_link -> link_6 -> tool_frame", "units": "mm"}}})
    assert m.quantities["tip"].tf == ("base_link", "link_6", "tool_frame")
    assert m.quantities["tip"].tf_topics == ("/tf", "/tf_static")
    for bad, why in (({"tf": "base_link"}, "not a chain of frames"),
                     ({"tf": "a -> b", "field": "x"}, "unknown key"),
                     ({"tf": "a -> a"}, "names a frame twice")):
        with pytest.raises(ConfigError, match=why):
            mapping_from_dict({**base, "quantities": {**base["quantities"], "tip": bad}})
    with pytest.raises(ConfigError, match="only positions"):
        mapping_from_dict({**base, "quantities": {**base["quantities"], "tip": {
            "tf": "a -> b"}, "alpha": {"tf": "a -> b"}}})


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("tf")
    (root / "pose.toml").write_text(lab.POSE_MAPPING)
    (root / "tf.toml").write_text(lab.TF_MAPPING)
    return {"both": lab.write(root / "both", "both", "sqlite3"),
            "tf": lab.write(root / "tf_only", "tf", "mcap"),
            "pose": lab.write(root / "pose_only", "pose", "mcap"),
            "pose_map": root / "pose.toml", "tf_map": root / "tf.toml"}


def _rows(bag: Path, mapping: Path) -> pd.DataFrame:
    res = compute_metrics([bag], Config(), load_mapping(mapping))
    assert res.skipped == [], res.skipped
    return res.approaches


MEASURES = ["n_steps", "completion_time", "helpfulness", "friendliness", "end_to_nominal_m",
            "standstill_s"]


def test_tf_and_posestamped_of_the_same_motion_give_the_same_measures(bags):
    """One bag holds both; the tf chain (a camera node publishing on /tf too) and the
    flange pose with the tool offset give the same measures to 1e-9."""
    a, b = _rows(bags["both"], bags["pose_map"]), _rows(bags["both"], bags["tf_map"])
    assert list(a["success"]) == [True, False, False] == list(b["success"])
    assert list(a["sim_outcome"]) == ["success", "stall", "giveup"]
    for c in MEASURES:
        np.testing.assert_allclose(b[c].to_numpy(float), a[c].to_numpy(float), rtol=0,
                                   atol=1e-9, equal_nan=True, err_msg=c)
    # the same two layouts in two bags (MCAP), the tf one without any pose topic
    c_, d_ = _rows(bags["pose"], bags["pose_map"]), _rows(bags["tf"], bags["tf_map"])
    for c in MEASURES:
        np.testing.assert_allclose(d_[c].to_numpy(float), c_[c].to_numpy(float), rtol=0,
                                   atol=1e-9, equal_nan=True, err_msg=c)
        np.testing.assert_allclose(c_[c].to_numpy(float), a[c].to_numpy(float), rtol=0,
                                   atol=1e-9, equal_nan=True, err_msg=c)


def test_a_tf_chain_the_bag_lacks_is_refused_naming_the_frames(bags, tmp_path):
    m = tmp_path / "m.toml"
    m.write_text(lab.TF_MAPPING.replace("base_link -> tool_frame", "base_link -> tool"))
    res = compute_metrics([bags["tf"]], Config(), load_mapping(m))
    ((_, why),) = res.skipped
    assert "tip: tf chain base_link -> tool on /tf, /tf_static: no transform has 'tool' " \
           "as its child" in why
    assert "camera_link" in why and "tool_frame" in why  # the frames there are
