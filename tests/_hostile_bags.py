"""Hostile and damaged ROS bags, small on disk, and a runner that bounds what sbc may take.

`build(root, scale)` writes one valid SQLite3 bag folder (the session of
tests/_rosbags_session.py) and every case of issue 27 beside it: FIFOs where
a bag, a part, a metadata.yaml or a mapping should be, links to /dev/zero,
a sparse 8 GiB `.bag`, link loops, decompression bombs (ROS 1 bz2 and lz4
chunks, rosbag2 per-message and per-file zstd, built from repeated frames
so that a few kilobytes inflate to gigabytes), SQLite3 generated columns,
too many topics, connections or parts, YAML alias bombs, an uncheckpointed
write-ahead log, a part listed twice, a path outside the folder and a type
that metadata.yaml gets wrong. Each `Case` says what sbc must do with it:
its exit code alone, the words of the one line that names it, and, for the
cases sbc reads, whether the valid rows come out. `scale` "test" keeps the
bombs near 1 GiB inflated (they still stop within a few MiB in sbc);
"issue" builds them at the sizes issue 27 measured (3 GB bz2, 6 GB lz4, ...).

`run_sbc(args, ...)` runs `sbc` in a subprocess with a bounded address
space, open-file limit and timeout, and returns its exit code, stderr, wall
time and peak RSS (`wait4`), so no regression can take the machine down.
Used by tests/test_hostile_bags.py and benchmarks/bench_hostile.py.
"""

from __future__ import annotations

import bz2
import os
import resource
import shutil
import sqlite3
import struct
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import _rosbags_session as session  # noqa: E402

__all__ = ["Case", "Run", "build", "limit_address", "run_sbc", "split_bag"]

MAPPING_NAME = "mapping.toml"
CONFIG_NAME = "bounds.toml"
# the one bound lowered for the suite: a file-compressed part inflating past it is then a
# small file on disk (the default, 16 GiB, would need a 16 GiB temporary file)
CONFIG = "[inputs]\nmax_temp_bytes = 8388608\n"


@dataclass
class Case:
    """One hostile input and what sbc must do with it."""

    name: str
    paths: list[Path]
    """The inputs to name on the command line."""
    exit: int
    """The exit code when this case is the only input."""
    words: str
    """Words of the one stderr line that names the case's `named` path."""
    named: Path
    what: str
    """What the case is, for tables."""
    rows: bool = False
    """True when the case's valid rows are written (read with a warning)."""
    config: bool = False
    """True when the case needs `CONFIG` (the batch always passes it)."""
    extra: list[str] = field(default_factory=list)


@dataclass
class Run:
    """What one sbc process did."""

    code: int
    stdout: str
    stderr: str
    wall: float
    peak_mb: float


def limit_address(gb: float, nofile: int | None = None):  # -> Callable[[], None]
    """A preexec_fn: at most `gb` GiB of address space (and `nofile` open files)."""
    def limits() -> None:
        cap = int(gb * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        if nofile is not None:
            resource.setrlimit(resource.RLIMIT_NOFILE, (nofile, nofile))
    return limits


def run_sbc(args: list[str], cwd: Path, *, address_gb: float = 4.0, timeout: float = 120.0,
            nofile: int | None = None, pythonpath: str | None = None) -> Run:
    """`sbc ARGS` in a subprocess under RLIMIT_AS, RLIMIT_NOFILE and a timeout (killed
    after it: code -9)."""
    limits = limit_address(address_gb, nofile)

    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    if pythonpath is not None:
        env["PYTHONPATH"] = pythonpath
    out, err = cwd / ".run.out", cwd / ".run.err"
    with open(out, "wb") as fo, open(err, "wb") as fe:
        start = time.perf_counter()
        proc = subprocess.Popen(
            [sys.executable, "-c", "import sys; from sbc_cli.cli import main; main()", *args],
            stdout=fo, stderr=fe, stdin=subprocess.DEVNULL, cwd=cwd, env=env,
            preexec_fn=limits)
        timer = threading.Timer(timeout, proc.kill)
        timer.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            timer.cancel()
        wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    return Run(proc.returncode, out.read_text(errors="replace"), err.read_text(errors="replace"),
               wall, usage.ru_maxrss / 1024)


# -- ROS 1 bags written record by record (to hold what no writer would)

def _header(fields: dict[str, bytes]) -> bytes:
    return b"".join(struct.pack("<I", len(k) + 1 + len(v)) + k.encode() + b"=" + v
                    for k, v in fields.items())


def _record(fields: dict[str, bytes], data: bytes) -> bytes:
    head = _header(fields)
    return struct.pack("<I", len(head)) + head + struct.pack("<I", len(data)) + data


def _u32(n: int) -> bytes:
    return struct.pack("<I", n)


def _time(ns: int) -> bytes:
    return struct.pack("<II", ns // 10**9, ns % 10**9)


def ros1_bag(path: Path, chunk: bytes, compression: str, claimed: int,
             conn_count: int | None = None, n_conns: int = 1) -> Path:
    """A ROS 1 bag of one chunk (`chunk` as stored, its header claiming `claimed` bytes
    uncompressed) and `n_conns` connections on /arm/tool_pose (the header may claim
    `conn_count` instead)."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    msgdef, md5 = store.generate_msgdef("geometry_msgs/msg/PoseStamped", ros_version=1)
    magic = b"#ROSBAG V2.0\n"
    chunk_pos = len(magic) + 4096
    chunk_rec = _record({"op": b"\x05", "compression": compression.encode(),
                         "size": _u32(claimed)}, chunk)
    # the chunk's index data record, as rosbag writes it after each chunk: one message of
    # connection 0 at offset 0 (a reader that follows it inflates the chunk)
    chunk_rec += _record({"op": b"\x04", "ver": _u32(1), "conn": _u32(0), "count": _u32(1)},
                         _time(session.T0) + _u32(0))
    index_pos = chunk_pos + len(chunk_rec)
    conns = b"".join(_record(
        {"op": b"\x07", "conn": _u32(i), "topic": b"/arm/tool_pose"},
        _header({"topic": b"/arm/tool_pose", "type": b"geometry_msgs/PoseStamped",
                 "md5sum": md5.encode(), "message_definition": msgdef.encode(),
                 "callerid": f"/node{i}".encode()})) for i in range(n_conns))
    info = _record({"op": b"\x06", "ver": _u32(1), "chunk_pos": struct.pack("<Q", chunk_pos),
                    "start_time": _time(session.T0), "end_time": _time(session.T0),
                    "count": _u32(1)}, _u32(0) + _u32(1))
    head = _record({"op": b"\x03", "index_pos": struct.pack("<Q", index_pos),
                    "conn_count": _u32(n_conns if conn_count is None else conn_count),
                    "chunk_count": _u32(1)}, b"")
    head += b" " * (4096 - len(head))
    path.write_bytes(magic + head + chunk_rec + conns + info)
    return path


def _repeat(frame: bytes, times: int) -> bytes:
    """Concatenated frames (streams): every reader of these formats reads all of them."""
    return frame * times


def _bombs(scale: str) -> dict[str, int]:
    """How many 45 MiB frames of zeros each bomb repeats."""
    if scale == "issue":  # issue 27's sizes: 3 GB bz2, 6 GB lz4, 2.5 GB zstd, 3 GiB file
        return {"bz2": 67, "lz4": 134, "zstd_message": 56, "zstd_file": 69}
    return {"bz2": 30, "lz4": 30, "zstd_message": 40, "zstd_file": 23}


_ZEROS = 45 << 20


def _lz4_zeros(times: int) -> bytes:
    """One lz4 frame of `times` x 45 MiB zeros (lz4 readers stop after one frame), streamed
    through the compressor so the zeros are never all in memory."""
    import lz4.frame

    block = b"\0" * _ZEROS
    with lz4.frame.LZ4FrameCompressor() as comp:
        out = [comp.begin()]
        out += [comp.compress(block) for _ in range(times)]
        out.append(comp.flush())
    return b"".join(out)


def _zstd_zeros(times: int) -> bytes:
    import zstandard

    return _repeat(zstandard.ZstdCompressor(level=19).compress(b"\0" * _ZEROS), times)


# -- SQLite3 bags

def _valid(root: Path) -> tuple[Path, Path]:
    """The valid bag folder (SQLite3 storage) and its mapping."""
    bag = session.write_ros2(root / "valid_bag", "sqlite3", n_ticks=100)
    mapping = root / MAPPING_NAME
    mapping.write_text(session.MAPPING)
    return bag, mapping


def _copy_bag(valid: Path, to: Path) -> tuple[Path, Path]:
    """A copy of the valid bag folder and its database file."""
    shutil.copytree(valid, to)
    return to, next(to.glob("*.db3"))


def _topic_type(bag: Path, topic: str, typ: str) -> None:
    """metadata.yaml giving `topic` another type than the storage file."""
    import yaml

    data = yaml.safe_load((bag / "metadata.yaml").read_text())
    for entry in data["rosbag2_bagfile_information"]["topics_with_message_count"]:
        if entry["topic_metadata"]["name"] == topic:
            entry["topic_metadata"]["type"] = typ
    (bag / "metadata.yaml").write_text(yaml.safe_dump(data))


def _files_yaml(bag: Path, names: list[str]) -> None:
    """metadata.yaml listing exactly `names` as its storage files."""
    import yaml

    data = yaml.safe_load((bag / "metadata.yaml").read_text())
    data["rosbag2_bagfile_information"]["relative_file_paths"] = names
    (bag / "metadata.yaml").write_text(yaml.safe_dump(data))


def _db_with(path: Path, messages_decl: str, n_topics: int = 1,
             session_topics: bool = False) -> Path:
    """A rosbag2-shaped database whose messages table is declared as given (with the
    session's topics and three rows on each, or `n_topics` others)."""
    con = sqlite3.connect(path)
    con.executescript(f"""
        CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
        INSERT INTO schema VALUES (4, 'humble');
        CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
                            serialization_format TEXT NOT NULL,
                            offered_qos_profiles TEXT NOT NULL,
                            type_description_hash TEXT NOT NULL);
        CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL,
                            encoding TEXT NOT NULL, encoded_message_definition TEXT NOT NULL,
                            type_description_hash TEXT NOT NULL);
        CREATE TABLE messages({messages_decl});
    """)
    if session_topics:
        con.executemany("INSERT INTO topics VALUES (?, ?, ?, 'cdr', '', '')",
                        [(i + 1, t, typ) for i, (t, typ) in enumerate(session.TYPES.items())])
        con.executemany("INSERT INTO messages (topic_id, timestamp) VALUES (?, ?)",
                        [(i + 1, session.T0 + k) for i in range(len(session.TYPES))
                         for k in range(3)])
    else:
        con.executemany("INSERT INTO topics VALUES (?, ?, 'std_msgs/msg/String', 'cdr', '', "
                        "'')", [(i + 1, f"/t{i}") for i in range(n_topics)])
    con.commit()
    con.close()
    return path


def _bag_folder(folder: Path, files: list[str], storage: str = "sqlite3",
                compression: str = "") -> Path:
    """A metadata.yaml naming the files, complete as rosbag2 writes it (so a reader that
    needs every key gets to the files), listing the mapped topics."""
    import yaml

    folder.mkdir(exist_ok=True)
    topics = [{"topic_metadata": {"name": t, "type": typ, "serialization_format": "cdr",
                                  "offered_qos_profiles": [], "type_description_hash": ""},
               "message_count": 0} for t, typ in session.TYPES.items()]
    info = {"version": 9, "storage_identifier": storage, "relative_file_paths": files,
            "duration": {"nanoseconds": 0},
            "starting_time": {"nanoseconds_since_epoch": session.T0}, "message_count": 0,
            "topics_with_message_count": topics, "compression_format":
            "zstd" if compression else "", "compression_mode": compression, "files": [],
            "custom_data": {}, "ros_distro": "humble"}
    (folder / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": info},
                                                         sort_keys=False))
    return folder


def _wal(root: Path, valid: Path) -> Path:
    """The valid bag whose later messages are committed only to a write-ahead log, as a
    killed recorder with rosbag2's resilient storage preset leaves it."""
    bag, db = _copy_bag(valid, root / "wal_bag")
    code = f"""
import os, sqlite3
con = sqlite3.connect({str(db)!r})
con.execute("PRAGMA journal_mode=WAL")
con.execute("PRAGMA wal_autocheckpoint=0")
cut = con.execute("SELECT timestamp FROM messages ORDER BY id LIMIT 1 OFFSET 300").fetchone()[0]
rows = con.execute("SELECT topic_id, timestamp, data FROM messages WHERE timestamp > ?",
                   (cut,)).fetchall()
con.execute("DELETE FROM messages WHERE timestamp > ?", (cut,))
con.commit()
con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
con.executemany("INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)", rows)
con.commit()
os._exit(0)  # killed: the log is never checkpointed
"""
    subprocess.run([sys.executable, "-c", code], check=True)
    assert db.with_name(db.name + "-wal").stat().st_size > 0
    return bag


def split_bag(folder: Path, storage: str, parts: int, n_ticks: int) -> Path:
    """The session split into `parts` storage files of equal time, listed in order."""
    import yaml

    cuts = [session.T0 + (n_ticks * 10_000_000 * k) // parts for k in range(1, parts)]
    bounds = list(zip([None, *cuts], [*cuts, None], strict=True))
    ext = ".mcap" if storage == "mcap" else ".db3"
    folder.mkdir()
    names, metas = [], []
    for i, (after, until) in enumerate(bounds):
        tmp = session.write_ros2(folder.parent / f".{folder.name}.{i}", storage, n_ticks,
                                 until=until, after=after)
        metas.append(yaml.safe_load((tmp / "metadata.yaml").read_text()))
        names.append(f"{folder.name}_{i}{ext}")
        shutil.move(str(next(tmp.glob(f"*{ext}"))), folder / names[-1])
        shutil.rmtree(tmp)
    info = metas[0]["rosbag2_bagfile_information"]
    info["relative_file_paths"] = names
    info["files"] = []
    info["message_count"] = sum(m["rosbag2_bagfile_information"]["message_count"]
                                for m in metas)
    for k, entry in enumerate(info["topics_with_message_count"]):
        entry["message_count"] = sum(
            m["rosbag2_bagfile_information"]["topics_with_message_count"][k]["message_count"]
            for m in metas)
    (folder / "metadata.yaml").write_text(yaml.safe_dump(metas[0]))
    return folder


def _split_twice(root: Path) -> Path:
    bag = session.write_split(root / "part_twice", "sqlite3", n_ticks=100)
    names = sorted(p.name for p in bag.glob("*.db3"))
    _files_yaml(bag, [names[0], names[1], names[1]])
    return bag


def _message_bomb(root: Path, times: int) -> Path:
    """The valid session compressed per message, one tool pose a zstd bomb."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    store = session.typestore()
    bag = root / "message_bomb"
    w = Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3)
    w.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
    with w:
        conns = {t: w.add_connection(t, typ, typestore=store)
                 for t, typ in session.TYPES.items()}
        for topic, t, fields in session.messages(100):
            w.write(conns[topic], t, store.serialize_cdr(
                session.build(store, topic, fields, False), session.TYPES[topic]))
    db = next(bag.glob("*.db3"))
    con = sqlite3.connect(db)
    (tid,) = con.execute("SELECT id FROM topics WHERE name='/arm/tool_pose'").fetchone()
    con.execute("UPDATE messages SET data=? WHERE id=(SELECT min(id) FROM messages "
                "WHERE topic_id=?)", (_zstd_zeros(times), tid))
    con.commit()
    con.close()
    return bag


def _file_bombs(root: Path, times: int) -> tuple[Path, Path]:
    """Per-file compression: zeros (not a database at all), and a database followed by
    zeros (inflates past inputs.max_temp_bytes of CONFIG)."""
    import zstandard

    zeros = _bag_folder(root / "file_bomb", ["file_bomb_0.db3.zstd"], compression="file")
    (zeros / "file_bomb_0.db3.zstd").write_bytes(_zstd_zeros(times))
    big = _bag_folder(root / "file_bomb_db", ["file_bomb_db_0.db3.zstd"], compression="file")
    head = zstandard.ZstdCompressor().compress(session_db_bytes(root))
    (big / "file_bomb_db_0.db3.zstd").write_bytes(head + _zstd_zeros(1))
    return zeros, big


def session_db_bytes(root: Path) -> bytes:
    return next((root / "valid_bag").glob("*.db3")).read_bytes()


def _many_topics(root: Path, n: int) -> Path:
    bag = _bag_folder(root / "many_topics", ["many_topics_0.db3"])
    db = _db_with(bag / "many_topics_0.db3", "id INTEGER PRIMARY KEY, topic_id INTEGER, "
                  "timestamp INTEGER, data BLOB", n_topics=n)
    con = sqlite3.connect(db)
    # each topic of its own type, each type with its definition: a reader that looks a
    # topic's definition up in the list of all of them is quadratic here
    con.execute("UPDATE topics SET type = 'junk_msgs/msg/T' || id")
    con.executemany("INSERT INTO message_definitions VALUES (?, ?, 'ros2msg', 'string data', "
                    "'')", [(i + 1, f"junk_msgs/msg/T{i + 1}") for i in range(n)])
    con.commit()
    con.close()
    return bag


def _many_parts(root: Path, valid: Path, scale: str) -> Path:
    """A metadata.yaml listing 20,001 parts; at the issue's scale each is there too (a hard
    link to one database, so nothing is written 20,001 times)."""
    many = root / "many_parts"
    shutil.copytree(valid, many)
    names = [f"p{i}.db3" for i in range(20_001)]
    if scale == "issue":
        db = next(many.glob("*.db3"))
        for n in names:
            os.link(db, many / n)
    _files_yaml(many, names)
    return many


def _alias_bomb(root: Path, key: str) -> Path:
    """metadata.yaml whose `key` is nine levels of nine aliases (9^9 nodes expanded)."""
    bag, _ = _copy_bag(root / "valid_bag", root / f"alias_{key}")
    levels = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"] + [
        f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]" for k in range(1, 9)]
    text = (bag / "metadata.yaml").read_text()
    lines = text.splitlines()
    out = ["bombs:", *[f"  {ln}" for ln in levels]]
    for ln in lines:
        if ln.strip().startswith(f"{key}:"):
            ln = ln.split(":")[0] + ": *a8"
        out.append(ln)
    if not any(ln.strip().startswith(f"{key}:") for ln in lines):
        out.insert(out.index("rosbag2_bagfile_information:") + 1, f"  {key}: *a8")
    (bag / "metadata.yaml").write_text("\n".join(out) + "\n")
    return bag


def _alias_count(root: Path) -> Path:
    bag, _ = _copy_bag(root / "valid_bag", root / "alias_count")
    text = (bag / "metadata.yaml").read_text()
    (bag / "metadata.yaml").write_text("anchor: &x 1\nmany: [" + ", ".join(["*x"] * 101)
                                       + "]\n" + text)
    return bag


def _deep_yaml(root: Path) -> Path:
    bag, _ = _copy_bag(root / "valid_bag", root / "deep_yaml")
    text = (bag / "metadata.yaml").read_text()
    deep = "".join(f"{' ' * k}k{k}:\n" for k in range(200)) + " " * 200 + "k: 1\n"
    (bag / "metadata.yaml").write_text(text + deep)
    return bag


def _fifos(root: Path, valid: Path, mapping: Path) -> dict[str, Path]:
    out = {}
    out["fifo_db3"] = root / "fifo.db3"
    os.mkfifo(out["fifo_db3"])
    beside = root / "fifo_beside"
    beside.mkdir()
    shutil.copytree(valid, beside / "valid_copy")
    os.mkfifo(beside / "pipe.db3")
    out["fifo_beside"] = beside
    part, db = _copy_bag(valid, root / "fifo_part")
    db.unlink()
    os.mkfifo(db)
    out["fifo_part"] = part
    meta, _ = _copy_bag(valid, root / "fifo_metadata")
    (meta / "metadata.yaml").unlink()
    os.mkfifo(meta / "metadata.yaml")
    out["fifo_metadata"] = meta
    for name, target in (("fifo_mapping", None), ("zero_mapping", "/dev/zero")):
        lab = root / name
        lab.mkdir()
        shutil.copytree(valid, lab / "trial")
        if target is None:
            os.mkfifo(lab / "m.toml")
        else:
            os.symlink(target, lab / "m.toml")
        (lab / "sessions.toml").write_text('[sessions]\nmapping = "m.toml"\n'
                                           '[[session]]\nfile = "trial"\n')
        out[name] = lab
    return out


def _ros1_cases(root: Path, scale: str) -> dict[str, Path]:
    n = _bombs(scale)
    bz = bz2.compress(b"\0" * _ZEROS)
    lz = _lz4_zeros(n["lz4"])
    valid = session.write_ros1(root / "valid.bag", n_ticks=20)
    raw = bytearray(valid.read_bytes())
    (index_pos,) = struct.unpack_from("<Q", raw, raw.index(b"index_pos=") + 10)
    at = raw.index(b"chunk_pos=", index_pos)  # the first chunk info points at a connection
    struct.pack_into("<Q", raw, at + 10, index_pos)
    (root / "bad_chunk_info.bag").write_bytes(bytes(raw))
    raw = bytearray(valid.read_bytes())
    at = raw.index(b"count=", raw.index(b"op=\x04"))  # an index data record's count
    struct.pack_into("<I", raw, at + 6, 999)
    (root / "bad_index_data.bag").write_bytes(bytes(raw))
    huge = bytearray(valid.read_bytes())
    struct.pack_into("<I", huge, 13, 2**31)  # the bag header's header length
    (root / "huge_header.bag").write_bytes(bytes(huge))
    return {
        "bz2_bomb": ros1_bag(root / "bz2_bomb.bag", _repeat(bz, n["bz2"]), "bz2", 1 << 20),
        "bz2_claim": ros1_bag(root / "bz2_claim.bag", bz, "bz2", 3_000_000_000),
        "lz4_bomb": ros1_bag(root / "lz4_bomb.bag", lz, "lz4", 1 << 20),
        # the suite: a header that claims them; the issue's: 20,000 real ones (30 MB)
        "many_connections": ros1_bag(root / "many_connections.bag", b"", "none", 0,
                                     **({"n_conns": 20_000} if scale == "issue"
                                        else {"conn_count": 20_000})),
        "bad_chunk_info": root / "bad_chunk_info.bag",
        "bad_index_data": root / "bad_index_data.bag",
        "huge_header": root / "huge_header.bag",
    }


def _links(root: Path) -> dict[str, Path]:
    zero = root / "zero.bag"
    os.symlink("/dev/zero", zero)
    loop = root / "loop.bag"
    os.symlink(loop.name, loop)
    sparse = root / "sparse.bag"
    with open(sparse, "wb") as f:
        f.truncate(8 << 30)
    return {"zero_link": zero, "link_loop": loop, "sparse": sparse}


def build(root: Path, scale: str = "test") -> tuple[Path, Path, list[Case]]:
    """The valid bag, its mapping and every case (module docstring), written under `root`."""
    valid, mapping = _valid(root)
    (root / CONFIG_NAME).write_text(CONFIG)
    n = _bombs(scale)
    fifo = _fifos(root, valid, mapping)
    ros1 = _ros1_cases(root, scale)
    links = _links(root)
    many = _many_parts(root, valid, scale)
    passwd, _ = _copy_bag(valid, root / "passwd")
    _files_yaml(passwd, ["../../etc/passwd"])
    mismatch, _ = _copy_bag(valid, root / "type_mismatch")
    _topic_type(mismatch, "/arm/tool_pose", "geometry_msgs/msg/PointStamped")
    gen = _bag_folder(root / "generated", ["generated_0.db3"])
    _db_with(gen / "generated_0.db3", "id INTEGER PRIMARY KEY, topic_id INTEGER, timestamp "
             "INTEGER, data BLOB GENERATED ALWAYS AS (zeroblob(999000000)) VIRTUAL",
             session_topics=True)
    zeros, big = _file_bombs(root, n["zstd_file"])
    many_topics = _many_topics(root, 100_000 if scale == "issue" else 10_001)
    cases = [
        Case("fifo_db3", [fifo["fifo_db3"]], 1, "a FIFO (named pipe), not a regular file",
             fifo["fifo_db3"], "a FIFO named x.db3"),
        Case("fifo_beside", [fifo["fifo_beside"]], 3, "a FIFO (named pipe), not a regular file",
             fifo["fifo_beside"] / "pipe.db3", "a FIFO x.db3 beside a valid bag", rows=True),
        Case("fifo_part", [fifo["fifo_part"]], 1, "a FIFO (named pipe), not a regular file",
             fifo["fifo_part"], "a FIFO as a part of a bag folder"),
        Case("fifo_metadata", [fifo["fifo_metadata"]], 1,
             "its metadata.yaml: a FIFO (named pipe), not a regular file",
             fifo["fifo_metadata"], "a FIFO metadata.yaml"),
        Case("fifo_mapping", [fifo["fifo_mapping"]], 1, "a FIFO (named pipe), not a regular "
             "file", fifo["fifo_mapping"] / "trial", "a FIFO mapping named by a session table"),
        Case("zero_mapping", [fifo["zero_mapping"]], 1, "a character device, not a regular "
             "file", fifo["zero_mapping"] / "trial", "a session table's mapping /dev/zero"),
        Case("zero_link", [links["zero_link"]], 1, "a character device, not a regular file",
             links["zero_link"], "a .bag linked to /dev/zero"),
        Case("sparse", [links["sparse"]], 1, "its first line is not '#ROSBAG V2.0'",
             links["sparse"], "a sparse 8 GiB .bag"),
        Case("link_loop", [links["link_loop"]], 2, "a symbolic link loop",
             links["link_loop"], "a symbolic link loop .bag"),
        Case("bz2_bomb", [ros1["bz2_bomb"]], 1, "decompresses to more than the 1048576 bytes "
             "it claims", ros1["bz2_bomb"], "a ROS 1 bz2 chunk inflating far past its size"),
        Case("bz2_claim", [ros1["bz2_claim"]], 1, "claims 3000000000 bytes uncompressed, more "
             "than the 268435456 sbc decompresses (inputs.max_chunk_bytes)", ros1["bz2_claim"],
             "a ROS 1 chunk claiming 3 GB"),
        Case("lz4_bomb", [ros1["lz4_bomb"]], 1, "decompresses to more than the 1048576 bytes "
             "it claims", ros1["lz4_bomb"], "a ROS 1 lz4 chunk inflating far past its size"),
        Case("many_connections", [ros1["many_connections"]], 1, "20000 connections, more than "
             "the 10000 sbc reads (inputs.max_topics)", ros1["many_connections"],
             "a ROS 1 bag of 20,000 connections"),
        Case("bad_chunk_info", [ros1["bad_chunk_info"]], 1, "which is not a chunk (damaged "
             "index)", ros1["bad_chunk_info"], "a ROS 1 chunk info pointing into a record"),
        Case("bad_index_data", [ros1["bad_index_data"]], 0, "", ros1["bad_index_data"],
             "a damaged ROS 1 index data record (rosbags: AssertionError)", rows=True),
        Case("huge_header", [ros1["huge_header"]], 1, "its header claims 2147483648 bytes, "
             "more than the file holds", ros1["huge_header"], "a ROS 1 header claiming 2 GiB"),
        Case("message_bomb", [_message_bomb(root, n["zstd_message"])], 1, "inflates to more "
             "than the 268435456 bytes sbc decompresses (inputs.max_message_bytes)",
             root / "message_bomb", "a rosbag2 per-message zstd bomb"),
        Case("file_bomb", [zeros], 1, "does not inflate to an SQLite3 database", zeros,
             "a rosbag2 per-file zstd bomb of zeros"),
        Case("file_bomb_db", [big], 1, "inflates to more than the 8388608 bytes sbc writes to "
             "temporary files (inputs.max_temp_bytes)", big, "a rosbag2 per-file zstd bomb "
             "behind a database", config=True),
        Case("generated", [gen], 1, "generated columns (data)", gen,
             "an SQLite3 generated column zeroblob(999000000)"),
        Case("many_topics", [many_topics], 1, "topics, more than the 10000 sbc reads "
             "(inputs.max_topics)", many_topics, "an SQLite3 bag of many topics with "
             "definitions"),
        Case("many_parts", [many], 1, "lists 20001 storage files, more than the 20000 sbc "
             "reads (inputs.max_parts)", many, "a metadata.yaml listing 20,001 parts"),
        Case("alias_distro", [_alias_bomb(root, "ros_distro")], 1, "ros_distro is a list, not "
             "text", root / "alias_ros_distro", "a YAML alias bomb in ros_distro"),
        Case("alias_mode", [_alias_bomb(root, "compression_mode")], 1, "compression_mode is a "
             "list, not text", root / "alias_compression_mode",
             "a YAML alias bomb in compression_mode"),
        Case("alias_count", [_alias_count(root)], 1, "more than 100 YAML aliases "
             "(inputs.max_yaml_aliases", root / "alias_count", "101 YAML aliases"),
        Case("deep_yaml", [_deep_yaml(root)], 1, "nested more than 64 levels deep "
             "(inputs.max_yaml_depth)", root / "deep_yaml", "YAML nested 200 deep"),
        Case("wal", [_wal(root, valid)], 0, "read with its write-ahead log", root / "wal_bag",
             "an SQLite3 bag with an uncheckpointed write-ahead log", rows=True),
        Case("part_twice", [_split_twice(root)], 0, "twice", root / "part_twice",
             "a split bag listing one part twice", rows=True),
        Case("passwd", [passwd], 1, "lists ../../etc/passwd, which is not in the bag folder "
             "(sbc looks for passwd there", passwd, "metadata.yaml listing ../../etc/passwd"),
        Case("type_mismatch", [mismatch], 0, "its metadata.yaml gives the type "
             "geometry_msgs/msg/PointStamped but the storage files "
             "geometry_msgs/msg/PoseStamped", mismatch, "a type metadata.yaml gets wrong",
             rows=True),
    ]
    return valid, mapping, cases
