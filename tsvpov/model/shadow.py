"""§4.2: probabilistic shadow from the particle density.

``Φ`` is 0 in the outermost layer and grows inward, ``Φ_k = Φ_{k+1} + Th · ρ_{k+1}``. The
paper prints the base case as ``k = L``; L is the s resolution and the outermost layer in
depth is ``k = N`` (docs/paper-notes.md, note 7). Each particle takes its cell's ``Φ`` plus a uniform
noise in ``[-noise, noise]`` (clipped at 0), and the shading multiplier is the attenuation
``exp(-Φ)`` in ``(0, 1]``: 1 is fully lit, and each particle in the cells above a
particle dims it by ``exp(-Th)`` (ρ is the particle count, :meth:`Grid.density`).
"""

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.model.shell import Grid


def cell_shadow(density: NDArray[np.float64], th: float) -> NDArray[np.float64]:
    """``Φ`` per cell.

    Parameters
    ----------
    density : (L, M, N) float64
        ρ per cell.
    th : float
        ``Th``, the optical thickness of one hair (one particle), >= 0.

    Returns
    -------
    (L, M, N) float64
        Non-decreasing with depth (decreasing k).
    """
    above = np.zeros_like(density)
    # Φ_k = Th · Σ_{k' > k} ρ_k': a reversed cumulative sum over the layers above k.
    above[..., :-1] = np.cumsum(density[..., :0:-1], axis=-1)[..., ::-1]
    return th * above


def particle_shadow(stu: NDArray[np.float64], grid: Grid, density: NDArray[np.float64], *, th: float, noise: float,
                    rng: np.random.Generator) -> NDArray[np.float64]:
    """``Φ`` per particle: its cell's value plus noise : (n, M) float64, >= 0.

    The clip at 0 darkens the outermost layer very slightly: its mean ``Φ`` is
    ``noise / 4`` rather than 0, an attenuation of about ``1 - noise/4``.
    """
    i, j, k = np.moveaxis(grid.cells(stu), -1, 0)
    phi = cell_shadow(density, th)[i, j, k]
    phi += noise * rng.uniform(-1.0, 1.0, phi.shape)
    return np.maximum(phi, 0.0)


def attenuation(phi: ArrayLike) -> NDArray[np.float64]:
    """The shadow value multiplied into shading, ``exp(-Φ)`` in ``(0, 1]``."""
    return np.exp(-np.asarray(phi, dtype=np.float64))
