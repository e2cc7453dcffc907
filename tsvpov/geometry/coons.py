"""Appendix A: the Coons patch, the reference surface ``P = S(s, t)`` of §2.2.

``S(s,t) = (1-t) U1(s) + t U2(s) + (1-s) L(t) + s R(t)`` with
``L(t) = V1(t) - (1-t) V1(0) - t V1(1)`` and ``R(t) = V2(t) - (1-t) V2(0) - t V2(1)``.
``U1`` is the edge ``t = 0`` (the hair roots), ``U2`` the edge ``t = 1`` (the tips), ``V1``
the edge ``s = 0`` and ``V2`` the edge ``s = 1``.
"""

from dataclasses import dataclass
from typing import Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.util.constants import CORNER_TOLERANCE, DEGENERACY_SAMPLES, DEGENERATE_NORMAL
from tsvpov.geometry.lagrange import Basis, Curve, weights


class PatchError(ValueError):
    """A patch whose boundary does not close or whose surface has no normal.

    ``key`` names the offending boundary curve(s) for the hairstyle reader.
    """

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(message)


@dataclass(frozen=True)
class CoonsPatch:
    """A bilinearly blended Coons patch over four local-Lagrange boundary curves.

    Attributes
    ----------
    u1, u2 : Curve
        The boundary curves ``U1(s)`` (t = 0) and ``U2(s)`` (t = 1), 3-D.
    v1, v2 : Curve
        The boundary curves ``V1(t)`` (s = 0) and ``V2(t)`` (s = 1), 3-D.
    """

    u1: Curve
    u2: Curve
    v1: Curve
    v2: Curve

    @classmethod
    def from_points(cls, u1: ArrayLike, u2: ArrayLike, v1: ArrayLike, v2: ArrayLike) -> Self:
        """Build a patch from control points, each ``(m, 3)``, and check it (note 10)."""
        patch = cls(*(Curve.uniform(np.asarray(c, dtype=np.float64)) for c in (u1, u2, v1, v2)))
        patch.check()
        return patch

    @property
    def size(self) -> float:
        """Diagonal of the control points' bounding box, the patch's length scale."""
        pts = np.concatenate([c.points for c in (self.u1, self.u2, self.v1, self.v2)])
        return float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))

    def check(self) -> None:
        """Raise :class:`PatchError` if corners do not meet or the normal vanishes.

        docs/paper-notes.md, note 10: ``U1(0)=V1(0)``, ``U1(1)=V2(0)``, ``U2(0)=V1(1)``,
        ``U2(1)=V2(1)``. A mismatch is bad input, not something to paper over.
        """
        scale = self.size
        if scale == 0.0:
            raise PatchError("", "all control points coincide; the patch has no area")
        corners = (
            ("u1", 0, "v1", 0, "U1(0) = V1(0)"),
            ("u1", -1, "v2", 0, "U1(1) = V2(0)"),
            ("u2", 0, "v1", -1, "U2(0) = V1(1)"),
            ("u2", -1, "v2", -1, "U2(1) = V2(1)"),
        )
        for a, ia, b, ib, rule in corners:
            pa = getattr(self, a).points[ia]
            pb = getattr(self, b).points[ib]
            gap = float(np.linalg.norm(pa - pb))
            if gap > CORNER_TOLERANCE * scale:
                raise PatchError(
                    f"{a}/{b}",
                    f"the boundary curves do not meet at a corner: {rule} is required, but "
                    f"{a} {'starts' if ia == 0 else 'ends'} at {_fmt(pa)} and {b} "
                    f"{'starts' if ib == 0 else 'ends'} at {_fmt(pb)} (gap {gap:.3g}). "
                    "Make the shared corner the same point in both curves.",
                )
        g = np.linspace(0.0, 1.0, DEGENERACY_SAMPLES)
        s, t = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
        _, ds, dt = self.evaluate(s, t)
        normal = np.cross(ds, dt)
        length = np.linalg.norm(normal, axis=1)
        bad = length <= DEGENERATE_NORMAL * scale * scale
        if bad.all():
            raise PatchError("", "the patch is degenerate: it has zero area")
        if bad.any():
            k = int(np.argmax(bad))
            raise PatchError(
                "",
                "the surface normal vanishes at (s, t) = "
                f"({s[k]:.3g}, {t[k]:.3g}), so the shell has no depth direction there "
                "(a collapsed edge or a fold). Give every boundary curve a length and "
                "keep the patch free of folds.",
            )
        # A fold can fall between the samples: the normal then turns over from one sample
        # to the next, where a smooth surface's normals agree.
        unit = (normal / length[:, None]).reshape(len(g), len(g), 3)
        for axis, name in ((0, "s"), (1, "t")):
            before, after = (np.take(unit, range(0, len(g) - 1), axis=axis), np.take(unit, range(1, len(g)), axis=axis))
            turned = np.einsum("ijk,ijk->ij", before, after) <= 0.0
            if turned.any():
                i, j = np.argwhere(turned)[0]
                raise PatchError(
                    "",
                    f"the surface folds over itself near (s, t) = ({g[i]:.3g}, {g[j]:.3g}): its normal turns "
                    f"over between neighbouring points in {name}. Move the control points so that the "
                    "boundary curves do not cross or double back.",
                )

    @property
    def breaks(self) -> NDArray[np.float64]:
        """The s values between which ``S`` is one cubic in s : sorted (b,) float64."""
        return np.union1d(self.u1.knots, self.u2.knots)

    def evaluate(self, s: ArrayLike,
                 t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Points and partial derivatives of ``S``.

        Parameters
        ----------
        s : (..., k) float64
        t : (k,) float64
            Broadcast against ``s`` along its last axis. Strands share their sample
            parameters in t, so the t terms are evaluated once per sample, not per strand.

        Returns
        -------
        p, dp_ds, dp_dt : (..., k, 3) float64
        """
        s = np.asarray(s, dtype=np.float64)
        t = np.ravel(np.asarray(t, dtype=np.float64))
        shape = np.broadcast_shapes(s.shape, t.shape) + (3,)
        left, dleft = self._edge_term(self.v1, t)
        right, dright = self._edge_term(self.v2, t)
        flat = s.ravel()
        basis: Basis | None = weights(self.u1.knots, flat)
        u1, du1 = self.u1.evaluate(flat, basis)
        if not np.array_equal(self.u2.knots, self.u1.knots):
            basis = None  # U2 has another number of control points
        u2, du2 = self.u2.evaluate(flat, basis)
        u1, du1, u2, du2 = (a.reshape(shape) for a in (u1, du1, u2, du2))
        s_, t_ = s[..., None], t[:, None]
        # S = U1 + t (U2 - U1) + L + s (R - L), written in place: one row per strand sample.
        p = u2 - u1
        dp_dt = p.copy()
        p *= t_
        p += u1
        p += left
        p += s_ * (right - left)
        dp_ds = du2 - du1
        dp_ds *= t_
        dp_ds += du1
        dp_ds += right - left
        dp_dt += dleft
        dp_dt += s_ * (dright - dleft)
        return p, dp_ds, dp_dt

    @staticmethod
    def _edge_term(v: Curve, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``V(t) - (1-t) V(0) - t V(1)`` and its derivative, for L(t) and R(t)."""
        pts, dpts = v.evaluate(t)
        v0, v1 = v.points[0], v.points[-1]
        t_ = t[:, None]
        return pts - (1 - t_) * v0 - t_ * v1, dpts + v0 - v1


def _fmt(p: NDArray[np.float64]) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in p) + ")"
