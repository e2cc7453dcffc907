"""Outputs that appear whole or not at all, and temporaries that do not outlive their run.

Every temporary file or folder tsvpov makes carries the id of the process that made it.
A run killed with ``kill -9`` cannot clean up after itself, so the next run removes what
dead processes left: :func:`temporary_folder` sweeps the temporary folder, and
:func:`atomic_path` the output's folder, for the target it writes.
"""

import contextlib
import errno
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from tsvpov.util import interrupts
from tsvpov.util.errors import TsvpovError, shown

#: Paths POV-Ray can open: printable ASCII without quotes or backslashes (POV-Ray 3.7 opens
#: no file whose path has other bytes, and the path is written into the scene language).
POV_PATH = re.compile(r"[ !#-\[\]-~]+")
#: The temporaries' names: ``tsvpov-KIND-PID-RANDOM``.
TEMPORARY = re.compile(r"tsvpov-[a-z]+-(\d+)-.*")


class OutputError(TsvpovError):
    """An output cannot be written: a missing, read-only or full folder, or a folder where
    a file should go. Not a bug, and not bad input: exit status 1."""


class UnreadableInput(TsvpovError):
    """A file that is not a plain regular file of a sensible size (a link, a FIFO, a
    device, a folder, or far too large): bad input, exit status 2."""

    exit_code = 2


def read_regular(path: str | os.PathLike[str], *, limit: int, what: str = "file", follow: bool = False) -> bytes:
    """The bytes of ``path``, a regular file of at most ``limit`` bytes.

    The file is opened without blocking (a FIFO does not hang) and, unless ``follow``,
    without following a link in its last component (a link to ``/dev/zero`` or to a file
    of someone else's is refused, not read); it is checked with ``fstat`` on the open
    descriptor, so that it cannot be swapped between the check and the read. Raises
    :class:`UnreadableInput` naming ``what`` and the path.
    """
    flags = os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC | (0 if follow else os.O_NOFOLLOW)
    try:
        fd = os.open(path, flags)
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise UnreadableInput(f"{shown(path, 200)}: the {what} is a symbolic link; tsvpov reads only plain "
                                  "files here. Copy the file itself into place.") from None
        raise UnreadableInput(describe_os_error(e, shown(path, 200), "read")) from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "not a file")
        raise UnreadableInput(f"{shown(path, 200)}: the {what} is {kind}, not a regular file.")
    with os.fdopen(fd, "rb", buffering=0) as f:
        if st.st_size > limit:
            raise UnreadableInput(f"{shown(path, 200)}: the {what} is {st.st_size:,} bytes, more than the "
                                  f"{limit:,} tsvpov reads; it is not a {what} tsvpov wrote.")
        data = f.read(limit + 1)
    if len(data) > limit:
        raise UnreadableInput(f"{shown(path, 200)}: the {what} grew past {limit:,} bytes while it was read.")
    return data


class UnsafePath(TsvpovError):
    """A folder given on the command line whose path POV-Ray cannot open: bad input."""

    exit_code = 2


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    try:  # a zombie (dead, not yet reaped: a container's pid 1 may never reap) is dead
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def _sweep(folder: str | os.PathLike[str], pattern: re.Pattern[str]) -> None:
    """Remove the entries of ``folder`` that ``pattern`` matches and whose process is dead."""
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return
    for entry in entries:
        m = pattern.fullmatch(entry.name)
        if m and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                with contextlib.suppress(OSError):
                    entry.unlink()


def temporary_base() -> str:
    """Where temporary folders go: the system's temporary folder when POV-Ray can open paths
    in it (plain ASCII), else ``/tmp`` or ``/var/tmp``."""
    for base in (tempfile.gettempdir(), "/tmp", "/var/tmp"):
        if POV_PATH.fullmatch(str(Path(base).resolve())) and os.access(base, os.W_OK | os.X_OK):
            return str(Path(base).resolve())
    raise OutputError(f"the temporary folder {tempfile.gettempdir()!r} has characters POV-Ray cannot open "
                      "(it reads plain ASCII paths only), and neither /tmp nor /var/tmp is writable; set "
                      "TMPDIR to a writable folder with a plain ASCII path.")


def sweep_temporaries() -> None:
    """Remove the temporary folders that dead tsvpov runs (killed with ``kill -9``, say)
    left behind."""
    _sweep(temporary_base(), TEMPORARY)


@contextlib.contextmanager
def temporary_folder(kind: str) -> Iterator[Path]:
    """A temporary folder ``tsvpov-KIND-PID-…`` that POV-Ray can open, removed afterwards.

    Folders that dead tsvpov runs left behind are removed first. Ctrl-C and SIGTERM are
    held back while it is made and while it is removed: a signal that stops a pool worker
    there would leave it behind. One that came while it was made is felt as it is let go,
    by then inside the ``try`` that removes the folder.
    """
    base = temporary_base()
    _sweep(base, TEMPORARY)
    folder = None
    try:
        with interrupts.deferred():
            folder = tempfile.mkdtemp(prefix=f"tsvpov-{kind}-{os.getpid()}-", dir=base)
            interrupts.point("temporary-made")
        yield Path(folder)
    finally:
        if folder is not None:
            with interrupts.deferred():
                shutil.rmtree(folder, ignore_errors=True)


def check_output(path: str | os.PathLike[str], *, kind: str = "file") -> None:
    """Refuse, before any work, an output that cannot be written: its folder is missing or
    not writable, or the path is a folder."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; give the path of the {kind} to write, inside it or elsewhere.")
    parent = path.parent
    if not parent.is_dir():
        raise OutputError(f"{path}: the folder {parent} does not exist; create it first.")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: the folder {parent} is not writable; choose another folder or change "
                          "its permissions.")
    # os.access answers yes to root everywhere (/sys, /proc, a read-only mount): make and
    # remove the temporary the output will be written to, named as atomic_path names it
    # (a probe a killed run leaves is swept like its temporaries).
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=f".{path.stem}.{os.getpid()}.", suffix=path.suffix)
    except OSError as e:
        raise OutputError(f"{shown(path, 200)}: cannot write a file in {shown(parent, 200)}: "
                          f"{describe_os_error(OSError(e.errno, e.strerror), 'it').split(': ', 1)[-1]} "
                          "Choose another folder.") from None
    os.close(fd)
    os.unlink(probe)


def describe_os_error(e: OSError, what: str | os.PathLike[str], verb: str = "write", *, named: bool = True) -> str:
    """One sentence for an OSError met while trying to ``verb`` ``what`` (or the file the
    error names, unless not ``named``: a temporary of ours, which means nothing to the user)."""
    reasons: dict[int | None, str] = {  # an OSError's errno may be None
        errno.ENOSPC: "the disk is full", errno.EDQUOT: "the disk quota is exhausted",
        errno.EACCES: "permission denied", errno.EPERM: "permission denied",
        errno.EROFS: "the file system is read-only", errno.EISDIR: "it is a folder",
        errno.ENOENT: "no such file or folder"}
    reason = reasons.get(e.errno, e.strerror or str(e))
    where = (e.filename if named else None) or what
    return f"cannot {verb} {shown(where, 200)}: {reason}."


@contextlib.contextmanager
def staging_folder(folder: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary folder beside ``folder``, to fill and then move into it (stale ones of
    dead runs are removed first)."""
    folder = Path(folder)
    _sweep(folder.parent, re.compile(rf"\.{re.escape(folder.name)}\.(\d+)\..*"))
    staging = None
    try:
        with interrupts.deferred():  # a Ctrl-C meanwhile is felt inside the try
            try:
                staging = tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.{os.getpid()}.")
            except OSError as e:
                raise OutputError(describe_os_error(e, folder)) from None
            interrupts.point("staging-made")
        yield Path(staging)
    finally:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path``, renamed to ``path`` when the block succeeds.

    The temporary name keeps ``path``'s extension, for writers that choose the format by
    it (OpenImageIO). On any failure, interruption included, it is removed; one left by a
    killed run (its process dead) is removed by the next write of the same target.
    """
    path = Path(path)
    check_output(path)
    stale = re.compile(rf"\.{re.escape(path.stem)}\.(\d+)\..*{re.escape(path.suffix)}")
    _sweep(path.parent, stale)
    tmp = None
    try:
        with interrupts.deferred():  # a Ctrl-C meanwhile is felt inside the try
            try:
                fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.{os.getpid()}.", suffix=path.suffix)
            except OSError as e:
                raise OutputError(describe_os_error(e, path)) from None
            os.close(fd)
            interrupts.point("output-made")
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        interrupts.point("output-written")
        os.replace(tmp, path)
    except OSError as e:
        _remove(tmp)
        raise OutputError(describe_os_error(e, path, named=False)) from None
    except BaseException:
        _remove(tmp)
        raise


def _remove(tmp: str | None) -> None:
    """Remove the temporary file ``tmp``, if it was made and is still there."""
    if tmp is not None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO[Any]]:
    """Like :func:`atomic_path`, with the temporary file opened in ``mode``."""
    with atomic_path(path) as tmp, open(tmp, mode) as f:
        yield f
