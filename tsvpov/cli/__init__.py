"""The command line, ``tsvpov``: a click group (:mod:`.app`), its shared options
(:mod:`.options`), and the commands, by what they work on: the model (:mod:`.build`), stills
(:mod:`.render`), animations (:mod:`.animate`) and the paper's plates (:mod:`.plates`).

The commands parse, call the stages below and report; what they hand on is a checked
:class:`~tsvpov.style.hairstyle.Hairstyle` or :class:`~tsvpov.anim.keys.Animation` and one
:class:`~tsvpov.render.options.RenderOptions`.
"""

import atexit
import os
import sys
import threading

from tsvpov.cli import animate, build, plates, render  # noqa: F401  (each registers its commands)
from tsvpov.cli.app import main

__all__ = ["main", "run"]


def run() -> None:
    """The ``tsvpov`` command (and ``python -m tsvpov``): :func:`main`, then out of the
    process at once.

    Once the shading's compiled loops have run, Python spends about half a second at exit
    tearing down Numba's modules, after the work is done. By then every output is written
    and closed, each by the ``with`` that made it; so the exit handlers are run, the
    streams flushed, and the process ends without that teardown (``os._exit``). Should a
    thread of ours still be running, or a profiler or tracer (coverage) be attached, which
    writes its results at the end, the exit is Python's own.
    """
    try:
        main(prog_name="tsvpov")
        code: object = 0
    except SystemExit as e:
        code = e.code
    if code is None:
        status = 0
    elif isinstance(code, int):
        status = code
    else:  # as Python prints a SystemExit's message
        print(code, file=sys.stderr)
        status = 1
    running = any(t.is_alive() and not t.daemon for t in threading.enumerate() if t is not threading.main_thread())
    if running or sys.getprofile() is not None or sys.gettrace() is not None:
        sys.exit(status)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader gone, or the stream closed: nothing more can reach it
            status = status or 1
    os._exit(status)
