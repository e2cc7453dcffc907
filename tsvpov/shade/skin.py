"""The hair's shadow on the skin, from the same light maps that shadow the hair.

POV-Ray would shadow the head with the hair's own geometry: every hair a hard-edged
opaque shadow, so that under a sparse hairline, or beside locks pressed onto the scalp, the
skin goes as dark as under a thick lock. In the ``lights`` shadow mode the hair already
knows how much hair lies between any point and each light (:mod:`tsvpov.shade.shadowmap`);
this module reads the same maps on the head's surface (docs/paper-notes.md, note 21), so
that the skin gets the light that passes between the hairs, as much as their number lets
through:

1. The head's triangles that lie within the hair's reach are sampled on a barycentric
   lattice finer than a cell of a grid over that region (``SKIN_CELLS`` along its
   longest side), each sample with its interpolated normal.
2. Each sample reads, for each light, the hairs crossed before the head's first surface
   (a map of its own, finer than the hair's and without slices) and the head's own
   shadow, so that light ``i`` reaches it as ``T_i = exp(−crossings · loss)`` per colour
   channel, ``loss`` being the share one hair stops: for the fibre model all of it (what a
   fibre sends on through itself is spread by tens of degrees, out of the narrow shadow
   of a lock onto skin beyond it), for Kajiya-Kay ``hair_opacity``.
3. The head's surface is lit by the template's finish, ``ambient`` plus ``diffuse`` times
   each light's ``E_i · max(n·l_i, 0)``. Its share left by the hair is the ratio

       t = (ambient + Σ_i diffuse · E_i · cos_i · head_i · T_i) / (ambient + Σ_i diffuse · E_i · cos_i · head_i)

   per channel: exact for the diffuse light of any number of lights; the sky's ambient is
   left as it is (the templates do not occlude it either).
4. The samples' ``t`` are spread onto the grid's nodes (trilinear weights, normalised), so
   that POV-Ray, which reads the grid as a ``density_file`` interpolated between nodes,
   finds ``t`` wherever on the head it looks. The grid is cut down to the nodes the hair
   shadows and one node round them; the nodes at its faces stay at ``t = 1``, as POV-Ray's
   interpolation wraps round from the last node to the first.

The scene writer puts the grid on the head as a texture layer that filters what lies
under it by ``t`` (:mod:`tsvpov.render.pov.scene`), and writes the hair with ``no_shadow``.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.geometry.head import Mesh
from tsvpov.shade.kernels import kernels
from tsvpov.shade.lights import Light
from tsvpov.util.arrays import bounds

#: Nodes along the longest side of the grid over the skin the hair can shadow.
SKIN_CELLS = 128
#: The templates' head finish: ``ambient 0.12 diffuse 0.75``.
SKIN_AMBIENT = 0.12
SKIN_DIFFUSE = 0.75
#: Nodes whose share is below this are in the hair's shadow; the grid written is cut down
#: to them (half a step of the 8-bit grids POV-Ray reads).
SHADOWED = 1.0 - 0.5 / 255.0
#: How far beyond the hair's extent the skin it shadows may lie, as a share of that
#: extent on each side: the shadow falls away from the light, beyond the hair.
SKIN_REACH = 0.5


@dataclass(frozen=True)
class SkinGrid:
    """The grid over the skin the hair can shadow, and the skin's samples in it.

    Attributes
    ----------
    lo : (3,) float64
        The world position of node (0, 0, 0).
    cell : float
        The distance between nodes.
    shape : (3,) int
        Nodes along x, y, z.
    points, normals : (s, 3) float64
        Samples on the head's surface and their unit normals.
    """

    lo: NDArray[np.float64]
    cell: float
    shape: tuple[int, int, int]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]


@dataclass(frozen=True)
class SkinShadow:
    """The share of the head's light the hair leaves it, on a grid of nodes.

    Attributes
    ----------
    lo : (3,) float64
        The world position of node (0, 0, 0).
    cell : float
        The distance between nodes.
    share : (nx, ny, nz, 3) float32
        ``t`` per colour channel, 0 to 1; 1 at the grid's faces and away from the skin.
    """

    lo: NDArray[np.float64]
    cell: float
    share: NDArray[np.float32]


def skin_grid(head: Mesh, hair: ArrayLike, *, cells: int | None = None) -> SkinGrid | None:
    """The grid over the part of ``head`` the hair (``hair``, (n, K, 3) strand samples) can
    shadow, the hair's extent widened by :data:`SKIN_REACH`, and the head's samples in it :
    SkinGrid, or None when no triangle is there."""
    hair = np.asarray(hair).reshape(-1, 3)
    if not len(hair) or not len(head.faces):
        return None
    hair_lo, hair_hi = bounds(hair)
    reach = SKIN_REACH * float(np.max(hair_hi - hair_lo))
    lo = np.maximum(hair_lo - reach, head.vertices.min(axis=0))
    hi = np.minimum(hair_hi + reach, head.vertices.max(axis=0))
    if np.any(hi <= lo):
        return None
    corners = head.vertices[head.faces]  # (f, 3, 3)
    near = np.all((corners.max(axis=1) >= lo) & (corners.min(axis=1) <= hi), axis=1)
    if not near.any():
        return None
    cell = float(max(hi - lo)) / ((cells or SKIN_CELLS) - 3)
    # close enough that every cell the surface passes through holds a sample
    points, normals = surface_samples(head, np.flatnonzero(near), 0.7 * cell)
    # a node and a half of margin below, more than one above: no sample reaches the nodes
    # on the grid's faces
    points_lo, points_hi = bounds(points)
    lo = np.minimum(lo, points_lo) - 1.5 * cell
    shape = tuple(int(s) for s in np.floor((np.maximum(hi, points_hi) - lo) / cell) + 3)
    return SkinGrid(lo, cell, (shape[0], shape[1], shape[2]), points, normals)


def surface_samples(head: Mesh, faces: NDArray[np.intp], spacing: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points on the triangles ``faces`` of ``head`` no farther apart than ``spacing``, on a
    barycentric lattice of each, and their interpolated unit normals : (s, 3), (s, 3).

    A triangle whose longest edge is ``e`` is cut ``m = ceil(e / spacing)`` times along each
    side: ``(m + 1)(m + 2) / 2`` samples, its corners and edges included.
    """
    tri = head.vertices[head.faces[faces]]  # (f, 3, 3)
    edge = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    cuts = np.maximum(np.ceil(edge / spacing).astype(np.intp), 1)
    points, normals = [], []
    for m in np.unique(cuts):  # one lattice for all the triangles cut alike
        i, j = np.triu_indices(m + 1)
        i, j = j - i, i  # every (i, j) with i + j ≤ m
        b = np.stack([m - i - j, i, j], axis=1) / m  # (l, 3) barycentric
        which = faces[cuts == m]
        corner = head.faces[which]  # (w, 3)
        points.append(np.einsum("lc,wcd->wld", b, head.vertices[corner]).reshape(-1, 3))
        normals.append(np.einsum("lc,wcd->wld", b, head.normals[corner]).reshape(-1, 3))
    p, n = np.concatenate(points), np.concatenate(normals)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return p, np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def skin_shadow(grid: SkinGrid, crossings: ArrayLike, head_shadow: ArrayLike, lights: Sequence[Light],
                loss: ArrayLike) -> SkinShadow | None:
    """The share of each skin sample's light the hair leaves it, spread onto the grid and
    cut down to the nodes it shadows : SkinShadow, or None where it shadows none.

    Parameters
    ----------
    grid : SkinGrid
    crossings, head_shadow : (s, lights) float
        From the light maps at ``grid.points``: the hairs crossed before each sample, and the
        share of each light the head leaves it.
    lights : sequence of Light
    loss : (3,) float
        The share of the light one hair crossed stops, per channel.
    """
    crossings = np.asarray(crossings, dtype=np.float64)
    head_shadow = np.asarray(head_shadow, dtype=np.float64)
    loss = np.asarray(loss, dtype=np.float64)
    lit = np.full((len(grid.points), 3), SKIN_AMBIENT)
    left = lit.copy()
    for i, light in enumerate(lights):
        to_light = np.asarray(light.position, dtype=np.float64) - grid.points
        cos = np.einsum("sd,sd->s", to_light, grid.normals) / np.maximum(np.linalg.norm(to_light, axis=1), 1e-12)
        direct = SKIN_DIFFUSE * np.clip(cos, 0.0, None)[:, None] * np.asarray(light.color) * head_shadow[:, i, None]
        lit += direct
        left += direct * np.exp(-crossings[:, i, None] * loss)
    share = left / lit
    # the samples onto the nodes of their cells, by their trilinear weights
    weight = np.zeros(grid.shape)
    total = np.zeros((*grid.shape, 3))
    kernels().spread(np.ascontiguousarray(grid.points, dtype=np.float64), np.asarray(grid.lo, dtype=np.float64),
                     float(grid.cell), share, weight, total)
    nodes = np.divide(total, weight[..., None], out=np.ones_like(total), where=weight[..., None] > 1e-9)
    # the grid cut down to the nodes the hair shadows, and one node of light round them
    dark = np.any(nodes < SHADOWED, axis=-1)
    if not dark.any():
        return None
    lo_node, hi_node = [], []
    for axis in range(3):
        along = np.flatnonzero(np.any(dark, axis=tuple(a for a in range(3) if a != axis)))
        lo_node.append(max(int(along[0]) - 1, 0))
        hi_node.append(min(int(along[-1]) + 2, grid.shape[axis]))
    kept = np.ascontiguousarray(nodes[lo_node[0]:hi_node[0], lo_node[1]:hi_node[1], lo_node[2]:hi_node[2]])
    for axis in range(3):  # POV-Ray wraps from the last node to the first: both left at 1
        np.moveaxis(kept, axis, 0)[[0, -1]] = 1.0
    return SkinShadow(grid.lo + grid.cell * np.asarray(lo_node), grid.cell, kept.astype(np.float32))
