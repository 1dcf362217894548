"""The batched engine and its kinematics: FK against PyBullet, batch independence, and the
numpy engine against the PyBullet reference on a reference sweep."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from sbc_cli.config import Config, config_from_dict
from sbc_cli.model.policies import BUILTIN_POLICIES, Estimates
from sbc_cli.scene.kinematics import (
    IK_RESIDUAL,
    ArmBatch,
    Chain,
    NumpyIK,
    PyBulletIK,
    quat_to_rot,
    rot_to_quat,
)
from sbc_cli.scene.mico import MicoScene
from sbc_cli.sim.approach import ApproachPlan
from sbc_cli.sim.design import Condition
from sbc_cli.sim.engine import ApproachSpec, Engine, PointKinematics, StepRecorder
from sbc_cli.sim.unit import WorkUnit, chunk_units, kinematics_for, run_unit, run_units, scene_for

CAL = {"reading": "distance", "sigma_n": [0.0, 0.05, 0.08, 0.09, 0.11, 0.12],
       "sigma_a": [0.0, 0.02, 0.04, 0.06, 0.08, 0.10], "sets": 2}


@pytest.fixture(scope="module")
def scene():
    s = MicoScene(Config().scene)
    yield s
    s.close()


def test_fk_agrees_with_pybullet(scene):
    chain = Chain.from_urdf(Config().scene.tool_length)
    rng = np.random.default_rng(0)
    q = scene.home_q + rng.uniform(-2.0, 2.0, (100, 6))
    tip, rot, jac = chain.forward(q, jacobian=True)
    for qi, t, r in zip(q, tip, rot, strict=True):
        pb.resetJointStatesMultiDof(scene.robot, list(range(6)), [[v] for v in qi],
                                    physicsClientId=scene.client_id)
        # [0:2] is the double-precision frame; the worldLinkFrame fields are float32
        st = pb.getLinkState(scene.robot, scene.tip_link, computeForwardKinematics=True,
                             physicsClientId=scene.client_id)
        assert np.abs(np.array(st[0]) - t).max() < 1e-9
        assert np.abs(quat_to_rot(np.array([st[1]]))[0] - r).max() < 1e-9
    scene.reset_home()
    # the Jacobian's linear rows are the tip's derivative
    eps = 1e-7
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = eps
        moved = chain.forward(q[:1] + dq)[0][0]
        assert np.allclose((moved - tip[0]) / eps, jac[0, :3, j], atol=1e-6)
    assert np.allclose(quat_to_rot(rot_to_quat(rot)), rot, atol=1e-14)


def test_arm_batch_rows_do_not_depend_on_the_batch(scene):
    cfg = Config()
    chain = Chain.from_urdf(cfg.scene.tool_length)
    targets = scene.bolts
    tips = {}
    for n in (1, 6):
        arms = ArmBatch(chain, cfg.scene.home_q, n, NumpyIK(chain), cfg.dt,
                        cfg.scene.max_turn_rate)
        tip = arms.home(n)
        for _ in range(60):
            d = targets[:n] - tip
            tip = arms.move(np.arange(n), tip + d / np.linalg.norm(d, axis=1)[:, None] * 1e-3)
        tips[n] = tip
    assert np.array_equal(tips[1][0], tips[6][0])


def test_ik_solvers_agree_and_follow_the_step_rule(scene):
    cfg = Config()
    chain = Chain.from_urdf(cfg.scene.tool_length)
    runs = {}
    for name, ik in (("numpy", NumpyIK(chain)), ("pybullet", PyBulletIK(scene))):
        arms = ArmBatch(chain, cfg.scene.home_q, 6, ik, cfg.dt, cfg.scene.max_turn_rate)
        tip = arms.home(6)
        path = []
        miss = 0.0
        for _ in range(300):
            d = scene.bolts - tip
            dist = np.linalg.norm(d, axis=1)[:, None]
            aim = tip + d / np.maximum(dist, 1e-12) * np.minimum(dist, 0.00125)
            tip = arms.move(np.arange(6), aim)
            miss = max(miss, float(np.linalg.norm(tip - aim, axis=1).max()))
            path.append(tip.copy())
            step = np.abs(arms.q - getattr(arms, "_q_prev", arms.q))
            assert np.all(step <= np.array([0.63] * 3 + [0.84] * 3) * cfg.dt + 1e-12)
            arms._q_prev = arms.q.copy()
        # every step converges to the residual threshold (none ends on the iteration cap)
        assert miss < IK_RESIDUAL, (name, miss)
        runs[name] = np.array(path)
    assert np.abs(runs["numpy"] - runs["pybullet"]).max() < 1e-4
    assert np.linalg.norm(runs["numpy"][-1] - scene.bolts, axis=1).max() < 1e-5
    # the scalar scene (the reference) takes the same path
    ref = []
    for b in range(6):
        tip = scene.reset_home()
        for _ in range(300):
            d = scene.bolts[b] - tip
            dist = np.linalg.norm(d)
            tip = scene.move_tip_to(tip + d / max(dist, 1e-12) * min(dist, 0.00125))
        ref.append(tip)
    assert np.abs(np.array(ref) - runs["pybullet"][-1]).max() < 1e-5


def _units(config: Config, tmp, conds, sets=1):
    return [WorkUnit(c, s, ("positive", "negative", "bell"), config.to_json(), 7, str(tmp), CAL,
                     False, "injected") for c in conds for s in range(sets)]


def test_units_give_the_same_bytes_alone_or_batched(tmp_path):
    cfg = config_from_dict({"estimate": {"calibration_sets": 2}})
    conds = [Condition(3, 2), Condition(0, 4)]
    alone = {r.path: r.sha256 for u in _units(cfg, tmp_path / "a", conds, 2) for r in run_unit(u)}
    units = _units(cfg, tmp_path / "b", conds, 2)
    assert [len(c) for c in chunk_units(units)] == [4]  # conditions share a batch too
    batched = {r.path: r.sha256 for r in run_units(units)}
    assert batched == alone


def _reference_steps(config: Config, unit: WorkUnit):
    """Every step's tip and every outcome of one unit through `config`'s engine."""
    from sbc_cli.sim.design import STREAM_SET, draw_set, stream

    scene = scene_for(config)
    bolts = np.asarray(scene.bolts)
    c = unit.condition
    draw = draw_set(stream(unit.seed, STREAM_SET, c.intent_level, c.autonomy_level,
                           unit.set_index), config, bolts, c.tau(config), c.offset(config))
    est = Estimates(CAL["sigma_n"][c.intent_level], CAL["sigma_a"][c.autonomy_level])
    specs = [ApproachSpec(p, BUILTIN_POLICIES[n], est, n) for n in unit.policies
             for p in draw.plans]
    rec = StepRecorder()
    outcomes = Engine(config, specs, kinematics_for(config, len(specs))).run(rec)
    table = rec.table()
    return [table.approach(k)[0][1] for k in range(len(specs))], outcomes


@pytest.mark.slow
def test_numpy_engine_matches_the_pybullet_engine(tmp_path):
    """The reference sweep: tips within 0.1 mm at every step, identical outcomes."""
    base = {"estimate": {"calibration_sets": 2}}
    engines = {name: config_from_dict({**base, "engine": {"kinematics": name}})
               for name in ("numpy", "pybullet")}
    worst = 0.0
    for cond in (Condition(0, 0), Condition(2, 3), Condition(5, 5), Condition(4, 1)):
        unit = _units(engines["numpy"], tmp_path, [cond])[0]
        (tips_n, out_n), (tips_p, out_p) = (_reference_steps(engines[k], unit)
                                            for k in ("numpy", "pybullet"))
        assert [o.outcome for o in out_n] == [o.outcome for o in out_p], cond
        assert [o.n_steps for o in out_n] == [o.n_steps for o in out_p], cond
        for a, b in zip(tips_n, tips_p, strict=True):
            worst = max(worst, float(np.abs(a - b).max()))
    assert worst < 1e-4, worst


def test_engine_takes_a_live_human_input():
    cfg = Config()
    plan = ApproachPlan(bolt=0, bolts=np.array([[0.0, 0.1, 0.0]]),
                        perceived=np.array([[0.0, 0.1, 0.0]]), wrong_id=None, tau=0.0,
                        Theta=math.radians(20), axis_hint=np.array([0, 0, 1.0]))
    eng = Engine(cfg, [ApproachSpec(plan, BUILTIN_POLICIES["bell"], Estimates(0.0, 0.0))],
                 PointKinematics(np.zeros(3)))
    rec = eng.step(human=np.array([[0.0, 0.025, 0.0]]))
    assert np.allclose(rec.x, [[0.0, 0.025, 0.0]])
    assert rec.alpha[0] == BUILTIN_POLICIES["bell"](np.array([0.1]), Estimates(0.0, 0.0),
                                                     cfg.model)[0]
    steps = 1
    while not eng.done:
        eng.step(human=np.array([[0.0, 0.025, 0.0]]))
        steps += 1
    assert eng.outcomes[0] is not None and eng.outcomes[0].outcome == "success"
    assert eng.outcomes[0].n_steps == steps


def test_write_steps_gives_the_bytes_of_write_step(tmp_path):
    from sbc_cli.logs.writer import SessionLogWriter

    rng = np.random.default_rng(3)
    n = 5000  # past the 1 MiB chunk size, so a chunk closes inside the run
    cols = [np.arange(n) / 20.0, *(rng.normal(size=(n, 3)) for _ in range(4)),
            *(rng.uniform(size=n) for _ in range(3)), rng.integers(0, 6, n),
            rng.normal(size=(n, 3)), rng.integers(0, 6, n), rng.normal(size=(n, 3))]
    # values whose text is easy to get wrong: zeros of both signs, tiny, huge, subnormal
    tricky = np.array([0.0, -0.0, 1e-4, -1e-4, 9.999999999999999e-05, 1e-05, 5e-324, 1e16,
                       -1.5e16, 1.7976931348623157e308, 0.30000000000000004, 1 / 3, 123.0])
    for c in cols[1:5]:
        c[:len(tricky), 1] = tricky
    cols[5][-len(tricky):] = tricky
    cols[9][2000:3000] = -0.0  # a run of targets that differ from 0.0 only in the sign
    ns = [50_000_000 * i for i in range(n)]
    paths = tmp_path / "a.mcap", tmp_path / "b.mcap"
    with SessionLogWriter(paths[0], {"policy": "bell"}) as w:
        w.approach_event(0, {"approach": 0, "event": "start"})
        for i in range(n):
            w.write_step(ns[i], 0, *(c[i] for c in cols))
        w.approach_event(ns[-1], {"approach": 0, "event": "end"})
    with SessionLogWriter(paths[1], {"policy": "bell"}) as w:
        w.approach_event(0, {"approach": 0, "event": "start"})
        w.write_steps(ns[:1000], 0, [c[:1000] for c in cols])
        w.write_steps(ns[1000:], 0, [c[1000:] for c in cols])
        w.approach_event(ns[-1], {"approach": 0, "event": "end"})
    assert paths[0].read_bytes() == paths[1].read_bytes()
    # the chunks are finished by sbc's writer (zstd level 1): the same messages, statistics
    # and indexes as mcap's own chunk code (its default level) writes, every CRC valid
    from mcap.reader import make_reader

    from sbc_cli.logs import mcap_adapter

    own = tmp_path / "c.mcap"
    assert mcap_adapter.fast_path_available()  # the lock's mcap is one the fast path knows
    with pytest.MonkeyPatch.context() as mp:  # any other mcap: the public writer throughout
        mp.setattr(mcap_adapter, "fast_path_available", lambda: False)
        with SessionLogWriter(own, {"policy": "bell"}) as w:
            assert not w._writer.fast
            w.approach_event(0, {"approach": 0, "event": "start"})
            w.write_steps(ns, 0, cols)
            w.approach_event(ns[-1], {"approach": 0, "event": "end"})

    def content(path):
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            summary = reader.get_summary()
            msgs = [(c.topic, m.log_time, m.sequence, m.data) for _, c, m in
                    reader.iter_messages(log_time_order=False)]
            stats = summary.statistics
            chunks = [(c.message_start_time, c.message_end_time, c.uncompressed_size,
                       c.compression, sorted(c.message_index_offsets)) for c in
                      summary.chunk_indexes]
        return msgs, (stats.message_count, stats.chunk_count, dict(stats.channel_message_counts)), \
            chunks

    ours, theirs = content(paths[1]), content(own)
    assert ours == theirs and len(ours[2]) >= 2  # several chunks
    assert paths[1].stat().st_size < own.stat().st_size
    # the same bytes inside every chunk: only their zstd level differs
    assert chunk_payloads(paths[1]) == chunk_payloads(own)


def chunk_payloads(path):
    """Each chunk's records, decompressed: the bytes the two write paths must agree on."""
    import zstandard
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    with open(path, "rb") as f:
        return [zstandard.ZstdDecompressor().decompress(r.data, r.uncompressed_size)
                for r in StreamReader(f, skip_magic=False).records if isinstance(r, Chunk)]


def test_mcap_private_state_only_in_the_adapter():
    """Only logs/mcap_adapter.py names mcap's writer internals (a `_Writer__` attribute)."""
    root = Path(__file__).resolve().parent.parent / "sbc_cli"
    users = sorted(str(p.relative_to(root)) for p in root.rglob("*.py")
                   if "_Writer__" in p.read_text(encoding="utf-8"))
    assert users == ["logs/mcap_adapter.py"]


def test_bulk_float_text_is_repr():
    """The step records' numbers as json.dumps writes them, for doubles of every magnitude."""
    from sbc_cli.logs.writer import _float_texts, _orjson_agrees

    rng = np.random.default_rng(5)
    n = 100_000
    values = np.concatenate([
        rng.normal(size=n) * 10.0 ** rng.uniform(-30, 30, n),  # every magnitude
        np.frombuffer(rng.bytes(8 * n), dtype=np.float64),  # every bit pattern
        np.round(rng.normal(size=n), 3), rng.normal(size=n) * 1e-4,  # short texts, the switch
        [np.nan, np.inf, -np.inf, 0.0, -0.0]])
    assert _orjson_agrees()  # orjson is a dependency: the fast path is the one taken
    assert _float_texts(values) == [repr(v).encode() for v in values.tolist()]


def test_metrics_in_the_simulating_process_equal_sbc_metrics(tmp_path):
    import pandas as pd

    from sbc_cli.metrics.compute import compute_metrics
    from sbc_cli.pipelines.reproduce import sweep_metrics
    from sbc_cli.sim.sweep import simulate

    cfg = config_from_dict({"estimate": {"calibration_sets": 2}})
    conds = [Condition(0, 0), Condition(3, 2), Condition(5, 5)]
    res = simulate(tmp_path / "run", cfg, sets=2, seed=4, conditions=conds, jobs=2,
                   metrics=True)
    inline = sweep_metrics(res)
    read = compute_metrics([tmp_path / "run" / "logs"], cfg).approaches
    assert len(inline) == 3 * 2 * 3 * 6
    pd.testing.assert_frame_equal(inline, read)

    from sbc_cli.files.manifest import read_manifest

    written = list(read_manifest(tmp_path / "run" / "manifest.json").written.values())
    assert len(written) == 18 and all("metrics" not in w for w in written)


def test_keep_steps_keeps_every_measure(tmp_path):
    import pandas as pd
    from click.testing import CliRunner

    from sbc_cli.cli import main
    from sbc_cli.metrics.compute import compute_metrics
    from sbc_cli.sim.sweep import simulate
    from sbc_cli.sim.unit import KeepSteps

    cfg = config_from_dict({"estimate": {"calibration_sets": 2}})
    conds = [Condition(0, 0), Condition(2, 4)]
    runs = {k: simulate(tmp_path / k.replace(":", "_").replace("+", "_"), cfg, sets=2, seed=9,
                        conditions=conds, keep_steps=k, jobs=1)
            for k in ("all", "failures+sample:2", "none")}
    tables = {k: compute_metrics([r.out / "logs"], cfg).approaches for k, r in runs.items()}
    full = tables["all"]
    for k in ("failures+sample:2", "none"):
        t = tables[k]
        same = [c for c in full.columns if c not in ("source", "derived")]
        pd.testing.assert_frame_equal(t[same], full[same])
        kept = ~t["derived"].str.contains("summary")
        rule = KeepSteps.parse(k)
        assert list(kept) == [rule.keeps(s, o) for s, o in zip(full["set"], full["sim_outcome"],
                                                               strict=True)]
        assert runs[k].bytes_per_approach < runs["all"].bytes_per_approach
    assert not (tables["none"]["derived"] == "").any()
    assert runs["none"].bytes_per_approach < 0.1 * runs["all"].bytes_per_approach
    bad = CliRunner().invoke(main, ["simulate", "--out", str(tmp_path / "x"),
                                    "--keep-steps", "some"])
    assert bad.exit_code == 2 and "--keep-steps" in bad.stderr
