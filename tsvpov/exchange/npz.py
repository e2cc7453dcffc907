"""The ``.npz`` of a built groom: every array of :class:`~tsvpov.model.build.Groom`, by name."""

import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from tsvpov.model.build import Groom
from tsvpov.util.arrays import write_arrays
from tsvpov.util.errors import TsvpovError


#: The arrays of a ``.npz``, by name; each is a field of :class:`~tsvpov.model.build.Groom`.
NPZ_ARRAYS = ("stu_initial", "stu", "patch", "points", "shadow", "resolution", "t", "radius", "color", "combed",
              "patch_names", "seed", "length", "tip_color", "tip_blend", "free", "thickness")
#: Arrays older ``.npz`` files may lack; the groom's defaults stand in for them.
NPZ_OPTIONAL = ("length", "tip_color", "tip_blend", "free", "thickness")


def npz_arrays(groom: Groom) -> dict[str, np.ndarray]:
    """The arrays of the ``.npz`` output, by name (documented in docs/outputs.md)."""
    # Groom.__post_init__ has filled in the arrays that may be given as None
    assert groom.length is not None and groom.tip_color is not None
    assert groom.tip_blend is not None and groom.free is not None and groom.thickness is not None
    return {
        "stu_initial": groom.stu_initial,
        "stu": groom.stu,
        "patch": groom.patch,
        "points": groom.points,
        "shadow": groom.shadow,
        "resolution": groom.resolution,
        "t": groom.t,
        "radius": groom.radius,
        "color": groom.color,
        "combed": groom.combed,
        "patch_names": np.array(groom.patch_names, dtype="U32"),
        "seed": np.array(groom.seed, dtype=np.uint64),
        "length": groom.length,
        "tip_color": groom.tip_color,
        "tip_blend": groom.tip_blend,
        "free": groom.free,
        "thickness": groom.thickness,
    }


def read_npz(path: str | os.PathLike[str]) -> Groom:
    """A ``.npz`` written by :func:`write_npz`, back as a :class:`~tsvpov.model.build.Groom`."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as d:
            # Groom's fields by name: arrays, and then a tuple and an int
            arrays: dict[str, Any] = {name: d[name] for name in NPZ_ARRAYS
                                      if name not in NPZ_OPTIONAL or name in d.files}
    except FileNotFoundError:
        raise TsvpovError(f"{path}: no such file.") from None
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as e:
        raise TsvpovError(f"{path}: not a .npz written by `tsvpov build` ({e}); build one with "
                          "`tsvpov build HAIRSTYLE -o FILE.npz`.") from None
    arrays["patch_names"] = tuple(str(n) for n in arrays["patch_names"])
    arrays["seed"] = int(arrays["seed"])
    return Groom(**arrays)


def write_npz(groom: Groom, path: str | os.PathLike[str]) -> None:
    """A NumPy ``.npz`` archive, readable by ``numpy.load``.

    Written by hand rather than with ``numpy.savez``, which stamps each member with the
    current time: a fixed timestamp keeps the bytes identical for identical hair.
    """
    write_arrays(path, npz_arrays(groom))
