"""The command line: parse, call, report. Nothing of the model lives here."""

import functools
import os
import sys
import time
from pathlib import Path

import click
import numpy as np

from . import __version__
from .errors import TsvpovError


class _Failure(click.ClickException):
    """A :class:`TsvpovError` shown as one paragraph, with the error's own exit status."""

    def __init__(self, error):
        super().__init__(str(error))
        self.exit_code = error.exit_code


def _reports_errors(command):
    """Turn tsvpov's errors into clean messages; other exceptions are bugs."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        ctx = click.get_current_context()
        try:
            return command(*args, **kwargs)
        except (click.ClickException, click.Abort):
            raise
        except BrokenPipeError:
            # The reader of our output went away (`tsvpov check x.toml | head -1`): stop
            # quietly, as command-line tools do, instead of reporting a failure.
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            sys.exit(1)
        except TsvpovError as e:
            raise _Failure(e) from None
        except MemoryError:
            raise click.ClickException("out of memory; use fewer hairs or a coarser resolution.") from None
        except Exception as e:
            if ctx.obj and ctx.obj.get("debug"):
                raise
            raise click.ClickException(
                f"internal error: {type(e).__name__}: {e}. This is a bug in tsvpov; "
                "run again with --debug for the traceback and report it."
            ) from None

    return wrapper


def _progress(quiet):
    if quiet:
        return None
    start = time.perf_counter()
    return lambda message: click.echo(f"[{time.perf_counter() - start:6.2f}s] {message}", err=True)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="tsvpov")
@click.option("--debug", is_flag=True, help="Show the Python traceback of unexpected errors.")
@click.pass_context
def main(ctx, debug):
    """tsvpov: thin shell volume hair (Kim & Neumann 2000).

    A hairstyle file (TOML, see the README) describes reference surfaces as Coons
    patches, the shell over each, its hair count and the comb passes. tsvpov runs the
    model (initial hair, virtual combing, strand reconstruction, shadow) and writes the
    strands.

    Exit status: 0 on success, 1 when a run fails, 2 for bad input (a bad hairstyle file
    or command line).
    """
    ctx.obj = {"debug": debug}


def _load(path, seed, hairs):
    from .hairstyle import load

    return load(path).with_overrides(seed=seed, hairs=hairs)


_hairstyle_arg = click.argument("hairstyle", type=click.Path(dir_okay=False, path_type=Path))
_seed_opt = click.option("--seed", type=click.IntRange(0, 2**63 - 1),
                         help="Override the file's seed (an integer >= 0).")
_hairs_opt = click.option("--hairs", type=click.IntRange(1, 10_000_000),
                          help="Override the total hair count; shared among the patches in "
                               "proportion to their own counts.")
_quiet_opt = click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors.")


@main.command()
@_hairstyle_arg
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Output file: .npz (every array), .hair (Cem Yuksel's HAIR format) or .obj "
                   "(line segments). The format follows the extension.")
@_seed_opt
@_hairs_opt
@_quiet_opt
@_reports_errors
def build(hairstyle, output, seed, hairs, quiet):
    """Run the model on HAIRSTYLE and write the combed strands to OUTPUT.

    Progress goes to standard error and a summary of what was built to standard
    output; --quiet silences both. The output is written to a temporary file and
    renamed into place, so a failed run leaves nothing behind. The same file and seed
    give byte-identical output.
    """
    from .build import build as run
    from .export import FORMATS, write

    if output.suffix.lower() not in FORMATS:
        raise click.BadParameter(f"{output.suffix or 'no extension'} is not one of {', '.join(FORMATS)}",
                                 param_hint="'-o' / '--output'")
    start = time.perf_counter()
    style = _load(hairstyle, seed, hairs)
    groom = run(style, progress=_progress(quiet))
    write(groom, output)
    if not quiet:
        click.echo(_summary(style, groom))
        size = output.stat().st_size / 1e6
        click.echo(f"wrote {output} ({size:.1f} MB) in {time.perf_counter() - start:.2f} s")


@main.command()
@_hairstyle_arg
@_seed_opt
@_hairs_opt
@_reports_errors
def check(hairstyle, seed, hairs):
    """Check HAIRSTYLE without building it, and describe it.

    Reports each patch's size, hair count, comb passes and whether its normals point
    away from the head centre (set flip_normal where they do not).
    """
    from .shell import outward_fraction

    style = _load(hairstyle, seed, hairs)
    L, M, N = style.resolution
    click.echo(f"{hairstyle}: valid; seed {style.seed}, TSV {L}x{M}x{N}, {style.hairs} hairs "
               f"in {len(style.patches)} patch(es)")
    for p in style.patches:
        out = outward_fraction(p.shell, style.center)
        click.echo(f"  {p.name}: {p.hairs} hairs, thickness {p.shell.thickness:g}, "
                   f"{len(p.combs)} comb pass(es), normals outward {out:.0%}")
        click.echo(_orientation_warning(p.name, out), nl=False)


def _orientation_warning(name, outward):
    if outward >= 0.5:
        return ""
    return (f"  warning: most of {name}'s normals point towards the head centre, so its shell "
            "grows inward; set flip_normal = true for it (or fix 'center').\n")


def _summary(style, groom):
    from .shell import outward_fraction

    L, M, N = style.resolution
    n, K, _ = groom.points.shape
    lines = [f"built {style.source} (seed {style.seed}): {n} strands x {K} samples, TSV {L}x{M}x{N}"]
    for i, p in enumerate(style.patches):
        rows = groom.patch == i
        u0, u1 = groom.stu_initial[rows, :, 2].mean(), groom.stu[rows, :, 2].mean()
        lit = groom.shadow[rows]
        out = outward_fraction(p.shell, style.center)
        lines.append(
            f"  {p.name}: {p.hairs} hairs, {len(p.combs)} comb pass(es), "
            f"{np.mean(groom.combed[rows] > 0):.0%} of strands combed, mean depth u "
            f"{u0:.2f} -> {u1:.2f}, shadow {lit.min():.2f}-{lit.max():.2f} (mean {lit.mean():.2f}), "
            f"normals outward {out:.0%}"
        )
        warning = _orientation_warning(p.name, out)
        if warning:
            lines.append(warning.rstrip("\n"))
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
