"""§4.1: hair reconstruction — strands rebuilt through their particles.

Each strand is the C¹ curve of :mod:`tsvpov.geometry.lagrange` (Hermite, with Lagrange tangents;
docs/paper-notes.md, note 8) through its particles in normalised ``(s, t, u)``, parameterised by t and
sampled ``samples_per_segment`` times per particle interval, then mapped to world space
through the shell (docs/paper-notes.md, note 14). Samples run from the strand's first
particle to its last.
"""

import numpy as np
from numpy.typing import NDArray

from tsvpov.geometry import lagrange
from tsvpov.model.shell import Shell


def particle_knots(stu: NDArray[np.float64]) -> NDArray[np.float64]:
    """The t values shared by every strand's particles : (M,) float64.

    Combing never changes t (§3), so all strands keep the initial ``t_j``.
    """
    knots = stu[0, :, 1]
    if not np.array_equal(np.broadcast_to(knots, stu.shape[:2]), stu[..., 1]):
        raise ValueError("all strands must share the t values of their particles")
    return knots


def sample_t(knots: NDArray[np.float64], samples_per_segment: int) -> NDArray[np.float64]:
    """Sample parameters along every strand : (K,) float64, ``K = (M-1)·spp + 1``."""
    M = knots.size
    if M == 1:
        return knots.copy()
    frac = np.arange((M - 1) * samples_per_segment + 1) / samples_per_segment
    j = np.minimum(frac.astype(np.intp), M - 2)
    return knots[j] + (frac - j) * (knots[j + 1] - knots[j])


def strand_samples(stu: NDArray[np.float64],
                   samples_per_segment: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Strands resampled in normalised coordinates.

    Parameters
    ----------
    stu : (n, M, 3) float64
        Particles, ``M >= 2``.
    samples_per_segment : int
        Samples per particle interval, >= 1.

    Returns
    -------
    t : (K,) float64
        Shared sample parameters.
    stu_samples : (n, K, 3) float64
        ``(s, t, u)`` per sample; the interpolant's small overshoots are clipped to the
        unit cube so that no sample leaves the shell.
    """
    knots = particle_knots(stu)
    t = sample_t(knots, samples_per_segment)
    out = np.matmul(lagrange.matrix(knots, t), stu)
    np.clip(out, 0.0, 1.0, out=out)
    out[..., 1] = t
    return t, out


def along_strands(values: NDArray[np.float64], knots: NDArray[np.float64],
                  t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-particle scalars carried to the strand samples by linear interpolation.

    Linear, not cubic: a per-particle quantity such as the shadow is noisy, and a cubic
    through noise rings outside the range of the data.

    Parameters
    ----------
    values : (n, M) float64
    knots : (M,) float64
    t : (K,) float64

    Returns
    -------
    (n, K) float64
    """
    if knots.size == 1:
        return np.repeat(values, t.size, axis=1)
    return values @ lagrange.matrix(knots, t, order=lagrange.LINEAR).T


def reconstruct(stu: NDArray[np.float64], shell: Shell,
                samples_per_segment: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World-space strand samples.

    Returns
    -------
    t : (K,) float64
    points : (n, K, 3) float64
    """
    t, samples = strand_samples(stu, samples_per_segment)
    return t, shell.to_world(samples[..., 0], t, samples[..., 2])
