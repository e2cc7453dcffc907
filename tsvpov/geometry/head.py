"""The head the hair grows on: a mesh file read with trimesh, or the bundled default."""

import hashlib
import os
import threading
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.util.constants import MAX_COORDINATE, MAX_HEAD_BYTES, MAX_HEAD_FACES
from tsvpov.util.errors import HairstyleError, TsvpovError, shown
from tsvpov.util.extras import MissingExtra, require

if TYPE_CHECKING:  # for annotations only: the poses a Mesh keeps
    from tsvpov.geometry.pose import Pose

_Kept = TypeVar("_Kept")


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh: ``vertices`` (v, 3) float64, ``normals`` (v, 3), ``faces`` (f, 3) int64.

    ``rest``: for a posed mesh, ``(mesh, poses)``, the mesh it was posed from and the poses
    in order, so that :func:`inside` can take points back to it and use its :attr:`sides`.
    """

    vertices: NDArray[np.float64]
    normals: NDArray[np.float64]
    faces: NDArray[np.int64]
    rest: "tuple[Mesh, tuple[Pose, ...]] | None" = None

    def posed(self, pose: "Pose") -> "Mesh":
        """The mesh moved by a :class:`~tsvpov.geometry.pose.Pose`."""
        base, poses = self.rest or (self, ())
        return Mesh(pose.points(self.vertices), pose.vectors(self.normals), self.faces, rest=(base, poses + (pose,)))

    @property
    def sides(self) -> "Sides":
        """The :class:`Sides` of this mesh, made on first use and kept for meshes of the
        same vertices and faces (an animation's frames pose one head many times)."""
        return _kept(self, Sides)

    @property
    def buckets(self) -> "_Buckets":
        """The :class:`_Buckets` of this mesh's triangles, kept as :attr:`sides` is."""
        return _kept(self, _Buckets)


def _kept(mesh: Mesh, make: Callable[[Mesh], _Kept]) -> _Kept:
    """``make(mesh)``, or the one made before for a mesh of the same vertices and faces.

    The digest is kept on the mesh too (its arrays are not changed after it is made), so
    that a simulation asking once a substep does not hash the head each time.
    """
    digest = mesh.__dict__.get("_digest")
    if digest is None:
        digest = hashlib.blake2b(mesh.vertices.tobytes() + mesh.faces.tobytes(), digest_size=16).digest()
        object.__setattr__(mesh, "_digest", digest)
    key = (make.__name__, digest)
    with _SIDES_LOCK:
        found = _SIDES.get(key)
    if found is None:
        found = make(mesh)
        with _SIDES_LOCK:
            _SIDES[key] = found
            while len(_SIDES) > _SIDES_KEPT:
                _SIDES.pop(next(iter(_SIDES)))
    return found


#: The :class:`Sides` and :class:`_Buckets` of the last few meshes, by a digest of their
#: vertices and faces.
_SIDES: dict[tuple[str, bytes], Any] = {}  # a Sides or a _Buckets, as the key's name says
_SIDES_KEPT = 8
_SIDES_LOCK = threading.Lock()


def head_mesh(setting: str | os.PathLike[str] | None, *, source: str = "<hairstyle>") -> Mesh | None:
    """The head a hairstyle's ``render.head`` names: None (no head), "default" (the bust
    below) or a mesh file's path : Mesh or None.

    A mesh file that cannot be read is bad input: :class:`HairstyleError` naming the
    hairstyle ``source`` and its key ``render.head``.
    """
    if setting is None:
        return None
    if setting == "default":
        return default_head()
    try:
        return load_head(setting)
    except MissingExtra:
        raise
    except TsvpovError as e:
        raise HairstyleError(source, "render.head", f"{e} Give a valid mesh file, \"default\" or \"none\".") from None


def default_head() -> Mesh:
    """A plain bust matching the bundled hairstyles: head of radius about 1 at the origin
    (slightly narrower than deep), neck and shoulders, face towards +z. Made here, with
    NumPy alone, rather than shipped: it costs no file, no licence and no dependency.

    The skull is an icosphere (4 subdivisions) scaled to half-axes 0.9, 0.99, 0.96; the
    neck a cylinder of radius 0.42 and length 1.3 (48 sides) along y, centred at
    (0, -1.2, -0.05); the shoulders an icosphere (3 subdivisions) of half-axes 1.45, 0.42,
    0.7 centred at (0, -1.95, -0.05). The three overlap: a closed, outward-facing mesh each.
    """
    parts = [
        _icosphere(4) * [0.9, 0.99, 0.96],
        _cylinder(0.42, 1.3, 48) + [0.0, -1.2, -0.05],
        _icosphere(3) * [1.45, 0.42, 0.7] + [0.0, -1.95, -0.05],
    ]
    # mypy knows no attributes of functions: the faces are kept on them (see _icosphere)
    part_faces = [_icosphere.faces[4], _cylinder.faces[48], _icosphere.faces[3]]  # type: ignore[attr-defined]
    offset = np.cumsum([0] + [len(v) for v in parts[:-1]])
    vertices = np.concatenate(parts)
    faces = np.concatenate([f + o for f, o in zip(part_faces, offset)])
    return Mesh(vertices, vertex_normals(vertices, faces), faces)


def _icosphere(subdivisions):
    """Vertices of a unit icosphere; its faces are left in ``_icosphere.faces``."""
    phi = (1.0 + 5.0 ** 0.5) / 2.0
    v = np.array([[-1, phi, 0], [1, phi, 0], [-1, -phi, 0], [1, -phi, 0], [0, -1, phi], [0, 1, phi],
                  [0, -1, -phi], [0, 1, -phi], [phi, 0, -1], [phi, 0, 1], [-phi, 0, -1], [-phi, 0, 1]],
                 dtype=np.float64)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(subdivisions):
        # split every edge once: midpoints shared by the two faces of an edge
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mid = v[unique[:, 0]] + v[unique[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = inverse.reshape(3, -1) + len(v)  # midpoints of edges 01, 12, 20 of each face
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        f = np.concatenate([np.stack([a, m[0], m[2]], 1), np.stack([b, m[1], m[0]], 1),
                            np.stack([c, m[2], m[1]], 1), np.stack([m[0], m[1], m[2]], 1)])
        v = np.concatenate([v, mid])
    _icosphere.faces[subdivisions] = f
    return v


_icosphere.faces = {}  # type: ignore[attr-defined]  # a function's attribute, which mypy does not know


def _cylinder(radius, height, sections):
    """Vertices of a closed cylinder along y centred at the origin; faces in ``_cylinder.faces``."""
    angle = 2.0 * np.pi * np.arange(sections) / sections
    ring = np.stack([radius * np.cos(angle), np.zeros(sections), radius * np.sin(angle)], axis=1)
    top, bottom = ring + [0.0, height / 2, 0.0], ring - [0.0, height / 2, 0.0]
    v = np.concatenate([top, bottom, [[0.0, height / 2, 0.0], [0.0, -height / 2, 0.0]]])
    i = np.arange(sections)
    j = (i + 1) % sections
    ct, cb = 2 * sections, 2 * sections + 1
    side = np.concatenate([np.stack([i, j, sections + i], 1), np.stack([j, sections + j, sections + i], 1)])
    caps = np.concatenate([np.stack([np.full(sections, ct), j, i], 1),
                           np.stack([np.full(sections, cb), sections + i, sections + j], 1)])
    _cylinder.faces[sections] = np.concatenate([side, caps])
    return v


_cylinder.faces = {}  # type: ignore[attr-defined]  # a function's attribute, which mypy does not know


def load_head(path: str | os.PathLike[str]) -> Mesh:
    """Read a mesh file (OBJ, PLY, STL, GLB); a clear error when it cannot be read.

    The file may come from a stranger: it must be a regular file of at most
    :data:`~tsvpov.util.constants.MAX_HEAD_BYTES`, with at most ``MAX_HEAD_FACES`` triangles and
    finite vertices within ``MAX_COORDINATE`` of the origin.
    """
    trimesh = require("trimesh")
    path = Path(path)
    if not path.is_file():
        raise TsvpovError(f"{path}: the head mesh is not a regular file.")
    if path.stat().st_size > MAX_HEAD_BYTES:
        raise TsvpovError(f"{path}: the head mesh is {path.stat().st_size:,} bytes, more than the "
                          f"{MAX_HEAD_BYTES:,} tsvpov reads; simplify it.")
    try:
        # trimesh's readers warn (RuntimeWarning of a cast) on the way to their errors
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            mesh = trimesh.load(str(path), force="mesh")
            # trimesh's processing drops the triangles of vertices that are not finite; read
            # as written, they are refused below rather than leaving a mesh with holes
            raw = trimesh.load(str(path), force="mesh", process=False)
    except BaseException as e:  # trimesh raises anything for bad files, even assertions
        if isinstance(e, (KeyboardInterrupt, SystemExit, MemoryError)):
            raise
        raise _unreadable(path, e) from None
    faces = getattr(mesh, "faces", None)
    if faces is None or len(faces) == 0:
        raise TsvpovError(f"{path}: the head mesh has no triangles.")
    if len(faces) > MAX_HEAD_FACES:
        raise TsvpovError(f"{path}: the head mesh has {len(faces):,} triangles, more than the {MAX_HEAD_FACES:,} "
                          "tsvpov renders; simplify it.")
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    written = np.asarray(getattr(raw, "vertices", vertices), dtype=np.float64)
    if not (np.all(np.isfinite(vertices)) and np.all(np.isfinite(written))) or np.abs(vertices).max() > MAX_COORDINATE:
        raise TsvpovError(f"{path}: the head mesh has vertices that are not finite or lie farther than "
                          f"{MAX_COORDINATE:g} from the origin.")
    faces = np.asarray(faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= len(vertices):
        raise TsvpovError(f"{path}: the head mesh's faces do not index its vertices.")
    return _mesh(mesh)


def write_obj(mesh: Mesh, f: BinaryIO) -> None:
    """``mesh`` as a Wavefront OBJ (vertices and triangles) into the binary file ``f``."""
    f.write(b"# written by tsvpov\n")
    np.savetxt(f, mesh.vertices, fmt="v %.9g %.9g %.9g")
    np.savetxt(f, mesh.faces + 1, fmt="f %d %d %d")


#: The mesh formats, as messages name them.
_FORMAT_NAMES = {".obj": "Wavefront OBJ", ".ply": "PLY", ".stl": "STL", ".glb": "glTF binary (.glb)"}


def _unreadable(path, error):
    """The one line for a mesh file trimesh fails on : TsvpovError. Its exception names
    trimesh's internals (a missing optional module, a bare AssertionError, a KeyError of a
    property), not what is wrong with the file, so only a plain ValueError's words are kept."""
    kind = _FORMAT_NAMES.get(path.suffix.lower(), "mesh")
    text = str(error).strip().rstrip("!.")
    if isinstance(error, ImportError):  # trimesh guesses the encoding of text that is not UTF-8
        why = "its text is not UTF-8, or it is binary data that is not such a mesh"
    elif type(error) in (ValueError, NotImplementedError) and text and not text.startswith(
            ("invalid literal", "could not convert")):
        why = shown(text, 120)
    else:
        why = "it is damaged, truncated or of another format"
    return TsvpovError(f"{shown(path, 300)}: cannot read the head mesh: it is not a valid {kind} file ({why}).")


def _mesh(mesh):
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    return Mesh(vertices, vertex_normals(vertices, faces), faces)


def vertex_normals(vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """Area-weighted vertex normals (trimesh's own want SciPy, which we do not need)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    face = np.cross(b - a, c - a)  # length is twice the area: the weight
    normals = np.zeros_like(vertices)
    for i in range(3):
        np.add.at(normals, faces[:, i], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


#: Buckets per side of the grid that sorts triangles for the inside test.
_BUCKETS = 96


def inside(mesh: Mesh, points: ArrayLike) -> NDArray[np.bool_]:
    """Which points lie inside the head : (...,) bool.

    The winding number along a ray in +z: each triangle the ray crosses counts +1 or -1 by
    the sign of its normal's z, so a point inside any closed, outward-facing part of the
    mesh (the default head is three overlapping ones) has a positive count. A point in a
    cell of :attr:`Mesh.sides` that no surface passes through takes the cell's answer; the
    others are counted (:func:`_winding_inside`). A posed mesh answers for its points
    taken back to the mesh it was posed from.
    """
    pts = np.asarray(points, dtype=np.float64)
    return inside_coordinates(mesh, pts.reshape(-1, 3).T).reshape(pts.shape[:-1])


def inside_coordinates(mesh: Mesh, coords: NDArray[np.float64]) -> NDArray[np.bool_]:
    """:func:`inside` for points given coordinates first, (3, p) : (p,) bool. Each row
    should be contiguous (NumPy is slow on arrays of threes)."""
    if mesh.rest is not None:  # counted on the mesh before its poses
        mesh, poses = mesh.rest
        for pose in reversed(poses):
            coords = pose.unposed_coordinates(coords)
    side = mesh.sides.of(coords)
    out = side == Sides.INSIDE
    unsure = np.flatnonzero(side == Sides.UNSURE)
    if unsure.size:
        out[unsure] = _winding_coordinates(mesh, coords[:, unsure])
    return out


#: Cells of :class:`Sides` along the mesh's longest side.
SIDE_CELLS = 128


class Sides:
    """Which side of a mesh each cell of a grid over it lies on, where that is certain.

    The grid covers the mesh's bounding box and ``SIDE_CELLS`` cells along its longest
    side. A cell that meets the bounding box of a triangle and the triangle's plane is
    ``UNSURE``, and so is one under an edge where the +z winding number jumps: an edge of
    an open mesh, or one whose faces do not count alike (see below). No surface passes
    through the others, so each run of them along z lies wholly on one side: the winding
    number of its first cell's centre is every point's in it. Points beside or above the
    grid are outside, as :func:`_winding_inside` counts them; those below it are unsure.

    Crossing the line under an edge ``a → b`` of a face from its right to its left (seen
    from +z) changes the count by +1 for every face that runs ``a → b`` and counts (its
    projection is not flat), -1 for every one that runs ``b → a``: 0 for a closed,
    consistently oriented surface, except where a face seen edge-on meets one that is not.
    """

    OUTSIDE, INSIDE, UNSURE = 0, 1, 2

    def __init__(self, mesh: Mesh) -> None:
        v = mesh.vertices
        extent = float(np.max(v.max(axis=0) - v.min(axis=0)))
        self.size = size = max(extent, 1e-9) / SIDE_CELLS
        self.lo = v.min(axis=0) - 2.0 * size
        self.shape = shape = np.ceil((v.max(axis=0) + 2.0 * size - self.lo) / size).astype(np.intp)
        tri = v[mesh.faces]
        pad = 1e-9 * (extent + 1.0)  # a triangle on a cell's face marks both cells
        boxes = [(tri.min(axis=1) - pad, tri.max(axis=1) + pad)]
        jumps = _jump_edges(mesh)
        if len(jumps):
            ends = v[jumps]
            lo, hi = ends.min(axis=1) - pad, ends.max(axis=1) + pad
            lo[:, 2] = self.lo[2]
            boxes.append((lo, hi))
        lo = np.concatenate([b[0] for b in boxes])
        hi = np.concatenate([b[1] for b in boxes])
        first = np.clip(np.floor((lo - self.lo) / size).astype(np.intp), 0, shape - 1)
        last = np.clip(np.floor((hi - self.lo) / size).astype(np.intp), 0, shape - 1)
        span = last - first + 1
        count = np.prod(span, axis=1)
        owner = np.repeat(np.arange(len(first)), count)
        k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        sp = span[owner]
        cell = first[owner] + np.stack([k // (sp[:, 1] * sp[:, 2]), (k // sp[:, 2]) % sp[:, 1], k % sp[:, 2]], axis=1)
        # of a triangle's box, only the cells its plane passes through (the triangle lies in
        # it); a degenerate triangle keeps its whole box, and an edge's curtain too
        faces = owner < len(tri)
        f = owner[faces]
        unit = face_normals(mesh)
        centre = self.lo + (cell[faces] + 0.5) * size
        height = np.abs(np.einsum("pk,pk->p", centre - tri[f, 0], unit[f]))
        reach = 0.5 * size * np.abs(unit[f]).sum(axis=1) * (1.0 + 1e-9) + pad
        keep = np.ones(len(cell), dtype=bool)
        keep[faces] = (height <= reach) | ~unit[f].any(axis=1)
        cell = cell[keep]
        unsure = np.zeros(tuple(shape), dtype=bool)
        unsure[cell[:, 0], cell[:, 1], cell[:, 2]] = True
        # runs of sure cells along z (the fastest axis: a run never spans two columns)
        sure = ~unsure.ravel()
        before = np.concatenate([[False], sure[:-1]])
        before[::shape[2]] = False
        start = sure & ~before
        run = np.cumsum(start) - 1
        heads = np.flatnonzero(start)
        centre = self.lo + (np.stack(np.unravel_index(heads, tuple(shape)), axis=1) + 0.5) * size
        side = _winding_inside(mesh, centre).astype(np.int8)
        self.cells = np.full(sure.size, self.UNSURE, dtype=np.int8)
        self.cells[sure] = side[run[sure]]

    def of(self, coords: NDArray[np.float64]) -> NDArray[np.int8]:
        """``OUTSIDE``, ``INSIDE`` or ``UNSURE`` for each point, given coordinates first
        (3, p) : (p,) int8."""
        count = np.shape(coords)[1]
        index = np.zeros(count, dtype=np.intp)
        on = np.ones(count, dtype=bool)
        for axis, cells in enumerate(self.shape):
            # truncated, not floored: a point less than a cell below the grid takes its
            # first cell, which is as far outside the mesh (or unsure, and counted)
            k = ((coords[axis] - self.lo[axis]) * (1.0 / self.size)).astype(np.intp)
            if axis == 2:
                beside, below = ~on, k < 0
            on &= k.view(np.uintp) < cells  # negative ones wrap around, above too
            index *= cells
            index += k
        off = ~on
        index[off] = 0
        out = self.cells[index]
        out[off] = self.OUTSIDE
        out[below & ~beside] = self.UNSURE  # under an open mesh a ray from below may count
        return out


def _jump_edges(mesh, *, flat_counts=False):
    """The edges across whose line (seen from +z) the +z winding number jumps, as
    :class:`Sides` explains : (k, 2) vertex indices.

    ``flat_counts``: count faces seen edge-on like the others, for the edges where the count
    of a ray that misses every edge jumps: those of an open mesh's rim (or of faces that
    disagree on their orientation). A face seen edge-on only matters to rays along it.
    """
    tri = mesh.vertices[mesh.faces]
    det = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 2]
    counts = np.where((np.abs(det) > 1e-300) | flat_counts, 1, 0)  # as _winding_inside counts a face
    directed = np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]])
    forward = np.where(directed[:, 0] < directed[:, 1], 1, -1) * np.tile(counts, 3)
    edges, which = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True)
    jump = np.zeros(len(edges), dtype=np.int64)
    np.add.at(jump, which.ravel(), forward)
    return edges[jump != 0]


class _Buckets:
    """A mesh's triangles sorted into a grid of ``_BUCKETS``² buckets over (x, y), each
    bucket with the range of z of its triangles, and what a point below them all counts
    (:func:`_winding_inside`).

    A ray from below every triangle of a bucket meets each whose projection holds the
    point. Over a closed surface their counts cancel; under an open one (a dome over the
    point) they need not. Across the bucket that count changes only on the line under an
    edge of the mesh's rim (or between faces that disagree on their orientation), for rays
    that miss every edge. So a bucket no such edge's box meets has one answer for every
    point under it (``under``), the count at three points of it, if they agree; the others
    (``crossed``) count each point.
    """

    def __init__(self, mesh):
        self.tri = tri = mesh.vertices[mesh.faces]  # (f, 3, 3)
        self.lo, self.hi = lo, hi = mesh.vertices[:, :2].min(axis=0), mesh.vertices[:, :2].max(axis=0)
        self.size = size = np.maximum(hi - lo, 1e-12) / _BUCKETS
        self.top = tri[..., 2].max()
        # every triangle in each bucket its (x, y) bounding box covers
        tlo = np.minimum(((tri[..., :2].min(axis=1) - lo) / size).astype(np.intp), _BUCKETS - 1)
        thi = np.minimum(((tri[..., :2].max(axis=1) - lo) / size).astype(np.intp), _BUCKETS - 1)
        self.sign = np.sign(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 2])
        span = (thi - tlo + 1)
        count = span[:, 0] * span[:, 1]
        owner = np.repeat(np.arange(len(tri)), count)
        offset = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        bx = tlo[owner, 0] + offset // span[owner, 1]
        by = tlo[owner, 1] + offset % span[owner, 1]
        bucket_of = bx * _BUCKETS + by
        # by bucket, and in each from the highest triangle down: a point's ray can only meet
        # those whose top is above it, the first ones of its bucket
        ztop = tri[owner, :, 2].max(axis=1)
        border = np.lexsort((-ztop, bucket_of))
        bucket_of, self.owner = bucket_of[border], owner[border]
        self.starts = np.searchsorted(bucket_of, np.arange(_BUCKETS * _BUCKETS + 1))
        # one sorted key for both: bucket · spread - top (the buckets' ranges do not meet)
        zspan = float(tri[..., 2].max() - tri[..., 2].min())
        self.spread = 2.0 * zspan + 4.0
        self.slack = 1e-7 * (zspan + 1.0)  # far above the keys' rounding, and zhit's
        self.keys = bucket_of * self.spread - ztop[border]
        # each bucket's range of z: points above it are outside, points below it are "under"
        self.zlo = np.full(_BUCKETS * _BUCKETS, np.inf)
        self.zhi = np.full(_BUCKETS * _BUCKETS, -np.inf)
        np.minimum.at(self.zlo, bucket_of, tri[self.owner, :, 2].min(axis=1))
        np.maximum.at(self.zhi, bucket_of, tri[self.owner, :, 2].max(axis=1))
        # each entry's triangle, coordinates first: a corner, two edges, the projection's
        # determinant (1 where it is flat) and the count its crossing adds (0 where flat)
        t = tri[self.owner]
        self.a = np.ascontiguousarray(t[:, 0].T)
        self.e1 = np.ascontiguousarray((t[:, 1] - t[:, 0]).T)
        self.e2 = np.ascontiguousarray((t[:, 2] - t[:, 0]).T)
        det = self.e1[0] * self.e2[1] - self.e1[1] * self.e2[0]
        flat = ~(np.abs(det) > 1e-300)
        self.det = np.where(flat, 1.0, det)
        self.counted = np.where(flat, 0.0, self.sign[self.owner])
        # the buckets an edge where the count jumps may cross (its box meets them)
        self.crossed = np.zeros(_BUCKETS * _BUCKETS, dtype=bool)
        ends = mesh.vertices[_jump_edges(mesh, flat_counts=True)][..., :2]
        if len(ends):
            margin = 1e-9 * (float(np.max(hi - lo)) + 1.0)  # an edge on a bucket's side marks both
            elo = np.clip(np.floor((ends.min(axis=1) - margin - lo) / size).astype(np.intp), 0, _BUCKETS - 1)
            ehi = np.clip(np.floor((ends.max(axis=1) + margin - lo) / size).astype(np.intp), 0, _BUCKETS - 1)
            espan = ehi - elo + 1
            ecount = espan[:, 0] * espan[:, 1]
            edge = np.repeat(np.arange(len(ends)), ecount)
            k = np.arange(ecount.sum()) - np.repeat(np.cumsum(ecount) - ecount, ecount)
            self.crossed[(elo[edge, 0] + k // espan[edge, 1]) * _BUCKETS + elo[edge, 1] + k % espan[edge, 1]] = True
        # the others' count under all their triangles, where three points of them agree
        self.under = np.zeros(_BUCKETS * _BUCKETS, dtype=bool)
        full = np.flatnonzero((self.starts[1:] > self.starts[:-1]) & ~self.crossed)
        if full.size:
            below = float(tri[..., 2].min()) - 1.0
            cell = np.stack([full // _BUCKETS, full % _BUCKETS], axis=1)
            votes = []
            for shift in ((0.5, 0.5), (0.2137, 0.6891), (0.7173, 0.3279)):
                at = lo + (cell + np.array(shift)) * size
                votes.append(_count(self, at[:, 0], at[:, 1], np.full(len(full), below), full) > 0.5)
            agree = (votes[0] == votes[1]) & (votes[1] == votes[2])
            self.under[full] = votes[0]
            self.crossed[full[~agree]] = True


def _winding_inside(mesh, flat):
    """:func:`inside` for points (p, 3), each counted : (p,) bool."""
    return _winding_coordinates(mesh, np.asarray(flat, dtype=np.float64).reshape(-1, 3).T)


def _winding_coordinates(mesh, coords):
    """:func:`_winding_inside` for points given coordinates first (3, p) : (p,) bool.

    Triangles are sorted into a grid of buckets over (x, y), and each point is tested
    against those of its bucket whose top is above it, all (point, triangle) pairs at once,
    in blocks of about ``_PAIRS_PER_BLOCK``. A point above every triangle of its bucket is
    outside without a test: its ray meets none of them. One below them all takes its
    bucket's answer for such points (:class:`_Buckets`), where it has one.
    """
    x, y, z = coords
    out = np.zeros(len(x), dtype=bool)
    if len(x) == 0:
        return out
    b = mesh.buckets
    candidates = (x >= b.lo[0]) & (x <= b.hi[0]) & (y >= b.lo[1]) & (y <= b.hi[1]) & (z <= b.top)
    index = np.flatnonzero(candidates)
    if index.size == 0:
        return out
    x, y, z = x[index], y[index], z[index]
    cx = np.minimum(((x - b.lo[0]) / b.size[0]).astype(np.intp), _BUCKETS - 1)
    cy = np.minimum(((y - b.lo[1]) / b.size[1]).astype(np.intp), _BUCKETS - 1)
    key = cx * _BUCKETS + cy
    within = z <= b.zhi[key]  # above every triangle of its bucket: its ray meets none
    under = within & (z < b.zlo[key]) & ~b.crossed[key]  # the bucket's one answer below it all
    out[index[under]] = b.under[key[under]]
    counted = within & ~under
    index, key = index[counted], key[counted]
    out[index] = _count(b, x[counted], y[counted], z[counted], key) > 0.5
    return out


def _count(b, x, y, z, key):
    """The +z winding number of points (x, y, z) in buckets ``key`` of :class:`_Buckets`
    ``b``, against the triangles of each one's bucket whose top is above it : (p,) float."""
    # each point's triangles: those of its bucket whose top is above it (less the slack)
    first = b.starts[key]
    above = np.searchsorted(b.keys, key * b.spread - z + b.slack, side="left")
    count = np.clip(above - first, 0, b.starts[key + 1] - first)
    ends = np.cumsum(count)
    cuts = np.searchsorted(ends, np.arange(_PAIRS_PER_BLOCK, ends[-1] if ends.size else 0, _PAIRS_PER_BLOCK))
    winding = np.zeros(len(key))
    for lo, hi in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [len(key)]])):
        if hi <= lo:
            continue
        c = count[lo:hi]
        row = np.repeat(np.arange(hi - lo), c)
        entry = np.arange(int(c.sum())) + np.repeat(first[lo:hi] - (np.cumsum(c) - c), c)
        px, py, pz = x[lo:hi][row], y[lo:hi][row], z[lo:hi][row]
        # barycentric coordinates of the point's (x, y) in each triangle's projection
        det, e1, e2, a = b.det[entry], b.e1[:, entry], b.e2[:, entry], b.a[:, entry]
        dx, dy = px - a[0], py - a[1]
        v = (dx * e2[1] - dy * e2[0]) / det
        w = (e1[0] * dy - e1[1] * dx) / det
        hit = (v >= 0) & (w >= 0) & (v + w < 1)
        zhit = a[2] + v * e1[2] + w * e2[2]
        winding[lo:hi] = np.bincount(row, weights=np.where(hit & (zhit > pz), b.counted[entry], 0.0),
                                     minlength=hi - lo)
    return winding


#: (point, triangle) pairs :func:`_winding_inside` tests at once (memory).
_PAIRS_PER_BLOCK = 1 << 20


#: Rays whose candidate triangles are found at once, in blocks of this many (memory).
_RAYS_PER_BLOCK = 256
#: How far around a block of rays :func:`ray_mesh` first looks for the triangles they meet,
#: as a share of the head's size (its bounding box's diagonal).
_NEAR = 0.05


def ray_mesh(mesh: Mesh, origins: ArrayLike, directions: ArrayLike, *, ahead: bool = False) -> NDArray[np.float64]:
    """The signed distance along each (unit) direction to the nearest triangle of ``mesh``
    on the line through each origin : (r,) float64, ``inf`` where the line misses.

    ``ahead``: only hits in front of the origin (distance > 0) count, the first surface a
    ray meets. Each line is tested only against the triangles whose bounding spheres it
    passes through (found for a block of rays at once with two matrix products), and those
    with Möller–Trumbore, vectorised over the pairs.

    Most lines here start near the head and meet it near their origin, so a block of rays
    (neighbours, in an order along their origins' widest spread) is first tried against
    only the triangles within :data:`_NEAR` of the head's size around the block: a hit
    found there no farther than that is the nearest of all, since a nearer triangle would
    be among them. Only the lines that find none are tried against every triangle.
    """
    origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    tri = mesh.vertices[mesh.faces]
    faces = _Triangles(tri)
    near = _NEAR * float(np.linalg.norm(tri.reshape(-1, 3).max(axis=0) - tri.reshape(-1, 3).min(axis=0))) if len(tri) else 0.0
    out = np.full(len(origins), np.inf)
    if len(origins) == 0 or len(tri) == 0:
        return out
    order = np.argsort(origins[:, int(np.argmax(np.ptp(origins, axis=0)))], kind="stable")
    for i in range(0, len(origins), _RAYS_PER_BLOCK):
        rows = order[i:i + _RAYS_PER_BLOCK]
        o, d = origins[rows], directions[rows]
        # the triangles whose bounding spheres meet the block's box grown by ``near``
        gap = np.maximum(np.maximum(o.min(axis=0) - near - faces.centre, faces.centre - o.max(axis=0) - near), 0.0)
        local = np.flatnonzero(np.einsum("fk,fk->f", gap, gap) <= faces.reach)
        rest = np.ones(len(rows), dtype=bool)
        if 0 < len(local) < len(tri) // 2:
            found = faces.nearest(o, d, local, ahead)
            rest = ~(np.abs(found) <= near)
            out[rows[~rest]] = found[~rest]
        if rest.any():
            out[rows[rest]] = faces.nearest(o[rest], d[rest], None, ahead)
    return out


class _Triangles:
    """A mesh's triangles as :func:`ray_mesh` tests them: a corner and two edges each, and
    the centre and squared radius (a hair over) of the sphere about them."""

    def __init__(self, tri: NDArray[np.float64]) -> None:
        self.a, self.e1, self.e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        self.centre = tri.mean(axis=1)
        self.reach = np.max(np.sum((tri - self.centre[:, None]) ** 2, axis=2), axis=1) * (1.0 + 1e-9) + 1e-24
        self.c2 = np.einsum("fk,fk->f", self.centre, self.centre)

    def nearest(self, o: NDArray[np.float64], d: NDArray[np.float64], among: NDArray[np.intp] | None,
                ahead: bool) -> NDArray[np.float64]:
        """The signed distance to the nearest of the triangles ``among`` (None: all) on each
        line : (r,) float64, ``inf`` where it meets none."""
        out = np.full(len(o), np.inf)
        centre, c2, reach = ((self.centre, self.c2, self.reach) if among is None else
                             (self.centre[among], self.c2[among], self.reach[among]))
        # squared distance from each line to each face centre: |c - o|² - ((c - o)·d)²
        along = d @ centre.T - np.einsum("rk,rk->r", o, d)[:, None]
        gap = c2[None, :] - 2.0 * (o @ centre.T) + np.einsum("rk,rk->r", o, o)[:, None] - along * along
        r, f = np.nonzero(gap <= reach[None, :])
        if r.size == 0:
            return out
        if among is not None:
            f = among[f]
        od, dd = o[r], d[r]
        a, e1, e2 = self.a[f], self.e1[f], self.e2[f]
        p = np.cross(dd, e2)
        det = np.einsum("pk,pk->p", p, e1)
        ok = np.abs(det) > 1e-14
        inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
        s = od - a
        u = np.einsum("pk,pk->p", s, p) * inv
        q = np.cross(s, e1)
        v = np.einsum("pk,pk->p", dd, q) * inv
        dist = np.einsum("pk,pk->p", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1)
        if ahead:
            hit &= dist > 0.0
        r, dist = r[hit], dist[hit]
        order = np.lexsort((np.abs(dist), r))  # per ray, the nearest hit first
        r, dist = r[order], dist[order]
        first = np.ones(r.size, dtype=bool)
        first[1:] = r[1:] != r[:-1]
        out[r[first]] = dist[first]
        return out


#: Points compared with every face centre at once, in blocks of this many (memory).
_POINTS_PER_BLOCK = 1024
#: How many nearby faces are candidates for the nearest face plane of a point.
_CANDIDATE_FACES = 16


def covered_nodes(tx: NDArray[np.float64], ty: NDArray[np.float64], nodes: int, offset: float = 0.0
                  ) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp], NDArray[np.float64],
                             NDArray[np.float64]]:
    """The nodes of a square grid inside each triangle: the triangles' corners ``tx``, ``ty``
    ((f, 3) each) in grid units, the grid's nodes at ``i + offset`` for ``0 ≤ i < nodes`` on
    both axes (0: a map's nodes; 0.5: an image's pixel centres) : (ix, iy, triangle, b1, b2)
    for every pair, ``b1``, ``b2`` the node's barycentric coordinates along the triangle's
    edges from its first corner to the second and to the third.

    Every node of every triangle's bounding box is tested at once; a degenerate triangle
    covers none.
    """
    x0 = np.clip(np.ceil(tx.min(axis=1) - offset), 0, nodes).astype(np.intp)
    x1 = np.clip(np.floor(tx.max(axis=1) - offset) + 1, 0, nodes).astype(np.intp)
    y0 = np.clip(np.ceil(ty.min(axis=1) - offset), 0, nodes).astype(np.intp)
    y1 = np.clip(np.floor(ty.max(axis=1) - offset) + 1, 0, nodes).astype(np.intp)
    wide, high = np.maximum(x1 - x0, 0), np.maximum(y1 - y0, 0)
    count = wide * high
    tri = np.repeat(np.arange(len(tx)), count)
    k = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    ix = x0[tri] + k // np.maximum(high[tri], 1)
    iy = y0[tri] + k % np.maximum(high[tri], 1)
    px, py = ix + offset, iy + offset
    ax, ay = tx[tri, 0], ty[tri, 0]
    e1x, e1y, e2x, e2y = tx[tri, 1] - ax, ty[tri, 1] - ay, tx[tri, 2] - ax, ty[tri, 2] - ay
    det = e1x * e2y - e1y * e2x
    safe = np.where(np.abs(det) > 1e-12, det, 1.0)
    b1 = ((px - ax) * e2y - (py - ay) * e2x) / safe
    b2 = (e1x * (py - ay) - e1y * (px - ax)) / safe
    inside = (np.abs(det) > 1e-12) & (b1 >= -1e-9) & (b2 >= -1e-9) & (b1 + b2 <= 1.0 + 1e-9)
    return ix[inside], iy[inside], tri[inside], b1[inside], b2[inside]


def face_normals(mesh: Mesh) -> NDArray[np.float64]:
    """Unit outward normal of every face : (f, 3) float64 (zero for a degenerate face)."""
    tri = mesh.vertices[mesh.faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def out_of(mesh: Mesh, points: ArrayLike, clearance: float) -> NDArray[np.float64]:
    """Points inside the head moved out through the nearest face plane, to ``clearance``
    in front of it : (p, 3) float64.

    Of the ``_CANDIDATE_FACES`` faces whose centres are nearest a point, the one whose
    plane the point lies least deep behind is where it leaves. For a convex part of the
    head (the default head is three) that is exact: the moved point is outside that part,
    by ``clearance`` at least. Where the nearest faces belong to a part the point is not
    in (deep in the skull, near the neck's cap), every face is a candidate. Elsewhere it
    is a good first step, to be checked with :func:`inside` again.

    Points are sorted into cells and taken in blocks of neighbours, each compared with the
    faces near its block only; a point whose candidates are not certainly its nearest is
    compared with every face.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = pts.copy()
    if len(pts) == 0:
        return out.reshape(np.shape(points))
    tri = mesh.vertices[mesh.faces]
    centre = tri.mean(axis=1)
    normal = face_normals(mesh)
    offset = np.einsum("fk,fk->f", normal, tri[:, 0])  # plane: normal · x = offset
    k = min(_CANDIDATE_FACES, len(centre))
    margin = 3.0 * float(np.median(np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1))) + 1e-12
    cell = np.floor((pts - pts.min(axis=0)) / margin).astype(np.int64)
    order = np.lexsort((cell[:, 2], cell[:, 1], cell[:, 0]))

    def nearest_faces(p, faces):
        d2 = np.einsum("fk,fk->f", centre[faces], centre[faces])[None, :] - 2.0 * p @ centre[faces].T
        d2 += np.einsum("pk,pk->p", p, p)[:, None]
        part = np.argpartition(d2, k - 1, axis=1)[:, :k] if k < len(faces) else np.broadcast_to(
            np.arange(len(faces)), (len(p), len(faces)))
        far = np.take_along_axis(d2, part, axis=1).max(axis=1)
        return faces[part], far

    for i in range(0, len(pts), _POINTS_PER_BLOCK):
        rows = order[i:i + _POINTS_PER_BLOCK]
        p = pts[rows]
        lo, hi = p.min(axis=0) - margin, p.max(axis=0) + margin
        local = np.flatnonzero(np.all((centre >= lo) & (centre <= hi), axis=1))
        if local.size >= k:
            near, far = nearest_faces(p, local)
            unsure = far > margin * margin  # a face outside the box might be nearer
        else:
            near, unsure = None, np.ones(len(p), dtype=bool)
        if unsure.any():
            everywhere, _ = nearest_faces(p[unsure], np.arange(len(centre)))
            near = everywhere if near is None else near
            near[unsure] = everywhere
        height = np.einsum("pk,pck->pc", p, normal[near]) - offset[near]  # < 0 behind the plane
        # a face of another part the point is already in front of is no way out
        behind = np.where(height <= 0.0, height, -np.inf)
        best = near[np.arange(len(p)), np.argmax(behind, axis=1)]
        lost = ~np.isfinite(behind).any(axis=1)  # near another part's faces only: any face
        if lost.any():
            every = p[lost] @ normal.T - offset[None, :]
            best[lost] = np.argmax(np.where(every <= 0.0, every, -np.inf), axis=1)
        depth = np.einsum("pk,pk->p", p, normal[best]) - offset[best]
        out[rows] = p + np.maximum(clearance - depth, 0.0)[:, None] * normal[best]
    return out.reshape(np.shape(points))
