"""§4.3 and §6, the render stage's last step: a written scene → POV-Ray → image.

:func:`render_written` has a caller's function write the scene files into a temporary
folder of its own (parallel renders never share a file), traces them with POV-Ray in every
antialiasing pass the :class:`~tsvpov.render.options.RenderOptions` ask for, and renames the
image into place only when complete. It builds nothing and reads no hairstyle.
"""

from __future__ import annotations

import ctypes
import os
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tsvpov.geometry.head import Mesh
from tsvpov.render.image import read_linear, require_images, write_image
from tsvpov.render.options import RenderOptions
from tsvpov.render.pov import povray as pov
from tsvpov.render.pov.scene import HEADER_LINES, SCENE, Overlay, Setup, View, estimated_tokens, write_scene
from tsvpov.render.pov.template import Template
from tsvpov.shade.shading import StrandColors
from tsvpov.util.constants import INV_GOLDEN
from tsvpov.util.files import check_output, temporary_folder

if TYPE_CHECKING:  # built by the model stage, which this one does not import
    from tsvpov.model.build import Groom


def subpixel_offsets(n: int) -> np.ndarray:
    """``n`` sub-pixel shifts in ``[-½, ½)²``, evenly spread (a rank-1 lattice); (0, 0) for n = 1."""
    i = np.arange(n)
    return np.stack([(i + 0.5) / n - 0.5, (i * INV_GOLDEN + 0.5) % 1.0 - 0.5], axis=1)


def write_render_folder(directory: str | os.PathLike[str], groom: Groom, colors: StrandColors, setup: Setup,
                        options: RenderOptions, *, template: Template, head: Mesh | None,
                        folder: str | os.PathLike[str] | None = None, overlay: Overlay | None = None) -> Path:
    """The scene files of a render in ``directory``: ``scene.pov`` and its includes."""
    return write_scene(directory, groom, colors, setup, template=template, view=View(options.width, options.height),
                       strands=options.strands, head=head, folder=folder, overlay=overlay, simplify=options.simplify,
                       cull=options.cull)


def release_memory() -> None:
    """Hand the memory this process freed back to the system (glibc keeps freed blocks for
    reuse), so that POV-Ray, which runs next, can have it."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: nothing to do
        pass


def render_written(write: Callable[[Path], object], output: str | os.PathLike[str],
                   options: RenderOptions = RenderOptions(), *, template: Template, frame: int | None = None,
                   progress: Callable[[str], object] | None = None, what: str = "hair") -> dict[str, float | None]:
    """Trace the scene that ``write(folder)`` writes into a temporary folder and write the
    image ``output`` (its extension names the format).

    ``write`` is called once, before POV-Ray starts, so a caller may let go of the strands
    once they are written. ``template`` is the resolved template (its path names the lines
    of POV-Ray's errors); ``frame`` is declared to it as ``TSV_Frame`` (animations);
    ``progress`` (callable(str) or None) hears each step; ``what`` says what is written.

    Returns
    -------
    dict
        Seconds spent: ``emit``, ``povray`` (all passes); ``rays_per_pixel``, the camera rays
        POV-Ray traced per pixel of the image (all passes).
    """
    say = progress or (lambda message: None)
    output = Path(output)
    check_output(output, kind="image")
    require_images()
    povray = pov.find_povray()
    times: dict[str, float | None] = {}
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


def trace(povray: pov.PovRay, scene: str | os.PathLike[str], options: RenderOptions, *, source: str | None,
          line_offset: int = 0, frame: int | None = None, read: Iterable[str | os.PathLike[str]] = (),
          progress: Callable[[str], object] | None = None, region: tuple[int, int, int, int] | None = None,
          threads: int | None = None, cancel: threading.Event | None = None) -> tuple[np.ndarray, float | None]:
    """Trace a scene file with POV-Ray, every pass of ``options``' antialiasing : (h, w, c)
    linear float64 pixels, and the camera rays traced per pixel (None if POV-Ray did not say).

    With ``region`` (x0, y0, x1, y1), only those pixels of the ``options``' image are
    traced, and returned: (y1 − y0, x1 − x0, c). ``threads`` overrides ``options.threads``;
    ``cancel``, set from another thread, stops POV-Ray (:class:`~.povray.PovRayCancelled`).

    Each pass renders in a temporary folder of its own; ``scene``'s folder (and ``read``)
    are readable, nothing else is. ``progress`` hears POV-Ray's parse as a share of the
    tokens of ``scene``'s folder (:func:`~tsvpov.render.pov.scene.estimated_tokens`).
    """
    say = progress or (lambda message: None)
    tokens = estimated_tokens(Path(scene).parent) if progress else None
    threads = threads or options.threads or os.cpu_count() or 1
    accumulate = options.aa == "accumulate" and not options.preview
    shifts = subpixel_offsets(options.passes)
    total: np.ndarray | None = None
    rays: int | None = 0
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
            log = pov.run_povray(povray, scene, out / "pass.png", width=options.width, height=options.height,
                             threads=threads, antialias=options.antialias, quality=4 if options.preview else 9,
                             source=source, line_offset=line_offset, declares=declares, limits=options.limits,
                             read=read, progress=progress, alpha=options.alpha, tokens=tokens, region=region,
                             cancel=cancel)
            pixels = read_linear(out / "pass.png")
            if region is not None:
                pixels = pixels[region[1]:region[3], region[0]:region[2]]
            pixels = pixels.astype(np.float64)
        counted = pov.camera_rays(log)
        rays = None if counted is None or rays is None else rays + counted
        total = pixels if total is None else total + pixels
    assert total is not None  # options.passes >= 1: at least one pass
    return total / len(shifts), None if rays is None else rays / (total.shape[0] * total.shape[1])
