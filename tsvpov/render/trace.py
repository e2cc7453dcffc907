"""§4.3 and §6, the render stage: shaded strands → POV-Ray scene → trace → image.

:func:`render` takes a built groom, its colours, the scene's setup, a resolved template and
a head mesh; it builds nothing and reads no hairstyle. Every render runs in a temporary
folder of its own (parallel renders never share a file), and the image is renamed into
place only when complete.

Antialiasing, one of :data:`AA_MODES`:

``supersample`` (the default)
    POV-Ray's own supersampling of every pixel in one parse: ``n × n`` more camera rays a
    pixel with ``n = ⌈√samples⌉`` (``samples`` 8: 3 × 3, so 10 rays with the pixel's own),
    on a regular grid, jitter off: deterministic.
``adaptive``
    POV-Ray's adaptive supersampling, jitter off: deterministic, cheaper, but pixels that
    look alike to their neighbours get one ray, so thin strands sparkle.
``accumulate``
    The paper's accumulation buffer (§4.3): ``samples`` renders, each with the image plane
    shifted by a different sub-pixel offset, averaged in linear floating point
    (docs/paper-notes.md, note 17).
``off``
    One ray per pixel.
"""

import ctypes
import os
import re
import stat
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from tsvpov.util.constants import INV_GOLDEN
from tsvpov.util.errors import TsvpovError, shown
from tsvpov.util.files import check_output, describe_os_error, read_regular, temporary_folder
from tsvpov.render.image import read_linear, require_images, write_image
from tsvpov.render.pov import povray as pov
from tsvpov.render.pov.scene import (HAIR, HEAD, HEADER_LINES, SCENE, SETUP, STRAND_FORMS, View, estimated_tokens, framed_view,
                         write_scene)
from tsvpov.shade.shadowmap import SHADOW_MODES
from tsvpov.shade.shading import SHADING_MODES

AA_MODES = ("supersample", "adaptive", "accumulate", "off")
MAX_SIZE = 16384
MAX_SAMPLES = 256


@dataclass(frozen=True)
class RenderOptions:
    """How to render; the defaults are the CLI's. Checked when made.

    Attributes
    ----------
    width, height : int
        Image size in pixels, 1 to :data:`MAX_SIZE`.
    threads : int
        POV-Ray render threads; 0 for one per core.
    preview : bool
        No antialiasing, POV-Ray quality 4.
    aa : one of :data:`AA_MODES`
    samples : int
        Rays per pixel for ``supersample`` (rounded up to a square), renders averaged by
        ``accumulate``; 1 to :data:`MAX_SAMPLES`.
    shading : one of :data:`~tsvpov.shade.shading.SHADING_MODES`, or None
        None: the hairstyle's ``render.model``.
    shadow : one of :data:`~tsvpov.shade.shadowmap.SHADOW_MODES`, or None
        None: the hairstyle's ``render.shadow``.
    strands : one of :data:`~tsvpov.render.pov.scene.STRAND_FORMS`
    simplify : float
        Pixels: with ``segments``, samples that close to the straight line between their
        neighbours (and their colour to the blend) are not written; 0 writes every sample.
    cull : bool
        Leave out the hair the head hides from the camera, where that changes nothing
        (baked shading; :mod:`~tsvpov.render.pov.visibility`).
    alpha : bool
        An alpha channel in the image: the background transparent (templates that use
        ``TSV_Alpha``), for compositing.
    time_limit : float
        Seconds one POV-Ray run may take before it is stopped; 0 for none.
    memory_limit : int
        Bytes of address space one POV-Ray run may use; 0 for no limit.
    """

    width: int = 512
    height: int = 512
    threads: int = 0
    preview: bool = False
    aa: str = "supersample"
    samples: int = 8
    shading: str = None
    strands: str = "segments"
    shadow: str = None
    alpha: bool = False
    simplify: float = 0.25
    cull: bool = True
    time_limit: float = pov.DEFAULT_TIME_LIMIT
    memory_limit: int = pov.DEFAULT_MEMORY_LIMIT

    #: Fields that change how a render runs, not the image it makes.
    RUN_ONLY = ("threads", "time_limit", "memory_limit")

    def __post_init__(self):
        for name, choices in (("aa", AA_MODES), ("shading", SHADING_MODES), ("strands", STRAND_FORMS),
                              ("shadow", SHADOW_MODES)):
            if getattr(self, name) not in choices and not (name in ("shading", "shadow") and getattr(self, name) is None):
                raise ValueError(f"RenderOptions.{name} must be one of {', '.join(choices)}, "
                                 f"not {getattr(self, name)!r}")
        for name, lo, hi in (("width", 1, MAX_SIZE), ("height", 1, MAX_SIZE), ("samples", 1, MAX_SAMPLES),
                             ("threads", 0, 1024)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
                raise ValueError(f"RenderOptions.{name} must be an integer from {lo} to {hi}, not {value!r}")
        if not (isinstance(self.simplify, (int, float)) and 0 <= self.simplify < float("inf")):
            raise ValueError(f"RenderOptions.simplify must be a number of pixels >= 0, not {self.simplify!r}")
        if not (isinstance(self.time_limit, (int, float)) and 0 <= self.time_limit < float("inf")):
            raise ValueError(f"RenderOptions.time_limit must be a number of seconds >= 0, not {self.time_limit!r}")
        if not (isinstance(self.memory_limit, int) and self.memory_limit >= 0):
            raise ValueError(f"RenderOptions.memory_limit must be a number of bytes >= 0, not {self.memory_limit!r}")

    @property
    def limits(self):
        """The :class:`~tsvpov.render.pov.povray.Limits` of each POV-Ray run."""
        return pov.Limits(self.time_limit, self.memory_limit)

    @property
    def antialias(self):
        """POV-Ray's antialiasing options for each pass."""
        if self.preview or self.aa in ("off", "accumulate"):
            return pov.NO_AA
        if self.aa == "adaptive":
            return pov.ADAPTIVE_AA
        return pov.supersample_aa(max(1, int(np.ceil(np.sqrt(self.samples) - 1e-9))))

    @property
    def passes(self):
        """POV-Ray renders averaged into the image: ``samples`` for ``accumulate``, else 1."""
        return self.samples if self.aa == "accumulate" and not self.preview else 1


def subpixel_offsets(n):
    """``n`` sub-pixel shifts in ``[-½, ½)²``, evenly spread (a rank-1 lattice); (0, 0) for n = 1."""
    i = np.arange(n)
    return np.stack([(i + 0.5) / n - 0.5, (i * INV_GOLDEN + 0.5) % 1.0 - 0.5], axis=1)


def write_render_folder(directory, groom, colors, setup, options, *, template, head, folder=None, overlay=None):
    """The scene files of a render in ``directory``: ``scene.pov`` and its includes."""
    return write_scene(directory, groom, colors, setup, template=template, view=View(options.width, options.height),
                       strands=options.strands, head=head, folder=folder, overlay=overlay, simplify=options.simplify,
                       cull=options.cull)


def render(groom, colors, setup, output, options=RenderOptions(), *, template, head, frame=None, overlay=None,
           progress=None):
    """Write the scene of ``groom``, trace it with POV-Ray and write the image ``output``.

    Parameters
    ----------
    groom : Groom
    colors : StrandColors
        The shading stage's colours for ``groom``.
    setup : Setup
        Camera, lights and colours.
    output : Path
        The image; its extension names the format.
    options : RenderOptions
    template : Template
    head : Mesh or None
    frame : int or None
        Declared to the template as ``TSV_Frame`` (animations).
    overlay : Overlay or None
        Extra geometry, for figures.
    progress : callable(str) or None

    Returns
    -------
    dict
        Seconds spent: ``emit``, ``povray`` (all passes); ``rays_per_pixel``, the camera rays
        POV-Ray traced per pixel of the image (all passes).
    """
    def write(work):
        write_render_folder(work, groom, colors, setup, options, template=template, head=head, overlay=overlay)

    return render_written(write, output, options, template=template, frame=frame, progress=progress,
                          what=f"{groom.n_strands} strands")


def release_memory():
    """Hand the memory this process freed back to the system (glibc keeps freed blocks for
    reuse), so that POV-Ray, which runs next, can have it."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: nothing to do
        pass


def render_written(write, output, options=RenderOptions(), *, template, frame=None, progress=None, what="hair"):
    """Render the scene that ``write(folder)`` writes into a temporary folder: as
    :func:`render`, for callers that let go of the strands once the scene is written."""
    say = progress or (lambda message: None)
    output = Path(output)
    check_output(output, kind="image")
    require_images()
    povray = pov.find_povray()
    times = {}
    with temporary_folder("render") as work:
        say(f"writing the POV-Ray scene ({what}, {options.strands})")
        t0 = time.perf_counter()
        write(work)
        times["emit"] = time.perf_counter() - t0
        release_memory()
        t0 = time.perf_counter()
        pixels, rays = trace(povray, work / SCENE, options, source=template.path, line_offset=HEADER_LINES,
                             frame=frame, progress=progress)
        times["povray"] = time.perf_counter() - t0
        times["rays_per_pixel"] = rays
        write_image(output, pixels)
    return times


#: What ``trace`` copies of a scene folder before POV-Ray sees it (it renders the copy):
#: at most this many bytes a file and in all, entries, and folders deep; ``scene.pov``,
#: whose paths are rewritten, at most :data:`SCENE_POV_LIMIT` bytes. A default scene's
#: hair include is about 30 bytes a segment: 240 MB at the ``scene_memory`` budget.
TRACE_FILE_LIMIT = 2**30
TRACE_TOTAL_LIMIT = 2 * 2**30
TRACE_ENTRIES = 10_000
TRACE_DEPTH = 8
SCENE_POV_LIMIT = 16 * 2**20
#: Absolute paths a scene may name besides its own folder's: POV-Ray's and the system's
#: read-only files (its include library, fonts), which the sandbox shows anyway.
SYSTEM_PATHS = ("/usr/",)


class SceneFolderError(TsvpovError):
    """A scene folder ``trace`` will not render: no ``scene.pov``, an entry that is not a
    plain file or folder, a path outside it, a size it does not say sensibly. Bad input."""

    exit_code = 2


def trace_folder(folder, output, options=RenderOptions(), *, width=None, height=None, limits=None, progress=None,
                 warn=None):
    """``tsvpov trace``: render a scene folder from ``tsvpov scene`` into the image ``output``,
    in the same sandbox and with the same options as ``render``.

    The folder is first copied into a private temporary folder (:func:`copy_scene_folder`:
    plain files only, bounded, the paths in ``scene.pov`` pointed at the copy), and
    POV-Ray renders the copy: it never sees a path the user's folder links to.

    Parameters
    ----------
    options : RenderOptions
        All but the size: its ``width`` and ``height`` are replaced by the size chosen.
    width, height : int or None
        The image size; None takes the scene's (:func:`trace_size`).
    limits : Limits or None
        The budget the image's pixels count in (the default limits when None).
    warn : callable(str) or None
        Told of an image that will not look as asked (stretched, or ``--alpha`` unused).

    Returns
    -------
    dict
        Seconds spent: ``povray``; ``rays_per_pixel``; and the ``width`` and ``height`` traced.
    """
    from tsvpov.util.budget import Cost, Limits, check

    warn = warn or (lambda message: None)
    given = Path(folder)
    if not given.is_dir():
        raise SceneFolderError(f"{shown(given, 200)}: is not a folder; give the folder `tsvpov scene` wrote.")
    if not os.path.lexists(given / SCENE):
        raise SceneFolderError(f"{shown(given, 200)}: has no {SCENE}; write a scene folder with `tsvpov scene "
                               f"HAIRSTYLE -o {shown(given, 200)}` first.")
    check_output(output, kind="image")
    with temporary_folder("trace") as copy:
        text = copy_scene_folder(given, copy)
        width, height, stretched = trace_size(framed_view(copy), width, height, source=given / SETUP)
        if stretched:
            warn(stretched)
        check("command line", [Cost("pixels", width * height, "--width and --height")], limits or Limits())
        options = replace(options, width=width, height=height)
        if options.alpha and not uses_alpha(text):
            warn(f"warning: {shown(given / SCENE, 200)} {ALPHA_UNUSED}")
        require_images()
        povray = pov.find_povray()
        t0 = time.perf_counter()
        try:
            pixels, rays = trace(povray, copy / SCENE, options, source=str(given / SCENE), progress=progress)
        except pov.PovRayError as e:  # its includes named as the user's, not the copy's
            raise pov.PovRayError(str(e).replace(f"{copy}/", f"{given}/")) from None
        seconds = time.perf_counter() - t0
    write_image(output, pixels)
    return {"povray": seconds, "rays_per_pixel": rays, "width": width, "height": height}


def copy_scene_folder(folder, copy):
    """Copy the scene folder ``folder`` into the empty folder ``copy`` : the text of the
    copy's ``scene.pov`` (bytes), its paths rewritten.

    Only plain files and folders are copied, each file read once without following a link
    or blocking (:func:`~tsvpov.util.files.read_regular`); a link, FIFO, device or socket
    anywhere in it, a file over :data:`TRACE_FILE_LIMIT`, a folder over
    :data:`TRACE_TOTAL_LIMIT` or :data:`TRACE_ENTRIES` entries or :data:`TRACE_DEPTH` deep
    is refused with :class:`SceneFolderError`. ``scene.pov`` names its includes by absolute
    path: the copy's names the copy's files instead (:func:`point_at_copy`).
    """
    folder, copy = Path(folder), Path(copy)
    total = entries = 0
    pending = [(folder, copy, 0)]
    scene_text = None
    while pending:
        source, target, depth = pending.pop()
        try:
            with os.scandir(source) as it:
                listing = sorted(it, key=lambda e: e.name)
        except OSError as e:
            raise SceneFolderError(describe_os_error(e, shown(source, 200), "read")) from None
        for entry in listing:
            entries += 1
            path = Path(entry.path)
            if entries > TRACE_ENTRIES:
                raise SceneFolderError(f"{shown(folder, 200)}: holds more than {TRACE_ENTRIES:,} files and folders; "
                                       "a scene folder holds scene.pov and its includes. Trace a folder of just those.")
            try:
                st = entry.stat(follow_symlinks=False)
            except OSError as e:
                raise SceneFolderError(describe_os_error(e, shown(path, 200), "read")) from None
            if stat.S_ISLNK(st.st_mode):
                raise SceneFolderError(f"{shown(path, 200)}: is a symbolic link; trace renders only the plain files "
                                       "of a scene folder (a link may name any file of this machine). Copy the file "
                                       "itself into the folder.")
            if stat.S_ISDIR(st.st_mode):
                if depth + 1 > TRACE_DEPTH:
                    raise SceneFolderError(f"{shown(path, 200)}: folders nest more than {TRACE_DEPTH} deep in the "
                                           "scene folder; trace copies no deeper.")
                (target / entry.name).mkdir()
                pending.append((path, target / entry.name, depth + 1))
                continue
            if not stat.S_ISREG(st.st_mode):
                kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                        else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "not a file")
                raise SceneFolderError(f"{shown(path, 200)}: is {kind}, not a regular file; trace renders only the "
                                       "plain files of a scene folder. Remove it or put a file in its place.")
            top_scene = depth == 0 and entry.name == SCENE
            limit = SCENE_POV_LIMIT if top_scene else TRACE_FILE_LIMIT
            if total + min(st.st_size, limit + 1) > TRACE_TOTAL_LIMIT:
                raise SceneFolderError(f"{shown(folder, 200)}: holds more than {TRACE_TOTAL_LIMIT / 2**30:g} GiB; "
                                       "trace copies the scene folder before it renders it, and no more than that. "
                                       "Trace a folder of just scene.pov and its includes.")
            data = read_regular(path, limit=limit, what="scene file")
            total += len(data)
            if top_scene:
                scene_text = data = point_at_copy(data, folder, copy, source=path)
            try:
                with open(target / entry.name, "xb") as f:
                    f.write(data)
            except OSError as e:
                raise SceneFolderError(describe_os_error(e, shown(target / entry.name, 200))) from None
            del data
    if scene_text is None:
        raise SceneFolderError(f"{shown(folder, 200)}: has no {SCENE}; write a scene folder with `tsvpov scene "
                               f"HAIRSTYLE -o {shown(folder, 200)}` first.")
    return scene_text


_STRING = re.compile(rb'"(?:[^"\\\n]|\\.)*"')
_CODE_TOKEN = re.compile(rb'/\*|//|"')
_BLOCK_TOKEN = re.compile(rb"/\*|\*/")


def _lexemes(text):
    """The comments and strings of POV-Ray scene text ``text`` (bytes), in order : (kind,
    start, end) with kind ``"comment"`` or ``"string"`` (its quotes included). Block
    comments nest, as in POV-Ray; an unterminated string ends the scan (POV-Ray will say)."""
    i, depth, start = 0, 0, 0
    while True:
        if depth:
            m = _BLOCK_TOKEN.search(text, i)
            if m is None:
                yield "comment", start, len(text)
                return
            depth += 1 if m.group() == b"/*" else -1
            i = m.end()
            if not depth:
                yield "comment", start, i
            continue
        m = _CODE_TOKEN.search(text, i)
        if m is None:
            return
        if m.group() == b"/*":
            depth, start, i = 1, m.start(), m.end()
        elif m.group() == b"//":
            end = text.find(b"\n", m.end())
            i = len(text) if end < 0 else end
            yield "comment", m.start(), i
        else:
            s = _STRING.match(text, m.start())
            if s is None:
                return
            yield "string", s.start(), s.end()
            i = s.end()


#: The header's declarations of the generated includes (:func:`~tsvpov.render.pov.scene.scene_header`).
_HEADER_INCLUDE = re.compile(rb"#declare[ \t]+TSV_(Setup|Head|Hair)File[ \t]*=[ \t]*$")
_GENERATED = {b"Setup": SETUP, b"Head": HEAD, b"Hair": HAIR}


def point_at_copy(text, folder, copy, *, source):
    """``scene.pov``'s text (bytes) with every absolute path inside ``folder`` pointing into
    ``copy`` instead : bytes.

    The header's ``TSV_SetupFile``, ``TSV_HeadFile`` and ``TSV_HairFile`` name the
    copy's ``tsv_setup.inc``, ``tsv_head.inc`` and ``tsv_hair.inc`` wherever they named
    them (a folder that was moved or copied traces as it is). A path under
    :data:`SYSTEM_PATHS` is left as it is; any other absolute path (outside the folder,
    or out of it with ``..``) is refused with :class:`SceneFolderError` naming ``source``
    and its line. Paths are compared as written (``..`` resolved), with ``folder`` as
    given and with its links resolved.
    """
    folder = Path(folder)
    origins = dict.fromkeys(os.path.normpath(str(f)) for f in (folder.absolute(), folder.resolve()))
    out, last = [], 0
    for kind, start, end in _lexemes(text):
        literal = text[start + 1:end - 1]
        if kind != "string" or not literal.startswith(b"/"):
            continue
        path = os.path.normpath(os.fsdecode(literal))
        inside = next((o for o in origins if path == o or path.startswith(o.rstrip("/") + "/")), None)
        header = _HEADER_INCLUDE.search(text, text.rfind(b"\n", 0, start) + 1, start)
        if header is not None and os.path.basename(path) == _GENERATED[header.group(1)]:
            # one of the header's own includes, wherever the folder was when it was written
            out += [text[last:start + 1], os.fsencode(str(Path(copy) / os.path.basename(path)))]
            last = end - 1
        elif inside is not None:
            new = str(copy) + path[len(inside.rstrip("/")):]
            out += [text[last:start + 1], os.fsencode(new)]
            last = end - 1
        elif not path.startswith(SYSTEM_PATHS):
            line = text.count(b"\n", 0, start) + 1
            raise SceneFolderError(
                f"{shown(source, 200)}: line {line} names {shown(os.fsdecode(literal), 120)}, outside the scene folder "
                f"{shown(folder, 200)}; trace renders only the folder's own files and POV-Ray's under /usr. Copy the "
                "file into the folder and name it there, or, for a folder that was moved, write the scene again "
                "with `tsvpov scene` (scene.pov names its includes by absolute path).")
    return b"".join(out) + text[last:] if out else text


#: What a template that never uses ``TSV_Alpha`` does to ``--alpha``.
ALPHA_UNUSED = ("does not use TSV_Alpha, so --alpha leaves every pixel opaque (alpha 1 everywhere); "
                "give its background `transmit TSV_Alpha`, as the default and hair-only templates do.")


def uses_alpha(text):
    """Whether POV-Ray scene text (str or bytes) uses ``TSV_Alpha`` outside its comments."""
    data = text.encode("utf-8", "replace") if isinstance(text, str) else text
    code, last = [], 0
    for kind, start, end in _lexemes(data):
        if kind == "comment":
            code.append(data[last:start])
            last = end
    code.append(data[last:])
    return re.search(rb"\bTSV_Alpha\b", b" ".join(code)) is not None


def trace_size(view, width, height, *, source):
    """The size ``trace`` renders a scene framed for ``view`` at : (width, height, warning).

    Given both, they are used; the warning (else None) says when their aspect is not the
    scene's, as the camera was framed for the scene's and the image is stretched. Given
    one, the other keeps the scene's aspect; given none, the scene's size. A scene that
    says no size is 512 × 512. A size the scene says that is not 1 to :data:`MAX_SIZE` is
    refused (:class:`SceneFolderError`, naming ``source``) unless both are given; so is a
    derived side over :data:`MAX_SIZE`.
    """
    if width is not None and height is not None:
        if view is None or not _sane(view):
            return width, height, None
        if round(width * view.height / view.width) != height and round(height * view.width / view.height) != width:
            return width, height, (f"warning: {width}x{height} is not the aspect of the scene's {view.width}x"
                                   f"{view.height}, which its camera is framed for, so the image is stretched; "
                                   "give only --width or --height to keep the aspect.")
        return width, height, None
    if view is None:
        return width or 512, height or 512, None
    if not _sane(view):
        raise SceneFolderError(f"{shown(source, 200)}: the scene says it is framed for {_side(view.width)} by "
                               f"{_side(view.height)} pixels, not a size from 1 to {MAX_SIZE} a side; give both "
                               "--width and --height, or write the scene again with `tsvpov scene`.")
    if width is None and height is None:
        return view.width, view.height, None
    if width is not None:
        height = max(1, round(width * view.height / view.width))
        name, side = "height", height
    else:
        width = max(1, round(height * view.width / view.height))
        name, side = "width", width
    if side > MAX_SIZE:
        raise SceneFolderError(f"{shown(source, 200)}: at the scene's aspect ({view.width}x{view.height}) that makes "
                               f"the {name} {side:,} pixels, over {MAX_SIZE}; give both --width and --height, or a "
                               "smaller size.")
    return width, height, None


def _sane(view):
    return 1 <= view.width <= MAX_SIZE and 1 <= view.height <= MAX_SIZE


def _side(n):
    return f"{n:,}" if n < 10**12 else "(over 10^12)"


def trace(povray, scene, options, *, source, line_offset=0, frame=None, read=(), progress=None):
    """Trace a scene file with POV-Ray, every pass of ``options``' antialiasing : (h, w, c)
    linear float64 pixels, and the camera rays traced per pixel (None if POV-Ray did not say).

    Each pass renders in a temporary folder of its own; ``scene``'s folder (and ``read``)
    are readable, nothing else is. ``progress`` hears POV-Ray's parse as a share of the
    tokens of ``scene``'s folder (:func:`~tsvpov.render.pov.scene.estimated_tokens`).
    """
    say = progress or (lambda message: None)
    tokens = estimated_tokens(Path(scene).parent) if progress else None
    threads = options.threads or os.cpu_count() or 1
    accumulate = options.aa == "accumulate" and not options.preview
    shifts = subpixel_offsets(options.passes)
    total, rays = None, 0
    for k, (dx, dy) in enumerate(shifts):
        if len(shifts) > 1:
            say(f"POV-Ray pass {k + 1}/{len(shifts)} (accumulation buffer)")
        else:
            say(f"POV-Ray: {options.width}x{options.height}, antialiasing {'off' if options.preview else options.aa}")
        declares = {"TSV_ShiftX": float(dx), "TSV_ShiftY": float(dy)} if accumulate else {}
        if options.alpha:
            declares["TSV_Alpha"] = 1
        if frame is not None:
            declares["TSV_Frame"] = int(frame)
        with temporary_folder("pass") as out:
            log = pov.render(povray, scene, out / "pass.png", width=options.width, height=options.height,
                             threads=threads, antialias=options.antialias, quality=4 if options.preview else 9,
                             source=source, line_offset=line_offset, declares=declares, limits=options.limits,
                             read=read, progress=progress, alpha=options.alpha, tokens=tokens)
            pixels = read_linear(out / "pass.png").astype(np.float64)
        counted = pov.camera_rays(log)
        rays = None if counted is None or rays is None else rays + counted
        total = pixels if total is None else total + pixels
    return total / len(shifts), None if rays is None else rays / (options.width * options.height)
