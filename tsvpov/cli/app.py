"""The click group ``tsvpov``: errors shown as one paragraph, signals, progress, version.

The commands live beside it, by what they work on: :mod:`.build` (``build``, ``check``,
``stats``), :mod:`.render` (``render``, ``scene``, ``trace``, ``templates``),
:mod:`.animate` (``animate``, ``encode``) and :mod:`.plates` (``plates``). Nothing of the
model lives here.
"""

import contextlib
import functools
import os
import signal
import sys
import time
from collections.abc import Callable, Mapping
from typing import ParamSpec, TypeVar

import click

from tsvpov import __version__
from tsvpov.render.pov.povray import find_povray
from tsvpov.util.errors import TsvpovError, shown
from tsvpov.util.files import describe_os_error

P = ParamSpec("P")
T = TypeVar("T")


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


def reports_errors(command: Callable[P, T]) -> Callable[P, T]:
    """Turn tsvpov's errors into clean messages; other exceptions are bugs. Ctrl-C and
    SIGTERM end the run with one line and the shell's status for them, 130 and 143."""

    @functools.wraps(command)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> T:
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


def rays(times: Mapping[str, float | None]) -> str:
    """", N camera rays per pixel" of a render's ``times``, or "" when POV-Ray did not say."""
    counted = times.get("rays_per_pixel")
    return "" if counted is None else f", {counted:.1f} camera rays per pixel"


def progress_printer(quiet: bool) -> Callable[[str], None] | None:
    """A progress callback that prints each message with the seconds since the start, on
    standard error; None with ``quiet``."""
    if quiet:
        return None
    start = time.perf_counter()
    return lambda message: click.echo(f"[{time.perf_counter() - start:6.2f}s] {message}", err=True)


def _version(ctx, param, value):
    """``--version``: tsvpov's, and the POV-Ray that renders would use."""
    if not value or ctx.resilient_parsing:
        return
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

    A hairstyle file (TOML, see docs/hairstyle.md) describes reference surfaces as Coons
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
