"""Benchmark: reading a large foreign bag of each kind through a mapping, against the bare library.

The session of tests/_rosbags_session.py (a haptic device, the robot's
twist, alpha, the tool pose, targets, approach strings and a camera-info
topic no mapping needs), `--ticks` 10 ms cycles long, is written by rosbags
as a ROS 2 MCAP bag folder, a ROS 2 SQLite3 bag folder, a Humble-style
SQLite3 bag folder and a ROS 1 bag. For each, in this run:

- floor: the library's bare read of the mapped topics, deserialized and
  thrown away (mcap + mcap_ros2 for the MCAP bag, rosbags for the others);
- sbc: `read_mapped` of the whole session (the walk, the reading, the
  mapping's field access and resampling) as `sbc metrics` does it;
- alternatives, for docs/mapping.md ("Why rosbags"): rosbags' own MCAP
  reader on the MCAP bag, and the standard library's sqlite3 with
  mcap_ros2's CDR decoder (from hand-supplied definitions) on the SQLite3 bag.

Rates are mapped messages per second; each ratio is against the floor of
the same bag.

    .venv/bin/python benchmarks/bench_bags.py [--ticks 30000] [--repeat 2]
"""

from __future__ import annotations

import argparse
import sqlite3
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import _rosbags_session as session  # noqa: E402
from _timing import best  # noqa: E402

from sbc_cli.recordings.mapping import mapping_from_dict  # noqa: E402
from sbc_cli.recordings.resample import read_mapped  # noqa: E402
from sbc_cli.recordings.ros2 import MSGDEFS, definition  # noqa: E402

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

MAPPING = mapping_from_dict(tomllib.loads(session.MAPPING))
WANTED = {s.topic for s in MAPPING.quantities.values()} | {"/shared_control/approach"}


def _mcap_bare(folder: Path) -> int:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    n = 0
    for f in sorted(folder.glob("*.mcap")):
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _ in reader.iter_decoded_messages(topics=sorted(WANTED), log_time_order=False):
                n += 1
    return n


def _rosbags_bare(path: Path) -> int:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(session.OMNI_STATE, "omni_msgs/msg/OmniState"))
    n = 0
    with AnyReader([path], default_typestore=store) as reader:
        conns = [c for c in reader.connections if c.topic in WANTED]
        for conn, _, raw in reader.messages(connections=conns):
            reader.deserialize(raw, conn.msgtype)
            n += 1
    return n


def _sqlite_mcap_ros2(folder: Path) -> int:
    """The alternative to rosbags for .db3: stdlib sqlite3 and mcap_ros2's CDR decoder, with
    message definitions supplied by hand (a Humble bag stores none)."""
    from mcap_ros2._dynamic import generate_dynamic

    defs = dict(MSGDEFS)
    defs["omni_msgs/msg/OmniState"] = definition(
        session.OMNI_STATE,
        *(MSGDEFS["geometry_msgs/msg/PoseStamped"].split("=" * 80 + "\n")[1:]),
        "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n")
    n = 0
    for db in sorted(folder.glob("*.db3")):
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        topics = {tid: (name, typ) for tid, name, typ in
                  con.execute("SELECT id, name, type FROM topics")}
        decoders: dict[int, Any] = {}
        for tid, (name, typ) in topics.items():
            if name in WANTED:
                decoders[tid] = generate_dynamic(typ, defs[typ])[typ]
        marks = ",".join("?" * len(decoders))
        for tid, data in con.execute(
                f"SELECT topic_id, data FROM messages WHERE topic_id IN ({marks}) "
                "ORDER BY timestamp", list(decoders)):
            decoders[tid](data)
            n += 1
        con.close()
    return n


def _rosbags_mcap(folder: Path) -> int:
    return _rosbags_bare(folder)


def _rate(n: int, t: float) -> str:
    return f"{n / t / 1e3:8.1f} k msg/s"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=30000)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        t = time.perf_counter()
        bags = {
            "ROS 2 MCAP folder": session.write_ros2(root / "mcap", "mcap", args.ticks),
            "ROS 2 SQLite3 folder": session.write_ros2(root / "sqlite", "sqlite3", args.ticks),
            "Humble .db3 folder": session.write_humble(root / "humble", args.ticks),
            "ROS 1 bag": session.write_ros1(root / "s.bag", args.ticks),
        }
        size = {k: sum(f.stat().st_size for f in ([p] if p.is_file() else p.iterdir()))
                for k, p in bags.items()}
        print(f"{args.ticks} cycles ({args.ticks / 100 / 60:.1f} min at 100 Hz) written in "
              f"{time.perf_counter() - t:.0f} s")
        for kind, path in bags.items():
            bare = _mcap_bare if kind.startswith("ROS 2 MCAP") else _rosbags_bare
            n = bare(path)
            t_bare = best(lambda p=path, f=bare: f(p), args.repeat)
            t_sbc = best(lambda p=path: read_mapped(p, MAPPING), args.repeat)
            floor = "mcap + mcap_ros2" if kind.startswith("ROS 2 MCAP") else "rosbags"
            print(f"{kind:22s} {size[kind] / 1e6:6.1f} MB, {n} mapped messages")
            print(f"  floor ({floor:16s}) {_rate(n, t_bare)}")
            print(f"  sbc read_mapped          {_rate(n, t_sbc)}   ratio {t_sbc / t_bare:.2f}")
            if kind.startswith("ROS 2 MCAP"):
                t_alt = best(lambda p=path: _rosbags_mcap(p), args.repeat)
                print(f"  rosbags' MCAP reader     {_rate(n, t_alt)}   ratio "
                      f"{t_alt / t_bare:.2f}")
            if kind.startswith("Humble"):
                t_alt = best(lambda p=path: _sqlite_mcap_ros2(p), args.repeat)
                print(f"  sqlite3 + mcap_ros2      {_rate(n, t_alt)}   ratio "
                      f"{t_alt / t_bare:.2f}")


if __name__ == "__main__":
    main()
