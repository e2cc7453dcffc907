"""Hair rooted on the scalp.

A patch's root curve ``U1`` is drawn by hand near the head, and its shell starts there: in
the bundled scenes 0.12–0.17 above the scalp, so the hair floats. A patch with
``root = "scalp"`` has each strand start on the head instead: the root is moved to where
the line through ``S(s, 0)`` along the shell's normal meets the head mesh (the nearer hit,
inwards or outwards), raised by a hair's breadth more for deeper ``u`` so that roots keep
their order (``ROOT_CLEARANCE`` to ``ROOT_CLEARANCE + ROOT_LIFT``), and the move fades out along the first ``grow`` of
the strand (a smoothstep), so the hair grows out of the scalp into its combed path.
"""

import numpy as np

from .head import inside

#: How far above the scalp roots sit: the innermost strand's ``ROOT_CLEARANCE``, the
#: outermost's ``ROOT_CLEARANCE + ROOT_LIFT`` (world units; the bundled head is 1 across).
ROOT_CLEARANCE = 0.002
ROOT_LIFT = 0.005
#: Rays are cast at this many points of ``s`` along the root curve and interpolated.
ROOT_SAMPLES = 129
#: Rays tested against every triangle at once, in blocks of this many (memory).
_RAYS_PER_BLOCK = 8


def ray_mesh(mesh, origins, directions):
    """The signed distance along each (unit) direction to the nearest triangle of ``mesh``
    on the line through each origin : (r,) float64, ``inf`` where the line misses.

    Möller–Trumbore, vectorised over triangles, in blocks of rays.
    """
    tri = mesh.vertices[mesh.faces]
    a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    out = np.full(len(origins), np.inf)
    for i in range(0, len(origins), _RAYS_PER_BLOCK):
        o, d = origins[i:i + _RAYS_PER_BLOCK, None, :], directions[i:i + _RAYS_PER_BLOCK, None, :]
        p = np.cross(d, e2[None])
        det = np.einsum("rfk,fk->rf", p, e1)
        ok = np.abs(det) > 1e-14
        inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
        s = o - a[None]
        u = np.einsum("rfk,rfk->rf", s, p) * inv
        q = np.cross(s, e1[None])
        v = np.einsum("rfk,rfk->rf", d, q) * inv
        dist = np.einsum("fk,rfk->rf", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1)
        dist = np.where(hit, dist, np.inf)
        nearest = np.argmin(np.abs(dist), axis=1)
        out[i:i + _RAYS_PER_BLOCK] = dist[np.arange(dist.shape[0]), nearest]
    return out


def scalp_under_roots(shell, mesh, samples=ROOT_SAMPLES):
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


def root_on_scalp(points, t, roots, shell, mesh, *, grow):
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
    fade = np.broadcast_to(1.0 - x * x * (3.0 - 2.0 * x), points.shape[:2]).copy()  # 1 at the root
    out = points + move[:, None, :] * fade[..., None]
    # Where the head curves away under the bend, a sample just past the root can dip into
    # it: halve its move until it is outside (the root itself stays on the scalp).
    zone = np.flatnonzero(x < 1.0)[1:]
    for _ in range(8):
        sunk = np.zeros(points.shape[:2], dtype=bool)
        sunk[:, zone] = inside(mesh, out[:, zone])
        if not sunk.any():
            break
        fade[sunk] *= 0.5
        out[sunk] = points[sunk] + move[np.nonzero(sunk)[0]] * fade[sunk][:, None]
    return out, float(miss.mean())
