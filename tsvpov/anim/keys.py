"""§5 and Plate 3, the animation file: hairstyles at key frames, and poses over time.

An animation file (TOML) names hairstyles at key frames, each with an easing towards the
next, and optionally poses: rotations, translations and control-point offsets of the
boundary curves keyframed over time (a head turn, a sway), and ``[dynamics]`` for free
hair. :func:`load_animation` reads and checks it, and every hairstyle it names, into an
:class:`Animation`; :mod:`tsvpov.anim.interpolate` turns that into frames.
"""

import hashlib
import os
from dataclasses import dataclass

import numpy as np

from tsvpov.anim.dynamics import MAX_FREE_POINTS, MAX_ITERATIONS, MAX_SUBSTEPS, Dynamics
from tsvpov.model.hug import LiftedSurface
from tsvpov.style.hairstyle import Hairstyle, load
from tsvpov.util import tomlfile
from tsvpov.util.budget import Cost, Limits, check
from tsvpov.util.constants import MAX_SEED
from tsvpov.util.errors import HairstyleError

EASINGS = {
    "linear": lambda x: x,
    "smooth": lambda x: x * x * (3.0 - 2.0 * x),
    "ease-in": lambda x: x * x,
    "ease-out": lambda x: 1.0 - (1.0 - x) ** 2,
}
CURVES = ("u1", "u2", "v1", "v2")
MAX_FRAME = 100_000


@dataclass(frozen=True)
class Key:
    frame: int
    hairstyle: Hairstyle
    easing: str
    text: str  # the hairstyle file's text, for the manifest


@dataclass(frozen=True)
class PoseKey:
    """A keyframed deformation of every patch: rotation (degrees about x, y, z, around the
    hairstyle's ``center``), translation, and per-patch offsets of boundary-curve control points."""

    frame: int
    rotate: tuple[float, float, float]
    translate: tuple[float, float, float]
    offsets: dict[str, dict[str, np.ndarray]]  # {patch name: {curve: (m, 3) array}}
    easing: str


@dataclass(frozen=True)
class Animation:
    source: str
    text: str
    seed: int
    fps: float
    keys: tuple[Key, ...]
    poses: tuple[PoseKey, ...]
    dynamics: Dynamics | None = None  # None: the curves follow their keys and poses exactly

    @property
    def first(self) -> int:
        """The first frame: the earliest key or pose."""
        return min([self.keys[0].frame] + [p.frame for p in self.poses])

    @property
    def last(self) -> int:
        """The last frame: the latest key or pose."""
        return max([self.keys[-1].frame] + [p.frame for p in self.poses])

    def digest(self) -> str:
        """A hash of everything in the animation's files, and of the patches' curves (which a
        hairstyle may read from a guide file it names)."""
        h = hashlib.sha256(self.text.encode())
        for k in self.keys:
            h.update(k.text.encode())
            for patch in k.hairstyle.patches:
                surface = patch.shell.surface
                while isinstance(surface, LiftedSurface):  # the Coons patch it was lifted from
                    surface = surface.base
                for curve in (surface.u1, surface.u2, surface.v1, surface.v2):
                    h.update(np.ascontiguousarray(curve.points, dtype=np.float64).tobytes())
                h.update(repr((patch.shell.thickness, patch.shell.flip)).encode())
        return h.hexdigest()


def load_animation(path: str | os.PathLike[str], *, limits: Limits | None = None) -> Animation:
    """Read and check an animation file and the hairstyles it names : Animation.

    ``limits`` (:class:`~tsvpov.util.budget.Limits`, default ones when None) bound the number of
    keys before any key's hairstyle is read.
    """
    table, text = tomlfile.read(path, kind="animation")
    keys = table.data.get("key")
    if isinstance(keys, list):
        check(table.source, [Cost("keys", len(keys), "key")], limits or Limits())
    return _read_animation(table, text, limits)


def _read_animation(top, text, limits=None):
    seed = top.number("seed", 0, lo=0, hi=MAX_SEED, integer=True)
    fps = top.number("fps", 24.0, lo=0.0, hi=1000.0, lo_open=True)
    keys = []
    for k in top.tables("key", required=True):
        frame = k.number("frame", lo=1, hi=MAX_FRAME, integer=True)
        easing = k.choice("easing", "linear", tuple(EASINGS))
        path = k.file("hairstyle", owner="animation", noun="hairstyle file")
        style = load(path, limits=limits)
        keys.append(Key(frame, style, easing, path.read_text(encoding="utf-8")))
        k.done()
    _increasing(top, "key", [k.frame for k in keys])
    first = keys[0].hairstyle
    for k in keys[1:]:
        _compatible(first, k.hairstyle)
    poses = []
    for p in top.tables("pose"):
        frame = p.number("frame", lo=1, hi=MAX_FRAME, integer=True)
        rotate = p.vector("rotate", (0.0, 0.0, 0.0), 3, lo=-3600.0, hi=3600.0)
        translate = p.vector("translate", (0.0, 0.0, 0.0), 3)
        offsets = {}
        curves = p.table("curves")
        names = {q.name: q for q in first.patches}
        for name in curves.data:
            patch = names.get(name)
            if patch is None:
                curves.fail(name, f"is not a patch of {first.source}; its patches are {', '.join(names)}.")
            t = curves.table(name)
            offsets[name] = {}
            for c in CURVES:
                if c in t.data:
                    count = len(getattr(patch.shell.surface, c).points)
                    pts = t.points(c, 3, min_count=count)
                    if len(pts) != count:
                        t.fail(c, f"has {len(pts)} offsets; curve {c} of patch {name} has {count} control points.")
                    offsets[name][c] = pts
            t.done()
        poses.append(PoseKey(frame, rotate, translate, offsets, p.choice("easing", "linear", tuple(EASINGS))))
        p.done()
    _increasing(top, "pose", [p.frame for p in poses])
    dynamics = _read_dynamics(top.table("dynamics")) if "dynamics" in top.data else None
    top.done()
    return Animation(top.source, text, seed, fps, tuple(keys), tuple(poses), dynamics)


def _read_dynamics(t):
    """The ``[dynamics]`` table (:class:`~tsvpov.anim.dynamics.Dynamics`; defaults there)."""
    d = Dynamics()
    out = Dynamics(
        gravity=t.vector("gravity", d.gravity, 3, lo=-1000.0, hi=1000.0),
        damping=t.number("damping", d.damping, lo=0.0, hi=1000.0),
        stiffness=t.number("stiffness", d.stiffness, lo=0.0, hi=1e5),
        free_stiffness=t.number("free_stiffness", d.free_stiffness, lo=0.0, hi=1e5),
        free_points=t.number("free_points", d.free_points, lo=2, hi=MAX_FREE_POINTS, integer=True),
        stretch=t.number("stretch", d.stretch, lo=0.0, hi=1.0),
        bend=t.number("bend", d.bend, lo=0.0, hi=1.0),
        substeps=t.number("substeps", d.substeps, lo=1, hi=MAX_SUBSTEPS, integer=True),
        iterations=t.number("iterations", d.iterations, lo=1, hi=MAX_ITERATIONS, integer=True),
        clearance=t.number("clearance", d.clearance, lo=0.0, hi=10.0),
    )
    t.done()
    return out


def _increasing(top, name, frames):
    for i in range(1, len(frames)):
        if frames[i] <= frames[i - 1]:
            raise HairstyleError(top.source, f"{name}[{i}].frame", f"is {frames[i]}, not after the previous "
                                 f"{name}'s frame {frames[i - 1]}; list them in increasing frame order.")


def _compatible(a, b):
    """A morph matches patches by order and strands by index: refuse what does not match."""
    def fail(message):
        raise HairstyleError(b.source, "", f"cannot be morphed with {a.source}: {message}")

    if len(a.patches) != len(b.patches):
        fail(f"it has {len(b.patches)} patches and {a.source} has {len(a.patches)}.")
    if a.resolution != b.resolution:
        fail(f"its resolution {list(b.resolution)} differs from {list(a.resolution)}.")
    if a.look.samples_per_segment != b.look.samples_per_segment:
        fail("strands.samples_per_segment differs.")
    if len(a.render.lights) != len(b.render.lights):
        fail(f"it has {len(b.render.lights)} lights and {a.source} has {len(a.render.lights)}.")
    for i, (p, q) in enumerate(zip(a.patches, b.patches)):
        if p.name != q.name:
            fail(f"patch[{i}] is {q.name!r} here and {p.name!r} there; list the same patches in the same order.")
        if p.hairs != q.hairs:
            fail(f"patch {q.name!r} has {q.hairs} hairs here and {p.hairs} there; strands are matched by "
                 "index, so the counts must be equal.")
        if p.free_hairs != q.free_hairs:
            fail(f"patch {q.name!r} has {q.free_hairs} free hairs here and {p.free_hairs} there.")
        if p.shell.flip != q.shell.flip:
            fail(f"patch {q.name!r} flips its normal in one file only.")
        for c in CURVES:
            m, n = len(getattr(p.shell.surface, c).points), len(getattr(q.shell.surface, c).points)
            if m != n:
                fail(f"curve {c} of patch {q.name!r} has {n} control points here and {m} there.")
