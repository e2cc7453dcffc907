"""§3: the initial hair — ``n`` straight strands of ``M`` particles each.

"Initially, we generate n uniformly distributed straight hairs. … each hair is associated
with M particles that lie along its path. There are roughly n/(L×N) particles in each cell."

Strand roots (docs/paper-notes.md, note 12) are spread over the ``(s, u)`` cross-section
in one of :data:`INITIAL_FORMS`:

``uniform`` (the default, as the paper says)
    independent uniform draws of ``s`` and ``u`` for every strand;
``stratified``
    a randomly shifted rank-1 (Fibonacci) lattice, each point jittered inside its own
    ``1/n`` stratum in s: even at every scale, but consecutive strands are not
    independent (their ``u`` differ by ``1/φ``), which uncombed hair shows as a pattern.

Particle ``j`` of every strand sits at ``t_j = j/(M-1)``: the root on the patch's root edge
``U1`` (t = 0), the tip on ``U2`` (t = 1). Since ``⌊M·j/(M-1)⌋ = j`` for ``j < M-1`` and the
last particle falls in the last layer, each layer of cells holds exactly one particle per
strand, as the paper counts them.
"""

import numpy as np
from numpy.typing import NDArray

from tsvpov.util.constants import INV_GOLDEN

INITIAL_FORMS = ("uniform", "stratified")


def particle_t(M: int) -> NDArray[np.float64]:
    """Parameters ``t_j`` of the ``M`` particles of every strand : (M,) float64."""
    if M == 1:
        return np.array([0.5])
    return np.arange(M) / (M - 1)


def initial_strands(n: int, M: int, *, rng: np.random.Generator, form: str = "uniform") -> NDArray[np.float64]:
    """Straight strands along t, spread evenly over s and u.

    Parameters
    ----------
    n : int
        Number of strands, >= 1.
    M : int
        Particles per strand (the grid's t resolution), >= 1.
    rng : numpy.random.Generator
    form : one of :data:`INITIAL_FORMS`

    Returns
    -------
    stu : (n, M, 3) float64
        Normalised ``(s, t, u)`` of every particle; ``s`` and ``u`` are constant along
        each strand.
    """
    if n < 1 or M < 1:
        raise ValueError(f"need n >= 1 and M >= 1, got n={n}, M={M}")
    # float64 both ways; NumPy's stubs call an int array plus a float64 one just "floating"
    s: NDArray[np.floating]
    u: NDArray[np.floating]
    if form == "uniform":
        s, u = rng.random(n), rng.random(n)
    elif form == "stratified":
        i = np.arange(n)
        s = (i + rng.random(n)) / n
        u = (i * INV_GOLDEN + rng.random()) % 1.0
    else:
        raise ValueError(f"form must be one of {INITIAL_FORMS}, not {form!r}")
    stu = np.empty((n, M, 3))
    stu[:, :, 0] = s[:, None]
    stu[:, :, 1] = particle_t(M)[None, :]
    stu[:, :, 2] = u[:, None]
    return stu
