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
    The strands themselves, placed where it is included: by default one 2-point
    ``sphere_sweep`` per segment, each with its own pigment, so that the shadow varies along
    the strand as it does per particle in the paper. POV-Ray bounds each object by one box,
    so short objects are what keep tracing fast. ``smooth`` emits one ``b_spline`` sweep per
    strand instead, through the strand's particles, its colour a gradient along the strand,
    for close-ups: smooth at any magnification, and far slower to trace.

Only numbers that tsvpov computed reach these files; nothing of a hairstyle file is copied
into the scene language.
"""

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import TsvpovError
from ..shading import kajiya_kay

SETUP, HEAD, HAIR, SCENE = "tsv_setup.inc", "tsv_head.inc", "tsv_hair.inc", "scene.pov"
SHADING_MODES = ("kajiya-kay", "povray")
STRAND_FORMS = ("segments", "smooth")
_SAFE_PATH = re.compile(r'[^"\\\x00-\x1f\x7f]+')
#: Segments formatted per write: bounded memory, few calls.
_ROWS_PER_WRITE = 8192


@dataclass(frozen=True)
class Overlay:
    """Geometry drawn with the hair, for figures: ``surfaces`` are (Mesh, rgb) pairs lit by
    POV-Ray; ``curves`` are ((n, K, 3) points, radius, rgb) drawn as self-lit tubes."""

    surfaces: tuple = ()
    curves: tuple = ()


@dataclass(frozen=True)
class View:
    """The image a scene is framed for."""

    width: int
    height: int


def camera_vectors(camera, view):
    """POV-Ray ``location``, ``direction``, ``right`` and ``up`` for a right-handed world.

    Given explicitly (no ``look_at``), so that the image is not mirrored by POV-Ray's
    left-handed default and the accumulation shift can be added to ``direction``.
    """
    location = np.asarray(camera.location, dtype=np.float64)
    forward = np.asarray(camera.look_at, dtype=np.float64) - location
    forward /= np.linalg.norm(forward)
    world_up = np.array([0.0, 1.0, 0.0]) if abs(forward[1]) < 0.999 else np.array([0.0, 0.0, -1.0])
    right = np.cross(forward, world_up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    aspect = view.width / view.height
    direction = forward * (0.5 * aspect / np.tan(np.radians(camera.angle) / 2))
    return location, direction, right * aspect, up


def write_scene(directory, groom, settings, *, template, view, shading="kajiya-kay", strands="segments",
                head=None, folder=None, overlay=None):
    """Write ``scene.pov`` and its includes into ``directory`` (which must exist).

    Parameters
    ----------
    groom : Groom
    settings : RenderSettings
    template : Path
        The POV-Ray scene file, written as ``scene.pov`` behind a header naming the includes.
    view : View
    shading : "kajiya-kay" or "povray"
    strands : "segments" or "smooth"
    head : Mesh or None
    folder : Path or None
        Where the files will live when rendered, if not ``directory`` (they are written to a
        staging folder and moved there): the paths in ``scene.pov`` name it.
    overlay : Overlay or None
        Extra geometry, appended to the hair include.
    """
    directory = Path(directory)
    if shading not in SHADING_MODES:
        raise ValueError(f"shading must be one of {SHADING_MODES}")
    if strands not in STRAND_FORMS:
        raise ValueError(f"strands must be one of {STRAND_FORMS}")
    write_scene_file(directory, template, folder or directory)
    write_setup(directory / SETUP, groom, settings, view, shading=shading, has_head=head is not None)
    if head is not None:
        write_head(directory / HEAD, head)
    else:
        (directory / HEAD).write_text("// no head in this scene\n")
    colors = strand_colors(groom, settings, shading)
    every = (groom.points.shape[1] - 1) // max(1, groom.stu.shape[1] - 1)  # samples per particle interval
    write_hair(directory / HAIR, groom.points, groom.radius, colors, shading=shading, strands=strands,
               every=max(1, every))
    if overlay is not None:
        write_overlay(directory / HAIR, overlay)
    return directory / SCENE


def write_overlay(path, overlay):
    """Append ``overlay``'s surfaces and curves to the include at ``path``."""
    with open(path, "a") as f:
        for mesh, rgb in overlay.surfaces:
            f.write("object { ")
            _mesh2(f, mesh)
            f.write(f"  texture {{ pigment {{ rgb {_vec(rgb)} }} "
                    "finish { ambient 0.15 diffuse 0.75 specular 0.2 roughness 0.05 } } }\n")
        for points, radius, rgb in overlay.curves:
            n, K, _ = points.shape
            colors = np.broadcast_to(np.asarray(rgb, dtype=np.float64), (n, K, 3))
            f.write("#declare TSV_OverlayFinish = finish { ambient 0 diffuse 0 emission 1 }\n")
            _segments(f, points, np.full(K, radius), colors, finish="TSV_OverlayFinish")


def scene_header(directory):
    """The lines put before the template in ``scene.pov``."""
    folder = str(Path(directory).resolve())
    if not _SAFE_PATH.fullmatch(folder):
        raise TsvpovError(f"{folder}: a scene folder's path may not contain quotes, backslashes or "
                          "control characters (it is written into the POV-Ray scene); choose another.")
    return [
        "// Generated by tsvpov: the includes of this render, then the template.",
        f'#declare TSV_SetupFile = "{folder}/{SETUP}";',
        f'#declare TSV_HeadFile = "{folder}/{HEAD}";',
        f'#declare TSV_HairFile = "{folder}/{HAIR}";',
    ]


#: Lines of scene.pov before the template's first line, to map POV-Ray's line numbers back.
HEADER_LINES = len(scene_header("/"))


def write_scene_file(directory, template, folder):
    text = Path(template).read_text(errors="replace")
    Path(directory, SCENE).write_text("\n".join(scene_header(folder)) + "\n" + text)


def strand_colors(groom, settings, shading):
    """Colour per strand sample : (n, K, 3), in [0, 1].

    ``kajiya-kay``: §4.3 shading baked in. ``povray``: the base colour darkened by the
    TSV shadow; POV-Ray's lights and finish do the rest.
    """
    if shading == "kajiya-kay":
        rgb = kajiya_kay(groom.points, groom.color, groom.shadow, eye=settings.camera.location,
                         lights=settings.lights, constants=settings.shading)
    else:
        rgb = groom.color[:, None, :] * groom.shadow[..., None]
    return np.clip(rgb, 0.0, 1.0)


def write_setup(path, groom, settings, view, *, shading, has_head):
    loc, direction, right, up = camera_vectors(settings.camera, view)
    lights = settings.lights
    hair_color = groom.color.mean(axis=0) if groom.n_strands else np.zeros(3)
    lines = [
        "// Generated by tsvpov: the camera, lights and colours of this render.",
        "// Edit the template (scene.pov), not this file.",
        "#ifndef (TSV_ShiftX) #declare TSV_ShiftX = 0; #end",
        "#ifndef (TSV_ShiftY) #declare TSV_ShiftY = 0; #end",
        "#declare TSV_Camera = camera { perspective",
        f"  location {_vec(loc)} right {_vec(right)} up {_vec(up)}",
        f"  direction {_vec(direction)} + TSV_ShiftX * {_vec(right / view.width)}"
        f" - TSV_ShiftY * {_vec(up / view.height)}",
        "}",
        f"#declare TSV_CameraLocation = {_vec(loc)};",
        f"#declare TSV_Background = rgb {_vec(settings.background)};",
        f"#declare TSV_LightCount = {len(lights)};",
        f"#declare TSV_LightPosition = array[{len(lights)}] {{ {', '.join(_vec(l.position) for l in lights)} }};",
        f"#declare TSV_LightColor = array[{len(lights)}] {{ {', '.join('rgb ' + _vec(l.color) for l in lights)} }};",
        f"#declare TSV_KajiyaKay = {'true' if shading == 'kajiya-kay' else 'false'};",
        f"#declare TSV_HasHead = {'true' if has_head else 'false'};",
        f"#declare TSV_HeadColor = rgb {_vec(settings.head_color)};",
        f"#declare TSV_HairColor = rgb {_vec(hair_color)};",
    ]
    Path(path).write_text("\n".join(lines) + "\n")


def write_head(path, mesh):
    with open(path, "w") as f:
        f.write("// Generated by tsvpov: the head mesh.\n#declare TSV_HeadMesh = ")
        _mesh2(f, mesh)


def _mesh2(f, mesh):
    """A ``mesh2`` with per-vertex normals."""
    f.write(f"mesh2 {{\nvertex_vectors {{ {len(mesh.vertices)},\n")
    _rows(f, "<%.6g,%.6g,%.6g>,\n", mesh.vertices)
    f.write(f"}}\nnormal_vectors {{ {len(mesh.normals)},\n")
    _rows(f, "<%.4f,%.4f,%.4f>,\n", mesh.normals)
    f.write(f"}}\nface_indices {{ {len(mesh.faces)},\n")
    _rows(f, "<%d,%d,%d>,\n", mesh.faces)
    f.write("}\n}\n")


def write_hair(path, points, radius, colors, *, shading, strands, every=1):
    """The strands, streamed chunk by chunk.

    Parameters
    ----------
    points : (n, K, 3) float64
    radius : (K,) float64
    colors : (n, K, 3) float64
    every : int
        For ``smooth``: take every ``every``-th sample as a b_spline control point (the
        samples that fall on particles, given ``samples_per_segment``).
    """
    n, K, _ = points.shape
    with open(path, "w") as f:
        f.write(f"// Generated by tsvpov: {n} strands of {K} samples ({strands}, {shading} shading).\n")
        if shading == "kajiya-kay":
            # §4.3: shading is baked into the pigments; POV-Ray must add nothing on top.
            f.write("#declare TSV_HairFinish = finish { ambient 0 diffuse 0 specular 0 emission 1 }\n")
        else:
            f.write("#ifndef (TSV_HairFinish)\n"
                    "  #declare TSV_HairFinish = finish { diffuse 0.7 specular 0.25 roughness 0.02 }\n"
                    "#end\n")
        if strands == "segments":
            _segments(f, points, radius, colors)
        else:
            _smooth(f, points[:, ::every], radius[::every], colors[:, ::every])


def _segments(f, points, radius, colors, finish="TSV_HairFinish"):
    n, K, _ = points.shape
    if K < 2:
        return
    fmt = ("sphere_sweep{linear_spline 2,<%.5g,%.5g,%.5g>,%.4g,<%.5g,%.5g,%.5g>,%.4g "
           f"pigment{{rgb<%.3f,%.3f,%.3f>}}finish{{{finish}}}}}\n")
    r0 = np.broadcast_to(radius[:-1], (K - 1,))
    r1 = np.broadcast_to(radius[1:], (K - 1,))
    per_chunk = max(1, _ROWS_PER_WRITE // (K - 1))
    for i in range(0, n, per_chunk):
        p = points[i:i + per_chunk]
        c = 0.5 * (colors[i:i + per_chunk, :-1] + colors[i:i + per_chunk, 1:])  # segment midpoints
        m = p.shape[0]
        rows = np.concatenate([
            p[:, :-1], np.broadcast_to(r0[None, :, None], (m, K - 1, 1)),
            p[:, 1:], np.broadcast_to(r1[None, :, None], (m, K - 1, 1)), c,
        ], axis=2).reshape(-1, 11)
        _rows(f, fmt, rows)


def _smooth(f, points, radius, colors):
    """One b_spline sweep per strand, its colour varying along it.

    A sweep has one pigment, so the colour is a ``gradient`` along the strand's root-to-tip
    axis with one ``color_map`` entry per control point, at that point's position along the
    axis: the shadow and shading vary along the strand as in the segment form (exactly
    where the strand runs monotonically along its axis, as hanging hair does).
    """
    n, K, _ = points.shape
    # b_spline passes near, not through, its control points; repeating the ends pins them.
    idx = np.concatenate([[0], np.arange(K), [K - 1]])
    root, tip = points[:, 0], points[:, -1]
    axis = tip - root
    length = np.maximum(np.linalg.norm(axis, axis=1), 1e-9)
    unit = axis / length[:, None]
    along = np.einsum("nkd,nd->nk", points - root[:, None], unit) / length[:, None]
    along = np.maximum.accumulate(np.clip(along, 0.0, 1.0), axis=1)  # color_map keys must not decrease
    fmt = (f"sphere_sweep{{b_spline {len(idx)},\n" + "<%.5g,%.5g,%.5g>,%.4g\n" * len(idx)
           + "pigment{gradient<%.5g,%.5g,%.5g> color_map{" + "[%.4f rgb<%.3f,%.3f,%.3f>]" * K
           + "} scale %.5g translate<%.5g,%.5g,%.5g>}finish{TSV_HairFinish}}\n")
    rows = np.concatenate([
        np.concatenate([points[:, idx], np.broadcast_to(radius[idx][None, :, None], (n, len(idx), 1))],
                       axis=2).reshape(n, -1),
        unit,
        np.concatenate([along[..., None], colors], axis=2).reshape(n, -1),
        length[:, None],
        root,
    ], axis=1)
    _rows(f, fmt, rows)


def _rows(f, fmt, rows):
    """Write ``fmt`` once per row of ``rows`` (r, c), a bounded block at a time."""
    step = max(1, _ROWS_PER_WRITE * 11 // rows.shape[1]) if rows.ndim == 2 else _ROWS_PER_WRITE
    for i in range(0, len(rows), step):
        block = rows[i:i + step]
        f.write((fmt * len(block)) % tuple(block.ravel().tolist()))


def _vec(v):
    return "<" + ",".join(f"{float(x):.6g}" for x in v) + ">"
