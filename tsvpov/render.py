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
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .constants import INV_GOLDEN
from .errors import TsvpovError
from .files import check_output, temporary_folder
from .image import read_linear, require_images, write_image
from .pov import povray as pov
from .pov.scene import HEADER_LINES, SCENE, STRAND_FORMS, View, write_scene
from .shadowmap import SHADOW_MODES
from .shading import SHADING_MODES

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
    shading : one of :data:`~tsvpov.shading.SHADING_MODES`, or None
        None: the hairstyle's ``render.model``.
    shadow : one of :data:`~tsvpov.shadowmap.SHADOW_MODES`, or None
        None: the hairstyle's ``render.shadow``.
    strands : one of :data:`~tsvpov.pov.scene.STRAND_FORMS`
    simplify : float
        Pixels: with ``segments``, samples that close to the straight line between their
        neighbours (and their colour to the blend) are not written; 0 writes every sample.
    cull : bool
        Leave out the hair the head hides from the camera, where that changes nothing
        (baked shading; :mod:`~tsvpov.pov.visibility`).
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
        """The :class:`~tsvpov.pov.povray.Limits` of each POV-Ray run."""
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


def trace_folder(folder, output, options=RenderOptions(), *, progress=None):
    """``tsvpov trace``: render a scene folder from ``tsvpov scene`` into the image ``output``,
    in the same sandbox and with the same options as ``render``.

    Returns
    -------
    dict
        Seconds spent: ``povray``; ``rays_per_pixel``.
    """
    folder = Path(folder).resolve()
    scene = folder / SCENE
    if not scene.is_file():
        raise TsvpovError(f"{folder}: has no {SCENE}; write a scene folder with `tsvpov scene HAIRSTYLE -o "
                          f"{folder}` first.")
    check_output(output, kind="image")
    require_images()
    povray = pov.find_povray()
    t0 = time.perf_counter()
    pixels, rays = trace(povray, scene, options, source=str(scene), progress=progress)
    seconds = time.perf_counter() - t0
    write_image(output, pixels)
    return {"povray": seconds, "rays_per_pixel": rays}


def trace(povray, scene, options, *, source, line_offset=0, frame=None, read=(), progress=None):
    """Trace a scene file with POV-Ray, every pass of ``options``' antialiasing : (h, w, c)
    linear float64 pixels, and the camera rays traced per pixel (None if POV-Ray did not say).

    Each pass renders in a temporary folder of its own; ``scene``'s folder (and ``read``)
    are readable, nothing else is.
    """
    say = progress or (lambda message: None)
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
                             read=read, progress=progress, alpha=options.alpha)
            pixels = read_linear(out / "pass.png").astype(np.float64)
        counted = pov.camera_rays(log)
        rays = None if counted is None or rays is None else rays + counted
        total = pixels if total is None else total + pixels
    return total / len(shifts), None if rays is None else rays / (options.width * options.height)
