"""The pipeline, composed in one place:

    hairstyle ─▶ build (§2–4.2) ─▶ shade (§4.3) ─▶ scene ─▶ trace ─▶ image (─▶ frames)

Each arrow is one stage's function; this module only passes one stage's results to the
next. The command line (stills, scene folders), :mod:`tsvpov.cli.plates` and
:mod:`tsvpov.anim.frames` (one frame per worker) all render through :func:`render_groom`, so a still and an animation
frame are made the same way.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tsvpov.model.build import Groom, build, build_from_particles
from tsvpov.util.files import POV_PATH, OutputError, UnsafePath, check_output, describe_os_error, staging_folder, temporary_folder
from tsvpov.geometry.head import Mesh, head_mesh
from tsvpov.render.image import require_images
from tsvpov.render.pov.povray import find_povray
from tsvpov.render.pov.scene import Overlay, Setup
from tsvpov.render.pov.template import Template
from tsvpov.util.progress import meter
from tsvpov.render.trace import render_written, write_render_folder
from tsvpov.render.options import RenderOptions
from tsvpov.render.tiles import render_tiles, tile_count, tileable, untileable
from tsvpov.shade.fibre import absorption, forward_loss
from tsvpov.shade.lights import per_sample
from tsvpov.shade.shading import BAKED, StrandColors, shade
from tsvpov.shade.shadowmap import light_paths
from tsvpov.shade.skin import SKIN_DIFFUSE, skin_grid, skin_shadow
from tsvpov.shade.sky import sky_visibility
from tsvpov.style.hairstyle import Hairstyle, RenderSettings

if TYPE_CHECKING:  # the animation stage, after this one, hands its frames to render_frame
    from tsvpov.anim.interpolate import Frame


def scene_setup(settings: RenderSettings) -> Setup:
    """The :class:`~tsvpov.render.pov.scene.Setup` of a hairstyle's ``[render]`` settings."""
    return Setup(settings.camera, settings.lights, settings.background, settings.head_color)


def shade_groom(groom: Groom, settings: RenderSettings, mode: str | None = None, *, shadow: str | None = None,
                head: Mesh | None = None, on_skin: bool = True,
                progress: Callable[[str], object] | None = None) -> StrandColors:
    """§4.3 for a built groom under a hairstyle's camera and lights : StrandColors.

    ``mode`` and ``shadow`` default to the hairstyle's ``render.model`` and
    ``render.shadow``; with ``shadow = "lights"`` the hair and ``head`` shadow each light
    (:mod:`tsvpov.shade.shadowmap`), for the modes that bake their lighting, and, with
    ``on_skin`` (a template that lays it on the head), the hair shadows the head
    (:mod:`tsvpov.shade.skin`). ``progress`` is told
    each step and, every few seconds, its share done and the time left.
    """
    say = progress or (lambda message: None)
    mode = mode or settings.model
    paths = sky = grid = skin = None
    base = groom.base_colors()
    if (shadow or settings.shadow) == "lights" and mode in BAKED:
        say(f"shadow maps: {len(settings.lights)} light(s), {groom.n_strands:,} strands")
        # what one hair crossed stops: the fibre model's own, by colour, or Kajiya-Kay's setting
        loss = (forward_loss(absorption(per_sample(base), settings.fibre.azimuthal), settings.fibre)
                if mode == "fibre" else np.full(1, settings.hair_opacity))
        hair = mode == "fibre" or settings.hair_opacity > 0.0
        # the skin the hair can shadow, read on the same maps (its shadow on the head)
        grid = skin_grid(head, groom.points) if on_skin and head is not None and hair and groom.n_strands else None
        # the sky's grid beside the lights' maps: they need nothing of each other, and the
        # maps leave a core idle when the lights do not share out evenly
        with ThreadPoolExecutor(max_workers=1) as pool:
            sky_job = pool.submit(sky_visibility, groom.points, groom.radius, loss, head=head,
                                  thickness=groom.thickness, progress=meter(progress, "sky"))
            paths = light_paths(groom.points, groom.radius, settings.lights, head=head, hair=hair,
                                thickness=groom.thickness,
                                probes=None if grid is None else grid.points,
                                progress=meter(progress, "shadow maps"))
            sky = sky_job.result()
        # free hairs: local illumination, as §5 has them
        paths.crossings[groom.free], paths.head[groom.free] = 0.0, 1.0
        sky.seen[groom.free], sky.towards[groom.free] = 1.0, 0.0
        if grid is not None and paths.probes is not None:
            say("the hair's shadow on the skin")
            # to skin beyond it a fibre is opaque: what it sends on through itself leaves the
            # straight way (TT spreads it by tens of degrees), out of the narrow shadow of a
            # lock; Kajiya-Kay's hairs stop what the hairstyle says
            skin = skin_shadow(grid, paths.probes.crossings[:, 0], paths.probes.head[:, 0], settings.lights,
                               np.ones(3) if mode == "fibre" else np.full(3, settings.hair_opacity))
    if groom.n_strands:
        say(f"shading: {mode}, {groom.n_strands:,} strands")
    colors = shade(groom.points, base, groom.shadow, mode, eye=settings.camera.location,
                   lights=settings.lights, constants=settings.shading, fibre_constants=settings.fibre,
                   paths=paths, sky=sky, hair_opacity=settings.hair_opacity, skin=skin_radiance(settings),
                   seed=groom.seed, tone=settings.tone, progress=meter(progress, "shading"))
    return colors if skin is None else replace(colors, on_skin=skin)


def skin_radiance(settings: RenderSettings) -> tuple[float, float, float]:
    """About how bright the head looks from the hair around it: its colour lit by the sky and
    by each light over the side that faces it (a quarter, on average over a sphere)."""
    fibre = settings.fibre
    lit = fibre.ambient + 0.25 * np.sum([light.color for light in settings.lights], axis=0)
    rgb = SKIN_DIFFUSE * np.asarray(settings.head_color) * lit
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]))


def render_groom(groom: Groom, settings: RenderSettings, output: str | os.PathLike[str],
                 options: RenderOptions = RenderOptions(), *, template: Template, head: Mesh | None,
                 frame: int | None = None, overlay: Overlay | None = None, scheduler: str | None = None,
                 progress: Callable[[str], object] | None = None) -> dict[str, float | None]:
    """Shade a built groom and render it into the image ``output``: in tiles
    (:mod:`tsvpov.render.tiles`, on Dask's workers with ``scheduler``) where
    ``options.tiles`` asks and the hair allows, else whole.

    The strands and their colours are let go of once the scene is written, so that POV-Ray
    has their memory (if the caller keeps no reference to ``groom``).

    Returns
    -------
    dict
        Seconds spent: ``shade``, ``emit``, ``povray``.
    """
    t0 = time.perf_counter()
    colors = shade_groom(groom, settings, options.shading, shadow=options.shadow, head=head,
                         on_skin=template.shadows_skin, progress=progress)
    shaded = time.perf_counter() - t0
    if frame is None and overlay is None and options.tiles != 1:
        jobs = options.tile_jobs or os.cpu_count() or 1
        count = tile_count(options.tiles, groom.n_strands * max(groom.points.shape[1] - 1, 0), jobs)
        if count > 1 and tileable(colors, template, head, options.strands):
            return {"shade": shaded, **render_tiles(groom, colors, scene_setup(settings), output, options,
                                                    template=template, head=head, count=count, scheduler=scheduler,
                                                    progress=progress)}
        # said where tiles were asked for, or where one POV-Ray will hold more than a tile would
        if count > 1 and (options.tiles > 1 or count > jobs) and progress is not None:
            progress("traced whole, not in tiles: " + untileable(colors, template, head, options.strands))
    if scheduler is not None and progress is not None:
        progress("traced here, whole: --scheduler sends only tiles to Dask, and this still is not in tiles")
    scene, what = [groom, colors], f"{groom.n_strands} strands"
    del groom, colors

    def write(work):
        write_render_folder(work, *scene, scene_setup(settings), options, template=template, head=head,
                            overlay=overlay)
        scene.clear()

    times = render_written(write, output, options, template=template, frame=frame, progress=progress, what=what)
    return {"shade": shaded, **times}


def render_still(style: Hairstyle, output: str | os.PathLike[str], options: RenderOptions = RenderOptions(), *,
                 template: Template, scheduler: str | None = None,
                 progress: Callable[[str], object] | None = None,
                 built: Callable[[Groom], object] | None = None) -> dict[str, float | None]:
    """``tsvpov render``: build ``style`` and render it into ``output``.

    What can fail before the work (a missing OpenImageIO or POV-Ray, a bad head mesh)
    fails first. ``built`` is handed the groom once the model has built it, before the
    shading (the command line's warnings look at it there).

    Returns
    -------
    dict
        Seconds spent: ``build``, ``shade``, ``emit``, ``povray``, ``total``.
    """
    start = time.perf_counter()
    check_output(output, kind="image")
    require_images()
    find_povray()
    head = head_mesh(style.render.head, source=style.source)
    seconds = []

    def timed_build():
        groom = build(style, head=head, progress=progress)
        seconds.append(time.perf_counter() - start)
        if built is not None:
            built(groom)
        return groom

    # no reference to the groom is kept here, so that render_groom can let go of it
    times = render_groom(timed_build(), style.render, output, options, template=template, head=head,
                         scheduler=scheduler, progress=progress)
    return {"build": seconds[0], **times, "total": time.perf_counter() - start}


def write_scene_folder(style: Hairstyle, folder: str | os.PathLike[str], options: RenderOptions = RenderOptions(),
                       *, template: Template, progress: Callable[[str], object] | None = None) -> None:
    """``tsvpov scene``: the scene files in ``folder`` (created if missing, files replaced).

    They are written to a staging folder beside it and moved in once all are written.
    """
    folder = Path(folder).resolve()
    if not folder.parent.is_dir():
        raise OutputError(f"{folder}: the folder {folder.parent} does not exist; create it first.")
    if not POV_PATH.fullmatch(str(folder)):
        raise UnsafePath(f"{folder}: POV-Ray cannot open files in this folder: its path must be plain ASCII "
                          "without quotes or backslashes (it is written into the scene). Choose another folder.")
    head = head_mesh(style.render.head, source=style.source)
    groom = build(style, head=head, progress=progress)
    colors = shade_groom(groom, style.render, options.shading, shadow=options.shadow, head=head,
                         on_skin=template.shadows_skin,
                         progress=progress)
    with staging_folder(folder) as staging:
        write_render_folder(staging, groom, colors, scene_setup(style.render), options, template=template,
                            head=head, folder=folder)
        try:
            folder.mkdir(exist_ok=True)
            for f in sorted(staging.iterdir()):
                os.replace(f, folder / f.name)
        except OSError as e:
            raise OutputError(describe_os_error(e, folder)) from None


def render_frame(frame: Frame, options: RenderOptions, *, template: Template, head: Mesh | None,
                 progress: Callable[[str], object] | None = None) -> bytes:
    """One animation frame, on whichever process runs this : the PNG's bytes.

    ``frame`` (:class:`~tsvpov.anim.interpolate.Frame`) carries the interpolated hairstyle and
    particles; ``head`` is the head mesh already posed for it; ``progress`` gets POV-Ray's
    progress messages.
    """
    with temporary_folder("frame") as tmp:
        out = tmp / "frame.png"
        render_groom(build_from_particles(frame.style, list(frame.particles), head=head, free=frame.free),
                     frame.style.render, out, options, template=template, head=head, frame=frame.number,
                     progress=progress)
        return out.read_bytes()
