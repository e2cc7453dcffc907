"""What of the hair the camera can see past the head.

With baked shading POV-Ray adds nothing to the hair: its only work on a strand the head
hides is to parse, bound and hold it. In a front view of long hair that is about half of
the groom. :func:`visible_samples` finds the samples the head may not hide, so that only
the segments that reach them are written (docs/paper-notes.md, note 22).

The shading already saw every strand (the shadow maps splat all of them), so the hair that
is written looks as it would with the rest there. What would go is the hidden hair's own
POV-Ray shadow on other things: hidden hair that may cast it on a part of the head the
camera sees stays (each light's view of it is checked), and a template with a floor or a
mirror keeps all of it (``Template.keeps_hidden_hair``).

The test is conservative: the head's depth is taken on a grid of camera rays, each cell
keeps the farthest depth of the nodes around it and its neighbours', and a sample counts
as hidden only when every such node hits the head and the sample lies more than
``HIDDEN_MARGIN`` (plus its radius) beyond that farthest depth.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from tsvpov.geometry.head import Mesh, ray_mesh
from tsvpov.util.threads import in_parallel

if TYPE_CHECKING:
    from tsvpov.render.pov.scene import View
    from tsvpov.shade.lights import Light

#: Pixels a cell of the grid of head rays spans, and the most cells across the image's
#: larger side: the rays cost the same for any groom, so small images take fewer.
HIDDEN_CELL_PIXELS = 8
HIDDEN_CELLS = 128
#: The fewest hidden samples in a row that cut a strand in two.
MIN_GAP = 4
#: How far behind the head's farthest nearby depth a sample must be to count as hidden
#: (world units).
HIDDEN_MARGIN = 0.05


def visible_samples(points: np.ndarray, radius: np.ndarray,
                    frame: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], view: View, head: Mesh,
                    lights: Sequence[Light] = (), *, cells: int | None = None,
                    margin: float = HIDDEN_MARGIN) -> np.ndarray:
    """The samples to write: those the head may not hide, and their neighbours along the
    strand (so that every segment with a seen end is written) : (n, K) bool.

    Parameters
    ----------
    points : (n, K, 3) float64
    radius : (K,) float64
    frame : (location, direction, right, up)
        The camera's vectors (:func:`tsvpov.render.pov.scene.camera_vectors`).
    view : View
    head : Mesh
    lights : sequence of objects with ``position``
        Hidden hair that may shadow a part of the head the camera sees stays.
    cells : int or None
        Cells across the image's larger side; None: one per :data:`HIDDEN_CELL_PIXELS`
        pixels, from half of :data:`HIDDEN_CELLS` to all of it.
    """
    n, K, _ = points.shape
    if cells is None:
        cells = min(HIDDEN_CELLS, max(HIDDEN_CELLS // 2, -(-max(view.width, view.height) // HIDDEN_CELL_PIXELS)))
    camera = _CameraDepth(frame, view, head, cells)
    z, far = camera.depth_behind(points)
    hidden = z - radius[None, :] > far + margin
    if lights and hidden.any():
        behind = points[hidden]
        casts = in_parallel(lambda light: _shadows_seen_head(behind, np.asarray(light.position, dtype=np.float64),
                                                             head, camera, margin, max(4, cells // 2)), lights)
        hidden[hidden] = ~np.logical_or.reduce(casts)
    seen = ~hidden
    shown = seen.copy()
    shown[:, 1:] |= seen[:, :-1]
    shown[:, :-1] |= seen[:, 1:]
    # a hidden stretch inside a strand shorter than MIN_GAP samples stays: cutting the strand
    # there would cost more than it saves
    k = np.arange(K)
    before = np.maximum.accumulate(np.where(shown, k, -1), axis=1)
    after = np.minimum.accumulate(np.where(shown, k, K)[:, ::-1], axis=1)[:, ::-1]
    shown |= (before >= 0) & (after < K) & (after - before - 1 < MIN_GAP)
    return shown


class _CameraDepth:
    """The head's depth along the camera's axis on a grid of camera rays, each cell keeping
    the farthest depth of the nodes around it and its neighbours' (+inf where one misses)."""

    def __init__(self, frame, view, head, cells):
        loc, direction, right, up = frame
        self.loc, self.right, self.up = loc, right, up
        self.d = np.linalg.norm(direction)
        self.forward = direction / self.d
        self.gx = gx = max(1, int(round(cells * view.width / max(view.width, view.height))))
        self.gy = gy = max(1, int(round(cells * view.height / max(view.width, view.height))))
        u, v = np.meshgrid(np.linspace(-0.5, 0.5, gx + 1), np.linspace(-0.5, 0.5, gy + 1), indexing="ij")
        rays = direction + u.reshape(-1, 1) * right + v.reshape(-1, 1) * up
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        hit = ray_mesh(head, np.broadcast_to(loc, rays.shape), rays, ahead=True)
        depth = np.where(np.isfinite(hit), hit * (rays @ self.forward), np.inf).reshape(gx + 1, gy + 1)
        far = np.maximum.reduce([depth[:-1, :-1], depth[1:, :-1], depth[:-1, 1:], depth[1:, 1:]])
        padded = np.pad(far, 1, constant_values=np.inf)
        self.far = np.maximum.reduce([padded[i:i + gx, j:j + gy] for i in range(3) for j in range(3)])

    def depth_behind(self, points):
        """Each point's depth and the farthest head depth near its pixel (+inf outside the
        image or where the head may not be) : two arrays shaped like ``points[..., 0]``."""
        rel = points - self.loc
        z = rel @ self.forward
        safe = np.where(z > 1e-9, z, 1e-9)
        ix = np.floor(((rel @ self.right) / np.dot(self.right, self.right) * self.d / safe + 0.5) * self.gx)
        iy = np.floor(((rel @ self.up) / np.dot(self.up, self.up) * self.d / safe + 0.5) * self.gy)
        inside = (ix >= 0) & (ix < self.gx) & (iy >= 0) & (iy < self.gy) & (z > 1e-9)
        far = np.full(z.shape, np.inf)
        far[inside] = self.far[ix[inside].astype(np.intp), iy[inside].astype(np.intp)]
        return z, far


def _shadows_seen_head(points, light, head, camera, margin, cells):
    """Which of the (m, 3) ``points`` may cast their shadow from ``light`` on a part of the
    head the camera sees : (m,) bool (True where unsure). The light's view of them is
    checked on ``cells`` × ``cells`` rays."""
    rel = points - light
    f = rel.mean(axis=0)
    f /= max(np.linalg.norm(f), 1e-12)
    helper = np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    a = np.cross(helper, f)
    a /= np.linalg.norm(a)
    b = np.cross(f, a)
    depth = rel @ f
    if np.any(depth <= 1e-9):  # the light among the hair: keep it all
        return np.ones(len(points), dtype=bool)
    x, y = (rel @ a) / depth, (rel @ b) / depth
    lo = np.array([x.min(), y.min()])
    span = max(float(max(x.max() - lo[0], y.max() - lo[1])), 1e-9)
    gx = np.linspace(lo[0], lo[0] + span, cells + 1)
    gy = np.linspace(lo[1], lo[1] + span, cells + 1)
    u, v = np.meshgrid(gx, gy, indexing="ij")
    rays = f + u.reshape(-1, 1) * a + v.reshape(-1, 1) * b
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    t = ray_mesh(head, np.broadcast_to(light, rays.shape), rays, ahead=True)
    hit = np.isfinite(t)
    # where each node's ray meets the head, and whether the camera may see that place
    q = light + np.where(hit, t, 0.0)[:, None] * rays
    z, far = camera.depth_behind(q)
    seen = (hit & (z <= far + margin)).reshape(cells + 1, cells + 1)
    dist = np.where(hit, t, np.inf).reshape(cells + 1, cells + 1)
    # per cell: may any node around it (or its neighbours') light a seen place, and how far
    # the head is there at most
    cell_seen = seen[:-1, :-1] | seen[1:, :-1] | seen[:-1, 1:] | seen[1:, 1:]
    cell_far = np.maximum.reduce([dist[:-1, :-1], dist[1:, :-1], dist[:-1, 1:], dist[1:, 1:]])
    pad_seen = np.pad(cell_seen, 1)
    cell_seen = np.logical_or.reduce([pad_seen[i:i + cells, j:j + cells] for i in range(3) for j in range(3)])
    ix = np.clip(((x - lo[0]) / span * cells).astype(np.intp), 0, cells - 1)
    iy = np.clip(((y - lo[1]) / span * cells).astype(np.intp), 0, cells - 1)
    in_front = np.linalg.norm(rel, axis=1) < cell_far[ix, iy] + margin
    return cell_seen[ix, iy] & in_front
