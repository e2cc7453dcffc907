"""Where two patches meet, side by side with their strands running alike, the tone changes
no more than it does within a patch: no hard line where the groom's patches join.

Measured in the picture, as an artist would see it. Beside the haircut's own render (its
shading, antialiased) POV-Ray renders two flat-coloured copies of the same strands
without antialiasing: one coloured by patch and camera depth, one by the direction the
strand runs in the image. At every pixel where one patch's hair meets another's, the mean
luminance of a small disc's half on one side is compared with the other half's, each half
only its own patch's hair and away from the silhouette; the same split, two radii inside
the first patch, is the measure of how much the tone changes within a patch. Only the
boundaries where the strands on both sides run alike (within 20° in the image) and lie at
about the same depth count as "side by side": where one patch's locks lie over another's,
the lower layer is rightly darker.
"""

import numpy as np
import pytest

from conftest import SCENES
from tsvpov.geometry.head import head_mesh
from tsvpov.model.build import build
from tsvpov.render.options import RenderOptions
from tsvpov.render.pov.povray import find_povray
from tsvpov.render.pov.scene import SCENE, View, camera_vectors
from tsvpov.render.pov.template import resolve_template
from tsvpov.render.still import scene_setup, shade_groom
from tsvpov.render.trace import trace, write_render_folder
from tsvpov.shade.shading import StrandColors
from tsvpov.style.hairstyle import load
from tsvpov.util.files import temporary_folder

pytestmark = pytest.mark.povray

#: The pictures' size: at 128² the long hair's side-by-side boundaries give some 70 pixels,
#: too few for a steady median.
SIZE = 192
#: The half-discs' radius, in pixels.
RADIUS = 4
#: Strands on the two sides run alike: their mean directions in the image within this.
ALIKE = np.radians(20.0)
#: Across a side-by-side boundary the tone may change this much more than within a patch
#: (the median over the boundary's pixels against the median inside).
ALLOWED = 1.25
#: Fewer qualifying boundary pixels than this and the haircut tells nothing.
ENOUGH = 40
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


class Pictures:
    """A haircut's render and its flat-coloured copies, at SIZE²."""

    def __init__(self, style):
        self.style = style
        self.head = head_mesh(style.render.head, source=style.source)
        self.groom = build(style, head=self.head)
        self.colors = shade_groom(self.groom, style.render, head=self.head)
        self.setup = scene_setup(style.render)
        self.template = resolve_template("default")
        self.lum = self.luminance(self.colors)
        self.patch, self.depth = self._patches()
        self.theta = self._directions()

    def render(self, colors, aa="supersample"):
        options = RenderOptions(width=SIZE, height=SIZE, aa=aa, cull=False)
        with temporary_folder("seams") as work:
            write_render_folder(work, self.groom, colors, self.setup, options, template=self.template, head=self.head)
            pixels, _ = trace(find_povray(), work / SCENE, options, source=None)
        return pixels[..., :3]

    def luminance(self, colors):
        return self.render(colors) @ LUMINANCE

    def flat(self, red, green):
        """The strands, unlit, in (red, green, 1), without antialiasing."""
        rgb = np.ones(self.groom.points.shape)
        rgb[..., 0], rgb[..., 1] = red, green
        return self.render(StrandColors(rgb, baked=True), aa="off")

    def _patches(self):
        """Each pixel's patch (-1: no hair) and the camera depth of its hair : two (SIZE, SIZE)."""
        groom, count = self.groom, len(self.style.patches)
        z = self._camera()[2]
        lo, hi = z.min(), z.max()
        image = self.flat(((groom.patch + 1) / (count + 1))[:, None], 0.1 + 0.8 * (z - lo) / (hi - lo))
        code = image[..., 0] * (count + 1)
        hair = (image[..., 2] > 0.99) & (np.abs(code - np.rint(code)) < 0.1) & (code > 0.5) & (code < count + 0.5)
        patch = np.where(hair, np.rint(code).astype(int) - 1, -1)
        return patch, lo + (image[..., 1] - 0.1) / 0.8 * (hi - lo)

    def _camera(self):
        """The samples' image coordinates (x right, y up) and depth : three (n, K)."""
        location, direction, right, up = camera_vectors(self.setup.camera, View(SIZE, SIZE))
        d = np.linalg.norm(direction)
        rel = self.groom.points - location
        z = np.maximum(rel @ (direction / d), 1e-9)
        return (rel @ right) / (right @ right) * d / z, (rel @ up) / (up @ up) * d / z, z

    def _directions(self):
        """The direction each pixel's strand runs in, in the image (modulo 180°) : (SIZE, SIZE)."""
        x, y, _ = self._camera()
        angle = 2.0 * np.arctan2(np.gradient(y, axis=1), np.gradient(x, axis=1))
        image = self.flat(0.5 + 0.5 * np.cos(angle), 0.5 + 0.5 * np.sin(angle))
        return 0.5 * np.arctan2(2.0 * image[..., 1] - 1.0, 2.0 * image[..., 0] - 1.0)


def tone_changes(pictures, lum=None):
    """The tone's change across side-by-side patch boundaries and within patches : two arrays
    (relative differences of the half-discs' mean luminance)."""
    lum = pictures.lum if lum is None else lum
    patch, depth, theta = pictures.patch, pictures.depth, pictures.theta
    h, w = patch.shape
    hair = patch >= 0
    inner = hair.copy()  # hair all round: no pixel blended with the background
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= np.roll(np.roll(hair, dy, 0), dx, 1)
    yy, xx = np.mgrid[-RADIUS:RADIUS + 1, -RADIUS:RADIUS + 1]
    disc = xx**2 + yy**2 <= RADIUS**2
    offsets = np.stack([yy[disc], xx[disc]], axis=1)

    def split(p, normal, a, b):
        q = p + offsets
        ok = (q[:, 0] >= 0) & (q[:, 0] < h) & (q[:, 1] >= 0) & (q[:, 1] < w)
        q, side = q[ok], offsets[ok] @ normal
        halves = []
        for half, want in ((side < -0.5, a), (side > 0.5, b)):
            mine = half & (patch[q[:, 0], q[:, 1]] == want)
            if mine.sum() < 0.6 * half.sum():
                return None  # mostly another patch, or no hair
            mine &= inner[q[:, 0], q[:, 1]]
            if mine.sum() < 6:
                return None
            halves.append(q[mine])
        (ya, xa), (yb, xb) = halves[0].T, halves[1].T
        la, lb = lum[ya, xa].mean(), lum[yb, xb].mean()
        ta, tb = np.angle(np.exp(2j * theta[ya, xa]).mean()), np.angle(np.exp(2j * theta[yb, xb]).mean())
        return (abs(la - lb) / (0.5 * (la + lb) + 1e-9), abs(np.angle(np.exp(1j * (ta - tb)))) / 2,
                abs(np.median(depth[ya, xa]) - np.median(depth[yb, xb])))

    across, within = [], []
    for step in ((0, 1), (1, 0)):
        a, b = patch[:h - step[0], :w - step[1]], patch[step[0]:, step[1]:]
        normal = np.array(step, dtype=float)
        for y, x in zip(*np.nonzero((a >= 0) & (b >= 0) & (a != b))):
            p = np.array([y, x])
            if (found := split(p, normal, a[y, x], b[y, x])) is not None:
                across.append(found)
            inside = p - 2 * RADIUS * np.array(step)
            if inside.min() >= 0 and patch[inside[0], inside[1]] == a[y, x]:
                if (found := split(inside, normal, a[y, x], a[y, x])) is not None:
                    within.append(found)
    across, within = np.array(across).reshape(-1, 3), np.array(within).reshape(-1, 3)
    within = within[within[:, 1] < ALIKE]
    # "about the same depth": no farther apart than nine in ten of the within-patch splits
    near = np.percentile(within[:, 2], 90)
    return across[(across[:, 1] < ALIKE) & (across[:, 2] < near), 0], within[:, 0]


@pytest.fixture(scope="module")
def long_hair():
    return Pictures(load(SCENES / "long.toml"))


@pytest.fixture(scope="module")
def bob():
    return Pictures(load(SCENES / "bob.toml"))


@pytest.mark.parametrize("name", ["long_hair", "bob"])
def test_no_tone_jump_where_patches_meet(name, request):
    pictures = request.getfixturevalue(name)
    across, within = tone_changes(pictures)
    assert len(across) >= ENOUGH, f"{name}: only {len(across)} pixels of side-by-side patch boundary"
    ratio = np.median(across) / np.median(within)
    assert ratio <= ALLOWED, (f"{name}: the tone changes {np.median(across):.3f} across patch boundaries, "
                              f"{np.median(within):.3f} within a patch ({ratio:.2f}x, allowed {ALLOWED}x)")


def test_a_patch_shaded_apart_is_seen(long_hair):
    """The measure sees a seam: every other patch 15% darker, the rest 15% brighter."""
    brighter = np.where(long_hair.groom.patch % 2 == 0, 0.85, 1.15)[:, None, None]
    colors = StrandColors(np.clip(long_hair.colors.rgb * brighter, 0.0, 1.0), baked=True,
                          on_skin=long_hair.colors.on_skin)
    across, within = tone_changes(long_hair, long_hair.luminance(colors))
    assert len(across) >= ENOUGH
    assert np.median(across) / np.median(within) > ALLOWED
