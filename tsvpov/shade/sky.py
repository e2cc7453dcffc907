"""How much of the open sky each strand sample sees through the hair and past the head: the
shadow of the ambient light in the ``lights`` shadow mode (docs/paper-notes.md, note 21).

A light's opacity map (:mod:`tsvpov.shade.shadowmap`) looks from one point; the sky is all
round. Here the hair and the head are laid into one grid of cubic cells over both
(``SKY_CELLS`` along the longest side), and a ray leaves each cell along each of the 26
directions ``d = (a, b, c)``, ``a, b, c ∈ {−1, 0, 1}``, towards the cells' neighbours:

1. Each strand segment adds to the cell of its midpoint, for each direction, its area
   across it — ``2 r ℓ sin(segment, d)`` — times the share of the light one hair stops
   (``loss``, per colour channel: :func:`~tsvpov.shade.fibre.forward_loss` for the fibre
   model, ``hair_opacity`` for Kajiya-Kay); over the cell's cross-section, and times the
   step ``|d|`` between cell centres, that is the optical depth of one step through it.
2. A cell whose centre is inside the head is opaque.
3. The optical depth from each cell out of the grid along ``d`` is a running sum over the
   cells ``v, v + d, v + 2d, …`` (half of the cell itself), made slice by slice.
4. A cell sees the sky as the mean over the 26 directions of ``exp(−depth)``; a sample
   reads that trilinearly from the cells around it.

Directions along the cube's faces, edges and corners are weighted alike: the sky counts
every direction a grid of cells can follow. The cost is one pass over the segments (laying
each into its cell for all 13 axes at once), 26 running sums over the grid, and eight
gathers per sample (the passes compiled in :mod:`tsvpov.shade.kernels`).
"""

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.geometry.head import Mesh, inside
from tsvpov.shade.kernels import kernels
from tsvpov.util.arrays import bounds

#: Cells along the longest side of the grid over the hair and the head.
SKY_CELLS = 48
#: Optical depth of one step through a cell inside the head: opaque.
HEAD_DEPTH = 30.0
#: The 26 directions to a cell's neighbours; each axis of the 13 pairs is laid down once.
DIRECTIONS = [d for d in itertools.product((-1, 0, 1), repeat=3) if any(d)]
AXES = [d for d in DIRECTIONS if d > (0, 0, 0)]


@dataclass(frozen=True)
class Sky:
    """What of the sky each strand sample sees.

    Attributes
    ----------
    seen : (n, K, C) float32
        The share of the sky, per channel, 0 to 1.
    towards : (n, K, 3) float32
        The unit direction in which the sky is most open (what each direction lets through,
        times the direction, summed): the outside of the hair's volume there. Zero where
        no direction is open.
    head : (n, K, C) float32
        The share of directions that meet the head, through the hair on the way: where light
        the skin sends back comes from.
    """

    seen: NDArray[np.float32]
    towards: NDArray[np.float32]
    head: NDArray[np.float32]


def sky_visibility(points: ArrayLike, radius: ArrayLike, loss: ArrayLike, *, head: Mesh | None = None,
                   thickness: ArrayLike | None = None, cells: int = SKY_CELLS,
                   progress: Callable[[int, int], object] | None = None) -> Sky:
    """The share of the sky each strand sample sees, per channel, and where it is most open.

    Parameters
    ----------
    points : (n, K, 3) float64
        World-space strand samples.
    radius : (K,) float64
        Strand radius per sample.
    loss : (C,) or (n, K, C) float
        The share of the light one hair crossed stops, per channel (per sample, or for all).
    head : Mesh or None
        The occluding head.
    thickness : (n,) float64 or None
        Each strand's radius as a share of ``radius`` (None: all 1).
    cells : int
        Cells along the grid's longest side.
    progress : callable(done, total) or None
        Told the directions done.
    """
    points = np.asarray(points, dtype=np.float32)
    n, K, _ = points.shape
    loss = np.asarray(loss, dtype=np.float32)
    channels = loss.shape[-1]
    if n == 0 or K < 2:
        return Sky(np.ones((n, K, channels), dtype=np.float32), np.zeros((n, K, 3), dtype=np.float32),
                   np.zeros((n, K, channels), dtype=np.float32))
    lo, hi = bounds(points)
    if head is not None:
        lo, hi = np.minimum(lo, head.vertices.min(axis=0)), np.maximum(hi, head.vertices.max(axis=0))
    cell = float(max(hi - lo)) / cells * 1.001 + 1e-9
    shape = tuple(int(s) for s in np.maximum(np.ceil((hi - lo) / cell), 1))
    # each segment into its midpoint's cell: its area, its loss, its area across each axis
    axes = np.array(AXES, dtype=np.float64)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    crossed_all = np.zeros((len(AXES), *shape))
    weight = np.zeros(shape)
    mean_loss = np.zeros((channels, *shape))
    share = np.ones(n, dtype=np.float32) if thickness is None else np.asarray(thickness, dtype=np.float32)
    kernels().sky_cells(points, np.asarray(radius, dtype=np.float32), share, np.broadcast_to(loss, (n, K, channels)),
                        lo, cell, axes, crossed_all, weight, mean_loss)
    # the cell's mean loss per channel, weighted by the hair's area in it
    mean_loss = np.divide(mean_loss, weight, out=np.zeros_like(mean_loss), where=weight > 0)
    solid = np.zeros(shape, dtype=bool)
    if head is not None:
        centres = lo + cell * (np.stack(np.meshgrid(*(np.arange(s) for s in shape), indexing="ij"), axis=-1) + 0.5)
        solid = inside(head, centres.reshape(-1, 3)).reshape(shape)
    seen = np.zeros((channels, *shape))
    opening = np.zeros((3, *shape))  # Σ over directions of what they let through, times the direction
    skin = np.zeros((channels, *shape))
    done = 0
    for axis, d, crossed in zip(AXES, axes, crossed_all):
        step_length = float(np.linalg.norm(axis))
        crossed /= cell * cell
        for sign in (1, -1):
            direction = tuple(sign * a for a in axis)
            through = np.zeros(shape)
            for c in range(channels):
                step = crossed * mean_loss[c] * step_length
                if head is not None:
                    skin[c] += _reach(step, solid, direction)
                step[solid] = HEAD_DEPTH
                out = np.exp(-(_running_sum(step, direction) - 0.5 * step))
                seen[c] += out
                through += out / channels
            opening += (sign * d)[:, None, None, None] * through
            done += 1
            if progress is not None:
                progress(done, len(DIRECTIONS))
    seen /= len(DIRECTIONS)
    skin /= len(DIRECTIONS)
    at = (points - lo.astype(np.float32)) / np.float32(cell) - 0.5
    both = _trilinear(np.concatenate([seen, skin, opening]).astype(np.float32), at)  # one gather for all three
    towards = both[..., 2 * channels:]
    norm = np.linalg.norm(towards, axis=-1, keepdims=True)
    towards = np.divide(towards, norm, out=np.zeros_like(towards), where=norm > 1e-6)
    return Sky(np.ascontiguousarray(both[..., :channels]), towards,
               np.ascontiguousarray(both[..., channels:2 * channels]))


def _recur(first, then, direction):
    """``R(v) = first(v) + then(v) · R(v + d)``, zero beyond the grid, for ``d`` the
    ``direction``: made slice by slice along an axis ``d`` moves on, from the far side."""
    axis = next(i for i in range(3) if direction[i] != 0)
    others = [direction[i] for i in range(3) if i != axis]
    a = np.moveaxis(np.asarray(first, dtype=np.float64), axis, 0)
    b = np.moveaxis(np.broadcast_to(then, first.shape), axis, 0)
    out = np.empty_like(a)
    order = range(a.shape[0] - 1, -1, -1) if direction[axis] > 0 else range(a.shape[0])
    before = None
    for i in order:
        out[i] = a[i] if before is None else a[i] + b[i] * _shifted(before, *others)
        before = out[i]
    return np.moveaxis(out, 0, axis)


def _running_sum(step, direction):
    """The optical depth from each cell out of the grid along ``direction``, its own cell
    whole: ``S(v) = step(v) + S(v + d)``."""
    return _recur(step, 1.0, direction)


def _reach(step, solid, direction):
    """The share of a ray from each cell (its own cell half crossed) along ``direction``
    that reaches a ``solid`` cell through the ``step`` optical depths on the way; 0 in
    solid cells and where the ray leaves the grid first."""
    # from a cell's near side: 1 in a solid cell, else what its own step lets on
    near_side = _recur(solid, np.where(solid, 0.0, np.exp(-step)), direction)
    return np.where(solid, 0.0, near_side * np.exp(0.5 * np.where(solid, 0.0, step)))


def _shifted(a, p, q):
    """``out[j, k] = a[j + p, k + q]``, zero where that is off the slice."""
    out = np.zeros_like(a)
    rows_to, rows_from = slice(max(-p, 0), a.shape[0] - max(p, 0)), slice(max(p, 0), a.shape[0] - max(-p, 0))
    cols_to, cols_from = slice(max(-q, 0), a.shape[1] - max(q, 0)), slice(max(q, 0), a.shape[1] - max(-q, 0))
    out[rows_to, cols_to] = a[rows_from, cols_from]
    return out


def _trilinear(grid, g):
    """``grid`` (C, X, Y, Z) at fractional cell coordinates ``g`` (…, 3) : (…, C), held at
    the edge cells' values beyond them."""
    rows = np.ascontiguousarray(np.moveaxis(grid, 0, -1), dtype=np.float32)  # (X, Y, Z, C): a corner is one row
    at = np.ascontiguousarray(g, dtype=np.float32).reshape(-1, 3)
    out = np.empty((len(at), grid.shape[0]), dtype=np.float32)
    kernels().trilinear(rows, at, out)
    return out.reshape(g.shape[:-1] + (grid.shape[0],))
