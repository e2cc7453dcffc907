"""What the commands tell the user about a hairstyle besides its errors: warnings of
inward normals and of hair inside the head, and the summary of a build."""

from collections.abc import Callable, Iterable

import click

from tsvpov.geometry.head import Mesh, head_mesh
from tsvpov.model.build import Groom
from tsvpov.model.metrics import INSIDE_WARNING, inside_head, patch_summaries, quick_inside_head
from tsvpov.model.shell import outward_fraction
from tsvpov.style.hairstyle import Hairstyle, Patch
from tsvpov.util.errors import shown
from tsvpov.util.extras import MissingExtra

#: The strands a render's warning of hair inside the head looks at.
INSIDE_ESTIMATE_STRANDS = 4000


def orientation_warning(patch: Patch, outward: float, source: str | None = None) -> str:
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


def warn_orientation(style: Hairstyle) -> None:
    """The inward-normal warnings of ``check``, on standard error, before a render."""
    for p in style.patches:
        warning = orientation_warning(p, outward_fraction(p.shell, style.center), style.source)
        if warning:
            click.echo(warning.rstrip(), err=True)


def head_or_none(style: Hairstyle) -> Mesh | None:
    """The hairstyle's head mesh, or None when it has none or trimesh is not installed."""
    try:
        return head_mesh(style.render.head, source=style.source)
    except MissingExtra:
        return None


def warn_inside(style: Hairstyle, fractions: Iterable[float] | None = None) -> None:
    """Warn, on standard error, of patches with strand samples inside the head."""
    if fractions is None:
        mesh = head_or_none(style)
        if mesh is None:
            return
        fractions = quick_inside_head(style, mesh)
    for p, f in zip(style.patches, fractions):
        if f > INSIDE_WARNING:
            click.echo(f"{shown(style.source, 300)}:  warning: {f:.1%} of {p.name}'s strand samples lie inside the head; "
                       "move its reference surface (or its shell's normal) out of the head, let the patch hug the head "
                       "(hug = 0.05), or push the hair out (strands.push_out = true).", err=True)


def warn_inside_built(style: Hairstyle) -> Callable[[Groom], None]:
    """:func:`warn_inside` from the strands as built (an estimate from a few thousand of
    them), for a render to call once its model has run: what POV-Ray is given, combed and
    pushed out, and a fraction of the cost of building strands for an estimate first."""

    def warn(groom: Groom) -> None:
        mesh = head_or_none(style)
        if mesh is not None:
            warn_inside(style, inside_head(groom, mesh, strands=INSIDE_ESTIMATE_STRANDS))

    return warn


def report_build(style: Hairstyle, groom: Groom) -> None:
    """``build``'s summary of what it built, per patch, on standard output."""
    L, M, N = style.resolution
    n, K, _ = groom.points.shape
    click.echo(f"built {shown(style.source, 300)} (seed {style.seed}): {n} strands x {K} samples, TSV {L}x{M}x{N}")
    for patch, p in zip(style.patches, patch_summaries(groom, style.patches, style.center)):
        lo, hi, mean = p.shadow
        click.echo(f"  {p.name}: {p.hairs} hairs, {p.passes} comb pass(es), {p.combed:.0%} of strands combed, "
                   f"mean depth u {p.u_moved:.2f} moved / {p.u_unmoved:.2f} not moved, "
                   f"shadow {lo:.2f}-{hi:.2f} (mean {mean:.2f}), normals outward {p.outward:.0%}")
        click.echo(orientation_warning(patch, p.outward), nl=False)
    mesh = head_or_none(style)
    if mesh is not None:
        fractions = inside_head(groom, mesh)
        click.echo("  inside the head: " + ", ".join(f"{p.name} {f:.1%}" for p, f in zip(style.patches, fractions)))
        warn_inside(style, fractions)
