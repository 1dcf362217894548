"""Property: whatever is done to a valid log, sbc never fails internally and never returns a
row for a file it must reject.

Mutations (hypothesis, bounded examples): truncating, flipping bytes and
inflating a chunk's size (every byte of an sbc log is under a CRC or the
magic, so each of these must be rejected); editing one field of one step to
a value of the wrong JSON type, nesting it, or moving alpha out of [0, 1]
(rewritten with valid CRCs, so only the value checks can catch them; must
be rejected); and moving alpha within [0, 1] (still valid: must give rows).
"""

from __future__ import annotations

import json
import struct
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_metrics import A0, A1, write_log
from test_robustness import _first_chunk, rewrite

from sbc_cli.config import Config
from sbc_cli.logs.schema import STEP_TOPIC
from sbc_cli.metrics.compute import compute_metrics

TMP = Path(tempfile.mkdtemp(prefix="sbc-prop-"))
GOOD = write_log(TMP / "good.mcap", [A0, A1])
DATA = GOOD.read_bytes()
CONFIG = Config()
FIELDS = ["t", "alpha", "true_id", "tip.x", "x.y", "y.z", "m.x", "true.y", "nominal.z"]
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])

_counter = iter(range(10**9))


def _outcome(path: Path) -> tuple[int, list[str]]:
    """(rows returned, skip reasons); fails the test on anything that looks like a bug."""
    res = compute_metrics([path], CONFIG)
    reasons = [r for _p, r in res.skipped]
    for r in reasons:
        assert "bug in sbc" not in r and "internal error" not in r, r
    return len(res.approaches), reasons


def _write(data: bytes) -> Path:
    p = TMP / f"m{next(_counter)}.mcap"
    p.write_bytes(data)
    return p


@SETTINGS
@given(st.integers(0, len(DATA) - 1))
def test_any_truncation_is_rejected(n):
    rows, reasons = _outcome(_write(DATA[:n]))
    assert rows == 0 and len(reasons) == 1


@SETTINGS
@given(st.lists(st.tuples(st.integers(0, len(DATA) - 1), st.integers(1, 255)), min_size=1,
                max_size=4))
def test_any_byte_flip_is_rejected(flips):
    data = bytearray(DATA)
    for i, x in flips:
        data[i] ^= x
    if bytes(data) == DATA:
        return
    rows, reasons = _outcome(_write(bytes(data)))
    assert rows == 0 and len(reasons) == 1


@SETTINGS
@given(st.integers(0, 62))
def test_an_inflated_chunk_size_is_rejected(bits):
    pos = _first_chunk(DATA) + 9 + 16
    (size,) = struct.unpack_from("<Q", DATA, pos)
    new = size + (1 << bits)
    data = DATA[:pos] + struct.pack("<Q", new) + DATA[pos + 8:]
    rows, reasons = _outcome(_write(data))
    assert rows == 0 and len(reasons) == 1


def _edit_step(index: int, field: str, value: object, raw: bytes | None = None) -> Path:
    """Rewrite the log with one step's field set to `value` (or to the JSON text `raw`)."""
    state = {"n": -1}

    def edit(topic: str, data: bytes) -> bytes:
        if topic != STEP_TOPIC:
            return data
        state["n"] += 1
        if state["n"] != index:
            return data
        rec = json.loads(data)
        target = rec
        *parents, leaf = field.split(".")
        for p in parents:
            target = target[p]
        target[leaf] = "@RAW@" if raw is not None else value
        text = json.dumps(rec, separators=(",", ":"), allow_nan=True).encode()
        return text.replace(b'"@RAW@"', raw) if raw is not None else text

    return rewrite(GOOD, TMP / f"e{next(_counter)}.mcap", msg=edit)


WRONG_TYPE = st.one_of(
    st.booleans(), st.none(), st.text(max_size=8),
    st.text(alphabet="0123456789.-e", min_size=1, max_size=6),
    st.lists(st.floats(allow_nan=False), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    st.sampled_from([float("inf"), float("-inf"), float("nan")]),
)


@SETTINGS
@given(st.integers(0, 6), st.sampled_from(FIELDS), WRONG_TYPE)
def test_a_step_value_of_the_wrong_type_is_rejected(index, field, value):
    rows, reasons = _outcome(_edit_step(index, field, value))
    assert rows == 0 and len(reasons) == 1


@SETTINGS
@given(st.integers(0, 6), st.sampled_from(FIELDS), st.integers(1, 200_000))
def test_a_nested_value_is_rejected(index, field, depth):
    raw = b'{"a":' * depth + b"0.5" + b"}" * depth
    rows, reasons = _outcome(_edit_step(index, field, None, raw))
    assert rows == 0 and len(reasons) == 1


@SETTINGS
@given(st.integers(0, 6), st.one_of(st.floats(1.001, 1e300), st.floats(-1e300, -0.001)))
def test_alpha_outside_0_1_is_rejected(index, alpha):
    rows, reasons = _outcome(_edit_step(index, "alpha", alpha))
    assert rows == 0 and len(reasons) == 1 and "alpha" in reasons[0]


@SETTINGS
@given(st.integers(0, 6), st.floats(0.0, 1.0))
def test_alpha_within_0_1_is_still_read(index, alpha):
    rows, reasons = _outcome(_edit_step(index, "alpha", alpha))
    assert rows == 2 and reasons == []
