"""Wavefront ``.obj`` polylines of a built groom."""

import os

import numpy as np

from tsvpov import __version__
from tsvpov.model.build import Groom
from tsvpov.util.files import atomic_output


def write_obj(groom: Groom, path: str | os.PathLike[str]) -> None:
    """Wavefront OBJ lines: ``v`` per sample, and one two-point ``l`` per segment, root to tip.

    Segments, not one ``l`` through all of a strand's samples: Blender's importer (3.4, the
    one Debian ships) keeps only the first segment of a longer ``l``; every reader that
    takes ``l`` at all takes two points. The segments share the samples, so a strand comes
    in as one connected chain of edges. Each patch is a group named after it. (trimesh
    reads no ``l`` at all.)
    """
    n, K, _ = groom.points.shape
    segment = np.arange(K - 1)
    with atomic_output(path, "w") as f:
        f.write(f"# tsvpov {__version__}: {n} strands of {K} points, seed {groom.seed}\n")
        np.savetxt(f, groom.points.reshape(-1, 3), fmt="v %.6f %.6f %.6f")
        for p, name in enumerate(groom.patch_names):
            rows = np.flatnonzero(groom.patch == p)
            if rows.size == 0:
                continue
            f.write(f"g {name}\n")
            start = (rows[:, None] * K + segment[None, :] + 1).ravel()  # OBJ counts from 1
            np.savetxt(f, np.column_stack([start, start + 1]), fmt="l %d %d")
