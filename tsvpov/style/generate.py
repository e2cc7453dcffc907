"""A starting hairstyle on any head (``tsvpov new``): patches that cover the scalp, drawn
from a parting, a few numbers and the head mesh itself.

The head is read in tsvpov's world (y up, the face towards +z; a mesh made another way up
is turned into it first, :func:`turned`). Its skull is found from the mesh: its top, the
height where it is widest, its axis and half-width (:func:`skull_of`). Then, as the bundled
long hair is drawn:

- a **parting** runs over the top, in the vertical plane through the skull's axis (moved
  to one side for a side parting), from the front hairline to the crown;
- each side of it is cut into **sections**, one patch each: its root curve ``u1`` is that
  piece of the parting; its side curves ``v1`` and ``v2`` follow the skull a little above
  it, in the direction away from the parting (fanning forward at the front, backward at
  the back) down to the skull's widest line, then fall with gravity to the tips, eased out
  in front of or behind whatever is below (the shoulders), never inside the head; the tip
  curve ``u2`` joins their ends;
- two **back** patches are rooted on a short arc behind the crown and fall down the back;
- with a **fringe**, one more patch over the front section (on both sides of a centre
  parting, on the wider side of a side parting: swept across the forehead) is rooted across
  the front of the head beside the parting and falls forward over the forehead to the brows.

Every point of every curve is outside the head (the skull's surface is found along rays
from its centre, :func:`~tsvpov.geometry.head.ray_mesh`, and each curve is pushed out where
it would dip in). The patches root on the scalp, lie on it for their first stretch, spread
their roots over the scalp behind the parting down to the hairline
(:func:`hairline_elevation`; :func:`scalp_cover` measures it), hug the head, and are
combed by the long hair's two passes; every length scales with the skull.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tsvpov.geometry.head import Mesh, inside, ray_mesh, vertex_normals
from tsvpov.util.errors import TsvpovError

#: The axes a head may be given in (``--up``, ``--front``).
AXES = {"+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0), "-y": (0.0, -1.0, 0.0),
        "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0)}
PARTINGS = ("left", "centre", "right")
#: The bundled head's skull half-width: lengths below are for it, and scale with a head's.
REFERENCE_RADIUS = 0.96
#: How far above the skull the side curves run, and the shell's thickness (reference units).
LIFT = 0.065
THICKNESS = 0.08
#: The parting, as elevations seen from the skull's centre: from the front hairline (degrees
#: above the horizontal, towards the face) over the top to the crown (towards the back).
PARTING_FRONT, PARTING_BACK = 42.0, 55.0
#: The sides' sections fan round the head: their curves leave the parting towards these
#: azimuths (degrees from the face, round the side), from the front of the parting to the crown.
FAN_FRONT, FAN_BACK = 55.0, 160.0
#: The fringe's root curve: its elevation (degrees, seen from the skull's centre, towards
#: the face), behind the front hairline.
FRINGE_ROOT = 55.0
#: How far (degrees) the back patches reach under the sides' last sections.
BACK_OVERLAP = 12.0
#: How far a side parting sits from the middle (a share of the skull's half-width).
SIDE_PARTING = 0.3
#: Smallest and largest skull half-width accepted (world units), and the most a rounded top
#: may be wide just below it (a share of the skull's half-width, 5% of it down).
MIN_RADIUS, MAX_RADIUS = 1e-3, 1e4
FLAT_TOP = 0.6
#: How high a skull rises above its widest line, as a share of its half-width (the bundled
#: head's: 0.92).
SKULL_HEIGHT = (0.7, 1.6)
#: Heads within this factor of the bundled one's size keep their size; others are scaled
#: to it (:func:`scaled`).
SCALE_RANGE = (0.8, 1.25)
#: How far above the nape's hairline (degrees) the back's curves leave the skull.
NAPE_MARGIN = 4.0
#: A side curve's points over the skull, down to its widest line (of 13; the rest fall).
OVER_SKULL = 7
#: Where a curve's clearance from the head is tested: at its points and that far along each axis.
PROBES = np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
#: The scalp is the head's surface within this many skull half-widths of the skull's centre.
SKULL_REACH = 1.3


class NotAHead(TsvpovError):
    """A mesh ``tsvpov new`` cannot put hair on: one line saying why and what to do."""

    exit_code = 2


@dataclass(frozen=True)
class Skull:
    """The skull found on a head mesh (tsvpov's world: y up, face towards +z).

    Attributes
    ----------
    centre : (3,) float64
        On the skull's axis, at the height where it is widest.
    radius : float
        Its half-width there.
    top : float
        How far its top is above ``centre``.
    """

    centre: NDArray[np.float64]
    radius: float
    top: float

    @property
    def scale(self) -> float:
        """Its size against the bundled head's: lengths of the bundled haircuts times this."""
        return self.radius / REFERENCE_RADIUS


def turned(mesh: Mesh, up: str, front: str) -> Mesh:
    """``mesh`` given with ``up`` and ``front`` (keys of :data:`AXES`) turned into tsvpov's
    world, y up and the face towards +z : Mesh (``mesh`` itself when it is so already)."""
    u, f = np.array(AXES[up]), np.array(AXES[front])
    if abs(float(np.dot(u, f))) > 0.5:
        raise NotAHead(f"--up {up} and --front {front} are the same axis; the face must look along another one.")
    if up == "+y" and front == "+z":
        return mesh
    rotation = np.stack([np.cross(u, f), u, f])  # rows: the world's x, y, z in the mesh's axes
    vertices = mesh.vertices @ rotation.T
    return Mesh(vertices, vertex_normals(vertices, mesh.faces), mesh.faces)


def skull_of(mesh: Mesh) -> Skull:
    """The skull of a head mesh in tsvpov's world : Skull. Raises :class:`NotAHead` for a
    mesh that is open, too small or too large, or has no rounded top."""
    f = mesh.faces
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, count = np.unique(edges, axis=0, return_counts=True)
    if np.any(count != 2):
        raise NotAHead(f"the mesh is not closed ({int(np.sum(count == 1))} edges border one triangle only, "
                       f"{int(np.sum(count > 2))} more than two): tsvpov must tell inside the head from outside. "
                       "Close its holes (the neck's cut, the eyes) in your modelling tool.")
    v = mesh.vertices
    height = v[:, 1]
    top = float(height.max())
    extent = float(np.ptp(v, axis=0).max())
    # the horizontal half-width of the mesh in slices from its top down, about the axis of
    # its upper part
    upper = height > top - 0.25 * extent
    axis = np.array([np.mean(v[upper, 0]), np.mean(v[upper, 2])])
    ring = np.hypot(v[:, 0] - axis[0], v[:, 2] - axis[1])
    slices = 200
    edge = np.linspace(top, top - extent, slices + 1)
    which = np.clip(((top - height) / extent * slices).astype(np.intp), 0, slices - 1)
    width = np.zeros(slices)
    np.maximum.at(width, which, ring)
    # the skull: from the top down to the widest slice before the mesh narrows to a neck
    # (or to the bottom)
    k, best, neck = 0, 0.0, slices
    for i in np.flatnonzero(width > 0):  # the slices with a vertex in them
        if width[i] > best:
            best, k = float(width[i]), int(i)
        elif best > 0 and width[i] < 0.75 * best:
            neck = int(i)
            break
    radius = float(best)
    if not MIN_RADIUS <= radius <= MAX_RADIUS:
        raise NotAHead(f"its skull is {2 * radius:.3g} across, outside what tsvpov draws hair for "
                       f"({2 * MIN_RADIUS:g} to {2 * MAX_RADIUS:g}); scale the mesh into that range.")
    below_top = np.flatnonzero(edge[1:] <= top - 0.05 * radius)
    near_top = width[: int(below_top[0]) + 1].max() if below_top.size else width[0]
    if near_top > FLAT_TOP * radius:
        raise NotAHead(f"its top is flat or open ({near_top / radius:.0%} of the skull's width just below it): "
                       "it has no rounded top with +y up. If the head is another way up, say which with --up "
                       "and --front.")
    # its widest line: the middle of the slices within 2% of the widest (a mesh's vertices
    # need not lie on the equator), above the neck
    wide = np.flatnonzero(width[:neck] >= 0.98 * best)
    middle = 0.5 * (edge[wide] + edge[wide + 1])
    centre = np.array([axis[0], 0.5 * (middle.min() + middle.max()), axis[1]])
    high = (top - float(centre[1])) / radius
    if not SKULL_HEIGHT[0] <= high <= SKULL_HEIGHT[1]:
        raise NotAHead(f"it does not look like a head with +y up: the part found as its skull rises "
                       f"{high:.2f} of its half-width above its widest line, where a skull rises about as much "
                       "as it is wide. If the head is another way up, say which with --up and --front.")
    return Skull(centre, radius, top - float(centre[1]))


def scaled(mesh: Mesh, skull: Skull) -> tuple[Mesh, Skull, float]:
    """``mesh`` and its ``skull`` scaled about the origin to the bundled head's size, where
    it is far from it (more than :data:`SCALE_RANGE` off), so that a hairstyle's lengths
    are those of the bundled haircuts : (Mesh, Skull, the factor)."""
    factor = REFERENCE_RADIUS / skull.radius
    if SCALE_RANGE[0] <= 1.0 / factor <= SCALE_RANGE[1]:
        return mesh, skull, 1.0
    vertices = mesh.vertices * factor
    return (Mesh(vertices, mesh.normals, mesh.faces), Skull(skull.centre * factor, REFERENCE_RADIUS, skull.top * factor),
            factor)


@dataclass(frozen=True)
class Design:
    """What ``tsvpov new`` asks for (its options)."""

    parting: str = "left"
    length: float = 1.7  # tips this many skull half-widths below its centre: about the shoulders
    fringe: bool = False
    sections: int = 10
    hairs: int = 12000
    seed: int = 1


@dataclass(frozen=True)
class PatchCurves:
    """One patch's boundary curves and settings, in world units."""

    name: str
    u1: NDArray[np.float64]
    u2: NDArray[np.float64]
    v1: NDArray[np.float64]
    v2: NDArray[np.float64]
    weight: float  # its share of the hairs, before they are shared out
    hairline: str  # "none", "s0" or "s1"
    gap: float  # root_gap: 0 for the back patches, which the parting does not reach
    spread: float  # root_spread: the roots cover the scalp from the root curve to the hairline
    note: str


def patch_curves(mesh: Mesh, skull: Skull, design: Design) -> list[PatchCurves]:
    """The patches of a starting hairstyle on ``mesh`` (tsvpov's world), ``design``'s
    parting, sections, fringe and length : list of PatchCurves."""
    if design.sections < 4 or design.sections % 2:
        raise ValueError("sections must be an even number of at least 4")
    c, R = skull.centre, skull.radius
    k = skull.scale
    side = {"left": -1.0, "centre": 0.0, "right": 1.0}[design.parting] * SIDE_PARTING * R
    per_side = (design.sections - 2) // 2
    # the parting, from the front hairline over the top to the crown, in the plane x = side
    gamma = np.radians(np.linspace(PARTING_FRONT, 180.0 - PARTING_BACK, 8 * per_side + 1))
    toward = np.stack([np.full_like(gamma, side / R), np.sin(gamma), np.cos(gamma)], axis=1)
    parting = _on_skull(mesh, c, toward, LIFT * k)
    tip_height = c[1] - design.length * R
    patches = []
    for sign, name in ((-1.0, "left"), (1.0, "right")):
        for j in range(per_side):
            piece = parting[8 * j:8 * j + 9:2]  # 5 points of this section's part of the parting
            spots = (j / per_side, (j + 1) / per_side)  # along the parting, 0 at the front
            if sign > 0:  # so that the normal ds × dt points out of the head
                piece, spots = piece[::-1], spots[::-1]
            ends = []
            for end, at in zip((piece[0], piece[-1]), spots):
                # the fanning: round the head from the temple at the front of the parting to
                # the back at the crown
                phi = np.radians(FAN_FRONT + at * (FAN_BACK - FAN_FRONT))
                w = np.array([sign * np.sin(phi), 0.0, np.cos(phi)])
                ends.append(_side_path(mesh, c, R, end, w, tip_height, k, push=w))
            v1, v2 = ends
            u2 = _bowed(mesh, v1[-1], v2[-1], 0.5 * LIFT * k, c)
            front = j == 0
            patches.append(PatchCurves(f"{name}_front" if front else f"{name}_side{j + 1}", piece, u2, v1, v2,
                                       _length(piece) * (_length(v1) + _length(v2)),
                                       ("s0" if sign < 0 else "s1") if front else "none", 0.012 * k,
                                       _spread(c, (v1, v2), 0.012 * k),
                                       f"the {name} side's {'front' if front else 'next'} section"))
        if design.fringe and sign * side <= 0.0:  # both sides of a centre parting; a side one's wider side
            # over the front section: a root curve across the front of the head from beside
            # the parting towards the temple, its hair combed forward over the forehead
            across = side / R + sign * np.linspace(0.02, 0.6, 5)
            e = np.radians(FRINGE_ROOT)
            piece = _on_skull(mesh, c, np.stack([across, np.full(5, np.sin(e)), np.full(5, np.cos(e))], axis=1), LIFT * k)
            sides = [_fringe_path(mesh, c, R, piece[i], across[i] + sign * 0.05, k) for i in (0, -1)]
            middle = 0.5 * (piece[2] + sides[0][6])
            normal = np.cross(piece[-1] - piece[0], sides[0][3] - sides[0][0])
            if np.dot(normal, middle - c) < 0:  # ds × dt out of the head
                piece, sides = piece[::-1], sides[::-1]
            v1, v2 = sides
            u2 = _bowed(mesh, v1[-1], v2[-1], 0.5 * LIFT * k, c)
            patches.append(PatchCurves(f"{name}_fringe", piece, u2, v1, v2, _length(piece) * (_length(v1) + _length(v2)),
                                       "none", 0.0, 0.25 * k, "the fringe, over the forehead to the brows"))
    # the back: two patches on an arc across the back of the crown, fanning down the back to
    # meet the sides' last sections
    crown = parting[-1] - c
    elevation = np.arcsin(np.clip(crown[1] / np.linalg.norm(crown), -1.0, 1.0))
    across = np.radians(np.linspace(FAN_BACK - BACK_OVERLAP - 180.0, 180.0 - FAN_BACK + BACK_OVERLAP, 9))
    arc_dirs = np.stack([np.sin(across) * np.cos(elevation), np.full_like(across, np.sin(elevation)),
                         -np.cos(across) * np.cos(elevation)], axis=1)
    arc = _on_skull(mesh, c, arc_dirs, LIFT * k)
    outer = FAN_BACK - BACK_OVERLAP  # a little under the sides' last sections: no gap shows
    for half, phis, sign, label in ((arc[:5], (outer, 180.0), -1.0, "back_left"),
                                    (arc[4:], (180.0, outer), 1.0, "back_right")):
        ends = [_side_path(mesh, c, R, end, w, tip_height - 0.1 * R, k, push=w)
                for end, phi in zip((half[0], half[-1]), np.radians(phis))
                for w in [np.array([sign * np.sin(phi), 0.0, np.cos(phi)])]]
        u2 = _bowed(mesh, ends[0][-1], ends[1][-1], 0.5 * LIFT * k, c)
        patches.append(PatchCurves(label, half, u2, ends[0], ends[1], _length(half) * (_length(ends[0]) + _length(ends[1])),
                                   "none", 0.0, _spread(c, ends, 0.0), "a back section, from the back of the crown down the back"))
    return patches


def hairline_elevation(azimuth: NDArray[np.float64]) -> NDArray[np.float64]:
    """The hairline these hairstyles assume, seen from the skull's centre: its elevation
    (degrees above the skull's widest line) at each ``azimuth`` (radians from the face, round
    either side): 35° over the forehead, 5° at the ears, −25° at the nape."""
    return 5.0 + 30.0 * np.cos(azimuth)


def scalp_faces(mesh: Mesh, skull: Skull) -> NDArray[np.bool_]:
    """Which triangles of a head are scalp: on the skull, above :func:`hairline_elevation`."""
    d = mesh.vertices[mesh.faces].mean(axis=1) - skull.centre
    r = np.linalg.norm(d, axis=1)
    elevation = np.degrees(np.arcsin(np.clip(d[:, 1] / np.maximum(r, 1e-12), -1.0, 1.0)))
    return (elevation > hairline_elevation(np.arctan2(d[:, 0], d[:, 2]))) & (r < SKULL_REACH * skull.radius)


def _spread(c, sides, gap):
    """How far a patch's roots may spread behind its root curve (``root_spread``): to the
    hairline, as far along its two side curves ``sides`` as it lies on the average (the
    model moves back a root that would leave the head)."""
    reach = []
    for curve in sides:
        curve = curve[:OVER_SKULL]  # the part over the skull: lower, a root would leave the head
        d = curve - c
        elevation = np.degrees(np.arcsin(np.clip(d[:, 1] / np.linalg.norm(d, axis=1), -1.0, 1.0)))
        below = elevation < hairline_elevation(np.arctan2(d[:, 0], d[:, 2]))
        last = int(np.argmax(below)) if below.any() else len(curve) - 1
        reach.append(_length(curve[:last + 1]))
    return max(0.0, float(np.mean(reach)) - gap)


def _length(points):
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def _on_skull(mesh, centre, directions, lift):
    """Where rays from the skull's centre along ``directions`` leave the head, ``lift``
    farther out : (n, 3)."""
    d = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    t = ray_mesh(mesh, np.broadcast_to(centre, d.shape), d, ahead=True)
    if not np.all(np.isfinite(t)):
        raise NotAHead("rays from the middle of its skull do not all leave it: the mesh is not a closed head "
                       "around that point. Check --up and --front.")
    return centre + (t + lift)[:, None] * d


def _side_path(mesh, c, R, start, w, tip_height, k, push):
    """A side curve: from ``start`` on the parting over the skull, ``LIFT`` above it, in
    the direction ``w`` (horizontal) down to the skull's widest line (at the back, on down to
    just above the hairline at the nape), then down with gravity
    to ``tip_height``, eased out along ``push`` (away from the head: the same for
    neighbouring curves, so that no patch folds) where the head or body is below : (13, 3)."""
    d0 = (start - c) / np.linalg.norm(start - c)
    # down to the widest line, or on to the hairline where that is lower (at the back)
    low = np.radians(min(0.0, float(hairline_elevation(np.arctan2(w[0], w[2]))) + NAPE_MARGIN))
    end = np.cos(low) * w + np.array([0.0, np.sin(low), 0.0])
    angles = np.linspace(0.0, 1.0, OVER_SKULL)
    omega = np.arccos(np.clip(np.dot(d0, end), -1.0, 1.0))
    over = np.array([(np.sin((1 - a) * omega) * d0 + np.sin(a * omega) * end) / np.sin(omega) for a in angles])
    arc = _on_skull(mesh, c, over, LIFT * k)
    arc[0] = start
    fall = np.linspace(arc[-1], [arc[-1][0], tip_height, arc[-1][2]], 14 - OVER_SKULL)[1:]
    path = np.concatenate([arc, fall])
    return _outside(mesh, path, 0.5 * LIFT * k, push)


def _fringe_path(mesh, c, R, start, across, k):
    """A fringe's side curve: from ``start`` on the front of the parting forward over the
    forehead, ``LIFT`` above it, down to the brows, ``across`` (a share of the skull's
    half-width, signed) from the skull's middle : (13, 3)."""
    d0 = (start - c) / np.linalg.norm(start - c)
    brow = np.array([across, 0.05, 1.0])
    brow /= np.linalg.norm(brow)
    angles = np.linspace(0.0, 1.0, 13)
    omega = np.arccos(np.clip(np.dot(d0, brow), -1.0, 1.0))
    over = np.array([(np.sin((1 - a) * omega) * d0 + np.sin(a * omega) * brow) / np.sin(omega) for a in angles])
    path = _on_skull(mesh, c, over, LIFT * k)
    path[0] = start
    return _outside(mesh, path, 0.5 * LIFT * k, np.array([0.0, 0.0, 1.0]))


def _bowed(mesh, a, b, clearance, centre):
    """A tip curve from ``a`` to ``b`` (5 points): straight, or bowed out (horizontally away
    from the skull's axis, most in the middle) as little as keeps it ``clearance`` off the
    head : (5, 3)."""
    x = np.linspace(0.0, 1.0, 5)
    line = a + x[:, None] * (b - a)
    out = 0.5 * (a + b) - centre
    out[1] = 0.0
    out = out / max(float(np.linalg.norm(out)), 1e-12)
    bump = np.sin(np.pi * x)[:, None] * out
    for depth in np.arange(0.0, 40.0) * 0.5 * clearance:
        curve = line + depth * bump
        if not inside(mesh, (curve[1:-1, None, :] + clearance * PROBES[None]).reshape(-1, 3)).any():
            return curve
    return curve


def _outside(mesh, points, clearance, push):
    """``points`` moved along ``push`` out of the head where they are in it or nearer than
    ``clearance`` (tested at that distance around each), a curve's later points at least as
    far as the earlier (a curve eased out, not kinked); the first point stays (a root on the
    scalp) : (n, 3)."""
    points = np.array(points, dtype=np.float64)
    direction = push / np.linalg.norm(push)
    moved = np.zeros(len(points))
    step = 0.25 * clearance
    for _ in range(400):
        at = points + moved[:, None] * direction
        near = inside(mesh, (at[:, None, :] + clearance * PROBES[None, :, :]).reshape(-1, 3)).reshape(len(points), -1)
        near[0] = False
        bad = near.any(axis=1)
        if not bad.any():
            break
        moved[bad] += step
        moved = np.maximum.accumulate(moved)
    return points + moved[:, None] * direction


#: The two comb passes every patch gets (the long hair's): coarse locks, then the lengths.
COMBS = """\
[[patch.comb]]            # a coarse, wavy comb: parts the lengths into locks
teeth = 7
z0 = 0.03
z1 = 0.06
depth = 0.5
path = [[0.0, 0.0], [0.03, 0.25], [-0.03, 0.5], [0.03, 0.75], [-0.015, 1.0]]

[[patch.comb]]            # a fine comb through the lengths
teeth = 12
z0 = 0.018
z1 = 0.034
depth = 0.4
path = [[0.0, 0.2], [0.01, 0.6], [-0.01, 1.0]]
"""


def hairstyle_text(patches: list[PatchCurves], skull: Skull, design: Design, head: str, source: str) -> str:
    """The TOML of a starting hairstyle: ``patches`` on the head file ``head`` (as the
    hairstyle names it: "default" or a path beside it), commented, ``source`` said to be
    where the head came from."""
    k = skull.scale
    c = skull.centre
    weights = np.array([p.weight for p in patches])
    hairs = np.maximum(1, np.round(design.hairs * weights / weights.sum())).astype(int)
    lines = [
        f"# A starting hairstyle made by `tsvpov new` on {source}: {len(patches)} patches around a",
        f"# {design.parting} parting{', with a fringe' if design.fringe else ''}, the tips {design.length:g} skull half-widths below "
        "the skull's",
        f"# centre. The skull found: centre {_vec(c)}, half-width {skull.radius:.4g}, top {skull.top:.4g} above the centre.",
        "# Edit it: `tsvpov look` draws the patches, `tsvpov check` says what lies inside the head,",
        "# and docs/hairstyle.md explains every key.",
        "",
        f"seed = {design.seed}",
        f"center = {_vec(c)}",
        "resolution = [12, 20, 10]",
        "",
        "[shadow]",
        "th = 0.02",
        "noise = 0.05",
        "",
        "[strands]",
        f"root_radius = {0.003 * k:.5g}",
        f"tip_radius = {0.0008 * k:.5g}",
        "color = [0.28, 0.17, 0.075]   # mid brown; tip_color lightens the ends",
        "samples_per_segment = 4",
        "tip_color = [0.42, 0.29, 0.15]",
        "tip_start = 0.4",
        "",
        "[variation]               # feathered ends, strands of slightly different tone",
        "length = 0.1",
        "color = 0.1",
        "hue = 0.015",
        f"frizz = {0.015 * k:.4g}",
        "strays = 0.02",
        f"stray_reach = {0.12 * k:.4g}",
    ]
    for p, n in zip(patches, hairs):
        lines += ["", "[[patch]]", f"# {p.note}", f'name = "{p.name}"', f"hairs = {int(n)}", 'root = "scalp"',
                  f"lie = {0.3 * k:.4g}                 # the first stretch of each strand lies on the skin"]
        if p.gap:
            lines.append(f"root_gap = {p.gap:.4g}            # roots stand back from the parting: scalp shows")
        lines.append(f"root_spread = {p.spread:.4g}         # and spread over the scalp behind it, to the hairline")
        if p.hairline != "none":
            lines.append(f'hairline = "{p.hairline}"          # the front hairline: fewer, shorter, finer hairs there')
        lines += [f"hug = {0.04 * k:.4g}                # the surface kept off the head", f"thickness = {THICKNESS * k:.4g}"]
        for name in ("u1", "u2", "v1", "v2"):
            lines.append(f"{name} = [" + ", ".join(_vec(q) for q in getattr(p, name)) + "]")
        lines += ["", COMBS.rstrip("\n")]
    eye = c + k * np.array([2.8, 0.3, 4.6])
    lines += [
        "",
        "[render]                  # three-quarter view from the front right",
        f'head = "{head}"',
        'model = "fibre"',
        'shadow = "lights"',
        'tone = "soft"',
        f"camera_location = {_vec(eye)}",
        f"camera_look_at = {_vec(c + k * np.array([0.0, -0.55, 0.0]))}",
        "camera_angle = 42",
    ]
    for position, color, what in (((3.0, 4.5, 5.0), (1.0, 0.97, 0.92), "warm key, front right above"),
                                  ((-4.0, 1.5, 2.0), (0.35, 0.38, 0.45), "cool fill from the left"),
                                  ((-1.5, 4.0, -5.0), (0.45, 0.45, 0.5), "a rim light from behind, above")):
        lines += ["", f"[[render.light]]          # {what}", f"position = {_vec(c + k * np.array(position))}",
                  f"color = {_vec(np.array(color))}"]
    return "\n".join(lines) + "\n"


def _vec(p) -> str:
    return "[" + ", ".join(f"{float(x):.4f}" for x in p) + "]"


#: Scalp within this many skull half-widths of a root counts as covered (:func:`scalp_cover`).
COVER_DISTANCE = 0.05


def scalp_cover(roots: NDArray[np.float64], mesh: Mesh) -> float:
    """The share of a head's scalp (:func:`scalp_faces`, by area) within
    :data:`COVER_DISTANCE` skull half-widths of one of the ``roots`` (n, 3). Raises
    :class:`NotAHead` where the mesh has no skull to find."""
    skull = skull_of(mesh)
    scalp = np.flatnonzero(scalp_faces(mesh, skull))
    tri = mesh.vertices[mesh.faces[scalp]]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if len(scalp) == 0 or area.sum() == 0.0:
        return 0.0
    centre = tri.mean(axis=1)
    reach = (COVER_DISTANCE * skull.radius) ** 2
    covered = np.zeros(len(scalp), dtype=bool)
    roots = np.asarray(roots, dtype=np.float64).reshape(-1, 3)
    r2 = np.einsum("ij,ij->i", roots, roots)
    for i in range(0, len(scalp), 256):  # face centres against every root, a block at a time
        c = centre[i:i + 256]
        d2 = np.einsum("ij,ij->i", c, c)[:, None] - 2.0 * c @ roots.T + r2[None, :]
        covered[i:i + 256] = (d2.min(axis=1) <= reach) if len(roots) else False
    return float(area[covered].sum() / area.sum())
