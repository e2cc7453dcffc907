"""The command line: parse, call, report. Nothing of the model lives here."""

import contextlib
import functools
import os
import signal
import sys
import time
from pathlib import Path

import click

from tsvpov import __version__
from tsvpov.util.budget import Limits
from tsvpov.util.constants import MAX_HAIRS, MAX_SEED
from tsvpov.util.errors import TsvpovError, shown
from tsvpov.exchange.formats import FORMATS as GROOM_FORMATS
from tsvpov.render.image import FORMAT_HELP as IMAGE_FORMAT_HELP, FORMATS as IMAGE_FORMATS
from tsvpov.render.pov.scene import STRAND_FORMS
from tsvpov.render.trace import AA_MODES, MAX_SAMPLES, MAX_SIZE
from tsvpov.shade.shadowmap import SHADOW_MODES
from tsvpov.shade.shading import SHADING_MODES
from tsvpov.anim.video import DEFAULT_FPS, VIDEO_FORMATS


class _Failure(click.ClickException):
    """A :class:`TsvpovError` shown as one paragraph, with the error's own exit status."""

    def __init__(self, error):
        super().__init__(_printable(str(error)))
        self.exit_code = error.exit_code


def _printable(text):
    """A message with every control character but its line breaks escaped: a path from the
    command line or a file that names itself with terminal escapes reaches no terminal raw
    (whichever module worded the message; most already pass paths through ``shown``)."""
    return "\n".join(shown(line, len(line) * 10 + 1) for line in text.split("\n"))


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, ``timeout``, a service's stop), taken as Ctrl-C is: the run
    unwinds, removing its temporaries and stopping POV-Ray and its workers."""


def _on_sigterm(number, frame):
    raise Terminated()


def _reports_errors(command):
    """Turn tsvpov's errors into clean messages; other exceptions are bugs. Ctrl-C and
    SIGTERM end the run with one line and the shell's status for them, 130 and 143."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        ctx = click.get_current_context()
        try:
            return command(*args, **kwargs)
        except (click.ClickException, click.Abort):
            raise
        except KeyboardInterrupt as e:
            for number in (signal.SIGINT, signal.SIGTERM):  # the run has unwound: a second one changes nothing
                signal.signal(number, signal.SIG_IGN)
            name = "SIGTERM" if isinstance(e, Terminated) else "Ctrl-C"
            click.echo(f"tsvpov: stopped by {name}; nothing half-written was left.", err=True)
            sys.exit(143 if isinstance(e, Terminated) else 130)
        except BrokenPipeError:
            # The reader of our output went away (`tsvpov check x.toml | head -1`): stop
            # quietly, as command-line tools do, instead of reporting a failure.
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            sys.exit(1)
        except TsvpovError as e:
            raise _Failure(e) from None
        except OSError as e:
            # The machine, not tsvpov: a full disk, a read-only or vanished folder.
            from tsvpov.util.files import describe_os_error

            raise click.ClickException(_printable(describe_os_error(e, "a file", "use")) + " Free space, fix the "
                                       "folder's permissions or choose another, and run again.") from None
        except MemoryError:
            raise click.ClickException("out of memory; use fewer hairs or a coarser resolution.") from None
        except Exception as e:
            if ctx.obj and ctx.obj.get("debug"):
                raise
            raise click.ClickException(
                f"internal error: {type(e).__name__}: {_printable(str(e))}. This is a bug in tsvpov; "
                "run again with --debug for the traceback and report it."
            ) from None

    return wrapper


def _rays(times):
    rays = times.get("rays_per_pixel")
    return "" if rays is None else f", {rays:.1f} camera rays per pixel"


def _progress(quiet):
    if quiet:
        return None
    start = time.perf_counter()
    return lambda message: click.echo(f"[{time.perf_counter() - start:6.2f}s] {message}", err=True)


def _version(ctx, param, value):
    """``--version``: tsvpov's, and the POV-Ray that renders would use."""
    if not value or ctx.resilient_parsing:
        return
    from tsvpov.render.pov.povray import find_povray

    click.echo(f"tsvpov, version {__version__}")
    try:
        povray = find_povray()
        click.echo(f"POV-Ray {'.'.join(map(str, povray.version))} ({povray.binary})")
    except TsvpovError as e:
        click.echo(f"POV-Ray: none usable: {e}")
    ctx.exit()


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--version", is_flag=True, expose_value=False, is_eager=True, callback=_version,
              help="Show the version of tsvpov and of the POV-Ray it finds, and exit.")
@click.option("--debug", is_flag=True, help="Show the Python traceback of unexpected errors.")
@click.pass_context
def main(ctx, debug):
    """tsvpov: thin shell volume hair (Kim & Neumann 2000).

    A hairstyle file (TOML, see the README) describes reference surfaces as Coons
    patches, the shell over each, its hair count, the comb passes and how to render it.
    tsvpov runs the model (initial hair, virtual combing, strand reconstruction, shadow)
    and writes the strands (build), renders them with POV-Ray (render), or writes the
    POV-Ray scene for you to render (scene, templates).

    Exit status: 0 on success, 1 when a run fails, 2 for bad input (a bad hairstyle file
    or command line).
    """
    ctx.obj = {"debug": debug}
    with contextlib.suppress(ValueError):  # not the main thread: leave signals alone
        signal.signal(signal.SIGTERM, _on_sigterm)


def _scheduler(ctx, param, value):
    from tsvpov.anim.frames import check_scheduler

    try:
        return check_scheduler(value)
    except ValueError as e:
        raise click.BadParameter(str(e)) from None


def _limits_of(ctx):
    from tsvpov.util.budget import Limits

    return ctx.meta.get("tsvpov.limits", Limits())


def _limits(ctx, param, value):
    """``--limit NAME=VALUE``: raise (or lower) a budget; kept for the command to use."""
    from tsvpov.util.budget import Limits

    try:
        ctx.meta["tsvpov.limits"] = Limits().with_overrides(value)
    except ValueError as e:
        raise click.BadParameter(str(e), ctx=ctx, param=param) from None


def _size(ctx, param, value):
    from tsvpov.render.pov.povray import MIN_MEMORY, format_size, parse_size

    try:
        size = parse_size(value)
    except ValueError as e:
        raise click.BadParameter(str(e), ctx=ctx, param=param) from None
    if 0 < size < MIN_MEMORY:
        raise click.BadParameter(f"{shown(value, 40)} is too little for POV-Ray, which needs at least "
                                 f"{format_size(MIN_MEMORY)} to load; give 0 for no limit", ctx=ctx, param=param)
    return size


def _load(path, seed, hairs, options=None):
    """Read a hairstyle, apply the command line's overrides, and check its budget (and,
    given render options, POV-Ray's) before any work."""
    from tsvpov.util.budget import check_hairstyle
    from tsvpov.style.hairstyle import load

    limits = _limits_of(click.get_current_context())
    style = load(path, limits=limits).with_overrides(seed=seed, hairs=hairs)
    check_hairstyle(style, limits, options)
    return style


def _template(ctx, param, value):
    """Resolve ``--template`` once, as bad command-line input when it names nothing."""
    from tsvpov.render.pov.template import TemplateError, resolve_template

    try:
        return resolve_template(value)
    except TemplateError as e:
        raise click.BadParameter(str(e), ctx=ctx, param=param) from None


def _suffix(allowed, help_text=None):
    """A click callback: the path's extension must be one of ``allowed``."""

    def check(ctx, param, value):
        if value is not None and value.suffix.lower() not in allowed:
            raise click.BadParameter(f"{shown(value.suffix) or 'no extension'} is not one of "
                                     f"{help_text or ', '.join(allowed)}", ctx=ctx, param=param)
        return value

    return check


_hairstyle_arg = click.argument("hairstyle", type=click.Path(dir_okay=False, path_type=Path))
_seed_opt = click.option("--seed", type=click.IntRange(0, MAX_SEED),
                         help="Override the file's seed (an integer >= 0).")
_hairs_opt = click.option("--hairs", type=click.IntRange(1, MAX_HAIRS),
                          help="Override the total hair count; shared among the patches in "
                               "proportion to their own counts.")
_quiet_opt = click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors.")
_limit_opt = click.option(
    "--limit", multiple=True, metavar="NAME=VALUE", expose_value=False, callback=_limits, is_eager=True,
    help="Raise a budget for bigger machines, e.g. --limit samples=2e8 or --limit usd_memory=20G (names: "
         f"{', '.join(Limits.names())}; see the README). May be repeated.")
_time_limit_opt = click.option(
    "--time-limit", type=click.FloatRange(0, 10**7), default=1800, show_default=True, metavar="SECONDS",
    help="Stop a POV-Ray run that takes longer; 0 for no limit.")
_memory_limit_opt = click.option(
    "--memory-limit", default="8G", show_default=True, metavar="SIZE", callback=_size,
    help="The most memory (address space) a POV-Ray run may use, e.g. 8G or 512M; 0 for no limit.")


@main.command()
@_hairstyle_arg
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              callback=_suffix(GROOM_FORMATS),
              help="Output file: .npz (every array), .hair (Cem Yuksel's HAIR format), .obj "
                   "(a polyline a strand) or USD: .usda (text), .usdc or .usd (binary), with "
                   "the head. The format follows the extension.")
@_seed_opt
@_hairs_opt
@click.option("--frames", "frame_spec", metavar="RANGES",
              help="For an animation: which frames, e.g. 1-48 or 1,5,10-20 (default: all).")
@_limit_opt
@_quiet_opt
@_reports_errors
def build(hairstyle, output, seed, hairs, frame_spec, quiet):
    """Run the model on HAIRSTYLE and write the combed strands to OUTPUT.

    Given an animation file instead, builds every frame (or --frames) and writes them
    into one USD file as time samples, at the animation's frame rate.

    Progress goes to standard error and a summary of what was built to standard
    output; --quiet silences both. The output is written to a temporary file and
    renamed into place, so a failed run leaves nothing behind. The same file and seed
    give byte-identical output.
    """
    from tsvpov.model.build import build as run
    from tsvpov.exchange.formats import write
    from tsvpov.util.extras import require
    from tsvpov.geometry.head import head_mesh
    from tsvpov.util.tomlfile import kind_of
    from tsvpov.exchange.usd import FORMATS as USD_FORMATS

    start = time.perf_counter()
    usd = output.suffix.lower() in USD_FORMATS
    if kind_of(hairstyle) == "animation":
        _build_animation(hairstyle, output, seed, hairs, frame_spec, quiet, usd)
        if not quiet:
            size = output.stat().st_size / 1e6
            click.echo(f"wrote {shown(output, 300)} ({size:.1f} MB) in {time.perf_counter() - start:.2f} s")
        return
    if frame_spec is not None:
        raise click.UsageError("--frames applies to an animation file, not to a hairstyle.")
    style = _load(hairstyle, seed, hairs)
    if usd:
        require("pxr")  # before the build, not after it
    groom = run(style, progress=_progress(quiet))
    head = head_mesh(style.render.head, source=style.source) if usd else None
    write(groom, output, head=head, meters_per_unit=style.meters_per_unit, head_color=style.render.head_color)
    if not quiet:
        _report_build(style, groom)
        size = output.stat().st_size / 1e6
        click.echo(f"wrote {shown(output, 300)} ({size:.1f} MB) in {time.perf_counter() - start:.2f} s")


def _animation_frames(path, frame_spec):
    """An animation file read under the command line's limits, and the frames ``--frames``
    names (None: all) : (Animation, list or None, Limits)."""
    from tsvpov.anim.interpolate import load_animation
    from tsvpov.anim.frames import FrameRangeError, parse_frames

    limits = _limits_of(click.get_current_context())
    anim = load_animation(path, limits=limits)
    frames = None
    if frame_spec:
        try:
            frames = parse_frames(frame_spec, anim.first, anim.last)
        except FrameRangeError as e:
            raise click.BadParameter(str(e), param_hint="'--frames'") from None
    return anim, frames, limits


def _build_animation(path, output, seed, hairs, frame_spec, quiet, usd):
    """``build`` given an animation: its frames as USD time samples."""
    from tsvpov.util.budget import check_animation
    from tsvpov.render.trace import RenderOptions
    from tsvpov.exchange.usd import write_animation

    if not usd:
        raise click.UsageError(f"an animation is built into USD only: name a .usda, .usdc or .usd output, "
                               f"not {shown(repr(output.name))}; to render its frames, use `tsvpov animate`.")
    if seed is not None or hairs is not None:
        raise click.UsageError("--seed and --hairs apply to hairstyle files, not to an animation.")
    anim, frames, limits = _animation_frames(path, frame_spec)
    base = anim.keys[0].hairstyle
    mesh = _head_or_none(base)
    # the stage holds every frame until it is written: its memory is counted before any frame
    check_animation(anim, limits, RenderOptions(), frames=frames, usd=True,
                    head_vertices=0 if mesh is None else len(mesh.vertices))
    total = len(frames) if frames else anim.last - anim.first + 1
    bar = (click.progressbar(length=total, label="frames", show_pos=True, file=sys.stderr)
           if not quiet else contextlib.nullcontext())
    with bar:
        write_animation(anim, output, frames, progress=None if quiet else (lambda done, n: bar.update(done - bar.pos)))


@main.command()
@_hairstyle_arg
@_seed_opt
@_hairs_opt
@_limit_opt
@_reports_errors
def check(hairstyle, seed, hairs):
    """Check HAIRSTYLE (or an animation file) without building it, and describe it.

    Reports each patch's size, hair count, comb passes and whether its normals point
    away from the head centre (set flip_normal where they do not), and the estimated
    cost of building it and of rendering it at 512x512 against the limits (see --limit).
    Given an animation, checks it, every key hairstyle and every frame's poses.
    """
    from tsvpov.util.budget import hairstyle_costs, render_costs, shown_cost
    from tsvpov.render.trace import RenderOptions
    from tsvpov.model.shell import outward_fraction
    from tsvpov.util.tomlfile import kind_of

    limits = _limits_of(click.get_current_context())
    if kind_of(hairstyle) == "animation":
        if seed is not None or hairs is not None:
            raise click.UsageError("--seed and --hairs apply to hairstyle files, not to an animation.")
        _check_animation(hairstyle, limits)
        return

    style = _load(hairstyle, seed, hairs, RenderOptions())
    mesh = _head_or_none(style)  # a broken head mesh is found before the file is called valid
    L, M, N = style.resolution
    click.echo(f"{shown(hairstyle, 300)}: valid; seed {style.seed}, TSV {L}x{M}x{N}, {style.hairs} hairs "
               f"in {len(style.patches)} patch(es)")
    for p in style.patches:
        out = outward_fraction(p.shell, style.center)
        free = f" (+{p.free_hairs} free)" if p.free_hairs else ""
        click.echo(f"  {p.name}: {p.hairs} hairs{free}, thickness {p.shell.thickness:g}, "
                   f"{len(p.combs)} comb pass(es), normals outward {out:.0%}")
        click.echo(_orientation_warning(p, out), nl=False)
    if mesh is not None:
        from tsvpov.model.metrics import quick_inside_head

        fractions = quick_inside_head(style, mesh)
        click.echo("  inside the head (uncombed estimate): "
                   + ", ".join(f"{p.name} {f:.1%}" for p, f in zip(style.patches, fractions)))
        _warn_inside(style, fractions)
    for cost in hairstyle_costs(style) + render_costs(style, RenderOptions()):
        click.echo("  " + shown_cost(cost, getattr(limits, cost.name)))


#: ``check`` of an animation shows its frames' check as a bar from this many frames.
_CHECK_BAR_FRAMES = 200


def _check_animation(path, limits):
    """``check`` given an animation: its budgets and every key's, every frame's poses,
    the head, and each key hairstyle's warnings."""
    from tsvpov.anim.interpolate import Interpolator, load_animation
    from tsvpov.util.budget import animation_costs, check_animation, hairstyle_costs, render_costs, shown_cost
    from tsvpov.render.trace import RenderOptions
    from tsvpov.model.shell import outward_fraction

    anim = load_animation(path, limits=limits)
    styles = list({k.hairstyle.source: k.hairstyle for k in anim.keys}.values())
    meshes = [_head_or_none(style) for style in styles]  # broken heads before any frame
    vertices = max((len(m.vertices) for m in meshes if m is not None), default=0)
    check_animation(anim, limits, RenderOptions())
    numbers = range(anim.first, anim.last + 1)
    interpolator = Interpolator(anim)
    if len(numbers) < _CHECK_BAR_FRAMES:
        interpolator.check(numbers)
    else:
        with click.progressbar(numbers, label="checking frames", show_pos=True, file=sys.stderr) as bar:
            for number in bar:
                interpolator.check([number])
    dynamics = (f", dynamics ({anim.dynamics.substeps} substeps a frame)" if anim.dynamics is not None else "")
    click.echo(f"{shown(path, 300)}: valid animation; frames {anim.first}-{anim.last} at {anim.fps:g} fps, "
               f"{len(anim.keys)} key(s), {len(anim.poses)} pose(s){dynamics}")
    for style in styles:
        for p in style.patches:
            click.echo(_orientation_warning(p, outward_fraction(p.shell, style.center), style.source), nl=False)
    for style, mesh in zip(styles, meshes):
        if mesh is not None:
            _warn_inside(style)
    costs = animation_costs(anim, usd=True, head_vertices=vertices)
    # each key hairstyle's costs: the largest over the keys, the first a limit refuses
    by_name = {}
    for style in styles:
        for cost in hairstyle_costs(style) + render_costs(style, RenderOptions()):
            if cost.name not in by_name or cost.value > by_name[cost.name].value:
                by_name[cost.name] = cost
    for cost in costs + list(by_name.values()):
        note = " if built into USD (build -o X.usdc)" if cost.name == "usd_memory" else ""
        click.echo("  " + shown_cost(cost, getattr(limits, cost.name)) + note)


_template_opt = click.option(
    "--template", default="default", show_default=True, metavar="NAME|FILE", callback=_template,
    help="A bundled template (see `tsvpov templates`) or your own POV-Ray scene file.")
_aa_opt = click.option(
    "--aa", type=click.Choice(AA_MODES), default="supersample", show_default=True,
    help="supersample: POV-Ray supersamples every pixel in one parse, about --samples rays more on a "
         "regular grid (8: 3x3). adaptive: POV-Ray's adaptive supersampling (cheaper; thin strands "
         "sparkle). accumulate: the paper's accumulation buffer, --samples renders with sub-pixel "
         "shifts of the image plane averaged in floating point. off: one ray per pixel. All deterministic.")
_samples_opt = click.option("--samples", type=click.IntRange(1, MAX_SAMPLES), default=8, show_default=True,
                            help="Rays per pixel for --aa supersample (rounded up to a square), renders "
                                 "averaged by --aa accumulate.")


_image_opt = click.option(
    "-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
    callback=_suffix(IMAGE_FORMATS, IMAGE_FORMAT_HELP), help=f"The image: {IMAGE_FORMAT_HELP}.")


def _trace_options(command):
    """Options shared by `render` and `trace`: how POV-Ray traces, and its limits."""
    options = [
        _aa_opt,
        _samples_opt,
        click.option("--threads", type=click.IntRange(0, 1024), default=0,
                     help="POV-Ray render threads (default: one per core)."),
        click.option("--preview", is_flag=True, help="Fast and rough: no antialiasing, lower POV-Ray quality."),
        click.option("--alpha", is_flag=True,
                     help="An alpha channel in the image, the background transparent (PNG and TIFF store "
                          "straight colour, EXR premultiplied), for compositing."),
        _time_limit_opt,
        _memory_limit_opt,
        _limit_opt,
    ]
    for option in reversed(options):
        command = option(command)
    return command


_simplify_opt = click.option(
    "--simplify", type=click.FloatRange(0.0, 100.0), default=0.25, show_default=True, metavar="PIXELS",
    help="With --strands segments or pieces: leave out the samples within this many pixels of the straight "
         "line between their neighbours, and the colours close to the blend of theirs; 0 writes every sample.")
_cull_opt = click.option(
    "--cull/--no-cull", default=True, show_default=True,
    help="With baked shading (kajiya-kay, fibre) and a head: leave the hair the head hides from the camera "
         "out of the scene. A template with the line '// tsvpov: keep hidden hair' keeps it (the studio "
         "template does: its floor catches that hair's shadow).")
_shading_opt = click.option(
    "--shading", type=click.Choice(SHADING_MODES),
    help="kajiya-kay: the paper's per-vertex Kajiya-Kay shading times the shadow, baked into the pigments. "
         "fibre: a Marschner-style fibre model (shifted and tinted highlights, transmission), baked likewise. "
         "povray: POV-Ray's own lights, shadows and finish, with the TSV shadow darkening the pigment. "
         "Default: the hairstyle's render.model (kajiya-kay unless it says).")
_shadow_opt = click.option(
    "--shadow", type=click.Choice(SHADOW_MODES),
    help="tsv: the paper's shadow, from the depth in the shell. lights: the hair and the head between each "
         "sample and each light (opacity shadow maps). Default: the hairstyle's render.shadow (tsv unless it says).")


def _scene_options(command):
    """Options shared by `render` and `scene`: how the scene is made."""
    options = [
        click.option("--width", type=click.IntRange(1, MAX_SIZE), default=512, show_default=True,
                     help="Image width in pixels."),
        click.option("--height", type=click.IntRange(1, MAX_SIZE), default=512, show_default=True,
                     help="Image height in pixels."),
        _shading_opt,
        _shadow_opt,
        click.option("--strands", type=click.Choice(STRAND_FORMS), default="segments",
                     show_default=True,
                     help="segments: each strand a union of 2-point sphere_sweeps sharing one texture, "
                          "its colour varying along the strand (the fastest to trace). pieces: the same "
                          "with sweeps of 4 segments (about 40% less memory and a third less parse, several times "
                          "slower to trace; for machines short of memory). smooth: one b_spline sweep "
                          "per strand, for close-ups (much slower)."),
        _simplify_opt,
        _cull_opt,
        _template_opt,
        _seed_opt,
        _hairs_opt,
    ]
    for option in reversed(options):
        command = option(command)
    return command


@main.command()
@_hairstyle_arg
@_image_opt
@_scene_options
@_trace_options
@_quiet_opt
@_reports_errors
def render(hairstyle, output, width, height, shading, shadow, strands, simplify, cull, template, seed, hairs, aa,
           samples, threads, preview, alpha, time_limit, memory_limit, quiet):
    """Render HAIRSTYLE to the image OUTPUT with POV-Ray.

    Runs the model, writes the POV-Ray scene into a temporary folder of its own, renders it
    there (POV-Ray confined to that folder, see the README) and renames the image into
    place when it is complete. POV-Ray's errors are reported with its own message, file and
    line; exit status 1, and no image is left behind.
    """
    from tsvpov.render.still import render_still
    from tsvpov.render.trace import RenderOptions

    options = RenderOptions(width=width, height=height, threads=threads, preview=preview, aa=aa,
                            samples=samples, shading=shading, shadow=shadow, strands=strands, alpha=alpha,
                            simplify=simplify, cull=cull, time_limit=time_limit, memory_limit=memory_limit)
    style = _load(hairstyle, seed, hairs, options)
    if not quiet:
        _warn_orientation(style)
        _warn_inside(style)
        if alpha:
            from tsvpov.util.errors import shown
            from tsvpov.render.trace import ALPHA_UNUSED, uses_alpha

            if not uses_alpha(template.text):
                click.echo(f"warning: the template {shown(template.name, 200)} {ALPHA_UNUSED}", err=True)
    times = render_still(style, output, options, template=template, progress=_progress(quiet))
    if not quiet:
        click.echo(f"wrote {output} ({width}x{height}) in {times['total']:.1f} s: model {times['build']:.2f} s, "
                   f"shading {times['shade']:.2f} s, scene {times['emit']:.2f} s, POV-Ray {times['povray']:.1f} s"
                   + _rays(times))


@main.command()
@_hairstyle_arg
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder for scene.pov and its includes; created if missing, files in it replaced.")
@_scene_options
@_limit_opt
@_quiet_opt
@_reports_errors
def scene(hairstyle, output, width, height, shading, shadow, strands, simplify, cull, template, seed, hairs, quiet):
    """Write the POV-Ray scene of HAIRSTYLE into the folder OUTPUT, without rendering.

    The folder gets scene.pov (the template) and the generated tsv_setup.inc,
    tsv_head.inc and tsv_hair.inc, and the command that renders it by hand as `render`
    would is printed (POV-Ray then runs unconfined: only for scenes you trust).
    """
    import shlex

    from tsvpov.render.still import write_scene_folder
    from tsvpov.render.pov.povray import hand_command
    from tsvpov.render.trace import RenderOptions

    options = RenderOptions(width=width, height=height, shading=shading, shadow=shadow, strands=strands,
                            simplify=simplify, cull=cull)
    style = _load(hairstyle, seed, hairs, options)
    if not quiet:
        _warn_orientation(style)
    write_scene_folder(style, output, options, template=template, progress=_progress(quiet))
    if not quiet:
        command = shlex.join(hand_command(output / "scene.pov", width=width, height=height))
        click.echo(f"wrote {output}/scene.pov and its includes; render them with: "
                   f"{shlex.join(['tsvpov', 'trace', str(output), '-o', str(output / 'image.png')])}")
        click.echo(f"or, unconfined (only for hairstyles and templates you trust): {command}")


class _Pixels(click.ParamType):
    """An image side in pixels, 1 to MAX_SIZE; a long number is shown shortened."""

    name = "integer"

    def convert(self, value, param, ctx):
        if isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_SIZE:
            return value
        text = str(value).strip()
        if text.isascii() and text.isdigit() and len(text) <= 6 and 1 <= int(text) <= MAX_SIZE:
            return int(text)
        from tsvpov.util.errors import shown

        self.fail(f"{shown(text, 24)} is not a number of pixels from 1 to {MAX_SIZE}.", param, ctx)


@main.command()
@click.argument("folder", type=click.Path(file_okay=False, exists=True, path_type=Path))
@_image_opt
@click.option("--width", type=_Pixels(), help="Image width (default: the scene's, or its aspect at --height).")
@click.option("--height", type=_Pixels(), help="Image height (default: the scene's, or its aspect at --width).")
@_trace_options
@_quiet_opt
@_reports_errors
def trace(folder, output, width, height, aa, samples, threads, preview, alpha, time_limit, memory_limit, quiet):
    """Render a scene FOLDER written by `tsvpov scene` into the image OUTPUT.

    POV-Ray runs in the same sandbox, with the same options and limits, as for `render`,
    on a private copy of the folder's plain files (links, FIFOs and devices are refused):
    nothing else of the machine is visible. This is the safe way to render a scene folder;
    running povray on it by hand is not confined.
    """
    from tsvpov.render.trace import RenderOptions, trace_folder

    options = RenderOptions(threads=threads, preview=preview, aa=aa, samples=samples, alpha=alpha,
                            time_limit=time_limit, memory_limit=memory_limit)
    times = trace_folder(folder, output, options, width=width, height=height,
                         limits=_limits_of(click.get_current_context()), progress=_progress(quiet),
                         warn=None if quiet else (lambda message: click.echo(message, err=True)))
    if not quiet:
        click.echo(f"wrote {output} ({times['width']}x{times['height']}) in {times['povray']:.1f} s" + _rays(times))


@main.command()
@click.argument("name", required=False)
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
              help="Copy the template NAME to this file, to edit it.")
@_reports_errors
def templates(name, output):
    """List the bundled POV-Ray templates, or copy one out for editing.

    `tsvpov templates` lists them; `tsvpov templates studio -o mine.pov` copies one;
    then `tsvpov render ... --template mine.pov` renders with your copy.
    """
    from tsvpov.render.pov.template import bundled_templates, resolve_template

    bundled = bundled_templates()
    if name is None:
        if output is not None:
            raise click.UsageError("give the NAME of the template to copy.")
        for n in bundled:
            click.echo(f"{n:12s} {resolve_template(n).description}")
        return
    if name not in bundled:
        raise click.BadParameter(f"{name!r} is not one of {', '.join(bundled)}", param_hint="NAME")
    if output is None:
        click.echo(bundled[name].read_text(), nl=False)
        return
    if output.exists():
        raise click.ClickException(f"{output} exists already; choose another name or remove it.")
    from tsvpov.util.files import atomic_output

    with atomic_output(output, "w") as f:
        f.write(bundled[name].read_text())
    click.echo(f"copied template {name} to {output}")


@main.command()
@click.argument("animation", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder for frame_0001.png, frame_0002.png, … and manifest.json.")
@click.option("--frames", "frame_spec", metavar="RANGES",
              help="Which frames: 1-48, or 1,5,10-20 (default: all).")
@click.option("--jobs", type=click.IntRange(1, 256), default=1, show_default=True,
              help="Frames rendered at once; POV-Ray's threads are split so the total matches the cores.")
@click.option("--scheduler", metavar="local|tcp://HOST:PORT|tls://HOST:PORT", callback=_scheduler,
              help="Render on Dask: 'local' starts a LocalCluster of --jobs workers (on TLS with a certificate "
                   "of its own); an address uses a running cluster (pip install 'tsvpov[dask]').")
@click.option("--width", type=click.IntRange(1, MAX_SIZE), default=512, show_default=True, help="Frame width.")
@click.option("--height", type=click.IntRange(1, MAX_SIZE), default=512, show_default=True, help="Frame height.")
@_aa_opt
@_samples_opt
@_shading_opt
@_shadow_opt
@click.option("--strands", type=click.Choice(STRAND_FORMS), default="segments", show_default=True,
              help="As for render.")
@_simplify_opt
@_cull_opt
@_template_opt
@click.option("--preview", is_flag=True, help="Fast and rough frames: no antialiasing, lower quality.")
@click.option("--overwrite", is_flag=True, help="Render every frame again, even those already done.")
@click.option("--video", type=click.Path(dir_okay=False, path_type=Path), callback=_suffix(VIDEO_FORMATS),
              help="Also assemble the frames into this .mp4 or .gif.")
@click.option("--fps", type=click.FloatRange(0.1, 1000), help="Video frame rate (default: the animation's fps).")
@_time_limit_opt
@_memory_limit_opt
@_limit_opt
@_quiet_opt
@_reports_errors
def animate(animation, output, frame_spec, jobs, scheduler, width, height, aa, samples, shading, shadow, strands, simplify,
            cull, template, preview, overwrite, video, fps, time_limit, memory_limit, quiet):
    """Render the frames of ANIMATION into the folder OUTPUT.

    Re-running renders only frames that are missing or whose inputs changed (see
    OUTPUT/manifest.json); an interrupted run loses nothing but the frames in flight.
    A frame that fails is reported with POV-Ray's message while the others render; the
    exit status is then 1.
    """
    from tsvpov.util.budget import check_animation
    from tsvpov.render.trace import RenderOptions
    from tsvpov.anim.frames import animate as run, existing_frames

    anim, frames, limits = _animation_frames(animation, frame_spec)
    options = RenderOptions(width=width, height=height, preview=preview, aa=aa, samples=samples,
                            shading=shading, shadow=shadow, strands=strands, simplify=simplify, cull=cull,
                            time_limit=time_limit, memory_limit=memory_limit)
    check_animation(anim, limits, options, frames=frames)
    if not quiet:
        for style in {k.hairstyle.source: k.hairstyle for k in anim.keys}.values():
            _warn_orientation(style)
            _warn_inside(style)
    total = len(frames) if frames else anim.last - anim.first + 1
    bar = (click.progressbar(length=total, label="frames", show_eta=True, show_pos=True, file=sys.stderr)
           if not quiet else contextlib.nullcontext())
    start = time.perf_counter()

    def report(number, message):  # POV-Ray's progress on one frame, above the bar
        click.echo(("\r\x1b[K" if sys.stderr.isatty() else "") + f"frame {number}: {message}", err=True)
        bar.render_progress()

    with bar:
        outcome = run(anim, output, template=template, frames=frames, options=options, jobs=jobs, scheduler=scheduler,
                      overwrite=overwrite, progress=None if quiet else (lambda done, n: bar.update(done - bar.pos)),
                      report=None if quiet else report)
    if not quiet and outcome.skipped:
        click.echo(f"{len(outcome.skipped)} frame(s) were already up to date.", err=True)
    if video is not None and not outcome.failed:
        from tsvpov.anim.frames import check_frames
        from tsvpov.anim.video import encode

        chosen = [(n, p) for n, p in existing_frames(output) if frames is None or n in frames]
        check_frames(output, chosen)
        encode([p for _, p in chosen], video, fps=fps or anim.fps)
    if not quiet:
        click.echo(f"{len(outcome.rendered)} frame(s) rendered into {output} in {time.perf_counter() - start:.1f} s"
                   + (f"; video {video}" if video is not None and not outcome.failed else ""))
    if outcome.failed:
        lines = "\n".join(f"  frame {n}: {m}" for n, m in sorted(outcome.failed.items()))
        raise click.ClickException(f"{len(outcome.failed)} of {len(outcome.failed) + len(outcome.rendered)} "
                                   f"frame(s) failed (the others are in {output}):\n{lines}")


@main.command()
@click.argument("folder", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              callback=_suffix(VIDEO_FORMATS), help="The video: .mp4 (H.264) or .gif.")
@click.option("--fps", type=click.FloatRange(0.1, 1000),
              help=f"Frame rate (default: the animation's, from FOLDER/manifest.json; {DEFAULT_FPS:g} "
                   "without one).")
@_reports_errors
def encode(folder, output, fps):
    """Assemble the frames already in FOLDER (frame_0001.png, …) into a video."""
    from tsvpov.anim.frames import MANIFEST, check_frames, existing_frames, frames_fps
    from tsvpov.anim.video import check_fps, check_frame_files, encode as run

    fps = fps or check_fps(frames_fps(folder) or DEFAULT_FPS, source=str(folder / MANIFEST))
    found = existing_frames(folder)
    check_frame_files([p for _, p in found])  # before anything opens them
    check_frames(folder, found)
    run([p for _, p in found], output, fps=fps)
    click.echo(f"wrote {output}: {len(found)} frames at {fps:g} fps")


@main.command()
@click.argument("source", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON.")
@_seed_opt
@_hairs_opt
@_limit_opt
@_reports_errors
def stats(source, as_json, seed, hairs):
    """Groom metrics of SOURCE: a hairstyle (.toml, built first) or a .npz from `build`.

    Per patch: partings (runs of near-empty columns across s in the outer half of the
    shell) and their width, clumpiness (coefficient of variation of cell counts) before and
    after combing, the fraction of particles the comb moved, the mean depth u of moved and
    unmoved particles, and the density profile across s at a few t. The README defines them.
    """
    import json

    from tsvpov.model.metrics import groom_metrics

    if source.suffix.lower() == ".npz":
        from tsvpov.exchange.formats import read_npz

        if seed is not None or hairs is not None:
            raise click.UsageError("--seed and --hairs apply to hairstyle files, not to a built .npz.")
        g = read_npz(source)
    else:
        from tsvpov.model.build import build

        style = _load(source, seed, hairs)
        g = build(style)
    result = groom_metrics(g.stu_initial, g.stu, g.patch, g.patch_names, g.resolution, g.length)
    if source.suffix.lower() != ".npz":
        from dataclasses import replace

        from tsvpov.model.metrics import inside_head, root_to_scalp

        mesh = _head_or_none(style)
        if mesh is not None:
            result = [replace(m, inside_head=f, root_to_scalp=r) for m, f, r in
                      zip(result, inside_head(g, mesh), root_to_scalp(g, style.patches, mesh))]
    if as_json:
        click.echo(json.dumps([m.as_dict() for m in result], indent=1))
        return
    for m in result:
        click.echo(f"{m.name}: {m.hairs} hairs")
        click.echo(f"  partings          {m.partings:.1f} per t layer, mean width {m.parting_width:.4f} in s")
        click.echo(f"  clumpiness        {m.clumpiness_initial:.3f} before combing, {m.clumpiness:.3f} after")
        click.echo(f"  moved by the comb {m.moved:.1%} of particles")
        click.echo(f"  mean depth u      {m.u_moved:.3f} moved, {m.u_unmoved:.3f} not moved")
        click.echo(f"  tip spread        {m.tip_spread:.3f} of the length (0: a blunt cut)")
        if m.inside_head is not None:
            click.echo(f"  inside the head   {m.inside_head:.2%} of strand samples")
            click.echo(f"  root to scalp     {m.root_to_scalp:.4f} at most")
        # two rows, not "0.102>0.102" pairs, which read as comparisons
        click.echo("  u-layers before   " + " ".join(f"{a:.3f}" for a in m.layers_initial)
                   + " (share of particles in each depth layer, innermost first)")
        click.echo("  u-layers after    " + " ".join(f"{b:.3f}" for b in m.layers) + " (after combing)")
        for t, row in zip(m.profile_t, m.density_per_cell()):
            click.echo(f"  density at t={t:.2f} " + " ".join(f"{x:.2f}" for x in row))


@main.command()
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder for plate1.png … plate4.png (contact sheets) and the panels in plateN/.")
@click.option("--plates", "which", default="1,2,3,4", show_default=True, metavar="LIST",
              help="Which plates, e.g. 2 or 1,4.")
@click.option("--size", type=click.IntRange(16, 4096), default=512, show_default=True,
              help="Panel width and height in pixels.")
@click.option("--jobs", type=click.IntRange(1, 256), default=1, show_default=True,
              help="Frames of Plate 3 rendered at once.")
@_quiet_opt
@_reports_errors
def plates(output, which, size, jobs, quiet):
    """Reproduce the paper's plates from the bundled scenes.

    Plate 1: the four-patch hairstyle, per-patch colours and natural. Plate 2: (a) the
    reference surface, (b) the comb's tooth paths, (c) before and (d) after combing.
    Plate 3: frames of the morph. Plate 4: 40, 20 and 12 teeth, two variants each.
    """
    from tsvpov.cli.plates import PLATES, plates as run

    try:
        chosen = sorted({int(x) for x in which.split(",") if x.strip()})
    except ValueError:
        raise click.BadParameter(f"{which!r}: give plate numbers like 1,2", param_hint="'--plates'") from None
    if not chosen or any(n not in PLATES for n in chosen):
        raise click.BadParameter(f"{which!r}: the plates are {', '.join(map(str, PLATES))}", param_hint="'--plates'")
    start = time.perf_counter()
    run(output, chosen, size=size, jobs=jobs, progress=_progress(quiet))
    if not quiet:
        click.echo(f"wrote {', '.join(f'{output}/plate{n}.png' for n in chosen)} in {time.perf_counter() - start:.0f} s")


def _orientation_warning(patch, outward, source=None):
    """The warning of a patch whose normals mostly point towards the head centre, or "";
    led by ``source`` (a key hairstyle of an animation) when given."""
    if outward >= 0.5:
        return ""
    # flip_normal already reverses this patch's normals: the fix is the other way round
    fix = ("remove flip_normal = true from it (it reverses normals that already point outward)"
           if patch.shell.flip else "set flip_normal = true for it")
    where = f"{shown(source, 300)}:" if source is not None else ""
    return (f"{where}  warning: most of {patch.name}'s normals point towards the head centre, so its shell "
            f"grows inward; {fix}, or fix 'center' if it is not the head's centre.\n")


def _warn_orientation(style):
    """The inward-normal warnings of ``check``, on standard error, before a render."""
    from tsvpov.model.shell import outward_fraction

    for p in style.patches:
        warning = _orientation_warning(p, outward_fraction(p.shell, style.center), style.source)
        if warning:
            click.echo(warning.rstrip(), err=True)


def _head_or_none(style):
    """The hairstyle's head mesh, or None when it has none or trimesh is not installed."""
    from tsvpov.util.extras import MissingExtra
    from tsvpov.geometry.head import head_mesh

    try:
        return head_mesh(style.render.head, source=style.source)
    except MissingExtra:
        return None


def _warn_inside(style, fractions=None):
    """Warn, on standard error, of patches with strand samples inside the head."""
    from tsvpov.model.metrics import INSIDE_WARNING, quick_inside_head

    if fractions is None:
        mesh = _head_or_none(style)
        if mesh is None:
            return
        fractions = quick_inside_head(style, mesh)
    for p, f in zip(style.patches, fractions):
        if f > INSIDE_WARNING:
            click.echo(f"{shown(style.source, 300)}:  warning: {f:.1%} of {p.name}'s strand samples lie inside the head; "
                       "move its reference surface (or its shell's normal) out of the head, let the patch hug the head "
                       "(hug = 0.05), or push the hair out (strands.push_out = true).", err=True)


def _report_build(style, groom):
    from tsvpov.model.metrics import inside_head, patch_summaries

    L, M, N = style.resolution
    n, K, _ = groom.points.shape
    click.echo(f"built {shown(style.source, 300)} (seed {style.seed}): {n} strands x {K} samples, TSV {L}x{M}x{N}")
    for patch, p in zip(style.patches, patch_summaries(groom, style.patches, style.center)):
        lo, hi, mean = p.shadow
        click.echo(f"  {p.name}: {p.hairs} hairs, {p.passes} comb pass(es), {p.combed:.0%} of strands combed, "
                   f"mean depth u {p.u_moved:.2f} moved / {p.u_unmoved:.2f} not moved, "
                   f"shadow {lo:.2f}-{hi:.2f} (mean {mean:.2f}), normals outward {p.outward:.0%}")
        click.echo(_orientation_warning(patch, p.outward), nl=False)
    mesh = _head_or_none(style)
    if mesh is not None:
        fractions = inside_head(groom, mesh)
        click.echo("  inside the head: " + ", ".join(f"{p.name} {f:.1%}" for p, f in zip(style.patches, fractions)))
        _warn_inside(style, fractions)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
