"""Runs stopped at chosen points (``TSVPOV_CRASH_AT``, not after a sleep): by ``kill -9`` of
the command or of its whole process group, by Ctrl-C and by SIGTERM. Afterwards: the
shell's exit status, one line and no traceback, nothing half-written, no temporary
folder and no process of the run left, and a re-run that finishes the job."""

import contextlib
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from conftest import SCENES
from tsvpov.anim.frames import existing_frames

pytestmark = pytest.mark.povray

FRAMES = [1, 2, 3, 4]  # the animation_files fixture's


@pytest.fixture
def tmpdir_of_run():
    """A temporary folder of the run's own (its TMPDIR), so that what it leaves is its."""
    folder = Path(tempfile.mkdtemp(prefix="interrupts-", dir="/tmp"))
    folder.chmod(0o711)  # the sandbox's user passes through it, as through /tmp
    yield folder
    shutil.rmtree(folder)


def tsvpov(args, tmpdir, crash=None):
    """Run ``tsvpov ARGS`` in a process group of its own : (CompletedProcess, its group's id)."""
    env = dict(os.environ, TMPDIR=str(tmpdir))
    env.pop("TSVPOV_CRASH_AT", None)
    if crash:
        env["TSVPOV_CRASH_AT"] = crash
    # Ctrl-C as a terminal sends it: a test run started in the background by a shell without
    # job control (`make test &`) inherits SIGINT ignored, and so would tsvpov, rightly.
    proc = subprocess.Popen([sys.executable, "-m", "tsvpov", *map(str, args)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=_default_sigint)
    try:
        out, err = proc.communicate(timeout=600)  # only so that a run that hangs fails, not the suite
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"tsvpov {' '.join(map(str, args))} hung (TSVPOV_CRASH_AT={crash}):\n{err[-2000:]}")
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), proc.pid


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _living(group):
    """The processes of ``group`` still alive (zombies are dead)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] != "Z" and int(fields[2]) == group:
                found.append(int(entry.name))
    return found


def assert_nothing_left(group, tmpdir, *folders):
    """No process of the run alive once it has let go (a pidfd says when each ends; the
    bound only keeps a broken run from hanging the suite), no temporary, no partial file."""
    for pid in _living(group):
        try:
            fd = os.pidfd_open(pid)
        except ProcessLookupError:
            continue
        try:
            alive = not select.select([fd], [], [], 120)[0]
            if alive:
                command = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                status = Path(f"/proc/{pid}/status").read_text()
                assert not alive, f"process {pid} of the run is still alive: {command}\n{status}"
        finally:
            os.close(fd)
    assert not [p.name for p in tmpdir.iterdir() if p.name.startswith("tsvpov-")]
    for folder in folders:
        assert not [p.name for p in folder.iterdir() if p.name.startswith(".") and p.name != ".lock"]


def _recorded(out):
    path = out / "manifest.json"
    return sorted(int(k) for k in json.loads(path.read_text())["frames"]) if path.exists() else []


def _animate(animation_files, out, *extra):
    return ["animate", animation_files, "-o", out, "--width", "32", "--height", "32", "--preview", "--template",
            "hair-only", *extra]


@pytest.mark.parametrize("crash, jobs", [
    ("frame-renamed:2:KILL:group", 1),  # a frame in place, not in the manifest
    ("frame-recorded:1:KILL", 2),  # the command alone: its workers and their POV-Rays go with it
    ("povray-started:3:KILL:group", 1),  # from a worker, POV-Ray running
])
def test_a_killed_animate_leaves_whole_frames_and_the_rerun_renders_the_rest(animation_files, tmp_path,
                                                                             tmpdir_of_run, crash, jobs):
    out = tmp_path / "frames"
    # not quiet: the progress queue to the workers is there too
    killed, group = tsvpov(_animate(animation_files, out, "--jobs", jobs), tmpdir_of_run, crash)
    assert killed.returncode == -9 and "Traceback" not in killed.stderr
    done = _recorded(out)
    assert done != FRAMES
    if crash.startswith("frame-renamed"):
        assert 2 in [n for n, _ in existing_frames(out)] and 2 not in done
    again, group2 = tsvpov(_animate(animation_files, out, "--jobs", jobs), tmpdir_of_run)
    assert again.returncode == 0, again.stderr
    assert f"{len(FRAMES) - len(done)} frame(s) rendered" in again.stdout
    assert _recorded(out) == FRAMES and [n for n, _ in existing_frames(out)] == FRAMES
    assert not (out / ".lock").exists()
    assert_nothing_left(group, tmpdir_of_run, out)
    assert_nothing_left(group2, tmpdir_of_run, out)


@pytest.mark.parametrize("crash, jobs, status, extra", [
    ("povray-started:1:INT:group", 2, 130, ()),  # Ctrl-C in the terminal: every process of the run hears it
    ("frame-recorded:1:TERM", 1, 143, ()),  # `kill PID` of the command alone
    ("povray-started:2:TERM:group", 2, 143, ()),  # a service manager's stop
    ("povray-started:1:INT:group", 2, 130, ("--scheduler", "local")),  # Dask's workers hear it too
])
def test_an_interrupted_animate_stops_cleanly(animation_files, tmp_path, tmpdir_of_run, crash, jobs, status, extra):
    out = tmp_path / "frames"
    stopped, group = tsvpov(_animate(animation_files, out, "--jobs", jobs, *extra), tmpdir_of_run, crash)
    assert stopped.returncode == status
    assert "Traceback" not in stopped.stderr and "Error" not in stopped.stderr
    assert stopped.stderr.count("tsvpov: stopped by") == 1
    assert not (out / ".lock").exists()
    assert_nothing_left(group, tmpdir_of_run, out)
    for number, path in existing_frames(out):  # whatever is there is whole and recorded
        assert number in _recorded(out)


def _render(out):
    return ["render", SCENES / "plate2.toml", "--hairs", "30", "--width", "24", "--height", "24", "-o", out]


@pytest.mark.parametrize("crash, status", [
    ("povray-started:1:TERM", 143),
    ("povray-started:1:INT:group", 130),
    ("output-written:1:INT:group", 130),
    ("temporary-made:1:TERM", 143),  # held back while the folder is made, felt as it is let go
    ("output-made:1:INT:group", 130),  # the same while the image's temporary file is made
])
def test_an_interrupted_render_leaves_no_image_and_no_temporary(tmp_path, tmpdir_of_run, crash, status):
    stopped, group = tsvpov(_render(tmp_path / "out.png"), tmpdir_of_run, crash)
    assert stopped.returncode == status and "Traceback" not in stopped.stderr
    assert "tsvpov: stopped by" in stopped.stderr.splitlines()[-1]
    assert not (tmp_path / "out.png").exists()
    assert_nothing_left(group, tmpdir_of_run, tmp_path)


def test_a_scene_interrupted_as_its_staging_folder_is_made_leaves_nothing(tmp_path, tmpdir_of_run):
    args = ["scene", SCENES / "plate2.toml", "--hairs", "30", "--width", "24", "--height", "24", "-o",
            tmp_path / "scene"]
    stopped, group = tsvpov(args, tmpdir_of_run, "staging-made:1:INT:group")
    assert stopped.returncode == 130 and "Traceback" not in stopped.stderr
    assert "tsvpov: stopped by" in stopped.stderr.splitlines()[-1]
    assert not (tmp_path / "scene").exists()
    assert_nothing_left(group, tmpdir_of_run, tmp_path)


def test_a_killed_render_leaves_nothing_after_the_next_run(tmp_path, tmpdir_of_run):
    killed, group = tsvpov(_render(tmp_path / "out.png"), tmpdir_of_run, "output-written:1:KILL")
    assert killed.returncode == -9 and not (tmp_path / "out.png").exists()
    again, group2 = tsvpov(_render(tmp_path / "out.png"), tmpdir_of_run)
    assert again.returncode == 0 and (tmp_path / "out.png").is_file()
    assert_nothing_left(group, tmpdir_of_run, tmp_path)
    assert_nothing_left(group2, tmpdir_of_run, tmp_path)


def test_what_a_run_starts_dies_with_it_even_by_kill_9(tmp_path):
    """The guard POV-Ray's sandbox starts under: a program that asks for nothing itself
    (``sleep``, here) is killed by the kernel when the process that started it is."""
    script = ("import functools, os, subprocess, sys\n"
              "from tsvpov.util.interrupts import die_with_parent\n"
              "child = subprocess.Popen(['sleep', '600'], process_group=0,\n"
              "                         preexec_fn=functools.partial(die_with_parent, os.getpid()))\n"
              "print(child.pid, flush=True)\n"
              "sys.stdin.read()\n")
    with subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                          start_new_session=True) as parent:
        sleeper = int(parent.stdout.readline())
        fd = os.pidfd_open(sleeper)
        try:
            os.kill(parent.pid, signal.SIGKILL)
            parent.wait()
            assert select.select([fd], [], [], 120)[0], "the sleep outlived the process that started it"
        finally:
            os.close(fd)
            with contextlib.suppress(ProcessLookupError):
                os.kill(sleeper, signal.SIGKILL)
