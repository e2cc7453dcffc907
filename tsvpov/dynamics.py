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
    """

    def __init__(self, dynamics, driven, *, fps, meters_per_unit):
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
        # how far along its strand each point is: 0 on U1, 1 on U2, the V curves in between
        along = np.zeros(count)
        for idx in index:
            for c in ("v1", "v2"):
                along[idx[c]] = np.linspace(0.0, 1.0, len(idx[c]))
            along[idx["u2"]] = 1.0
        self.grip = 1.0 + ROOT_GRIP * (1.0 - along) ** 2
        self.index = index
        self.free = np.ones(count, dtype=bool)
        self.free[np.concatenate(pinned)] = False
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

    def _gather(self, curves):
        """(P, 3) particle positions from per-patch curves (corners taken from U1 and U2)."""
        x = np.zeros((len(self.free), 3))
        for d, idx in zip(curves, self.index):
            for c in ("v1", "v2", "u1", "u2"):  # U1 and U2 last: their corners win
                x[idx[c]] = np.asarray(d[c], dtype=np.float64)
        return x

    def curves(self):
        """Per patch, ``{curve: (k, 3) control points}`` now."""
        return [{c: self.x[idx[c]].copy() for c in CURVES} for idx in self.index]

    def kinetic_energy(self):
        """½ Σ |v|² over the free points, in world units²/s² (unit masses)."""
        return 0.5 * float(np.sum(self.v[self.free] ** 2))

    def step(self, driven, head=None, rotation=None):
        """Advance one frame towards the frame's driven curves (per patch, as in the
        constructor), colliding with ``head`` (the frame's posed Mesh, or None).

        ``rotation`` (3, 3), the head's at this frame: the styled shape is where the hair
        rests under gravity, so the springs hold up the gravity the style was made under,
        turned with the head (a turn about the vertical changes nothing; a tilt lets the
        hair droop towards the new down). With ``stiffness`` 0 there are no springs, and
        the hair hangs under gravity alone.
        """
        d = self.dynamics
        start, goal = self.target, self._gather(driven)
        free, h = self.free, self.h
        fade = np.exp(-d.damping * h)
        held = np.zeros(3)
        if d.stiffness > 0.0:
            held = (np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)) @ self.gravity
        for k in range(1, d.substeps + 1):
            target = start + (goal - start) * (k / d.substeps)
            before = self.x.copy()
            accel = (self.gravity - held) + (d.stiffness * self.grip)[:, None] * (target - self.x)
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
        i, j = self.constraints.T
        delta = self.x[j] - self.x[i]
        length = np.linalg.norm(delta, axis=1)
        error = (length - self.rest) * self.weights
        n = np.divide(delta, length[:, None], out=np.zeros_like(delta), where=length[:, None] > 0)
        move = np.zeros_like(self.x)
        np.add.at(move, i, (error * self._share[:, 0])[:, None] * n)
        np.add.at(move, j, -(error * self._share[:, 1])[:, None] * n)
        self.x += move / self._per_point[:, None]
