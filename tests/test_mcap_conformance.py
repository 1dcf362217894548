"""Every valid MCAP variant reads with its message count; every forbidden structure is refused.

The variants are the format's conformance suite, generated here
(`tests/_mcap_variants.py`): six inputs with every sensible combination of
chunking, indexes, padding, repeated schemas and channels, statistics and
summary offsets, by a record-level builder (the official bytes) and by the
Python mcap writer. Each is read the way `sbc metrics` reads a foreign file.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parent))
import _mcap_variants as mv  # noqa: E402

from sbc_cli.cli import main  # noqa: E402
from sbc_cli.errors import LogError  # noqa: E402
from sbc_cli.logs.reader import LogReadError, open_mcap  # noqa: E402
from sbc_cli.recordings.bags import open_recording  # noqa: E402
from sbc_cli.recordings.mapping import mapping_from_dict  # noqa: E402
from sbc_cli.recordings.resample import read_mapped  # noqa: E402

MAPPING = mapping_from_dict({
    "clock": {"topic": "example"},
    "quantities": {"tip": {"topic": "example", "field": "p"},
                   "true_target": {"topic": "example", "field": "p"}},
})

ALL = list(mv.variants())


def test_the_generator_lays_out_all_416_official_variants():
    assert len(ALL) == 416
    assert len({mv.name(b, f) for b, f in ALL}) == 416
    assert sum(b == "TenMessages" for b, _ in ALL) == 154


def _count(path: Path) -> int:
    with open_mcap(path) as src:
        return sum(1 for _ in src.reader.iter_messages(log_time_order=False))


@pytest.mark.parametrize("base", mv.BASES)
def test_every_official_variant_reads_with_its_message_count(tmp_path, base):
    wrong = []
    for b, features in ALL:
        if b != base:
            continue
        p = tmp_path / f"{mv.name(b, features)}.mcap"
        p.write_bytes(mv.variant(b, features))
        got = _count(p)
        if got != mv.COUNTS[base]:
            wrong.append((p.name, got))
        # through a mapping the placeholder payloads cannot be decoded, but nothing is damaged
        with pytest.raises(LogError) as e:
            read_mapped(p, MAPPING)
        assert "corrupt" not in str(e.value) and "does not define" not in str(e.value), p.name
        want = "cannot decode topic example" if mv.COUNTS[base] else "topic example"
        assert want in str(e.value), (p.name, str(e.value))
    assert wrong == []


@pytest.mark.parametrize("base", mv.BASES)
def test_every_variant_with_json_messages_reads_through_a_mapping(tmp_path, base):
    for b, features in ALL:
        if b != base:
            continue
        p = tmp_path / f"{mv.name(b, features)}.mcap"
        p.write_bytes(mv.variant(b, features, payload="json"))
        with open_recording(p) as rec:
            got = [(t, obj["p"]["x"]) for _, t, obj in rec.messages(["example"])]
        assert len(got) == mv.COUNTS[base], p.name
        if base == "TenMessages":
            assert sorted(got) == sorted((t, float(k)) for k, t in enumerate(mv.TEN_LOG_TIMES))
        if mv.COUNTS[base]:
            s = read_mapped(p, MAPPING)
            # one tick per distinct log time of the clock topic (two messages share t = 3)
            assert s.n_steps == len(set(mv.TEN_LOG_TIMES)) if base == "TenMessages" \
                else s.n_steps == 1
            assert np.all(s.tip[:, 1:] == 0.0)


def test_the_read_is_indexed_only_where_the_summary_is_complete(tmp_path):
    for b, features in ALL:
        if b != "TenMessages":
            continue
        p = tmp_path / "v.mcap"
        p.write_bytes(mv.variant(b, features))
        with open_mcap(p) as src:
            complete = {"ch", "chx", "mx", "rch", "rsh"} <= features
            assert src.container.indexed == complete, mv.name(b, features)


@pytest.mark.parametrize("base", mv.BASES)
def test_the_python_mcap_writer_variants_read_too(tmp_path, base):
    for b, features in ALL:
        if b != base or "pad" in features:
            continue
        p = tmp_path / f"w-{mv.name(b, features)}.mcap"
        p.write_bytes(mv.mcap_writer_variant(b, features))
        assert _count(p) == mv.COUNTS[base], p.name
        with open_recording(p) as rec:
            assert sum(1 for _ in rec.messages(["example"])) == mv.COUNTS[base]


FORBIDDEN = list(mv.forbidden())


@pytest.mark.parametrize("name, data, words", FORBIDDEN, ids=[f[0] for f in FORBIDDEN])
def test_a_forbidden_structure_is_refused_with_its_reason(tmp_path, name, data, words):
    p = tmp_path / f"{name}.mcap"
    p.write_bytes(data)
    with pytest.raises(LogReadError) as e:
        read_mapped(p, MAPPING)
    assert words in e.value.problem and "\n" not in str(e.value)


def test_forbidden_files_in_a_batch_are_one_line_each_and_exit_3(tmp_path):
    good = tmp_path / "good.mcap"
    good.write_bytes(mv.variant("TenMessages", frozenset({"ch", "chx", "mx"}), "json"))
    for name, data, _ in FORBIDDEN[:5]:
        (tmp_path / f"{name}.mcap").write_bytes(data)
    mapping = tmp_path / "m.toml"
    mapping.write_text('[clock]\ntopic = "example"\n[quantities.tip]\ntopic = "example"\n'
                       'field = "p"\n[quantities.true_target]\ntopic = "example"\nfield = "p"\n')
    r = CliRunner().invoke(main, ["metrics", str(tmp_path), "--mapping", str(mapping),
                                  "--out", str(tmp_path / "out.csv")])
    assert r.exit_code == 3, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("sbc: ") and "skipped" in ln
             or ln.startswith("sbc: ") and ".mcap" in ln]
    assert "Traceback" not in r.output + r.stderr
    for name, _, words in FORBIDDEN[:5]:
        assert sum(f"{name}.mcap" in ln and words in ln for ln in lines) == 1, (name, lines)
    assert set(pd.read_csv(tmp_path / "out.csv")["source"]) == {str(good)}
