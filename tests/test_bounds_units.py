"""The pieces every bounded reader is built from: regular files, capped inflation, bounded YAML.

`sbc_cli.openfile` (sizes and OS errors in words), `sbc_cli.files.inflate`
(every codec stops at its bound while inflating, measured with tracemalloc,
and notices a truncated frame), `sbc_cli.recordings.yamltree` (aliases
shared, never copied; counted, nested and looped aliases refused), and that
no module of sbc reads bags through rosbags' readers. FIFOs and devices are
exercised end to end, in bounded subprocesses, by tests/test_hostile_bags.py.
"""

from __future__ import annotations

import ast
import bz2
import errno
import tracemalloc
from pathlib import Path

import lz4.frame
import pytest
import zstandard

from sbc_cli.files.inflate import InflateError, MessageInflater, inflate
from sbc_cli.openfile import InputFileError, os_problem, read_regular, read_text
from sbc_cli.recordings.yamltree import Scalar, YamlError, as_int, as_text, yaml_tree

ROOT = Path(__file__).resolve().parents[1] / "sbc_cli"
ZEROS = b"\0" * (64 << 20)
COMPRESS = {"bz2": bz2.compress, "lz4": lz4.frame.compress,
            "zstd": zstandard.ZstdCompressor().compress}


@pytest.mark.parametrize("code, words", [
    (errno.EMFILE, "too many open files"), (errno.ENFILE, "too many open files"),
    (errno.ELOOP, "a symbolic link loop"), (errno.ENOENT, "no such file"),
    (errno.EACCES, "permission denied"),
])
def test_os_errors_are_words(code, words):
    assert words in os_problem(OSError(code, "x"))


def test_a_file_over_its_bound_names_the_bound_and_its_key(tmp_path):
    f = tmp_path / "m.toml"
    f.write_bytes(b"a" * 2000)
    with pytest.raises(InputFileError) as e:
        read_regular(f, 1000, "inputs.max_metadata_bytes")
    assert e.value.problem.startswith("2000 bytes, more than the 1000 sbc reads "
                                      "(inputs.max_metadata_bytes;")
    (tmp_path / "bad.toml").write_bytes(b"\xff\xfe")
    with pytest.raises(InputFileError, match="not UTF-8 text, so not a mapping"):
        read_text(tmp_path / "bad.toml", 1000, None, what="a mapping")


def test_a_folder_and_a_missing_file_are_named():
    with pytest.raises(InputFileError, match="a folder, not a regular file"):
        read_regular(ROOT, 10, None)
    with pytest.raises(InputFileError, match="no such file"):
        read_regular(ROOT / "nothing-here", 10, None)


@pytest.mark.parametrize("codec", sorted(COMPRESS))
def test_a_bomb_stops_at_its_bound_while_inflating(codec):
    bomb = COMPRESS[codec](ZEROS) * 4  # 256 MiB of zeros, in frames or streams
    tracemalloc.start()
    try:
        with pytest.raises(InflateError, match=r"more than the 1048576 bytes sbc decompresses "
                                               r"\(inputs.max_message_bytes\)"):
            inflate(bomb, codec, 1 << 20, "inputs.max_message_bytes")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < len(bomb) + (8 << 20), peak


@pytest.mark.parametrize("codec", sorted(COMPRESS))
def test_inflation_is_exact_and_notices_truncation(codec):
    data = bytes(range(256)) * 4000
    packed = COMPRESS[codec](data)
    assert inflate(packed + packed, codec, 10 << 20, "k") == data + data
    assert inflate(packed, codec, 10 << 20, "k", expected=len(data)) == data
    with pytest.raises(InflateError, match="ends inside a frame"):
        inflate(packed[:-20], codec, 10 << 20, "k")
    with pytest.raises(InflateError, match="more than the 100 bytes it claims"):
        inflate(packed, codec, 10 << 20, "k", expected=100)
    with pytest.raises(InflateError, match="claims 2000 bytes uncompressed, more than the 1000"):
        inflate(packed, codec, 1000, "k", expected=2000)


def test_many_small_messages_are_bounded_in_all():
    each = zstandard.ZstdCompressor().compress(b"\0" * 1000)
    inflater = MessageInflater("zstd", 2000, "inputs.max_message_bytes", 10_000,
                               "inputs.max_file_bytes")
    for _ in range(10):
        inflater(each)
    with pytest.raises(InflateError, match=r"more than the 10000 bytes sbc decompresses from "
                                           r"one recording \(inputs.max_file_bytes\)"):
        inflater(each)


def test_yaml_aliases_are_shared_not_copied():
    levels = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"] + [
        f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]" for k in range(1, 9)]
    tree = yaml_tree("\n".join(levels) + "\n", 100, 64)  # 9^9 nodes if expanded
    assert tree["a8"][0] is tree["a7"] and as_text(tree["a8"]) is None


@pytest.mark.parametrize("text, words", [
    ("a: &x 1\nb: [" + ", ".join(["*x"] * 11) + "]\n", "more than 10 YAML aliases"),
    ("a: &x [1, *x]\n", "lies inside the node it names (a loop)"),
    ("".join(f"{' ' * k}k{k}:\n" for k in range(20)) + " " * 20 + "v: 1\n",
     "nested more than 8 levels deep (inputs.max_yaml_depth)"),
    ("a: *nothing\n", "names no anchor"),
    ("a: [1\n", "not valid YAML"),
    ("a: 1\n---\nb: 2\n", "more than one YAML document"),
])
def test_yaml_past_its_bounds_is_refused(text, words):
    with pytest.raises(YamlError, match=words.replace("(", r"\(").replace(")", r"\)")):
        yaml_tree(text, 10, 8)


def test_yaml_scalars_keep_whether_they_were_quoted():
    tree = yaml_tree("v: 9\nq: '9'\nn: ~\nname: 2023_0.db3\n", 0, 8)
    assert as_int(tree["v"]) == 9 and as_int(tree["q"]) is None
    assert as_text(tree["n"]) == "" and as_text(tree["q"]) == "9"
    assert isinstance(tree["name"], Scalar) and as_text(tree["name"]) == "2023_0.db3"


def test_no_module_reads_bags_through_rosbags_readers():
    """sbc reads bag files itself (docs/mapping.md); rosbags' writers make the synthetic
    participant's bags, its type system deserializes."""
    readers = {"rosbags.rosbag1", "rosbags.rosbag2", "rosbags.highlevel"}
    found = []
    for path in ROOT.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module in readers:
                names = {a.name for a in node.names}
                if names - {"Writer", "StoragePlugin", "CompressionMode", "CompressionFormat"}:
                    found.append((str(path.relative_to(ROOT)), sorted(names)))
    assert found == []
