"""Compiled text of the step records (numba): MCAP message records of JSON steps, in bulk.

`sbc_cli.logs.writer.SessionLogWriter.write_steps` hands this module the
numbers of many steps; one compiled loop lays out every step's MCAP message
record (the opcode, length, channel, sequence and times header, then the JSON
record) into one byte buffer, with no Python object per step. The bytes are
those of `json.dumps(record, separators=(",", ":"))`, whose text of a float is
`repr`:

- the digits of every float come from a decimal text of the values made
  elsewhere in one call (orjson's shortest round-trip digits, the same as
  repr's; the writer checks that at first use). Where 1e-4 <= |v| < 1e16 and
  for zeros, orjson writes repr's very text, which is copied; elsewhere this
  module reads the number's sign, digits and decimal exponent from the text,
  whatever its notation, and writes them as repr lays them out
  (`_repr_number`): `d.ddde±XX` with at least two exponent digits (orjson
  writes `0.000012345` and `1e-7`); `nan`, `inf` and `-inf` come from the value;
- the text around the moving numbers (the record's head, the literals
  between them, the tail of each run of rows with the same targets) comes
  from the writer, which knows the record's fields.

It knows the MCAP message record's layout and nothing else of the format.
Compiled once per machine and cached beside this file, like
`sbc_cli.scene.kernels`.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

# numba compiles each kernel for the argument types it is called with; these
# annotations are what sbc_cli.logs.writer passes
Bytes = npt.NDArray[np.uint8]
F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

__all__ = ["MESSAGE_HEADER", "step_messages", "number_texts", "record_bound"]

MESSAGE_HEADER = 31  # opcode 1, record length 8, channel 2, sequence 4, log and publish times 8+8
_LONGEST_NUMBER = 25  # "-1.2345678901234567e-308" and a spare

_ZERO, _DOT, _MINUS, _PLUS, _E, _COMMA, _CLOSE = 48, 46, 45, 43, 101, 44, 93


@njit(cache=True)
def _put_uint(out: Bytes, pos: int, value: int, width: int) -> int:
    """`value` as `width` little-endian bytes at out[pos]; the position after them."""
    for k in range(width):
        out[pos + k] = (value >> (8 * k)) & 0xFF
    return pos + width


@njit(cache=True)
def _put_int(out: Bytes, pos: int, value: int) -> int:
    """A decimal integer at out[pos]; the position after it."""
    if value < 0:
        out[pos] = _MINUS
        pos += 1
        value = -value
    digits = 1
    v = value
    while v >= 10:
        v //= 10
        digits += 1
    for k in range(digits - 1, -1, -1):
        out[pos + k] = _ZERO + value % 10
        value //= 10
    return pos + digits


@njit(cache=True)
def _put_nonfinite(out: Bytes, pos: int, value: float) -> int:
    """repr's `nan`, `inf` or `-inf` at out[pos]; the position after it."""
    if value != value:
        out[pos], out[pos + 1], out[pos + 2] = 110, 97, 110  # nan
        return pos + 3
    if value < 0:
        out[pos] = _MINUS
        pos += 1
    out[pos], out[pos + 1], out[pos + 2] = 105, 110, 102  # inf
    return pos + 3


@njit(cache=True)
def _put_exponential(out: Bytes, pos: int, text: Bytes, first: int, last: int, nd: int,
                     decpt: int) -> int:
    """repr's `d.ddde±XX` of the digits text[first:last + 1], worth 0.d1d2... x 10**decpt."""
    k = 0
    for j in range(first, last + 1):
        if text[j] == _DOT:
            continue
        out[pos] = text[j]
        pos += 1
        if k == 0 and nd > 1:
            out[pos] = _DOT
            pos += 1
        k += 1
    e = decpt - 1
    out[pos] = _E
    out[pos + 1] = _MINUS if e < 0 else _PLUS
    pos += 2
    e = -e if e < 0 else e
    if e < 10:
        out[pos] = _ZERO
        pos += 1
    return _put_int(out, pos, e)


@njit(cache=True)
def _put_fixed(out: Bytes, pos: int, text: Bytes, first: int, last: int, nd: int,
               decpt: int) -> int:
    """repr's positional text of the digits text[first:last + 1], worth 0.d1d2... x 10**decpt."""
    if decpt <= 0:
        out[pos], out[pos + 1] = _ZERO, _DOT
        pos += 2
        for _ in range(-decpt):
            out[pos] = _ZERO
            pos += 1
    k = 0
    for j in range(first, last + 1):
        if text[j] == _DOT:
            continue
        if k == decpt and decpt > 0:
            out[pos] = _DOT
            pos += 1
        out[pos] = text[j]
        pos += 1
        k += 1
    if decpt >= nd:
        for _ in range(decpt - nd):
            out[pos] = _ZERO
            pos += 1
        out[pos], out[pos + 1] = _DOT, _ZERO
        pos += 2
    return pos


@njit(cache=True)
def _repr_number(out: Bytes, pos: int, text: Bytes, a: int, b: int, value: float) -> int:
    """repr's text of the number written text[a:b] (any decimal notation) at out[pos].

    The text gives the sign and the shortest round-trip digits; `value`
    decides only whether the number is finite. Returns the position after it.
    """
    if not math.isfinite(value):
        return _put_nonfinite(out, pos, value)
    i = a
    if text[i] == _MINUS:
        out[pos] = _MINUS
        pos += 1
        i += 1
    # the mantissa's digits, where its point is, then the exponent
    j, dot = i, -1
    while j < b and (text[j] == _DOT or _ZERO <= text[j] <= _ZERO + 9):
        if text[j] == _DOT:
            dot = j
        j += 1
    mant_end, exp = j, 0
    if j < b and (text[j] == _E or text[j] == _E - 32):
        j += 1
        sign = 1
        if text[j] == _MINUS or text[j] == _PLUS:
            sign = -1 if text[j] == _MINUS else 1
            j += 1
        while j < b:
            exp = exp * 10 + (text[j] - _ZERO)
            j += 1
        exp *= sign
    int_digits = (dot if dot >= 0 else mant_end) - i
    first, last, lead, k = -1, -1, 0, 0  # char positions of the first, last non-zero digit
    for j in range(i, mant_end):
        if text[j] == _DOT:
            continue
        if text[j] != _ZERO:
            if first < 0:
                first, lead = j, k
            last = j
        k += 1
    if first < 0:  # zero of either sign
        out[pos], out[pos + 1], out[pos + 2] = _ZERO, _DOT, _ZERO
        return pos + 3
    decpt = int_digits + exp - lead  # value = 0.d1d2... x 10**decpt
    nd = 0
    for j in range(first, last + 1):
        if text[j] != _DOT:
            nd += 1
    if decpt <= -4 or decpt > 16:  # repr's exponential form
        return _put_exponential(out, pos, text, first, last, nd, decpt)
    return _put_fixed(out, pos, text, first, last, nd, decpt)


@njit(cache=True, boundscheck=False)
def _put_number(out: Bytes, pos: int, text: Bytes, a: int, value: float) -> tuple[int, int]:
    """The number written at text[a:] (up to ',' or ']') as repr writes it, at out[pos].

    Returns (position after it in out, position of the next number in text).
    Where 1e-4 <= |value| < 1e16, and for zeros, orjson's and repr's text are
    the same and the text is copied; elsewhere it is rewritten by `_repr_number`.
    """
    size = abs(value)
    if (1e-4 <= size < 1e16) or size == 0.0:
        while True:
            c = text[a]
            if c == _COMMA or c == _CLOSE:  # noqa: SIM109 (two compares compile simpler)
                return pos, a + 1
            out[pos] = c
            pos += 1
            a += 1
    b = a
    while text[b] != _COMMA and text[b] != _CLOSE:
        b += 1
    return _repr_number(out, pos, text, a, b, value), b + 1


@njit(cache=True)
def number_texts(text: Bytes, values: F64) -> tuple[Bytes, I64]:
    """repr's text of each value, from a "[a,b,...]" decimal text of them: (bytes, ends)."""
    n = values.shape[0]
    out = np.empty(n * _LONGEST_NUMBER, dtype=np.uint8)
    ends = np.empty(n, dtype=np.int64)
    pos, p = 0, 1
    for k in range(n):
        pos, p = _put_number(out, pos, text, p, values[k])
        ends[k] = pos
    return out[:pos], ends


def record_bound(text_size: int, numbers: int) -> int:
    """Bytes a message record of `step_messages` takes at most, with `text_size` bytes of
    head, literals and tail and `numbers` moving numbers."""
    return MESSAGE_HEADER + text_size + numbers * _LONGEST_NUMBER


@njit(cache=True, boundscheck=False)
def _copy(out: Bytes, pos: int, src: Bytes, a: int, b: int) -> int:
    """src[a:b] at out[pos]; the position after it."""
    for j in range(a, b):
        out[pos] = src[j]
        pos += 1
    return pos


@njit(cache=True, boundscheck=False)
def step_messages(heads: Bytes, head_ends: I64, head_of_row: I64, text: Bytes, moving: F64,
                  lits: Bytes, lit_ends: I64, tails: Bytes, tail_ends: I64, run: I64, stamps: I64,
                  channel: int, seq: int, out: Bytes, ends: I64) -> int:
    """The MCAP message records of n steps into `out`, back to back; returns the bytes used.

    A record is its head, the moving numbers with the literals between them,
    and its run's tail.

    Args:
        heads, head_ends: the records' heads (the text up to the first moving
            number), concatenated, and where each ends.
        head_of_row: each step's head.
        text: "[...]" decimal text of `moving` (n, M), row by row.
        moving: the numbers that change at every step, in field order.
        lits, lit_ends: the M - 1 literals between the moving numbers,
            concatenated, and where each ends.
        tails, tail_ends: each run's text after the last moving number, and
            where each ends.
        run: each step's run.
        stamps: log (and publish) time of each step, ns.
        channel, seq: the messages' channel and the first one's sequence number.
        out: room for n records (`record_bound` each).
        ends: (n,) receives where each record ends in out.
    """
    n, m = moving.shape[0], moving.shape[1]
    pos, p = 0, 1
    for r in range(n):
        start = pos
        h = head_of_row[r]
        pos = _copy(out, pos + MESSAGE_HEADER, heads, head_ends[h - 1] if h > 0 else 0,
                    head_ends[h])
        lit = 0
        for c in range(m):
            if c > 0:
                pos = _copy(out, pos, lits, lit, lit_ends[c - 1])
                lit = lit_ends[c - 1]
            value = moving[r, c]
            size = abs(value)
            if (1e-4 <= size < 1e16) or size == 0.0:  # as `_put_number`, inline
                while True:
                    ch = text[p]
                    if ch == _COMMA or ch == _CLOSE:  # noqa: SIM109
                        break
                    out[pos] = ch
                    pos += 1
                    p += 1
                p += 1
            else:
                pos, p = _put_number(out, pos, text, p, value)
        k = run[r]
        pos = _copy(out, pos, tails, tail_ends[k - 1] if k > 0 else 0, tail_ends[k])
        out[start] = 0x05  # the message opcode
        q = _put_uint(out, start + 1, pos - start - 9, 8)
        q = _put_uint(out, q, channel, 2)
        q = _put_uint(out, q, seq + r, 4)
        q = _put_uint(out, q, stamps[r], 8)
        _put_uint(out, q, stamps[r], 8)
        ends[r] = pos
    return pos
