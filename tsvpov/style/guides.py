"""Guide curves made elsewhere as a hairstyle's patches (``guides`` in a ``[[patch]]``).

Artists who groom in Blender, Houdini or XGen start from guide curves on their own head;
the thin shell volume fills the space between such curves with combed hair. A patch that
names a guide file takes its boundary curves from the guides in it (docs/hairstyle.md,
"Patches from guide curves").

**Files.** Every curve is read as a polyline, in tsvpov's world:

- USD (``.usda``, ``.usdc``, ``.usd``): every ``BasisCurves`` prim, its points taken through
  the prim's transform, turned to y up when the stage is z up, and scaled from the stage's
  ``metersPerUnit`` to the hairstyle's. A prim is a group, named by its path and by the
  name of it and of each prim above it. The file must stand alone: a layer that brings in
  other files (sublayers, references, payloads) is refused, so that a stranger's file reads
  nothing else.
- OBJ: ``v`` and ``l`` elements; two-point segments that share their ends (as tsvpov and
  Blender write them) are joined into one curve; ``g`` and ``o`` name groups.
- ``.hair`` (Cem Yuksel's format): no groups; curves are chosen by index.

A cubic curve's points are its control points: taken as a polyline, they are exact for
linear and Catmull-Rom curves and close for B-splines. Every guide is resampled by arc
length to the same number of points.

**Layouts.** The chosen guides, in one of three arrangements:

- ``row``: side by side on the reference surface, in order along their roots (whatever
  their order in the file); each neighbouring pair bounds a patch: its side curves are the
  two guides, its root and tip curves join their roots and their tips, bowed round the
  head (:func:`pairs`).
- ``ring``: the same round a closed loop of roots (a crown, a hairline), in order round it.
- ``grid``: the guides fill one patch's shell, across it and through its depth: the strands
  of a patch (tsvpov's own output read back), an XGen clump, or guides rooted over an area
  of scalp, whose rows lie over one another. The patch's side curves are its outermost
  guides across, its reference surface the innermost in depth, its thickness their depth
  (:func:`filled`).
"""

import itertools
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tsvpov.util.constants import MAX_COORDINATE
from tsvpov.util.errors import TsvpovError, shown
from tsvpov.util.extras import require

GUIDE_FORMATS = (".usda", ".usdc", ".usd", ".obj", ".hair")
LAYOUTS = ("row", "ring", "grid")
#: The largest guide file read (a bundled haircut's strands as USD text are 140 MB), and the
#: most points all its curves may have.
MAX_GUIDE_BYTES = 256 << 20
MAX_GUIDE_POINTS = 20_000_000
#: A grid with fewer guides than this cannot measure its own depth: its thickness is given.
GRID_MEASURES = 20
#: A grid's stations across: the guides are split into this many groups by their place across.
GRID_STATIONS = 8
#: Points of a grid's root and tip curves.
ACROSS = 5
#: A grid's shell reaches as far as this percentile of its guides' lengths.
REACH = 75.0

# Cem Yuksel's .hair: a 128-byte little-endian header: "HAIR", strand count, point count,
# flags, default segment count, default thickness, default transparency, default colour (3
# floats), 88 bytes of free text; then, as the flags say, the segments (uint16 per strand),
# points (3 float32 per point), thickness, transparency (float32 per point) and colours (3
# float32 per point).
HAIR_HEADER = struct.Struct("<4sIIIIff3f88s")
HAIR_SEGMENTS, HAIR_POINTS, HAIR_THICKNESS, HAIR_TRANSPARENCY, HAIR_COLOR = (1 << i for i in range(5))


class GuideError(TsvpovError):
    """A guide file that cannot be read, or guides that cannot make patches."""

    exit_code = 2


@dataclass(frozen=True)
class HairFile:
    """Contents of a ``.hair`` file; arrays are ``None`` where the file uses defaults.

    Attributes
    ----------
    segments : (n_strands,) uint16
    points : (n_points, 3) float32 or None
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
    defaults: dict[str, object]
    info: str

    def strands(self) -> list[NDArray[np.float32]]:
        """Points split per strand: a list of (segments + 1, 3) arrays."""
        ends = np.cumsum(self.segments.astype(np.int64) + 1)
        # points is None only in a file without them (no HAIR_POINTS flag), which has no strands to split
        return np.split(self.points, ends[:-1])  # type: ignore[arg-type]


def read_hair(path: str | os.PathLike[str]) -> HairFile:
    """Read a ``.hair`` file written by tsvpov or any other tool."""
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise GuideError(f"{path}: cannot read it ({e.strerror}).") from None
    if len(data) < HAIR_HEADER.size or data[:4] != b"HAIR":
        raise GuideError(f"{path}: not a HAIR file (no 'HAIR' header).")
    magic, n, n_points, flags, d_seg, d_thick, d_transp, r, g, b, info = HAIR_HEADER.unpack_from(data)
    offset = HAIR_HEADER.size

    def take(dtype, count):
        nonlocal offset
        size = np.dtype(dtype).itemsize * count
        if offset + size > len(data):
            raise GuideError(f"{path}: the file is truncated.")
        out = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
        offset += size
        return out

    segments = take("<u2", n) if flags & HAIR_SEGMENTS else np.full(n, d_seg, dtype=np.uint16)
    points = take("<f4", 3 * n_points).reshape(-1, 3) if flags & HAIR_POINTS else None
    thickness = take("<f4", n_points) if flags & HAIR_THICKNESS else None
    transparency = take("<f4", n_points) if flags & HAIR_TRANSPARENCY else None
    color = take("<f4", 3 * n_points).reshape(-1, 3) if flags & HAIR_COLOR else None
    if int(segments.astype(np.int64).sum()) + n != n_points:
        raise GuideError(f"{path}: segment counts do not add up to the {n_points} points.")
    defaults = dict(segments=d_seg, thickness=d_thick, transparency=d_transp, color=(r, g, b))
    return HairFile(segments, points, thickness, transparency, color, defaults,
                    info.rstrip(b"\0").decode("utf-8", "replace"))


@dataclass(frozen=True)
class GuideCurves:
    """Every curve of a guide file, as polylines in tsvpov's world.

    Attributes
    ----------
    path : Path
    points : (p, 3) float64
        The curves' points, one curve after another.
    counts : (n,) intp
        Points of each curve.
    group : (n,) intp
        Each curve's group: an index into ``groups``.
    groups : tuple of tuple of str
        The names each group answers to (a USD prim's path and names; an OBJ group's names).
    origin : (n,) intp
        Where each curve is in the file, for messages: its index in its USD prim or
        ``.hair`` file, or the OBJ line of its first segment.
    """

    path: Path
    points: NDArray[np.float64]
    counts: NDArray[np.intp]
    group: NDArray[np.intp]
    groups: tuple[tuple[str, ...], ...]
    origin: NDArray[np.intp]

    @property
    def kind(self) -> str:
        return {".obj": "obj", ".hair": "hair"}.get(self.path.suffix.lower(), "usd")

    def describe(self, i: int) -> str:
        """Curve ``i`` as a reader finds it in the file."""
        if self.kind == "obj":
            return f"the polyline of line {int(self.origin[i])}"
        if self.kind == "hair":
            return f"strand {int(self.origin[i])}"
        return f"curve {int(self.origin[i])} of {self.groups[int(self.group[i])][0]}"

    def select(self, which: str | list[int] | None) -> NDArray[np.intp]:
        """The curves a patch names: every one (None), a group's (a name), or by index."""
        n = len(self.counts)
        if which is None:
            return np.arange(n)
        if isinstance(which, str):
            hit = np.array([which in names for names in self.groups], dtype=bool)
            chosen = np.flatnonzero(hit[self.group]) if len(self.groups) else np.zeros(0, dtype=np.intp)
            if chosen.size == 0:
                known = sorted({names[0] for names in self.groups if names})
                listed = ", ".join(repr(k) for k in known[:8]) + (", …" if len(known) > 8 else "")
                raise GuideError(f"{self.path} has no group {shown(repr(which), 60)}"
                                 + (f"; its groups are {listed}." if known else
                                    "; it has no named groups: choose curves by index, [0, 1, …]."))
            return chosen
        index = np.asarray(which, dtype=np.intp)
        bad = (index < 0) | (index >= n)
        if bad.any():
            raise GuideError(f"{self.path} has {n} curves, numbered 0 to {n - 1}; it has no curve "
                             f"{int(index[bad][0])}.")
        if np.unique(index).size != index.size:
            raise GuideError(f"the curves chosen from {self.path} name one curve twice.")
        return index

    def resampled(self, chosen: NDArray[np.intp], points: int) -> NDArray[np.float64]:
        """The ``chosen`` curves, each resampled by arc length to ``points`` points : (k, points, 3)."""
        first = np.concatenate([[0], np.cumsum(self.counts)[:-1]])
        counts = self.counts[chosen]
        start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
        p = self.points[np.repeat(first[chosen] - start, counts) + np.arange(int(counts.sum()))]
        out, length = _evenly(p, counts, points)
        short = np.flatnonzero(length <= 0.0)
        if short.size:
            raise GuideError(f"{self.path}: {self.describe(int(chosen[short[0]]))} has no length (all its points "
                             "are one point); a guide runs from its root to its tip.")
        return out


def _evenly(p, counts, points):
    """Polylines laid end to end in ``p`` (points, 3), ``counts`` points each, at ``points``
    points evenly along each, their ends kept : ((k, points, 3), their lengths (k,)). One of
    no length is its first point, repeated."""
    k = len(counts)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
    step = np.zeros(len(p))
    step[1:] = np.linalg.norm(np.diff(p, axis=0), axis=1)
    step[start] = 0.0
    along = np.cumsum(step)
    along -= np.repeat(along[start], counts)
    total = along[start + counts - 1]
    # one search over every polyline's share of its length, each lifted 2 above the one before
    key = np.repeat(np.arange(k) * 2.0, counts) + along / np.repeat(np.where(total > 0.0, total, 1.0), counts)
    target = (np.arange(k)[:, None] * 2.0 + np.linspace(0.0, 1.0, points)[None, :]).ravel()
    at = np.searchsorted(key, target, side="right") - 1
    at = np.clip(at, np.repeat(start, points), np.repeat(start + counts - 2, points))
    span = key[at + 1] - key[at]
    w = np.where(span > 0.0, (target - key[at]) / np.where(span > 0.0, span, 1.0), 0.0)
    out = p[at] + np.clip(w, 0.0, 1.0)[:, None] * (p[at + 1] - p[at])
    return out.reshape(k, points, 3), total


def read_guides(path: str | os.PathLike[str], *, meters_per_unit: float) -> GuideCurves:
    """Every curve of a guide file (USD, OBJ or ``.hair``, by its extension), in tsvpov's world
    at ``meters_per_unit`` : GuideCurves. Raises :class:`GuideError` with what is wrong."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in GUIDE_FORMATS:
        raise GuideError(f"{path}: not a guide file tsvpov reads; use one of {', '.join(GUIDE_FORMATS)}.")
    try:
        size = path.stat().st_size
    except OSError as e:
        raise GuideError(f"{path}: cannot read it ({e.strerror}).") from None
    if size > MAX_GUIDE_BYTES:
        raise GuideError(f"{path} is {size / 2**20:,.1f} MiB, more than the {MAX_GUIDE_BYTES >> 20} MiB a guide file "
                         "may be; keep the guides only (a few hundred curves describe a haircut).")
    if suffix == ".obj":
        curves = _read_obj(path)
    elif suffix == ".hair":
        curves = _read_hair_guides(path)
    else:
        curves = _read_usd(path, meters_per_unit)
    _check(curves)
    return curves


def _check(c: GuideCurves) -> None:
    if len(c.counts) == 0:
        raise GuideError(f"{c.path} holds no curves; export the guides as curves (USD BasisCurves, OBJ lines).")
    if len(c.points) > MAX_GUIDE_POINTS:
        raise GuideError(f"{c.path} has {len(c.points):,} curve points, more than the {MAX_GUIDE_POINTS:,} a guide "
                         "file may have; export fewer curves, or fewer points a curve.")
    one = np.flatnonzero(c.counts < 2)
    if one.size:
        count = int(c.counts[one[0]])
        raise GuideError(f"{c.path}: {c.describe(int(one[0]))} has {count} point{'' if count == 1 else 's'}; a guide "
                         "needs at least two, from its root to its tip.")
    bad = ~np.isfinite(c.points).all(axis=1) | (np.abs(c.points) > MAX_COORDINATE).any(axis=1)
    if bad.any():
        curve = int(np.searchsorted(np.cumsum(c.counts), int(np.argmax(bad)), side="right"))
        raise GuideError(f"{c.path}: {c.describe(curve)} has a point that is not a finite number or is larger than "
                         f"{MAX_COORDINATE:g}; fix or drop that curve.")


def _read_hair_guides(path: Path) -> GuideCurves:
    f = read_hair(path)
    if f.points is None:
        raise GuideError(f"{path}: the .hair file has no points (its flags give none).")
    counts = f.segments.astype(np.intp) + 1
    n = len(counts)
    return GuideCurves(path, f.points.astype(np.float64), counts, np.zeros(n, np.intp), ((),), np.arange(n))


def _read_obj(path: Path) -> GuideCurves:
    """OBJ ``l`` polylines over its ``v`` vertices; chains of segments become one curve."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise GuideError(f"{path}: cannot read it ({e.strerror}).") from None
    lines = text.splitlines()
    kind = np.array([line[:2] for line in lines])
    v_at, l_at = (np.flatnonzero(kind == k) + 1 for k in ("v ", "l "))
    g_at = np.flatnonzero((kind == "g ") | (kind == "o ")) + 1  # line numbers, from 1
    v_lines, l_lines = [lines[i - 1] for i in v_at], [lines[i - 1] for i in l_at]
    g_names = [tuple(lines[i - 1][2:].split()) or ("default",) for i in g_at]
    if not l_lines:
        raise GuideError(f"{path} has no polylines ('l' lines): export the guides as curves or lines, not faces.")
    vertices = _table(v_lines, "v", 3, float)
    if vertices is None:  # some vertices with a w or a colour: x y z first
        parts = [line.split()[1:4] for line in v_lines]
        wrong = next((i for i, p in enumerate(parts) if len(p) < 3 or not _numbers(p)), None)
        if wrong is not None:
            raise GuideError(f"{path}, line {v_at[wrong]}: a vertex needs three numbers, x y z; got "
                             f"{shown(repr(v_lines[wrong]), 60)}.")
        vertices = np.array(parts, dtype=np.float64)
    seen = np.searchsorted(v_at, l_at)  # vertices defined before each l line
    two = _table(l_lines, "l", 2, str)  # the usual case: segments of two vertices
    if two is not None:
        sizes, flat = np.full(len(l_lines), 2, np.intp), two.ravel().tolist()
    else:
        refs = [line.split()[1:] for line in l_lines]
        sizes = np.fromiter(map(len, refs), np.intp, len(refs))
        flat = list(itertools.chain.from_iterable(refs))
    if any("/" in r for r in flat):  # l v/vt: the vertex only
        flat = [r.split("/", 1)[0] for r in flat]
    try:
        idx = np.array(flat, dtype=np.int64)
    except ValueError:
        refs = [line.split()[1:] for line in l_lines]
        k = next(k for k, r in enumerate(refs) if not all(x.split("/", 1)[0].lstrip("-").isdigit() for x in r))
        raise GuideError(f"{path}, line {l_at[k]}: a polyline lists vertex numbers; got "
                         f"{shown(repr(l_lines[k]), 60)}.") from None
    of_line = np.repeat(np.arange(len(l_lines)), sizes)
    limit = seen[of_line]
    idx = np.where(idx > 0, idx - 1, limit + idx)  # from 0; negative: back from the last vertex so far
    bad = (sizes < 2)[of_line] | (idx < 0) | (idx >= limit)
    if bad.any() or (sizes < 2).any():
        k = int(of_line[np.argmax(bad)]) if bad.any() else int(np.argmax(sizes < 2))
        raise GuideError(f"{path}, line {l_at[k]}: a polyline needs two or more vertices defined above it; got "
                         f"{shown(repr(l_lines[k]), 60)}.")
    pair = np.flatnonzero(of_line[:-1] == of_line[1:])  # consecutive vertices of one line
    a, b = idx[pair].astype(np.intp), idx[pair + 1].astype(np.intp)
    seg_line_a = np.array(l_at, np.intp)[of_line[pair]]
    group_lines = np.array(g_at, np.intp)
    seg_group = np.searchsorted(group_lines, seg_line_a) - 1  # the g/o line before each segment; -1: none
    order, start_segment = _chains(path, a, b, seg_line_a, len(vertices))
    starts = np.flatnonzero(np.r_[True, order[1:, 0] != order[:-1, 0]])
    counts = np.diff(np.r_[starts, len(order)])
    group = seg_group[start_segment]
    names = tuple(g_names) + ((("default",),) if np.any(group < 0) else ())  # curves before any g
    group = np.where(group < 0, len(names) - 1, group)
    return GuideCurves(path, vertices[order[:, 1]], counts.astype(np.intp), group.astype(np.intp), names,
                       seg_line_a[start_segment])


def _table(lines, tag, width, kind):
    """Lines that are each ``tag`` and ``width`` items, as a (lines, width) array of ``kind``;
    None when they are not all so (or an item is not a ``kind``)."""
    if not lines:
        return np.zeros((0, width), dtype=kind)
    items = np.array(" ".join(lines).split())
    if items.size != len(lines) * (width + 1):
        return None
    items = items.reshape(len(lines), width + 1)
    if not np.all(items[:, 0] == tag):  # a line of another width shifted the rest
        return None
    try:
        return items[:, 1:].astype(kind)
    except ValueError:
        return None


def _numbers(items):
    try:
        [float(x) for x in items]
        return True
    except ValueError:
        return False


def _chains(path, a, b, line, n_vertices):
    """Segments ``a[i] → b[i]`` joined into chains : ((points, 2) of [chain's first vertex,
    vertex], in chain order; each chain's first segment). A vertex that two segments leave
    or enter, or a chain that closes on itself, is an error."""
    for arr, what in ((a, "leave"), (b, "enter")):
        twice = np.bincount(arr, minlength=n_vertices)[arr] > 1
        if twice.any():
            k = int(np.argmax(twice))
            raise GuideError(f"{path}, line {int(line[k])}: two polylines {what} vertex {int(arr[k]) + 1}: the curves "
                             "branch there; a guide is one unbranched line.")
    pred = np.full(n_vertices, -1, np.intp)
    pred[b] = a
    seg_of = np.full(n_vertices, -1, np.intp)
    seg_of[a] = np.arange(len(a))
    mask = np.zeros(n_vertices, dtype=bool)
    mask[a] = mask[b] = True
    used = np.flatnonzero(mask)
    # each vertex's chain start and its distance from it, by pointer doubling: the start
    # points at itself
    up = np.where(pred >= 0, pred, np.arange(n_vertices))
    dist = (pred >= 0).astype(np.intp)
    for _ in range(int(np.ceil(np.log2(max(n_vertices, 2)))) + 1):
        dist = dist + dist[up]
        up = up[up]
    loop = used[up[used] != up[up[used]]]
    if loop.size:
        raise GuideError(f"{path}, line {int(line[seg_of[loop[0]]])}: a polyline closes on itself; a guide runs "
                         "from a root to a tip.")
    order = used[np.lexsort((dist[used], up[used]))]
    chain = up[order]
    first_vertex = order[np.r_[True, chain[1:] != chain[:-1]]]
    return np.column_stack([chain, order]), seg_of[first_vertex]


def _read_usd(path: Path, meters_per_unit: float) -> GuideCurves:
    require("pxr")
    from pxr import Sdf, Tf, Usd, UsdGeom

    try:
        layer = Sdf.Layer.OpenAsAnonymous(str(path))  # read afresh, not a layer USD holds from before
    except Tf.ErrorException as e:
        raise GuideError(f"{path}: USD cannot read it ({usd_message(e)}).") from None
    if layer is None:
        raise GuideError(f"{path}: USD cannot read it.")
    others = sorted(set(layer.GetCompositionAssetDependencies()))
    if others:
        raise GuideError(f"{path} brings in other files ({', '.join(shown(repr(o), 60) for o in others[:3])}); a "
                         "guide file must stand alone. Flatten it first: usdcat --flatten IN -o OUT.usda.")
    stage = Usd.Stage.Open(layer, load=Usd.Stage.LoadNone)
    time = Usd.TimeCode.EarliestTime()  # an animated curve's first time sample
    cache = UsdGeom.XformCache(time)
    z_up = UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    scale = float(UsdGeom.GetStageMetersPerUnit(stage)) / meters_per_unit
    points, counts, group, origin = [], [], [], []
    groups: list[tuple[str, ...]] = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.BasisCurves):
            continue
        curves = UsdGeom.BasisCurves(prim)
        p = curves.GetPointsAttr().Get(time)
        n = curves.GetCurveVertexCountsAttr().Get(time)
        p = np.zeros((0, 3)) if p is None else np.array(p, dtype=np.float64).reshape(-1, 3)
        n = np.zeros(0, np.intp) if n is None else np.array(n, dtype=np.intp)
        name = str(prim.GetPath())
        if int(n.sum()) != len(p) or np.any(n < 0):
            raise GuideError(f"{path}: {name} has {len(p)} points but its curveVertexCounts add up to "
                             f"{int(n.sum())}; the file is damaged.")
        matrix = np.array(cache.GetLocalToWorldTransform(prim), dtype=np.float64)
        p = p @ matrix[:3, :3] + matrix[3, :3]  # USD's row vectors
        if z_up:  # a quarter turn about x: z up becomes y up
            p = np.column_stack([p[:, 0], p[:, 2], -p[:, 1]])
        points.append(p * scale)
        counts.append(n)
        group.append(np.full(len(n), len(groups), np.intp))
        origin.append(np.arange(len(n)))
        parts = name.strip("/").split("/")
        groups.append((name,) + tuple("/" + "/".join(parts[:k]) for k in range(len(parts) - 1, 0, -1))
                      + tuple(reversed(parts)))
    if not groups:
        raise GuideError(f"{path} holds no BasisCurves prims; export the guides as curves.")
    return GuideCurves(path, np.concatenate(points), np.concatenate(counts), np.concatenate(group), tuple(groups),
                       np.concatenate(origin))


def usd_message(e: BaseException) -> str:
    """What a USD error says, without its preamble: USD's errors read "Error in 'function'
    at line … in file … : 'what'"."""
    what = (str(e).strip().splitlines() or [""])[-1].split(" : ", 1)[-1].strip("'")
    return shown(what, 160)


@dataclass(frozen=True)
class Boundary:
    """One patch's boundary curves made from guides, in world units.

    ``guides``: the indices (into the chosen guides) it was made from, for messages;
    ``weight``: its size (its root curve's length times its side curves'), to share hairs by;
    ``thickness``: its shell's depth, measured from the guides (a grid), or None.
    """

    u1: NDArray[np.float64]
    u2: NDArray[np.float64]
    v1: NDArray[np.float64]
    v2: NDArray[np.float64]
    guides: tuple[int, ...]
    weight: float
    thickness: float | None = None


def pairs(G: NDArray[np.float64], centre: NDArray[np.float64], *, closed: bool) -> list[Boundary]:
    """The patches between neighbouring guides ``G`` (k, P, 3) of a row (``closed`` False) or
    a ring : list of Boundary, in order along it.

    A row's guides are ordered along the line that fits their roots best; a ring's by their
    angle round its roots' middle, in the plane that fits the roots best. Each patch's root
    and tip curves run from one guide's end to the next one's through a middle point bowed
    round the head: the roots' middle point as far from ``centre`` as the two roots are (on
    average), the tips' as far from the vertical line through it.
    """
    k = len(G)
    need = 3 if closed else 2
    if k < need:
        what = 'use layout = "row" for two' if closed and k == 2 else "choose more curves"
        raise GuideError(f"a {'ring' if closed else 'row'} needs at least {need} guides, and it has {k}: {what}.")
    roots = G[:, 0]
    middle = roots.mean(axis=0)
    _, _, axes = np.linalg.svd(roots - middle, full_matrices=False)
    if closed:
        d = roots - middle
        order = np.argsort(np.arctan2(d @ axes[1], d @ axes[0]), kind="stable")
    else:
        order = np.argsort((roots - middle) @ axes[0], kind="stable")
    links = [(order[i], order[(i + 1) % k]) for i in range(k if closed else k - 1)]
    out = []
    for a, b in links:
        u1 = np.stack([G[a, 0], _bowed(G[a, 0], G[b, 0], centre, horizontal=False), G[b, 0]])
        u2 = np.stack([G[a, -1], _bowed(G[a, -1], G[b, -1], centre, horizontal=True), G[b, -1]])
        weight = _length(u1) * 0.5 * (_length(G[a]) + _length(G[b]))
        out.append(Boundary(u1, u2, G[a].copy(), G[b].copy(), (int(a), int(b)), weight))
    return out


def _bowed(a, b, centre, *, horizontal):
    """The middle of ``a`` and ``b`` moved out to their average distance from ``centre``
    (from the vertical line through it, if ``horizontal``)."""
    mid = 0.5 * (a + b)
    mask = np.array([1.0, 0.0, 1.0]) if horizontal else np.ones(3)
    d = (mid - centre) * mask
    ra, rb = (float(np.linalg.norm((p - centre) * mask)) for p in (a, b))
    r = float(np.linalg.norm(d))
    if r < 1e-9 * max(ra, rb, 1e-300):
        return mid
    return mid + d * (0.5 * (ra + rb) / r - 1.0)


def filled(F: NDArray[np.float64], centre: NDArray[np.float64], thickness: float | None, points: int) -> Boundary:
    """One patch whose shell the guides ``F`` (k, f, 3; finely resampled) fill, its curves of
    ``points`` points : Boundary.

    The guides are ordered across the patch by the main way they differ from each other (the
    first principal component of the whole curves) and split by that order into stations, each
    as many guides. A station's curve is the median of its guides at the same distance along
    them, as far as its longer ones reach (the :data:`REACH` percentile of their lengths, on a
    straight line across the stations): hairs cut
    shorter end inside the shell, as the hairstyle's ``[variation]`` cuts them, and a flyaway
    does not move it. It runs through the middle of the hair's depth. The side curves are the
    first and last stations' carried on to the edges (half a station farther, linearly). The
    depth of the hair at a station and a level is twice the distance between the quartiles of
    the guides there along the surface's normal (hair spread evenly through a layer has them
    half its depth apart); the thickness, when not given, is its median. The
    surface is moved in by half that local depth, against the normal that points away from
    ``centre``: where the guides lie on the skin (their roots), it stays on the skin. With
    fewer than :data:`GRID_MEASURES` guides the thickness is given and the surface moves in by
    half of it.
    """
    k, fine, _ = F.shape
    P = points
    if k < 4:
        raise GuideError(f"a grid needs at least 4 guides to fill a shell, and there {'is' if k == 1 else 'are'} "
                         f"{k}: use layout = \"row\" for guides side by side.")
    if thickness is None and k < GRID_MEASURES:
        raise GuideError(f"a grid of {k} guides is too few to measure its depth (it takes {GRID_MEASURES}); give the "
                         "patch's thickness.")
    G = F[:, np.round(np.linspace(0.0, fine - 1, P)).astype(np.intp)]
    X = (G - G.mean(axis=0)).reshape(k, -1)
    _, _, vt = np.linalg.svd(X, full_matrices=False)
    across = X @ vt[0]
    stations = min(GRID_STATIONS, k // 2)
    rank = np.empty(k, np.intp)
    rank[np.argsort(across, kind="stable")] = np.arange(k)
    station = rank * stations // k
    # each guide at the same distances along as its station's longer guides reach
    lengths = np.linalg.norm(np.diff(F, axis=1), axis=2).sum(axis=1)
    reach = np.array([np.percentile(lengths[station == b], REACH) for b in range(stations)])
    # a straight line through them across the patch: a tip curve that wanders along the hair
    # (from lock to lock) folds the surface where the patch is narrow
    middle = np.arange(stations) + 0.5
    longest = np.array([lengths[station == b].max() for b in range(stations)])
    reach = np.minimum(np.polyval(np.polyfit(middle, reach, 1), middle), longest)
    frac = reach[station][:, None] * np.linspace(0.0, 1.0, P)[None, :] / lengths[:, None]  # (k, P)
    valid = frac <= 1.0 + 1e-9
    x = np.clip(frac, 0.0, 1.0) * (fine - 1)
    i0 = np.minimum(np.floor(x).astype(np.intp), fine - 2)
    w = (x - i0)[..., None]
    rows = np.arange(k)[:, None]
    Q = (1.0 - w) * F[rows, i0] + w * F[rows, i0 + 1]  # (k, P, 3)
    Q[~valid] = np.nan  # past a guide's end
    groups = [Q[station == b] for b in range(stations)]
    # medians, not means: a flyaway or a stray guide does not move them
    S = np.stack([np.nanmedian(q, axis=0) for q in groups])  # (B, P, 3) through the middle
    edge0 = S[0] + 0.5 * (S[0] - S[1])
    edge1 = S[-1] + 0.5 * (S[-1] - S[-2])
    S = np.concatenate([edge0[None], S, edge1[None]])
    normal = _normals(S, centre)
    if k >= GRID_MEASURES:  # the depth the guides show, station by station and level by level
        # hair spread evenly through a layer of depth D has quartiles D/2 apart
        depth = [np.einsum("kpj,pj->kp", q - S[b + 1], normal[b + 1]) for b, q in enumerate(groups)]
        half = np.stack([np.subtract(*np.nanpercentile(d, [75.0, 25.0], axis=0)) for d in depth])  # (B, P)
        half = np.concatenate([half[:1], half, half[-1:]])
        measured = float(2.0 * np.median(half))
        if thickness is None:
            if not measured > 0.0:
                raise GuideError("the guides of this grid all lie in one surface: they give no depth to measure. "
                                 "Give the patch's thickness, or use layout = \"row\".")
            thickness = measured
    else:
        assert thickness is not None  # required with few guides (above)
        half = np.full(S.shape[:2], 0.5 * thickness)
    S = S - half[..., None] * normal
    # the tips: a quadratic across the stations. Their ends wander from lock to lock along
    # the hair, and a tip curve that wanders so folds the surface where the patch is narrow.
    f = np.concatenate([[0.0], (np.arange(stations) + 0.5) / stations, [1.0]])
    fit = np.polynomial.polynomial.polyfit(f[1:-1], S[1:-1, -1], 2)
    S[:, -1] = np.polynomial.polynomial.polyval(f, fit).T
    # the root and tip curves through the stations' ends, ACROSS points evenly along them
    u1, u2 = (_evenly(S[:, j], np.array([len(S)]), ACROSS)[0][0] for j in (0, -1))
    weight = _length(S[:, 0]) * 0.5 * (_length(S[0]) + _length(S[-1]))
    return Boundary(u1, u2, S[0].copy(), S[-1].copy(), tuple(range(k)), weight, thickness)


def _normals(S, centre):
    """Unit normals of a grid of points ``S`` (B, P, 3), across × along, each turned to point
    away from ``centre``."""
    across = np.gradient(S, axis=0)
    along = np.gradient(S, axis=1)
    n = np.cross(across, along)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    return np.where((np.einsum("bpj,bpj->bp", n, S - centre) < 0.0)[..., None], -n, n)


def _length(points):
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
