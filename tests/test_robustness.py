"""Damaged and hostile logs (issue 9's reproducers): each is skipped with its reason.

A valid log is written by code (test_metrics.write_log) and then damaged in
one way, either in its bytes (truncation, a flipped byte, a patched size)
or by rewriting its records with valid CRCs (schema-level damage that only
the value checks can catch). Every command must name the file, skip it,
process the others, exit 3 and never report an internal error; no damaged
file may give a row.
"""

from __future__ import annotations

import json
import re
import struct
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from test_metrics import A0, A1, write_log

from sbc_cli.cli import main
from sbc_cli.config import Config
from sbc_cli.errors import LogError
from sbc_cli.logs.reader import read_session
from sbc_cli.logs.schema import APPROACH_TOPIC, SESSION_METADATA, STEP_TOPIC
from sbc_cli.metrics.compute import session_metrics

MsgEdit = Callable[[str, bytes], "bytes | list[bytes] | None"]


def rewrite(src: Path, dst: Path, msg: MsgEdit | None = None,
            meta: Callable[[list[tuple[str, dict[str, str]]]],
                           list[tuple[str, dict[str, str]]]] | None = None) -> Path:
    """Copy an MCAP file record by record with valid CRCs, editing messages and metadata."""
    with open(src, "rb") as f:
        reader = make_reader(f)
        records = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        summary = reader.get_summary()
        assert summary is not None
        messages = [(ch.topic, ch.id, m) for _s, ch, m in reader.iter_messages(
            log_time_order=False)]
    with open(dst, "wb") as out:
        w = Writer(out, compression=CompressionType.ZSTD, enable_data_crcs=True)
        w.start(profile="", library="sbc test")
        for name, values in (meta(records) if meta else records):
            w.add_metadata(name, values)
        ids = {}
        for cid, ch in summary.channels.items():
            s = summary.schemas[ch.schema_id]
            sid = w.register_schema(s.name, s.encoding, s.data)
            ids[cid] = w.register_channel(ch.topic, ch.message_encoding, sid)
        for topic, cid, m in messages:
            data = msg(topic, m.data) if msg else m.data
            for d in ([] if data is None else data if isinstance(data, list) else [data]):
                w.add_message(ids[cid], m.log_time, d, m.publish_time)
        w.finish()
    return dst


def _sub(topic: str, pattern: bytes, repl: bytes, count: int = 1) -> MsgEdit:
    state = {"left": count}

    def edit(t: str, data: bytes) -> bytes:
        if t == topic and state["left"] and re.search(pattern, data):
            state["left"] -= 1
            return re.sub(pattern, repl, data, count=1)
        return data
    return edit


def _meta_set(key: str, value: str):
    def edit(records):
        return [(n, {**v, key: value} if n == SESSION_METADATA else v) for n, v in records]
    return edit


def _first_chunk(data: bytes) -> int:
    pos = 8
    while data[pos] != 0x06:
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    return pos


def _patch_chunk_size(data: bytes, size: int) -> bytes:
    pos = _first_chunk(data) + 9 + 16
    return data[:pos] + struct.pack("<Q", size) + data[pos + 8:]


def _flip_meta(data: bytes) -> bytes:
    i = data.index(b"0.01")
    return data[:i] + b"0.09" + data[i + 4:]


def _t_backwards(t: str, data: bytes) -> bytes:
    if t == STEP_TOPIC and b'"t":0.1,' in data:
        return data.replace(b'"t":0.1,', b'"t":-0.05,')
    return data


def _start_twice(t: str, data: bytes):
    if t == APPROACH_TOPIC and b'"start"' in data and b'"approach":1' in data:
        return [data.replace(b'"approach":1', b'"approach":0')]
    return data


_DEEP = b'{"a":' * 200_000 + b"1" + b"}" * 200_000

# name -> (how to make it from the good log's path, text the skip reason contains)
SCHEMA_CASES: dict[str, tuple[dict, str]] = {
    "bolt_infinity": ({"msg": _sub(APPROACH_TOPIC, rb'"bolt":0', b'"bolt":Infinity')},
                      "bolt"),
    "approach_1e999": ({"msg": _sub(APPROACH_TOPIC, rb'"approach":0', b'"approach":1e999',
                                    2)}, "approach"),
    "level_overflow": ({"meta": _meta_set("intent_level", "1.5e999")}, "intent_level"),
    "level_fraction": ({"meta": _meta_set("intent_level", "2.7")}, "not an integer"),
    "level_99": ({"meta": _meta_set("intent_level", "99")}, "outside 0..5"),
    "level_negative": ({"meta": _meta_set("autonomy_level", "-4")}, "outside 0..5"),
    "radius_inf": ({"meta": _meta_set("success_radius", "inf")}, "success_radius"),
    "deep_nesting": ({"msg": _sub(STEP_TOPIC, rb'"alpha":0\.5', b'"alpha":' + _DEEP)},
                     "nested too deeply"),
    "alpha_1_5": ({"msg": _sub(STEP_TOPIC, rb'"alpha":0\.5', b'"alpha":1.5')}, "alpha"),
    "alpha_neg": ({"msg": _sub(STEP_TOPIC, rb'"alpha":0\.5', b'"alpha":-3')}, "alpha"),
    "alpha_true": ({"msg": _sub(STEP_TOPIC, rb'"alpha":0\.5', b'"alpha":true')},
                   "not a finite number"),
    "alpha_text": ({"msg": _sub(STEP_TOPIC, rb'"alpha":0\.5', b'"alpha":"0.5"')},
                   "not a finite number"),
    "alpha_nan": ({"msg": _sub(STEP_TOPIC, rb'"alpha":0\.5', b'"alpha":NaN')},
                  "not a finite number"),
    "tip_1e999": ({"msg": _sub(STEP_TOPIC, rb'"x":0\.05', b'"x":1e999')},
                  "not a finite number"),
    "t_backwards": ({"msg": _t_backwards}, "does not increase"),
    "true_id_fraction": ({"msg": _sub(STEP_TOPIC, rb'"true_id":0', b'"true_id":0.5')},
                         "true_id"),
    "session_twice": ({"meta": lambda r: r + [r[0]]}, "two 'sbc.session'"),
    "start_twice": ({"msg": _start_twice}, "starts"),
    "empty_approach": ({"msg": lambda t, d: None if t == STEP_TOPIC and b'"approach":1' in d
                        else d}, "neither steps nor a summary"),
    "no_end": ({"msg": lambda t, d: None if t == APPROACH_TOPIC and b'"end"' in d
                and b'"approach":1' in d else d}, "never ends"),
}

BYTE_CASES: dict[str, tuple[Callable[[bytes], bytes], str]] = {
    "bomb_2_40": (lambda d: _patch_chunk_size(d, 1 << 40), "decompression bomb"),
    "chunk_size_lie": (lambda d: _patch_chunk_size(d, 12), "frame says"),
    "metadata_flip": (_flip_meta, "data-section CRC"),
    "truncated": (lambda d: d[: len(d) // 2], "truncated"),
    "trailing_garbage": (lambda d: d + b"\0" * 64, "after the footer"),
    "empty": (lambda d: b"", "not an MCAP file"),
    "huge_length": (lambda d: d[:8] + bytes([0x01]) + struct.pack("<Q", 1 << 62) + d[17:],
                    "more than the file holds"),
}


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_log(tmp_path_factory.mktemp("good") / "good.mcap", [A0, A1])


@pytest.fixture(scope="module")
def damaged(good: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("damaged")
    out = {}
    for name, (edits, _why) in SCHEMA_CASES.items():
        out[name] = rewrite(good, folder / f"{name}.mcap", **edits)
    data = good.read_bytes()
    for name, (fn, _why) in BYTE_CASES.items():
        out[name] = folder / f"{name}.mcap"
        out[name].write_bytes(fn(data))
    return out


def test_the_rewriter_keeps_a_valid_log_valid(good: Path, tmp_path: Path):
    same = read_session(rewrite(good, tmp_path / "same.mcap"))
    assert same.alpha.tolist() == read_session(good).alpha.tolist()


@pytest.mark.parametrize("name", sorted(SCHEMA_CASES) + sorted(BYTE_CASES))
def test_each_damage_is_refused_with_its_reason(damaged: dict[str, Path], name: str):
    why = SCHEMA_CASES[name][1] if name in SCHEMA_CASES else BYTE_CASES[name][1]
    with pytest.raises(LogError) as e:
        # metadata checks run where the config's ranges are known
        session_metrics(read_session(damaged[name]), Config())
    assert why in str(e.value), str(e.value)
    assert str(damaged[name]) in str(e.value)


def test_a_mixed_batch_gives_the_valid_rows_and_one_line_per_bad_file(
        good: Path, damaged: dict[str, Path], tmp_path: Path):
    out = tmp_path / "m.csv"
    r = CliRunner().invoke(main, ["metrics", str(good), *map(str, damaged.values()),
                                  "--out", str(out)])
    assert r.exit_code == 3, r.output
    assert "internal error" not in r.stderr and "Traceback" not in r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == len(damaged), r.stderr
    for p in damaged.values():
        assert sum(f"skipped {p}:" in line for line in lines) == 1, p
    rows = pd.read_csv(out)
    assert set(rows["source"]) == {str(good)} and len(rows) == 2
    for cmd in (["compare"], ["check"], ["report", "--out", str(tmp_path / "r.html")]):
        r = CliRunner().invoke(main, [cmd[0], str(good), *map(str, damaged.values()),
                                      *cmd[1:]])
        assert r.exit_code == 3, (cmd, r.output)
        assert "internal error" not in r.stderr, (cmd, r.stderr)
        assert all(f"{p}:" in r.stderr for p in damaged.values()), cmd


def test_hostile_strings_stay_on_one_line(good: Path, tmp_path: Path):
    name = tmp_path / "evil\nname\x1b[31m.mcap"
    name.write_bytes(good.read_bytes()[:100])
    r = CliRunner().invoke(main, ["metrics", str(good), str(name), "--out",
                                  str(tmp_path / "m.csv")])
    assert r.exit_code == 3
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "\x1b" not in r.stderr and "\\x1b" in lines[0]
    policy = rewrite(good, tmp_path / "p.mcap", meta=_meta_set("policy", "<b>x</b>\n\x07"))
    r = CliRunner().invoke(main, ["report", str(policy), "--out", str(tmp_path / "r.html")])
    assert r.exit_code == 0, r.output
    html = (tmp_path / "r.html").read_text(encoding="utf-8")
    assert "<b>x</b>" not in html
    json.dumps(html)  # valid text


def test_a_log_with_more_steps_than_the_bound_is_refused(good: Path):
    import dataclasses

    from sbc_cli.metrics.compute import compute_metrics

    cfg = Config()
    small = dataclasses.replace(cfg, inputs=dataclasses.replace(cfg.inputs, max_steps=5))
    res = compute_metrics([good], small)
    assert len(res.approaches) == 0 and "inputs.max_steps" in res.skipped[0][1]
    assert len(compute_metrics([good], cfg).approaches) == 2
