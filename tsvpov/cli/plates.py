"""The paper's plates, reproduced from the bundled scenes, as panels and contact sheets.

Plate 1: the four-patch hairstyle, each patch's hair in its own colour, and natural.
Plate 2: (a) the reference surface, (b) the 20-tooth comb's paths drawn in yellow over it,
(c) the 4000 strands before combing, (d) after. Plate 3: a strip of frames of the morph.
Plate 4: 7000 hairs combed with 40, 20 and 12 teeth (rows, top to bottom), two variants each.

``tsvpov plates`` (:func:`plates_command`, at the end) draws them.
"""

import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import click
import numpy as np

from tsvpov.anim.frames import animate, FRAME_NAME
from tsvpov.anim.keys import load_animation
from tsvpov.cli.app import main, progress_printer, reports_errors
from tsvpov.cli.options import quiet_option
from tsvpov.geometry.head import head_mesh, Mesh, vertex_normals
from tsvpov.model.build import build, build_from_particles, Combed
from tsvpov.model.comb import Comb
from tsvpov.model.shell import Shell
from tsvpov.render.options import RenderOptions
from tsvpov.render.pov.scene import Overlay
from tsvpov.render.pov.template import resolve_template
from tsvpov.render.still import render_groom
from tsvpov.style.hairstyle import Hairstyle, load
from tsvpov.util.errors import TsvpovError
from tsvpov.util.extras import require
from tsvpov.util.files import atomic_path

SCENES = Path(__file__).resolve().parents[1] / "scenes"  # tsvpov/scenes, a link to the repository's scenes/
PATCH_COLORS = ((0.45, 0.06, 0.05), (0.05, 0.3, 0.07), (0.06, 0.12, 0.45), (0.45, 0.35, 0.03))
SURFACE_COLOR = (0.5, 0.42, 0.3)
TOOTH_COLOR = (1.0, 0.85, 0.0)
LABEL_HEIGHT = 22
TEMPLATE = "default"


def scaled(style: Hairstyle, scale: float) -> Hairstyle:
    """``style`` with its hair count scaled (for small test renders)."""
    if scale == 1.0:
        return style
    return style.with_overrides(hairs=max(len(style.patches), int(round(style.hairs * scale))))


def surface_mesh(shell: Shell, n: int = 48) -> Mesh:
    """The reference surface ``S(s, t)`` as a triangle mesh of ``n × n`` quads."""
    g = np.linspace(0.0, 1.0, n + 1)
    s, t = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    vertices, _, _ = shell.surface.evaluate(s, t)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    faces = np.concatenate([np.stack([a, a + n + 1, a + 1], 1), np.stack([a + 1, a + n + 1, a + n + 2], 1)])
    return Mesh(vertices, vertex_normals(vertices, faces), faces)


def tooth_curves(shell: Shell, comb: Comb, samples: int = 64) -> np.ndarray:
    """World-space tooth paths, a little above the outer surface : (teeth, samples, 3)."""
    t = np.linspace(comb.t_range[0], comb.t_range[1], samples)
    s = np.stack([p(t)[:, 0] for p in comb.paths])
    s = np.clip(s, 0.0, 1.0)
    return shell.to_world(s, t, np.full(s.shape, 1.15))


def _chosen(count, only):
    """Indices of the panels to render: all of ``count``, or those in ``only``."""
    return range(count) if only is None else sorted(set(only))


def _steps(progress, plate, count):
    """``step(label)``, called before each of a plate's ``count`` panels: tells ``progress``
    "Plate n, panel k of count: label" (nothing when ``progress`` is None)."""
    done = [0]

    def step(label):
        done[0] += 1
        if progress:
            progress(f"Plate {plate}, panel {done[0]} of {count}: {label}")

    return step


def plate1(out: str | os.PathLike[str], options: RenderOptions, *, scale: float = 1.0,
           only: Iterable[int] | None = None,
           progress: Callable[[str], object] | None = None) -> list[tuple[str, Path]]:
    style = scaled(load(SCENES / "plate1.toml"), scale)
    colored = replace(style, patches=tuple(replace(p, color=PATCH_COLORS[i % len(PATCH_COLORS)])
                                           for i, p in enumerate(style.patches)))
    panels = [("patches", "each patch its own colour", colored), ("natural", "natural colour and shading", style)]
    chosen = [panels[i] for i in _chosen(2, only)]
    step = _steps(progress, 1, len(chosen))
    return [_panel(out, key, label, s, lambda s=s: build(s), options, step=step, progress=progress)
            for key, label, s in chosen]


def plate2(out: str | os.PathLike[str], options: RenderOptions, *, scale: float = 1.0,
           only: Iterable[int] | None = None,
           progress: Callable[[str], object] | None = None) -> list[tuple[str, Path]]:
    style = scaled(load(SCENES / "plate2.toml"), scale)
    patch = style.patches[0]
    if progress:
        progress("Plate 2: the model, combed once for all four panels")
    groom = build(style)  # (c) takes its initial particles: the hair is combed once
    surface = Overlay(surfaces=((surface_mesh(patch.shell), SURFACE_COLOR),))
    comb = Overlay(surfaces=surface.surfaces,
                   curves=((tooth_curves(patch.shell, patch.combs[0]), 0.006, TOOTH_COLOR),))

    def initial():
        particles = [Combed(groom.stu_initial[groom.patch == i], groom.stu_initial[groom.patch == i],
                            np.zeros(p.hairs, dtype=np.int32)) for i, p in enumerate(style.patches)]
        return build_from_particles(style, particles)

    panels = [
        ("a-surface", "(a) reference surface", groom.without_strands, surface),
        ("b-comb", "(b) the 20-tooth comb", groom.without_strands, comb),
        ("c-initial", "(c) before combing", initial, None),
        ("d-combed", "(d) combed", lambda: groom, None),
    ]
    chosen = [panels[i] for i in _chosen(4, only)]
    step = _steps(progress, 2, len(chosen))
    return [_panel(out, key, label, style, make, options, overlay=overlay, step=step, progress=progress)
            for key, label, make, overlay in chosen]


def plate3(out: str | os.PathLike[str], options: RenderOptions, *, scale: float = 1.0,
           only: Iterable[int] | None = None, frames: int = 6, jobs: int = 1,
           progress: Callable[[str], object] | None = None) -> list[tuple[str, Path]]:
    """Frames of the morph, rendered by the animation machinery into ``out`` itself (with
    its manifest, so that re-running renders only what changed)."""

    anim = load_animation(SCENES / "plate3.toml")
    if scale != 1.0:
        anim = replace(anim, keys=tuple(replace(k, hairstyle=scaled(k.hairstyle, scale)) for k in anim.keys))
    numbers = sorted(set(np.linspace(anim.first, anim.last, frames).round().astype(int).tolist()))
    numbers = [numbers[i] for i in _chosen(len(numbers), only)]

    def frames_done(done, total):
        if progress and done:
            progress(f"Plate 3: {done} of {total} frames")

    if progress:
        progress(f"Plate 3: {len(numbers)} frames of the morph, {jobs} at a time")
    outcome = animate(anim, out, template=resolve_template(TEMPLATE), frames=numbers, options=options, jobs=jobs,
                      progress=frames_done,
                      report=(lambda number, message: progress(f"Plate 3, frame {number}: {message}")) if progress
                      else None)
    if outcome.failed:
        raise TsvpovError("Plate 3: " + "; ".join(f"frame {n}: {m}" for n, m in sorted(outcome.failed.items())))
    return [(f"frame {n}", Path(out) / FRAME_NAME.format(n)) for n in numbers]


def plate4(out: str | os.PathLike[str], options: RenderOptions, *, scale: float = 1.0,
           only: Iterable[int] | None = None,
           progress: Callable[[str], object] | None = None) -> list[tuple[str, Path]]:
    rows = [(teeth, variant, shape) for teeth in (40, 20, 12) for variant, shape in (("a", "gentle stroke"),
                                                                                      ("b", "S stroke"))]
    chosen = [rows[i] for i in _chosen(len(rows), only)]
    step = _steps(progress, 4, len(chosen))
    panels = []
    for teeth, variant, shape in chosen:
        style = scaled(load(SCENES / f"plate4-{teeth}{variant}.toml"), scale)
        panels.append(_panel(out, f"{teeth}{variant}", f"{teeth} teeth, {shape}", style, lambda s=style: build(s),
                             options, step=step, progress=progress))
    return panels


PLATES = {1: (plate1, 2), 2: (plate2, 4), 3: (plate3, 6), 4: (plate4, 2)}


def _panel(out, key, label, style, make, options, *, overlay=None, step=None, progress=None):
    """Render one panel, the groom of ``style`` that ``make()`` builds : (label, path).

    ``step(label)`` is told first; ``progress`` then hears the render's own stages (its
    shading and POV-Ray's progress).
    """
    if step is not None:
        step(label)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{key}.png"
    render_groom(make(), style.render, path, options, template=resolve_template(TEMPLATE),
                 head=head_mesh(style.render.head, source=style.source), overlay=overlay, progress=progress)
    return label, path


def contact_sheet(panels: Sequence[tuple[str, str | os.PathLike[str]]], columns: int,
                  output: str | os.PathLike[str], *, title: str) -> None:
    """Paste panels on a grid, each labelled underneath, with a title on top."""
    oiio = require("OpenImageIO")

    images = [oiio.ImageBuf(str(p)) for _, p in panels]
    w, h = images[0].spec().width, images[0].spec().height
    rows = -(-len(images) // columns)
    sheet = oiio.ImageBuf(oiio.ImageSpec(columns * w, LABEL_HEIGHT + rows * (h + LABEL_HEIGHT), 3, "uint8"))
    oiio.ImageBufAlgo.fill(sheet, (0.08, 0.08, 0.08))
    size = max(10, min(16, w // 16))
    oiio.ImageBufAlgo.render_text(sheet, 6, LABEL_HEIGHT - 6, title, size, "", (1, 1, 1))
    for k, ((label, _), img) in enumerate(zip(panels, images)):
        x, y = (k % columns) * w, LABEL_HEIGHT + (k // columns) * (h + LABEL_HEIGHT)
        oiio.ImageBufAlgo.paste(sheet, x, y, 0, 0, img)
        oiio.ImageBufAlgo.render_text(sheet, x + 6, y + h + LABEL_HEIGHT - 6, label, size, "", (0.9, 0.9, 0.9))
    with atomic_path(output) as tmp:
        if not sheet.write(str(tmp)):
            raise TsvpovError(f"{output}: cannot write the contact sheet ({sheet.geterror()}).")


def plates(out: str | os.PathLike[str], which: Sequence[int] = (1, 2, 3, 4), *, size: int = 512, scale: float = 1.0,
           jobs: int = 1, progress: Callable[[str], object] | None = None) -> dict[int, list[tuple[str, Path]]]:
    """Render the plates into ``out``: ``plateN.png`` contact sheets, panels in ``plateN/``.

    ``progress`` is told each plate, each panel before it is made, and the panel's render's
    own progress (shading, POV-Ray's parsing and tracing); Plate 3's frames as they finish.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    options = RenderOptions(width=size, height=size)
    made = {}
    for k, n in enumerate(which):
        make, columns = PLATES[n]
        if progress:
            progress(f"Plate {n} ({k + 1} of {len(which)} plates)")
        kwargs: dict[str, Any] = {"jobs": jobs} if n == 3 else {}  # Plate 3 alone takes jobs
        panels = make(out / f"plate{n}", options, scale=scale, progress=progress, **kwargs)
        contact_sheet(panels, columns, out / f"plate{n}.png", title=f"Plate {n}")
        made[n] = panels
    return made


@main.command("plates")
@reports_errors
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder for plate1.png … plate4.png (contact sheets) and the panels in plateN/.")
@click.option("--plates", "which", default="1,2,3,4", show_default=True, metavar="LIST",
              help="Which plates, e.g. 2 or 1,4.")
@click.option("--size", type=click.IntRange(16, 4096), default=512, show_default=True,
              help="Panel width and height in pixels.")
@click.option("--jobs", type=click.IntRange(1, 256), default=1, show_default=True,
              help="Frames of Plate 3 rendered at once.")
@quiet_option
def plates_command(output, which, size, jobs, quiet):
    """Reproduce the paper's plates from the bundled scenes.

    Plate 1: the four-patch hairstyle, per-patch colours and natural. Plate 2: (a) the
    reference surface, (b) the comb's tooth paths, (c) before and (d) after combing.
    Plate 3: frames of the morph. Plate 4: 40, 20 and 12 teeth, two variants each.
    """
    try:
        chosen = sorted({int(x) for x in which.split(",") if x.strip()})
    except ValueError:
        raise click.BadParameter(f"{which!r}: give plate numbers like 1,2", param_hint="'--plates'") from None
    if not chosen or any(n not in PLATES for n in chosen):
        raise click.BadParameter(f"{which!r}: the plates are {', '.join(map(str, PLATES))}", param_hint="'--plates'")
    start = time.perf_counter()
    plates(output, chosen, size=size, jobs=jobs, progress=progress_printer(quiet))
    if not quiet:
        click.echo(f"wrote {', '.join(f'{output}/plate{n}.png' for n in chosen)} in {time.perf_counter() - start:.0f} s")
