"""The step records' compiled text and the blocks it is made from (issue 18's per-step work).

The kernel's numbers against repr on values of every magnitude and on text of any notation,
the fallback without orjson's digits, the step table's blocks against the engine's step
batches, the per-trial tracking and the writer's own hash of the file.
"""

from __future__ import annotations

import hashlib
import math
from decimal import Decimal

import numpy as np
import pytest

from sbc_cli.config import config_from_dict
from sbc_cli.logs import writer as writer_module
from sbc_cli.logs.step_kernel import number_texts
from sbc_cli.logs.writer import SessionLogWriter, _float_texts
from sbc_cli.model.policies import BUILTIN_POLICIES, Estimates
from sbc_cli.sim.approach import ApproachPlan
from sbc_cli.sim.engine import ApproachSpec, Engine, PointKinematics, StepRecorder
from sbc_cli.sim.tracking import TrackingStats


def _edge_values() -> np.ndarray:
    """Doubles whose repr is easy to get wrong, of both signs."""
    tiny = np.nextafter(0.0, 1.0)
    base = [0.0, 1e-4, np.nextafter(1e-4, 0.0), np.nextafter(1e-4, 1.0), 9.999999999999999e-05,
            1e-05, 1.5e-07, 1e-10, 1e-100, 1e-300, tiny, 2.2250738585072014e-308, 1e15,
            np.nextafter(1e16, 0.0), 1e16, np.nextafter(1e16, np.inf), 1.2345678901234567e16,
            1e22, 1e100, 1.7976931348623157e308, 0.1, 0.2 + 0.1, 1 / 3, 2 / 3, 100 / 7, 123.0,
            9007199254740993.0, 999999999999999.9, 0.5, 5e-324, 4.35, 0.001, 0.0001234]
    return np.array([v * s for v in base for s in (1.0, -1.0)] + [np.nan, np.inf, -np.inf])


def test_kernel_text_is_repr_on_a_large_sample():
    rng = np.random.default_rng(18)
    n = 200_000
    values = np.concatenate([
        _edge_values(),
        rng.normal(size=n) * 10.0 ** rng.uniform(-320, 307, n),  # every magnitude
        np.frombuffer(rng.bytes(8 * n), dtype=np.float64),  # every bit pattern
        rng.normal(size=n) * 1e-4, rng.normal(size=n) * 1e16,  # the two notation switches
        np.round(rng.normal(size=n), 4), rng.integers(-10**6, 10**6, n) * 1.0,  # short texts
    ])
    assert writer_module._orjson_agrees()  # orjson is a dependency: its digits are used
    assert _float_texts(values) == [repr(v).encode() for v in values.tolist()]


def _scientific(v: float) -> str:
    """repr's digits of v, written as d.ddde<exp> with an unpadded exponent (like orjson's)."""
    text = repr(v)
    if not math.isfinite(v) or v == 0:
        return text if math.isfinite(v) else "null"
    sign = "-" if text.startswith("-") else ""
    mant, _, exp = text.lstrip("-").partition("e")
    whole, _, frac = mant.partition(".")
    digits = (whole + frac).lstrip("0")
    point = len(whole) + (int(exp) if exp else 0) - (len(whole + frac) - len(digits))
    digits = digits.rstrip("0") or "0"
    rest = f".{digits[1:]}" if len(digits) > 1 else ""
    return f"{sign}{digits[0]}{rest}e{point - 1}"


def _positional(v: float) -> str:
    """repr's digits of v without an exponent (0.000012345, 10000000000000000)."""
    return format(Decimal(repr(v)), "f") if math.isfinite(v) else "null"


def test_kernel_rewrites_any_notation_where_repr_uses_exponents():
    """Outside 1e-4 <= |v| < 1e16 the kernel takes sign, digits and exponent from the text,
    not its layout (inside, orjson's text is repr's and is copied)."""
    rng = np.random.default_rng(7)
    values = np.concatenate([_edge_values(), rng.normal(size=20_000) *
                             10.0 ** rng.uniform(-30, 30, 20_000)])
    size = np.abs(values)
    values = values[~((size >= 1e-4) & (size < 1e16))]
    assert len(values) > 5000
    for notation in (_scientific, repr, _positional):
        text = ("[" + ",".join(notation(v) for v in values.tolist()) + "]").encode()
        out, ends = number_texts(np.frombuffer(text, dtype=np.uint8), values)
        got = out.tobytes()
        assert [got[a:b] for a, b in zip([0, *ends[:-1].tolist()], ends.tolist(),
                                         strict=True)] == [repr(v).encode()
                                                           for v in values.tolist()]


def _columns(n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    cols = [np.arange(n) / 20.0, *(rng.normal(size=(n, 3)) * 0.1 for _ in range(4)),
            *(rng.uniform(size=n) for _ in range(3)), rng.integers(0, 6, n),
            rng.normal(size=(n, 3)), rng.integers(0, 6, n), rng.normal(size=(n, 3))]
    edge = _edge_values()
    cols[1][:7 * len(edge):7, 0] = edge
    cols[9][n // 3:n // 2] = -0.0
    return cols


def test_repr_fallback_writes_the_same_bytes(tmp_path, monkeypatch):
    """Without orjson's digits (missing or disagreeing) the records are repr's, same bytes."""
    n = 3000
    cols, ns = _columns(n, 2), [50_000_000 * i for i in range(n)]
    files = []
    for agrees in (True, False):
        monkeypatch.setattr(writer_module, "_ORJSON", [agrees])
        files.append(tmp_path / f"{agrees}.mcap")
        with SessionLogWriter(files[-1], {"policy": "bell"}) as w:
            w.write_steps(ns[:100], 0, [c[:100] for c in cols])
            w.write_steps(ns[100:], 0, [c[100:] for c in cols])
    with SessionLogWriter(tmp_path / "rows.mcap", {"policy": "bell"}) as w:
        for i in range(n):
            w.write_step(ns[i], 0, *(c[i] for c in cols))
    want = (tmp_path / "rows.mcap").read_bytes()
    assert files[0].read_bytes() == want and files[1].read_bytes() == want


def test_the_writer_hashes_the_file_it_writes(tmp_path):
    cols = _columns(4000, 3)
    with SessionLogWriter(tmp_path / "a.mcap", {"policy": "bell", "set": 1}) as w:
        w.approach_event(0, {"approach": 0, "event": "start"})
        w.write_steps(np.arange(4000) * 50_000_000, 0, cols)
    data = (tmp_path / "a.mcap").read_bytes()
    assert w.size == len(data) > 500_000  # several chunks
    assert w.sha256() == hashlib.sha256(data).hexdigest()


def _engine(n: int) -> Engine:
    cfg = config_from_dict({})
    specs = []
    for k in range(n):
        bolts = np.array([[0.1 + 0.01 * k, 0.0, 0.0], [0.0, 0.1, 0.0]])
        plan = ApproachPlan(bolt=0, bolts=bolts, perceived=bolts + 0.004 * (k % 2),
                            wrong_id=1 if k % 3 else None, tau=0.3, Theta=math.radians(20),
                            axis_hint=np.array([0, 0, 1.0]))
        specs.append(ApproachSpec(plan, BUILTIN_POLICIES["bell"], Estimates(0.02, 0.01)))
    return Engine(cfg, specs, PointKinematics(np.zeros(3)))


def test_step_table_blocks_hold_every_step_of_every_approach_in_order():
    eng = _engine(5)
    rec = StepRecorder()
    eng.run(rec)
    table = rec.table()
    for k in range(5):
        steps = [(b, int(np.flatnonzero(b.idx == k)[0])) for b in rec.batches if k in b.idx]
        cols, i = table.approach(k)
        assert list(i) == [b.i for b, _ in steps] and len(i) == eng.outcomes[k].n_steps
        want = [np.array([b.t for b, _ in steps]),
                *(np.array([getattr(b, n)[r] for b, r in steps]) for n in
                  ("tip", "x", "y", "m", "alpha", "conf_in", "conf_au", "nominal_id", "nominal",
                   "true_id", "true"))]
        for got, exp in zip(cols, want, strict=True):
            assert np.array_equal(got, exp)
        assert list(table.changed(k)) == [bool(b.changed[r]) for b, r in steps]


def test_tracking_per_trial_is_the_steps_of_its_approaches():
    eng = _engine(6)
    eng.run()
    idx, err = np.concatenate(eng._track_idx), np.concatenate(eng._track_err)
    for rows in ([0, 1, 2], [3, 4, 5], [1, 4], [5]):
        got = eng.tracking(rows).to_dict()
        want = TrackingStats()
        want.add(err[np.isin(idx, rows)])
        assert got == want.to_dict() and got["steps"] > 0
    assert eng.tracking().steps == len(err)
    # errors that are NaN fall outside the bins' range: still counted, as np.unique did
    stats = TrackingStats()
    with np.errstate(invalid="ignore"):  # NaN has no bin (numpy says so when casting it)
        stats.add([1e-6, np.nan, 2e-6])
    assert stats.steps == 3 and sum(stats.histogram.values()) == 3


@pytest.mark.parametrize("n", [0, 1, 2, 3, 10, 11, 200, 201])
def test_median_step_is_numpys_median_of_the_differences(n):
    from sbc_cli.metrics.compute import _median_step

    rng = np.random.default_rng(n)
    for t in (np.arange(n) / 20.0, np.cumsum(rng.choice([0.05, 0.05 + 1e-17, 0.1], n)),
              np.cumsum(rng.normal(size=n))):
        want = float(np.median(np.diff(t))) if n > 1 else 0.0
        assert _median_step(t) == want
    if n > 2:
        t = np.arange(n) / 20.0
        t[1] = np.nan
        assert math.isnan(_median_step(t))
