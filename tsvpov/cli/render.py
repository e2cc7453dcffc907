"""The commands that render a still: ``render`` (a hairstyle to an image), ``scene`` (its
POV-Ray scene, to render later), ``trace`` (a scene folder to an image) and ``templates``."""

import shlex
from pathlib import Path

import click

from tsvpov.cli.app import main, progress_printer, rays, reports_errors
from tsvpov.cli.options import (budget_option, hairstyle_argument, image_output, limits_of, load_hairstyle, overrides,
                                quiet_option, render_options, scene_size, scheduler_option, template_option)
from tsvpov.cli.report import warn_inside_built, warn_orientation
from tsvpov.render.folder import ALPHA_UNUSED, trace_folder, uses_alpha
from tsvpov.render.pov.povray import hand_command
from tsvpov.render.pov.template import bundled_templates, resolve_template
from tsvpov.render.still import render_still, write_scene_folder
from tsvpov.util.errors import shown
from tsvpov.util.files import atomic_output


@main.command("render")
@reports_errors
@hairstyle_argument
@image_output
@render_options(size=True, look=True, quality={"alpha": True}, povray={"threads": True, "tiles": True})
@template_option
@scheduler_option
@overrides
@budget_option
@quiet_option
def render_command(hairstyle, output, options, template, scheduler, seed, hairs, quiet):
    """Render HAIRSTYLE to the image OUTPUT with POV-Ray.

    Runs the model, writes the POV-Ray scene into a temporary folder of its own, renders it
    there (POV-Ray confined to that folder, see docs/security.md) and renames the image into
    place when it is complete. POV-Ray's errors are reported with its own message, file and
    line; exit status 1, and no image is left behind.
    """
    style = load_hairstyle(hairstyle, seed, hairs, options)
    if not quiet:
        warn_orientation(style)
        if options.alpha and not uses_alpha(template.text):
            click.echo(f"warning: the template {shown(template.name, 200)} {ALPHA_UNUSED}", err=True)
    times = render_still(style, output, options, template=template, scheduler=scheduler,
                         progress=progress_printer(quiet), built=None if quiet else warn_inside_built(style))
    if not quiet:
        click.echo(f"wrote {output} ({options.width}x{options.height}) in {times['total']:.1f} s: model "
                   f"{times['build']:.2f} s, shading {times['shade']:.2f} s, scene {times['emit']:.2f} s, POV-Ray "
                   f"{times['povray']:.1f} s" + rays(times))


@main.command()
@reports_errors
@hairstyle_argument
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder for scene.pov and its includes; created if missing, files in it replaced.")
@render_options(size=True, look=True)
@template_option
@overrides
@budget_option
@quiet_option
def scene(hairstyle, output, options, template, seed, hairs, quiet):
    """Write the POV-Ray scene of HAIRSTYLE into the folder OUTPUT, without rendering.

    The folder gets scene.pov (the template) and the generated tsv_setup.inc,
    tsv_head.inc and tsv_hair.inc, and the command that renders it by hand as `render`
    would is printed (POV-Ray then runs unconfined: only for scenes you trust).
    """
    style = load_hairstyle(hairstyle, seed, hairs, options)
    if not quiet:
        warn_orientation(style)
    write_scene_folder(style, output, options, template=template, progress=progress_printer(quiet))
    if not quiet:
        command = shlex.join(hand_command(output / "scene.pov", width=options.width, height=options.height))
        click.echo(f"wrote {output}/scene.pov and its includes; render them with: "
                   f"{shlex.join(['tsvpov', 'trace', str(output), '-o', str(output / 'image.png')])}")
        click.echo(f"or, unconfined (only for hairstyles and templates you trust): {command}")


@main.command()
@reports_errors
@click.argument("folder", type=click.Path(file_okay=False, exists=True, path_type=Path))
@image_output
@scene_size
@render_options(quality={"alpha": True}, povray={"threads": True})
@budget_option
@quiet_option
def trace(folder, output, scene_width, scene_height, options, quiet):
    """Render a scene FOLDER written by `tsvpov scene` into the image OUTPUT.

    POV-Ray runs in the same sandbox, with the same options and limits, as for `render`,
    on a private copy of the folder's plain files (links, FIFOs and devices are refused):
    nothing else of the machine is visible. This is the safe way to render a scene folder;
    running povray on it by hand is not confined.
    """
    times = trace_folder(folder, output, options, width=scene_width, height=scene_height,
                         limits=limits_of(click.get_current_context()), progress=progress_printer(quiet),
                         warn=None if quiet else (lambda message: click.echo(message, err=True)))
    if not quiet:
        click.echo(f"wrote {output} ({times['width']}x{times['height']}) in {times['povray']:.1f} s" + rays(times))


@main.command()
@reports_errors
@click.argument("name", required=False)
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
              help="Copy the template NAME to this file, to edit it.")
def templates(name, output):
    """List the bundled POV-Ray templates, or copy one out for editing.

    `tsvpov templates` lists them; `tsvpov templates studio -o mine.pov` copies one;
    then `tsvpov render ... --template mine.pov` renders with your copy.
    """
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
    with atomic_output(output, "w") as f:
        f.write(bundled[name].read_text())
    click.echo(f"copied template {name} to {output}")
