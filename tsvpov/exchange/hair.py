"""Cem Yuksel's binary ``.hair`` format, written (:mod:`tsvpov.style.guides` reads it, as guide curves)."""

import os

import numpy as np

from tsvpov import __version__
from tsvpov.model.build import Groom
from tsvpov.style.guides import HAIR_COLOR, HAIR_HEADER, HAIR_POINTS, HAIR_THICKNESS
from tsvpov.util.constants import HAIR_MAX_SEGMENTS
from tsvpov.util.errors import TsvpovError
from tsvpov.util.files import atomic_output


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
    header = HAIR_HEADER.pack(
        b"HAIR", n, n * K, flags, K - 1, float(2 * groom.radius[0]), 0.0,
        *(float(c) for c in groom.color[0]) if n else (0.0, 0.0, 0.0), info,
    )
    thickness = 2.0 * groom.radii()
    color = groom.base_colors() * groom.shadow[..., None]
    with atomic_output(path) as f:
        f.write(header)
        for array in (groom.points, thickness, color):
            f.write(np.ascontiguousarray(array, dtype="<f4").tobytes())
