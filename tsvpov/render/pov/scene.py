"""Emit a hairstyle as POV-Ray scene files.

A render directory holds ``scene.pov`` — the template behind a short header that names the
three generated includes by absolute path, ``TSV_SetupFile``, ``TSV_HeadFile`` and
``TSV_HairFile``, so that ``povray DIR/scene.pov`` works from any folder — and the includes:

``tsv_setup.inc``
    ``TSV_Camera``, ``TSV_CameraLocation``, ``TSV_Background``, ``TSV_LightCount``,
    ``TSV_LightPosition[i]``, ``TSV_LightColor[i]``, ``TSV_KajiyaKay``, ``TSV_HasHead``,
    ``TSV_HeadColor``, ``TSV_HairColor``. The camera takes a sub-pixel shift from
    ``TSV_ShiftX``/``TSV_ShiftY`` (``Declare=`` on the command line; 0 when not given) for the
    accumulation-buffer antialiasing of §4.3.
``tsv_head.inc``
    ``TSV_HeadMesh``, a ``mesh2`` (only when the scene has a head).
``tsv_hair.inc``
    The strands themselves, placed where it is included, written by :mod:`.hair`: each
    strand a union of short ``sphere_sweep`` objects sharing one texture whose colour
    varies along the strand, so that the shadow and shading vary along it as they do per
    particle in the paper.

The writer only writes numbers it is given: the colours come from the shading stage
(:func:`tsvpov.shade.shading.shade`), the camera and lights from the :class:`Setup`. Nothing of a
hairstyle file is copied into the scene language.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from tsvpov.geometry.head import Mesh
from tsvpov.util.constants import CAMERA_VERTICAL
from tsvpov.util.errors import TsvpovError
from tsvpov.render.pov.hair import STRAND_FORMS, write_hair, write_strands
from tsvpov.render.pov.template import Template
from tsvpov.render.pov.visibility import visible_samples

if TYPE_CHECKING:  # the scene writer takes what the model, shading and hairstyle hand on
    from tsvpov.model.build import Groom
    from tsvpov.shade.lights import Light
    from tsvpov.shade.shading import StrandColors
    from tsvpov.shade.skin import SkinShadow
    from tsvpov.style.hairstyle import Camera

SETUP, HEAD, HAIR, SCENE = "tsv_setup.inc", "tsv_head.inc", "tsv_hair.inc", "scene.pov"
_SAFE_PATH = re.compile(r'[^"\\\x00-\x1f\x7f]+')
#: Rows formatted per write: bounded memory, few calls.
_ROWS_PER_WRITE = 8192


@dataclass(frozen=True)
class Overlay:
    """Geometry drawn with the hair, for figures: ``surfaces`` are (Mesh, rgb) pairs lit by
    POV-Ray; ``curves`` are ((n, K, 3) points, radius, rgb) drawn as self-lit tubes."""

    surfaces: tuple[tuple[Mesh, tuple[float, float, float]], ...] = ()
    curves: tuple[tuple[np.ndarray, float, tuple[float, float, float]], ...] = ()


@dataclass(frozen=True)
class View:
    """The image a scene is framed for."""

    width: int
    height: int


@dataclass(frozen=True)
class Setup:
    """What ``tsv_setup.inc`` declares besides the camera's framing.

    Attributes
    ----------
    camera : Camera
        Its ``location``, ``look_at`` (3,) and ``angle`` (degrees, horizontal).
    lights : tuple of Light
        Their ``position`` and ``color`` (3,).
    background, head_color : (3,) linear RGB
    """

    camera: Camera
    lights: tuple[Light, ...]
    background: tuple[float, float, float]
    head_color: tuple[float, float, float]


def camera_vectors(camera: Camera, view: View) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """POV-Ray ``location``, ``direction``, ``right`` and ``up`` for a right-handed world.

    Given explicitly (no ``look_at``), so that the image is not mirrored by POV-Ray's
    left-handed default and the accumulation shift can be added to ``direction``.
    """
    location = np.asarray(camera.location, dtype=np.float64)
    forward = np.asarray(camera.look_at, dtype=np.float64) - location
    forward /= np.linalg.norm(forward)
    world_up = np.array([0.0, 1.0, 0.0]) if abs(forward[1]) < CAMERA_VERTICAL else np.array([0.0, 0.0, -1.0])
    right = np.cross(forward, world_up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    aspect = view.width / view.height
    direction = forward * (0.5 * aspect / np.tan(np.radians(camera.angle) / 2))
    return location, direction, right * aspect, up


def write_scene(directory: str | os.PathLike[str], groom: Groom, colors: StrandColors, setup: Setup, *,
                template: Template, view: View, strands: str = "segments", head: Mesh | None = None,
                folder: str | os.PathLike[str] | None = None, overlay: Overlay | None = None, simplify: float = 0.0,
                cull: bool = False, shown: np.ndarray | None = None, reach: np.ndarray | None = None) -> Path:
    """Write ``scene.pov`` and its includes into ``directory`` (which must exist).

    Parameters
    ----------
    groom : Groom
        Its ``points``, ``radius`` and base ``color`` are written.
    colors : StrandColors
        From the shading stage: ``rgb`` (n, K, 3) and whether the light is baked in.
    setup : Setup
    template : Template
        Written as ``scene.pov`` behind a header naming the includes.
    view : View
    strands : one of :data:`STRAND_FORMS`
    head : Mesh or None
    folder : Path or None
        Where the files will live when rendered, if not ``directory`` (they are written to a
        staging folder and moved there): the paths in ``scene.pov`` name it.
    overlay : Overlay or None
        Extra geometry, appended to the hair include.
    simplify : float
        With ``segments`` and ``pieces``: samples within this many pixels (as the camera
        sees them) of the straight line between their neighbours are left out, and colours
        close to the blend of their neighbours' (:mod:`.hair`); 0 keeps every sample.
    cull : bool
        With baked shading, a head, ``segments`` or ``pieces``, and a template that does not
        keep hidden hair: leave out the hair the head hides from the camera
        (:mod:`.visibility`).
    shown : (n, K) bool or None
        The samples ``cull`` leaves, when they are already known (:func:`seen_samples`).
    reach : (n, K − 1) bool or None
        With ``segments`` or ``pieces``: write only the sweeps over these segments, and
        their textures, as the whole image writes them: one tile's share of the hair
        (:mod:`tsvpov.render.tiles`, :func:`~.hair.write_hair`).
    """
    directory = Path(directory)
    if strands not in STRAND_FORMS:
        raise ValueError(f"strands must be one of {STRAND_FORMS}, not {strands!r}")
    if colors.rgb.shape != groom.points.shape:
        raise ValueError(f"colors.rgb has shape {colors.rgb.shape}; the strands' points have {groom.points.shape}")
    write_scene_file(directory, template, folder or directory)
    # the hair's shadow on the head from the light maps, where the template lays it on
    skin = colors.on_skin if head is not None and template.shadows_skin else None
    write_setup(directory / SETUP, groom, setup, view, baked=colors.baked, has_head=head is not None,
                hair_shadow=skin is not None)
    if head is not None:
        write_head(directory / HEAD, head, skin=skin)
    else:
        (directory / HEAD).write_text("// no head in this scene\n")
    every = (groom.points.shape[1] - 1) // max(1, groom.stu.shape[1] - 1)  # samples per particle interval
    tolerance = sample_tolerance(groom.points, setup.camera, view, simplify) if strands != "smooth" else None
    if cull and shown is None:
        shown = seen_samples(groom, colors, setup, view, template=template, head=head, strands=strands)
    write_hair(directory / HAIR, groom.points, groom.radii(), colors.rgb, baked=colors.baked, strands=strands,
               every=max(1, every), tolerance=tolerance, shown=shown, reach=None if strands == "smooth" else reach,
               shadow=skin is None)
    if overlay is not None:
        write_overlay(directory / HAIR, overlay)
    return directory / SCENE


def sample_tolerance(points: np.ndarray, camera: Camera, view: View, simplify: float) -> np.ndarray | None:
    """``simplify`` pixels in world units at each sample of ``points`` (n, K, 3), as the
    camera sees them : (n, K) float64, or None for ``simplify`` 0 (every sample written)."""
    if simplify <= 0.0:
        return None
    # the width of a pixel where each sample is: 2 d tan(angle / 2) / width
    d = np.linalg.norm(points - np.asarray(camera.location, dtype=np.float64), axis=-1)
    return simplify * 2.0 * d * np.tan(np.radians(camera.angle) / 2.0) / view.width


def seen_samples(groom: Groom, colors: StrandColors, setup: Setup, view: View, *, template: Template,
                 head: Mesh | None, strands: str) -> np.ndarray | None:
    """The samples the camera may see past the head, to write (:mod:`.visibility`) : (n, K)
    bool, or None where every sample is to be written (shading POV-Ray lights, no head,
    ``smooth`` strands, or a template that keeps the hidden hair)."""
    if not colors.baked or head is None or strands == "smooth" or template.keeps_hidden_hair:
        return None
    # hair that casts no shadow in POV-Ray need not be kept for the head's sake
    shadowless = colors.on_skin is not None and template.shadows_skin
    return visible_samples(groom.points, groom.radius, camera_vectors(setup.camera, view), view, head,
                           () if shadowless else setup.lights)


def write_overlay(path: str | os.PathLike[str], overlay: Overlay) -> None:
    """Append ``overlay``'s surfaces and curves to the include at ``path``."""
    with open(path, "a") as f:
        for mesh, rgb in overlay.surfaces:
            f.write("object { ")
            _mesh2(f, mesh)
            f.write(f"  texture {{ pigment {{ rgb {_vec(rgb)} }} "
                    "finish { ambient 0.15 diffuse 0.75 specular 0.2 roughness 0.05 } } }\n")
        if overlay.curves:
            f.write("#declare TSV_OverlayFinish = finish { ambient 0 diffuse 0 emission 1 }\n")
    with open(path, "ab") as f:
        for points, radius, rgb in overlay.curves:
            n, K, _ = points.shape
            colors = np.broadcast_to(np.asarray(rgb, dtype=np.float64), (n, K, 3))
            write_strands(f, points, np.full(K, radius), colors, finish="TSV_OverlayFinish")


def scene_path(directory: str | os.PathLike[str]) -> str:
    """The absolute path of a scene folder, as it is written into the scene : str."""
    folder = str(Path(directory).resolve())
    if not _SAFE_PATH.fullmatch(folder):
        raise TsvpovError(f"{folder}: a scene folder's path may not contain quotes, backslashes or "
                          "control characters (it is written into the POV-Ray scene); choose another.")
    return folder


def scene_header(directory: str | os.PathLike[str]) -> list[str]:
    """The lines put before the template in ``scene.pov``."""
    folder = scene_path(directory)
    return [
        "// Generated by tsvpov: the includes of this render, then the template.",
        "#version 3.7;",
        f'#declare TSV_Folder = "{folder}";',
        f'#declare TSV_SetupFile = "{folder}/{SETUP}";',
        f'#declare TSV_HeadFile = "{folder}/{HEAD}";',
        f'#declare TSV_HairFile = "{folder}/{HAIR}";',
    ]


#: Lines of scene.pov before the template's first line, to map POV-Ray's line numbers back.
HEADER_LINES = len(scene_header("/"))


def write_scene_file(directory: str | os.PathLike[str], template: Template, folder: str | os.PathLike[str]) -> None:
    Path(directory, SCENE).write_text("\n".join(scene_header(folder)) + "\n" + template.text)


def write_setup(path: str | os.PathLike[str], groom: Groom, setup: Setup, view: View, *, baked: bool,
                has_head: bool, hair_shadow: bool = False) -> None:
    """``tsv_setup.inc``: the camera, lights and colours (see the module docstring).

    The camera vectors are written to full precision, so that POV-Ray finds them
    perpendicular. The accumulation buffer's sub-pixel shift of the image plane is made
    by turning the camera through the angle that moves the image centre by the shift: it
    keeps the vectors perpendicular (a shifted ``direction`` would not be), and differs
    from a true shift by a few hundredths of a pixel at the image's edge.
    """
    loc, direction, right, up = camera_vectors(setup.camera, view)
    lights = setup.lights
    hair_color = groom.color.mean(axis=0) if groom.n_strands else np.zeros(3)
    d, r, u = (float(np.linalg.norm(v)) for v in (direction, right, up))
    lines = [
        "// Generated by tsvpov: the camera, lights and colours of this render.",
        "// Edit the template (scene.pov), not this file.",
        "#ifndef (TSV_ShiftX) #declare TSV_ShiftX = 0; #end",
        "#ifndef (TSV_ShiftY) #declare TSV_ShiftY = 0; #end",
        f"#local TSV_D = {_exact(direction / d)}; #local TSV_R = {_exact(right / r)}; #local TSV_U = {_exact(up / u)};",
        f"#local TSV_A = atan2(TSV_ShiftX * {r / view.width!r}, {d!r});",
        f"#local TSV_B = atan2(TSV_ShiftY * {u / view.height!r}, {d!r});",
        "#local TSV_D1 = cos(TSV_A) * TSV_D + sin(TSV_A) * TSV_R;",
        "#declare TSV_Camera = camera { perspective",
        f"  location {_exact(loc)}",
        f"  right {r!r} * (cos(TSV_A) * TSV_R - sin(TSV_A) * TSV_D)",
        f"  up {u!r} * (cos(TSV_B) * TSV_U + sin(TSV_B) * TSV_D1)",
        f"  direction {d!r} * (cos(TSV_B) * TSV_D1 - sin(TSV_B) * TSV_U)",
        "}",
        f"#declare TSV_CameraLocation = {_exact(loc)};",
        f"#declare TSV_ImageWidth = {int(view.width)}; #declare TSV_ImageHeight = {int(view.height)};",
        f"#declare TSV_Background = rgb {_vec(setup.background)};",
        f"#declare TSV_LightCount = {len(lights)};",
        f"#declare TSV_LightPosition = array[{len(lights)}] {{ {', '.join(_vec(l.position) for l in lights)} }};",
        f"#declare TSV_LightColor = array[{len(lights)}] {{ {', '.join('rgb ' + _vec(l.color) for l in lights)} }};",
        f"#declare TSV_KajiyaKay = {'true' if baked else 'false'};",
        f"#declare TSV_HasHead = {'true' if has_head else 'false'};",
        f"#declare TSV_HasHairShadow = {'true' if hair_shadow else 'false'};",
        f"#declare TSV_HeadColor = rgb {_vec(setup.head_color)};",
        f"#declare TSV_HairColor = rgb {_vec(hair_color)};",
    ]
    Path(path).write_text("\n".join(lines) + "\n")


def framed_view(directory: str | os.PathLike[str]) -> View | None:
    """The :class:`View` a scene folder was written for, read back from its setup include
    (None when it does not say).

    Read as it comes (``trace`` reads it from its own copy of a scene folder), at most its
    first megabyte; a number of more than 12 digits reads as 10¹², for the caller to refuse.
    """
    try:
        with open(Path(directory) / SETUP, "rb") as f:
            text = f.read(2**20).decode("utf-8", "replace")
    except OSError:
        return None
    m = re.search(r"#declare TSV_ImageWidth = (\d+); #declare TSV_ImageHeight = (\d+);", text)
    return View(*(int(g) if len(g) <= 12 else 10**12 for g in m.groups())) if m else None


#: POV-Ray's tokens, as its "Parsing NK tokens" counts them: each word, number and string,
#: and each other character but white space (a minus sign is one); comments are skipped.
#: On the bundled scenes this count of the includes matches POV-Ray 3.7's own.
_TOKEN = re.compile(rb'//[^\n]*|/\*.*?\*/|"[^"\n]*"|#?[A-Za-z_]\w*|(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|\S', re.S)
#: Bytes read of each file to estimate its tokens, in :data:`TOKEN_PIECES` pieces spread
#: over it: the generated includes repeat a few patterns (about 0.26 tokens a byte for
#: segments, 0.32 for smooth strands; a head's vertices fewer than its faces).
TOKEN_SAMPLE = 1 << 16
TOKEN_PIECES = 16


def estimated_tokens(directory: str | os.PathLike[str]) -> int:
    """About how many tokens POV-Ray reads to parse the scene in ``directory`` : int.

    Each ``.pov`` and ``.inc`` file directly in it (plain files only, no link followed)
    counts its size times the tokens a byte of :data:`TOKEN_SAMPLE` bytes of it. Loops in
    a template, and POV-Ray's own includes, are not counted: an estimate for progress.
    """
    total = 0
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return 0
    for entry in entries:
        if not entry.name.endswith((".pov", ".inc")):
            continue
        try:
            fd = os.open(entry.path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC)
        except OSError:
            continue
        with os.fdopen(fd, "rb"):
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode) or st.st_size == 0:
                continue
            piece = TOKEN_SAMPLE // TOKEN_PIECES
            starts = [0] if st.st_size <= TOKEN_SAMPLE else range(0, st.st_size - piece, st.st_size // TOKEN_PIECES)
            try:
                sample = [os.pread(fd, TOKEN_SAMPLE if st.st_size <= TOKEN_SAMPLE else piece, a) for a in starts]
            except OSError:
                continue
        tokens = sum(1 for part in sample for m in _TOKEN.finditer(part) if not m.group().startswith((b"//", b"/*")))
        total += round(tokens * st.st_size / max(sum(map(len, sample)), 1))
    return total


def write_head(path: str | os.PathLike[str], mesh: Mesh, *, skin: SkinShadow | None = None) -> None:
    """``tsv_head.inc``: ``TSV_HeadMesh``, and with ``skin`` the texture layer
    ``TSV_HairShadow``, whose grids are written beside it (:data:`SKIN_FILES`)."""
    path = Path(path)
    with open(path, "w") as f:
        f.write("// Generated by tsvpov: the head mesh.\n#declare TSV_HeadMesh = ")
        _mesh2(f, mesh)
        if skin is not None:
            f.write(hair_shadow_texture(skin))
    if skin is not None:
        for c, name in enumerate(SKIN_FILES):
            write_df3(path.parent / name, 1.0 - skin.share[..., c])


#: The hair's shadow on the skin, a grid per colour channel (``density_file df3``).
SKIN_FILES = ("tsv_skin_r.df3", "tsv_skin_g.df3", "tsv_skin_b.df3")


def hair_shadow_texture(skin: SkinShadow) -> str:
    """``TSV_HairShadow``: a texture layer that filters what lies under it by the share of
    the light the hair leaves the skin (:mod:`tsvpov.shade.skin`), read from the grids in
    the scene's folder (``TSV_Folder``, which ``trace`` points at its copy).

    A ``density_file`` is 0 outside its unit cube, so the grids hold the share the hair
    *takes*, ``1 − t``, mapped back to ``t`` by the colour maps; the three channels are
    averaged, each tripled. POV-Ray places node ``i`` of ``N`` at ``i / N`` and interpolates
    from the last node to the first: the grid's outer nodes are left at ``t = 1``.
    """
    size = np.asarray(skin.share.shape[:3]) * skin.cell
    unit = ("<3,0,0,1>", "<0,3,0,1>", "<0,0,3,1>")
    maps = "".join(f'  [1 density_file df3 concat(TSV_Folder, "/{name}") interpolate 1\n'
                   f"     color_map {{ [0 rgbf {u}] [1 rgbf <0,0,0,1>] }}]\n"
                   for name, u in zip(SKIN_FILES, unit))
    return ("// The hair's shadow on the skin, from tsvpov's light maps: lay it over the head's texture.\n"
            "#declare TSV_HairShadow = texture {\n pigment { average pigment_map {\n" + maps +
            f" }} scale {_exact(size)} translate {_exact(skin.lo)} }}\n finish {{ ambient 0 diffuse 0 }}\n}}\n")


def write_df3(path: str | os.PathLike[str], values: ArrayLike) -> None:
    """A POV-Ray ``df3`` density file of ``values`` (nx, ny, nz) in [0, 1]: its size, three
    16-bit big-endian numbers, then a byte a node, x varying fastest."""
    values = np.asarray(values, dtype=np.float64)
    data = np.rint(np.clip(values, 0.0, 1.0) * 255.0).astype(np.uint8).transpose(2, 1, 0)
    with open(path, "wb") as f:
        f.write(np.asarray(values.shape, dtype=">u2").tobytes())
        f.write(np.ascontiguousarray(data).tobytes())


def _mesh2(f, mesh):
    """A ``mesh2`` with per-vertex normals."""
    f.write(f"mesh2 {{\nvertex_vectors {{ {len(mesh.vertices)},\n")
    _rows(f, "<%.6g,%.6g,%.6g>,\n", mesh.vertices)
    f.write(f"}}\nnormal_vectors {{ {len(mesh.normals)},\n")
    _rows(f, "<%.4f,%.4f,%.4f>,\n", mesh.normals)
    f.write(f"}}\nface_indices {{ {len(mesh.faces)},\n")
    _rows(f, "<%d,%d,%d>,\n", mesh.faces)
    f.write("}\n}\n")


def _rows(f, fmt, rows):
    """Write ``fmt`` once per row of ``rows`` (r, c), a bounded block at a time."""
    step = max(1, _ROWS_PER_WRITE * 11 // rows.shape[1])
    for i in range(0, len(rows), step):
        block = rows[i:i + step]
        f.write((fmt * len(block)) % tuple(block.ravel().tolist()))


def _vec(v):
    return "<" + ",".join(f"{float(x):.6g}" for x in v) + ">"


def _exact(v):
    """A vector to the last bit (``repr`` of a float round-trips)."""
    return "<" + ",".join(repr(float(x)) for x in v) + ">"
