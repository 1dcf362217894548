"""Writing sbc's MCAP logs atomically (docs/log-format.md).

`SessionLogWriter` writes one trial (one policy, one condition, one set,
six approaches) to a temporary file beside the destination and renames it
into place only when the file is complete, so an interrupted sweep never
leaves a half-written log under a final name. This module knows the format
constants (`sbc_cli.logs.schema`) and mcap's writer, nothing about the
simulator; the optional Foxglove 3D channels are built by
`sbc_cli.logs.foxglove` and only placed in the file here.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType, Writer

from sbc_cli import __version__
from sbc_cli.logs.foxglove import ARM_TOPIC, SCENE_TOPIC, TF_TOPIC, FoxgloveScene, McapChannels
from sbc_cli.logs.schema import (
    APPROACH_SCHEMA,
    APPROACH_TOPIC,
    FORMAT_NAME,
    FORMAT_VERSION,
    SESSION_METADATA,
    STEP_SCHEMA,
    STEP_TOPIC,
    schema_bytes,
)

__all__ = ["SessionLogWriter", "atomic_write_text", "vec"]


def vec(v: Any) -> dict[str, float]:
    """A 3-vector as the format's {x, y, z} object."""
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def atomic_write_text(path: Path, text: str) -> None:
    """Write text to path through a temporary file and a rename."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


class SessionLogWriter:
    """One MCAP file of one trial, written atomically.

    Args:
        path: final file name; written as a hidden temporary file first.
        metadata: the `sbc.session` record (values are converted to strings).
        foxglove: the scene's Foxglove messages; when given, the file also carries
            `/tf`, `/sbc/arm` (written once, at log time 0) and `/sbc/scene`.
    """

    def __init__(self, path: str | Path, metadata: dict[str, Any],
                 foxglove: FoxgloveScene | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        self._stream: IO[bytes] = open(self._tmp, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._stream, compression=CompressionType.ZSTD, enable_data_crcs=True)
        self._writer.start(profile="", library=f"sbc {__version__}")
        meta = {"format": FORMAT_NAME, "format_version": FORMAT_VERSION,
                "tool_version": __version__, **metadata}
        self._writer.add_metadata(SESSION_METADATA, {k: _text(v) for k, v in meta.items()})
        self._step = self._channel(STEP_TOPIC, STEP_SCHEMA)
        self._approach = self._channel(APPROACH_TOPIC, APPROACH_SCHEMA)
        self.foxglove = foxglove
        self._seq = 0
        self._closed = False
        self._fox: McapChannels | None = None
        if foxglove is not None:
            self._fox = McapChannels(self._writer, (TF_TOPIC, ARM_TOPIC, SCENE_TOPIC))
            self._fox_write(ARM_TOPIC, 0, foxglove.arm(0))

    def _channel(self, topic: str, schema: dict[str, Any]) -> int:
        sid = self._writer.register_schema(
            name=schema["title"], encoding="jsonschema", data=schema_bytes(schema)
        )
        return self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)

    def _add(self, channel: int, log_ns: int, message: dict[str, Any]) -> None:
        data = json.dumps(message, separators=(",", ":")).encode()
        self._writer.add_message(channel, log_time=log_ns, data=data, publish_time=log_ns,
                                 sequence=self._seq)
        self._seq += 1

    def step(self, log_ns: int, record: dict[str, Any]) -> None:
        """Add one `/sbc/step` message (see STEP_SCHEMA for the fields)."""
        self._add(self._step, log_ns, record)

    def write_step(self, log_ns: int, approach: int, t: float, tip: Any, x: Any, y: Any, m: Any,
                   alpha: float, conf_in: float, conf_au: float, nominal_id: int, nominal: Any,
                   true_id: int, true: Any) -> None:
        """Add one `/sbc/step` message from raw values (the simulator's hot path).

        Produces exactly the bytes `step()` would for the same record, with
        a format string instead of json.dumps on nested dicts (5x faster).
        """
        data = _STEP_FORMAT % (approach, float(t), *_f3(tip), *_f3(x), *_f3(y), *_f3(m),
                               float(alpha), float(conf_in), float(conf_au), nominal_id,
                               *_f3(nominal), true_id, *_f3(true))
        self._writer.add_message(self._step, log_time=log_ns, data=data.encode(),
                                 publish_time=log_ns, sequence=self._seq)
        self._seq += 1

    def write_steps(self, log_ns: Sequence[int], approach: int, columns: Sequence[Any]) -> None:
        """Add one `/sbc/step` message per row of the step columns of one approach.

        `columns` are, in the record's field order: t (n,), tip, x, y, m (n, 3),
        alpha, conf_in, conf_au (n,), nominal_id (n,) ints, nominal (n, 3),
        true_id (n,) ints, true (n, 3). The bytes equal `write_step`'s, row by row.
        """
        flat: list[Any] = []
        for col in columns:
            arr = np.asarray(col)
            flat.extend(arr.T.tolist() if arr.ndim == 2 else [arr.tolist()])
        add, chan = self._writer.add_message, self._step
        seq = self._seq
        for ns, row in zip(log_ns, zip(*flat, strict=True), strict=True):
            add(chan, log_time=ns, data=(_STEP_FORMAT % (approach, *row)).encode(),
                publish_time=ns, sequence=seq)
            seq += 1
        self._seq = seq

    def approach_event(self, log_ns: int, record: dict[str, Any]) -> None:
        """Add one `/sbc/approach` start or end event."""
        self._add(self._approach, log_ns, record)

    def _fox_write(self, topic: str, log_ns: int, message: Any) -> None:
        assert self._fox is not None, "the writer was opened without a FoxgloveScene"
        self._fox.write(topic, log_ns, message, self._seq)
        self._seq += 1

    def transforms(self, log_ns: int, q: np.ndarray) -> None:
        """Add the tf tree of one step from the arm's joint positions (rad)."""
        assert self.foxglove is not None
        self._fox_write(TF_TOPIC, log_ns, self.foxglove.transforms(log_ns, q))

    def scene_update(self, log_ns: int, nominal: np.ndarray, true: np.ndarray) -> None:
        """Add the nominal (orange) and true (green) targets."""
        assert self.foxglove is not None
        self._fox_write(SCENE_TOPIC, log_ns, self.foxglove.targets(log_ns, nominal, true))

    def close(self) -> None:
        """Finish the MCAP file and rename it into place."""
        if self._closed:
            return
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        os.replace(self._tmp, self.path)
        self._closed = True

    def abort(self) -> None:
        """Drop the temporary file; the destination is left untouched."""
        if self._closed:
            return
        self._stream.close()
        self._tmp.unlink(missing_ok=True)
        self._closed = True

    def __enter__(self) -> SessionLogWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _vec_format(name: str) -> str:
    return f'"{name}":{{"x":%r,"y":%r,"z":%r}}'


# Field order and spelling as json.dumps(record, separators=(",", ":")) of
# the dict the simulator used to build; repr(float) is what json uses too.
_STEP_FORMAT = (
    '{"approach":%d,"t":%r,' + _vec_format("tip") + "," + _vec_format("x") + ","
    + _vec_format("y") + "," + _vec_format("m") + ',"alpha":%r,"conf_in":%r,"conf_au":%r,'
    + '"nominal_id":%d,' + _vec_format("nominal") + ',"true_id":%d,' + _vec_format("true") + "}"
)


def _f3(v: Any) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def _text(value: Any) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return repr(value) if isinstance(value, float) else str(value)
