"""Running POV-Ray: finding it, checking its version, and rendering in a sandbox.

Scenes may be built from hairstyle files written by strangers, so POV-Ray never runs with
more than the render's own folder. POV-Ray's own guard (``povray.conf``, ``[File I/O
Security] restricted``) is written for every render, but Debian's POV-Ray 3.7.0.10 does
not enforce it: its reader of that setting is broken (a ``!=`` for ``==``), and a scene can
write anywhere the user can. The real guard is therefore the operating system's:
bubblewrap (``bwrap``) runs POV-Ray with a read-only ``/usr``, the render folder as the only
writable place, no network and no other process in sight. ``TSVPOV_SANDBOX=off`` runs it
bare, for scenes you trust on machines without bubblewrap.
"""

import functools
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from ..errors import TsvpovError

MIN_VERSION = (3, 7)
#: Adaptive supersampling, jitter off: the same image every time. Used by ``render`` and
#: in the command ``tsvpov scene`` prints for rendering by hand.
ADAPTIVE_AA = ("+A0.3", "+AM2", "+R3", "-J")

#: Written as the render folder's ``$HOME/.povray/3.7/povray.conf``.
POVRAY_CONF = """\
[File I/O Security]
restricted
[Shellout Security]
forbidden
[Permitted Paths]
read* = /usr/share/povray-3.7/include
read+write = {directory}
"""


class PovRayError(TsvpovError):
    """POV-Ray is missing, too old, or failed; the message carries POV-Ray's own words."""


@dataclass(frozen=True)
class PovRay:
    """A usable POV-Ray: its binary and version."""

    binary: str
    version: tuple


def find_povray():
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


def hand_command(scene, *, width, height):
    """The command that renders a scene folder by hand as ``render`` would (``-D``: no
    preview window, which Debian's POV-Ray otherwise draws in ANSI on a terminal) : list."""
    return ["povray", f"+W{width}", f"+H{height}", "-D", *ADAPTIVE_AA, str(scene)]


def sandbox(directory, binary):
    """The command prefix that confines POV-Ray to ``directory`` (empty when sandboxing is off)."""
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
    prefix = [bwrap, "--unshare-all", "--die-with-parent", "--new-session", "--ro-bind", "/usr", "/usr"]
    for top in ("/bin", "/sbin", "/lib", "/lib32", "/lib64"):
        p = Path(top)
        if p.is_symlink():
            prefix += ["--symlink", os.readlink(p), top]
        elif p.is_dir():
            prefix += ["--ro-bind", top, top]
    for extra in ("/etc/povray", "/etc/ld.so.cache", "/etc/alternatives", str(Path(binary).resolve().parent)):
        if Path(extra).exists():
            prefix += ["--ro-bind", extra, extra]
    prefix += ["--proc", "/proc", "--dev", "/dev"]
    _check_sandbox(tuple(prefix))
    directory = str(Path(directory).resolve())
    return prefix + ["--bind", directory, directory, "--chdir", directory, "--setenv", "HOME", directory]


@functools.lru_cache(maxsize=4)
def _check_sandbox(prefix):
    try:
        out = subprocess.run([*prefix, "true"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        out = None
        detail = str(e)
    if out is None or out.returncode != 0:
        detail = out.stderr.strip() if out is not None else detail
        raise PovRayError(f"bubblewrap cannot create a sandbox on this machine ({detail}). Allow "
                          "unprivileged user namespaces, or set TSVPOV_SANDBOX=off to run POV-Ray "
                          "unconfined, only for scenes you trust.")


def render(povray, directory, *, scene, output, width, height, threads, antialias, quality=9, declares=None,
           source=None, line_offset=0):
    """Render ``directory/scene`` to ``directory/output``, a linear 16-bit PNG.

    Parameters
    ----------
    antialias : bool
        POV-Ray's adaptive supersampling (:data:`ADAPTIVE_AA`) with jitter off, so that the
        image is the same every time.
    declares : dict of str to float
        ``Declare=`` values for the scene.
    source : str or None
        What to call ``scene`` in error messages (the template it was made from).
    line_offset : int
        Lines of ``scene`` before the template's first, subtracted from POV-Ray's line numbers.

    Returns
    -------
    str
        POV-Ray's output (its statistics: parse and trace times).

    Raises
    ------
    PovRayError
        With POV-Ray's own message (file and line) when it fails.
    """
    directory = Path(directory)
    conf = directory / ".povray" / "3.7"
    conf.mkdir(parents=True, exist_ok=True)
    (conf / "povray.conf").write_text(POVRAY_CONF.format(directory=directory.resolve()))
    args = [f"+I{scene}", f"+O{output}", "+FN16", "File_Gamma=1.0", f"+W{width}", f"+H{height}", "-D", "-P",
            f"+WT{max(1, threads)}", f"+Q{quality}"]
    args += list(ADAPTIVE_AA) if antialias else ["-A"]
    args += [f"Declare={k}={v!r}" for k, v in (declares or {}).items()]
    cmd = [*sandbox(directory, povray.binary), povray.binary, *args]
    try:
        out = subprocess.run(cmd, cwd=directory, capture_output=True, text=True, errors="replace")
    except OSError as e:
        raise PovRayError(f"{povray.binary} could not be started ({e}).") from None
    image = directory / output
    if out.returncode != 0 or not image.is_file():
        raise PovRayError(_failure(out.stdout + out.stderr, scene, source, line_offset))
    return out.stdout + out.stderr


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
