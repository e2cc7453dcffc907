"""POV-Ray's sandbox when tsvpov runs as root (CI, containers, render workers): the code
inside runs as nobody on the host too, writes nothing the host keeps, and its output is
bytes on a pipe, never a file it could turn into a link."""

import os
import shutil
import stat
import tempfile
import textwrap
from pathlib import Path

import pytest

from tsvpov.util.files import temporary_base, temporary_folder
from tsvpov.render.pov import povray as pov

from conftest import SCENES
from test_hardening import fake_povray

as_root = pytest.mark.skipif(os.geteuid() != 0, reason="what the sandbox does for root")


@pytest.fixture
def open_folder():
    """A folder anyone may enter (0755), beside the temporaries, not one of tsvpov's."""
    folder = Path(tempfile.mkdtemp(prefix="sandbox-test-", dir=temporary_base()))
    folder.chmod(0o755)
    yield folder
    shutil.rmtree(folder)


def _render(tmp_path, body, monkeypatch, **kw):
    fake = fake_povray(tmp_path / "tools", body, image_out=True)
    monkeypatch.setenv("TSVPOV_POVRAY", str(fake))
    povray = pov.find_povray()
    with temporary_folder("test") as folder:
        (folder / "scene.pov").write_text("// a stand-in reads nothing of it\n")
        return pov.run_povray(povray, folder / "scene.pov", tmp_path / "out.png", width=4, height=4, threads=1, **kw)


def _setuid_files(*folders):
    found = []
    for folder in folders:
        for root, dirs, files in os.walk(folder):
            for name in dirs + files:
                st = os.lstat(os.path.join(root, name))
                if st.st_mode & (stat.S_ISUID | stat.S_ISGID) and not stat.S_ISDIR(st.st_mode):
                    found.append(os.path.join(root, name))
    return found


@as_root
@pytest.mark.povray
def test_a_root_run_sandbox_is_nobody_on_the_host(tmp_path, monkeypatch, open_folder):
    (open_folder / "secret.txt").write_text("hunter2")
    (open_folder / "secret.txt").chmod(0o600)  # root's own: a root-mapped sandbox user could read it
    with pytest.raises(pov.PovRayError) as failure:
        _render(tmp_path, f'cat {open_folder}/secret.txt; echo "ran, read=$?"; exit 1\n', monkeypatch,
                read=[open_folder])
    assert "secret.txt: Permission denied" in str(failure.value) and "hunter2" not in str(failure.value)


@as_root
@pytest.mark.povray
def test_nothing_the_sandbox_creates_outlives_it(tmp_path, monkeypatch, open_folder):
    png = open_folder / "tiny.png"
    png.write_bytes(pov.PNG_SIGNATURE + b"rest of a png")
    png.chmod(0o644)
    body = textwrap.dedent(f"""\
        for arg; do case "$arg" in +I*) scene="${{arg#+I}}";; esac; done
        for dir in /tmp "$HOME" "$PWD" "$(dirname "$scene")" /; do
          cp /bin/sh "$dir/rootshell" 2>/dev/null && chmod 4755 "$dir/rootshell" 2>/dev/null
          ln -s /etc/shadow "$dir/out.png" 2>/dev/null
        done
        cat {png}
        """)
    before = set(os.listdir(temporary_base()))
    _render(tmp_path, body, monkeypatch, read=[open_folder])
    # the image is what the stand-in wrote on its output, in a file of tsvpov's own
    out = tmp_path / "out.png"
    assert not out.is_symlink() and out.read_bytes() == png.read_bytes()
    assert os.lstat(out).st_nlink == 1 and os.lstat(out).st_uid == os.geteuid()
    assert _setuid_files(tmp_path, open_folder, *Path(temporary_base()).glob("tsvpov-*")) == []
    assert set(os.listdir(temporary_base())) <= before  # the run's temporaries are gone


@pytest.mark.povray
def test_an_output_that_is_not_an_image_or_far_too_large_is_refused(tmp_path, monkeypatch):
    with pytest.raises(pov.PovRayError, match="without writing a PNG"):
        _render(tmp_path, "echo hello\n", monkeypatch)
    assert not (tmp_path / "out.png").exists()
    with pytest.raises(pov.PovRayError, match="more than a 4x4 image can hold"):
        _render(tmp_path / "big", "cat /dev/zero\n", monkeypatch)


@pytest.mark.povray
def test_a_memory_limit_too_small_to_start_povray_says_so(tmp_path, monkeypatch):
    with pytest.raises(pov.PovRayError, match="too little for POV-Ray"):
        _render(tmp_path, "exit 0\n", monkeypatch, limits=pov.Limits(memory=10 * 2**20))


def test_the_memory_limit_stays_under_the_hard_limit(monkeypatch):
    import resource

    monkeypatch.setattr(resource, "getrlimit", lambda which: (2 * 2**30, 4 * 2**30))
    assert pov.memory_limit(8 * 2**30) == 4 * 2**30
    assert pov.memory_limit(2**30) == 2**30
    assert pov.memory_limit(0) == 4 * 2**30
    monkeypatch.setattr(resource, "getrlimit", lambda which: (32 * 2**20, 32 * 2**20))
    with pytest.raises(pov.PovRayError, match="hard address-space limit of 32M"):
        pov.memory_limit(8 * 2**30)


def test_a_memory_limit_too_small_for_povray_is_bad_input(run, tmp_path):
    result = run("render", SCENES / "plate2.toml", "--hairs", "10", "--width", "8", "--height", "8", "-o",
                 tmp_path / "out.png", "--memory-limit", "10M")
    assert result.exit_code == 2 and "too little for POV-Ray" in result.output
    assert "libstdc++" not in result.output and not (tmp_path / "out.png").exists()


@pytest.mark.povray
def test_a_hard_address_space_limit_below_the_default_still_renders(tmp_path):
    """`ulimit -Hv` of 6 GB, below the default --memory-limit 8G: POV-Ray gets the 6 GB."""
    import resource
    import subprocess
    import sys

    def limited():
        resource.setrlimit(resource.RLIMIT_AS, (6 * 2**30, 6 * 2**30))

    out = tmp_path / "out.png"
    done = subprocess.run([sys.executable, "-m", "tsvpov", "render", str(SCENES / "plate2.toml"), "--hairs", "10",
                           "--width", "8", "--height", "8", "-o", str(out), "-q"], preexec_fn=limited,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert out.is_file()


@pytest.mark.povray
@pytest.mark.parametrize("bundled", [True, False])
def test_the_time_limit_blames_a_loop_only_in_the_users_template(tmp_path, monkeypatch, bundled):
    from tsvpov.render.pov.template import bundled_templates

    source = bundled_templates()["default"] if bundled else tmp_path / "mine.pov"
    with pytest.raises(pov.PovRayError) as stopped:  # a POV-Ray that never ends, stopped after 1 s
        _render(tmp_path, "exec tail -f /dev/null\n", monkeypatch, source=str(source), limits=pov.Limits(seconds=1))
    assert "time limit of 1 s" in str(stopped.value) and "--time-limit" in str(stopped.value)
    assert ("loop in the template" in str(stopped.value)) is not bundled
