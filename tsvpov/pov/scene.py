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
    so short objects are what keep tracing fast. ``pieces`` emits one linear sweep per
    ``PIECE_SEGMENTS`` segments, its colour a ramp along it, for big grooms: POV-Ray's cost
    is mostly per object, so it parses in half the time and holds a third of the memory,
    and traces two to four times slower. ``smooth`` emits one ``b_spline`` sweep per
    strand instead, through the strand's particles, its colour a gradient along the strand,
    for close-ups: smooth at any magnification, and far slower to trace.

The writer only writes numbers it is given: the colours come from the shading stage
(:func:`tsvpov.shading.shade`), the camera and lights from the :class:`Setup`. Nothing of a
hairstyle file is copied into the scene language.
"""

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..constants import CAMERA_VERTICAL, MIN_STRAND_AXIS
from ..errors import TsvpovError

SETUP, HEAD, HAIR, SCENE = "tsv_setup.inc", "tsv_head.inc", "tsv_hair.inc", "scene.pov"
#: ``segments``: one 2-point sweep per segment. ``pieces``: one linear sweep per
#: ``PIECE_SEGMENTS`` segments. ``smooth``: one b_spline sweep per strand.
STRAND_FORMS = ("segments", "pieces", "smooth")
_SAFE_PATH = re.compile(r'[^"\\\x00-\x1f\x7f]+')
#: Segments formatted per write: bounded memory, few calls.
_ROWS_PER_WRITE = 8192
#: Strands simplified at once.
_STRANDS_PER_BLOCK = 4096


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


@dataclass(frozen=True)
class Setup:
    """What ``tsv_setup.inc`` declares besides the camera's framing.

    Attributes
    ----------
    camera : object with ``location``, ``look_at`` (3,) and ``angle`` (degrees, horizontal)
    lights : sequence of objects with ``position`` and ``color`` (3,)
    background, head_color : (3,) linear RGB
    """

    camera: object
    lights: tuple
    background: tuple
    head_color: tuple


def camera_vectors(camera, view):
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


def write_scene(directory, groom, colors, setup, *, template, view, strands="segments", head=None,
                folder=None, overlay=None, simplify=0.0):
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
        With ``segments``: samples within this many pixels (as the camera sees them) of the
        straight line between their neighbours, and of their blended colour, are left out
        (:func:`kept_samples`); 0 keeps every sample.
    """
    directory = Path(directory)
    if strands not in STRAND_FORMS:
        raise ValueError(f"strands must be one of {STRAND_FORMS}, not {strands!r}")
    if colors.rgb.shape != groom.points.shape:
        raise ValueError(f"colors.rgb has shape {colors.rgb.shape}; the strands' points have {groom.points.shape}")
    write_scene_file(directory, template, folder or directory)
    write_setup(directory / SETUP, groom, setup, view, baked=colors.baked, has_head=head is not None)
    if head is not None:
        write_head(directory / HEAD, head)
    else:
        (directory / HEAD).write_text("// no head in this scene\n")
    every = (groom.points.shape[1] - 1) // max(1, groom.stu.shape[1] - 1)  # samples per particle interval
    tolerance = None
    if simplify > 0.0 and strands == "segments":
        # the width of a pixel where each sample is: 2 d tan(angle / 2) / width
        d = np.linalg.norm(groom.points - np.asarray(setup.camera.location, dtype=np.float64), axis=-1)
        tolerance = simplify * 2.0 * d * np.tan(np.radians(setup.camera.angle) / 2.0) / view.width
    write_hair(directory / HAIR, groom.points, groom.radius, colors.rgb, baked=colors.baked, strands=strands,
               every=max(1, every), tolerance=tolerance)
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
        "#version 3.7;",
        f'#declare TSV_SetupFile = "{folder}/{SETUP}";',
        f'#declare TSV_HeadFile = "{folder}/{HEAD}";',
        f'#declare TSV_HairFile = "{folder}/{HAIR}";',
    ]


#: Lines of scene.pov before the template's first line, to map POV-Ray's line numbers back.
HEADER_LINES = len(scene_header("/"))


def write_scene_file(directory, template, folder):
    Path(directory, SCENE).write_text("\n".join(scene_header(folder)) + "\n" + template.text)


def write_setup(path, groom, setup, view, *, baked, has_head):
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
        f"#declare TSV_HeadColor = rgb {_vec(setup.head_color)};",
        f"#declare TSV_HairColor = rgb {_vec(hair_color)};",
    ]
    Path(path).write_text("\n".join(lines) + "\n")


def framed_view(directory):
    """The :class:`View` a scene folder was written for, read back from its setup include
    (None when it does not say)."""
    try:
        text = (Path(directory) / SETUP).read_text(errors="replace")
    except OSError:
        return None
    m = re.search(r"#declare TSV_ImageWidth = (\d+); #declare TSV_ImageHeight = (\d+);", text)
    return View(int(m.group(1)), int(m.group(2))) if m else None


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


def write_hair(path, points, radius, colors, *, baked, strands, every=1, tolerance=None):
    """The strands, streamed chunk by chunk.

    Parameters
    ----------
    points : (n, K, 3) float64
    radius : (K,) float64
    colors : (n, K, 3) float64
    baked : bool
        The lighting is in ``colors``: an emission-only finish, so POV-Ray adds nothing.
    every : int
        For ``smooth``: take every ``every``-th sample as a b_spline control point (the
        samples that fall on particles, given ``samples_per_segment``).
    tolerance : (n, K) float64 or None
        For ``segments``: leave out the samples :func:`kept_samples` finds unneeded.
    """
    n, K, _ = points.shape
    with open(path, "w") as f:
        f.write(f"// Generated by tsvpov: {n} strands of {K} samples ({strands}, "
                f"{'baked' if baked else 'POV-Ray'} shading).\n")
        if baked:
            # §4.3: shading is baked into the pigments; POV-Ray must add nothing on top.
            f.write("#declare TSV_HairFinish = finish { ambient 0 diffuse 0 specular 0 emission 1 }\n")
        else:
            f.write("#ifndef (TSV_HairFinish)\n"
                    "  #declare TSV_HairFinish = finish { diffuse 0.7 specular 0.25 roughness 0.02 }\n"
                    "#end\n")
        if strands == "segments" and tolerance is not None:
            for i in range(0, n, _STRANDS_PER_BLOCK):
                rows = slice(i, i + _STRANDS_PER_BLOCK)
                _segments(f, points[rows], radius, colors[rows],
                          keep=kept_samples(points[rows], colors[rows], tolerance[rows]))
        elif strands == "segments":
            _segments(f, points, radius, colors)
        elif strands == "pieces":
            _pieces(f, points, radius, colors)
        else:
            _smooth(f, points[:, ::every], radius[::every], colors[:, ::every])


#: Colours within this (linear RGB) of the straight blend between two kept samples let the
#: samples between them go: the pigments are written to three decimals.
COLOR_TOLERANCE = 0.004


def kept_samples(points, colors, tolerance):
    """The samples each strand needs, the others lying on the straight segment between two
    kept ones : (n, K) bool.

    Intervals of 2, 4, 8, … segments from the root are merged into one segment when both
    their halves were, every sample inside lies within ``tolerance`` (n, K) of the chord
    (world units: a fraction of a pixel where the sample is seen) and its colour within
    :data:`COLOR_TOLERANCE` of the blend of the chord's ends. Roots and tips are kept.
    """
    n, K, _ = points.shape
    keep = np.ones((n, K), dtype=bool)
    flat = np.ones((n, K - 1), dtype=bool)  # per interval of the previous level, by its start
    step = 2
    while step <= K - 1:
        starts = np.arange(0, K - step, step)
        half = step // 2
        both = flat[:, starts] & flat[:, starts + half]
        a, b = points[:, starts], points[:, starts + step]
        chord = b - a
        length = np.linalg.norm(chord, axis=-1, keepdims=True)
        unit = np.divide(chord, length, out=np.zeros_like(chord), where=length > 0)
        inside = starts[:, None] + np.arange(1, step)[None, :]  # (m, step - 1) sample indices
        p = points[:, inside] - a[:, :, None]
        off = p - np.einsum("nmjd,nmd->nmj", p, unit)[..., None] * unit[:, :, None]
        near = np.all(np.linalg.norm(off, axis=-1) <= tolerance[:, inside], axis=-1)
        frac = (np.arange(1, step) / step)[None, None, :, None]
        blend = colors[:, starts][:, :, None] * (1 - frac) + colors[:, starts + step][:, :, None] * frac
        alike = np.all(np.abs(colors[:, inside] - blend) <= COLOR_TOLERANCE, axis=(-1, -2))
        merged = both & near & alike
        level = np.zeros((n, K - 1), dtype=bool)
        level[:, starts] = merged
        keep[:, starts + half] &= ~merged
        flat = level
        step *= 2
    return keep


def _segments(f, points, radius, colors, finish="TSV_HairFinish", keep=None):
    """One 2-point sweep between each two consecutive kept samples of a strand (every
    sample when ``keep`` is None), its colour the average of its ends'."""
    n, K, _ = points.shape
    if K < 2:
        return
    fmt = ("sphere_sweep{linear_spline 2,<%.5g,%.5g,%.5g>,%.4g,<%.5g,%.5g,%.5g>,%.4g "
           f"pigment{{rgb<%.3f,%.3f,%.3f>}}finish{{{finish}}}}}\n")
    per_chunk = max(1, _ROWS_PER_WRITE // (K - 1))
    for i in range(0, n, per_chunk):
        block = np.ones((min(per_chunk, n - i), K), dtype=bool) if keep is None else keep[i:i + per_chunk]
        s, k = np.nonzero(block)
        pair = np.flatnonzero(s[:-1] == s[1:])  # a kept sample and the next one of its strand
        s0, k0, k1 = s[pair] + i, k[pair], k[pair + 1]
        rows = np.concatenate([
            points[s0, k0], radius[k0, None], points[s0, k1], radius[k1, None],
            0.5 * (colors[s0, k0] + colors[s0, k1]),
        ], axis=1)
        # A strand cut short (tsvpov.variation) ends in zero-length segments: left out.
        rows = rows[np.any(rows[:, 0:3] != rows[:, 4:7], axis=1)]
        _rows(f, fmt, rows)


#: Segments of a strand written as one linear ``sphere_sweep`` (POV-Ray's cost is mostly per
#: object: fewer, longer sweeps parse faster and take less memory).
PIECE_SEGMENTS = 8
#: The colour ramp of a piece fills this middle part of its gradient pattern, so that the
#: caps at either end, just outside it, keep the end colours instead of wrapping round.
_RAMP = (0.1, 0.9)


def _pieces(f, points, radius, colors, per=PIECE_SEGMENTS, finish="TSV_HairFinish"):
    """Strands as linear sweeps of up to ``per`` segments, each coloured by a ramp from its
    first sample's colour to its last one's along the line between them.

    Pieces that hold a zero-length segment (a strand cut short, :mod:`tsvpov.variation`)
    are written segment by segment, leaving those segments out.
    """
    n, K, _ = points.shape
    if K < 2:
        return
    lo, hi = _RAMP
    for start in range(0, K - 1, per):
        end = min(start + per, K - 1)
        idx = np.arange(start, end + 1)
        m = len(idx)
        fmt = (f"sphere_sweep{{linear_spline {m}," + ",".join(["<%.5g,%.5g,%.5g>,%.4g"] * m)
               + f" pigment{{gradient<%.5g,%.5g,%.5g> color_map{{[{lo}rgb<%.3f,%.3f,%.3f>][{hi}rgb<%.3f,%.3f,%.3f>]}}"
               + f"scale %.5g translate<%.5g,%.5g,%.5g>}}finish{{{finish}}}}}\n")
        step = max(1, _ROWS_PER_WRITE // m)
        for i in range(0, n, step):
            p = points[i:i + step, idx]
            c = colors[i:i + step, idx]
            seg = np.linalg.norm(np.diff(p, axis=1), axis=-1)
            whole = np.all(seg > 0.0, axis=1)
            if not whole.all():  # cut short inside this piece: its live segments one by one
                _segments(f, p[~whole], radius[idx], c[~whole], finish=finish)
            p, c = p[whole], c[whole]
            if not len(p):
                continue
            axis = p[:, -1] - p[:, 0]
            length = np.maximum(np.linalg.norm(axis, axis=1), MIN_STRAND_AXIS)
            unit = axis / length[:, None]
            span = length / (hi - lo)  # the pattern's [0, 1) over the piece and a margin each side
            origin = p[:, 0] - lo * span[:, None] * unit
            rows = np.concatenate([
                np.concatenate([p, np.broadcast_to(radius[idx][None, :, None], (len(p), m, 1))], axis=2).reshape(len(p), -1),
                unit, c[:, 0], c[:, -1], span[:, None], origin,
            ], axis=1)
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
    length = np.maximum(np.linalg.norm(axis, axis=1), MIN_STRAND_AXIS)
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


def _exact(v):
    """A vector to the last bit (``repr`` of a float round-trips)."""
    return "<" + ",".join(repr(float(x)) for x in v) + ">"
