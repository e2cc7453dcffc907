"""NumPy helpers: ``.npz`` archives, written with the same bytes for the same arrays and read
back from files that may come from anyone (checkpoints) without trusting them, and the
bounds of a cloud of points."""

import io
import math
import os
import struct
import zipfile
from collections.abc import Collection, Mapping

import numpy as np
from numpy.typing import ArrayLike, DTypeLike

from tsvpov.util.errors import shown
from tsvpov.util.files import atomic_output


def bounds(points: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The smallest and largest coordinates of ``points`` (…, 3) : (3,) float64 each.

    A column at a time: NumPy's reduction over the first axis of an (N, 3) array walks it
    three values at a time, several times slower.
    """
    flat = np.asarray(points).reshape(-1, 3)
    lo = np.array([flat[:, c].min() for c in range(3)], dtype=np.float64)
    hi = np.array([flat[:, c].max() for c in range(3)], dtype=np.float64)
    return lo, hi


def write_arrays(path: str | os.PathLike[str], arrays: Mapping[str, ArrayLike]) -> None:
    """A ``.npz`` of ``arrays`` (name → array), the same bytes for the same arrays."""
    with atomic_output(path) as f, zipfile.ZipFile(f, "w", zipfile.ZIP_STORED) as zf:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_STORED
            info.external_attr = 0o644 << 16
            with zf.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asarray(array), allow_pickle=False)


class ArchiveError(ValueError):
    """A ``.npz`` that is not as :func:`write_arrays` writes it; the message says how."""


def stored_arrays(data: bytes, wanted: Mapping[str, tuple[DTypeLike, tuple[int, ...]]], *,
                  allowed: Collection[str]) -> dict[str, np.ndarray]:
    """Arrays of a ``.npz`` in ``data`` (bytes) as :func:`write_arrays` writes it, for a file
    that may come from anyone.

    Every member must be stored, not compressed (nothing is ever inflated, so no zip bomb),
    named ``NAME.npy`` for a NAME in ``allowed``, once, and lie inside ``data``. Of the
    members ``wanted`` (name → (dtype, shape)), each one's declared size and ``.npy`` header
    are checked against its dtype and shape before its bytes are taken; no pickle is read.
    Memory stays within a few times ``len(data)``. Raises :class:`ArchiveError`.
    """
    # Each central directory record starts with this signature, so its count bounds the
    # members before zipfile makes an object for each.
    if data.count(b"PK\x01\x02") > 4 * len(allowed):
        raise ArchiveError("it has more members than tsvpov writes")
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, OSError, EOFError, struct.error):
        raise ArchiveError("it is not a whole zip archive") from None
    members = {}
    for info in zf.infolist():
        name = info.filename.removesuffix(".npy")
        if not info.filename.endswith(".npy") or name not in allowed:
            raise ArchiveError(f"it has a member {shown(info.filename, 40)!r}")
        if name in members:
            raise ArchiveError(f"it has two members {info.filename}")
        if info.compress_type != zipfile.ZIP_STORED or info.flag_bits & 0x1:
            raise ArchiveError(f"its member {info.filename} is compressed or encrypted")
        if info.file_size != info.compress_size or info.header_offset + info.compress_size > len(data):
            raise ArchiveError(f"its member {info.filename} declares {max(info.file_size, info.compress_size):,} "
                               "bytes, more than the file holds")
        members[name] = info
    out = {}
    for name, (dtype, shape) in wanted.items():
        dtype, shape = np.dtype(dtype), tuple(shape)
        if name not in members:
            raise ArchiveError(f"it has no member {name}.npy")
        nbytes = dtype.itemsize * math.prod(shape)
        if members[name].file_size > NPY_HEADER_MAX + nbytes:
            raise ArchiveError(f"its member {name}.npy declares {members[name].file_size:,} bytes, not "
                               f"the {nbytes:,} of its array")
        try:
            raw = zf.read(members[name])  # stored: at most the size checked above; the CRC is checked
            f = io.BytesIO(raw)
            if np.lib.format.read_magic(f) != (1, 0):  # the version write_array writes
                raise ValueError("not a version 1.0 .npy")
            got_shape, fortran, got_dtype = np.lib.format.read_array_header_1_0(f, max_header_size=NPY_HEADER_MAX)
        except (zipfile.BadZipFile, ValueError, OSError, EOFError, SyntaxError, RecursionError) as e:
            raise ArchiveError(f"its member {name}.npy is damaged ({shown(e, 80)})") from None
        if got_dtype != dtype or fortran or got_shape != shape or len(raw) - f.tell() != nbytes:
            raise ArchiveError(f"its member {name}.npy holds {shown(got_dtype, 20)} {got_shape}"
                               f"{' in Fortran order' if fortran else ''}, not {dtype} {shape}")
        out[name] = np.frombuffer(raw, dtype, offset=f.tell()).reshape(shape).copy()
    return out


#: The longest ``.npy`` header read (numpy's own default limit).
NPY_HEADER_MAX = 10_000
