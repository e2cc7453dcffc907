"""Cem Yuksel's binary ``.hair`` format, written and read."""

import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

from tsvpov import __version__
from tsvpov.model.build import Groom
from tsvpov.util.constants import HAIR_MAX_SEGMENTS
from tsvpov.util.errors import TsvpovError
from tsvpov.util.files import atomic_output

# 128-byte little-endian header: "HAIR", strand count, point count, flags, default segment
# count, default thickness, default transparency, default colour (3 floats), 88 bytes of
# free text; then, in this order and as the flags say, the segments (uint16 per strand),
# points (3 float32 per point), thickness, transparency (float32 per point) and colours
# (3 float32 per point).

_HAIR_HEADER = struct.Struct("<4sIIIIff3f88s")
HAIR_SEGMENTS, HAIR_POINTS, HAIR_THICKNESS, HAIR_TRANSPARENCY, HAIR_COLOR = (1 << i for i in range(5))


class HairDefaults(TypedDict):
    """A ``.hair`` header's defaults, for what the file gives no array of."""

    segments: int
    thickness: float
    transparency: float
    color: tuple[float, float, float]


@dataclass(frozen=True)
class HairFile:
    """Contents of a ``.hair`` file; arrays are ``None`` where the file uses defaults.

    Attributes
    ----------
    segments : (n_strands,) uint16
    points : (n_points, 3) float32
    thickness, transparency : (n_points,) float32 or None
    color : (n_points, 3) float32 or None
    defaults : dict
        ``segments``, ``thickness``, ``transparency``, ``color`` from the header.
    info : str
    """

    segments: NDArray[np.uint16]
    points: NDArray[np.float32] | None
    thickness: NDArray[np.float32] | None
    transparency: NDArray[np.float32] | None
    color: NDArray[np.float32] | None
    defaults: HairDefaults
    info: str

    def strands(self) -> list[NDArray[np.float32]]:
        """Points split per strand: a list of (segments + 1, 3) arrays."""
        ends = np.cumsum(self.segments.astype(np.int64) + 1)
        # points is None only in a file without them (no HAIR_POINTS flag), which has no strands to split
        return np.split(self.points, ends[:-1])  # type: ignore[arg-type]


def write_hair(groom: Groom, path: str | os.PathLike[str]) -> None:
    """Cem Yuksel's binary HAIR format.

    Thickness is the strand diameter (twice the radius); the colour is the base colour
    (root to tip) darkened by the TSV shadow, so viewers that show it see the §4.2 shadow.
    """
    n, K, _ = groom.points.shape
    if K - 1 > HAIR_MAX_SEGMENTS:
        raise TsvpovError(
            f"{path}: strands of {K - 1} segments do not fit the .hair format's limit of "
            f"{HAIR_MAX_SEGMENTS}; lower strands.samples_per_segment."
        )
    flags = HAIR_POINTS | HAIR_THICKNESS | HAIR_COLOR
    info = f"tsvpov {__version__}: thin shell volume hair".encode()
    header = _HAIR_HEADER.pack(
        b"HAIR", n, n * K, flags, K - 1, float(2 * groom.radius[0]), 0.0,
        *(float(c) for c in groom.color[0]) if n else (0.0, 0.0, 0.0), info,
    )
    thickness = 2.0 * groom.radii()
    color = groom.base_colors() * groom.shadow[..., None]
    with atomic_output(path) as f:
        f.write(header)
        for array in (groom.points, thickness, color):
            f.write(np.ascontiguousarray(array, dtype="<f4").tobytes())


def read_hair(path: str | os.PathLike[str]) -> HairFile:
    """Read a ``.hair`` file written by tsvpov or any other tool."""
    data = Path(path).read_bytes()
    if len(data) < _HAIR_HEADER.size or data[:4] != b"HAIR":
        raise TsvpovError(f"{path}: not a HAIR file (no 'HAIR' header).")
    magic, n, n_points, flags, d_seg, d_thick, d_transp, r, g, b, info = _HAIR_HEADER.unpack_from(data)
    offset = _HAIR_HEADER.size

    def take(dtype, count):
        nonlocal offset
        size = np.dtype(dtype).itemsize * count
        if offset + size > len(data):
            raise TsvpovError(f"{path}: the file is truncated.")
        out = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
        offset += size
        return out

    segments = take("<u2", n) if flags & HAIR_SEGMENTS else np.full(n, d_seg, dtype=np.uint16)
    points = take("<f4", 3 * n_points).reshape(-1, 3) if flags & HAIR_POINTS else None
    thickness = take("<f4", n_points) if flags & HAIR_THICKNESS else None
    transparency = take("<f4", n_points) if flags & HAIR_TRANSPARENCY else None
    color = take("<f4", 3 * n_points).reshape(-1, 3) if flags & HAIR_COLOR else None
    if int(segments.astype(np.int64).sum()) + n != n_points:
        raise TsvpovError(f"{path}: segment counts do not add up to the {n_points} points.")
    defaults: HairDefaults = dict(segments=d_seg, thickness=d_thick, transparency=d_transp, color=(r, g, b))
    return HairFile(segments, points, thickness, transparency, color, defaults,
                    info.rstrip(b"\0").decode("utf-8", "replace"))
