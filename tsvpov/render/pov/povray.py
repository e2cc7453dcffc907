"""Running POV-Ray: finding it, checking its version, and rendering in a sandbox.

Scenes may be built from hairstyle files and templates written by strangers, so POV-Ray
never runs with more than its render's own folders. POV-Ray's own guard (``povray.conf``,
``[File I/O Security] restricted``) is written for every render, but Debian's POV-Ray
3.7.0.10 does not enforce it: its reader of that setting is broken (a ``!=`` for ``==``),
and a scene can read and write anywhere the user can. The real guard is the operating
system's: bubblewrap (``bwrap``) runs POV-Ray

* with a read-only view of ``/usr`` (and ``/etc/povray``) and of the scene's folders, and
  no writable folder of the host at all: the image comes back on POV-Ray's standard output
  (``+O-``), so nothing POV-Ray creates outlives it (no planted program, no output that is
  a link to someone else's file);
* with no network, no other process in sight, and a new session (no terminal to inject
  into);
* as the unprivileged uid 65534 in a user namespace of its own, with every capability
  dropped and no further user namespaces. When tsvpov runs as root (containers, CI, render
  workers) bubblewrap itself is started as the host's uid 65534 ("nobody"), so that the
  sandbox's user is nobody outside it too, not root without capabilities; the folders it
  reads are handed to it as open descriptors (``--ro-bind-fd``) and opened to group 65534
  only, inside tsvpov's private (0700) temporary folders;
* with an empty environment but ``HOME`` and ``PATH`` (no secrets passed in), a read-only
  ``HOME`` and an empty read-only working folder, so that no ``povray.ini`` a scene writes
  is read by a later pass;
* under a time limit (the process is killed) and a memory limit (``RLIMIT_AS``, never above
  the hard limit tsvpov itself runs under).

``TSVPOV_SANDBOX=off`` runs it bare (the limits and the clean environment still apply), for
scenes you trust on machines without bubblewrap.
"""

import contextlib
import functools
import os
import re
import resource
import selectors
import signal
import stat
import shutil
import subprocess
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from tsvpov.render.pov.template import TEMPLATES
from tsvpov.util import interrupts
from tsvpov.util.errors import TsvpovError
from tsvpov.util.files import POV_PATH, TEMPORARY, temporary_base, temporary_folder

MIN_VERSION = (3, 7)
#: Adaptive supersampling, jitter off: the same image every time.
ADAPTIVE_AA = ("+A0.3", "+AM2", "+R3", "-J")
#: No antialiasing: one camera ray per pixel.
NO_AA = ("-A",)


def supersample_aa(n: int) -> tuple[str, ...]:
    """POV-Ray's own supersampling of every pixel, ``n × n`` rays more (threshold 0 makes
    method 1 take them everywhere), jitter off; in one parse."""
    return ("+A0.0", "+AM1", f"+R{n}", "-J")

#: Written as POV-Ray's ``$HOME/.povray/3.7/povray.conf``, for builds that honour it.
POVRAY_CONF = """\
[File I/O Security]
restricted
[Shellout Security]
forbidden
[Permitted Paths]
read* = /usr/share/povray-3.7/include
{paths}
"""
#: The uid and gid POV-Ray runs as inside the sandbox ("nobody"), and, when tsvpov runs as
#: root, outside it too.
SANDBOX_ID = "65534"
NOBODY = int(SANDBOX_ID)
#: Less address space than this and POV-Ray cannot even load its libraries.
MIN_MEMORY = 64 * 2**20
#: One POV-Ray run's limits, by default: generous for a 512² still of 100k strands, small
#: enough that a runaway template cannot take a shared machine down.
DEFAULT_TIME_LIMIT = 1800.0
DEFAULT_MEMORY_LIMIT = 8 * 2**30


@dataclass(frozen=True)
class Limits:
    """Limits on one POV-Ray run: ``seconds`` of wall time and ``memory`` bytes of address
    space; 0 turns a limit off."""

    seconds: float = DEFAULT_TIME_LIMIT
    memory: int = DEFAULT_MEMORY_LIMIT


def parse_size(text: str | int) -> int:
    """``"8G"``, ``"512M"``, ``"1.5GiB"`` or a number of bytes : int. Raises ValueError."""
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([kmgt]?)(?:i?b)?\s*", str(text), re.IGNORECASE)
    if not m:
        raise ValueError(f"{text!r} is not a size like 8G, 512M or 1000000")
    return int(float(m.group(1)) * 1024 ** "_kmgt".index(m.group(2).lower() or "_"))


def format_size(n: float) -> str:
    for unit, size in (("G", 2**30), ("M", 2**20), ("K", 2**10)):
        if n >= size:
            return f"{n / size:.3g}{unit}"
    return f"{n}"


class PovRayError(TsvpovError):
    """POV-Ray is missing, too old, or failed; the message carries POV-Ray's own words."""


class PovRayCancelled(PovRayError):
    """POV-Ray was stopped because its render was cancelled (another part of it failed, or
    the run is stopping)."""


@dataclass(frozen=True)
class PovRay:
    """A usable POV-Ray: its binary and version."""

    binary: str
    version: tuple[int, ...]


def find_povray() -> PovRay:
    """The POV-Ray to use: ``$TSVPOV_POVRAY`` or ``povray`` on ``PATH``, 3.7 or newer."""
    configured = os.environ.get("TSVPOV_POVRAY")
    if configured:
        binary = shutil.which(configured)
        if binary is None:
            raise PovRayError(f"TSVPOV_POVRAY is {configured!r}, which is not an executable program; "
                              "point it at the povray binary or unset it.")
    else:
        binary = shutil.which("povray")
        if binary is None:
            raise PovRayError("POV-Ray was not found on PATH. Install POV-Ray 3.7 (Debian: "
                              "apt-get install povray; `make setup` does it when run as root) "
                              "or set TSVPOV_POVRAY to the povray binary.")
    return PovRay(binary, _version(binary))


@functools.lru_cache(maxsize=8)
def _version(binary):
    try:
        out = subprocess.run([binary, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise PovRayError(f"{binary} could not be run to ask its version ({e}).") from None
    m = re.search(r"POV-Ray\s+(\d+(?:\.\d+)+)", out.stdout + out.stderr)
    if not m:
        raise PovRayError(f"{binary} does not say it is POV-Ray (`--version` printed no version); "
                          "point TSVPOV_POVRAY at a POV-Ray 3.7 binary.")
    version = tuple(int(g) for g in m.group(1).split("."))
    if version[:2] < MIN_VERSION:
        raise PovRayError(f"{binary} is POV-Ray {'.'.join(map(str, version))}; tsvpov needs 3.7 or "
                          "newer. Install POV-Ray 3.7 (Debian: apt-get install povray).")
    return version


def hand_command(scene: str | os.PathLike[str], *, width: int, height: int) -> list[str]:
    """The command that renders a scene folder by hand as ``render`` would (``-D``: no
    preview window, which Debian's POV-Ray otherwise draws in ANSI on a terminal) : list."""
    return ["povray", f"+W{width}", f"+H{height}", "-D", *supersample_aa(3), str(scene)]


def _as_nobody():
    """Whether POV-Ray (and bubblewrap) is started as the host's uid 65534: when tsvpov
    runs as root and the sandbox is on."""
    return os.geteuid() == 0 and os.environ.get("TSVPOV_SANDBOX", "bwrap") != "off"


def sandbox(binary: str, *, read: Iterable[str | os.PathLike[str]], home: str | os.PathLike[str],
            cwd: str | os.PathLike[str]) -> list[str]:
    """The command prefix that confines POV-Ray (empty when sandboxing is off).

    ``read`` folders are visible read-only, nothing of the host is writable; ``home`` and
    ``cwd`` become its read-only ``HOME`` and working folder.
    """
    mode = os.environ.get("TSVPOV_SANDBOX", "bwrap")
    if mode == "off":
        return []
    if mode != "bwrap":
        raise PovRayError(f"TSVPOV_SANDBOX is {mode!r}; use 'bwrap' (the default) or 'off'.")
    bwrap = shutil.which("bwrap")
    if bwrap is None:
        raise PovRayError("bubblewrap (bwrap) is needed to run POV-Ray confined to the render folder. "
                          "Install it (Debian: apt-get install bubblewrap; `make setup` does it as root), "
                          "or set TSVPOV_SANDBOX=off to run POV-Ray unconfined, only for scenes you trust.")
    prefix = [bwrap, "--unshare-all", "--unshare-user", "--uid", SANDBOX_ID, "--gid", SANDBOX_ID,
              "--disable-userns", "--cap-drop", "ALL", "--clearenv", "--die-with-parent", "--new-session",
              "--ro-bind", "/usr", "/usr"]
    for top in ("/bin", "/sbin", "/lib", "/lib32", "/lib64"):
        p = Path(top)
        if p.is_symlink():
            prefix += ["--symlink", os.readlink(p), top]
        elif p.is_dir():
            prefix += ["--ro-bind", top, top]
    for extra in ("/etc/povray", "/etc/ld.so.cache", "/etc/alternatives"):
        if Path(extra).exists():
            prefix += ["--ro-bind", extra, extra]
    prefix += ["--proc", "/proc", "--dev", "/dev"]
    _check_sandbox(tuple(prefix), _as_nobody())
    for folder in dict.fromkeys([Path(binary).resolve().parent, *read, home, cwd]):
        if not Path(folder).is_relative_to("/usr"):
            prefix += ["--ro-bind", str(folder), str(folder)]
    prefix += ["--chdir", str(cwd)]
    for name, value in _environment(home).items():
        prefix += ["--setenv", name, value]
    return prefix


def _open_to_nobody(folder):
    """Let the sandbox's group read ``folder``, inside one of tsvpov's own temporary folders
    (which stays closed to everyone else): group 65534, 0750 folders, files readable by the
    group, from the temporary folder down. Folders of the user's are left as they are."""
    base = Path(temporary_base())
    try:
        top = base / folder.relative_to(base).parts[0]
    except (ValueError, IndexError):
        return
    if not TEMPORARY.fullmatch(top.name) or top.is_symlink():
        return
    for root, dirs, files in os.walk(top):
        for name in [None, *dirs, *files]:
            path = os.path.join(root, name) if name else root
            st = os.lstat(path)
            if stat.S_ISLNK(st.st_mode):
                continue
            os.chown(path, -1, NOBODY, follow_symlinks=False)
            group = 0o050 if stat.S_ISDIR(st.st_mode) or st.st_mode & 0o100 else 0o040
            os.chmod(path, group | (st.st_mode & 0o700))


def _environment(home):
    """All of POV-Ray's environment: nothing of the caller's (no secrets) but a locale."""
    return {"HOME": str(home), "PATH": "/usr/bin:/bin", "LC_ALL": "C"}


@functools.lru_cache(maxsize=4)
def _check_sandbox(prefix, as_nobody):
    try:
        out = subprocess.run([*prefix, "true"], capture_output=True, text=True, timeout=60, cwd="/",
                             **_user(as_nobody))
    except (OSError, subprocess.TimeoutExpired) as e:
        out = None
        detail = str(e)
    if out is None or out.returncode != 0:
        detail = out.stderr.strip() if out is not None else detail
        raise PovRayError(f"bubblewrap cannot create a sandbox on this machine ({detail}). Allow "
                          "unprivileged user namespaces, or set TSVPOV_SANDBOX=off to run POV-Ray "
                          "unconfined, only for scenes you trust.")


def _user(as_nobody):
    """Popen's keywords that start a process as nobody, or none."""
    return dict(user=NOBODY, group=NOBODY, extra_groups=[]) if as_nobody else {}


def memory_limit(requested: int) -> int:
    """The address-space limit for POV-Ray : bytes, or 0 for none. Never above the hard
    limit this process runs under (``ulimit -v`` could not raise it); raises PovRayError
    when that is too little for POV-Ray to start."""
    hard = resource.getrlimit(resource.RLIMIT_AS)[1]
    hard = 0 if hard == resource.RLIM_INFINITY else hard
    limit = min(requested, hard) if requested and hard else requested or hard
    if limit and limit < MIN_MEMORY:
        why = (f"--memory-limit {format_size(requested)}" if limit == requested
               else f"the hard address-space limit of {format_size(hard)} tsvpov runs under (ulimit -v)")
        raise PovRayError(f"{why} is too little for POV-Ray, which needs at least {format_size(MIN_MEMORY)} "
                          "to load; raise it.")
    return limit


def run_povray(povray: PovRay, scene: str | os.PathLike[str], output: str | os.PathLike[str], *, width: int,
               height: int, threads: int, antialias: Sequence[str] = NO_AA, quality: int = 9,
               declares: Mapping[str, float] | None = None, source: str | None = None, line_offset: int = 0,
               limits: Limits = Limits(), read: Iterable[str | os.PathLike[str]] = (),
               progress: Callable[[str], object] | None = None, alpha: bool = False,
               tokens: int | None = None, region: tuple[int, int, int, int] | None = None,
               cancel: threading.Event | None = None) -> str:
    """Render the scene file ``scene`` to ``output``, a linear 16-bit PNG.

    POV-Ray may read the folder of ``scene`` and those in ``read`` (absolute paths, plain
    ASCII) and write nothing: it sends the image on its standard output, and tsvpov writes
    ``output`` itself, a new file (never through a link).

    Parameters
    ----------
    antialias : sequence of str
        POV-Ray's antialiasing options: :data:`NO_AA`, :data:`ADAPTIVE_AA` or
        :func:`supersample_aa`, all with jitter off, so that the image is the same every time.
    declares : dict of str to float
        ``Declare=`` values for the scene.
    source : str or None
        What to call ``scene`` in error messages (the template it was made from).
    line_offset : int
        Lines of ``scene`` before the template's first, subtracted from POV-Ray's line numbers.
    limits : Limits
    progress : callable(str) or None
        Told as POV-Ray parses (tokens read) and traces (share of the pixels done).
    tokens : int or None
        About how many tokens the scene is (:func:`~tsvpov.render.pov.scene.estimated_tokens`),
        for the parse's share done; None or 0: the tokens read alone.
    alpha : bool
        Write an alpha channel (``+UA``).
    region : (x0, y0, x1, y1) or None
        Trace only the pixels of columns ``x0 ≤ x < x1`` and rows ``y0 ≤ y < y1`` (from the
        top); the image is still ``width`` × ``height``, black elsewhere.
    cancel : threading.Event or None
        Set from another thread: POV-Ray is stopped within a second and
        :class:`PovRayCancelled` raised.

    Returns
    -------
    str
        POV-Ray's output (its statistics: parse and trace times).

    Raises
    ------
    PovRayError
        With POV-Ray's own message (file and line) when it fails, or the limit it broke.
    """
    scene, output = Path(scene).resolve(), Path(output)
    read = list(dict.fromkeys([scene.parent, *(Path(r).resolve() for r in read)]))
    for folder in read:
        if not POV_PATH.fullmatch(str(folder)):
            raise PovRayError(f"{folder}: POV-Ray cannot open files in this folder: its path must be plain "
                              "ASCII without quotes or backslashes. Move the scene or choose another folder.")
    args = [f"+I{scene}", "+O-", "+FN16", "File_Gamma=1.0", f"+W{width}", f"+H{height}", "-D", "-P",
            f"+WT{max(1, threads)}", f"+Q{quality}", "+V", "+UA" if alpha else "-UA"]
    args += list(antialias)
    if region is not None:
        x0, y0, x1, y1 = region
        args += [f"+SC{x0 + 1}", f"+EC{x1}", f"+SR{y0 + 1}", f"+ER{y1}"]  # POV-Ray counts from 1, ends included
    args += [f"Declare={k}={v!r}" for k, v in (declares or {}).items()]
    memory = memory_limit(limits.memory)
    nobody = _as_nobody()
    with temporary_folder("run") as run:
        home, cwd = run / "home", run / "cwd"
        conf = home / ".povray" / "3.7"
        conf.mkdir(parents=True)
        cwd.mkdir()
        (conf / "povray.conf").write_text(POVRAY_CONF.format(paths="\n".join(f"read* = {f}" for f in read)))
        binary = povray.binary
        if nobody and not Path(binary).resolve().is_relative_to("/usr"):
            # nobody may not reach it where it is (under /root, say): a copy in the run's folder
            (run / "bin").mkdir()
            binary = str(shutil.copy(Path(binary).resolve(), run / "bin" / "povray"))
        if nobody:
            for folder in (run, *read):
                _open_to_nobody(folder)
        cmd = [*sandbox(binary, read=read, home=home, cwd=cwd), binary, *args]
        if memory:
            # The address-space limit is set by a shell that then becomes the command.
            cmd = ["/bin/sh", "-c", 'ulimit -v "$1" || exit 97; shift; exec "$@"', "sh",
                   str(max(1, memory // 1024)), *cmd]
        try:
            returncode, log, image = _run(cmd, env=_environment(home), timeout=limits.seconds or None,
                                          progress=progress, tokens=tokens, image_limit=_png_bound(width, height),
                                          cancel=cancel, **_user(nobody))
        except subprocess.TimeoutExpired:
            raise PovRayError(f"POV-Ray was stopped after the time limit of {limits.seconds:g} s "
                              f"({source or scene.name}); {_slow_hint(source)}") from None
        except OSError as e:
            raise PovRayError(f"{povray.binary} could not be started ({e}).") from None
    if image is None:
        raise PovRayError(f"POV-Ray wrote more than a {width}x{height} image can hold on its output, and was "
                          "stopped.")
    if returncode != 0:
        message = _failure(log, scene.name, source, line_offset)
        if memory and (returncode == 97 or re.search(r"bad_alloc|[Oo]ut of memory|[Cc]annot allocate|"
                                                     r"failed to map segment|error while loading shared", log)):
            message += (f" POV-Ray ran out of memory within the limit of {format_size(memory)}; "
                        "raise it with --memory-limit, or use fewer hairs.")
        raise PovRayError(message)
    if not image.startswith(PNG_SIGNATURE):
        raise PovRayError(f"POV-Ray ({povray.binary}) finished without writing a PNG image on its output; "
                          "it may not be POV-Ray 3.7.")
    fd = os.open(output, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(image)
    return log


#: The first bytes of every PNG file.
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _png_bound(width, height):
    """The most bytes a 16-bit RGBA PNG of ``width`` × ``height`` takes, stored raw (POV-Ray
    compresses it, so the real one is smaller), with room for its chunks."""
    return 8 * width * height + height + (1 << 20) + (8 * width * height) // 64


def _slow_hint(source):
    """What to do about a POV-Ray run over its time limit: a bundled template is slow by its
    scene's size alone; the user's own may loop."""

    hint = "raise it with --time-limit, or render fewer hairs, a smaller image or with --preview"
    if source is not None and Path(source).resolve().parent != TEMPLATES.resolve():
        hint += ", and look for a loop in the template that does not end"
    return hint + "."


#: POV-Ray's words as it works (it ends them with a carriage return, not a newline).
_PARSING = re.compile(rb"Parsing (\d+)K tokens")
_TRACING = re.compile(rb"Rendered (\d+) of (\d+) pixels")
#: Report at most this often (seconds).
_REPORT_EVERY = 2.0


def _run(cmd, *, env, timeout, progress, image_limit, tokens=None, cancel=None, **user):
    """Run POV-Ray, telling ``progress`` how it goes : (return code, its messages as text,
    the image it wrote on its standard output as bytes, or None when that exceeded
    ``image_limit`` bytes and POV-Ray was stopped).

    Raises :class:`subprocess.TimeoutExpired` (after killing it) past ``timeout`` seconds.
    """
    # A process group of its own, killed whole: bubblewrap is two processes (the one started
    # here and the sandbox's init), and the second, if the first is killed as it starts it,
    # may not yet have asked to die with it.
    # Ctrl-C or SIGTERM held back while it starts: arriving inside Popen, it left a
    # bubblewrap started that no one then killed. And it dies with this process however that
    # ends: a pool worker killed as bubblewrap started left one, and its POV-Ray, spinning.
    try:
        with interrupts.deferred():
            proc = subprocess.Popen(cmd, cwd="/", env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, process_group=0,
                                    preexec_fn=functools.partial(interrupts.die_with_parent, os.getpid()), **user)
    except BaseException:
        if "proc" in locals():
            _kill(proc)
            proc.wait()
        raise
    deadline = None if timeout is None else time.monotonic() + timeout
    chunks, image, size, said, last = [], [], 0, None, 0.0
    interrupts.point("povray-started")
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        sel.register(proc.stderr, selectors.EVENT_READ)
        open_streams = 2
        try:
            while open_streams:
                wait = None if deadline is None else deadline - time.monotonic()
                if wait is not None and wait <= 0:
                    raise subprocess.TimeoutExpired(cmd, timeout)
                if cancel is not None and cancel.is_set():
                    raise PovRayCancelled("POV-Ray was stopped: the render was cancelled.")
                for key, _ in sel.select(timeout=1.0 if wait is None else min(wait, 1.0)):
                    data = os.read(key.fileobj.fileno(), 1 << 16)
                    if not data:
                        sel.unregister(key.fileobj)
                        open_streams -= 1
                    elif key.fileobj is proc.stdout:
                        size += len(data)
                        if size > image_limit:
                            _kill(proc)
                            image = None
                            sel.unregister(key.fileobj)
                            open_streams -= 1
                        else:
                            image.append(data)
                    else:
                        chunks.append(data)
                        if progress is not None:
                            said, last = _tell(progress, chunks, said, last, tokens)
            proc.wait(timeout=None if deadline is None else max(deadline - time.monotonic(), 0.1))
        except BaseException:
            _kill(proc)
            proc.wait()
            raise
        finally:
            proc.stdout.close()
            proc.stderr.close()
    return proc.returncode, b"".join(chunks).decode("utf-8", "replace"), None if image is None else b"".join(image)


def _kill(proc):
    """Kill POV-Ray's process group: bubblewrap, the sandbox's init and so all inside."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(ProcessLookupError):
        proc.kill()


def _tell(progress, chunks, said, last, tokens=None):
    """Tell ``progress`` what POV-Ray's latest words say it is doing, at most every
    :data:`_REPORT_EVERY` seconds : the (message, time) last told. ``tokens``, the scene's
    estimated size, gives the parse a total."""
    tail = b"".join(chunks[-2:])[-4096:]
    now = time.monotonic()
    traced = list(_TRACING.finditer(tail))
    parsed = list(_PARSING.finditer(tail))
    if traced:
        done, total = (int(g) for g in traced[-1].groups())
        share = 100 * done // max(total, 1)
        if said is not None and said.startswith("POV-Ray tracing: "):
            # POV-Ray's threads report as each finishes a block, not always in order: the
            # share told never goes back
            share = max(share, int(said.split(": ")[1].split("%")[0]))
        message = f"POV-Ray tracing: {share}% of {total:,} pixels"
    elif parsed:
        message = parse_message(int(parsed[-1].group(1)) * 1000, tokens)
    else:
        return said, last
    if message != said and now - last >= _REPORT_EVERY:
        progress(message)
        return message, now
    return said, last


def parse_message(read: int, tokens: int | None = None) -> str:
    """``"POV-Ray parsing: 1.2M of ~3.4M tokens (35%)"``: ``read`` tokens of an estimated
    ``tokens`` (the tokens read alone when that is None or 0)."""
    if not tokens:
        return f"POV-Ray parsing: {_millions(read)} tokens"
    if read > tokens:
        return f"POV-Ray parsing: {_millions(read)} tokens, more than the ~{_millions(tokens)} estimated"
    return f"POV-Ray parsing: {_millions(read)} of ~{_millions(tokens)} tokens ({100 * read // tokens}%)"


def _millions(n):
    return f"{n / 1e6:.1f}M" if n >= 100_000 else f"{n / 1000:.0f}K"


def camera_rays(log: str) -> int | None:
    """The camera rays POV-Ray traced, from its statistics (``Rays:``), or None."""
    m = re.search(r"^Rays:\s+(\d+)", log, re.MULTILINE)
    return int(m.group(1)) if m else None


def _failure(log, scene, source, line_offset=0):
    """One paragraph from POV-Ray's output: its error lines, the template named."""
    # POV-Ray wraps its messages at 80 columns, continuing them on lines indented by a space.
    lines = []
    for line in log.splitlines():
        if line.startswith(" ") and lines and line.strip():
            lines[-1] += " " + line.strip()
        elif line.strip():
            lines.append(line.strip())
    errors = [l for l in lines if ("Error" in l or "error" in l) and "Possible Parse Error" not in l]
    if not errors:
        errors = [l.strip() for l in lines[-6:]]
    text = " ".join(dict.fromkeys(errors))  # keep order, drop repeats
    if source:
        text = re.sub(rf"File '(?:[^']*/)?{re.escape(scene)}' line (\d+)",
                      lambda m: f"File '{source}' line {int(m.group(1)) - line_offset}", text)
    return f"POV-Ray failed: {text}"
