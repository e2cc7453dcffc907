"""§4.3 and §6, rendering: hairstyle → model → POV-Ray scene → image.

Every render runs in a temporary folder of its own (parallel renders never share a file),
and the image is renamed into place only when complete.

Antialiasing, three ways:

``adaptive``
    POV-Ray's adaptive supersampling, jitter off: deterministic.
``accumulate``
    The paper's accumulation buffer (§4.3): ``samples`` renders, each with the image plane
    shifted by a different sub-pixel offset, averaged in linear floating point.
``off``
    One ray per pixel.
"""

import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import TsvpovError
from .image import read_linear, write_image
from .pov import povray as pov
from .pov.scene import HEADER_LINES, View, write_scene

AA_MODES = ("adaptive", "accumulate", "off")
TEMPLATES = Path(__file__).parent / "templates"  # a link to the repository's templates/
_INV_GOLDEN = (5 ** 0.5 - 1) / 2


@dataclass(frozen=True)
class RenderOptions:
    """How to render; the defaults are the CLI's."""

    width: int = 512
    height: int = 512
    threads: int = 0  # 0: one per core
    preview: bool = False
    aa: str = "adaptive"
    samples: int = 8
    shading: str = "kajiya-kay"
    strands: str = "segments"
    template: str = "default"


def bundled_templates():
    """Bundled templates by name : dict of str to Path."""
    return {p.stem: p for p in sorted(TEMPLATES.glob("*.pov"))}


def template_path(template):
    """A bundled template's name, or a path to a POV-Ray scene file."""
    bundled = bundled_templates()
    if template in bundled:
        return bundled[template]
    path = Path(template)
    if not path.is_file():
        names = ", ".join(bundled) or "none found"
        raise TsvpovError(f"template {template!r} is neither a bundled template ({names}) nor a file.")
    return path


def subpixel_offsets(n):
    """``n`` sub-pixel shifts in ``[-½, ½)²``, evenly spread (a rank-1 lattice); (0, 0) for n = 1."""
    i = np.arange(n)
    return np.stack([(i + 0.5) / n - 0.5, (i * _INV_GOLDEN + 0.5) % 1.0 - 0.5], axis=1)


def head_mesh(settings):
    from .head import default_head, load_head

    if settings.head is None:
        return None
    return default_head() if settings.head == "default" else load_head(settings.head)


def write_scene_files(style, groom, directory, options, *, folder=None, head="style", overlay=None):
    """The render folder's files: ``scene.pov`` (the template) and the generated includes.

    ``head`` is a Mesh, None, or "style" for the one the hairstyle names.
    """
    return write_scene(directory, groom, style.render, template=template_path(options.template),
                       view=View(options.width, options.height), shading=options.shading,
                       strands=options.strands, head=head_mesh(style.render) if head == "style" else head,
                       folder=folder, overlay=overlay)


def write_scene_folder(style, folder, options=RenderOptions(), *, progress=None):
    """``tsvpov scene``: the scene files in ``folder`` (created if missing, files replaced).

    They are written to a staging folder beside it and moved in once all are written.
    """
    from .build import build

    folder = Path(folder).resolve()
    if not folder.parent.is_dir():
        raise TsvpovError(f"{folder}: the folder {folder.parent} does not exist; create it first.")
    groom = build(style, progress=progress)
    with tempfile.TemporaryDirectory(dir=folder.parent, prefix=f".{folder.name}.") as staging:
        write_scene_files(style, groom, staging, options, folder=folder)
        folder.mkdir(exist_ok=True)
        for f in sorted(Path(staging).iterdir()):
            os.replace(f, folder / f.name)


def render(style, output, options=RenderOptions(), *, progress=None, particles=None, head="style", frame=None,
           overlay=None, groom=None):
    """Build, emit and render ``style`` into the image ``output``.

    ``particles`` (per-patch :class:`~tsvpov.build.Combed`) and ``head`` (a Mesh, None, or
    "style") let an animation frame give its interpolated particles and posed head;
    ``frame`` is declared to the template as ``TSV_Frame``. ``overlay`` adds geometry (for
    figures); ``groom`` renders given strands instead of building them.

    Returns
    -------
    dict
        Seconds spent: ``build``, ``emit``, ``povray`` (all passes), ``total``.
    """
    from .build import build

    say = progress or (lambda message: None)
    output = Path(output)
    if not output.parent.is_dir():
        raise TsvpovError(f"{output}: the folder {output.parent} does not exist; create it first.")
    povray = pov.find_povray()
    template = template_path(options.template)
    threads = options.threads or os.cpu_count() or 1
    times = {}
    start = time.perf_counter()
    if groom is None:
        groom = build(style, progress=progress, particles=particles)
    times["build"] = time.perf_counter() - start
    with tempfile.TemporaryDirectory(prefix="tsvpov-render-") as work:
        say(f"writing the POV-Ray scene ({groom.n_strands} strands, {options.strands})")
        t0 = time.perf_counter()
        write_scene_files(style, groom, work, options, head=head, overlay=overlay)
        times["emit"] = time.perf_counter() - t0
        accumulate = options.aa == "accumulate" and not options.preview
        shifts = subpixel_offsets(options.samples) if accumulate else np.zeros((1, 2))
        total = None
        t0 = time.perf_counter()
        for k, (dx, dy) in enumerate(shifts):
            if len(shifts) > 1:
                say(f"POV-Ray pass {k + 1}/{len(shifts)} (accumulation buffer)")
            else:
                say(f"POV-Ray: {options.width}x{options.height}, antialiasing {'off' if options.preview else options.aa}")
            name = f"pass{k:03d}.png"
            declares = {"TSV_ShiftX": float(dx), "TSV_ShiftY": float(dy)} if accumulate else {}
            if frame is not None:
                declares["TSV_Frame"] = int(frame)
            pov.render(povray, work, scene="scene.pov", output=name, width=options.width, height=options.height,
                       threads=threads, antialias=options.aa == "adaptive" and not options.preview,
                       quality=4 if options.preview else 9, source=str(template), line_offset=HEADER_LINES,
                       declares=declares)
            pixels = read_linear(Path(work) / name).astype(np.float64)
            total = pixels if total is None else total + pixels
        times["povray"] = time.perf_counter() - t0
        write_image(output, total / len(shifts))
    times["total"] = time.perf_counter() - start
    return times
