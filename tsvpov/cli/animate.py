"""The commands of animations: ``animate`` (frames into a folder, resumable, optionally a
video) and ``encode`` (a folder of frames into a video)."""

import contextlib
import sys
import time
from pathlib import Path

import click

from tsvpov.anim.frames import MANIFEST, animate as render_frames, check_frames, existing_frames, frames_fps
from tsvpov.anim.video import DEFAULT_FPS, VIDEO_FORMATS, check_fps, check_frame_files, encode as encode_video
from tsvpov.cli.app import main, reports_errors
from tsvpov.cli.options import (animation_frames, budget_option, frames_option, jobs_option, quiet_option,
                                render_options, scheduler_option, suffix, template_option)
from tsvpov.cli.report import warn_inside, warn_orientation
from tsvpov.util.budget import check_animation


@main.command()
@reports_errors
@click.argument("animation", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder for frame_0001.png, frame_0002.png, … and manifest.json.")
@frames_option
@jobs_option
@scheduler_option
@render_options(size=True, quality={"alpha": False}, look=True, povray={"threads": False})
@template_option
@click.option("--overwrite", is_flag=True, help="Render every frame again, even those already done.")
@click.option("--video", type=click.Path(dir_okay=False, path_type=Path), callback=suffix(VIDEO_FORMATS),
              help="Also assemble the frames into this .mp4 or .gif.")
@click.option("--fps", type=click.FloatRange(0.1, 1000), help="Video frame rate (default: the animation's fps).")
@budget_option
@quiet_option
def animate(animation, output, frame_spec, jobs, scheduler, options, template, overwrite, video, fps, quiet):
    """Render the frames of ANIMATION into the folder OUTPUT.

    Re-running renders only frames that are missing or whose inputs changed (see
    OUTPUT/manifest.json); an interrupted run loses nothing but the frames in flight.
    A frame that fails is reported with POV-Ray's message while the others render; the
    exit status is then 1.
    """
    anim, frames, limits = animation_frames(animation, frame_spec)
    check_animation(anim, limits, options, frames=frames)
    if not quiet:
        for style in {k.hairstyle.source: k.hairstyle for k in anim.keys}.values():
            warn_orientation(style)
            warn_inside(style)
    total = len(frames) if frames else anim.last - anim.first + 1
    bar = (click.progressbar(length=total, label="frames", show_eta=True, show_pos=True, file=sys.stderr)
           if not quiet else contextlib.nullcontext())
    start = time.perf_counter()

    def report(number, message):  # POV-Ray's progress on one frame, above the bar
        click.echo(("\r\x1b[K" if sys.stderr.isatty() else "") + f"frame {number}: {message}", err=True)
        bar.render_progress()

    with bar:
        outcome = render_frames(anim, output, template=template, frames=frames, options=options, jobs=jobs,
                                scheduler=scheduler, overwrite=overwrite, progress=None if quiet else (lambda done, n: bar.update(done - bar.pos)),
                      report=None if quiet else report)
    if not quiet and outcome.skipped:
        click.echo(f"{len(outcome.skipped)} frame(s) were already up to date.", err=True)
    if video is not None and not outcome.failed:
        chosen = [(n, p) for n, p in existing_frames(output) if frames is None or n in frames]
        check_frames(output, chosen)
        encode_video([p for _, p in chosen], video, fps=fps or anim.fps)
    if not quiet:
        click.echo(f"{len(outcome.rendered)} frame(s) rendered into {output} in {time.perf_counter() - start:.1f} s"
                   + (f"; video {video}" if video is not None and not outcome.failed else ""))
    if outcome.failed:
        lines = "\n".join(f"  frame {n}: {m}" for n, m in sorted(outcome.failed.items()))
        raise click.ClickException(f"{len(outcome.failed)} of {len(outcome.failed) + len(outcome.rendered)} "
                                   f"frame(s) failed (the others are in {output}):\n{lines}")


@main.command()
@reports_errors
@click.argument("folder", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              callback=suffix(VIDEO_FORMATS), help="The video: .mp4 (H.264) or .gif.")
@click.option("--fps", type=click.FloatRange(0.1, 1000),
              help=f"Frame rate (default: the animation's, from FOLDER/manifest.json; {DEFAULT_FPS:g} "
                   "without one).")
def encode(folder, output, fps):
    """Assemble the frames already in FOLDER (frame_0001.png, …) into a video."""
    fps = fps or check_fps(frames_fps(folder) or DEFAULT_FPS, source=str(folder / MANIFEST))
    found = existing_frames(folder)
    check_frame_files([p for _, p in found])  # before anything opens them
    check_frames(folder, found)
    encode_video([p for _, p in found], output, fps=fps)
    click.echo(f"wrote {output}: {len(found)} frames at {fps:g} fps")
