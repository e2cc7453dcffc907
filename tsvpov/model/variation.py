"""Strands that vary: length, cut and colour, strand by strand, after reconstruction.

The paper's strands all run the full length of their shell and share their patch's colour,
which reads as a moulded wig: a blunt cut along ``U2`` and hair of one flat tone. The
``[variation]`` table of a hairstyle changes that, seeded, and leaves the comb and its
partings untouched, since it acts on the rebuilt strands only. Every amount defaults to
0 (the paper's hair), which the plate scenes keep.

``length``
    Each strand ends a uniformly random fraction in ``[0, length]`` of its length early:
    the tips no longer all lie on one curve.
``cut``
    The cut line: ``[[s, t], …]``, the fraction of the shell's length the hair reaches at
    each ``s`` across the patch (a curve through the points), e.g. longer at the sides.
``color``, ``hue``
    Each strand's base colour is scaled by a factor drawn in ``[1 - color, 1 + color]``
    and its hue turned by an angle in ``[-hue, hue]`` turns (of 360°).
``frizz``
    Every strand wanders off its path by up to ``frizz`` (world units), smoothly (a few
    low-frequency waves of random phase and direction), not at the root and most at the
    tip.
``strays``, ``stray_reach``
    A fraction ``strays`` of the strands are flyaways: they leave the shell by up to
    ``stray_reach`` (world units), growing with the square of the distance from the root.

Displacements that would put a sample inside the head are halved until it is outside.

A strand ends at ``t_end = cut(s_root) · (1 - length · ξ)``; its samples past ``t_end``
all sit at the end point (zero-length segments, which the scene writer leaves out), so the
arrays keep one shape for every strand.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.geometry.head import inside, Mesh
from tsvpov.geometry.lagrange import Curve


@dataclass(frozen=True)
class Variation:
    """The ``[variation]`` table (see the module docstring); all 0 or None: none."""

    length: float = 0.0
    cut: tuple[tuple[float, float], ...] | None = None  # ((s, t), …) or None
    color: float = 0.0
    hue: float = 0.0
    frizz: float = 0.0
    strays: float = 0.0
    stray_reach: float = 0.1

    @property
    def any(self) -> bool:
        return bool(self.length or self.cut is not None or self.color or self.hue or self.frizz or self.strays)


def strand_ends(roots_s: NDArray[np.float64], variation: Variation, rng: np.random.Generator) -> NDArray[np.float64]:
    """``t_end`` per strand, in ``(0, 1]`` : (n,) float64.

    ``roots_s`` : (n,) normalised ``s`` of each strand's root.
    """
    ends = np.ones(roots_s.shape)
    if variation.cut is not None:
        pts = np.asarray(variation.cut, dtype=np.float64)
        order = np.argsort(pts[:, 0], kind="stable")
        curve = Curve(pts[order, 0], pts[order, 1:])
        ends = np.clip(curve(np.clip(roots_s, pts[:, 0].min(), pts[:, 0].max()))[:, 0], 0.05, 1.0)
    if variation.length:
        ends = ends * (1.0 - variation.length * rng.random(roots_s.shape))
    return ends


def cut_strands(points: NDArray[np.float64], t: NDArray[np.float64], ends: NDArray[np.float64]) -> NDArray[np.float64]:
    """Strands ended at their own ``t_end``: every sample past it moved onto the end point.

    Parameters
    ----------
    points : (n, K, 3) float64
    t : (K,) float64
        The shared sample parameters, increasing.
    ends : (n,) float64

    Returns
    -------
    (n, K, 3) float64
    """
    n, K, _ = points.shape
    if K < 2:
        return points.copy()
    e = np.clip(ends, t[1], t[-1])  # at least one segment
    k = np.clip(np.searchsorted(t, e, side="left"), 1, K - 1)  # t[k-1] < e <= t[k]
    rows = np.arange(n)
    frac = ((e - t[k - 1]) / (t[k] - t[k - 1]))[:, None]
    end = points[rows, k - 1] + frac * (points[rows, k] - points[rows, k - 1])
    out = points.copy()
    past = np.arange(K)[None, :] >= k[:, None]
    out[past] = np.broadcast_to(end[:, None, :], points.shape)[past]
    return out


#: Waves summed for the frizz of one strand; their wavelengths run from two strand lengths
#: down to about a third of it.
_WAVES = 3


def wander(points: NDArray[np.float64], t: NDArray[np.float64], variation: Variation, rng: np.random.Generator, *,
           head: Mesh | None = None) -> NDArray[np.float64]:
    """Frizz and flyaways: strands displaced smoothly off their paths : (n, K, 3).

    The displacement of strand i at parameter t is ``a_i · f(t) · Σ_w d_iw sin(2π ν_iw t +
    φ_iw) / _WAVES``, with random unit directions ``d``, frequencies ``ν`` in [0.5, 3] per
    strand length and phases ``φ``: ``f(t) = t`` and ``a = frizz`` for every strand, plus
    ``f(t) = t²`` and ``a = stray_reach`` for the flyaways.
    """
    n, K, _ = points.shape
    x = (t - t[0]) / max(t[-1] - t[0], 1e-12)
    direction = rng.normal(size=(n, _WAVES, 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    freq = rng.uniform(0.5, 3.0, (n, _WAVES))
    phase = rng.uniform(0.0, 2.0 * np.pi, (n, _WAVES))
    stray = rng.random(n) < variation.strays
    angle = np.multiply.outer(2.0 * np.pi * freq, x)  # (n, W, K)
    angle += phase[:, :, None]
    # In single precision: a displacement is at most frizz + stray_reach, so its rounding
    # (a few 1e-7 of that) is far below a hair's width, and sin is several times faster.
    waves = np.sin(angle.astype(np.float32))
    move = np.einsum("nwk,nwd->nkd", waves, (direction / _WAVES).astype(np.float32), optimize=True)
    amount = variation.frizz * x[None, :] + np.where(stray, variation.stray_reach, 0.0)[:, None] * x[None, :] ** 2
    move *= amount[..., None].astype(np.float32)
    out = points + move
    if head is not None and (variation.frizz or variation.strays):

        # only the samples that sank are tested again: the others do not move
        flat_out, flat_points, flat_move = out.reshape(-1, 3), points.reshape(-1, 3), move.reshape(-1, 3)
        sunk = np.flatnonzero(inside(head, flat_out))
        for halvings in range(1, 9):
            if sunk.size == 0:
                break
            flat_out[sunk] = flat_points[sunk] + flat_move[sunk] * 0.5 ** halvings
            if halvings < 8:
                sunk = sunk[inside(head, flat_out[sunk])]
    return out


def vary_colors(colors: ArrayLike, variation: Variation, rng: np.random.Generator) -> NDArray[np.float64]:
    """Colours per strand, varied in value and hue : (n, ..., 3) float64 in [0, 1].

    ``colors`` : (n, ..., 3), e.g. (n, 2, 3) for a root and a tip colour per strand: every
    colour of one strand is turned and scaled alike.
    """
    out = np.asarray(colors, dtype=np.float64).copy()
    n: int = out.shape[0]  # an int, not Any: NumPy's stubs then know rng.uniform(..., n) is an array
    per_strand = (n,) + (1,) * (out.ndim - 2)
    if variation.hue:
        # Turn the chroma about the grey axis: YIQ's I and Q rotated by the angle.
        yiq = out @ _RGB_TO_YIQ.T
        angle = (2.0 * np.pi * variation.hue * rng.uniform(-1.0, 1.0, n)).reshape(per_strand)
        c, s = np.cos(angle), np.sin(angle)
        i, q = yiq[..., 1].copy(), yiq[..., 2].copy()
        yiq[..., 1], yiq[..., 2] = c * i - s * q, s * i + c * q
        out = yiq @ _YIQ_TO_RGB.T
    if variation.color:
        out *= (1.0 + variation.color * rng.uniform(-1.0, 1.0, n)).reshape(per_strand)[..., None]
    return np.clip(out, 0.0, 1.0)


_RGB_TO_YIQ = np.array([[0.299, 0.587, 0.114], [0.596, -0.274, -0.322], [0.211, -0.523, 0.312]])
_YIQ_TO_RGB = np.linalg.inv(_RGB_TO_YIQ)
