"""Hair on the head: rooted on the scalp, and (on request) kept out of it.

A patch's root curve ``U1`` is drawn by hand near the head, and its shell starts there: in
the bundled scenes 0.12–0.17 above the scalp, so the hair floats. A patch with
``root = "scalp"`` has each strand start on the head instead: the root is moved to where
the line through ``S(s, 0)`` along the shell's normal meets the head mesh (the nearer hit,
inwards or outwards), raised by a hair's breadth more for deeper ``u`` so that roots keep
their order (``ROOT_CLEARANCE`` to ``ROOT_CLEARANCE + ROOT_LIFT``), and the move fades out along the first ``grow`` of
the strand (a smoothstep), so the hair grows out of the scalp into its combed path.

A hairstyle with ``strands.push_out = true`` has every strand sample that ends up inside
the head moved out of it (:func:`push_out`): through the nearest face plane to a clearance
in front of it, then each strand walked from root to tip so that its segments keep their
lengths, a few rounds of both, and a last push that may stretch a segment a little rather
than leave a sample inside.
"""

import numpy as np
from numpy.typing import NDArray

from tsvpov.geometry.head import inside, Mesh, out_of, ray_mesh
from tsvpov.model.shell import Shell

#: How far above the scalp roots sit: the innermost strand's ``ROOT_CLEARANCE``, the
#: outermost's ``ROOT_CLEARANCE + ROOT_LIFT`` (world units; the bundled head is 1 across).
ROOT_CLEARANCE = 0.002
ROOT_LIFT = 0.005
#: Rays are cast at this many points of ``s`` along the root curve and interpolated.
ROOT_SAMPLES = 129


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
                  mesh: Mesh, *, grow: float) -> tuple[NDArray[np.float64], float]:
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
    zone = np.flatnonzero(x < 1.0)  # the samples that move: the first ``grow`` of the strand
    fade = np.broadcast_to(1.0 - x[zone] * x[zone] * (3.0 - 2.0 * x[zone]), (points.shape[0], zone.size)).copy()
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
    return out, float(miss.mean())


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
