"""The shading's loops, compiled with Numba (the ``[render]`` extra).

:mod:`tsvpov.shade.shadowmap`, :mod:`~tsvpov.shade.sky`, :mod:`~tsvpov.shade.skin` and
:mod:`~tsvpov.shade.fibre` describe what is computed; the parts of it that visit every
segment or sample once each, with a few scattered reads and writes per visit, run here as
plain loops: laying the segments onto a light's map or into the sky's cells, reading a map
(or the head's depth map, the sky's grid, the fibre's tables) at the samples, spreading the
skin's samples onto its grid. In NumPy each of these was a dozen passes over arrays the size
of the groom; compiled, one pass and no temporaries (``bench/bench_shading.py`` measures the
stage both ways).

Every kernel is serial and visits its input in order, so its sums come out the same on
every run; the callers run one kernel per light on threads (``nogil``). Compiled code is
cached beside this file (or in the user's cache when this folder is read-only; compiled in
every run when neither can be written), so only the first run after an install pays the
compilation, about five seconds (``make setup`` pays it once by shading a small groom);
later runs load the kernels from the cache in under a second.
"""

import threading
from types import ModuleType

import numpy as np

from tsvpov.util.extras import require

_compiled: dict[str, object] = {}
_compiling = threading.Lock()


def kernels() -> "Kernels":
    """The compiled kernels (compiled, or loaded from the cache, on first use, once for all
    threads) : Kernels, or :class:`~tsvpov.util.extras.MissingExtra` naming the extra to
    install."""
    with _compiling:
        if "k" not in _compiled:
            _compiled["k"] = Kernels(require("numba"))
        return _compiled["k"]  # type: ignore[return-value]


class Kernels:
    """The kernels, compiled by ``numba``; each is documented where it is defined."""

    def __init__(self, numba: ModuleType):
        def jit(function):
            try:
                return numba.njit(cache=True, nogil=True, error_model="numpy")(function)
            except RuntimeError:  # nowhere to cache (this folder and the user's cache read-only)
                return numba.njit(cache=False, nogil=True, error_model="numpy")(function)

        self.extent = jit(_extent)
        self.lay = jit(_lay)
        self.crossings = jit(_crossings)
        self.look_up = jit(_look_up)
        self.behind = jit(_behind)
        self.trilinear = jit(_trilinear)
        self.sky_cells = jit(_sky_cells)
        self.spread = jit(_spread)
        self.table = jit(_table)


# The light's view of a point p, in the kernels below: v = A (p − o) for the view's axes A
# (rows) and the light o; its map coordinates x = v0 / v2, y = v1 / v2 (v2 held above 1e-12),
# its depth v2 along the view and its distance |v| from the light. ``frame`` holds A row by
# row, o, the map's corner (x, y), the cell, the nearest distance and the depth of a slice:
# (17,) float64. Written out in each kernel: a helper would have to be compiled before them.


def _extent(points, frame, extent, reach):
    """The map's extent over a block of strands, into ``extent`` (10,) float64, which it
    widens: the smallest and largest x and y of the samples in front of the light (depth >
    0), the same of all samples, the nearest and farthest distance; and ``reach[i, j]``, how
    far segment ``j`` of strand ``i`` reaches across the map (in map units).

    points : (b, K, 3) float32; frame : (12,) float64 (the axes and the light); reach :
    (b, K − 1) float32.
    """
    for i in range(points.shape[0]):
        px, py = 0.0, 0.0
        for j in range(points.shape[1]):
            dx, dy, dz = points[i, j, 0] - frame[9], points[i, j, 1] - frame[10], points[i, j, 2] - frame[11]
            vx = frame[0] * dx + frame[1] * dy + frame[2] * dz
            vy = frame[3] * dx + frame[4] * dy + frame[5] * dz
            vz = frame[6] * dx + frame[7] * dy + frame[8] * dz
            safe = vz if vz > 1e-12 else 1e-12
            x, y, dist = vx / safe, vy / safe, np.sqrt(vx * vx + vy * vy + vz * vz)
            if vz > 0.0:
                extent[0], extent[1] = min(extent[0], x), min(extent[1], y)
                extent[2], extent[3] = max(extent[2], x), max(extent[3], y)
            extent[4], extent[5] = min(extent[4], x), min(extent[5], y)
            extent[6], extent[7] = max(extent[6], x), max(extent[7], y)
            extent[8], extent[9] = min(extent[8], dist), max(extent[9], dist)
            if j > 0:
                reach[i, j - 1] = np.sqrt((x - px) ** 2 + (y - py) ** 2)
            px, py = x, y


def _lay(points, width, share, frame, pieces, size, slices, grid, front, fine_cell, fine_pieces, fine_size,
         fine_grid):
    """Lay each segment of a block of strands onto a light's map: its area across the ray
    from the light to its middle, ``a = width[j] · share[i] · ℓ · sin(segment, ray)``, over
    the area of a cell at its depth, added to the flat ``grid`` ((size + 1)² nodes ×
    ``slices``) at ``pieces`` points along it, each on its nearest node and in its slice.
    With ``fine_size`` > 0, also onto ``fine_grid`` ((fine_size + 1)² nodes, one slice, cells
    of ``fine_cell``) at ``fine_pieces`` points, ``a`` times the mean of ``front`` (b, K) at
    the segment's ends: the hair in front of the head.

    points : (b, K, 3) float32; width : (K − 1,) float32; share : (b,) float32.
    """
    lo_x, lo_y, cell, near, slab = frame[12], frame[13], frame[14], frame[15], frame[16]
    nodes, fine_nodes = size + 1, fine_size + 1
    for i in range(points.shape[0]):
        ux = uy = uz = 0.0
        for j in range(points.shape[1]):
            dx, dy, dz = points[i, j, 0] - frame[9], points[i, j, 1] - frame[10], points[i, j, 2] - frame[11]
            vx = frame[0] * dx + frame[1] * dy + frame[2] * dz
            vy = frame[3] * dx + frame[4] * dy + frame[5] * dz
            vz = frame[6] * dx + frame[7] * dy + frame[8] * dz
            if j > 0:
                sx, sy, sz = vx - ux, vy - uy, vz - uz
                mx, my, mz = 0.5 * (vx + ux), 0.5 * (vy + uy), 0.5 * (vz + uz)
                length = np.sqrt(sx * sx + sy * sy + sz * sz)
                along = (sx * mx + sy * my + sz * mz) / (length * np.sqrt(mx * mx + my * my + mz * mz)) \
                    if length > 0.0 else 0.0
                area = width[j - 1] * share[i] * length * np.sqrt(min(max(1.0 - along * along, 0.0), 1.0))
                if mz > 0.0 and area != 0.0:
                    s0, s1 = (uz if uz > 1e-12 else 1e-12), (vz if vz > 1e-12 else 1e-12)
                    x0, y0, x1, y1 = ux / s0, uy / s0, vx / s1, vy / s1
                    d0 = np.sqrt(ux * ux + uy * uy + uz * uz)
                    d1 = np.sqrt(vx * vx + vy * vy + vz * vz)
                    gx0, gy0, gx1, gy1 = (x0 - lo_x) / cell, (y0 - lo_y) / cell, (x1 - lo_x) / cell, (y1 - lo_y) / cell
                    gz0, gz1 = (d0 - near) / slab, (d1 - near) / slab
                    w = area / (pieces * (cell * mz) ** 2)
                    for piece in range(pieces):
                        f = (piece + 0.5) / pieces
                        ix = min(max(int(np.rint(gx0 + f * (gx1 - gx0))), 0), size)
                        iy = min(max(int(np.rint(gy0 + f * (gy1 - gy0))), 0), size)
                        z = gz0 + f * (gz1 - gz0)
                        k = min(int(z) if z > 0.0 else 0, slices - 1)
                        grid[(ix * nodes + iy) * slices + k] += w
                    if fine_size > 0:
                        wf = area * 0.5 * (front[i, j - 1] + front[i, j]) / (fine_pieces * (fine_cell * mz) ** 2)
                        if wf != 0.0:
                            fx0, fy0 = (x0 - lo_x) / fine_cell, (y0 - lo_y) / fine_cell
                            fx1, fy1 = (x1 - lo_x) / fine_cell, (y1 - lo_y) / fine_cell
                            for piece in range(fine_pieces):
                                f = (piece + 0.5) / fine_pieces
                                ix = min(max(int(np.rint(fx0 + f * (fx1 - fx0))), 0), fine_size)
                                iy = min(max(int(np.rint(fy0 + f * (fy1 - fy0))), 0), fine_size)
                                fine_grid[ix * fine_nodes + iy] += wf
            ux, uy, uz = vx, vy, vz


def _crossings(grid, counts):
    """``counts[i, j, k]``: the sum of ``grid`` ((nodes, nodes, slices) float64) over the
    slices before ``k``, after a 1-2-1 filter along both map axes that keeps the sum (the
    edge nodes reflected): ``counts`` is (nodes, nodes, slices + 1) float64."""
    nx, ny, slices = grid.shape
    across = np.empty_like(grid)
    for i in range(nx):
        before, after = max(i - 1, 0), min(i + 1, nx - 1)
        for j in range(ny):
            for k in range(slices):
                across[i, j, k] = 0.5 * grid[i, j, k] + 0.25 * grid[before, j, k] + 0.25 * grid[after, j, k]
    for i in range(nx):
        for j in range(ny):
            before, after = max(j - 1, 0), min(j + 1, ny - 1)
            total = 0.0
            counts[i, j, 0] = 0.0
            for k in range(slices):
                total += 0.5 * across[i, j, k] + 0.25 * across[i, before, k] + 0.25 * across[i, after, k]
                counts[i, j, k + 1] = total


def _look_up(counts, points, frame, ahead, out):
    """``out[i, j]``: the crossings in front of each sample, ``counts`` ((nodes, nodes,
    slices + 1) float64) read bilinearly across the map and linearly in depth, ``ahead``
    slices farther from the light than the sample; 0 off the map or behind the light.

    points : (b, K, 3) float32; out : (b, K) float32.
    """
    nodes, depths = counts.shape[0], counts.shape[2]
    size, slices = nodes - 1, depths - 1
    lo_x, lo_y, cell, near, slab = frame[12], frame[13], frame[14], frame[15], frame[16]
    hi_x, hi_y = lo_x + cell * size, lo_y + cell * size
    for i in range(points.shape[0]):
        for j in range(points.shape[1]):
            dx, dy, dz = points[i, j, 0] - frame[9], points[i, j, 1] - frame[10], points[i, j, 2] - frame[11]
            vx = frame[0] * dx + frame[1] * dy + frame[2] * dz
            vy = frame[3] * dx + frame[4] * dy + frame[5] * dz
            vz = frame[6] * dx + frame[7] * dy + frame[8] * dz
            safe = vz if vz > 1e-12 else 1e-12
            x, y = vx / safe, vy / safe
            if not (vz > 0.0 and lo_x <= x <= hi_x and lo_y <= y <= hi_y):
                out[i, j] = 0.0
                continue
            gx = min(max((x - lo_x) / cell, 0.0), size - 1e-9)
            gy = min(max((y - lo_y) / cell, 0.0), size - 1e-9)
            z = min(max((np.sqrt(vx * vx + vy * vy + vz * vz) - near) / slab + ahead, 0.0), slices)
            ix, iy = min(int(gx), size - 1), min(int(gy), size - 1)
            k = min(int(z), slices - 1)
            fx, fy, fz = gx - ix, gy - iy, z - k
            total = 0.0
            for dk, wz in ((0, 1.0 - fz), (1, fz)):
                a, c = counts[ix, iy, k + dk], counts[ix + 1, iy, k + dk]
                d, e = counts[ix, iy + 1, k + dk], counts[ix + 1, iy + 1, k + dk]
                total += wz * ((a + fx * (c - a)) * (1.0 - fy) + (d + fx * (e - d)) * fy)
            out[i, j] = total


def _behind(surface, points, frame, bias, softness, out):
    """``out[i, j]``: how far each sample is in the shadow of the surface whose distance
    from the light ``surface`` ((nodes, nodes) float64 over the map, cells of the frame's
    cell; ``inf`` where there is none) holds: compared at the four nodes around it, each
    answer ``clip((dist − surface − bias) / softness, 0, 1)``, blended bilinearly; 0 behind
    the light.

    points : (b, K, 3) float32; out : (b, K) float32.
    """
    size = surface.shape[0] - 1
    lo_x, lo_y, cell = frame[12], frame[13], frame[14]
    for i in range(points.shape[0]):
        for j in range(points.shape[1]):
            dx, dy, dz = points[i, j, 0] - frame[9], points[i, j, 1] - frame[10], points[i, j, 2] - frame[11]
            vx = frame[0] * dx + frame[1] * dy + frame[2] * dz
            vy = frame[3] * dx + frame[4] * dy + frame[5] * dz
            vz = frame[6] * dx + frame[7] * dy + frame[8] * dz
            if not vz > 0.0:
                out[i, j] = 0.0
                continue
            gx = min(max((vx / vz - lo_x) / cell, 0.0), size - 1e-9)
            gy = min(max((vy / vz - lo_y) / cell, 0.0), size - 1e-9)
            ix, iy = min(int(gx), size - 1), min(int(gy), size - 1)
            fx, fy = gx - ix, gy - iy
            d = np.sqrt(vx * vx + vy * vy + vz * vz) - bias
            total = 0.0
            for px, py, w in ((0, 0, (1.0 - fx) * (1.0 - fy)), (1, 0, fx * (1.0 - fy)),
                              (0, 1, (1.0 - fx) * fy), (1, 1, fx * fy)):
                total += w * min(max((d - surface[ix + px, iy + py]) / softness, 0.0), 1.0)
            out[i, j] = total


def _trilinear(grid, g, out):
    """``out[p]``: ``grid`` ((X, Y, Z, C) float32) read trilinearly at the fractional cell
    coordinates ``g[p]`` ((P, 3) float32), held at the edge cells' values beyond them.

    out : (P, C) float32.
    """
    shape_x, shape_y, shape_z, channels = grid.shape
    for p in range(g.shape[0]):
        x = min(max(g[p, 0], 0.0), shape_x - 1.0)
        y = min(max(g[p, 1], 0.0), shape_y - 1.0)
        z = min(max(g[p, 2], 0.0), shape_z - 1.0)
        ix, iy, iz = int(x), int(y), int(z)
        fx, fy, fz = x - ix, y - iy, z - iz
        jx, jy, jz = min(ix + 1, shape_x - 1), min(iy + 1, shape_y - 1), min(iz + 1, shape_z - 1)
        for c in range(channels):
            out[p, c] = ((grid[ix, iy, iz, c] * (1 - fz) + grid[ix, iy, jz, c] * fz) * (1 - fy)
                         + (grid[ix, jy, iz, c] * (1 - fz) + grid[ix, jy, jz, c] * fz) * fy) * (1 - fx) \
                + ((grid[jx, iy, iz, c] * (1 - fz) + grid[jx, iy, jz, c] * fz) * (1 - fy)
                   + (grid[jx, jy, iz, c] * (1 - fz) + grid[jx, jy, jz, c] * fz) * fy) * fx


def _sky_cells(points, radius, thickness, loss, lo, cell, axes, crossed, weight, lost):
    """Lay each segment into the cell of its midpoint in a grid from ``lo`` of cubes of side
    ``cell`` (``crossed.shape[1:]`` cells, the outer ones holding what lies beyond): add its
    area ``a = 2 r ℓ`` (``r`` the radius times the strand's thickness) to ``weight``, ``a`` times its mean loss per channel to ``lost`` and,
    for each unit direction ``axes[d]``, its area across it ``a · sin(segment, axes[d])`` to
    ``crossed[d]``.

    points : (n, K, 3) float32; radius : (K,) float32; thickness : (n,) float32; loss : (n, K, C) float32 (broadcast
    or not); lo : (3,) float64; axes : (D, 3) float64; crossed : (D, X, Y, Z) float64;
    weight : (X, Y, Z) float64; lost : (C, X, Y, Z) float64.
    """
    n, K = points.shape[0], points.shape[1]
    shape = weight.shape
    for i in range(n):
        for j in range(K - 1):
            sx = points[i, j + 1, 0] - points[i, j, 0]
            sy = points[i, j + 1, 1] - points[i, j, 1]
            sz = points[i, j + 1, 2] - points[i, j, 2]
            length = np.sqrt(sx * sx + sy * sy + sz * sz)
            scale = 1.0 / max(length, 1e-12)
            ux, uy, uz = sx * scale, sy * scale, sz * scale
            cx = min(max(int((0.5 * (points[i, j + 1, 0] + points[i, j, 0]) - lo[0]) / cell), 0), shape[0] - 1)
            cy = min(max(int((0.5 * (points[i, j + 1, 1] + points[i, j, 1]) - lo[1]) / cell), 0), shape[1] - 1)
            cz = min(max(int((0.5 * (points[i, j + 1, 2] + points[i, j, 2]) - lo[2]) / cell), 0), shape[2] - 1)
            area = (radius[j] + radius[j + 1]) * thickness[i] * length
            weight[cx, cy, cz] += area
            for ch in range(lost.shape[0]):
                lost[ch, cx, cy, cz] += area * 0.5 * (loss[i, j, ch] + loss[i, j + 1, ch])
            for d in range(axes.shape[0]):
                cos = ux * axes[d, 0] + uy * axes[d, 1] + uz * axes[d, 2]
                crossed[d, cx, cy, cz] += area * np.sqrt(min(max(1.0 - cos * cos, 0.0), 1.0))


def _spread(points, lo, cell, values, weight, total):
    """Spread each point's ``values`` onto the eight nodes of its cell in a grid of nodes
    ``cell`` apart from ``lo``, by its trilinear weights: ``weight`` gets the weights,
    ``total`` the weighted values; a point beyond the grid's last cells counts as on them.

    points : (s, 3) float64; lo : (3,) float64; values : (s, C) float64;
    weight : (X, Y, Z) float64; total : (X, Y, Z, C) float64.
    """
    last_x, last_y, last_z = weight.shape[0] - 2, weight.shape[1] - 2, weight.shape[2] - 2
    for p in range(points.shape[0]):
        gx, gy, gz = (points[p, 0] - lo[0]) / cell, (points[p, 1] - lo[1]) / cell, (points[p, 2] - lo[2]) / cell
        # (held inside the grid all the same: no write may land outside it)
        ix = min(max(int(np.floor(gx)), 0), last_x)
        iy = min(max(int(np.floor(gy)), 0), last_y)
        iz = min(max(int(np.floor(gz)), 0), last_z)
        fx = min(max(gx - ix, 0.0), 1.0)
        fy = min(max(gy - iy, 0.0), 1.0)
        fz = min(max(gz - iz, 0.0), 1.0)
        for dx in range(2):
            wx = fx if dx else 1.0 - fx
            for dy in range(2):
                wy = fy if dy else 1.0 - fy
                for dz in range(2):
                    w = wx * wy * (fz if dz else 1.0 - fz)
                    weight[ix + dx, iy + dy, iz + dz] += w
                    for c in range(values.shape[1]):
                        total[ix + dx, iy + dy, iz + dz, c] += w * values[p, c]


def _table(table, gx, gy, out):
    """``out[p]``: the rows of ``table`` ((X, Y, C) float32) read bilinearly at the
    fractional node coordinates ``gx[p], gy[p]`` (≥ 0; the last cell's beyond it).

    gx, gy : (P,) float; out : (P, C) float.
    """
    last_x, last_y = table.shape[0] - 2, table.shape[1] - 2
    for p in range(gx.shape[0]):
        ix, iy = min(int(gx[p]), last_x), min(int(gy[p]), last_y)
        fx, fy = gx[p] - ix, gy[p] - iy
        for c in range(table.shape[2]):
            a, b = table[ix, iy, c], table[ix + 1, iy, c]
            d, e = table[ix, iy + 1, c], table[ix + 1, iy + 1, c]
            out[p, c] = (a + fx * (b - a)) * (1 - fy) + (d + fx * (e - d)) * fy
