"""Scene text in fixed-width lines, formatted with numpy instead of one number at a time.

A 100,000-strand groom is tens of millions of numbers; Python's ``%`` formatting spends
about 0.2 µs on each. Here every kind of line has a :class:`Layout` — literal text with
number fields of a fixed width (``sign``, zero-padded integer digits, point, decimals) —
so a block of lines is a ``(lines, width)`` byte matrix filled a column at a time, and
lines of different layouts are put in order by :func:`assemble`. POV-Ray reads ``" 0.25"``
and ``"-0.25"`` as it reads ``0.25`` and ``-0.25``.
"""

from collections.abc import Iterable
from typing import cast

import numpy as np
from numpy.typing import ArrayLike

_DIGIT = np.frombuffer(b"0123456789", dtype=np.uint8)


def integer_digits(values: ArrayLike, decimals: int) -> int:
    """How many integer digits :func:`fixed` needs for every value of ``values`` : int >= 1."""
    top = float(np.max(np.abs(values))) if np.size(values) else 0.0
    if not np.isfinite(top):
        raise ValueError("cannot write a non-finite number into a scene")
    return max(1, len(str(int(round(top * 10 ** decimals)) // 10 ** decimals)))


def fixed(values: ArrayLike, digits: int, decimals: int) -> np.ndarray:
    """Numbers as fixed-width text : (N, 1 + digits + 1 + decimals) uint8.

    A space or ``-``, ``digits`` integer digits (zero-padded), a point and ``decimals``
    decimals, rounded half to even. ``values`` must fit (:func:`integer_digits`).
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    scaled = np.rint(np.abs(v) * 10.0 ** decimals).astype(np.int64)
    width = 1 + digits + 1 + decimals
    out = np.empty((v.size, width), dtype=np.uint8)
    out[:, 0] = np.where((v < 0) & (scaled > 0), ord("-"), ord(" "))
    out[:, 1 + digits] = ord(".")
    columns = [*range(width - 1, 1 + digits, -1), *range(digits, 0, -1)]  # least significant first
    rest = scaled
    while len(columns) >= 2:  # two digits at a time
        rest, pair = np.divmod(rest, 100)
        lo, hi = columns[0], columns[1]
        out[:, lo] = _DIGIT[pair % 10]
        out[:, hi] = _DIGIT[pair // 10]
        columns = columns[2:]
    if columns:
        rest, digit = np.divmod(rest, 10)
        out[:, columns[0]] = _DIGIT[digit]
    if np.any(rest):
        raise ValueError(f"a number does not fit in {digits} integer digits")
    return out


#: Every line is padded with spaces to a multiple of this many bytes, so that
#: :func:`assemble` moves whole words.
ALIGN = 8


class Layout:
    """One kind of line: literal text and number fields, each field ``(digits, decimals)``.

    ``Layout("<", (1, 5), ",", (1, 5), ">\\n")`` writes lines like ``< 0.12000,-1.50000>``
    and padding to a multiple of :data:`ALIGN` bytes (spaces before a final newline).
    """

    def __init__(self, *parts: str | tuple[int, int], align: bool = True) -> None:
        self.fields: list[tuple[int, int, int]] = []  # (column, digits, decimals)
        row = bytearray()
        for part in parts:
            if isinstance(part, str):
                row += part.encode("ascii")
            else:
                digits, decimals = part
                self.fields.append((len(row), digits, decimals))
                row += b" " * (1 + digits + 1 + decimals)
        pad = b" " * (-len(row) % ALIGN if align else 0)
        row = row[:-1] + pad + b"\n" if row.endswith(b"\n") else row + pad
        self.row = np.frombuffer(bytes(row), dtype=np.uint8)

    @property
    def width(self) -> int:
        return self.row.size

    def fill(self, values: ArrayLike | None = None, count: int | None = None) -> np.ndarray:
        """Lines with ``values`` (N, fields) in the fields, or ``count`` copies of a line
        without fields : (N, width) uint8."""
        if not self.fields:
            return np.broadcast_to(self.row, (cast(int, count), self.width))  # given without fields
        values = np.asarray(values, dtype=np.float64).reshape(-1, len(self.fields))
        out = np.broadcast_to(self.row, (len(values), self.width)).copy()
        for f, (column, digits, decimals) in enumerate(self.fields):
            out[:, column:column + 1 + digits + 1 + decimals] = fixed(values[:, f], digits, decimals)
        return out


def assemble(blocks: Iterable[tuple[np.ndarray, np.ndarray]]) -> bytes:
    """The lines of several blocks, in the order of their keys : bytes.

    Parameters
    ----------
    blocks : sequence of (lines, keys)
        ``lines`` (N, width) uint8 from :meth:`Layout.fill`; ``keys`` (N,) int64, unique
        over all blocks: each line's place in the text.
    """
    blocks = [(lines, np.asarray(keys, dtype=np.int64)) for lines, keys in blocks if len(lines)]
    if not blocks:
        return b""
    keys = np.concatenate([k for _, k in blocks])
    words = np.concatenate([np.full(len(k), lines.shape[1] // ALIGN, dtype=np.int64) for lines, k in blocks])
    order = np.argsort(keys, kind="stable")
    start = np.empty(len(keys), dtype=np.int64)
    start[order] = np.cumsum(words[order]) - words[order]
    out = np.empty(int(words.sum()), dtype=np.uint64)
    first = 0
    for lines, k in blocks:
        at = start[first:first + len(k)]
        w = lines.shape[1] // ALIGN
        out[at[:, None] + np.arange(w)] = np.ascontiguousarray(lines).view(np.uint64).reshape(len(k), w)
        first += len(k)
    return out.tobytes()
