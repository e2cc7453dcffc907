"""The package's shape: the model on NumPy and click alone, extras named when missing,
``python -m tsvpov``, and a module graph in which each stage imports only what it needs."""

import ast
import subprocess
import sys
from pathlib import Path

import click
import numpy
import pytest

from conftest import SCENES

PACKAGE = Path(__file__).parent.parent / "tsvpov"


@pytest.fixture(scope="module")
def bare_python(tmp_path_factory):
    """A Python that sees the standard library, NumPy, click and tsvpov, and nothing else.

    ``-S`` leaves out site-packages; a folder of links to NumPy, click and tsvpov is the
    whole of ``PYTHONPATH``.
    """
    site = tmp_path_factory.mktemp("site")
    for module in (numpy, click):
        installed = Path(module.__file__).resolve().parent.parent
        for entry in installed.iterdir():
            if entry.name.split("-")[0].split(".")[0] == module.__name__:
                (site / entry.name).symlink_to(entry)
    (site / "tsvpov").symlink_to(PACKAGE.resolve())

    def python(*args, cwd):
        return subprocess.run([sys.executable, "-S", *args], cwd=cwd, capture_output=True, text=True,
                              env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"})

    return python


def test_the_bare_python_really_lacks_the_extras(bare_python, tmp_path):
    for module in ("OpenImageIO", "trimesh", "imageio_ffmpeg", "distributed"):
        assert bare_python("-c", f"import {module}", cwd=tmp_path).returncode == 1
    assert bare_python("-c", "import numpy, click", cwd=tmp_path).returncode == 0


def test_build_needs_only_numpy_and_click(bare_python, tmp_path):
    out = bare_python("-c", "import tsvpov.build, sys; print(sorted(m for m in sys.modules if m in "
                      "('OpenImageIO', 'trimesh', 'imageio_ffmpeg', 'distributed', 'click')))", cwd=tmp_path)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stderr
    result = bare_python("-m", "tsvpov", "build", str(SCENES / "plate2.toml"), "-o", "x.npz", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "4000 strands" in result.stdout and (tmp_path / "x.npz").is_file()
    assert bare_python("-m", "tsvpov", "stats", "x.npz", cwd=tmp_path).returncode == 0
    # the default head is made with NumPy too, so a scene folder needs no extra either
    scene = bare_python("-m", "tsvpov", "scene", str(SCENES / "plate2.toml"), "-o", "scene", "--hairs", "50",
                        cwd=tmp_path)
    assert scene.returncode == 0 and (tmp_path / "scene" / "tsv_head.inc").stat().st_size > 1000, scene.stderr


@pytest.mark.parametrize("command, extra", [
    (["render", str(SCENES / "plate2.toml"), "-o", "x.png"], "render"),
    (["animate", str(SCENES / "plate3.toml"), "-o", "frames"], "render"),
])
def test_commands_that_need_an_extra_say_which(bare_python, tmp_path, command, extra):
    result = bare_python("-m", "tsvpov", *command, cwd=tmp_path)
    assert result.returncode == 1, result.stderr
    assert f"pip install 'tsvpov[{extra}]'" in result.stderr and "Traceback" not in result.stderr
    assert list(tmp_path.iterdir()) == []  # refused before any work


def test_python_dash_m_runs_the_command_line():
    out = subprocess.run([sys.executable, "-m", "tsvpov", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("tsvpov, version")


def test_version_names_the_povray_found(run, tmp_path, monkeypatch):
    fake = tmp_path / "povray"
    fake.write_text("#!/bin/sh\necho 'POV-Ray 3.7.0.10.unofficial' >&2\n")
    fake.chmod(0o755)
    monkeypatch.setenv("TSVPOV_POVRAY", str(fake))
    assert f"POV-Ray 3.7.0.10 ({fake})" in run("--version").output
    monkeypatch.setenv("TSVPOV_POVRAY", str(tmp_path / "none"))
    result = run("--version")
    assert result.exit_code == 0 and "POV-Ray: none usable" in result.output


# --- the module graph ---------------------------------------------------------------------

def _imports(path):
    """``(module, names)`` of every import in a file, relative ones resolved within tsvpov."""
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    package = list(rel.parts[:-1])
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            found.append((module, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            found.extend((a.name, []) for a in node.names)
    return found


def _modules():
    return sorted(p for p in PACKAGE.rglob("*.py"))


def test_render_stage_does_not_build_and_scene_writer_does_not_shade():
    render = {m for m, _ in _imports(PACKAGE / "render.py")}
    assert "tsvpov.build" not in render and "tsvpov.hairstyle" not in render
    for path in (PACKAGE / "pov").glob("*.py"):
        modules = {m for m, _ in _imports(path)}
        assert "tsvpov.shading" not in modules and "tsvpov.build" not in modules, path.name


def test_no_module_imports_another_modules_private_names():
    for path in _modules():
        for module, names in _imports(path):
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            assert not (module.startswith("tsvpov") and private), f"{path.name} imports {private} from {module}"


def test_the_model_imports_nothing_heavy():
    heavy = {"OpenImageIO", "trimesh", "imageio_ffmpeg", "distributed", "click"}
    model = ("lagrange", "coons", "shell", "particles", "comb", "reconstruct", "shadow", "shading", "build",
             "hairstyle", "tomlfile", "constants", "errors")
    for name in model:
        modules = {m.split(".")[0] for m, _ in _imports(PACKAGE / f"{name}.py")}
        assert not modules & heavy, name
