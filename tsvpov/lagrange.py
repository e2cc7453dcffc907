"""Local Lagrange interpolation (§4.1, §6 "Lagrange Interpolation Curve").

A single Lagrange polynomial through all of a strand's particles oscillates wildly (Runge's
phenomenon, READING-NOTES 8). Every curve in tsvpov — boundary curves of the Coons patches,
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
    index : (k, p) intp
        Knot indices of each window, ``p = min(order, m)``.
    w : (k, p) float64
        Basis weights; ``sum(values[index] * w)`` interpolates.
    dw : (k, p) float64
        Derivatives of the weights with respect to ``x``.
    """
    knots = np.asarray(knots, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    if knots.ndim != 1 or knots.size < 2:
        raise ValueError("knots must be a 1-D array of at least two values")
    if np.any(np.diff(knots) <= 0):
        raise ValueError("knots must be strictly increasing")
    m = knots.size
    p = min(order, m)
    interval = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, m - 2)
    start = np.clip(interval - (p - 1) // 2, 0, m - p)
    index = start[:, None] + np.arange(p)
    nodes = knots[index]
    diff = x[:, None] - nodes
    w = np.ones((x.size, p))
    dw = np.zeros((x.size, p))
    for a in range(p):
        denom = np.ones(x.size)
        for b in range(p):
            if b == a:
                continue
            denom *= nodes[:, a] - nodes[:, b]
            # d/dx of the product: the running product times the new factor's derivative
            # plus the old product's derivative times the new factor.
            dw[:, a] = dw[:, a] * diff[:, b] + w[:, a]
            w[:, a] *= diff[:, b]
        w[:, a] /= denom
        dw[:, a] /= denom
    return index, w, dw


def combine(values, index, w):
    """Interpolate ``values`` along their knot axis with precomputed weights.

    Parameters
    ----------
    values : (..., m, d) float64
        Values at the knots; the knot axis is second to last.
    index, w : (k, p)
        From :func:`weights`.

    Returns
    -------
    (..., k, d) float64
    """
    out = values[..., index[:, 0], :] * w[:, 0, None]
    for a in range(1, index.shape[1]):
        out += values[..., index[:, a], :] * w[:, a, None]
    return out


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
        index, w, _ = weights(self.knots, np.ravel(x))
        return combine(self.points, index, w)

    def derivative(self, x):
        """First derivatives at parameters ``x`` : (k,) → (k, d)."""
        index, _, dw = weights(self.knots, np.ravel(x))
        return combine(self.points, index, dw)

    def evaluate(self, x):
        """Points and first derivatives at ``x`` in one pass: two (k, d) arrays."""
        index, w, dw = weights(self.knots, np.ravel(x))
        return combine(self.points, index, w), combine(self.points, index, dw)
