"""Guides inside a patch: a reference surface whose interior hugs the head.

A Coons patch (Appendix A) is set by its four boundary curves alone; its interior is
their bilinear blend. Over a convex head that blend is a chord: a patch whose edges lie
near the scalp sinks into the head between them (docs/paper-notes.md, note 20). A patch
with ``hug = d`` keeps its boundary curves as drawn and has its interior lifted along the
surface normal wherever the head is nearer than ``d`` along that normal:

``S'(s, t) = S(s, t) + Σ_ij B_i(s) B_j(t) δ_ij n_ij``

with ``B`` the curves' own C¹ interpolating basis (:mod:`tsvpov.geometry.lagrange`) on a
``HUG_NODES × HUG_NODES`` grid of nodes, ``n_ij`` the unit normal of the shell at node
``(i, j)`` and ``δ_ij`` how far that node must rise: 0 on the border and where the head is
at least ``d`` away (the surface is never pulled towards the head), ``d - h`` where the
head is ``h < d`` behind the node, and ``e + d`` where the node is inside the head and
leaves it ``e`` ahead. Being an interpolant of the lifts, ``S'`` passes through every
lifted node and keeps the patch's smoothness, so the shell over it does not step.
"""

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.geometry.coons import CoonsPatch
from tsvpov.geometry.head import inside, Mesh, ray_mesh
from tsvpov.geometry.lagrange import weights
from tsvpov.model.shell import Shell

if TYPE_CHECKING:
    from tsvpov.style.hairstyle import Patch  # a later stage: named in annotations only

#: Nodes per side of the grid of lifts (the border ones stay at 0).
HUG_NODES = 17


@dataclass(frozen=True)
class LiftedSurface:
    """A reference surface plus a smooth lift: ``evaluate`` like :class:`CoonsPatch`.

    Attributes
    ----------
    base : CoonsPatch
    knots : (g,) float64
        Node parameters, the same in s and t.
    lift : (g, g, 3) float64
        The displacement at node ``(i, j)`` (``s = knots[i]``, ``t = knots[j]``).
    """

    base: "CoonsPatch | LiftedSurface"
    knots: NDArray[np.float64]
    lift: NDArray[np.float64]

    @property
    def breaks(self) -> NDArray[np.float64]:
        """The s values between which ``S'`` is one cubic in s : sorted (b,) float64."""
        return np.union1d(self.base.breaks, self.knots)

    def evaluate(self, s: ArrayLike, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                            NDArray[np.float64]]:
        """Points and partial derivatives of ``S'``, shaped as :meth:`CoonsPatch.evaluate`."""
        p, dp_ds, dp_dt = self.base.evaluate(s, t)
        s = np.asarray(s, dtype=np.float64)
        t = np.ravel(np.asarray(t, dtype=np.float64))
        g = self.knots.size
        # the t direction once per sample parameter: E[k, i] = Σ_j B_j(t_k) lift[i, j]
        ti, tw, tdw = weights(self.knots, t)
        e = np.zeros((t.size, g, 3))
        de = np.zeros((t.size, g, 3))
        for a in range(ti.shape[0]):
            e += tw[a][:, None, None] * self.lift[:, ti[a]].transpose(1, 0, 2)
            de += tdw[a][:, None, None] * self.lift[:, ti[a]].transpose(1, 0, 2)
        # then the s direction per point: D = Σ_i B_i(s) E[k, i]
        shape = np.broadcast_shapes(s.shape, t.shape)
        flat = np.broadcast_to(s, shape).reshape(-1)
        k = np.broadcast_to(np.arange(t.size), shape).reshape(-1)
        si, sw, sdw = weights(self.knots, flat)
        d = np.zeros((flat.size, 3))
        dd_ds = np.zeros((flat.size, 3))
        dd_dt = np.zeros((flat.size, 3))
        for a in range(si.shape[0]):
            node = e[k, si[a]]
            d += sw[a][:, None] * node
            dd_ds += sdw[a][:, None] * node
            dd_dt += sw[a][:, None] * de[k, si[a]]
        p += d.reshape(shape + (3,))
        dp_ds += dd_ds.reshape(shape + (3,))
        dp_dt += dd_dt.reshape(shape + (3,))
        return p, dp_ds, dp_dt


def hugged(shell: Shell, mesh: Mesh, distance: float, nodes: int = HUG_NODES) -> Shell:
    """The shell over its reference surface lifted to at least ``distance`` off the head,
    along its normal : Shell (``shell`` itself when nothing needs lifting).

    ``shell.surface`` must be a :class:`CoonsPatch`; ``mesh`` is the head.
    """
    knots = np.linspace(0.0, 1.0, nodes)
    s = np.repeat(knots[:, None], nodes, axis=1)  # s[i, j] = knots[i], t = knots[j]
    points = shell.to_world(s, knots, np.zeros_like(s)).reshape(-1, 3)
    normal = shell.normal(s, knots).reshape(-1, 3)
    border = np.zeros((nodes, nodes), dtype=bool)
    border[[0, -1], :] = border[:, [0, -1]] = True
    sunk = inside(mesh, points) & ~border.ravel()
    clear = ~sunk & ~border.ravel()
    rise: NDArray[np.float64] = np.zeros(len(points))  # (nodes²,), then (nodes, nodes)
    leave = ray_mesh(mesh, points[sunk], normal[sunk], ahead=True)  # where an inside node leaves the head
    rise[sunk] = np.where(np.isfinite(leave), leave + distance, 0.0)
    under = ray_mesh(mesh, points[clear], -normal[clear], ahead=True)  # the head under an outside node
    rise[clear] = np.where(np.isfinite(under), np.maximum(distance - under, 0.0), 0.0)
    rise = rise.reshape(nodes, nodes)
    if not rise.any():
        return shell
    lift = rise[..., None] * normal.reshape(nodes, nodes, 3)
    return Shell(LiftedSurface(shell.surface, knots, lift), shell.thickness, shell.flip)


def patch_shell(patch: "Patch", head: Mesh | None) -> Shell:
    """The shell a patch's strands are rebuilt in: its own, hugging ``head`` when the patch
    asks to : Shell."""
    if not patch.hug:
        return patch.shell
    assert head is not None, "a patch that hugs needs the head"  # build() reads it from render.head
    return hugged(patch.shell, head, patch.hug)
