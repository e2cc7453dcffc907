"""A hairstyle's design sheet (``tsvpov look``): its patches on the head, seen from the
front, the side, the back and the top, in a few seconds and without POV-Ray.

Each view is an orthographic projection drawn here with a small depth buffer:

- the head, grey, shaded by how squarely each face looks at the viewer;
- each patch's reference surface (the shell's inner surface, ``u = 0``: lifted where the
  patch hugs the head) in a colour of its own, half transparent, hidden where the head is
  in front of it, and labelled with the patch's name;
- its boundary curves, the root curve thicker, and the outer surface's edges (``u = 1``)
  thin: the thin shell between them;
- the comb's tooth paths at the depth each tooth reaches (``u = 1 − depth``), light;
- a sample of the roots where the model puts them (strands built uncombed), dark dots;
- in red, drawn through the head, what lies inside it (:mod:`tsvpov.style.sinking`).
"""

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from tsvpov.geometry.head import Mesh, covered_nodes
from tsvpov.model.build import build
from tsvpov.model.shell import Shell
from tsvpov.render.image import require_images, srgb_decode
from tsvpov.style.hairstyle import Hairstyle
from tsvpov.style.sinking import Sunk

#: The views: name, the direction towards the viewer, and up on the page.
VIEWS = (("front", (0.0, 0.0, 1.0), (0.0, 1.0, 0.0)), ("side (right)", (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
         ("back", (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)), ("top", (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)))
#: The patches' colours, in turn (sRGB).
PALETTE = ((0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.58, 0.4, 0.74), (0.55, 0.34, 0.29),
           (0.89, 0.47, 0.76), (0.5, 0.5, 0.5), (0.74, 0.74, 0.13), (0.09, 0.75, 0.81), (0.35, 0.2, 0.6),
           (0.0, 0.4, 0.3), (0.8, 0.6, 0.0))
SUNK = (0.9, 0.05, 0.05)
#: Samples across each side of a patch's surface, and along each curve and tooth path.
SURFACE_GRID = 33
CURVE_POINTS = 97
#: Roots drawn per patch (a sample of its strands, built uncombed).
ROOTS_PER_PATCH = 250
#: How far a line may lie behind the surface in front of it and still show (a share of
#: the view's extent): curves drawn on the scalp show.
DEPTH_SLACK = 0.004


@dataclass(frozen=True)
class _Patch:
    """What a view draws of one patch, in world space."""

    name: str
    color: NDArray[np.float64]  # linear RGB
    grid: NDArray[np.float64]  # (g, g, 3) the inner surface
    outer: NDArray[np.float64]  # (g, g, 3) the outer surface
    curves: tuple[NDArray[np.float64], ...]  # u1, u2, v1, v2
    teeth: tuple[NDArray[np.float64], ...]
    roots: NDArray[np.float64]  # (r, 3)


def design_sheet(style: Hairstyle, head: Mesh | None, sunk: Sequence[Sunk], shells: Sequence[Shell],
                 size: int = 512) -> NDArray[np.float32]:
    """The design sheet of ``style`` on ``head``, ``sunk`` marked : (2 size, 2 size, 3)
    float32 linear RGB, four views of ``size`` pixels square. ``shells``: the patches'
    shells as built (:func:`~tsvpov.model.hug.patch_shell`)."""
    patches = _patches(style, head, shells)
    everything = [p.grid.reshape(-1, 3) for p in patches] + [p.outer.reshape(-1, 3) for p in patches]
    if head is not None:
        everything.append(head.vertices)
    points = np.concatenate(everything)
    red = np.concatenate([s.points for s in sunk]) if sunk else np.zeros((0, 3))
    sheet = np.ones((2 * size, 2 * size, 3), dtype=np.float32)
    labels: list[tuple[int, int, str, object, int]] = []  # x, y, text, linear colour, size
    for k, (name, toward, up) in enumerate(VIEWS):
        view = _View(np.array(toward), np.array(up), points, size)
        image, placed = _draw(view, head, patches, red)
        r, c = divmod(k, 2)
        sheet[r * size:(r + 1) * size, c * size:(c + 1) * size] = image
        labels.append((c * size + 8, r * size + 20, name, (0.0, 0.0, 0.0), 16))
        labels += [(c * size + x, r * size + y, text, color, 13) for x, y, text, color in placed]
    sheet[size - 1:size + 1, :] = 0.3
    sheet[:, size - 1:size + 1] = 0.3
    if sunk:
        labels.append((8, 2 * size - 10, "red: inside the head (tsvpov check names it)", _linear(SUNK), 14))
    return _labelled(sheet, labels)


def _linear(rgb) -> NDArray[np.float64]:
    return np.asarray(srgb_decode(np.asarray(rgb, dtype=np.float64)), dtype=np.float64)


def _patches(style: Hairstyle, head: Mesh | None, shells: Sequence[Shell]) -> list[_Patch]:
    """Each patch's surfaces, curves, tooth paths and a sample of its roots."""
    g = np.linspace(0.0, 1.0, SURFACE_GRID)
    s = np.repeat(g[:, None], len(g), axis=1)
    x = np.linspace(0.0, 1.0, CURVE_POINTS)
    few = style.with_overrides(hairs=min(style.hairs, ROOTS_PER_PATCH * len(style.patches)))
    few = replace(few, patches=tuple(replace(p, combs=(), free_hairs=0) for p in few.patches))
    groom = build(few, head=head)
    out = []
    for i, (p, shell) in enumerate(zip(style.patches, shells)):
        surface = p.shell.surface
        teeth = []
        for comb in p.combs:
            t = np.linspace(comb.t_range[0], comb.t_range[1], CURVE_POINTS)
            for path in comb.paths:
                along = np.clip(path(t)[:, 0], 0.0, 1.0)
                teeth.append(shell.to_world(along[None, :], t, np.full((1, len(t)), 1.0 - comb.depth))[0])
        out.append(_Patch(p.name, _linear(PALETTE[i % len(PALETTE)]), shell.to_world(s, g, np.zeros_like(s)),
                          shell.to_world(s, g, np.ones_like(s)),
                          tuple(getattr(surface, c)(x) for c in ("u1", "u2", "v1", "v2")), tuple(teeth),
                          groom.points[groom.patch == i, 0]))
    return out


class _View:
    """An orthographic view: page coordinates in pixels (x right, y down) and depth
    towards the viewer, fitted to ``points`` with a margin."""

    def __init__(self, toward, up, points, size):
        self.f = toward / np.linalg.norm(toward)
        self.u = up - np.dot(up, self.f) * self.f
        self.u /= np.linalg.norm(self.u)
        self.r = np.cross(self.u, self.f)
        x, y = points @ self.r, points @ self.u
        self.cx, self.cy = 0.5 * (x.min() + x.max()), 0.5 * (y.min() + y.max())
        span = max(float(x.max() - x.min()), float(y.max() - y.min()), 1e-9)
        self.scale = 0.86 * size / span
        self.size = size
        depth = points @ self.f
        self.slack = DEPTH_SLACK * max(span, float(depth.max() - depth.min()))

    def project(self, p):
        """(..., 3) world → (..., 2) page pixels and (...) depth."""
        x = (p @ self.r - self.cx) * self.scale + 0.5 * self.size
        y = 0.5 * self.size - (p @ self.u - self.cy) * self.scale
        return np.stack([x, y], axis=-1), p @ self.f


def _draw(view, head, patches, red):
    """One view : (size, size, 3) float32 linear image, and the patches' labels placed on it
    as (x, y, text, colour)."""
    n = view.size
    image = np.full((n * n, 3), 0.92, dtype=np.float64)
    front = np.full(n * n, -np.inf)  # the head's depth, nearest the viewer
    if head is not None:
        xy, depth = view.project(head.vertices)
        px, tri, d = _raster(xy, depth, head.faces, n)
        px, tri, d = _nearest(px, tri, d)
        tv = head.vertices[head.faces]
        normal = np.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        shade = 0.25 + 0.6 * np.abs(normal @ view.f)
        image[px] = shade[tri, None] * _linear((0.93, 0.86, 0.8))[None, :]
        front[px] = d
    placed = []
    order = sorted(range(len(patches)), key=lambda i: float(np.mean(patches[i].grid @ view.f)))  # farthest first
    for i in order:
        p = patches[i]
        g = p.grid.shape[0]
        xy, depth = view.project(p.grid.reshape(-1, 3))
        px, tri, d = _nearest(*_raster(xy, depth, _grid_faces(g), n))
        shown = d >= front[px] - view.slack
        px, tri = px[shown], tri[shown]
        if px.size == 0:
            continue
        tv = p.grid.reshape(-1, 3)[_grid_faces(g)]
        normal = np.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        shade = (0.55 + 0.45 * np.abs(normal @ view.f))[tri, None]
        image[px] = 0.45 * image[px] + 0.55 * shade * p.color[None, :]
        front[px] = np.maximum(front[px], d[shown])
        # the label where the patch shows, nearest the middle of what shows
        yx = np.stack([px // n, px % n], axis=1).astype(np.float64)
        at = yx[np.argmin(np.sum((yx - yx.mean(axis=0)) ** 2, axis=1))]
        placed.append(_free_place(placed, at[1] - 3.2 * len(p.name), at[0] + 4, p.name, n) + (p.name, p.color))
    for p in patches:
        dark = 0.35 * p.color
        for edge in (p.outer[:, 0], p.outer[:, -1], p.outer[0], p.outer[-1]):
            _line(image, front, view, edge, 1, 0.6 * p.color + 0.4)
        for tooth in p.teeth:
            _line(image, front, view, tooth, 1, 0.5 * p.color + 0.5)
        for k, curve in enumerate(p.curves):
            _line(image, front, view, curve, 3 if k == 0 else 2, dark)
        _dots(image, front, view, p.roots, 1, np.array([0.03, 0.03, 0.03]))
    _dots(image, None, view, red, 2, _linear(SUNK))
    return image.reshape(n, n, 3).astype(np.float32), placed


#: A label's line height and the width of one of its characters, in pixels (13 px text).
LABEL_HEIGHT, LABEL_CHAR = 14, 6.5


def _free_place(placed, x, y, text, n):
    """Where to write ``text`` near page point (x, y) of a view ``n`` pixels square: moved
    down (then up) by a line at a time off the labels ``placed`` (x, y, text, …) already,
    inside the view : (x, y) ints."""
    width = LABEL_CHAR * len(text)
    x = float(np.clip(x, 2, n - width - 2))

    def clear(y):
        return all(abs(y - b) >= LABEL_HEIGHT or x + width <= a or a + LABEL_CHAR * len(other) <= x
                   for a, b, other, *_ in placed)

    for step in (0, 1, -1, 2, -2, 3, -3, 4, -4):
        at = float(np.clip(y + step * LABEL_HEIGHT, LABEL_HEIGHT, n - 4))
        if clear(at):
            return int(x), int(at)
    return int(x), int(np.clip(y, LABEL_HEIGHT, n - 4))


def _grid_faces(g):
    """Two triangles a cell of a (g, g) grid of points (row-major) : (2 (g − 1)², 3)."""
    i, j = np.meshgrid(np.arange(g - 1), np.arange(g - 1), indexing="ij")
    a = (i * g + j).ravel()
    return np.concatenate([np.stack([a, a + g, a + 1], axis=1), np.stack([a + 1, a + g, a + g + 1], axis=1)])


def _raster(xy, depth, faces, n):
    """The pixel centres inside each triangle of ``faces`` : (flat pixel, triangle, depth
    interpolated there), every pair."""
    t, d = xy[faces], depth[faces]
    ix, iy, tri, b1, b2 = covered_nodes(t[..., 0], t[..., 1], n, 0.5)
    z = d[tri, 0] + b1 * (d[tri, 1] - d[tri, 0]) + b2 * (d[tri, 2] - d[tri, 0])
    return iy * n + ix, tri, z


def _nearest(px, tri, d):
    """Of the pairs at each pixel, the one nearest the viewer."""
    order = np.lexsort((d, px))
    px, tri, d = px[order], tri[order], d[order]
    last = np.ones(px.size, dtype=bool)
    last[:-1] = px[1:] != px[:-1]
    return px[last], tri[last], d[last]


def _line(image, front, view, points, width, color):
    """A polyline of world ``points``, ``width`` pixels wide, where nothing is in front of it."""
    xy, depth = view.project(points)
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    pieces = np.maximum(np.ceil(step / 0.5).astype(np.intp), 1)
    seg = np.repeat(np.arange(len(step)), pieces)
    f = (np.arange(int(pieces.sum())) - np.repeat(np.cumsum(pieces) - pieces, pieces)) / pieces[seg]
    at = xy[seg] + f[:, None] * (xy[seg + 1] - xy[seg])
    d = depth[seg] + f * (depth[seg + 1] - depth[seg])
    _stamp(image, front, view, at, d, width / 2.0, color)


def _dots(image, front, view, points, radius, color):
    """A dot at each world point; through everything when ``front`` is None."""
    if len(points) == 0:
        return
    xy, depth = view.project(points)
    _stamp(image, front, view, xy, depth, radius + 0.5, color)


def _stamp(image, front, view, xy, depth, radius, color):
    """Paint the pixels within ``radius`` of each page point ``xy`` (depth ``depth``)."""
    n = view.size
    reach = int(np.ceil(radius))
    dy, dx = np.mgrid[-reach:reach + 1, -reach:reach + 1]
    disc = (dx * dx + dy * dy) <= radius * radius + 0.25
    dx, dy = dx[disc], dy[disc]
    cx = np.floor(xy[:, 0]).astype(np.intp)[:, None] + dx[None, :]
    cy = np.floor(xy[:, 1]).astype(np.intp)[:, None] + dy[None, :]
    ok = (cx >= 0) & (cx < n) & (cy >= 0) & (cy < n)
    flat = (cy * n + cx)[ok]
    if front is not None:
        seen = np.broadcast_to(depth[:, None], cx.shape)[ok] >= front[flat] - view.slack
        flat = flat[seen]
    image[flat] = color


def _labelled(sheet, labels):
    """``sheet`` with each label (x, y, text, linear colour, size) written on it, over a
    light halo so that it reads on any colour."""
    oiio = require_images()
    buf = oiio.ImageBuf(np.ascontiguousarray(sheet))
    for x, y, text, color, size in labels:
        for ox, oy in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            oiio.ImageBufAlgo.render_text(buf, x + ox, y + oy, text, size, "", (0.95, 0.95, 0.95))
        oiio.ImageBufAlgo.render_text(buf, x, y, text, size, "", tuple(float(c) * 0.4 for c in color))
    return np.asarray(buf.get_pixels(oiio.FLOAT), dtype=np.float32).reshape(sheet.shape)
