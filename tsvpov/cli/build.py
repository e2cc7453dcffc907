"""The commands that make and run hairstyles: ``new`` (a starting hairstyle on a head),
``build`` (strands to a file), ``check`` (a hairstyle or animation, without building it),
``look`` (its design sheet) and ``stats`` (groom metrics)."""

import contextlib
import json
import math
import re
import sys
import time
from dataclasses import replace
from pathlib import Path

import click

from tsvpov.anim.interpolate import Interpolator
from tsvpov.anim.keys import load_animation
from tsvpov.cli.app import main, progress_printer, reports_errors
from tsvpov.cli.options import (animation_frames, budget_option, frames_option, hairstyle_argument, image_output,
                                limits_of, load_hairstyle, overrides, quiet_option, suffix)
from tsvpov.cli.report import head_or_none, orientation_warning, report_build, warn_inside
from tsvpov.exchange.formats import FORMATS as GROOM_FORMATS, write
from tsvpov.exchange.npz import read_npz
from tsvpov.exchange.usd import FORMATS as USD_FORMATS, write_animation
from tsvpov.geometry.head import default_head, head_mesh, load_head, write_obj
from tsvpov.model.build import build as build_groom
from tsvpov.model.hug import patch_shell
from tsvpov.model.metrics import groom_metrics, inside_head, quick_inside_head, root_to_scalp
from tsvpov.model.shell import outward_fraction
from tsvpov.render.image import require_images, write_image
from tsvpov.render.options import RenderOptions
from tsvpov.render.sheet import design_sheet
from tsvpov.render.tiles import povray_share
from tsvpov.style import generate
from tsvpov.style.hairstyle import HEAD_FORMATS, load as load_style
from tsvpov.style.sinking import sinking
from tsvpov.util.budget import animation_costs, check_animation, hairstyle_costs, render_costs, shown_cost
from tsvpov.util.errors import TsvpovError, shown
from tsvpov.util.files import atomic_output, atomic_path, check_output
from tsvpov.util.extras import require
from tsvpov.util.tomlfile import RELATIVE_PATH, kind_of


@main.command()
@reports_errors
@hairstyle_argument
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              callback=suffix(GROOM_FORMATS),
              help="Output file: .npz (every array), .hair (Cem Yuksel's HAIR format), .obj "
                   "(a polyline a strand) or USD: .usda (text), .usdc or .usd (binary), with "
                   "the head. The format follows the extension.")
@overrides
@frames_option
@budget_option
@quiet_option
def build(hairstyle, output, seed, hairs, frame_spec, quiet):
    """Run the model on HAIRSTYLE and write the combed strands to OUTPUT.

    Given an animation file instead, builds every frame (or --frames) and writes them
    into one USD file as time samples, at the animation's frame rate.

    Progress goes to standard error and a summary of what was built to standard
    output; --quiet silences both. The output is written to a temporary file and
    renamed into place, so a failed run leaves nothing behind. The same file and seed
    give byte-identical output.
    """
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
    style = load_hairstyle(hairstyle, seed, hairs)
    if usd:
        require("pxr")  # before the build, not after it
    groom = build_groom(style, progress=progress_printer(quiet))
    head = head_mesh(style.render.head, source=style.source) if usd else None
    write(groom, output, head=head, meters_per_unit=style.meters_per_unit, head_color=style.render.head_color)
    if not quiet:
        report_build(style, groom)
        size = output.stat().st_size / 1e6
        click.echo(f"wrote {shown(output, 300)} ({size:.1f} MB) in {time.perf_counter() - start:.2f} s")


def _build_animation(path, output, seed, hairs, frame_spec, quiet, usd):
    """``build`` given an animation: its frames as USD time samples."""

    if not usd:
        raise click.UsageError(f"an animation is built into USD only: name a .usda, .usdc or .usd output, "
                               f"not {shown(repr(output.name))}; to render its frames, use `tsvpov animate`.")
    if seed is not None or hairs is not None:
        raise click.UsageError("--seed and --hairs apply to hairstyle files, not to an animation.")
    anim, frames, limits = animation_frames(path, frame_spec)
    base = anim.keys[0].hairstyle
    mesh = head_or_none(base)
    # the stage holds every frame until it is written: its memory is counted before any frame
    check_animation(anim, limits, RenderOptions(), frames=frames, usd=True,
                    head_vertices=0 if mesh is None else len(mesh.vertices))
    total = len(frames) if frames else anim.last - anim.first + 1
    bar = (click.progressbar(length=total, label="frames", show_pos=True, file=sys.stderr)
           if not quiet else contextlib.nullcontext())
    with bar:
        write_animation(anim, output, frames, progress=None if quiet else (lambda done, n: bar.update(done - bar.pos)))


@main.command()
@reports_errors
@hairstyle_argument
@overrides
@budget_option
def check(hairstyle, seed, hairs):
    """Check HAIRSTYLE (or an animation file) without building it, and describe it.

    Reports each patch's size, hair count, comb passes and whether its normals point
    away from the head centre (set flip_normal where they do not), and the estimated
    cost of building it and of rendering it at 512x512 against the limits (see --limit).
    Given an animation, checks it, every key hairstyle and every frame's poses.
    """
    limits = limits_of(click.get_current_context())
    if kind_of(hairstyle) == "animation":
        if seed is not None or hairs is not None:
            raise click.UsageError("--seed and --hairs apply to hairstyle files, not to an animation.")
        _check_animation(hairstyle, limits)
        return

    style = load_hairstyle(hairstyle, seed, hairs, RenderOptions())
    mesh = head_or_none(style)  # a broken head mesh is found before the file is called valid
    L, M, N = style.resolution
    click.echo(f"{shown(hairstyle, 300)}: valid; seed {style.seed}, TSV {L}x{M}x{N}, {style.hairs} hairs "
               f"in {len(style.patches)} patch(es)")
    for p in style.patches:
        out = outward_fraction(p.shell, style.center)
        free = f" (+{p.free_hairs} free)" if p.free_hairs else ""
        click.echo(f"  {p.name}: {p.hairs} hairs{free}, thickness {p.shell.thickness:g}, "
                   f"{len(p.combs)} comb pass(es), normals outward {out:.0%}")
        click.echo(orientation_warning(p, out), nl=False)
    if mesh is not None:
        fractions = quick_inside_head(style, mesh)
        click.echo("  inside the head (uncombed estimate): "
                   + ", ".join(f"{p.name} {f:.1%}" for p, f in zip(style.patches, fractions)))
        warn_inside(style, fractions)
        for sunk in sinking(style, mesh):
            click.echo(f"  inside the head: {sunk.words()}")
    for cost in hairstyle_costs(style) + render_costs(style, RenderOptions(), povray_share(style, RenderOptions())):
        click.echo("  " + shown_cost(cost, getattr(limits, cost.name)))


@main.command()
@reports_errors
@click.argument("head", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              callback=suffix((".toml",)), help="The hairstyle to write (.toml).")
@click.option("--up", type=click.Choice(list(generate.AXES)), default="+y", show_default=True,
              help="The head mesh's up axis.")
@click.option("--front", type=click.Choice(list(generate.AXES)), default="+z", show_default=True,
              help="The way the head mesh's face looks.")
@click.option("--parting", type=click.Choice(generate.PARTINGS), default="left", show_default=True,
              help="Where the parting runs over the top.")
@click.option("--length", type=click.FloatRange(0.6, 4.0), default=generate.Design.length, show_default=True,
              help="How far below the skull's centre the tips fall, in skull half-widths (1.7: the shoulders).")
@click.option("--fringe/--no-fringe", default=False, show_default=True,
              help="A fringe: hair from across the front of the head combed forward over the forehead, to "
                   "the brows (both sides of a centre parting, the wider side of a side one).")
@click.option("--sections", type=click.IntRange(4, 40), default=generate.Design.sections, show_default=True,
              help="Patches round the head (even): the sides' sections and two at the back.")
@click.option("--hairs", type=click.IntRange(100, 1_000_000), default=generate.Design.hairs, show_default=True,
              help="Hairs of all patches together.")
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=generate.Design.seed, show_default=True,
              help="The hairstyle's seed.")
@click.option("--force", is_flag=True, help="Replace OUTPUT (and its head beside it) if it exists.")
@quiet_option
def new(head, output, up, front, parting, length, fringe, sections, hairs, seed, force, quiet):
    """Write a starting hairstyle for the head mesh HEAD (the bundled head if none) into OUTPUT.

    Patches around a parting cover the scalp: each side's sections fan from the parting
    over the skull and fall with gravity to the tips, two more fall down the back; every
    curve lies outside the head, and every length scales with its skull. A head in another
    frame than tsvpov's (y up, the face towards +z) is named with --up and --front; one
    turned, or far from the bundled head's size, is written turned into that frame and
    scaled to that size beside OUTPUT, which names it. Edit the file from there:
    `tsvpov look` draws it, `tsvpov check` checks it (docs/cli.md#new).
    """
    if sections % 2:
        raise click.BadParameter(f"{sections} is odd; give an even number (each side's sections and two at the "
                                 "back).", param_hint="'--sections'")
    check_output(output, kind="hairstyle")
    if output.exists() and not force:
        raise click.UsageError(f"{shown(output, 300)} exists: new writes a hairstyle of its own there. Give --force "
                               "to replace it, or another -o.")
    output = output.resolve()
    if head is None:
        mesh, source = default_head(), "the bundled head"
    else:
        if head.suffix.lower() not in HEAD_FORMATS:
            raise click.BadParameter(f"{shown(head.suffix) or 'no extension'} is not a head mesh format; use one "
                                     f"of {', '.join(HEAD_FORMATS)}.", param_hint="'HEAD'")
        try:
            mesh = generate.turned(load_head(head), up, front)
        except generate.NotAHead:
            raise
        except TsvpovError as e:
            raise generate.NotAHead(str(e)) from None
        source = shown(head.name, 100)
    try:
        mesh, skull, factor = generate.scaled(mesh, generate.skull_of(mesh))
        design = generate.Design(parting, length, fringe, sections, hairs, seed)
        patches = generate.patch_curves(mesh, skull, design)
    except generate.NotAHead as e:
        raise generate.NotAHead(f"{shown(head if head is not None else 'the bundled head', 300)}: {e}") from None
    beside = None
    within = head is not None and output.parent in head.resolve().parents
    named = "default" if head is None else head.resolve().relative_to(output.parent).as_posix() if within else ""
    if head is not None and not ((up, front) == ("+y", "+z") and factor == 1.0 and RELATIVE_PATH.fullmatch(named)):
        # a head the hairstyle cannot name where it is (turned, scaled, elsewhere, or a name
        # a hairstyle's path may not have) is written beside it, under a plain name
        beside = output.with_name(re.sub(r"[^A-Za-z0-9_-]", "_", output.stem)[:100] + "-head.obj")
        named = beside.name
    if beside is not None:
        source += (f", turned y up with --up {up} --front {front}" if (up, front) != ("+y", "+z") else "") + \
            (f", scaled by {factor:.6g}" if factor != 1.0 else "") + f" into {beside.name}"
    text = generate.hairstyle_text(patches, skull, design, named, source)
    if beside is not None:
        with atomic_output(beside) as f:
            write_obj(mesh, f)
    try:
        with atomic_path(output) as tmp:
            tmp.write_text(text)
            load_style(tmp)  # what is written reads back, its head beside it
    except BaseException:
        if beside is not None:
            beside.unlink(missing_ok=True)
        raise
    if not quiet:
        click.echo(f"wrote {shown(output, 300)}: {len(patches)} patches, {hairs:,} hairs on {source} "
                   f"(skull half-width {skull.radius:.3g})" + (f"; the head as it names it: {beside.name}" if beside else ""))
        click.echo(f"next: tsvpov look {shown(output.name, 100)} -o design.png; "
                   f"tsvpov render {shown(output.name, 100)} -o hair.png")


@main.command()
@reports_errors
@hairstyle_argument
@image_output
@click.option("--size", type=click.IntRange(128, 2048), default=512, show_default=True,
              help="Pixels across each of the four views.")
@quiet_option
def look(hairstyle, output, size, quiet):
    """Draw HAIRSTYLE's design sheet into the image OUTPUT, without rendering it.

    The head and each patch from the front, the right side, the back and the top: the
    patch's reference surface in a colour of its own, labelled with its name; its boundary
    curves (the root curve thicker) and its thin shell's outer edges; its comb's tooth
    paths; a sample of its roots; and, in red, what lies inside the head (which `check`
    names in words). A few seconds.
    """
    if kind_of(hairstyle) == "animation":
        raise click.UsageError("look draws a hairstyle; give it one of the animation's key hairstyles.")
    check_output(output, kind="image")
    require_images()
    style = load_hairstyle(hairstyle, None, None)
    mesh = head_or_none(style)
    shells = [patch_shell(p, mesh) if mesh is not None else p.shell for p in style.patches]
    sunk = sinking(style, mesh, shells) if mesh is not None else []
    write_image(output, design_sheet(style, mesh, sunk, shells, size))
    if not quiet:
        click.echo(f"wrote {output} ({2 * size}x{2 * size}): {len(style.patches)} patch(es)"
                   + (f"; inside the head, in red: {', '.join(dict.fromkeys(s.patch for s in sunk))}" if sunk else ""))
        for s in sunk:
            click.echo(f"  {s.words()}")


#: ``check`` of an animation shows its frames' check as a bar from this many frames.
_CHECK_BAR_FRAMES = 200


def _check_animation(path, limits):
    """``check`` given an animation: its budgets and every key's, every frame's poses,
    the head, and each key hairstyle's warnings."""

    anim = load_animation(path, limits=limits)
    styles = list({k.hairstyle.source: k.hairstyle for k in anim.keys}.values())
    meshes = [head_or_none(style) for style in styles]  # broken heads before any frame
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
            click.echo(orientation_warning(p, outward_fraction(p.shell, style.center), style.source), nl=False)
    for style, mesh in zip(styles, meshes):
        if mesh is not None:
            warn_inside(style)
    costs = animation_costs(anim, usd=True, head_vertices=vertices)
    # each key hairstyle's costs: the largest over the keys, the first a limit refuses
    by_name = {}
    for style in styles:
        for cost in hairstyle_costs(style) + render_costs(style, RenderOptions(), povray_share(style, RenderOptions())):
            if cost.name not in by_name or cost.value > by_name[cost.name].value:
                by_name[cost.name] = cost
    for cost in costs + list(by_name.values()):
        note = " if built into USD (build -o X.usdc)" if cost.name == "usd_memory" else ""
        click.echo("  " + shown_cost(cost, getattr(limits, cost.name)) + note)


@main.command()
@reports_errors
@click.argument("source", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON.")
@overrides
@budget_option
def stats(source, as_json, seed, hairs):
    """Groom metrics of SOURCE: a hairstyle (.toml, built first) or a .npz from `build`.

    Per patch: partings (runs of near-empty columns across s in the outer half of the
    shell) and their width, clumpiness (coefficient of variation of cell counts) before and
    after combing, the fraction of particles the comb moved, the mean depth u of moved and
    unmoved particles, and the density profile across s at a few t. docs/cli.md defines them.
    """
    if source.suffix.lower() == ".npz":
        if seed is not None or hairs is not None:
            raise click.UsageError("--seed and --hairs apply to hairstyle files, not to a built .npz.")
        g = read_npz(source)
    else:
        style = load_hairstyle(source, seed, hairs)
        g = build_groom(style)
    result = groom_metrics(g.stu_initial, g.stu, g.patch, g.patch_names, g.resolution, g.length)
    if source.suffix.lower() != ".npz":
        mesh = head_or_none(style)
        if mesh is not None:
            result = [replace(m, inside_head=f, root_to_scalp=r) for m, f, r in
                      zip(result, inside_head(g, mesh), root_to_scalp(g, style.patches, mesh))]
    cover = None
    if source.suffix.lower() != ".npz" and mesh is not None:
        try:
            cover = generate.scalp_cover(g.points[:, 0], mesh)
        except generate.NotAHead as e:
            cover = f"not measured: {e}"
    if as_json:
        click.echo(json.dumps({"patches": [m.as_dict() for m in result],
                               "scalp_cover": cover if isinstance(cover, float) else None}, indent=1))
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
            click.echo(f"  root to scalp     {m.root_to_scalp:.4f} at most" if math.isfinite(m.root_to_scalp)
                       else "  root to scalp     not measured: the shell's normal lines miss the head")
        # two rows, not "0.102>0.102" pairs, which read as comparisons
        click.echo("  u-layers before   " + " ".join(f"{a:.3f}" for a in m.layers_initial)
                   + " (share of particles in each depth layer, innermost first)")
        click.echo("  u-layers after    " + " ".join(f"{b:.3f}" for b in m.layers) + " (after combing)")
        for t, row in zip(m.profile_t, m.density_per_cell()):
            click.echo(f"  density at t={t:.2f} " + " ".join(f"{x:.2f}" for x in row))
    if cover is not None:
        click.echo("scalp cover: " + (cover if isinstance(cover, str) else
                                      f"{cover:.1%} of the scalp within {generate.COVER_DISTANCE:g} skull half-widths "
                                      "of a root (the skull above a hairline at 35° over the forehead, 5° at the "
                                      "ears, -25° at the nape, seen from its centre)"))
