"""§3.1–3.4: virtual hair combing in the normalised thin shell volume.

One comb pass, vectorised over all particles:

1. *Pickup* (§3.1). Each particle takes the tooth whose path ``s = C_k(t)`` is nearest to
   it at its own ``t`` (docs/paper-notes.md, note 3). With ``R = s - C_k(t)`` and the trapezoid half-width
   ``Z(u)``, the tooth picks it with probability ``|Z(s,u)| = cos(π/2 · clamp(R/Z(u)))``,
   clamp limiting to ±1 so that nothing outside the tooth is picked (docs/paper-notes.md, notes 1 and 2).
2. *Redistribution* (§3.2). A picked particle moves away from the tooth centre, on the side
   of ``sign(R)``, to a uniformly random offset between ``|R|`` and ``Z(u)``: it stays in its
   tooth's zone (docs/paper-notes.md, note 4), and the zone's centre empties (Figure 5).
3. *Sweeping* (§3.3). A strand's first picked particle fixes its *signed* offset
   ``r = s'_j - C_k(t_j)`` (docs/paper-notes.md, note 5); every later particle of the strand within the
   stroke is placed at ``C_k(t_l) + r``, so the strand bends along tooth ``k``'s path.
4. *Vertical motion* (§3.4). Each combed particle (first pick and swept ones) swaps ``u``
   with a not-combed particle of the cell above (docs/paper-notes.md, note 6: "some (not
   combed) particles should be pushed down too"), each partner pushed down once at most.
   Only where the cell above is empty, or there is none, is it lifted by one cell height.
   Swaps keep every cell's count, so repeated passes do not crowd the outer layer.
5. Anything that leaves ``[0, 1]`` is reflected back inside (§3.4).
"""

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.util.constants import TOOTH_EPSILON, TOOTH_GAP_SAMPLES
from tsvpov.geometry.lagrange import Curve, weights
from tsvpov.model.shell import Grid


@dataclass(frozen=True)
class Comb:
    """One comb pass.

    Attributes
    ----------
    paths : tuple of Curve
        One path per tooth, ``s = C_k(t)``: knots are t values, points ``(m, 1)`` s
        values, ordered by increasing s.
    z0 : float
        Tooth width in s at its tip, ``u = 1 - depth`` (the paper's ``Z0``).
    z1 : float
        Tooth width in s at the outer surface, ``u = 1`` (the paper's ``Z1``).
    depth : float
        How deep the tooth reaches into the shell, in u (the paper's ``l``), in (0, 1].
    t_range : (float, float)
        The part of the strands the stroke combs, ``0 <= t0 < t1 <= 1`` (docs/paper-notes.md,
        note 16).
    variation : float
        Amplitude in s of a uniform random offset added to every control point of every
        tooth path at each pass (§6: "small random variations").
    """

    paths: tuple[Curve, ...]
    z0: float
    z1: float
    depth: float
    t_range: tuple[float, float]
    variation: float = 0.0

    @property
    def teeth(self) -> int:
        return len(self.paths)


@dataclass(frozen=True)
class CombResult:
    """What a pass did.

    Attributes
    ----------
    stu : (n, M, 3) float64
        Particles after the pass.
    picked : (n, M) bool
        Particles the teeth picked up (§3.1).
    combed : (n, M) bool
        Particles moved by the comb: each strand's first pick and the particles swept
        after it (§3.3). These are the ones that moved up (§3.4).
    first : (n,) intp
        Index of each strand's first picked particle, -1 where none was picked.
    tooth : (n,) intp
        The tooth that swept each strand, -1 where none did.
    paths : tuple of Curve
        The tooth paths actually used, random variation included.
    """

    stu: NDArray[np.float64]
    picked: NDArray[np.bool_]
    combed: NDArray[np.bool_]
    first: NDArray[np.intp]
    tooth: NDArray[np.intp]
    paths: tuple[Curve, ...]


def tooth_halfwidth(u: ArrayLike, z0: float, z1: float, depth: float) -> NDArray[np.float64]:
    """``Z(u)`` of §3.1: the trapezoid's half-width in s at depth u.

    ``u' = 1 + (u - 1)/l``; ``Z = ½((1-u') Z0 + u' Z1)`` for ``u' >= 0``, else ε
    (docs/paper-notes.md, note 2: the tooth spans ``u ∈ [1 - l, 1]``).
    """
    uprime = 1.0 + (np.asarray(u, dtype=np.float64) - 1.0) / depth
    return np.where(uprime >= 0.0, 0.5 * ((1.0 - uprime) * z0 + uprime * z1), TOOTH_EPSILON)


def influence(r: ArrayLike, z: ArrayLike) -> NDArray[np.float64]:
    """The zone influence ``Z(s,u) = sign(R) · cos(π/2 · clamp(R/Z(u)))`` of §3.1.

    ``clamp`` limits to ±1 (docs/paper-notes.md, note 1), so the influence is 0 at and beyond the
    tooth's edge. Its absolute value is the pickup probability, its sign the direction.
    """
    r = np.asarray(r, dtype=np.float64)
    sign = np.where(r >= 0.0, 1.0, -1.0)
    return sign * np.cos(0.5 * np.pi * np.clip(r / z, -1.0, 1.0))


def reflect(x: ArrayLike) -> NDArray[np.float64]:
    """Fold values back into ``[0, 1]`` as a mirror would (§3.4)."""
    x = np.abs(x) % 2.0
    return np.where(x > 1.0, 2.0 - x, x)


def repeated_paths(knots: ArrayLike, offsets: ArrayLike, teeth: int,
                   s_range: tuple[float, float] = (0.0, 1.0)) -> tuple[Curve, ...]:
    """Tooth paths for a comb of ``teeth`` equal teeth spread evenly across ``s_range``.

    Tooth ``k`` rests at ``s_k = a + (k + ½)(b - a)/teeth`` and follows
    ``C_k(t) = s_k + offset(t)``, with ``offset`` the curve (:mod:`tsvpov.geometry.lagrange`) through
    ``(knots, offsets)``.
    """
    a, b = s_range
    rest = a + (np.arange(teeth) + 0.5) * (b - a) / teeth
    offsets = np.asarray(offsets, dtype=np.float64)
    return tuple(Curve(np.asarray(knots, dtype=np.float64), (r + offsets)[:, None]) for r in rest)


def tooth_gaps(paths: Sequence[Curve], t_range: tuple[float, float]) -> tuple[float, int]:
    """Smallest distance in s between neighbouring tooth paths over the stroke.

    Returns ``(gap, k)``: the gap and the index of the left tooth of the closest pair;
    ``(inf, -1)`` for a single tooth.
    """
    if len(paths) < 2:
        return np.inf, -1
    t = np.linspace(t_range[0], t_range[1], TOOTH_GAP_SAMPLES)
    knots = paths[0].knots
    if all(np.array_equal(p.knots, knots) for p in paths):  # one basis for every tooth
        index, w, _ = weights(knots, t)
        centres = np.einsum("kat,at->kt", np.stack([p.points[:, 0] for p in paths])[:, index], w)
    else:
        centres = np.stack([p(t)[:, 0] for p in paths])
    gaps = np.diff(centres, axis=0).min(axis=1)
    k = int(np.argmin(gaps))
    return float(gaps[k]), k


def comb_particles(stu: ArrayLike, comb: Comb, grid: Grid, *, rng: np.random.Generator) -> CombResult:
    """Apply one comb pass.

    Parameters
    ----------
    stu : (n, M, 3) float64
        Particles in the normalised TSV, all coordinates in ``[0, 1]``.
    comb : Comb
    grid : Grid
        The TSV's cells, for the vertical motion.
    rng : numpy.random.Generator

    Returns
    -------
    CombResult
    """
    stu = np.array(stu, dtype=np.float64)
    if stu.ndim != 3 or stu.shape[2] != 3:
        raise ValueError(f"stu must have shape (n, M, 3), got {stu.shape}")
    n, M, _ = stu.shape
    s, t, u = stu[..., 0], stu[..., 1], stu[..., 2]

    paths = tuple(
        Curve(p.knots, p.points + rng.uniform(-comb.variation, comb.variation, p.points.shape))
        for p in comb.paths
    )
    # Tooth centres at each distinct particle t (all strands share their t values).
    t_unique, t_index = np.unique(t, return_inverse=True)
    t_index = t_index.reshape(t.shape)
    centres = np.stack([p(t_unique)[:, 0] for p in paths])  # (teeth, n_t)

    # §3.1: the nearest tooth by t. Paths do not cross, so count the midlines passed.
    nearest = np.zeros((n, M), dtype=np.intp)
    for k in range(len(paths) - 1):
        nearest += s > 0.5 * (centres[k] + centres[k + 1])[t_index]
    centre = centres[nearest, t_index]
    r = s - centre
    z = tooth_halfwidth(u, comb.z0, comb.z1, comb.depth)
    t0, t1 = comb.t_range
    in_stroke = (t >= t0) & (t <= t1)
    reach = u >= 1.0 - comb.depth  # u' >= 0: below the tip nothing is picked, even at R = 0
    picked = in_stroke & reach & (rng.random((n, M)) < np.abs(influence(r, z)))

    # §3.2: away from the centre, on the side of the sign, within the zone.
    away = np.abs(r) + rng.random((n, M)) * np.maximum(z - np.abs(r), 0.0)
    s_new = centre + np.where(r >= 0.0, away, -away)  # the side is sign(Z(s,u)) = sign(R)

    # §3.3: the first pick fixes the signed offset; later particles in the stroke follow.
    has = cast("NDArray[np.bool_]", picked.any(axis=1))  # (n,); NumPy's stubs allow a scalar for any(axis=1)
    first = np.where(has, np.argmax(picked, axis=1), -1)
    rows = np.flatnonzero(has)
    tooth = np.full(n, -1, dtype=np.intp)
    tooth[rows] = nearest[rows, first[rows]]
    offset = np.zeros(n)
    offset[rows] = s_new[rows, first[rows]] - centre[rows, first[rows]]
    j = np.arange(M)
    swept = has[:, None] & (j > first[:, None]) & in_stroke
    is_first = has[:, None] & (j == first[:, None])
    combed = is_first | swept
    follow = centres[np.maximum(tooth, 0)[:, None], t_index] + offset[:, None]
    s = np.where(is_first, s_new, np.where(swept, follow, s))
    stu[..., 0] = reflect(s)

    # §3.4: combed particles move up, by swapping or lifting.
    stu[..., 2] = reflect(vertical_motion(stu, combed, grid, rng).u)
    return CombResult(stu, picked, combed, first, tooth, paths)


@dataclass(frozen=True)
class VerticalMotion:
    """What §3.4 did to one pass's particles.

    Attributes
    ----------
    u : (n, M) float64
        New depths (before :func:`reflect`).
    swapped : (n, M) bool
        Combed particles that exchanged u with a particle of the cell above, and their
        partners.
    lifted : (n, M) bool
        Combed particles moved up by a cell height: the cell above was empty, or there was
        none.
    """

    u: NDArray[np.float64]
    swapped: NDArray[np.bool_]
    lifted: NDArray[np.bool_]


def vertical_motion(stu: NDArray[np.float64], combed: NDArray[np.bool_], grid: Grid,
                    rng: np.random.Generator) -> VerticalMotion:
    """§3.4's vertical motion (docs/paper-notes.md, note 6) : VerticalMotion.

    Layers are visited from the top down. At layer k, each combed particle that has not
    moved yet exchanges u with a particle of the cell above that is not combed and has not
    moved in this pass, drawn at random, so every partner is pushed down once at most.
    Where the cell above holds no particle at all, or there is no cell above, the combed
    particle is lifted by a cell height instead. Where the cell above holds particles but
    none is left to partner (all combed, or all used), the combed particle stays: it is
    not lifted into an occupied cell, and no combed particle is pushed below where it
    started. Swaps keep every cell's count; only lifts into empty cells change one.
    """
    ijk = grid.cells(stu).reshape(-1, 3)
    column = ijk[:, 0] * grid.M + ijk[:, 1]  # s and t do not change here
    layer = ijk[:, 2].copy()
    u = stu[..., 2].ravel().copy()
    combed = combed.ravel()
    moved = np.zeros(u.size, dtype=bool)
    swapped = np.zeros(u.size, dtype=bool)
    lifted = np.zeros(u.size, dtype=bool)
    lift = 1.0 / grid.N
    columns = grid.L * grid.M
    for k in range(grid.N - 2, -1, -1):
        seekers = np.flatnonzero(combed & (layer == k) & ~moved)
        if seekers.size == 0:
            continue
        above = layer == k + 1
        occupied = np.bincount(column[above], minlength=columns) > 0
        pool = np.flatnonzero(above & ~moved & ~combed)
        pool = pool[np.lexsort((rng.random(pool.size), column[pool]))]
        seekers = seekers[np.lexsort((rng.random(seekers.size), column[seekers]))]
        target = column[seekers]
        rank = np.arange(seekers.size) - np.searchsorted(target, target, side="left")
        lo = np.searchsorted(column[pool], target, side="left")
        hi = np.searchsorted(column[pool], target, side="right")
        swap = rank < hi - lo
        a, b = seekers[swap], pool[lo[swap] + rank[swap]]
        u[a], u[b] = u[b], u[a].copy()
        layer[a], layer[b] = k + 1, k
        swapped[a] = swapped[b] = True
        up = seekers[~swap & ~occupied[target]]  # the cell above is empty: lift
        u[up] += lift
        layer[up] = np.minimum((u[up] * grid.N).astype(np.intp), grid.N - 1)
        lifted[up] = True
        moved[a] = moved[b] = moved[up] = True
    top = combed & ~moved & (layer == grid.N - 1)
    u[top] += lift  # no cell above: lift, and comb_particles() reflects it back inside
    lifted[top] = True
    shape = stu.shape[:2]
    return VerticalMotion(u.reshape(shape), swapped.reshape(shape), lifted.reshape(shape))
