"""§5: "a simple dynamics to the reference surface", with collision against the head
(docs/paper-notes.md, note 23).

The control points of every patch's boundary curves (``U1``, ``U2``, ``V1``, ``V2``) are the
particles of one position-based system (Müller, Heidelberger, Hennix and Ratcliff,
*Position Based Dynamics*, VRIPHYS 2006), all patches at once:

- The root curve ``U1`` is pinned: its points follow the frame's driven (keyed and posed)
  positions, moving linearly from one frame's to the next over the substeps.
- The other points move under gravity and a spring towards their driven positions
  (``stiffness``, 1/s²: 0 lets them hang free; larger keeps the styled shape), and lose
  speed at ``damping`` (1/s: the velocity is multiplied by ``exp(-damping · h)`` a substep).
  The springs are stiffer towards the root (``ROOT_GRIP``). The styled shape is taken to
  be where the hair rests: the springs also carry the gravity
  it was styled under, turned with the head (:meth:`Simulation.step`).
- Constraints keep, along each curve, the distance between neighbouring points (stretch)
  and between every other point (bend) at their rest lengths, those of the first frame;
  and, across the patch, the distance from each inner point of ``U2`` to the point of
  ``U1`` at the same s: the hair between them holds the tips up (stretch).
  They are projected Jacobi-style (each point moved by the mean of its constraints'
  corrections), so that every constraint of every patch is one array operation.
- A point that ends a substep inside the head is moved out through the nearest face plane,
  ``clearance`` in front of it (:func:`tsvpov.geometry.head.out_of`); a free hair's point
  no farther than :data:`~tsvpov.model.rooting.ROOT_CLEARANCE`, where the rooting lays
  the strands that lie on the skin.

A patch's free hairs (``free_hairs``) are simulated beside them, in the same substeps, as
chains of ``free_points`` particles each (:class:`Hairs`): the root pinned to the posed
scalp, looser springs (``free_stiffness``) towards its rest shape, one Jacobi pass of the
bend constraints, then the lengths restored exactly by *follow the leader*, root to tip,
with its velocity correction (Müller, Kim and Chentanez, *Fast Simulation of Inextensible
Hair and Fur*, VRIPHYS 2012), and the same head test. Every chain has the same number of
points, so all of them are arrays of shape (3, points, hairs), one coordinate at a time,
and each step of the sweep is one array operation over every hair.

Corners shared by two curves, and points two patches share, are one particle. Every step is
NumPy on fixed-size arrays in a fixed order, so the same frames give the same bytes.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Self

import numpy as np
from numpy.typing import ArrayLike

from tsvpov.geometry.head import Mesh, inside_coordinates, out_of
from tsvpov.model.rooting import ROOT_CLEARANCE

#: The names of the arrays :meth:`Simulation.state` may hold (the last three with free hairs).
STATE_ARRAYS = ("x", "v", "target", "hair_x", "hair_v", "hair_target")

#: The boundary curves, in the order :class:`~tsvpov.geometry.coons.CoonsPatch` takes them.
CURVES = ("u1", "u2", "v1", "v2")
#: How much stiffer the springs are at the root than at the tips: ``1 + ROOT_GRIP (1 - a)²``
#: at a fraction ``a`` of the way along the strand. Hair is held firmly near the scalp, and a
#: side curve that lagged right next to its pinned root would fold the surface there.
ROOT_GRIP = 20.0
#: The most substeps a frame and constraint iterations a substep an animation may ask for.
MAX_SUBSTEPS = 1000
MAX_FREE_POINTS = 200
MAX_ITERATIONS = 100
#: Follow the leader moves only the point behind each length, as if the hair's points grew
#: heavier towards the root. The correction (Müller, Kim and Chentanez 2012, their s_damping
#: in [0, 1]) takes this share of the next point's move back out of each point's velocity.
#: Measured on the swing scene with free hairs: at 0 the bend pass and the sweep pump energy
#: into the hairs until they fly about; at 0.9 most settle, but single hairs keep swinging
#: (or grow wilder with bend = 1); at 1 every hair settles as the damping predicts.
FOLLOW_CORRECTION = 1.0


@dataclass(frozen=True)
class Dynamics:
    """The ``[dynamics]`` table of an animation (units: metres and seconds; positions are
    converted with the hairstyle's ``meters_per_unit``).

    Attributes
    ----------
    gravity : (3,) tuple, m/s²
    damping : float, 1/s, >= 0
    stiffness : float, 1/s², >= 0
        How strongly each point is pulled towards its driven position.
    free_stiffness : float, 1/s², >= 0
        The same for the free hairs (looser: they fly out further).
    free_points : int
        Points of each free hair's chain (its samples are moved with them).
    stretch, bend : float in [0, 1]
        The share of each constraint's error corrected per iteration (free hairs: ``bend``
        only, once a substep; follow the leader keeps their lengths).
    substeps : int
        Steps of the simulation per frame.
    iterations : int
        The curves' constraint projections per substep.
    clearance : float, world units
        How far in front of the head a point pushed out of it is put.
    """

    gravity: tuple[float, float, float] = (0.0, -9.81, 0.0)
    damping: float = 3.0
    stiffness: float = 100.0
    free_stiffness: float = 20.0
    free_points: int = 20
    stretch: float = 1.0
    bend: float = 0.5
    substeps: int = 16
    iterations: int = 4
    clearance: float = 0.01


class Simulation:
    """The boundary curves of every patch, and the free hairs, simulated frame by frame.

    Parameters
    ----------
    dynamics : Dynamics
    driven : list of dict
        Per patch, ``{curve: (k, 3) control points}`` of the first frame: the rest shape,
        and where the simulation starts (at rest).
    fps : float
        Frames per second.
    meters_per_unit : float
    chains : list or None
        Per patch, its free hairs as chains of points, (m, P, 3) or None, P the same for
        every patch (:class:`Hairs`).

    Attributes
    ----------
    x, v, target : (n, 3) float64
        The curves' particles: positions, velocities, and where the driven curves put them.
    free : (n,) bool
        The particles that move (not on a root curve).
    hairs : Hairs or None
    """

    def __init__(self, dynamics: Dynamics, driven: Sequence[Mapping[str, ArrayLike]], *, fps: float,
                 meters_per_unit: float, chains: Sequence[np.ndarray | None] | None = None) -> None:
        self.dynamics = dynamics
        self.h = 1.0 / (fps * dynamics.substeps)
        self.gravity = np.asarray(dynamics.gravity, dtype=np.float64) / meters_per_unit
        self.shapes = [{c: np.asarray(d[c]).shape for c in CURVES} for d in driven]
        # particles: every curve's points, corners once (U1 and U2 whole, V1 and V2 without ends)
        index, pinned, count = [], [], 0
        pairs, bends = [], []
        for shape in self.shapes:
            nu, nv = shape["u1"][0], shape["v1"][0]
            u1 = np.arange(count, count + nu)
            u2 = np.arange(count + nu, count + nu + shape["u2"][0])
            count += nu + shape["u2"][0]
            inner1 = np.arange(count, count + nv - 2)
            inner2 = np.arange(count + nv - 2, count + 2 * (nv - 2))
            count += 2 * (nv - 2)
            v1 = np.concatenate([[u1[0]], inner1, [u2[0]]])
            v2 = np.concatenate([[u1[-1]], inner2, [u2[-1]]])
            index.append({"u1": u1, "u2": u2, "v1": v1, "v2": v2})
            pinned.append(u1)
            for curve in (u1, u2, v1, v2):
                pairs.append(np.stack([curve[:-1], curve[1:]], axis=1))
                bends.append(np.stack([curve[:-2], curve[2:]], axis=1))
            # the hair between the curves: each tip point hangs from the root point at its s
            roots = u1[np.rint(np.linspace(0, nu - 1, len(u2))).astype(np.intp)]
            pairs.append(np.stack([roots[1:-1], u2[1:-1]], axis=1))
        # a point two patches share (their common edge) is one particle, so that they stay joined
        x = np.zeros((count, 3))
        for d, idx in zip(driven, index):
            for c in ("v1", "v2", "u1", "u2"):
                x[idx[c]] = np.asarray(d[c], dtype=np.float64)
        _, first, merged = np.unique(x, axis=0, return_index=True, return_inverse=True)
        renumber = np.argsort(np.argsort(first, kind="stable"), kind="stable")[merged.ravel()]  # in order of first use
        count = len(first)
        self.index = [{c: renumber[i] for c, i in idx.items()} for idx in index]
        pinned = [renumber[p] for p in pinned]
        pairs = [renumber[p] for p in pairs]
        bends = [renumber[b] for b in bends]
        # how far along its strand each point is: 0 on U1, 1 on U2, the V curves in between
        along = np.zeros(count)
        for idx in self.index:
            for c in ("v1", "v2"):
                along[idx[c]] = np.linspace(0.0, 1.0, len(idx[c]))
            along[idx["u2"]] = 1.0
        self.grip = 1.0 + ROOT_GRIP * (1.0 - along) ** 2
        self.stiffness = dynamics.stiffness * self.grip
        self.free = np.ones(count, dtype=bool)
        self.pinned = np.unique(np.concatenate(pinned))
        self.free[self.pinned] = False
        self.constraints = np.concatenate(pairs + bends)
        self.weights = np.concatenate([np.full(sum(len(p) for p in pairs), dynamics.stretch),
                                       np.full(sum(len(b) for b in bends), dynamics.bend)])
        self.x = self._gather(driven)
        self.v = np.zeros_like(self.x)
        self.target = self.x.copy()
        i, j = self.constraints.T
        self.rest = np.linalg.norm(self.x[j] - self.x[i], axis=1)
        w = self.free.astype(np.float64)
        total = w[i] + w[j]
        self._share = np.divide(np.stack([w[i], w[j]], axis=1), total[:, None], out=np.zeros((len(i), 2)),
                                where=total[:, None] > 0)
        self._per_point = np.maximum(np.bincount(self.constraints.ravel(), minlength=count), 1)
        self._ends = (np.ascontiguousarray(self.constraints[:, 0]), np.ascontiguousarray(self.constraints[:, 1]))
        self._both = np.concatenate(self._ends)
        self._moving = w[:, None]
        has_chains = chains is not None and any(c is not None and len(c) for c in chains)
        self.hairs = Hairs(dynamics, chains, self.h) if has_chains and chains is not None else None

    def _gather(self, curves):
        """(n, 3) particle positions from per-patch curves (corners taken from U1 and U2)."""
        x = np.zeros((len(self.free), 3))
        for d, idx in zip(curves, self.index):
            for c in ("v1", "v2", "u1", "u2"):  # U1 and U2 last: their corners win
                x[idx[c]] = np.asarray(d[c], dtype=np.float64)
        return x

    def chains(self) -> list[np.ndarray | None]:
        """Per patch, its free hairs' chains now, (m, P, 3), or None."""
        return [None] * len(self.index) if self.hairs is None else self.hairs.chains()

    def curves(self) -> list[dict[str, np.ndarray]]:
        """Per patch, ``{curve: (k, 3) control points}`` now."""
        return [{c: self.x[idx[c]].copy() for c in CURVES} for idx in self.index]

    def kinetic_energy(self) -> float:
        """½ Σ |v|² over the moving points, curves' and free hairs', in world units²/s²
        (unit masses)."""
        hairs = 0.0 if self.hairs is None else 0.5 * float(np.sum(self.hairs.v ** 2))
        return 0.5 * float(np.sum(self.v[self.free] ** 2)) + hairs

    def state(self) -> dict[str, np.ndarray]:
        """The arrays a checkpoint keeps, by name (of :data:`STATE_ARRAYS`) : dict."""
        out = {"x": self.x, "v": self.v, "target": self.target}
        if self.hairs is not None:
            out.update({"hair_x": self.hairs.x, "hair_v": self.hairs.v, "hair_target": self.hairs.target})
        return out

    def restore(self, state: Mapping[str, ArrayLike]) -> None:
        """Take the arrays of :meth:`state` back (each the shape it has here)."""
        self.x, self.v, self.target = (np.array(state[k], dtype=np.float64) for k in ("x", "v", "target"))
        if self.hairs is not None:
            h = self.hairs
            h.x, h.v, h.target = (np.array(state[k], dtype=np.float64) for k in ("hair_x", "hair_v", "hair_target"))

    def step(self, driven: Sequence[Mapping[str, ArrayLike]], head: Mesh | None = None,
             rotation: ArrayLike | None = None, chains: Sequence[np.ndarray | None] | None = None) -> None:
        """Advance one frame towards the frame's driven curves (per patch, as in the
        constructor) and chains, colliding with ``head`` (the frame's posed Mesh, or None).

        ``rotation`` (3, 3), the head's at this frame: the styled shape is where the hair
        rests under gravity, so the springs hold up the gravity the style was made under,
        turned with the head (a turn about the vertical changes nothing; a tilt lets the
        hair droop towards the new down). With ``stiffness`` 0 there are no springs, and
        the hair hangs under gravity alone.
        """
        d = self.dynamics
        start, goal = self.target, self._gather(driven)
        pinned, h = self.pinned, self.h
        fade = np.exp(-d.damping * h) * self._moving
        turned = (np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)) @ self.gravity
        pull = self.gravity - (turned if d.stiffness > 0.0 else 0.0)  # no springs, nothing held
        hairs = None
        if self.hairs is not None:
            if chains is None:
                raise ValueError("a simulation with free hairs needs their chains at every step")
            hairs = self.hairs.begin(chains, self.gravity - (turned if d.free_stiffness > 0.0 else 0.0))
        stiffness = self.stiffness[:, None]
        for k in range(1, d.substeps + 1):
            target = start + (goal - start) * (k / d.substeps)
            before = self.x.copy()
            self.v += h * (pull + stiffness * (target - self.x)) * self._moving
            self.x += h * self.v
            self.x[pinned] = target[pinned]
            coords = np.ascontiguousarray(self.x.T)  # one coordinate at a time
            for _ in range(d.iterations):
                self._project(coords)
            self.x[:] = coords.T
            if hairs is not None:
                hairs.advance(k / d.substeps)
            if head is not None:
                self._collide(head)
            self.v = (self.x - before) * (1.0 / h)
            self.v *= fade
            if hairs is not None:
                hairs.settle()
        self.target = goal
        if hairs is not None:
            hairs.end()

    def _collide(self, head):
        """Moving points in the head, curves' and free hairs', moved out of it: one test
        for both. Pinned points (the root curves, the free hairs' roots) stay where the
        driven curves put them, inside or not."""
        n = len(self.x)
        hairs = [] if self.hairs is None else [self.hairs.x[:, 1:].reshape(3, -1)]  # a view, rows contiguous
        coords = np.concatenate([self.x.T] + hairs, axis=1)
        found = inside_coordinates(head, coords)
        found[:n] &= self.free
        sunk = np.flatnonzero(found)
        if sunk.size:
            curve = sunk < n
            self.x[sunk[curve]] = out_of(head, coords[:, sunk[curve]].T, self.dynamics.clearance)
            if hairs and not curve.all():
                # a free hair may rest on the skin (``lie``), nearer it than the curves'
                # clearance: pushed no farther than the rooting lays strands, or every push
                # past where it rests would throw it off the skin again
                x, s = self.hairs.x, sunk[~curve] - n
                out = out_of(head, coords[:, sunk[~curve]].T, min(self.dynamics.clearance, ROOT_CLEARANCE))
                x[:, 1 + s // x.shape[2], s % x.shape[2]] = out.T

    def _project(self, coords):
        """One Jacobi pass over every stretch and bend constraint, on the curves' points
        given coordinates first, (3, n), in place."""
        i, j = self._ends
        delta = coords[:, j] - coords[:, i]
        length = np.sqrt(delta[0] * delta[0] + delta[1] * delta[1] + delta[2] * delta[2])
        scale = (length - self.rest) * self.weights / np.maximum(length, 1e-300)
        # each constraint moves its two ends towards each other, in shares; summed per point
        near, far = scale * self._share[:, 0], -scale * self._share[:, 1]
        count = coords.shape[1]
        for axis in range(3):
            pull = np.concatenate([near * delta[axis], far * delta[axis]])
            coords[axis] += np.bincount(self._both, weights=pull, minlength=count) / self._per_point


class Hairs:
    """The free hairs of every patch as chains of points, simulated in a
    :class:`Simulation`'s substeps.

    Positions, velocities and targets are (3, P, M) float64: coordinate, point along the
    chain (0 the root) and hair, the patches' hairs one after another. Each substep:

    1. The root follows the driven (posed) scalp; every other point moves under gravity and
       a spring towards its driven position, ``free_stiffness`` with the curves' grip
       towards the root.
    2. One Jacobi pass of the bend constraints (every other point, ``bend``).
    3. Follow the leader, root to tip: each point is put back on the line from the point
       before it, at its rest distance, so that no hair stretches.
    4. Points in the head are moved out of it.
    5. Velocities from the moves, less ``FOLLOW_CORRECTION`` of the next point's
       follow-the-leader correction, then damped.

    Parameters
    ----------
    dynamics : Dynamics
    chains : list
        Per patch, its free hairs' chains at rest, (m, P, 3), or None; P the same for all.
    h : float
        The substep, seconds.
    """

    def __init__(self, dynamics: Dynamics, chains: Sequence[np.ndarray | None], h: float) -> None:
        self.dynamics, self.h = dynamics, h
        self.blocks: list[slice | None]  # per patch, its hairs' place in the arrays, or None
        self.blocks, arrays, at = [], [], 0
        points = {np.shape(c)[1] for c in chains if c is not None and len(c)}
        if len(points) != 1:
            raise ValueError("every patch's free hairs need chains of the same number of points")
        for chain in chains:
            if chain is None or len(chain) == 0:
                self.blocks.append(None)
                continue
            chain = np.asarray(chain, dtype=np.float64)
            arrays.append(chain.transpose(2, 1, 0))
            self.blocks.append(slice(at, at + len(chain)))
            at += len(chain)
        self.x = np.ascontiguousarray(np.concatenate(arrays, axis=2))
        self.v = np.zeros_like(self.x)
        self.target = self.x.copy()
        P = self.x.shape[1]
        along = np.linspace(0.0, 1.0, P)
        self.stiffness = (dynamics.free_stiffness * (1.0 + ROOT_GRIP * (1.0 - along) ** 2))[None, :, None]
        self._h_stiffness = h * self.stiffness
        self.rest = self._lengths(1)
        self.rest_bend = self._lengths(2) if P > 2 else None
        # the bend pass: the pair from the root moves only its far end; a point in two
        # pairs takes the mean of their corrections
        near, far = np.full(P - 2, 0.5), np.full(P - 2, 0.5)
        if P > 2:
            near[0], far[0] = 0.0, 1.0
        count = np.zeros(P)
        count[:-2] += 1
        count[2:] += 1
        count = np.maximum(count, 1.0)
        self._near = (near / count[:-2])[None, :, None]
        self._far = (far / count[2:])[None, :, None]
        if self.rest_bend is not None:
            self._bend_rest = dynamics.bend * self.rest_bend

    def _lengths(self, apart):
        d = self.x[:, apart:] - self.x[:, :-apart]
        return np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])

    def chains(self) -> list[np.ndarray | None]:
        """Per patch, its chains now, (m, P, 3), or None."""
        return [None if b is None else self.x[:, :, b].transpose(2, 1, 0).copy() for b in self.blocks]

    def begin(self, chains: Sequence[np.ndarray | None], pull: np.ndarray) -> Self:
        """Start a frame towards ``chains`` (per patch, as in the constructor), with
        ``pull`` (3,) the acceleration of gravity less what the springs hold."""
        goal = np.empty_like(self.x)
        for chain, b in zip(chains, self.blocks):
            if b is not None:
                if chain is None:
                    raise ValueError("a simulation with free hairs needs their chains at every step")
                goal[:, :, b] = np.asarray(chain, dtype=np.float64).transpose(2, 1, 0)
        self._frame = (self.target, goal, pull[:, None, None])
        return self

    def end(self) -> None:
        self.target = self._frame[1]

    def advance(self, fraction: float) -> None:
        """A substep's moves, ``fraction`` of the way from the last frame's targets to this
        one's: forces, bend, follow the leader (then the head test, by the Simulation)."""
        d, h = self.dynamics, self.h
        start, goal, pull = self._frame
        x, v = self.x, self.v
        target = start + (goal - start) * fraction
        self._before = x.copy()
        v += self._h_stiffness * (target - x) + h * pull
        x += h * v
        x[:, 0] = target[:, 0]
        if self.rest_bend is not None and d.bend > 0.0:
            self._bend()
        self._moved = self._follow()

    def settle(self) -> None:
        """The substep's velocities from its moves, less the follow-the-leader correction,
        damped."""
        d, h, v = self.dynamics, self.h, self.v
        fade = np.exp(-d.damping * h) / h
        np.subtract(self.x, self._before, out=v)
        v *= fade
        v[:, 1:-1] -= (FOLLOW_CORRECTION * fade) * self._moved[:, 1:]
        v[:, 0] = 0.0

    def _bend(self):
        """One Jacobi pass over the bend constraints (every other point)."""
        x = self.x
        delta = x[:, 2:] - x[:, :-2]
        square = delta * delta
        length = np.sqrt(square[0] + square[1] + square[2])
        np.maximum(length, 1e-300, out=length)
        delta *= self.dynamics.bend - self._bend_rest / length  # bend · (length - rest) / length
        x[:, :-2] += delta * self._near
        x[:, 2:] -= delta * self._far

    def _follow(self):
        """Follow the leader: each point from the root on is put back on the line from the
        point before it, at its rest distance : (3, P-1, M), how far each was moved."""
        x, rest = self.x, self.rest
        moved = np.empty((3, x.shape[1] - 1, x.shape[2]))
        length = np.empty(x.shape[2])
        for i in range(1, x.shape[1]):  # in place, each call over every hair
            delta = moved[:, i - 1]
            np.subtract(x[:, i], x[:, i - 1], out=delta)
            np.einsum("kh,kh->h", delta, delta, out=length)
            np.sqrt(length, out=length)
            np.maximum(length, 1e-300, out=length)
            np.divide(rest[i - 1], length, out=length)
            length -= 1.0
            delta *= length
            x[:, i] += delta
        return moved
