"""The hairstyle file: TOML in, frozen dataclasses out, every value checked.

The format is documented key by key in docs/hairstyle.md. Every error names
the file and the key path (``patch[2].comb[0].teeth``, indices from 0) and says what to do.
"""

import math
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TypeVar, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.geometry.coons import CoonsPatch, PatchError
from tsvpov.geometry.lagrange import Curve, lebesgue_constant
from tsvpov.model.comb import Comb, repeated_paths, tooth_gaps
from tsvpov.model.particles import INITIAL_FORMS
from tsvpov.model.rooting import HAIRLINES
from tsvpov.model.shell import outward_fraction, Shell
from tsvpov.model.variation import Variation
from tsvpov.shade.fibre import FibreConstants, melanin_color
from tsvpov.shade.lights import Light
from tsvpov.shade.shading import SHADING_MODES, TONES, ShadingConstants
from tsvpov.shade.shadowmap import SHADOW_MODES
from tsvpov.style.guides import filled, GUIDE_FORMATS, GuideCurves, GuideError, LAYOUTS, pairs, read_guides
from tsvpov.util import tomlfile
from tsvpov.util.budget import check, control_point_cost, Limits
from tsvpov.util.constants import MAX_CELLS, MAX_HAIRS, MAX_SAMPLES_PER_PATCH, MAX_SEED
from tsvpov.util.errors import HairstyleError
from tsvpov.util.tomlfile import Table

DEFAULT_RESOLUTION = (20, 20, 10)  # §6: "20x20x10 for all the TSVs in our tests"
#: §4.2's Th, the optical thickness of one hair: Plate 2's look (4000 hairs, 20 a cell).
DEFAULT_TH = 0.0125
MAX_RESOLUTION = 1000
MAX_SAMPLES_PER_SEGMENT = 64
#: World units in metres, unless a hairstyle says otherwise (``meters_per_unit``).
DEFAULT_METERS_PER_UNIT = 0.1
#: The head's colour, unless ``render.head_color`` says otherwise.
DEFAULT_HEAD_COLOR = (0.80, 0.60, 0.50)

#: Patch names reach file formats and, later, POV-Ray identifiers: keep them plain.
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")
HEAD_FORMATS = (".obj", ".ply", ".stl", ".glb")
#: Where a patch's strands start: on its shell (the paper), or on the head's scalp.
ROOTS = ("surface", "scalp")
MAX_LIGHTS = 8
#: The dataclasses of shading constants that a table of numbers fills (:func:`_constants`).
_Constants = TypeVar("_Constants", ShadingConstants, FibreConstants)


@dataclass(frozen=True)
class StrandLook:
    """How strands look and how finely they are rebuilt.

    Attributes
    ----------
    root_radius, tip_radius : float
        Strand radius at the root and at the tip, world units; linear in between.
    color : (3,) tuple of float
        Base colour, linear RGB in ``[0, 1]``.
    samples_per_segment : int
        Reconstruction samples per particle interval (§4.1).
    initial : one of :data:`~tsvpov.model.particles.INITIAL_FORMS`
        How the initial strands are spread over the cross-section (§3).
    fixed_radius : bool
        Keep the radii when ``--hairs`` changes the hair count; otherwise they scale by
        ``sqrt(old / new)``, so the hair covers about as much either way.
    tip_color : (3,) tuple of float or None
        The colour the strands turn to towards their tips (None: no gradient).
    tip_start : float
        Where along the shell the turn to ``tip_color`` starts, in ``[0, 0.95]``; a
        smoothstep from there to the tip.
    push_out : bool
        Move strand samples that end up inside the head out of it
        (:func:`tsvpov.model.rooting.push_out`).
    """

    root_radius: float
    tip_radius: float
    color: tuple[float, float, float]
    samples_per_segment: int
    initial: str = "uniform"
    fixed_radius: bool = False
    tip_color: tuple[float, float, float] | None = None
    tip_start: float = 0.0
    push_out: bool = False


@dataclass(frozen=True)
class Patch:
    """One reference surface with its shell, hair count and comb passes.

    ``free_hairs`` more strands are free (§5): not combed, on the outermost layer at
    random s, without the TSV shadow, and simulated strand by strand in an animation with
    ``[dynamics]`` (:mod:`tsvpov.anim.dynamics`).

    ``root`` is "surface" (strands start on the shell, as in the paper) or "scalp" (they
    start on the head and grow into the shell over the first ``root_grow`` of their
    length, :mod:`tsvpov.model.rooting`); on the scalp, ``root_gap`` moves each root along
    its strand, away from the root curve, ``root_spread`` up to that much more (the roots
    spread over a band of scalp), and the first ``lie`` of each strand lies on the skin. ``hairline`` names the side edges that are hairlines (one of
    :data:`~tsvpov.model.rooting.HAIRLINES`): the roots thin out and the strands shorten
    over ``hairline_band`` of s towards them. ``tip_color`` is the colour its strands turn to
    towards the tips (the patch's own ``color`` for none). ``hug`` > 0 keeps the interior
    of the reference surface at least that far from the head (:mod:`tsvpov.model.hug`).
    """

    name: str
    shell: Shell
    hairs: int
    combs: tuple[Comb, ...]
    color: tuple[float, float, float]
    root: str = "surface"
    root_grow: float = 0.15
    tip_color: tuple[float, float, float] | None = None
    hug: float = 0.0
    free_hairs: int = 0
    lie: float = 0.0
    root_gap: float = 0.0
    root_spread: float = 0.0
    hairline: str = "none"
    hairline_band: float = 0.1

    @property
    def tips(self) -> tuple[float, float, float]:
        """The colour at the tips : (3,) tuple."""
        return self.color if self.tip_color is None else self.tip_color


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: ``location``, ``look_at`` (3,) and the horizontal ``angle`` (degrees)."""

    location: tuple[float, float, float]
    look_at: tuple[float, float, float]
    angle: float


@dataclass(frozen=True)
class RenderSettings:
    """How a hairstyle is rendered (the ``[render]`` table).

    Attributes
    ----------
    camera : Camera
    lights : tuple of Light
    shading : ShadingConstants
    background : (3,) tuple of float
    head : Path, "default" or None
        A mesh file, the bundled head, or no head.
    head_color : (3,) tuple of float
    model : one of :data:`~tsvpov.shade.shading.SHADING_MODES`
        The shading a render uses unless the command line says otherwise.
    shadow : one of :data:`~tsvpov.shade.shadowmap.SHADOW_MODES`
        Likewise, the shadow.
    hair_opacity : float
        With ``shadow = "lights"`` and Kajiya-Kay: the optical thickness of one hair
        crossed on the way to a light or the sky (the fibre model works each hair's out
        from its colour).
    fibre : FibreConstants
    tone : one of :data:`~tsvpov.shade.shading.TONES`
        How baked colours brighter than 1 are brought into range.
    """

    camera: Camera
    lights: tuple[Light, ...]
    shading: ShadingConstants
    background: tuple[float, float, float]
    head: Path | str | None
    head_color: tuple[float, float, float]
    model: str = "kajiya-kay"
    shadow: str = "tsv"
    hair_opacity: float = 0.05
    fibre: FibreConstants = FibreConstants()
    tone: str = "clip"


DEFAULT_LIGHTS = (
    Light((3.0, 4.0, 5.0), (1.0, 0.97, 0.92)),  # key light, front right, above
    Light((-4.0, 1.5, 2.0), (0.35, 0.38, 0.45)),  # cool fill from the left
)


@dataclass(frozen=True)
class Hairstyle:
    """A whole hairstyle, as read from a file.

    Attributes
    ----------
    source : str
        Where it was read from, for messages.
    seed : int
    center : (3,) tuple of float
        Centre of the head the hair grows on; normals should point away from it.
    resolution : (int, int, int)
        ``(L, M, N)``, shared by every patch's TSV.
    shadow_th, shadow_noise : float
        ``Th`` and the per-particle noise amplitude of §4.2.
    look : StrandLook
    patches : tuple of Patch
    render : RenderSettings
    variation : Variation
        How strands differ from each other (:mod:`tsvpov.model.variation`).
    meters_per_unit : float
        How many metres one world unit is, for exports that record it (USD); the bundled
        head is about 1.8 units across, a head 18 cm wide at the default 0.1.
    """

    source: str
    seed: int
    center: tuple[float, float, float]
    resolution: tuple[int, int, int]
    shadow_th: float
    shadow_noise: float
    look: StrandLook
    patches: tuple[Patch, ...]
    render: RenderSettings
    variation: Variation = Variation()
    meters_per_unit: float = DEFAULT_METERS_PER_UNIT

    @property
    def hairs(self) -> int:
        return sum(p.hairs for p in self.patches)

    def with_overrides(self, *, seed: int | None = None, hairs: int | None = None) -> "Hairstyle":
        """A copy with another seed and/or total hair count.

        A new total is shared among the patches in proportion to their own counts
        (largest remainders, at least one hair per patch).
        """
        out = self
        if seed is not None:
            out = replace(out, seed=seed)
        if hairs is not None:
            if hairs < len(self.patches):
                raise HairstyleError(
                    self.source, "", f"--hairs {hairs} is fewer than the {len(self.patches)} "
                    "patches of this hairstyle; every patch needs at least one hair."
                )
            counts = _share(hairs, [p.hairs for p in self.patches])
            out = replace(out, patches=tuple(replace(p, hairs=c) for p, c in zip(self.patches, counts)))
            if not self.look.fixed_radius:  # about the same coverage with more or fewer hairs
                k = math.sqrt(self.hairs / hairs)
                out = replace(out, look=replace(out.look, root_radius=out.look.root_radius * k,
                                                tip_radius=out.look.tip_radius * k))
            for i, p in enumerate(out.patches):
                _check_budget(out.source, f"patch[{i}]", p.hairs + p.free_hairs, out.resolution, out.look)
        return out


def _check_budget(source: str, key: str, hairs: int, resolution: Sequence[int], look: StrandLook) -> None:
    samples = hairs * ((resolution[1] - 1) * look.samples_per_segment + 1)
    if samples > MAX_SAMPLES_PER_PATCH:
        raise HairstyleError(
            source, key, f"{hairs} hairs of {samples // hairs} samples each make {samples:,} strand "
            f"samples, more than the {MAX_SAMPLES_PER_PATCH:,} one patch may have; use fewer hairs, "
            "a smaller t resolution or fewer strands.samples_per_segment."
        )


def _share(total: int, weights: ArrayLike, least: int = 1) -> list[int]:
    """``total`` shared in proportion to ``weights`` (largest remainders), ``least`` each at least."""
    weights = np.asarray(weights, dtype=np.float64)
    n = len(weights)
    exact = (total - least * n) * weights / weights.sum()
    base = np.floor(exact).astype(int)
    rest = total - least * n - base.sum()
    base[np.argsort(-(exact - base), kind="stable")[:rest]] += 1
    return [int(b) + least for b in base]


def load(path: str | os.PathLike[str], *, limits: Limits | None = None) -> Hairstyle:
    """Read and check a hairstyle file; raise :class:`HairstyleError` on any problem.

    ``limits`` (:class:`~tsvpov.util.budget.Limits`, default ones when None) bound the control
    points of its curves before any curve is fitted."""
    table, _ = tomlfile.read(path, kind="hairstyle")
    return _read_hairstyle(table, limits)


def loads(text: str, *, source: str = "<hairstyle>", limits: Limits | None = None) -> Hairstyle:
    """Parse and check hairstyle TOML text."""
    return _read_hairstyle(tomlfile.loads(text, source=source), limits)


def _written_control_points(top: Table) -> Iterator[tuple[str, int]]:
    """(key, count) of every boundary curve as the file writes it, read before any check:
    the count alone decides whether fitting them is affordable."""
    patches = top.data.get("patch")
    for i, p in enumerate(patches if isinstance(patches, list) else []):
        for c in ("u1", "u2", "v1", "v2"):
            value = p.get(c) if isinstance(p, dict) else None
            if isinstance(value, list):
                yield f"patch[{i}].{c}", len(value)


def _read_hairstyle(top: Table, limits: Limits | None = None) -> Hairstyle:

    check(top.source, [control_point_cost(_written_control_points(top))], limits or Limits())
    seed = top.number("seed", 0, lo=0, hi=MAX_SEED, integer=True)
    center = top.vector("center", (0.0, 0.0, 0.0), 3)
    resolution = top.vector("resolution", DEFAULT_RESOLUTION, 3, lo=1, hi=MAX_RESOLUTION, integer=True)
    if resolution[1] < 2:
        top.fail("resolution", f"M = {resolution[1]} particles per strand cannot make a curve; use M >= 2.")
    if math.prod(resolution) > MAX_CELLS:
        top.fail("resolution", f"{'x'.join(map(str, resolution))} is {math.prod(resolution):,} cells, more "
                               f"than the {MAX_CELLS:,} a TSV may have; use a coarser grid.")

    shadow = top.table("shadow")
    th = shadow.number("th", DEFAULT_TH, lo=0.0, hi=100.0)
    noise = shadow.number("noise", 0.05, lo=0.0, hi=100.0)
    shadow.done()

    strands = top.table("strands")
    look = StrandLook(
        root_radius=strands.number("root_radius", 0.002, lo=0.0, lo_open=True),
        tip_radius=strands.number("tip_radius", 0.0005, lo=0.0),
        color=_color(strands, (0.32, 0.2, 0.11)),
        samples_per_segment=strands.number(
            "samples_per_segment", 4, lo=1, hi=MAX_SAMPLES_PER_SEGMENT, integer=True
        ),
        initial=strands.choice("initial", "uniform", INITIAL_FORMS),
        fixed_radius=strands.boolean("fixed_radius", False),
        tip_color=(strands.vector("tip_color", tomlfile.MISSING, 3, lo=0.0, hi=1.0) if strands.given("tip_color")
                   else None),
        tip_start=strands.number("tip_start", 0.0, lo=0.0, hi=0.95),
        push_out=strands.boolean("push_out", False),
    )
    strands.done()
    variation = _read_variation(top.table("variation"))

    meters = top.number("meters_per_unit", DEFAULT_METERS_PER_UNIT, lo=0.0, lo_open=True, hi=1000.0)
    guide_files: dict[Path, GuideCurves] = {}  # each guide file read once
    made = [(i, p) for i, t in enumerate(top.tables("patch", required=True))
            for p in _read_patches(t, i, resolution, look, center, meters, guide_files)]
    patches = tuple(p for _, p in made)
    names = [p.name for p in patches]
    for k, name in enumerate(names):
        if name in names[:k]:
            i, j = made[k][0], made[names.index(name)][0]
            raise HairstyleError(top.source, f"patch[{i}].name",
                                 f"{name!r} is already the name of {'a patch made by ' if i == j else ''}patch[{j}]; "
                                 "names must differ.")
    render = _read_render(top.table("render"), center)
    top.done()
    return Hairstyle(top.source, seed, center, resolution, th, noise, look, patches, render, variation, meters)


def _read_variation(v: Table) -> Variation:
    """``[variation]``: how strands differ (see :mod:`tsvpov.model.variation`)."""
    cut = None
    if v.given("cut"):
        pts = v.points("cut", 2)
        if np.any((pts < 0.0) | (pts > 1.0)) or np.any(pts[:, 1] < 0.05):
            v.fail("cut", "each point is [s, t] with s in [0, 1] and t, how far along the shell the hair "
                          "reaches there, in [0.05, 1].")
        if np.unique(pts[:, 0]).size != len(pts):
            v.fail("cut", "give each s once.")
        cut = tuple(map(tuple, pts.tolist()))
    out = Variation(length=v.number("length", 0.0, lo=0.0, hi=0.9), cut=cut,
                    color=v.number("color", 0.0, lo=0.0, hi=1.0), hue=v.number("hue", 0.0, lo=0.0, hi=0.5),
                    frizz=v.number("frizz", 0.0, lo=0.0, hi=1.0), strays=v.number("strays", 0.0, lo=0.0, hi=1.0),
                    stray_reach=v.number("stray_reach", 0.1, lo=0.0, hi=10.0))
    v.done()
    return out


def _constants(t: Table, cls: type[_Constants], ranges: Mapping[str, tuple[float, float]]) -> _Constants:
    """A table of shading constants: each field of ``cls`` a number in its ``ranges``
    ``(lo, hi)``, the dataclass's own default when the file does not give it."""
    defaults = cls()
    out = cls(**{name: t.number(name, getattr(defaults, name), lo=lo, hi=hi) for name, (lo, hi) in ranges.items()})
    t.done()
    return out


def _color(t: Table, default: tuple[float, float, float]) -> tuple[float, float, float]:
    """``color``, or the colour of hair of ``melanin`` (eumelanin: blonde about 0.3,
    brown 1.3, black 8), not both."""
    if t.given("melanin"):
        if t.given("color"):
            t.fail("melanin", "gives the colour as melanin, and 'color' gives it too; keep one of them.")
        rgb = tuple(float(c) for c in melanin_color(t.number("melanin", lo=0.0, hi=50.0)))
        return cast("tuple[float, float, float]", rgb)  # melanin_color gives (3,) RGB
    return t.vector("color", default, 3, lo=0.0, hi=1.0)


def _read_render(r: Table, center: tuple[float, float, float]) -> RenderSettings:
    location = r.vector("camera_location", (0.0, 0.3, 4.6), 3)
    look_at = r.vector("camera_look_at", center, 3)
    if np.allclose(location, look_at):
        r.fail("camera_look_at", "is where the camera is; look at a point away from camera_location.")
    camera = Camera(location, look_at, r.number("camera_angle", 40.0, lo=0.0, hi=170.0, lo_open=True))
    lights = []
    for light in r.tables("light"):
        lights.append(Light(light.vector("position", tomlfile.MISSING, 3),
                            light.vector("color", (1.0, 1.0, 1.0), 3, lo=0.0, hi=100.0)))
        light.done()
    if len(lights) > MAX_LIGHTS:
        r.fail("light", f"has {len(lights)} lights; at most {MAX_LIGHTS} are allowed.")
    shading = _constants(r.table("shading"), ShadingConstants, {
        "ambient": (0.0, 10.0), "diffuse": (0.0, 10.0), "specular": (0.0, 10.0), "exponent": (1.0, 10_000.0)})
    fibre = _constants(r.table("fibre"), FibreConstants, {
        "ambient": (0.0, 10.0), "diffuse": (0.0, 10.0), "specular": (0.0, 100.0), "shift": (-30.0, 30.0),
        "roughness": (1.0, 45.0), "azimuthal": (0.05, 1.0), "ior": (1.0, 3.0), "shift_spread": (0.0, 30.0),
        "roughness_spread": (0.0, 2.0), "strength_spread": (0.0, 2.0), "lock": (0.001, 100.0)})
    settings = RenderSettings(
        camera=camera,
        lights=tuple(lights) or DEFAULT_LIGHTS,
        shading=shading,
        background=r.vector("background", (0.93, 0.93, 0.95), 3, lo=0.0, hi=1.0),
        head=_read_head(r),
        head_color=r.vector("head_color", DEFAULT_HEAD_COLOR, 3, lo=0.0, hi=1.0),
        model=r.choice("model", "kajiya-kay", SHADING_MODES),
        shadow=r.choice("shadow", "tsv", SHADOW_MODES),
        hair_opacity=r.number("hair_opacity", 0.05, lo=0.0, hi=100.0),
        fibre=fibre,
        tone=r.choice("tone", "clip", TONES),
    )
    r.done()
    return settings


def _read_head(r: Table) -> Path | str | None:
    """``head``: "default", "none", or a mesh file beside the hairstyle file."""
    value = r.file("head", "default", owner="hairstyle", noun="mesh file", suffixes=HEAD_FORMATS,
                   special=("default", "none"))
    return None if value == "none" else value


def _read_patches(t: Table, index: int, resolution: Sequence[int], look: StrandLook, center: Sequence[float],
                  meters_per_unit: float, guide_files: dict[Path, GuideCurves]) -> list[Patch]:
    """One ``[[patch]]`` table: the patch it draws, or the patches its guide curves make."""
    name = t.string("name", f"patch{index}", NAME_PATTERN,
                    "use a letter then up to 31 letters, digits or underscores")
    hairs = t.number("hairs", 1000, lo=1, hi=MAX_HAIRS, integer=True)
    guided = t.given("guides")
    thickness = (t.number("thickness", lo=0.0, lo_open=True) if not guided or t.given("thickness")
                 else None)  # a grid of guides may measure it
    flip = t.boolean("flip_normal", False)
    root = t.choice("root", "surface", ROOTS)
    root_grow = t.number("root_grow", 0.15, lo=0.01, hi=1.0)
    color = _color(t, look.color)
    tip_color = t.vector("tip_color", look.tip_color or color, 3, lo=0.0, hi=1.0)
    hug = t.number("hug", 0.0, lo=0.0, hi=10.0)
    lie = t.number("lie", 0.0, lo=0.0, hi=10.0)
    root_gap = t.number("root_gap", 0.0, lo=0.0, hi=1.0)
    root_spread = t.number("root_spread", 0.0, lo=0.0, hi=10.0)
    for key, value in (("lie", lie), ("root_gap", root_gap), ("root_spread", root_spread)):
        if value and root != "scalp":
            t.fail(key, 'lays the strands on the scalp, so it needs root = "scalp"; set that, or drop it.')
    if root_spread and not lie:
        t.fail("root_spread", "starts strands farther along their paths, which leave the scalp there; it needs lie "
                              "> 0 to lay them back on the skin: set lie (the bundled haircuts use 0.3), or drop "
                              "root_spread.")
    hairline = t.choice("hairline", "none", HAIRLINES)
    hairline_band = t.number("hairline_band", 0.1, lo=0.0, hi=0.5, lo_open=True)
    free_hairs = t.number("free_hairs", 0, lo=0, hi=MAX_HAIRS, integer=True)
    if guided:
        shells = _guided_shells(t, name, thickness, flip, center, meters_per_unit, guide_files)
    else:
        for key in ("curves", "layout", "guide_points"):
            if t.given(key):
                t.fail(key, "chooses how guide curves make patches; it needs guides = \"FILE\", or drop it.")
        curves = {k: t.points(k, 3) for k in ("u1", "u2", "v1", "v2")}
        try:
            surface = CoonsPatch.from_points(**curves)
        except PatchError as e:
            key = f"{t.path}." + e.key.replace("/", " and ") if e.key else t.path
            raise HairstyleError(t.source, key, str(e)) from None
        assert thickness is not None  # required without guides
        shells = [(name, Shell(surface, thickness, flip), 1.0)]
    if len(shells) > hairs:
        t.fail("hairs", f"is {hairs}, fewer than the {len(shells)} patches its guides make; each needs a hair.")
    weights = [w for _, _, w in shells]
    counts, free = _share(hairs, weights), _share(free_hairs, weights, least=0)
    for n, f in zip(counts, free):
        _check_budget(t.source, t.key("hairs"), n + f, resolution, look)
    combs = tuple(_read_comb(c) for c in t.tables("comb"))
    t.done()
    return [Patch(made, shell, n, combs, color, root, root_grow,
                  tip_color=None if tip_color == color else tip_color, hug=hug, free_hairs=f, lie=lie,
                  root_gap=root_gap, root_spread=root_spread, hairline=hairline, hairline_band=hairline_band)
            for (made, shell, _), n, f in zip(shells, counts, free)]


def _guided_shells(t: Table, name: str, thickness: float | None, flip: bool, center: Sequence[float],
                   meters_per_unit: float, guide_files: dict[Path, GuideCurves]) -> list[tuple[str, Shell, float]]:
    """The shells a patch's guide curves make (``guides``, ``curves``, ``layout``,
    ``guide_points``; :mod:`tsvpov.style.guides`) : list of (name, Shell, weight)."""
    for key in ("u1", "u2", "v1", "v2"):
        if t.given(key):
            t.fail(key, "is drawn by the guides this patch names; give either the guides or the four curves.")
    if flip:
        t.fail("flip_normal", "is chosen from the guides: the shell grows away from the hairstyle's center. Drop it.")
    path = t.file("guides", owner="hairstyle", noun="guide file", suffixes=GUIDE_FORMATS)
    assert isinstance(path, Path)  # no special values
    layout = t.choice("layout", tomlfile.MISSING, LAYOUTS)
    points = t.number("guide_points", 11, lo=3, hi=64, integer=True)
    if layout != "grid" and thickness is None:
        t.fail("thickness", f'is required: give the shell\'s thickness T in world units (a {layout} of guides '
                            'draws only its reference surface; layout = "grid" measures it).')
    which = t.raw("curves", None, "")
    if which is not None and not isinstance(which, str) and not (
            isinstance(which, list) and which and all(isinstance(i, int) and not isinstance(i, bool) for i in which)):
        t.fail("curves", f"must be a group of the guide file (a USD prim's name or path, an OBJ group) or a list of "
                         f"curve numbers from 0, not {tomlfile.describe(which)}.")
    try:
        if path not in guide_files:
            guide_files[path] = read_guides(path, meters_per_unit=meters_per_unit)
        guides = guide_files[path]
    except GuideError as e:
        t.fail("guides", str(e))
    try:
        chosen = guides.select(which)
    except GuideError as e:
        t.fail("curves", str(e))
    try:
        c = np.asarray(center, dtype=np.float64)
        if layout == "grid":
            boundaries = [filled(guides.resampled(chosen, max(64, 4 * points)), c, thickness, points)]
        else:
            boundaries = pairs(guides.resampled(chosen, points), c, closed=layout == "ring")
    except GuideError as e:
        t.fail("curves" if which is not None else "guides", f"{path.name}: {e}")
    if len(boundaries) > 1 and len(f"{name}_{len(boundaries)}") > 32:
        t.fail("name", f"{name!r} is too long for the {len(boundaries)} patches its guides make ({name}_1 …); "
                       f"use at most {31 - len(str(len(boundaries)))} characters.")
    out = []
    for k, b in enumerate(boundaries, 1):
        if layout == "grid":
            what = f"the grid of {len(chosen)} guides"
        else:
            what = (f"the patch between {guides.describe(int(chosen[b.guides[0]]))} and "
                    f"{guides.describe(int(chosen[b.guides[1]]))}")
        try:
            surface = CoonsPatch.from_points(b.u1, b.u2, b.v1, b.v2)
        except PatchError as e:
            # the patch error's own advice is about control points, which guides do not have
            problem = str(e).split(". ", 1)[0]
            advice = ("split the grid into narrower groups (curves = a list of numbers), or use fewer guide_points"
                      if layout == "grid" else "move or drop one of these guides")
            t.fail("guides", f"{what} of {path.name} cannot be a patch: {problem}. To mend it, {advice}.")
        T = thickness if thickness is not None else b.thickness
        assert T is not None  # a grid measures it when it is not given
        if outward_fraction(Shell(surface, T), center) < 0.5:  # s the other way: ds × dt out of the head
            surface = CoonsPatch.from_points(b.u1[::-1], b.u2[::-1], b.v2, b.v1)
        shell = Shell(surface, T)
        out.append((name if len(boundaries) == 1 else f"{name}_{k}", shell, b.weight))
    return out


def _read_comb(c: Table) -> Comb:
    c.used.update({"teeth", "path", "paths", "s_range"})  # list them all as known keys
    z0 = c.number("z0", lo=0.0, hi=1.0, lo_open=True)
    z1 = c.number("z1", lo=0.0, hi=1.0, lo_open=True)
    depth = c.number("depth", 0.5, lo=0.0, hi=1.0, lo_open=True)
    variation = c.number("variation", 0.0, lo=0.0, hi=1.0)

    if "paths" in c.data and ("path" in c.data or "s_range" in c.data):
        c.fail("paths", "give either 'paths' (one path per tooth) or 'path' with 's_range' "
                        "(one path repeated across s), not both.")
    if "paths" in c.data:
        raw = c.raw("paths", tomlfile.MISSING, "")
        if not isinstance(raw, list) or not raw:
            c.fail("paths", f"must be a list of tooth paths, each a list of [s, t] points, not {tomlfile.describe(raw)}.")
        items = tomlfile.Table.of_list(c.source, c.key("paths"), raw)
        paths = []
        for i in range(len(raw)):
            pts = items.points(i, 2)
            if np.any((pts < 0.0) | (pts > 1.0)):
                items.fail(i, "s and t of a tooth path must lie in [0, 1].")
            paths.append(_tooth_path(items, i, pts))
        paths.sort(key=lambda p: float(np.mean(p.points)))
        teeth = c.number("teeth", len(paths), lo=1, integer=True)
        if teeth != len(paths):
            c.fail("teeth", f"is {teeth} but 'paths' lists {len(paths)} teeth; drop 'teeth' or make them agree.")
    else:
        teeth = c.number("teeth", lo=1, hi=10_000, integer=True)
        template = c.points("path", 2, [[0.0, 0.0], [0.0, 1.0]])
        offsets, knots = template[:, 0], template[:, 1]
        if np.any(np.abs(offsets) > 1.0) or np.any((knots < 0.0) | (knots > 1.0)):
            c.fail("path", "offsets in s must lie in [-1, 1] and t in [0, 1].")
        _tooth_path(c, "path", template)
        s_range = c.vector("s_range", (0.0, 1.0), 2, lo=0.0, hi=1.0)
        if s_range[0] >= s_range[1]:
            c.fail("s_range", f"must be [a, b] with a < b, got {list(s_range)}.")
        paths = list(repeated_paths(knots, offsets, teeth, s_range))

    span = (max(p.knots[0] for p in paths), min(p.knots[-1] for p in paths))
    if span[0] >= span[1]:
        c.fail("paths", "the tooth paths share no common range of t; make them overlap in t.")
    t_range = c.vector("t_range", span, 2, lo=0.0, hi=1.0)
    if t_range[0] >= t_range[1]:
        c.fail("t_range", f"must be [t0, t1] with t0 < t1, got {list(t_range)}.")
    if t_range[0] < span[0] or t_range[1] > span[1]:
        c.fail("t_range", f"the stroke {list(t_range)} reaches beyond the tooth paths, which cover "
                          f"t in [{span[0]:g}, {span[1]:g}]; extend the paths or shorten the stroke.")

    # §6: "the width of each tooth was scaled accordingly so that neighbouring teeth do not
    # interfere" (docs/paper-notes.md, note 15). Each tooth reaches max(Z0, Z1)/2 either side of its path. The random
    # variation moves each control point by up to `variation`, which moves the path by up
    # to `variation` times the interpolant's Lebesgue constant.
    gap, k = tooth_gaps(paths, t_range)
    shift = variation * max(lebesgue_constant(np.array(k)) for k in {tuple(p.knots) for p in paths})
    need = max(z0, z1) + 2.0 * shift
    if gap < need:
        c.fail("teeth", f"teeth {k} and {k + 1} overlap: their paths come within {gap:.4g} in s, but "
                        f"each tooth is max(z0, z1) = {max(z0, z1):g} wide and the variation can move "
                        f"each path by up to {shift:.4g}, so they need {need:.4g}. Use fewer or "
                        "narrower teeth, or less variation.")
    c.done()
    return Comb(tuple(paths), z0, z1, depth, t_range, variation)


def _tooth_path(table: Table, name: str | int, pts: NDArray[np.float64]) -> Curve:
    """A tooth path ``s = C(t)`` through ``[s, t]`` control points."""
    if np.any(np.diff(pts[:, 1]) <= 0.0):
        table.fail(name, "the t values of a tooth path must increase strictly from point to point "
                         "(a tooth path is s as a function of t).")
    return Curve(pts[:, 1].copy(), pts[:, :1].copy())
