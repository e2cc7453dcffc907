"""Writing built hair: ``.npz`` (all arrays), ``.hair`` (Cem Yuksel's format), ``.obj``, and
USD (:mod:`.usd`: ``.usda``, ``.usdc``, ``.usd``).

Every writer goes through :func:`.files.atomic_output`: the data lands in a temporary file beside
the target, which is renamed into place only once complete, so a failed run never leaves a
partial file. Writers are deterministic: the same groom gives the same bytes.
"""

import io
import math
import struct
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tsvpov import __version__
from tsvpov.util.constants import HAIR_MAX_SEGMENTS
from tsvpov.util.errors import TsvpovError, shown
from tsvpov.util.files import atomic_output
from tsvpov.style.hairstyle import DEFAULT_HEAD_COLOR, DEFAULT_METERS_PER_UNIT
from tsvpov.exchange.usd import FORMATS as USD_FORMATS, write_usd

FORMATS = (".npz", ".hair", ".obj") + USD_FORMATS


def write(groom, path, *, head=None, meters_per_unit=DEFAULT_METERS_PER_UNIT, head_color=DEFAULT_HEAD_COLOR):
    """Write ``groom`` in the format named by ``path``'s extension.

    ``head`` (a Mesh or None), its colour and ``meters_per_unit`` go into USD, which has room
    for them.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise TsvpovError(f"{path}: unknown output format {path.suffix!r}; use one of {', '.join(FORMATS)}.")
    if not path.parent.is_dir():
        raise TsvpovError(f"{path}: the folder {path.parent} does not exist; create it first.")
    if suffix in USD_FORMATS:
        write_usd(groom, path, head=head, meters_per_unit=meters_per_unit, head_color=head_color)
    else:
        {".npz": write_npz, ".hair": write_hair, ".obj": write_obj}[suffix](groom, path)


# --- .npz ---------------------------------------------------------------------------------

#: The arrays of a ``.npz``, by name; each is a field of :class:`~tsvpov.model.build.Groom`.
NPZ_ARRAYS = ("stu_initial", "stu", "patch", "points", "shadow", "resolution", "t", "radius", "color", "combed",
              "patch_names", "seed", "length", "tip_color", "tip_blend", "free")
#: Arrays older ``.npz`` files may lack; the groom's defaults stand in for them.
NPZ_OPTIONAL = ("length", "tip_color", "tip_blend", "free")


def npz_arrays(groom):
    """The arrays of the ``.npz`` output, by name (documented in the README)."""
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
    }


def read_npz(path):
    """A ``.npz`` written by :func:`write_npz`, back as a :class:`~tsvpov.model.build.Groom`."""
    from tsvpov.model.build import Groom

    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as d:
            arrays = {name: d[name] for name in NPZ_ARRAYS if name not in NPZ_OPTIONAL or name in d.files}
    except FileNotFoundError:
        raise TsvpovError(f"{path}: no such file.") from None
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as e:
        raise TsvpovError(f"{path}: not a .npz written by `tsvpov build` ({e}); build one with "
                          "`tsvpov build HAIRSTYLE -o FILE.npz`.") from None
    arrays["patch_names"] = tuple(str(n) for n in arrays["patch_names"])
    arrays["seed"] = int(arrays["seed"])
    return Groom(**arrays)


def write_npz(groom, path):
    """A NumPy ``.npz`` archive, readable by ``numpy.load``.

    Written by hand rather than with ``numpy.savez``, which stamps each member with the
    current time: a fixed timestamp keeps the bytes identical for identical hair.
    """
    write_arrays(path, npz_arrays(groom))


def write_arrays(path, arrays):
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


def stored_arrays(data, wanted, *, allowed):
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


# --- .hair (Cem Yuksel) ---------------------------------------------------------------------
# 128-byte little-endian header: "HAIR", strand count, point count, flags, default segment
# count, default thickness, default transparency, default colour (3 floats), 88 bytes of
# free text; then, in this order and as the flags say, the segments (uint16 per strand),
# points (3 float32 per point), thickness, transparency (float32 per point) and colours
# (3 float32 per point).

_HAIR_HEADER = struct.Struct("<4sIIIIff3f88s")
HAIR_SEGMENTS, HAIR_POINTS, HAIR_THICKNESS, HAIR_TRANSPARENCY, HAIR_COLOR = (1 << i for i in range(5))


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

    segments: np.ndarray
    points: np.ndarray
    thickness: np.ndarray
    transparency: np.ndarray
    color: np.ndarray
    defaults: dict
    info: str

    def strands(self):
        """Points split per strand: a list of (segments + 1, 3) arrays."""
        ends = np.cumsum(self.segments.astype(np.int64) + 1)
        return np.split(self.points, ends[:-1])


def write_hair(groom, path):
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
    thickness = np.broadcast_to(2.0 * groom.radius, (n, K))
    color = groom.base_colors() * groom.shadow[..., None]
    with atomic_output(path) as f:
        f.write(header)
        for array in (groom.points, thickness, color):
            f.write(np.ascontiguousarray(array, dtype="<f4").tobytes())


def read_hair(path):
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
    defaults = dict(segments=d_seg, thickness=d_thick, transparency=d_transp, color=(r, g, b))
    return HairFile(segments, points, thickness, transparency, color, defaults,
                    info.rstrip(b"\0").decode("utf-8", "replace"))


# --- .obj -----------------------------------------------------------------------------------

def write_obj(groom, path):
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
