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
  ``clearance`` in front of it (:func:`.head.out_of`).

A patch's free hairs (``free_hairs``) join the same system as chains of ``free_points``
particles each: the root pinned to the posed scalp, stretch and bend along the chain, looser
springs (``free_stiffness``) towards its rest shape, and the same head test.

Corners shared by two curves, and points two patches share, are one particle. Every step is NumPy on fixed-size arrays in a
fixed order, so the same frames give the same bytes.
"""

from dataclasses import dataclass

import numpy as np

from .head import inside, out_of

#: The boundary curves, in the order :class:`~tsvpov.coons.CoonsPatch` takes them.
CURVES = ("u1", "u2", "v1", "v2")
#: How much stiffer the springs are at the root than at the tips: ``1 + ROOT_GRIP (1 - a)²``
#: at a fraction ``a`` of the way along the strand. Hair is held firmly near the scalp, and a
#: side curve that lagged right next to its pinned root would fold the surface there.
ROOT_GRIP = 20.0
#: The most substeps a frame and constraint iterations a substep an animation may ask for.
MAX_SUBSTEPS = 1000
MAX_FREE_POINTS = 200
MAX_ITERATIONS = 100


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
        The share of each constraint's error corrected per iteration.
    substeps : int
        Steps of the simulation per frame.
    iterations : int
        Constraint projections per substep.
    clearance : float, world units
        How far in front of the head a point pushed out of it is put.
    """

    gravity: tuple = (0.0, -9.81, 0.0)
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
    """The boundary curves of every patch, simulated frame by frame.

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
        Per patch, its free hairs as chains of points, (m, P, 3) or None: each pinned at its
        first point, its lengths kept (stretch and bend), pulled towards its driven shape
        by ``free_stiffness``.
    """

    def __init__(self, dynamics, driven, *, fps, meters_per_unit, chains=None):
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
        index = [{c: renumber[i] for c, i in idx.items()} for idx in index]
        pinned = [renumber[p] for p in pinned]
        pairs = [renumber[p] for p in pairs]
        bends = [renumber[b] for b in bends]
        curve_points = count
        # the free hairs' chains after the curves' points, one particle a point
        self.chain_index = []
        for chain in chains if chains is not None else [None] * len(driven):
            if chain is None or len(chain) == 0:
                self.chain_index.append(None)
                continue
            m, P, _ = np.shape(chain)
            idx = np.arange(count, count + m * P).reshape(m, P)
            count += m * P
            pinned.append(idx[:, 0])
            pairs.append(np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], axis=1))
            bends.append(np.stack([idx[:, :-2].ravel(), idx[:, 2:].ravel()], axis=1))
            self.chain_index.append(idx)
        # how far along its strand each point is: 0 on U1, 1 on U2, the V curves in between
        along = np.zeros(count)
        for idx in index:
            for c in ("v1", "v2"):
                along[idx[c]] = np.linspace(0.0, 1.0, len(idx[c]))
            along[idx["u2"]] = 1.0
        for idx in self.chain_index:
            if idx is not None:
                along[idx] = np.linspace(0.0, 1.0, idx.shape[1])[None, :]
        self.grip = 1.0 + ROOT_GRIP * (1.0 - along) ** 2
        self.stiffness = np.where(np.arange(count) < curve_points, dynamics.stiffness, dynamics.free_stiffness)
        self.stiffness = self.stiffness * self.grip
        self.index = index
        self.free = np.ones(count, dtype=bool)
        self.free[np.concatenate(pinned)] = False
        self.constraints = np.concatenate(pairs + bends)
        self.weights = np.concatenate([np.full(sum(len(p) for p in pairs), dynamics.stretch),
                                       np.full(sum(len(b) for b in bends), dynamics.bend)])
        self.x = self._gather(driven, chains)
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

    def _gather(self, curves, chains=None):
        """(P, 3) particle positions from per-patch curves (corners taken from U1 and U2)
        and chains."""
        x = np.zeros((len(self.free), 3))
        for d, idx in zip(curves, self.index):
            for c in ("v1", "v2", "u1", "u2"):  # U1 and U2 last: their corners win
                x[idx[c]] = np.asarray(d[c], dtype=np.float64)
        for chain, idx in zip(chains if chains is not None else [None] * len(self.chain_index), self.chain_index):
            if idx is not None:
                if chain is None:
                    raise ValueError("a simulation with free hairs needs their chains at every step")
                x[idx] = np.asarray(chain, dtype=np.float64)
        return x

    def chains(self):
        """Per patch, its free hairs' chains now, (m, P, 3), or None."""
        return [None if idx is None else self.x[idx].copy() for idx in self.chain_index]

    def curves(self):
        """Per patch, ``{curve: (k, 3) control points}`` now."""
        return [{c: self.x[idx[c]].copy() for c in CURVES} for idx in self.index]

    def kinetic_energy(self):
        """½ Σ |v|² over the free points, in world units²/s² (unit masses)."""
        return 0.5 * float(np.sum(self.v[self.free] ** 2))

    def step(self, driven, head=None, rotation=None, chains=None):
        """Advance one frame towards the frame's driven curves (per patch, as in the
        constructor) and chains, colliding with ``head`` (the frame's posed Mesh, or None).

        ``rotation`` (3, 3), the head's at this frame: the styled shape is where the hair
        rests under gravity, so the springs hold up the gravity the style was made under,
        turned with the head (a turn about the vertical changes nothing; a tilt lets the
        hair droop towards the new down). With ``stiffness`` 0 there are no springs, and
        the hair hangs under gravity alone.
        """
        d = self.dynamics
        start, goal = self.target, self._gather(driven, chains)
        free, h = self.free, self.h
        fade = np.exp(-d.damping * h)
        turned = (np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)) @ self.gravity
        held = np.where((self.stiffness > 0.0)[:, None], turned[None, :], 0.0)  # no springs, nothing held
        for k in range(1, d.substeps + 1):
            target = start + (goal - start) * (k / d.substeps)
            before = self.x.copy()
            accel = (self.gravity - held) + self.stiffness[:, None] * (target - self.x)
            self.v[free] += h * accel[free]
            self.x[free] += h * self.v[free]
            self.x[~free] = target[~free]
            for _ in range(d.iterations):
                self._project()
            if head is not None:
                sunk = np.flatnonzero(free & inside(head, self.x))
                if sunk.size:
                    self.x[sunk] = out_of(head, self.x[sunk], d.clearance)
            self.v = (self.x - before) / h
            self.v[free] *= fade
            self.v[~free] = 0.0
        self.target = goal

    def _project(self):
        """One Jacobi pass over every stretch and bend constraint."""
        i, j = self._ends
        coords = [np.ascontiguousarray(self.x[:, axis]) for axis in range(3)]  # one coordinate at a time
        delta = [c[j] - c[i] for c in coords]
        length = np.sqrt(delta[0] * delta[0] + delta[1] * delta[1] + delta[2] * delta[2])
        scale = np.divide((length - self.rest) * self.weights, length, out=np.zeros_like(length), where=length > 0)
        # each constraint moves its two ends towards each other, in shares; summed per point
        near, far = scale * self._share[:, 0], -scale * self._share[:, 1]
        count = len(self.x)
        for axis in range(3):
            pull = np.concatenate([near * delta[axis], far * delta[axis]])
            self.x[:, axis] = coords[axis] + np.bincount(self._both, weights=pull, minlength=count) / self._per_point
