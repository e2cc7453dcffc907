"""How runs stop: Ctrl-C and SIGTERM deferred over the few steps they would break, and
the crash points at which tests stop a run.

Python turns Ctrl-C into an exception wherever the main thread is, and SIGTERM too once
the command line says so; the run then unwinds, removing its temporaries. A few steps
must not be cut: the import of a compiled extension (OpenImageIO's aborts the process)
and the start of a worker process (a worker hit while it imports prints a traceback of
its own). :func:`deferred` holds the signals back over them; they arrive just after.

Crash points are named places in a run where a test stops it as a signal would, exactly
there and not after a guessed sleep.

``TSVPOV_CRASH_AT=NAME[:COUNT[:SIGNAL[:group]]]`` sends ``SIGNAL`` (``KILL`` by default;
``INT``, ``TERM``) the ``COUNT``-th time (default 1) this process passes the point ``NAME``,
to the process itself or, with ``group``, to its whole process group (client, workers and
POV-Ray, as a terminal's Ctrl-C or a service manager's stop would). Unset, a point costs
one dictionary look-up. The points:

``frame-renamed``
    ``animate``: a frame file is in place, not yet in the manifest.
``frame-recorded``
    ``animate``: a frame is in the manifest.
``tile-recorded``
    ``render`` in tiles: a tile is kept and in its manifest.
``povray-started``
    ``render``, ``trace`` and each frame: POV-Ray is running.
``output-written``
    Any output (an image, a frame, a manifest, a groom): its temporary file is written,
    not yet renamed into place.
"""

import contextlib
import ctypes
import os
import signal
import threading
from collections.abc import Callable, Iterator

#: linux/prctl.h: the signal a process gets when the thread that started it ends.
PR_SET_PDEATHSIG = 1
_prctl: Callable[..., int] | None
try:  # looked up once here: a child between fork and exec must not load libraries
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux: nothing kills orphans
    _prctl = None

ENV = "TSVPOV_CRASH_AT"
_passed: dict[str, int] = {}
#: The signals that stop a run.
STOPPING = {signal.SIGINT, signal.SIGTERM}


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM back over the block (in the main thread; elsewhere, nothing
    to do). Processes started in it begin with them held too, until they let them go
    (:func:`release`)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = signal.pthread_sigmask(signal.SIG_BLOCK, STOPPING)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


@contextlib.contextmanager
def ignored() -> Iterator[None]:
    """Ignore Ctrl-C and SIGTERM over the block (in the main thread; elsewhere, nothing to
    do), so that processes started in it, from any thread, ignore them for good: those of a
    Dask cluster that the run stops itself. Deferred, not lost, in this process."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    with deferred():
        before = {number: signal.signal(number, signal.SIG_IGN) for number in STOPPING}
        try:
            yield
        finally:
            for number, handler in before.items():
                signal.signal(number, handler)


def release() -> None:
    """Let Ctrl-C and SIGTERM through again (a worker, once its handlers are set)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOPPING)


def point(name: str) -> None:
    """Stop here if ``TSVPOV_CRASH_AT`` says so."""
    spec = os.environ.get(ENV)
    if not spec:
        return
    target, count, sig, whom = (spec.split(":") + ["1", "KILL", "self"][len(spec.split(":")) - 1:])[:4]
    if target != name:
        return
    _passed[name] = _passed.get(name, 0) + 1
    if _passed[name] != int(count):
        return
    number = getattr(signal, f"SIG{sig}")
    if whom == "group":
        os.killpg(0, number)
    else:
        os.kill(os.getpid(), number)


def die_with_parent(parent: int) -> None:
    """Have the kernel kill this process (SIGKILL) when the one that started it, ``parent``,
    dies, even by ``kill -9``, which leaves it no chance to clean up; exit at once if it has
    died already, before this could be asked.

    Called first thing in a pool worker, and between fork and exec of POV-Ray's sandbox, so
    that bubblewrap never outlives the run that started it. (Bubblewrap's own
    ``--die-with-parent`` asks the same a moment later, after its start, and a parent
    that dies in that moment leaves it running.) The request survives ``exec`` of
    programs that are not set-user-ID; it is made after any change of user.
    """
    if _prctl is not None:
        _prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:
        os._exit(1)
