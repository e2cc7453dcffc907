"""§2.1–2.2: the thin shell volume over a reference surface, and its grid of cells.

A point ``(s, t, u)`` of the normalised TSV maps to world space as
``p = S(s, t) + T · u · n(s, t)`` with ``n`` the *unit* normal (docs/paper-notes.md, note 9), so the
shell is ``T`` thick everywhere whatever the surface's parameterisation. ``u = 0`` is the
innermost hair, on the reference surface; ``u = 1`` the outermost.
"""

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.geometry.coons import CoonsPatch
from tsvpov.util.constants import WORLD_CHUNK

if TYPE_CHECKING:
    from tsvpov.model.hug import LiftedSurface  # imports this module: a name for annotations only


@dataclass(frozen=True)
class Shell:
    """A thin shell volume.

    Attributes
    ----------
    surface : CoonsPatch or LiftedSurface
        The reference surface ``S(s, t)`` (:func:`tsvpov.model.hug.hugged` lifts one off the head).
    thickness : float
        ``T``, in world units, > 0.
    flip : bool
        Offset along ``-n`` instead of ``n`` (for a patch whose natural normal points
        into the head).
    """

    surface: "CoonsPatch | LiftedSurface"
    thickness: float
    flip: bool = False

    def normal(self, s: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """Oriented unit normals; ``s`` : (..., k), ``t`` : (k,) → (..., k, 3)."""
        _, ds, dt = self.surface.evaluate(s, t)
        return self._unit_normal(ds, dt)

    def to_world(self, s: ArrayLike, t: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """World positions of shell points.

        Parameters
        ----------
        s, u : (..., k) float64
        t : (k,) float64
            Shared along the last axis (see :meth:`CoonsPatch.evaluate`).

        Returns
        -------
        (..., k, 3) float64
        """
        s = np.asarray(s, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        t = np.ravel(np.asarray(t, dtype=np.float64))
        if s.ndim < 2:
            return self._to_world(self.surface, s, t, u)
        k = t.size
        flat_s, flat_u = s.reshape(-1, k), u.reshape(-1, k)
        # Many strands share the t of their samples: S(·, t_k) is one cubic in s between the
        # surface's breaks, so each row's cubics are found once and evaluated for them all.
        rows = RowCubics(self.surface, t) if flat_s.shape[0] >= ROW_TABLE_MIN else None
        # Strands in chunks: the temporaries stay small enough to be reused from cache
        # instead of being allocated (and page-faulted) afresh at full size.
        out = np.empty(s.shape + (3,))
        flat_out = out.reshape(-1, k, 3)
        step = max(1, WORLD_CHUNK // k)
        for i in range(0, flat_s.shape[0], step):
            chunk = slice(i, i + step)
            if rows is None:
                flat_out[chunk] = self._to_world(self.surface, flat_s[chunk], t, flat_u[chunk])
            else:
                flat_out[chunk] = self._rows_to_world(rows, flat_s[chunk], flat_u[chunk]).T.reshape(-1, k, 3)
        return out

    def _rows_to_world(self, rows, s, u):
        """:meth:`_to_world` through ``rows`` (a :class:`RowCubics`), coordinates first: (3, s.size)."""
        p, ds, dt = rows.evaluate_by_coordinate(s)
        n = _cross(ds, dt)
        scale = self.thickness * u.ravel()
        scale /= np.sqrt(np.einsum("ij,ij->j", n, n))
        if self.flip:
            scale *= -1.0
        n *= scale
        p += n
        return p

    def _to_world(self, surface, s, t, u):
        p, ds, dt = surface.evaluate(s, t)
        n = self._unit_normal(ds, dt)
        n *= (self.thickness * u)[..., None]
        p += n
        return p

    def _unit_normal(self, ds, dt):
        n = np.cross(ds, dt)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        if self.flip:
            n *= -1.0
        return n


#: Strands from which :meth:`Shell.to_world` evaluates through :class:`RowCubics`.
ROW_TABLE_MIN = 64


class RowCubics:
    """A surface at fixed sample parameters ``t``, as one cubic in s per row and interval.

    The surfaces of :mod:`tsvpov.geometry.coons` and :mod:`tsvpov.model.hug` are, at each fixed ``t``, C¹ cubic
    pieces in s between their ``breaks`` (their curves' knots), and so are their t
    derivatives. Each piece's coefficients are solved from the surface at four s inside it,
    so evaluating is a look-up and three Horner steps: the same values to rounding.
    """

    #: Where inside each interval the surface is sampled (fractions of it).
    NODES = np.array([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0])

    def __init__(self, surface: "CoonsPatch | LiftedSurface", t: ArrayLike) -> None:
        t = np.ravel(np.asarray(t, dtype=np.float64))
        self.t = t
        self.breaks = b = np.asarray(surface.breaks, dtype=np.float64)
        width = np.diff(b)
        s = (b[:-1, None] + width[:, None] * self.NODES[None, :]).ravel()  # (intervals · 4,)
        # every row samples the same s: (intervals · 4, k) strands of k samples
        p, _, dp_dt = surface.evaluate(np.broadcast_to(s[:, None], (s.size, t.size)), t)
        vander = np.vander(self.NODES, 4, increasing=True)  # value = Σ c_j x^j
        solve = np.linalg.inv(vander)
        shape = (len(width), 4, t.size, 3)
        # coefficients by (power · xyz, row · intervals + interval): one gather per sample
        self.p = np.ascontiguousarray(np.einsum("jn,inkd->jdki", solve, p.reshape(shape)).reshape(12, -1))
        self.dt = np.ascontiguousarray(np.einsum("jn,inkd->jdki", solve, dp_dt.reshape(shape)).reshape(12, -1))
        self.width = width

    def evaluate(self, s: ArrayLike, t: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        """Points and partial derivatives, as the surface's own ``evaluate`` (``t`` must be
        the table's)."""
        s = np.asarray(s, dtype=np.float64)
        return tuple(np.moveaxis(a, 0, -1).reshape(s.shape + (3,)) for a in self.evaluate_by_coordinate(s))

    def evaluate_by_coordinate(self, s: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                            NDArray[np.float64]]:
        """``evaluate`` with x, y and z first: three (3, s.size) arrays, each coordinate
        contiguous (NumPy runs long loops over them, not loops of 3)."""
        s = np.asarray(s, dtype=np.float64)
        n_int = len(self.width)
        i = np.clip(np.searchsorted(self.breaks, s, side="right") - 1, 0, n_int - 1)
        width = self.width[i].ravel()
        x = (s.ravel() - self.breaks[i].ravel()) / width
        i += np.arange(self.t.size) * n_int  # (row · intervals + interval)
        at = i.ravel()
        c = np.take(self.p, at, axis=1)
        p = _horner(c, x)
        dp_ds = c[9:12] * (3.0 * x)
        dp_ds += 2.0 * c[6:9]
        dp_ds *= x
        dp_ds += c[3:6]
        dp_ds /= width
        dp_dt = _horner(np.take(self.dt, at, axis=1), x)
        return p, dp_ds, dp_dt


def _horner(c, x):
    """``Σ_j c_j x^j`` for cubics ``c`` (12: power · xyz, m) at ``x`` (m,) : (3, m)."""
    out = c[9:12] * x
    out += c[6:9]
    out *= x
    out += c[3:6]
    out *= x
    out += c[0:3]
    return out


def _cross(a, b):
    """Cross products of vectors stored coordinates first: (3, m) × (3, m) → (3, m)."""
    out = np.empty_like(a)
    np.multiply(a[1], b[2], out=out[0])
    out[0] -= a[2] * b[1]
    np.multiply(a[2], b[0], out=out[1])
    out[1] -= a[0] * b[2]
    np.multiply(a[0], b[1], out=out[2])
    out[2] -= a[1] * b[0]
    return out


@dataclass(frozen=True)
class Grid:
    """The ``L × M × N`` cells of a normalised TSV (§2.1).

    Cell ``(i, j, k)`` (0-based here; 1-based in the paper) holds the particles whose
    ``(s, t, u)`` quantise to it. ``k = N - 1`` is the outermost layer.
    """

    L: int
    M: int
    N: int

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.L, self.M, self.N)

    def cells(self, stu: ArrayLike) -> NDArray[np.intp]:
        """Cell indices of particles: ``stu`` (..., 3) → (..., 3) intp.

        Coordinates are in ``[0, 1]``; the closed upper face belongs to the last cell.
        """
        stu = np.asarray(stu, dtype=np.float64)
        dims = np.array(self.shape)
        return np.minimum((stu * dims).astype(np.intp), dims - 1)

    def flat(self, stu: ArrayLike) -> NDArray[np.intp]:
        """Flat cell numbers ``(i·M + j)·N + k`` of particles : (...,) intp."""
        ijk = self.cells(stu)
        return (ijk[..., 0] * self.M + ijk[..., 1]) * self.N + ijk[..., 2]

    def counts(self, stu: ArrayLike) -> NDArray[np.intp]:
        """Particles per cell : (L, M, N) int64."""
        flat = self.flat(stu).ravel()
        return np.bincount(flat, minlength=self.L * self.M * self.N).reshape(self.shape)

    def density(self, stu: ArrayLike) -> NDArray[np.float64]:
        """The density ρ of §2.1 and §4.2: the number of particles in each cell.

        "ρ(V) is proportional to the number of the particles in the cell", and ``Th`` is
        "the optical thickness of each hair" (docs/paper-notes.md, note 11): each particle
        in a cell above adds ``Th`` to ``Φ``, so twice the hair casts twice the shadow.

        Returns
        -------
        (L, M, N) float64
        """
        return self.counts(stu).astype(np.float64)


def outward_fraction(shell: Shell, centre: ArrayLike, samples: int = 9) -> float:
    """Share of the shell's normals that point away from ``centre`` : float in [0, 1].

    docs/paper-notes.md, note 9: the normal's orientation must be checkable. For hair around a head,
    ``centre`` is the head's (or the hairstyle's) centre and the answer should be 1;
    0 means the patch wants ``flip_normal``.
    """
    g = (np.arange(samples) + 0.5) / samples
    s, t = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    p = shell.to_world(s, t, np.zeros_like(s))
    n = shell.normal(s, t)
    return float(np.mean(np.einsum("ij,ij->i", n, p - np.asarray(centre)) > 0.0))
