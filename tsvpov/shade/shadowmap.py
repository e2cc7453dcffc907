"""Light-aware self-shadow: how much hair and head lie between each strand sample and each light.

§4.2's shadow depends only on how deep a sample lies in its shell, wherever the light is.
The authors' own follow-up, *Opacity Shadow Maps* (Kim & Neumann 2001), shadows hair from
the light instead; this module does that, in tsvpov rather than in POV-Ray, for every light
and every patch at once (docs/paper-notes.md, note 21):

1. Each light looks at the hair through a square map perpendicular to the line from the
   light to the hair's centre, cut into ``SHADOW_SLICES`` slices by distance from the light.
2. Every strand segment (between two samples) adds to the map cell it falls in (bilinear
   across the map, by slice in depth) the number of times a ray from the light crosses it:
   its projected area ``2 r ℓ sin θ`` (radius, length, angle to the ray) over the cell's
   area at that distance. A running sum over the slices gives, for each cell and depth, the
   expected number of hairs a ray from the light crosses before it gets there.
3. Each sample reads that count at its own place and one slice nearer the light (so
   that the hair of its own slice does not shadow it), interpolated; its
   transmittance from the hair is ``exp(−opacity · crossings)``, ``opacity`` being the
   optical thickness of one hair crossed (§4.2's ``Th``, per hair, along a ray from the
   light rather than along the shell's depth).
4. The head is an occluder: its triangles are drawn into a depth map over the same square
   (the distance from the light to its nearest surface at each node); a sample farther
   along than that by more than ``HEAD_BIAS`` is in the head's shadow, fully so
   ``HEAD_SOFTNESS`` farther, compared at the four nodes around it and blended
   (percentage-closer filtering), so that no cell's edge shows in the shadow's.

The cost is linear in the segments: per light, one pass over the samples for the map's
extent, one for the head's shadow, one laying the segments down and one gathering eight map
values per sample (loops compiled in :mod:`tsvpov.shade.kernels`), plus drawing the head's
triangles once.
"""

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.geometry.head import Mesh, covered_nodes
from tsvpov.shade.kernels import kernels
from tsvpov.shade.lights import Light
from tsvpov.util.progress import counter
from tsvpov.util.threads import in_parallel

#: The shadow shading multiplies: §4.2's depth in the shell (the paper's), or the hair and
#: the head between each sample and each light (this module).
SHADOW_MODES = ("tsv", "lights")
#: Cells across each light's map, and slices in depth.
SHADOW_MAP_SIZE = 256
SHADOW_SLICES = 64
#: Cells across the head map (a depth map of the head over the same square).
HEAD_MAP_SIZE = 256
#: Cells across the skin's map: the hair in front of the head's first surface, without
#: slices, over the same square (:mod:`tsvpov.shade.skin` reads it).
SKIN_MAP_SIZE = 1024
#: How far past the head's first surface a sample must lie to be in its shadow (world
#: units): roots sit 0.002 above the scalp and must not shadow themselves.
HEAD_BIAS = 0.02
#: Over how much more distance the head's shadow deepens from none to full.
HEAD_SOFTNESS = 0.05
#: The map reaches this fraction beyond the hair's extent on each side.
MARGIN = 0.02
#: The most points one segment is laid down as on a map.
MAX_PIECES = 8


@dataclass(frozen=True)
class LightPaths:
    """What lies between each strand sample and each light.

    Attributes
    ----------
    crossings : (n, K, lights) float32
        The expected number of hairs a ray from the light crosses before the sample.
    head : (n, K, lights) float32
        The share of the light the head leaves it, 0 to 1.
    """

    crossings: NDArray[np.float32]
    head: NDArray[np.float32]
    #: The same for the ``probes`` asked for, as (m, 1) samples on the head's surface; None
    #: if none were.
    probes: "LightPaths | None" = None

    def through(self, opacity: float) -> NDArray[np.float64]:
        """The share of each light that reaches each sample when one hair crossed has
        optical thickness ``opacity`` : (n, K, lights) float64."""
        return np.exp(-opacity * self.crossings.astype(np.float64)) * self.head


def light_paths(points: ArrayLike, radius: ArrayLike, lights: Sequence[Light], *, head: Mesh | None = None,
                size: int = SHADOW_MAP_SIZE, slices: int = SHADOW_SLICES, head_size: int = HEAD_MAP_SIZE,
                hair: bool = True, probes: ArrayLike | None = None, thickness: ArrayLike | None = None,
                progress: Callable[[int, int], object] | None = None) -> LightPaths:
    """The hair and head between each strand sample and each light : LightPaths.

    Parameters
    ----------
    points : (n, K, 3) float64
        World-space strand samples, every patch together.
    radius : (K,) float64
        Strand radius per sample.
    lights : sequence of objects with ``position`` (3,)
    thickness : (n,) float64 or None
        Each strand's radius as a share of ``radius`` (None: all 1).
    head : Mesh or None
        The occluding head.
    size, slices, head_size : int
        Map resolution (see the module constants).
    hair : bool
        False: count no hair (every crossing 0), only the head.
    probes : (m, 3) float64 or None
        Points on the head's surface (:mod:`tsvpov.shade.skin`), into ``LightPaths.probes``:
        their crossings count the hair in front of the head's first surface as the light
        sees it (all the hair, without a head), on a map of ``SKIN_MAP_SIZE`` cells
        across the same square without slices, finer than the hair's own: a parting or
        a hairline is narrower than the hair's cells.
    progress : callable(done, total) or None
        Told the work done as each block of strands is (a block through one pass over the
        strands for one light: framing the map, laying the hair on it, looking it up, the
        head's shadow).
    """
    # single precision: a map cell is a thousandth of the hair's extent, far coarser than
    # float32's resolution, and the arrays are the size of the groom
    points = np.asarray(points, dtype=np.float32)
    radius = np.asarray(radius, dtype=np.float32)
    n, K, _ = points.shape
    crossings = np.zeros((n, K, len(lights)), dtype=np.float32)
    shown = np.ones((n, K, len(lights)), dtype=np.float32)
    at = None if probes is None else np.asarray(probes, dtype=np.float32).reshape(-1, 1, 3)
    probed = None if at is None else LightPaths(np.zeros((len(at), 1, len(lights)), dtype=np.float32),
                                                np.ones((len(at), 1, len(lights)), dtype=np.float32))
    if n == 0:
        return LightPaths(crossings, shown, probed)
    width = radius[:-1] + radius[1:]  # 2 r at each segment's midpoint
    share = None if thickness is None else np.asarray(thickness, dtype=np.float32)
    ones = np.ones(n, dtype=np.float32)
    # strands a block at a time: a light's work holds a few arrays of one block, not of the groom
    blocks = [slice(a, a + STRANDS_PER_BLOCK) for a in range(0, n, STRANDS_PER_BLOCK)]
    passes = 1 + (2 if hair else 0) + (1 if head is not None else 0)
    done = counter(progress, len(lights) * passes * n)

    def one(i):  # one light's map; the lights' maps are made side by side
        origin = np.asarray(lights[i].position, dtype=np.float32)
        view = _View(origin, points, size, slices, blocks, done=done)
        surface = None
        if head is not None:  # first: the skin's map counts only the hair in front of the head
            surface = view.head_surface(head, head_size)
            for rows in blocks:
                shown[rows, :, i] = 1.0 - view.behind(surface, head_size, points[rows])
                done(len(shown[rows]))
            if probed is not None:
                probed.head[:, :, i] = 1.0 - view.behind(surface, head_size, at)
        if hair:
            grid = np.zeros((size + 1) * (size + 1) * slices)
            fine = None if probed is None else view.finer(SKIN_MAP_SIZE)
            skin = None if fine is None else np.zeros((SKIN_MAP_SIZE + 1) ** 2)
            for rows in blocks:
                # the hair in front of the head's first surface, for the skin's map
                front = None if fine is None else np.ascontiguousarray(shown[rows, :, i])
                view.lay(grid, points[rows], width, ones[rows] if share is None else share[rows], fine, skin, front)
                done(len(points[rows]))
            counts = view.crossings(grid)
            for rows in blocks:
                crossings[rows, :, i] = view.look_up(counts, points[rows])
                done(len(crossings[rows]))
            if fine is not None:
                probed.crossings[:, :, i] = fine.look_up(fine.crossings(skin), at, ahead=1.0)

    in_parallel(one, range(len(lights)))
    return LightPaths(crossings, shown, probed)


#: Strands whose map coordinates are worked out at once.
STRANDS_PER_BLOCK = 8192


class _View:
    """One light's view of the hair: map coordinates ``(x, y)`` on the plane at distance 1
    along the axis from the light to the hair's centre, ``depth`` along that axis and
    ``dist`` from the light, worked out for a block of strands at a time."""

    def __init__(self, origin, points, size, slices, blocks, done=lambda n: None):
        self.origin = origin
        f = points.reshape(-1, 3).mean(axis=0, dtype=np.float64) - origin
        norm = np.linalg.norm(f)
        f = f / norm if norm > 1e-9 else np.array([0.0, 0.0, -1.0])  # a light at the hair's centre
        helper = np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        a = np.cross(helper, f)
        a /= np.linalg.norm(a)
        self.axes = np.stack([a, np.cross(f, a), f]).astype(points.dtype)
        # the map's extent (over the samples in front of the light, all of them if none is)
        # and how far each segment reaches across it, a block at a time
        extent = np.array([np.inf, np.inf, -np.inf, -np.inf] * 2 + [np.inf, -np.inf])
        frame = np.concatenate([self.axes.astype(np.float64).ravel(), self.origin])
        reach = []
        for rows in blocks:
            r = np.empty((len(points[rows]), points.shape[1] - 1), dtype=np.float32)
            kernels().extent(points[rows], frame, extent, r)
            reach.append(r)
            done(len(r))
        lo, hi, any_lo, any_hi = extent[0:2], extent[2:4], extent[4:6], extent[6:8]
        near, far = float(extent[8]), float(extent[9])
        if not np.all(np.isfinite(lo)):
            lo, hi = any_lo, any_hi
        span = float(max(hi - lo)) * (1.0 + 2.0 * MARGIN) + 1e-12
        self.lo = tuple(float(c) for c in 0.5 * (lo + hi) - 0.5 * span)  # Python floats: keep float32 maps
        self.cell = span / size
        self.size = size
        self.near = near
        self.slab = max(far - self.near, 1e-12) * (1.0 + 1e-9) / slices
        self.slices = slices
        # a segment longer than a cell on the map is laid down as several points along it, as
        # many as the longest segments (95th percentile) need, at most MAX_PIECES
        reach = np.concatenate([r.ravel() for r in reach]) / np.float32(self.cell)
        self.pieces = int(np.clip(np.ceil(np.percentile(reach, 95)), 1, MAX_PIECES))

    def finer(self, size):
        """This view with ``size`` cells across the same square and one slice holding all
        depths: a map of everything in front of a surface."""
        view = copy.copy(self)
        view.size, view.cell = size, self.cell * self.size / size
        view.slab, view.slices = self.slab * self.slices, 1
        view.pieces = min(2 * MAX_PIECES, self.pieces * -(-size // self.size))
        return view

    def _frame(self, cell):
        """The view as the kernels take it : (17,) float64 — the axes (row by row), the
        light, the map's corner, the cell ``cell``, the nearest distance and the slab."""
        return np.concatenate([self.axes.astype(np.float64).ravel(), self.origin.astype(np.float64),
                               [self.lo[0], self.lo[1], cell, self.near, self.slab]])

    @staticmethod
    def _coordinates(v):
        depth = v[2]
        safe = np.where(depth > 1e-12, depth, 1e-12)
        return v[0] / safe, v[1] / safe, depth, np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])

    def lay(self, grid, points, width, share, fine=None, fine_grid=None, front=None):
        """Add to the flat ``grid`` (nodes, nodes, slices) the crossings of a block of
        strands' segments: each segment's area across the ray from the light, ``2 r ℓ
        sin(segment, ray)`` (``width`` the 2 r of each segment, times the strand's
        ``share``), laid down as :attr:`pieces` points along it, each on its nearest node.
        With ``fine`` (a :meth:`finer` view), the same onto its ``fine_grid``, times how
        much of each segment is ``front`` (b, K) of the head."""
        kernels().lay(points, width, share, self._frame(self.cell), self.pieces, self.size, self.slices, grid,
                      front if front is not None else np.zeros((0, 0), dtype=np.float32),
                      fine.cell if fine is not None else 1.0, fine.pieces if fine is not None else 0,
                      fine.size if fine is not None else 0,
                      fine_grid if fine_grid is not None else np.zeros(0))

    def crossings(self, grid):
        """The expected crossings a ray from the light meets before each map node and depth
        boundary : (size + 1, size + 1, slices + 1).

        The splatted map is blurred by a 1-2-1 filter across, so that strands finer than a
        cell shadow evenly rather than in stripes, then summed along the slices.
        """
        nodes = self.size + 1
        counts = np.empty((nodes, nodes, self.slices + 1))
        kernels().crossings(grid.reshape(nodes, nodes, self.slices), counts)
        return counts

    def look_up(self, counts, points, ahead=-1.0):
        """Crossings in front of each sample of a block of ``points`` (b, K, 3), interpolated across the map and in
        depth, read ``ahead`` slices farther from the light than the sample : (b, K).

        Strand samples read a slice nearer the light (−1), so that a sample does not shadow
        itself (a shadow map's bias); points on a surface with nothing behind them read
        their own slice whole (+1).

        Points off the map (beyond the hair's extent across the light's view) have no hair
        in front of them.
        """
        out = np.empty(points.shape[:2], dtype=np.float32)
        kernels().look_up(counts, points, self._frame(self.cell), ahead, out)
        return out

    def head_surface(self, head, size):
        """The distance from the light to the head's nearest surface at the nodes of a grid
        of ``size`` cells over the map, ``inf`` where the head is not : flat (size + 1)²
        float64.

        The head's triangles are drawn into the grid (a depth buffer): each node inside a
        triangle's projection takes the distance interpolated from its corners, the nearest
        triangle's.
        """
        nodes = size + 1
        cell = self.cell * self.size / size
        v = (self.axes.astype(np.float64) @ head.vertices.T) - (self.axes.astype(np.float64) @ self.origin)[:, None]
        x, y, depth, dist = self._coordinates(v)
        gx, gy = (x - self.lo[0]) / cell, (y - self.lo[1]) / cell
        faces = head.faces[np.all(depth[head.faces] > 1e-9, axis=1)]  # the triangles in front of the light
        tx, ty, td = gx[faces], gy[faces], dist[faces]  # (f, 3) each
        surface = np.full(nodes * nodes, np.inf)
        px, py, tri, b1, b2 = covered_nodes(tx, ty, nodes)
        d = td[tri, 0] + b1 * (td[tri, 1] - td[tri, 0]) + b2 * (td[tri, 2] - td[tri, 0])
        np.minimum.at(surface, px * nodes + py, d)
        return surface

    def behind(self, surface, size, points):
        """How far each sample of a block of ``points`` (b, K, 3) is in the head's shadow, 0
        to 1 : (b, K).

        Percentage-closer: the sample is compared with the head's surface at each of the
        four nodes around it, and the four answers blended bilinearly, so that the shadow's
        edge moves smoothly across a cell.
        """
        out = np.empty(points.shape[:2], dtype=np.float32)
        kernels().behind(surface.reshape(size + 1, size + 1), points, self._frame(self.cell * self.size / size),
                         HEAD_BIAS, HEAD_SOFTNESS, out)
        return out
