"""Curves through control points (§4.1, §6 "Lagrange Interpolation Curve").

A single Lagrange polynomial through all of a strand's particles oscillates wildly (Runge's
phenomenon), and local cubic Lagrange pieces meet with a kink at every knot, which makes the
surface normal jump and the shell step along the knot lines (docs/paper-notes.md, note 8).
Every curve in tsvpov — boundary curves of the Coons patches, tooth paths, reconstructed
strands — is therefore a *C¹ cubic Hermite* curve with Lagrange tangents: on the knot
interval ``[x_i, x_i+1]`` it is the cubic that takes the control values at both knots and,
as its slopes there, the derivative of the quadratic Lagrange polynomial through each knot
and its two neighbours (one-sided at the ends). On even knots this is the Catmull-Rom
spline. It passes through every control point, as the paper asks, its tangent is
continuous, and it reproduces quadratics exactly. Two knots make a straight line.

:data:`LINEAR` weights (the piecewise linear interpolant) carry per-particle values that must
not ring, such as the shadow, along the strands.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

CUBIC = 4
LINEAR = 2

#: ``(index, w, dw)`` of :func:`weights`: knot indices (p, k) and the weights and their
#: derivatives (p, k) over them.
Basis = tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]


def tangent_matrix(knots: ArrayLike) -> NDArray[np.float64]:
    """``D`` : (m, m), so that ``D @ values`` are the curve's slopes at the knots: the
    derivative at each knot of the quadratic through it and its neighbours."""
    x = np.asarray(knots, dtype=np.float64)
    m = x.size
    D = np.zeros((m, m))
    if m == 2:
        D[:, 0], D[:, 1] = -1.0 / (x[1] - x[0]), 1.0 / (x[1] - x[0])
        return D
    for i in range(m):
        a = min(max(i - 1, 0), m - 3)  # the three knots a, a+1, a+2 around i
        xa = x[a:a + 3]
        for j in range(3):
            others = [xa[k] for k in range(3) if k != j]
            denom = np.prod([xa[j] - o for o in others])
            # d/dx of prod_{k != j} (x - x_k) at x_i
            D[i, a + j] = ((x[i] - others[0]) + (x[i] - others[1])) / denom
    return D


#: Up to this many knots the slopes are looked up in the dense matrix (the faster way for
#: the few control points curves have); beyond, computed entry by entry, in memory linear
#: in the knots (20,000 control points would make a 3.2 GB matrix).
DENSE_TANGENTS = 64


def _tangent_entries(x: NDArray[np.float64], rows: NDArray[np.intp], cols: NDArray[np.intp]) -> NDArray[np.float64]:
    """``tangent_matrix(x)[rows, cols]``, elementwise, without the dense (m, m) matrix: a
    curve of many control points costs memory linear in them (the same numbers)."""
    m = x.size
    a = np.clip(rows - 1, 0, m - 3)
    out = np.zeros(np.broadcast(rows, cols).shape)
    xi = x[rows]
    for j in range(3):
        o0, o1 = [x[a + k] for k in range(3) if k != j]
        xj = x[a + j]
        value = ((xi - o0) + (xi - o1)) / ((xj - o0) * (xj - o1))
        np.copyto(out, value, where=cols == a + j)
    return out


def weights(knots: ArrayLike, x: ArrayLike, *, order: int = CUBIC) -> Basis:
    """Basis weights of the curve and their derivatives, over a window of knots.

    Parameters
    ----------
    knots : (m,) float64
        Strictly increasing knot parameters, ``m >= 2``.
    x : (k,) float64
        Where to evaluate. Values outside the knot span extrapolate the end pieces.
    order : int
        :data:`CUBIC` for the C¹ Hermite curve (a window of 4 knots), :data:`LINEAR` for
        the piecewise linear one (2 knots).

    Returns
    -------
    index : (p, k) intp
        Knot indices of each window, ``p = min(order, m)``.
    w : (p, k) float64
        Basis weights: ``sum_a values[index[a]] * w[a]`` interpolates.
    dw : (p, k) float64
        Derivatives of the weights with respect to ``x``.
    """
    knots = np.asarray(knots, dtype=np.float64)
    x = np.ravel(np.asarray(x, dtype=np.float64))
    if knots.ndim != 1 or knots.size < 2:
        raise ValueError("knots must be a 1-D array of at least two values")
    if np.any(np.diff(knots) <= 0):
        raise ValueError("knots must be strictly increasing")
    m = knots.size
    p = min(order, m)
    i = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, m - 2)
    start = np.clip(i - (p - 1) // 2, 0, m - p)
    index = start[None, :] + np.arange(p)[:, None]
    width = knots[i + 1] - knots[i]
    t = (x - knots[i]) / width
    if order == LINEAR or m == 2:
        # the straight segment between knots i and i+1
        w = np.stack([np.where(index[a] == i, 1.0 - t, 0.0) + np.where(index[a] == i + 1, t, 0.0)
                      for a in range(p)])
        dw = np.stack([(np.where(index[a] == i + 1, 1.0, 0.0) - np.where(index[a] == i, 1.0, 0.0)) / width
                       for a in range(p)])
        return index, w, dw
    t2, t3 = t * t, t * t * t
    h00, h10, h01, h11 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + t, -2 * t3 + 3 * t2, t3 - t2
    d00, d10, d01, d11 = 6 * t2 - 6 * t, 3 * t2 - 4 * t + 1, -6 * t2 + 6 * t, 3 * t2 - 2 * t
    if m <= DENSE_TANGENTS:
        D = tangent_matrix(knots)
        slope = lambda rows, cols: D[rows, cols]  # noqa: E731
    else:
        slope = lambda rows, cols: _tangent_entries(knots, rows, cols)  # noqa: E731
    w = np.empty((p, x.size))
    dw = np.empty((p, x.size))
    for a in range(p):
        j = index[a]
        at_i, at_next = (j == i).astype(np.float64), (j == i + 1).astype(np.float64)
        slope_i, slope_next = slope(i, j) * width, slope(i + 1, j) * width
        w[a] = h00 * at_i + h01 * at_next + h10 * slope_i + h11 * slope_next
        dw[a] = (d00 * at_i + d01 * at_next + d10 * slope_i + d11 * slope_next) / width
    return index, w, dw


def combine(values: NDArray[np.float64], index: NDArray[np.intp], w: NDArray[np.float64]) -> NDArray[np.float64]:
    """Interpolate a small table of control values with precomputed weights.

    Parameters
    ----------
    values : (m, d) float64
    index, w : (p, k)
        From :func:`weights`.

    Returns
    -------
    (k, d) float64
    """
    out = np.empty((index.shape[1], values.shape[1]))
    for c in range(values.shape[1]):
        column = values[:, c]
        acc = column[index[0]] * w[0]
        for a in range(1, index.shape[0]):
            acc += column[index[a]] * w[a]
        out[:, c] = acc
    return out


def matrix(knots: NDArray[np.float64] | Sequence[float], x: ArrayLike, *, order: int = CUBIC) -> NDArray[np.float64]:
    """Dense interpolation matrix ``W`` : (k, m), so that ``W @ values`` interpolates.

    For many curves that share their knots — every strand has its particles at the same
    t — one matrix product rebuilds them all.
    """
    index, w, _ = weights(knots, x, order=order)
    out = np.zeros((index.shape[1], len(knots)))
    rows = np.arange(index.shape[1])
    for a in range(index.shape[0]):
        out[rows, index[a]] += w[a]
    return out


def lebesgue_constant(knots: ArrayLike, *, order: int = CUBIC, samples: int = 257) -> float:
    """``max_x Σ |w_a(x)|`` over the knot span: how far the curve can move when each
    control value moves by at most 1. At least 1; 1.25 for Catmull-Rom on even knots.
    """
    knots = np.asarray(knots, dtype=np.float64)
    _, w, _ = weights(knots, np.linspace(knots[0], knots[-1], samples), order=order)
    return float(np.abs(w).sum(axis=0).max())


@dataclass(frozen=True)
class Curve:
    """A C¹ curve through control points (see the module docstring).

    Attributes
    ----------
    knots : (m,) float64
        Parameter of each control point, strictly increasing.
    points : (m, d) float64
        The control points.
    """

    knots: NDArray[np.float64]
    points: NDArray[np.float64]

    @classmethod
    def uniform(cls, points: ArrayLike) -> Self:
        """A curve on ``[0, 1]`` with its control points at evenly spaced parameters."""
        points = np.asarray(points, dtype=np.float64)
        return cls(np.linspace(0.0, 1.0, len(points)), points)

    def __call__(self, x: ArrayLike) -> NDArray[np.float64]:
        """Points at parameters ``x`` : (k,) → (k, d)."""
        index, w, _ = weights(self.knots, x)
        return combine(self.points, index, w)

    def evaluate(self, x: ArrayLike, basis: Basis | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Points and first derivatives at ``x``: two (k, d) arrays.

        ``basis`` may pass :func:`weights` already computed for these knots and ``x``.
        """
        index, w, dw = basis if basis is not None else weights(self.knots, x)
        return combine(self.points, index, w), combine(self.points, index, dw)
