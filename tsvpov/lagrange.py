"""Local Lagrange interpolation (§4.1, §6 "Lagrange Interpolation Curve").

A single Lagrange polynomial through all of a strand's particles oscillates wildly (Runge's
phenomenon, docs/paper-notes.md, note 8). Every curve in tsvpov — boundary curves of the Coons patches,
tooth paths, reconstructed strands — is therefore *local* Lagrange: on the knot interval
``[x_i, x_i+1]`` the curve is the cubic through the four nearest knots ``i-1 … i+2`` (the
window slides inward at the ends; with fewer knots the degree drops). It passes through
every control point, which is what the paper asks of it.
"""

from dataclasses import dataclass

import numpy as np

CUBIC = 4
LINEAR = 2


def weights(knots, x, *, order=CUBIC):
    """Local Lagrange basis weights and their derivatives.

    Parameters
    ----------
    knots : (m,) float64
        Strictly increasing knot parameters, ``m >= 2``.
    x : (k,) float64
        Where to evaluate. Values outside the knot span extrapolate the end pieces.
    order : int
        Number of knots in each local window (4 = cubic, 2 = linear).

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
    interval = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, m - 2)
    start = np.clip(interval - (p - 1) // 2, 0, m - p)
    # Rows (one per window knot) are contiguous: these arrays have one column per sample.
    index = start[None, :] + np.arange(p)[:, None]
    diff = x[None, :] - knots[index]
    # 1 / prod_{b != a} (x_a - x_b) depends only on the window: a table of m - p + 1 rows.
    window = knots[np.arange(m - p + 1)[:, None] + np.arange(p)]
    gaps = window[:, :, None] - window[:, None, :]
    gaps[:, np.arange(p), np.arange(p)] = 1.0
    inv = (1.0 / gaps.prod(axis=2)).T[:, start]
    w = np.empty((p, x.size))
    dw = np.empty((p, x.size))
    for a in range(p):
        prod, dprod = np.ones(x.size), np.zeros(x.size)
        for b in range(p):
            if b != a:
                dprod = dprod * diff[b] + prod  # product rule, one factor at a time
                prod = prod * diff[b]
        w[a] = prod * inv[a]
        dw[a] = dprod * inv[a]
    return index, w, dw


def combine(values, index, w):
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


def matrix(knots, x, *, order=CUBIC):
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


def lebesgue_constant(knots, *, order=CUBIC, samples=257):
    """``max_x Σ |w_a(x)|`` over the knot span: how far the curve can move when each
    control value moves by at most 1. At least 1; about 1.63 for local cubics on even knots.
    """
    knots = np.asarray(knots, dtype=np.float64)
    _, w, _ = weights(knots, np.linspace(knots[0], knots[-1], samples), order=order)
    return float(np.abs(w).sum(axis=0).max())


@dataclass(frozen=True)
class Curve:
    """A curve through control points by local Lagrange interpolation.

    Attributes
    ----------
    knots : (m,) float64
        Parameter of each control point, strictly increasing.
    points : (m, d) float64
        The control points.
    """

    knots: np.ndarray
    points: np.ndarray

    @classmethod
    def uniform(cls, points):
        """A curve on ``[0, 1]`` with its control points at evenly spaced parameters."""
        points = np.asarray(points, dtype=np.float64)
        return cls(np.linspace(0.0, 1.0, len(points)), points)

    def __call__(self, x):
        """Points at parameters ``x`` : (k,) → (k, d)."""
        index, w, _ = weights(self.knots, x)
        return combine(self.points, index, w)

    def evaluate(self, x, basis=None):
        """Points and first derivatives at ``x``: two (k, d) arrays.

        ``basis`` may pass :func:`weights` already computed for these knots and ``x``.
        """
        index, w, dw = basis if basis is not None else weights(self.knots, x)
        return combine(self.points, index, w), combine(self.points, index, dw)
