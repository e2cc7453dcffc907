"""Hair on the head: rooted on the scalp, and (on request) kept out of it.

A patch's root curve ``U1`` is drawn by hand near the head, and its shell starts there: in
the bundled scenes 0.12–0.17 above the scalp, so the hair floats. A patch with
``root = "scalp"`` has each strand start on the head instead: the root is moved to where
the line through ``S(s, 0)`` along the shell's normal meets the head mesh (the nearer hit,
inwards or outwards), raised by a hair's breadth more for deeper ``u`` so that roots keep
their order (``ROOT_CLEARANCE`` to ``ROOT_CLEARANCE + ROOT_LIFT``), and the move fades out along the first ``grow`` of
the strand (a smoothstep), so the hair grows out of the scalp into its combed path.

A patch can also lay its hair on the skin (:func:`lie_on_scalp`): ``root_gap`` moves each
root that far along its strand, away from the root curve, so that a parting between two
patches rooted on one curve shows a line of scalp, and ``root_spread`` up to that much
farther, the innermost strands the farthest (:func:`spread_roots`), so that the roots
cover a band of scalp and the hair thins out towards the parting; ``lie`` presses the first
``lie`` of each strand onto the scalp, its height above the skin rising from the root's with
no slope at the root, so that the hair leaves the skin at a shallow angle and lies on it
before it rises into its combed path. At a hairline edge of a patch (``hairline``, its
side ``s = 0`` or ``s = 1``) the roots thin out over a band of ``hairline_band`` in ``s``,
and the strands there are shorter and finer and lie on the skin farther
(:func:`hairline_density`, :func:`hairline_hairs`, :func:`hairline_lie`).

A hairstyle with ``strands.push_out = true`` has every strand sample that ends up inside
the head moved out of it (:func:`push_out`): through the nearest face plane to a clearance
in front of it, then each strand walked from root to tip so that its segments keep their
lengths, a few rounds of both, and a last push that may stretch a segment a little rather
than leave a sample inside.
"""

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.geometry.head import inside, Mesh, out_of, ray_mesh
from tsvpov.model.shell import Shell

#: How far above the scalp roots sit: the innermost strand's ``ROOT_CLEARANCE``, the
#: outermost's ``ROOT_CLEARANCE + ROOT_LIFT`` (world units; the bundled head is 1 across).
ROOT_CLEARANCE = 0.002
ROOT_LIFT = 0.005
#: Rays are cast at this many points of ``s`` along the root curve and interpolated.
ROOT_SAMPLES = 129
#: Patch edges that can be hairlines: none, the side at ``s = 0``, at ``s = 1``, or both.
HAIRLINES = ("none", "s0", "s1", "both")
#: At a hairline edge the roots are this dense (against the rest of the patch), and the
#: strands this long and this fine (the shortest and finest, at random down to it: the
#: shorter a hair there, the finer).
EDGE_DENSITY = 0.2
EDGE_LENGTH = 0.3
EDGE_THICKNESS = 0.5
#: And there the strands lie on the skin this many times as far (``lie``).
EDGE_LIE = 3.0
#: The local radius of the head under the roots is taken in this range, in units of the
#: head's size (half its bounding box's diagonal).
RADIUS_RANGE = (0.2, 4.0)


def scalp_under_roots(shell: Shell, mesh: Mesh, samples: int = ROOT_SAMPLES
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Where the normal line through ``S(s, 0)`` meets the head, at ``samples`` values of s.

    Returns
    -------
    s : (samples,) float64
    points : (samples, 3) float64
        On the head; the root curve's own point where the line misses it.
    normals : (samples, 3) float64
        The shell's unit normal at ``(s, 0)``.
    missed : (samples,) bool
    """
    s = np.linspace(0.0, 1.0, samples)
    t0 = np.zeros(1)
    root = shell.to_world(s[:, None], t0, np.zeros((samples, 1)))[:, 0]
    normal = shell.normal(s[:, None], t0)[:, 0]
    dist = ray_mesh(mesh, root, normal)
    missed = ~np.isfinite(dist)
    points = root + np.where(missed, 0.0, dist)[:, None] * normal
    return s, points, normal, missed


def root_on_scalp(points: NDArray[np.float64], t: NDArray[np.float64], roots: NDArray[np.float64], shell: Shell,
                  mesh: Mesh, *, grow: float, lie: ArrayLike = 0.0, gap: ArrayLike = 0.0) -> tuple[NDArray[np.float64], float]:
    """Strands whose roots start on the head, growing into their paths.

    Parameters
    ----------
    points : (n, K, 3) float64
        World-space strand samples of one patch.
    t : (K,) float64
    roots : (n, 2) float64
        Each strand's root ``(s, u)``.
    shell : Shell
    mesh : Mesh
    grow : float
        The fraction of the strand, from the root, over which it bends from the scalp into
        its path, in (0, 1].
    lie : float or (n,) float64
        World units: the length over which each strand lies on the scalp (one for all, or
        one each; :func:`lie_on_scalp`), 0 for none.
    gap : float or (n,) float64
        World units: how far each root moves along its strand (one for all, or one each;
        :func:`spread_roots`), 0 for none.

    Returns
    -------
    points : (n, K, 3) float64
    missed : float
        The fraction of strands whose normal line misses the head (left where they were).
    """
    s_grid, scalp, normal, missed = scalp_under_roots(shell, mesh)
    s, u = roots[:, 0], roots[:, 1]
    target = np.stack([np.interp(s, s_grid, scalp[:, k]) for k in range(3)], axis=1)
    lift = np.stack([np.interp(s, s_grid, normal[:, k]) for k in range(3)], axis=1)
    target += (ROOT_CLEARANCE + ROOT_LIFT * u)[:, None] * lift
    miss = np.interp(s, s_grid, missed.astype(np.float64)) > 0.0
    move = np.where(miss[:, None], 0.0, target - points[:, 0])
    x = np.clip((t - t[0]) / max(grow * (t[-1] - t[0]), 1e-12), 0.0, 1.0)
    zone = np.flatnonzero(x < 1.0)  # the samples that move: the first ``grow`` of the strand
    fade = np.broadcast_to(1.0 - _smoothstep(x[zone]), (points.shape[0], zone.size)).copy()
    out = points.copy()
    near = points[:, zone]
    out[:, zone] = near + move[:, None, :] * fade[..., None]
    # Where the head curves away under the bend, a sample just past the root can dip into
    # it: halve its move until it is outside (the root itself stays on the scalp).
    rows, cols = np.nonzero(np.ones((points.shape[0], zone.size - 1), dtype=bool))
    cols += 1
    for _ in range(8):  # only the samples that sank are tested again: the others do not move
        sunk = inside(mesh, out[rows, zone[cols]])
        rows, cols = rows[sunk], cols[sunk]
        if rows.size == 0:
            break
        fade[rows, cols] *= 0.5
        out[rows, zone[cols]] = near[rows, cols] + move[rows] * fade[rows, cols][:, None]
    if np.any(np.asarray(lie) > 0.0) or np.any(np.asarray(gap) > 0.0):
        scalp_root = np.stack([np.interp(s, s_grid, scalp[:, k]) for k in range(3)], axis=1)
        radius = np.interp(s, s_grid, _local_radius(scalp, normal, mesh))
        out = lie_on_scalp(out, scalp_root, lift, radius, ROOT_CLEARANCE + ROOT_LIFT * u, mesh, lie=lie, gap=gap,
                           keep=miss)
        # a sample the halvings above left inside (rare: where the head curves sharply under
        # a bend) leaves through the nearest face
        near = out[:, 1:zone.size + 1] if zone.size else out[:, 1:1]
        sunk = inside(mesh, near)
        if sunk.any():
            near[sunk] = out_of(mesh, near[sunk], ROOT_CLEARANCE)
    return out, float(miss.mean())


def _local_radius(scalp, normal, mesh):
    """The head's radius of curvature along the root curve, from how fast the normal turns
    against the scalp point's move, held to :data:`RADIUS_RANGE` of the head's size."""
    turn = np.linalg.norm(np.gradient(normal, axis=0), axis=1)
    move = np.linalg.norm(np.gradient(scalp, axis=0), axis=1)
    size = 0.5 * float(np.linalg.norm(mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)))
    lo, hi = RADIUS_RANGE[0] * size, RADIUS_RANGE[1] * size
    return np.clip(np.divide(move, turn, out=np.full_like(move, hi), where=turn > 1e-9), lo, hi)


def lie_on_scalp(points: NDArray[np.float64], scalp: NDArray[np.float64], normal: NDArray[np.float64],
                 radius: NDArray[np.float64], clearance: NDArray[np.float64], mesh: Mesh, *, lie: ArrayLike,
                 gap: ArrayLike = 0.0, keep: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
    """Strands whose first ``lie`` (world units of their length) lies on the scalp.

    Near each root the head is taken as a sphere of the local ``radius`` touching the scalp
    point under the root, of outward ``normal`` there. Each strand is first started
    ``gap`` further along itself (its samples slid along it, the tip staying put; with a
    gap for each strand, the scalp point is found again under the new root); then
    the height of each sample above that sphere, from ``clearance`` at the root to the
    strand's own at arc length ``lie``, is eased in by the square of a smoothstep of the arc
    length, which has no slope at the root: the strand leaves the skin along it, and stays
    within an eighth of its own height above the skin over the first 40% of ``lie``. A
    sample that would end inside the head is let back towards where it was, halving, until
    it is outside.

    Parameters
    ----------
    points : (n, K, 3) float64
        Strands rooted on the scalp.
    scalp, normal : (n, 3) float64
        The scalp point under each root and the outward unit normal there.
    radius, clearance : (n,) float64
    mesh : Mesh
    lie : float or (n,) float64
    gap : float or (n,) float64
    keep : (n,) bool or None
        Strands to leave as they are (their root found no scalp).

    Returns
    -------
    (n, K, 3) float64
    """
    out = points.copy()
    gap = np.asarray(gap, dtype=np.float64)
    if np.any(gap > 0.0):
        out = _slid(out, gap.reshape(-1, 1) if gap.ndim else gap)
    if gap.ndim:
        # spread roots (:func:`spread_roots`) start too far along their strands for the
        # sphere at the root curve to hold: the scalp under each is found again, along the
        # normal through its new root. A root moved far round the head finds none near it
        # along the root curve's normal: along the part of that normal across its strand,
        # then, or along the normal of the skin nearest it; and one moved past where its strand leaves the head (no scalp within a
        # quarter of the head's local radius either way) is moved back, halving its gap,
        # until it finds one
        normal = normal.copy()
        d = ray_mesh(mesh, out[:, 0], normal)
        far = ~(np.abs(d) <= SPREAD_REACH * radius)
        for _ in range(8):
            if not far.any():
                break
            tangent = out[far, 1] - out[far, 0]
            tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
            across = normal[far] - np.einsum("ij,ij->i", normal[far], tangent)[:, None] * tangent
            across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-12)
            found = ray_mesh(mesh, out[far, 0], across)
            ok = np.abs(found) <= SPREAD_REACH * radius[far]
            rows = np.flatnonzero(far)
            normal[rows[ok]], d[rows[ok]] = across[ok], found[ok]
            far[rows[ok]] = False
            if not far.any():
                break
            # or along the normal of the skin nearest it (a root spread down the far side of
            # the head, where its strand runs along the root curve's normal)
            rows = np.flatnonzero(far)
            _, skin = _vertex_near(mesh, out[rows, 0])
            found = ray_mesh(mesh, out[rows, 0], skin)
            ok = np.abs(found) <= SPREAD_REACH * radius[rows]
            normal[rows[ok]], d[rows[ok]] = skin[ok], found[ok]
            far[rows[ok]] = False
            if not far.any():
                break
            gap = np.where(far, 0.5 * gap, gap)
            out[far] = _slid(points[far], gap[far].reshape(-1, 1))
            d[far] = ray_mesh(mesh, out[far, 0], normal[far])
            far &= ~(np.abs(d) <= SPREAD_REACH * radius)
        if far.any():
            out[far], d[far] = points[far], ray_mesh(mesh, points[far, 0], normal[far])
        scalp = np.where(np.isfinite(d)[:, None], out[:, 0] + np.where(np.isfinite(d), d, 0.0)[:, None] * normal, scalp)
        # where the head there faces another way than at the root curve (a root spread round
        # its side), the scalp under the root is the nearest skin, on the tangent plane of the
        # nearest vertex, and the sphere the head is taken as touches it there
        # (only roots moved half the head's local radius or more can be so far round it)
        rows = np.flatnonzero(np.broadcast_to(gap, (len(points),)) >= TURNED_GAP * radius)
        if rows.size:
            vertex, skin = _vertex_near(mesh, out[rows, 0])
            turned = np.einsum("ij,ij->i", skin, normal[rows]) < TURNED_SKIN
            rows, vertex, skin = rows[turned], vertex[turned], skin[turned]
            off = np.einsum("ij,ij->i", out[rows, 0] - vertex, skin)
            scalp[rows] = out[rows, 0] - off[:, None] * skin
            normal[rows] = skin
    lie = np.broadcast_to(np.asarray(lie, dtype=np.float64), (len(points),))
    if not np.any(lie > 0.0):
        return out if keep is None else np.where(keep[:, None, None], points, out)
    centre = scalp - radius[:, None] * normal
    q = out - centre[:, None, :]
    dist = np.maximum(np.linalg.norm(q, axis=-1), 1e-12)
    height = dist - radius[:, None]
    arc = np.concatenate([np.zeros((len(out), 1)), np.cumsum(np.linalg.norm(np.diff(out, axis=1), axis=-1), axis=1)],
                         axis=1)
    x = np.clip(np.divide(arc, lie[:, None], out=np.ones_like(arc), where=lie[:, None] > 0), 0.0, 1.0)
    ease = _smoothstep(x) ** 2  # flat at both ends, and low for longer than a smoothstep
    clear = clearance[:, None]
    wanted = np.where(height > clear, clear + (height - clear) * ease, height)
    pressed = centre[:, None, :] + q * ((radius[:, None] + wanted) / dist)[..., None]
    if keep is not None:
        pressed[keep] = out[keep]
    # where the sphere is a poor guess of the head (it curves in under the hair), let back
    rows, cols = np.nonzero(x < 1.0)
    back = np.ones(len(rows))
    for _ in range(10):
        sunk = inside(mesh, pressed[rows, cols])
        if not sunk.any():
            break
        rows, cols, back = rows[sunk], cols[sunk], back[sunk] * 0.5
        pressed[rows, cols] = out[rows, cols] + back[:, None] * (pressed[rows, cols] - out[rows, cols])
    return pressed


def spread_roots(depth: NDArray[np.float64], gap: float, spread: float) -> float | NDArray[np.float64]:
    """How far each strand's root moves along it, away from the root curve: ``gap``, and
    up to ``spread`` more for strands deeper towards the scalp (``depth`` their root's
    ``u``, 0 at the inner side of the shell, 1 at the outer) : float, or (n,) float64.

    Real roots cover the scalp; a patch's all start on one curve. Spread by depth, the
    strands that start farther from the curve are the ones that lie nearer the skin
    (:func:`root_on_scalp` lays deeper ``u`` lower), so the hair from nearer the curve
    passes over their roots, as it does on a head, and the hair thins out towards the
    curve: over the band, as many strands lie on the skin as have started. The depth
    comes from the strands' own draws, so no random stream is added.
    """
    if spread <= 0.0:
        return gap
    return gap + spread * (1.0 - np.asarray(depth, dtype=np.float64))


#: Below this cosine between the head's normal under a spread root and the root curve's
#: normal, the head's own is used (:func:`lie_on_scalp`).
TURNED_SKIN = float(np.cos(np.radians(30.0)))
#: Roots moved less than this share of the head's local radius are not looked at for that:
#: over a sphere their normal turns by less than 0.4 rad (23°).
TURNED_GAP = 0.4
#: A root moves at most this share of its strand's length along it (``root_gap`` and
#: ``root_spread``): a root spread from a parting down to the hairline at the side of the head
#: may be most of the way along a short cut's strand.
MOST_SLID = 0.75
#: A spread root finds the scalp under it within this share of the head's local radius, or
#: slides back towards its root curve (:func:`lie_on_scalp`).
SPREAD_REACH = 0.25


def _vertex_near(mesh: Mesh, points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The head's vertex nearest each point, and its normal : two (n, 3)."""
    v = mesh.vertices
    v2 = np.einsum("ij,ij->i", v, v)
    nearest = np.empty(len(points), dtype=np.intp)
    for i in range(0, len(points), 1024):
        nearest[i:i + 1024] = np.argmin(v2[None, :] - 2.0 * points[i:i + 1024] @ v.T, axis=1)
    return v[nearest], mesh.normals[nearest]


def _slid(points, gap):
    """Each strand started ``gap`` (a float, or (n, 1)) further along itself (at most
    :data:`MOST_SLID` of its length): a sample a share ``a`` of the way along it moved
    ``gap · (1 − a)`` further (the tip stays put)."""
    n, K, _ = points.shape
    if K < 2:
        return points
    seg = np.linalg.norm(np.diff(points, axis=1), axis=-1)
    arc = np.concatenate([np.zeros((n, 1)), np.cumsum(seg, axis=1)], axis=1)  # (n, K)
    total = arc[:, -1:]
    share = np.divide(arc, total, out=np.ones_like(arc), where=total > 0)
    target = arc + np.minimum(gap, MOST_SLID * total) * (1.0 - share)
    # the segment each target falls in, and how far along it: one search over every strand's
    # arc lengths laid end to end, each strand lifted above the one before
    lift = (np.arange(n) * (float(total.max()) + float(np.max(gap)) + 1.0))[:, None]
    k = np.searchsorted((arc + lift).ravel(), (target + lift).ravel(), side="right").reshape(n, K)
    k = np.clip(k - 1 - np.arange(n)[:, None] * K, 0, K - 2)
    a0, a1 = np.take_along_axis(arc, k, axis=1), np.take_along_axis(arc, k + 1, axis=1)
    f = np.clip(np.divide(target - a0, a1 - a0, out=np.zeros_like(a0), where=a1 > a0), 0.0, 1.0)
    p0 = np.take_along_axis(points, k[..., None], axis=1)
    p1 = np.take_along_axis(points, (k + 1)[..., None], axis=1)
    return p0 + f[..., None] * (p1 - p0)


def _smoothstep(x):
    return x * x * (3.0 - 2.0 * x)


def _near_edge(s, hairline, band):
    """How near each ``s`` is to a ``hairline`` edge: 1 at it, 0 from ``band`` away (a
    smoothstep) : same shape."""
    near = np.zeros(np.shape(s))
    if hairline in ("s0", "both"):
        near = np.maximum(near, 1.0 - _smoothstep(np.clip(s / band, 0.0, 1.0)))
    if hairline in ("s1", "both"):
        near = np.maximum(near, 1.0 - _smoothstep(np.clip((1.0 - s) / band, 0.0, 1.0)))
    return near


def hairline_density(s: NDArray[np.float64], hairline: str, band: float) -> NDArray[np.float64]:
    """Roots' ``s`` (uniform in [0, 1]) moved so that at a ``hairline`` edge they thin out:
    their density rises from :data:`EDGE_DENSITY` at the edge to 1 over ``band`` (a
    smoothstep), and the order of the roots is kept : same shape."""
    if hairline == "none":
        return s
    grid = np.linspace(0.0, 1.0, 2049)
    density = 1.0 - (1.0 - EDGE_DENSITY) * _near_edge(grid, hairline, band)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]))])
    return np.interp(s, cdf / cdf[-1], grid)


def hairline_lie(s: NDArray[np.float64], hairline: str, band: float, lie: float) -> NDArray[np.float64]:
    """How far each strand rooted at ``s`` lies on the skin: ``lie``, rising to
    :data:`EDGE_LIE` times it at a ``hairline`` edge over the band : (n,) float64."""
    return lie * (1.0 + (EDGE_LIE - 1.0) * _near_edge(s, hairline, band))


def hairline_hairs(s: NDArray[np.float64], hairline: str, band: float,
                   rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """How long each strand is kept (a fraction of it) and how thick it is (a fraction of
    the strands' radius) for roots at ``s``: 1 away from a ``hairline`` edge; at the edge,
    at random, down to :data:`EDGE_LENGTH` and :data:`EDGE_THICKNESS`, one draw for both,
    so that the short hairs there are the fine ones : (n,) float64 each."""
    draw = rng.random(np.shape(s))
    near = _near_edge(s, hairline, band)
    return 1.0 - near * (1.0 - EDGE_LENGTH) * draw, 1.0 - near * (1.0 - EDGE_THICKNESS) * draw


#: Rounds of "push out, then restore the segment lengths" before the last push.
PUSH_ROUNDS = 4


def push_out(points: NDArray[np.float64], mesh: Mesh, clearance: float) -> tuple[NDArray[np.float64], float]:
    """Strands with no sample inside the head, each keeping its length where it can.

    Parameters
    ----------
    points : (n, K, 3) float64
    mesh : Mesh
    clearance : float
        How far in front of the head's surface a pushed sample is put (world units).

    Returns
    -------
    points : (n, K, 3) float64
        A new array; strands with no sample inside are unchanged.
    moved : float
        The fraction of samples that were inside the head.
    """
    sunk = inside(mesh, points)
    if not sunk.any():
        return points, 0.0
    out = points.copy()
    rows = np.flatnonzero(sunk.any(axis=1))
    p = out[rows]
    length = np.linalg.norm(np.diff(p, axis=1), axis=-1)  # (m, K-1): cut strands keep their zeros
    s = sunk[rows]
    for _ in range(PUSH_ROUNDS):
        p[s] = out_of(mesh, p[s], clearance)
        for k in range(1, p.shape[1]):  # root to tip, every strand at once
            d = p[:, k] - p[:, k - 1]
            norm = np.linalg.norm(d, axis=-1, keepdims=True)
            p[:, k] = p[:, k - 1] + np.divide(d, norm, out=np.zeros_like(d), where=norm > 0) * length[:, k - 1, None]
        s = inside(mesh, p)
        if not s.any():
            break
    else:
        p[s] = out_of(mesh, p[s], clearance)
    out[rows] = p
    return out, float(sunk.mean())
