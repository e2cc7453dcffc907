"""The command line's shared options, declared once, and what they turn into.

Commands take their options in groups: the image's size, its quality (antialiasing), the
look of the strands, POV-Ray's limits, the budgets, a hairstyle's overrides.
:func:`render_options` puts the groups a command takes on it and hands the command one
:class:`~tsvpov.render.options.RenderOptions` made from them, whose defaults are the
options' defaults.
"""

import functools
from collections.abc import Callable, Collection
from dataclasses import fields
from pathlib import Path
from typing import Any, TypeVar

import click

from tsvpov.anim.frames import FrameRangeError, parse_frames
from tsvpov.render.workers import check_scheduler
from tsvpov.anim.keys import Animation, load_animation
from tsvpov.render.image import FORMAT_HELP as IMAGE_FORMAT_HELP, FORMATS as IMAGE_FORMATS
from tsvpov.render.options import AA_MODES, MAX_SAMPLES, MAX_SIZE, MAX_TILES, RenderOptions
from tsvpov.render.pov.povray import MIN_MEMORY, format_size, parse_size
from tsvpov.render.pov.scene import STRAND_FORMS
from tsvpov.render.pov.template import TemplateError, resolve_template
from tsvpov.shade.shading import SHADING_MODES
from tsvpov.shade.shadowmap import SHADOW_MODES
from tsvpov.style.hairstyle import Hairstyle, load
from tsvpov.render.tiles import povray_share
from tsvpov.util.budget import Limits, check_hairstyle
from tsvpov.util.constants import MAX_HAIRS, MAX_SEED
from tsvpov.util.errors import shown

#: A click command function, as the decorators here take and give it back.
F = TypeVar("F", bound=Callable[..., Any])

DEFAULTS = RenderOptions()
_FIELDS = frozenset(f.name for f in fields(RenderOptions))


# --- callbacks ------------------------------------------------------------------------------

def _limits(ctx, param, value):
    """``--limit NAME=VALUE``: raise (or lower) a budget; kept for the command to use."""
    try:
        ctx.meta["tsvpov.limits"] = Limits().with_overrides(value)
    except ValueError as e:
        raise click.BadParameter(str(e), ctx=ctx, param=param) from None


def limits_of(ctx: click.Context) -> Limits:
    """The budgets of this command line (``--limit``), the default ones where it says none."""
    return ctx.meta.get("tsvpov.limits", Limits())


def _memory(ctx, param, value):
    try:
        size = parse_size(value)
    except ValueError as e:
        raise click.BadParameter(str(e), ctx=ctx, param=param) from None
    if 0 < size < MIN_MEMORY:
        raise click.BadParameter(f"{shown(value, 40)} is too little for POV-Ray, which needs at least "
                                 f"{format_size(MIN_MEMORY)} to load; give 0 for no limit", ctx=ctx, param=param)
    return size


def _template(ctx, param, value):
    """Resolve ``--template`` once, as bad command-line input when it names nothing."""
    try:
        return resolve_template(value)
    except TemplateError as e:
        raise click.BadParameter(str(e), ctx=ctx, param=param) from None


def _scheduler(ctx, param, value):
    try:
        return check_scheduler(value)
    except ValueError as e:
        raise click.BadParameter(str(e)) from None


def suffix(allowed: Collection[str],
           help_text: str | None = None) -> Callable[[click.Context, click.Parameter, Path | None], Path | None]:
    """A click callback: the path's extension must be one of ``allowed``."""

    def check(ctx, param, value):
        if value is not None and value.suffix.lower() not in allowed:
            raise click.BadParameter(f"{shown(value.suffix) or 'no extension'} is not one of "
                                     f"{help_text or ', '.join(allowed)}", ctx=ctx, param=param)
        return value

    return check


class _Pixels(click.ParamType):
    """An image side in pixels, 1 to MAX_SIZE; a long number is shown shortened."""

    name = "integer"

    def convert(self, value, param, ctx):
        if isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_SIZE:
            return value
        text = str(value).strip()
        if text.isascii() and text.isdigit() and len(text) <= 6 and 1 <= int(text) <= MAX_SIZE:
            return int(text)
        self.fail(f"{shown(text, 24)} is not a number of pixels from 1 to {MAX_SIZE}.", param, ctx)


# --- single options -------------------------------------------------------------------------

hairstyle_argument = click.argument("hairstyle", type=click.Path(dir_okay=False, path_type=Path))
quiet_option = click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors.")
budget_option = click.option(
    "--limit", multiple=True, metavar="NAME=VALUE", expose_value=False, callback=_limits, is_eager=True,
    help="Raise a budget for bigger machines, e.g. --limit samples=2e8 or --limit usd_memory=20G (names: "
         f"{', '.join(Limits.names())}; see docs/cli.md). May be repeated.")
template_option = click.option(
    "--template", default="default", show_default=True, metavar="NAME|FILE", callback=_template,
    help="A bundled template (see `tsvpov templates`) or your own POV-Ray scene file.")
image_output = click.option(
    "-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
    callback=suffix(IMAGE_FORMATS, IMAGE_FORMAT_HELP), help=f"The image: {IMAGE_FORMAT_HELP}.")
frames_option = click.option("--frames", "frame_spec", metavar="RANGES",
                             help="Which frames of an animation, e.g. 1-48 or 1,5,10-20 (default: all).")
jobs_option = click.option("--jobs", type=click.IntRange(1, 256), default=1, show_default=True,
                           help="Frames rendered at once; POV-Ray's threads are split so the total matches "
                                "the cores.")
scheduler_option = click.option(
    "--scheduler", metavar="local|tcp://HOST:PORT|tls://HOST:PORT", callback=_scheduler,
    help="Render on Dask: 'local' starts a LocalCluster of --jobs workers (on TLS with a certificate of its "
         "own); an address uses a running cluster (pip install 'tsvpov[dask]').")


def _apply(command, options):
    for option in reversed(options):
        command = option(command)
    return command


def overrides(command: F) -> F:
    """``--seed`` and ``--hairs``: a hairstyle's own values, overridden."""
    return _apply(command, [
        click.option("--seed", type=click.IntRange(0, MAX_SEED), help="Override the file's seed (an integer >= 0)."),
        click.option("--hairs", type=click.IntRange(1, MAX_HAIRS),
                     help="Override the total hair count; shared among the patches in proportion to their own "
                          "counts."),
    ])


# --- the groups that make RenderOptions -----------------------------------------------------

def _size():
    return [click.option("--width", type=click.IntRange(1, MAX_SIZE), default=DEFAULTS.width, show_default=True,
                         help="Image width in pixels."),
            click.option("--height", type=click.IntRange(1, MAX_SIZE), default=DEFAULTS.height, show_default=True,
                         help="Image height in pixels.")]


def scene_size(command: F) -> F:
    """``trace``'s ``--width`` and ``--height``: by default the scene folder's own size."""
    return _apply(command, [
        click.option("--width", "scene_width", type=_Pixels(),
                     help="Image width (default: the scene's, or its aspect at --height)."),
        click.option("--height", "scene_height", type=_Pixels(),
                     help="Image height (default: the scene's, or its aspect at --width)."),
    ])


def _quality(*, alpha):
    options = [
        click.option("--aa", type=click.Choice(AA_MODES), default=DEFAULTS.aa, show_default=True,
                     help="supersample: POV-Ray supersamples every pixel in one parse, about --samples rays more "
                          "on a regular grid (8: 3x3). adaptive: POV-Ray's adaptive supersampling (cheaper; thin "
                          "strands sparkle). accumulate: the paper's accumulation buffer, --samples renders with "
                          "sub-pixel shifts of the image plane averaged in floating point. off: one ray per "
                          "pixel. All deterministic."),
        click.option("--samples", type=click.IntRange(1, MAX_SAMPLES), default=DEFAULTS.samples, show_default=True,
                     help="Rays per pixel for --aa supersample (rounded up to a square), renders averaged by "
                          "--aa accumulate."),
        click.option("--preview", is_flag=True, help="Fast and rough: no antialiasing, lower POV-Ray quality."),
    ]
    if alpha:
        options.append(click.option(
            "--alpha", is_flag=True, help="An alpha channel in the image, the background transparent (PNG and "
                                          "TIFF store straight colour, EXR premultiplied), for compositing."))
    return options


def _look():
    return [
        click.option("--shading", type=click.Choice(SHADING_MODES),
                     help="kajiya-kay: the paper's per-vertex Kajiya-Kay shading times the shadow, baked into "
                          "the pigments. fibre: an energy-conserving fibre model (shifted and tinted highlights, "
                          "light through the hair and among many hairs), baked likewise. povray: POV-Ray's own lights, shadows and finish, with "
                          "the TSV shadow darkening the pigment. Default: the hairstyle's render.model "
                          "(kajiya-kay unless it says)."),
        click.option("--shadow", type=click.Choice(SHADOW_MODES),
                     help="tsv: the paper's shadow, from the depth in the shell. lights: the hair and the head "
                          "between each sample and each light (opacity shadow maps). Default: the hairstyle's "
                          "render.shadow (tsv unless it says)."),
        click.option("--strands", type=click.Choice(STRAND_FORMS), default=DEFAULTS.strands, show_default=True,
                     help="segments: each strand a union of 2-point sphere_sweeps sharing one texture, its colour "
                          "varying along the strand (the fastest to trace). pieces: the same with sweeps of 4 "
                          "segments (about 40% less memory and a third less parse, several times slower to "
                          "trace; for machines short of memory). smooth: one b_spline sweep per strand, for "
                          "close-ups (much slower)."),
        click.option("--simplify", type=click.FloatRange(0.0, 100.0), default=DEFAULTS.simplify, show_default=True,
                     metavar="PIXELS",
                     help="With --strands segments or pieces: leave out the samples within this many pixels of "
                          "the straight line between their neighbours, and the colours close to the blend of "
                          "theirs; 0 writes every sample."),
        click.option("--cull/--no-cull", default=DEFAULTS.cull, show_default=True,
                     help="With baked shading (kajiya-kay, fibre) and a head: leave the hair the head hides from "
                          "the camera out of the scene. A template with the line '// tsvpov: keep hidden hair' "
                          "keeps it (the studio template does: its floor catches that hair's shadow)."),
    ]


class _Tiles(click.ParamType):
    """``--tiles``: a number of tiles, or ``auto`` (0)."""

    name = "N|auto"

    def convert(self, value, param, ctx):
        if isinstance(value, int):
            return value
        text = str(value).strip().lower()
        if text == "auto":
            return 0
        if text.isascii() and text.isdigit() and len(text) <= 4 and 1 <= int(text) <= MAX_TILES:
            return int(text)
        self.fail(f"{shown(text, 24)} is neither 'auto' nor a number of tiles from 1 to {MAX_TILES}.", param, ctx)


def _povray(*, threads, tiles=False):
    options = [
        click.option("--time-limit", type=click.FloatRange(0, 10**7), default=DEFAULTS.time_limit, show_default=True,
                     metavar="SECONDS", help="Stop a POV-Ray run that takes longer; 0 for no limit."),
        click.option("--memory-limit", default=format_size(DEFAULTS.memory_limit), show_default=True, metavar="SIZE",
                     callback=_memory,
                     help="The most memory (address space) a POV-Ray run may use, e.g. 8G or 512M; 0 for no limit."),
    ]
    if threads:
        options.insert(0, click.option("--threads", type=click.IntRange(0, 1024), default=DEFAULTS.threads,
                                       help="POV-Ray render threads (default: one per core)."))
    if tiles:
        options += [
            click.option("--tiles", type=_Tiles(), default="auto", show_default=True,
                         help="Trace the image in N vertical tiles side by side, each a POV-Ray of its own that "
                              "parses and holds only the hair its pixels see; the same picture (auto: one per "
                              "--jobs, more when one POV-Ray would hold too much, none for small grooms; 1: the "
                              "image whole). Only with baked shading and hair that casts no POV-Ray shadow "
                              "(docs/cli.md#tiles)."),
            click.option("--jobs", "tile_jobs", type=click.IntRange(0, 256), default=DEFAULTS.tile_jobs,
                         help="Tiles traced at once, sharing the cores: each POV-Ray has --threads, so that one "
                              "traces on every core while another parses (default: one per core)."),
        ]
    return options


#: The groups by name, each a function of its variant keywords giving click options.
GROUPS = {"size": _size, "quality": _quality, "look": _look, "povray": _povray}


def render_options(**groups: bool | dict[str, bool]) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Put the option ``groups`` on a command and give it their values as one
    :class:`RenderOptions`, ``options``.

    Each keyword names a group of :data:`GROUPS` and is True or a dict of the group's
    variant keywords, e.g. ``render_options(size=True, quality={"alpha": False})``.
    Options that are not fields of RenderOptions (``--template``) reach the command as
    themselves.
    """
    def decorate(command):
        @functools.wraps(command)
        def wrapper(*args, **kwargs):
            given = {name: kwargs.pop(name) for name in list(kwargs) if name in _FIELDS}
            return command(*args, options=RenderOptions(**given), **kwargs)

        options = []
        for name, variant in groups.items():
            options += GROUPS[name](**(variant if isinstance(variant, dict) else {}))
        return _apply(wrapper, options)

    return decorate


# --- what the options name, read ------------------------------------------------------------

def load_hairstyle(path: Path, seed: int | None, hairs: int | None,
                   options: RenderOptions | None = None) -> Hairstyle:
    """Read a hairstyle, apply the command line's overrides, and check its budget (and,
    given render options, POV-Ray's) before any work."""
    limits = limits_of(click.get_current_context())
    style = load(path, limits=limits).with_overrides(seed=seed, hairs=hairs)
    check_hairstyle(style, limits, options, 1.0 if options is None else povray_share(style, options))
    return style


def animation_frames(path: Path, frame_spec: str | None) -> tuple[Animation, list[int] | None, Limits]:
    """An animation file read under the command line's limits, and the frames ``--frames``
    names (None: all) : (Animation, list or None, Limits)."""
    limits = limits_of(click.get_current_context())
    anim = load_animation(path, limits=limits)
    frames = None
    if frame_spec:
        try:
            frames = parse_frames(frame_spec, anim.first, anim.last)
        except FrameRangeError as e:
            raise click.BadParameter(str(e), param_hint="'--frames'") from None
    return anim, frames, limits


__all__ = ["DEFAULTS", "GROUPS", "animation_frames", "budget_option", "frames_option", "hairstyle_argument",
           "image_output", "jobs_option", "limits_of", "load_hairstyle", "overrides", "quiet_option",
           "render_options", "scene_size", "scheduler_option", "suffix", "template_option"]
