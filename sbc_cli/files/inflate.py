"""Decompression with a cap, enforced while inflating: zstd, lz4 and bz2.

A compressed chunk, message or file of a recording can claim or hold far
more than it is worth (a 13 KB bz2 chunk that inflates to 3 GB). Every
decompression of a reader goes through here: `inflate(data, codec, limit,
key)` stops as soon as the output passes `limit` bytes (the config key
`key`), so no more than about the limit is ever allocated; `expected`
checks a size the container declares (a ROS 1 or MCAP chunk's uncompressed
size). `inflate_file(src, dst, ...)` streams a compressed file into an open
file the same way (rosbag2's per-file compression), never holding more than
one block in memory. Every failure is an `InflateError` whose text names
the limit and its key, or what is corrupt. This module knows nothing of
recordings.
"""

from __future__ import annotations

import bz2
import sys
from typing import IO, Any

__all__ = ["CODECS", "InflateError", "MessageInflater", "inflate", "inflate_file"]

CODECS = ("zstd", "lz4", "bz2")
"""The compressions sbc inflates (MCAP chunks, ROS 1 chunks, rosbag2 messages and files)."""

_BLOCK = 1 << 20


class InflateError(ValueError):
    """Decompression refused or failed; the message is the problem."""


def _over(limit: int, key: str) -> InflateError:
    return InflateError(f"inflates to more than the {limit} bytes sbc decompresses ({key}): "
                        "a decompression bomb or a damaged size")


def _decompressor(codec: str) -> Any:
    """A fresh streaming decompressor (`decompress(data, max_length)`, `eof`, `needs_input`,
    `unused_data`: the interface bz2, lz4.frame and zstd share)."""
    if codec == "bz2":
        return bz2.BZ2Decompressor()
    if codec == "lz4":
        import lz4.frame

        return lz4.frame.LZ4FrameDecompressor()
    if codec == "zstd":
        if sys.version_info >= (3, 14):
            from compression import zstd
        else:
            from backports import zstd
        return zstd.ZstdDecompressor()
    raise InflateError(f"unknown compression {codec[:40]!r} (sbc inflates {', '.join(CODECS)})")


class _Stream:
    """Concatenated frames (streams) of one codec, inflated a bounded block at a time."""

    def __init__(self, codec: str):
        self.codec, self.dec = codec, _decompressor(codec)

    def feed(self, data: bytes, n: int) -> bytes:
        """Up to `n` bytes of output from `data` (b"" continues with what is buffered)."""
        if self.dec.eof:
            rest = (self.dec.unused_data or b"") + data
            if not rest:
                return b""
            self.dec = _decompressor(self.codec)  # the next frame or stream
            data = rest
        out: bytes = self.dec.decompress(data, max_length=n)
        return out

    def starved(self) -> bool:
        """True when the input ended inside a frame (truncated)."""
        return not self.dec.eof and self.dec.needs_input


def inflate(data: bytes, codec: str, limit: int, key: str,
            expected: int | None = None) -> bytes:
    """`data` decompressed, at most `limit` bytes (and exactly `expected` when given)."""
    if expected is not None and expected > limit:
        raise InflateError(f"claims {expected} bytes uncompressed, more than the {limit} sbc "
                           f"decompresses ({key}): a damaged size or a decompression bomb")
    parts: list[bytes] = []
    total = 0
    cap = limit if expected is None else expected
    try:
        stream = _Stream(codec)
        block = stream.feed(data, cap + 1 if expected is not None else _first(data, codec, cap))
        while block:
            parts.append(block)
            total += len(block)
            if total > cap:
                raise _over(limit, key) if expected is None else InflateError(
                    f"decompresses to more than the {expected} bytes it claims")
            block = stream.feed(b"", min(cap + 1 - total, _BLOCK))
        if stream.starved():
            raise InflateError(f"{codec} data ends inside a frame (truncated or damaged)")
    except InflateError:
        raise
    except Exception as e:  # zstd, lz4 and bz2 raise their own types for bad data
        raise InflateError(f"corrupt {codec} data ({_words(e)})") from None
    if expected is not None and total != expected:
        raise InflateError(f"decompresses to {total} bytes, not the {expected} it claims")
    return parts[0] if len(parts) == 1 else b"".join(parts)


def _first(data: bytes, codec: str, limit: int) -> int:
    """How much to ask for first: a zstd frame's declared size where it is within the limit."""
    if codec == "zstd":
        import zstandard

        try:
            declared = zstandard.frame_content_size(data)
        except zstandard.ZstdError:
            declared = -1
        if 0 <= declared <= limit:
            return int(declared) + 1
    return min(limit + 1, _BLOCK)


class MessageInflater:
    """Messages compressed one by one (rosbag2's per-message compression): each inflated
    within `per_message` bytes (the key `message_key`), all of one file within `per_file`
    (`file_key`), so a file of many small bombs is stopped as one large one is."""

    def __init__(self, codec: str, per_message: int, message_key: str, per_file: int,
                 file_key: str):
        self.codec, self.per_message, self.message_key = codec, per_message, message_key
        self.per_file, self.file_key = per_file, file_key
        self.total = 0

    def __call__(self, data: bytes) -> bytes:
        out = inflate(data, self.codec, self.per_message, self.message_key)
        self.total += len(out)
        if self.total > self.per_file:
            raise InflateError(f"the messages inflate to more than the {self.per_file} bytes "
                               f"sbc decompresses from one recording ({self.file_key})")
        return out


def inflate_file(src: IO[bytes], dst: IO[bytes], codec: str, limit: int, key: str,
                 magic: bytes = b"", what: str = "") -> int:
    """Decompress the file `src` into `dst`, at most `limit` bytes; the bytes written.

    `magic`: the bytes the inflated file must start with (`what` it then is), checked as
    soon as they are out, so a bomb of anything else stops at its first block.
    """
    total = 0
    head = b""
    try:
        stream = _Stream(codec)
        while chunk := src.read(_BLOCK):
            block = stream.feed(chunk, _BLOCK)
            while block:
                total += len(block)
                if total > limit:
                    raise _over(limit, key)
                if len(head) < len(magic):
                    head += block[:len(magic) - len(head)]
                    if not magic.startswith(head):
                        raise InflateError(f"does not inflate to {what or 'what it names'} "
                                           "(its first bytes are not one's)")
                dst.write(block)
                block = stream.feed(b"", _BLOCK)
        if stream.starved():
            raise InflateError(f"{codec} data ends inside a frame (truncated or damaged)")
    except (InflateError, OSError):
        raise
    except Exception as e:
        raise InflateError(f"corrupt {codec} data ({_words(e)})") from None
    return total


def _words(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return text[:200] if text else type(e).__name__
