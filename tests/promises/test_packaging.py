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

PACKAGE = Path(__file__).parents[2] / "tsvpov"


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


@pytest.mark.slow
def test_build_needs_only_numpy_and_click(bare_python, tmp_path):
    out = bare_python("-c", "import tsvpov.model.build, sys; print(sorted(m for m in sys.modules if m in "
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
@pytest.mark.slow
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

#: The stages, lowest first: a module may import from its own stage and those before it.
STAGES = ("util", "geometry", "model", "shade", "style", "render", "anim", "exchange", "cli")
#: Imported inside functions, so that a command that does not need them runs without them.
OPTIONAL = {"OpenImageIO", "trimesh", "imageio_ffmpeg", "distributed", "dask", "pxr", "cryptography"}
HEAVY = OPTIONAL | {"click"}


def _module_name(path):
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path, *, inner=None):
    """``(module, names)`` of every import in a file that runs, relative ones resolved within
    tsvpov; with ``inner`` True only those inside a function, with False only those outside.

    Imports under ``if TYPE_CHECKING:`` are left out: they name a later stage's types in an
    annotation (the model's ``build`` takes a ``Hairstyle``) and never run."""
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    package = list(rel.parts[:-1])
    found = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and ast.unparse(child.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
                continue  # names for annotations only: never imported when the code runs
            here = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if inner is None or inner == here:
                if isinstance(child, ast.ImportFrom):
                    base = package[:len(package) - child.level + 1] if child.level else []
                    module = ".".join(base + ([child.module] if child.module else []))
                    found.append((module, [a.name for a in child.names]))
                elif isinstance(child, ast.Import):
                    found.extend((a.name, []) for a in child.names)
            visit(child, here)

    visit(ast.parse(path.read_text()), False)
    return found


def _modules():
    return sorted(p for p in PACKAGE.rglob("*.py"))


def _stage(module):
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "tsvpov" else None


def test_every_module_lives_in_a_stage():
    loose = [p.name for p in PACKAGE.glob("*.py") if p.name not in ("__init__.py", "__main__.py")]
    assert loose == []
    assert {p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__" and not p.is_symlink()} \
        == set(STAGES)
    for stage in STAGES:
        doc = ast.get_docstring(ast.parse((PACKAGE / stage / "__init__.py").read_text()))
        assert doc and len(doc) > 80, f"{stage}/__init__.py says what the stage does and hands on"


@pytest.mark.slow
def test_each_stage_imports_only_itself_and_the_stages_before_it():
    for path in _modules():
        own = "cli" if path.name == "__main__.py" else _stage(_module_name(path))
        if own is None:
            continue
        for module, names in _imports(path):
            other = _stage(module)
            if module == "tsvpov":
                assert names == ["__version__"], f"{path}: from tsvpov import {names}"
            elif other is not None:
                assert STAGES.index(other) <= STAGES.index(own), f"{path} ({own}) imports {module}"


def test_functions_import_nothing_but_the_optional_extras():
    for path in _modules():
        for module, _ in _imports(path, inner=True):
            assert module.split(".")[0] in OPTIONAL, f"{path} imports {module} inside a function"


def test_the_module_graph_has_no_circle():
    graph = {}
    for path in _modules():
        name = _module_name(path)
        edges = set()
        for module, names in _imports(path):
            if not module.startswith("tsvpov"):
                continue
            for n in names or [""]:  # "from tsvpov.x import y" may name a module y
                candidate = f"{module}.{n}"
                edges.add(candidate if (PACKAGE.parent / (candidate.replace(".", "/") + ".py")).exists() else module)
        graph[name] = edges - {name}
    done, path = set(), []

    def walk(node):
        if node in path:
            raise AssertionError("import circle: " + " → ".join(path[path.index(node):] + [node]))
        if node in done:
            return
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if not nxt.endswith("__init__") and nxt in graph and not graph[nxt] is None:
                walk(nxt)
        path.pop()
        done.add(node)

    for node in sorted(graph):
        walk(node)


def test_render_stage_does_not_build_and_scene_writer_does_not_shade():
    for path in (PACKAGE / "render" / "pov").glob("*.py"):
        stages = {_stage(m) for m, _ in _imports(path)}
        assert not stages & {"model", "shade", "style", "anim"}, path.name
    for name in ("trace.py", "folder.py", "options.py", "image.py"):
        stages = {_stage(m) for m, _ in _imports(PACKAGE / "render" / name)}
        assert not stages & {"model", "style"}, name


def test_no_module_imports_another_modules_private_names():
    for path in _modules():
        for module, names in _imports(path):
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            assert not (module.startswith("tsvpov") and private), f"{path.name} imports {private} from {module}"


def test_the_model_imports_nothing_heavy():
    for stage in ("util", "geometry", "model", "shade", "style"):
        for path in (PACKAGE / stage).glob("*.py"):
            modules = {m.split(".")[0] for m, _ in _imports(path, inner=False)}
            assert not modules & HEAVY, path


# --- types at the hand-offs -----------------------------------------------------------------

def _public_functions(path):
    """``(name, node)`` of a module's public functions and its public classes' public methods
    (not nested functions, not the click commands, which click calls)."""
    tree = ast.parse(path.read_text())
    found = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
            decorators = {ast.unparse(d).split("(")[0] for d in node.decorator_list}
            if not any(d.startswith(("main.", "click.")) for d in decorators):
                found.append((node.name, node))
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            found += [(f"{node.name}.{f.name}", f) for f in node.body
                      if isinstance(f, ast.FunctionDef) and not f.name.startswith("_")]
    return found


def test_public_functions_say_their_types():
    untyped = []
    for path in _modules():
        for name, node in _public_functions(path):
            args = node.args.posonlyargs + node.args.args + node.args.kwonlyargs
            args += [a for a in (node.args.vararg, node.args.kwarg) if a is not None]
            missing = [a.arg for a in args if a.annotation is None and a.arg not in ("self", "cls")]
            if missing or node.returns is None:
                untyped.append(f"{path.relative_to(PACKAGE.parent)}: {name}"
                               + (f" ({', '.join(missing)})" if missing else "") + (" → ?" if node.returns is None else ""))
    assert not untyped, f"{len(untyped)} public functions without types:\n" + "\n".join(untyped)


def test_the_tests_mirror_the_package():
    tests = PACKAGE.parent / "tests"
    folders = {p.name for p in tests.iterdir() if p.is_dir() and p.name not in ("references", "output", "__pycache__")}
    assert folders == set(STAGES) | {"promises"}
    assert [p.name for p in tests.glob("test_*.py")] == []  # every test in the folder of what it tests


def test_the_package_ships_its_types():
    assert (PACKAGE / "py.typed").is_file()
