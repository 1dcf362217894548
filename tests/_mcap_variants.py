"""The MCAP format's conformance variants, generated in the suite: valid ones and forbidden ones.

The format's own conformance suite writes six inputs (NoData, OneMessage,
TenMessages, OneAttachment, OneMetadata, OneSchemalessMessage) with every
sensible combination of ten features: `ch` chunked, `chx` chunk index, `mx`
message indexes, `pad` extra bytes at the end of records, `rch` channels
repeated in the summary, `rsh` schemas repeated in the summary, `st`
statistics, `sum` summary offsets, `ax` attachment index, `mdx` metadata
index; 416 files. `Builder` is a small record-level writer that lays out
those files itself (it reproduces the official files byte for byte, which
was checked once against them; the suite cannot read them), and
`mcap_writer_variant` writes the same inputs with the Python mcap writer
for every combination that writer can produce (it cannot pad records).
`forbidden()` derives files that break a rule of the format's record order.
The message payloads are either the official placeholder bytes or JSON, so
that a mapping can decode them.
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

FEATURES = ("ax", "ch", "chx", "mdx", "mx", "pad", "rch", "rsh", "st", "sum")
BASES = ("NoData", "OneSchemalessMessage", "OneMessage", "OneAttachment", "OneMetadata",
         "TenMessages")
COUNTS = {"NoData": 0, "OneSchemalessMessage": 1, "OneMessage": 1, "OneAttachment": 0,
          "OneMetadata": 0, "TenMessages": 10}
"""The official message count of each input."""

MAGIC = b"\x89MCAP0\r\n"
(HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK, MESSAGE_INDEX, CHUNK_INDEX, ATTACHMENT,
 ATTACHMENT_INDEX, STATISTICS, METADATA, METADATA_INDEX, SUMMARY_OFFSET, DATA_END) = range(1, 16)
PAD = b"\x01\xff\xff"
# the official builder pads every record except these, whose last field runs to the end
_UNPADDED = {MESSAGE, CHUNK, DATA_END, FOOTER}
TEN_LOG_TIMES = (0, 2, 1, 3, 3, 5, 4, 7, 8, 9)


def s(text: str) -> bytes:
    raw = text.encode()
    return struct.pack("<I", len(raw)) + raw


def smap(d: dict[str, str]) -> bytes:
    body = b"".join(s(k) + s(v) for k, v in d.items())
    return struct.pack("<I", len(body)) + body


def u64(v: int) -> bytes:
    return struct.pack("<Q", v)


# ------------------------------------------------------------------ the inputs


@dataclass
class Input:
    """One input's records, as the official generator has them."""

    schema: tuple[int, str, str, bytes] | None = None
    channel: tuple[int, int, str, str, dict[str, str]] | None = None
    messages: list[tuple[int, int, int, bytes]] = field(default_factory=list)
    """(sequence, log time, publish time, data)."""
    attachment: bool = False
    metadata: bool = False


def make_input(base: str, payload: str = "official") -> Input:
    """The records of one input; `payload="json"` puts JSON where the placeholders are."""
    js = payload == "json"

    def data(k: int) -> bytes:
        return json.dumps({"p": {"x": float(k), "y": 0.0, "z": 0.0}}).encode() if js \
            else bytes([1, 2, 3])
    schema = (1, "Example", "jsonschema" if js else "c", b"{}" if js else bytes([4, 5, 6]))
    if base == "NoData":
        return Input()
    if base == "OneSchemalessMessage":
        return Input(channel=(1, 0, "example", "json" if js else "text", {}),
                     messages=[(10, 2, 1, data(0))])
    if base == "OneMessage":
        return Input(schema, (1, 1, "example", "json" if js else "a", {"foo": "bar"}),
                     [(10, 2, 1, data(0))])
    if base == "OneAttachment":
        return Input(attachment=True)
    if base == "OneMetadata":
        return Input(metadata=True)
    assert base == "TenMessages"
    return Input(schema, (1, 1, "example", "json" if js else "a", {"foo": "bar"}),
                 [(k, t, t, data(k)) for k, t in enumerate(TEN_LOG_TIMES)])


def variants() -> Iterator[tuple[str, frozenset[str]]]:
    """(base, features) of every official variant: the combinations that make sense."""
    for base in BASES:
        inp = make_input(base)
        for mask in range(1 << len(FEATURES)):
            f = frozenset(x for i, x in enumerate(FEATURES) if mask >> i & 1)
            has_data = bool(inp.messages or inp.channel or inp.schema)
            if ("ax" in f and not inp.attachment) or ("mdx" in f and not inp.metadata) \
                    or ("rsh" in f and not inp.schema) or ("rch" in f and not inp.channel):
                continue
            if not has_data and f & {"ch", "chx", "mx"}:
                continue
            if "sum" in f and not f & {"chx", "rsh", "rch", "mdx", "ax", "st"}:
                continue
            if f & {"chx", "mx"} and "ch" not in f:
                continue
            yield base, f


def name(base: str, features: frozenset[str]) -> str:
    return "-".join([base, *sorted(features)])


# ------------------------------------------------------------------ the record builder


Body = bytes | Callable[["Layout"], bytes]


@dataclass
class Rec:
    """One record: its opcode, a tag others refer to it by, and its body (or a function of
    the layout, for records that hold offsets, lengths or CRCs)."""

    opcode: int
    body: Body
    tag: str = ""
    pad: bool = False


@dataclass
class Layout:
    """Where each tagged record lies, while the file is laid out."""

    offsets: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    lengths: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    """Both 0 for every tag in the first pass, when nothing is laid out yet."""
    so_far: bytes = b""

    def start(self, tag: str) -> int:
        return self.offsets[tag]


def build(recs: list[Rec]) -> bytes:
    """The file of these records: laid out twice, so offsets may point forward."""
    layout = Layout()
    for _ in range(2):
        buf = io.BytesIO()
        buf.write(MAGIC)
        fresh = Layout()
        for r in recs:
            layout.so_far = buf.getvalue()
            body = r.body(layout) if callable(r.body) else r.body
            if r.pad:
                body += PAD
            if r.tag:
                fresh.offsets[r.tag] = buf.tell()
                fresh.lengths[r.tag] = 9 + len(body)
            buf.write(struct.pack("<BQ", r.opcode, len(body)) + body)
        buf.write(MAGIC)
        layout = Layout(fresh.offsets, fresh.lengths)
    return buf.getvalue()


def schema_body(sch: tuple[int, str, str, bytes]) -> bytes:
    sid, nm, enc, data = sch
    return struct.pack("<H", sid) + s(nm) + s(enc) + struct.pack("<I", len(data)) + data


def channel_body(ch: tuple[int, int, str, str, dict[str, str]]) -> bytes:
    cid, sid, topic, enc, meta = ch
    return struct.pack("<HH", cid, sid) + s(topic) + s(enc) + smap(meta)


def message_body(cid: int, m: tuple[int, int, int, bytes]) -> bytes:
    seq, log, pub, data = m
    return struct.pack("<HIQQ", cid, seq, log, pub) + data


def _rec_bytes(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


def _attachment_body(pad: bool) -> bytes:
    fields = u64(2) + u64(1) + s("myFile") + s("application/octet-stream") + u64(3) \
        + bytes([1, 2, 3])
    return fields + struct.pack("<I", zlib.crc32(fields))


def valid_records(base: str, features: frozenset[str], payload: str = "official") -> list[Rec]:
    """The records of one variant, in the official generator's order."""
    inp = make_input(base, payload)
    pad = "pad" in features
    recs = [Rec(HEADER, s("") + s(""), "header", pad)]
    cid = inp.channel[0] if inp.channel else 1
    chunked = "ch" in features
    inner: list[bytes] = []
    index: list[tuple[int, int]] = []  # (log time, offset in the chunk)
    for kind, rec in (("schema", inp.schema), ("channel", inp.channel)):
        if rec is None:
            continue
        body = schema_body(rec) if kind == "schema" else channel_body(rec)  # type: ignore
        if chunked:
            inner.append(_rec_bytes(SCHEMA if kind == "schema" else CHANNEL, body))
        else:
            recs.append(Rec(SCHEMA if kind == "schema" else CHANNEL, body, kind, pad))
    for m in inp.messages:
        body = message_body(cid, m)
        if chunked:
            index.append((m[1], sum(len(x) for x in inner)))
            inner.append(_rec_bytes(MESSAGE, body))
        else:
            recs.append(Rec(MESSAGE, body))
    if inp.attachment:
        recs.append(Rec(ATTACHMENT, _attachment_body(pad), "attachment", pad))
    if inp.metadata:
        recs.append(Rec(METADATA, s("myMetadata") + smap({"foo": "bar"}), "metadata", pad))
    times = [m[1] for m in inp.messages]
    t0, t1 = (min(times), max(times)) if times else (0, 0)
    if chunked:
        records = b"".join(inner)
        recs.append(Rec(CHUNK, u64(t0) + u64(t1) + u64(len(records))
                        + struct.pack("<I", zlib.crc32(records)) + s("")
                        + u64(len(records)) + records, "chunk"))
        if "mx" in features and index:
            entries = b"".join(u64(t) + u64(o) for t, o in index)
            recs.append(Rec(MESSAGE_INDEX, struct.pack("<HI", cid, len(entries)) + entries,
                            "mindex", pad))
    recs.append(Rec(DATA_END, lambda lay: struct.pack("<I", zlib.crc32(lay.so_far)),
                    "dataend"))
    summary: list[tuple[int, list[Rec]]] = []
    if "rsh" in features and inp.schema:
        summary.append((SCHEMA, [Rec(SCHEMA, schema_body(inp.schema), "s_schema", pad)]))
    if "rch" in features and inp.channel:
        summary.append((CHANNEL, [Rec(CHANNEL, channel_body(inp.channel), "s_channel", pad)]))
    if "st" in features:
        counts = struct.pack("<HQ", cid, len(inp.messages)) if inp.messages else b""
        summary.append((STATISTICS, [Rec(STATISTICS, u64(len(inp.messages)) + struct.pack(
            "<HIIII", 1 if inp.schema else 0, 1 if inp.channel else 0, int(inp.attachment),
            int(inp.metadata), int(chunked)) + u64(t0) + u64(t1)
            + struct.pack("<I", len(counts)) + counts, "s_stats", pad)]))
    if "mdx" in features:
        summary.append((METADATA_INDEX, [Rec(METADATA_INDEX, lambda lay: u64(
            lay.start("metadata")) + u64(lay.lengths.get("metadata", 0)) + s("myMetadata"),
            "s_mdx", pad)]))
    if "ax" in features:
        summary.append((ATTACHMENT_INDEX, [Rec(ATTACHMENT_INDEX, lambda lay: u64(
            lay.start("attachment")) + u64(lay.lengths.get("attachment", 0)) + u64(2) + u64(1)
            + u64(3) + s("myFile") + s("application/octet-stream"), "s_ax", pad)]))
    if "chx" in features:
        has_mx = "mx" in features and bool(index)

        def chunk_index(lay: Layout) -> bytes:
            offsets = struct.pack("<HQ", cid, lay.start("mindex")) if has_mx else b""
            n = sum(len(x) for x in inner)
            return (u64(t0) + u64(t1) + u64(lay.start("chunk")) + u64(lay.lengths["chunk"])
                    + struct.pack("<I", len(offsets)) + offsets
                    + u64(lay.lengths["mindex"] if has_mx else 0) + s("") + u64(n) + u64(n))
        summary.append((CHUNK_INDEX, [Rec(CHUNK_INDEX, chunk_index, "s_chx", pad)]))
    for _, group in summary:
        recs.extend(group)
    if "sum" in features:
        for opcode, group in summary:
            tag = group[0].tag
            recs.append(Rec(SUMMARY_OFFSET, lambda lay, op=opcode, t=tag: struct.pack(
                "<BQQ", op, lay.start(t), lay.lengths[t]), "so_" + tag, pad))
    first_offset = next((r.tag for r in recs if r.opcode == SUMMARY_OFFSET), "")
    has_summary = bool(summary)
    recs.append(Rec(FOOTER, lambda lay: footer_body(lay, has_summary, first_offset), "footer"))
    return recs


def footer_body(lay: Layout, has_summary: bool, first_offset: str) -> bytes:
    """The footer: where the summary and its offsets start, and the summary CRC."""
    summary_start = lay.start("dataend") + lay.lengths.get("dataend", 0)
    start = summary_start if has_summary else 0
    offsets = lay.start(first_offset) if first_offset else 0
    head = struct.pack("<BQQQ", FOOTER, 20, start, offsets)
    crc = zlib.crc32(head, zlib.crc32(lay.so_far[summary_start:]))
    return struct.pack("<QQI", start, offsets, crc)


def variant(base: str, features: frozenset[str], payload: str = "official") -> bytes:
    """One valid variant's bytes."""
    return build(valid_records(base, features, payload))


# ------------------------------------------------------------------ the Python mcap writer


def mcap_writer_variant(base: str, features: frozenset[str], payload: str = "json") -> bytes:
    """The input written by the Python mcap writer with the features it can have (no pad)."""
    from mcap.writer import CompressionType, IndexType, Writer

    inp = make_input(base, payload)
    index = IndexType.NONE
    for feat, it in (("chx", IndexType.CHUNK), ("mx", IndexType.MESSAGE),
                     ("ax", IndexType.ATTACHMENT), ("mdx", IndexType.METADATA)):
        if feat in features:
            index |= it
    buf = io.BytesIO()
    w = Writer(buf, chunk_size=1 << 20, compression=CompressionType.ZSTD, index_types=index,
               repeat_channels="rch" in features, repeat_schemas="rsh" in features,
               use_chunking="ch" in features, use_statistics="st" in features,
               use_summary_offsets="sum" in features)
    w.start("", "")
    sid = 0
    if inp.schema:
        sid = w.register_schema(inp.schema[1], inp.schema[2], inp.schema[3])
    if inp.channel:
        cid = w.register_channel(inp.channel[2], inp.channel[3], sid if inp.schema else 0,
                                 inp.channel[4])
        for seq, log, pub, data in inp.messages:
            w.add_message(cid, log, data, pub, seq)
    if inp.attachment:
        w.add_attachment(1, 2, "myFile", "application/octet-stream", bytes([1, 2, 3]))
    if inp.metadata:
        w.add_metadata("myMetadata", {"foo": "bar"})
    w.finish()
    return buf.getvalue()


# ------------------------------------------------------------------ forbidden structures


def _full(payload: str = "json") -> list[Rec]:
    return valid_records("TenMessages", frozenset({"ch", "chx", "mx", "rch", "rsh", "st",
                                                   "sum"}), payload)


def _at(recs: list[Rec], tag: str) -> int:
    return next(i for i, r in enumerate(recs) if r.tag == tag)


def _retarget_chunk_index(recs: list[Rec], tag: str) -> None:
    """Point the chunk index's chunk offset at the record tagged `tag`."""
    i = _at(recs, "s_chx")
    inner = recs[i].body
    assert callable(inner)

    def body(lay: Layout, f: Any = inner) -> bytes:
        raw = bytearray(f(lay))
        raw[16:24] = u64(lay.start(tag))
        return bytes(raw)
    recs[i] = Rec(CHUNK_INDEX, body, "s_chx")


def forbidden() -> Iterator[tuple[str, bytes, str]]:
    """(name, bytes, words the refusal must contain) of files the format forbids."""
    recs = _full()
    chunk = recs.pop(_at(recs, "chunk"))
    recs.pop(_at(recs, "mindex"))
    recs.insert(_at(recs, "dataend") + 1, chunk)  # the chunk moved into the summary section
    yield "chunk-after-data-end", build(recs), "chunk record at byte"

    recs = _full()
    _retarget_chunk_index(recs, "mindex")
    yield "chunk-index-to-a-message-index", build(recs), "which is not a chunk of the data"

    recs = _full()
    _retarget_chunk_index(recs, "header")
    yield "chunk-index-to-the-header", build(recs), "which is not a chunk of the data"

    recs = _full()
    recs.insert(_at(recs, "s_schema"), Rec(MESSAGE, message_body(1, (0, 1, 1, b"{}"))))
    yield "message-in-summary", build(recs), "message record at byte"

    recs = _full()
    recs[-1] = Rec(FOOTER, lambda lay: struct.pack("<QQI", lay.start("chunk"), 0, 0), "footer")
    yield "summary-start-in-data-section", build(recs), "the footer says the summary starts"

    recs = _full()
    recs.insert(_at(recs, "chunk"), Rec(HEADER, s("") + s("")))
    yield "second-header", build(recs), "a second header record"

    recs = _full()
    recs.insert(_at(recs, "s_schema"), Rec(HEADER, s("") + s("")))
    yield "header-in-summary", build(recs), "a second header record"

    recs = _full()
    mindex = recs.pop(_at(recs, "mindex"))
    recs.insert(_at(recs, "chunk"), mindex)
    yield "message-index-before-its-chunk", build(recs), "does not follow a chunk"

    recs = _full()
    recs.insert(_at(recs, "dataend") + 1, Rec(DATA_END, struct.pack("<I", 0)))
    yield "two-data-ends", build(recs), "a second data-end record"

    for name, copied, where, shift, words in (
            ("summary-not-grouped", "s_schema", "s_chx", 1,
             "in two places of the summary section"),
            ("two-statistics", "s_stats", "s_stats", 1, "two statistics records"),
            ("statistics-in-data-section", "s_stats", "chunk", 0, "before the data-end record"),
            ("record-after-summary-offsets", "s_schema", "footer", 0,
             "after the summary offsets")):
        recs = _full()
        copy = recs[_at(recs, copied)]
        recs.insert(_at(recs, where) + shift, Rec(copy.opcode, copy.body))
        yield name, build(recs), words

    recs = _full()
    i = _at(recs, "so_s_schema")
    recs[i] = Rec(SUMMARY_OFFSET, lambda lay: struct.pack(
        "<BQQ", SCHEMA, lay.start("s_channel"), lay.lengths["s_channel"]), "so_s_schema")
    yield "summary-offset-to-wrong-group", build(recs), "does not begin a group"


    recs = _full()
    i = _at(recs, "footer")
    recs[i] = Rec(FOOTER, lambda lay: struct.pack(
        "<QQI", lay.start("dataend") + lay.lengths["dataend"], lay.start("s_stats"), 0),
        "footer")
    yield "summary-offset-start-wrong", build(recs), "the footer says the summary offsets"

    recs = _full()
    i = _at(recs, "s_chx")
    inner = recs[i].body
    assert callable(inner)

    def wrong_mx(lay: Layout, f: Any = inner) -> bytes:
        raw = bytearray(f(lay))
        raw[38:46] = u64(lay.start("chunk"))  # the one message-index offset, at the chunk
        return bytes(raw)
    recs[i] = Rec(CHUNK_INDEX, wrong_mx, "s_chx")
    yield "message-index-offset-wrong", build(recs), "for the message index of channel 1"

    md = valid_records("OneMetadata", frozenset({"mdx", "st", "sum"}))
    i = _at(md, "s_mdx")
    md[i] = Rec(METADATA_INDEX, lambda lay: u64(lay.start("header")) + u64(11 + 9)
                + s("myMetadata"), "s_mdx")
    yield "metadata-index-wrong", build(md), "which is not a metadata record"

    at = valid_records("OneAttachment", frozenset({"ax"}))
    i = _at(at, "s_ax")
    at[i] = Rec(ATTACHMENT_INDEX, lambda lay: u64(lay.start("dataend")) + u64(13) + u64(2)
                + u64(1) + u64(3) + s("myFile") + s("application/octet-stream"), "s_ax")
    yield "attachment-index-wrong", build(at), "which is not an attachment record"
