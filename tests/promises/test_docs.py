"""The README's recipes run, the commands the docs show exist, and the docs' links resolve.

A recipe is a ```sh block under the README's "## Recipes" heading. Its lines run in order
in a temporary folder that holds a copy of ``scenes/``:

- ``tsvpov …`` lines through click's CliRunner, with small sizes appended (click keeps
  the last value of a repeated option, so ``--width 64`` after ``--width 1024`` wins);
- ``cp``, ``mkdir`` and ``sed`` lines through the shell;
- ``make …`` and ``.venv/bin/…`` lines (the recipe for running the tests) are not run.

``animate`` has no ``--hairs``, so the copy of ``scenes/`` has a fiftieth of the hair in
every patch. The lights' shadow maps and the grid that culls hidden hair cost seconds at any
size, so every recipe but the first also gets ``--shadow tsv --no-cull`` (their own tests
are elsewhere); the first runs with the scene's own look. Each command must exit 0 and leave
the file it names with ``-o`` (and ``--video``). Recipes that start POV-Ray are marked
``povray``.
"""

import re
import shutil
import shlex
import subprocess
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from tsvpov.cli import main

ROOT = Path(__file__).parents[2]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
SCENES = ROOT / "scenes"

#: The pages the README must link to.
PAGES = ("cli.md", "hairstyle.md", "animation.md", "templates.md", "outputs.md", "security.md",
         "benchmarks.md", "architecture.md", "paper-notes.md")

#: Commands that start POV-Ray.
POVRAY = {"render", "trace", "animate", "plates"}

SHELL = ("cp", "mkdir", "sed")  # run through the shell
NOT_RUN = ("make", ".venv/bin/")  # the recipe for running the tests

_FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", re.M | re.S)


def _sections(text, level):
    """``{title: body}`` of the headings of ``level`` (2 for ``##``), outside fences."""
    bare = _FENCE.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)  # same offsets
    marks = [(m.start(), m.group(1)) for m in re.finditer(rf"^{'#' * level} (.+)$", bare, re.M)]
    ends = [start for start, _ in marks[1:]] + [len(text)]
    return {title: text[start:end] for (start, title), end in zip(marks, ends)}


def _recipes():
    """``[(title, [line, …])]``: the README's recipes, each line a command."""
    recipes_section = _sections(README.read_text(), 2)["Recipes"]
    found = []
    for title, body in _sections(recipes_section, 3).items():
        lines = [line.strip() for lang, block in _FENCE.findall(body) if lang == "sh"
                 for line in block.splitlines()]
        found.append((title, [line for line in lines if line and not line.startswith("#")]))
    return found


def _needs_povray(lines):
    return any(line.split()[:2][-1] in POVRAY for line in lines if line.startswith("tsvpov "))


def _slug(title):
    return re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-")


RECIPES = _recipes()


def _is_animation(path):
    return path.suffix == ".toml" and path.exists() and re.search(r"(?m)^\[\[key\]\]", path.read_text())


def _overrides(args, cwd, cheap):
    """What to append to ``tsvpov ARGS`` to make it small (and, if ``cheap``, quick)."""
    command = args[0]
    source = next((cwd / a for a in args[1:] if a.endswith((".toml", ".npz"))), None)
    animation = source is not None and _is_animation(source)
    hairs = [] if animation else ["--hairs", "200"]
    look = ["--shadow", "tsv", "--no-cull"] if cheap else []
    return {
        "render": ["--width", "64", "--height", "64", *hairs, "--preview", *look],
        "scene": ["--width", "64", "--height", "64", *hairs, *look],
        "trace": ["--width", "64", "--height", "64", "--preview"],
        "animate": ["--width", "32", "--height", "32", "--preview", "--frames", "1-2", "--jobs", "1", *look],
        "build": ["--frames", "1-2"] if animation else hairs,
        "check": hairs,
        "stats": hairs,
        "plates": ["--size", "16"],
    }.get(command, [])


def _outputs(args):
    """The files a command names with ``-o``/``--output`` and ``--video``."""
    return [value for flag, value in zip(args, args[1:]) if flag in ("-o", "--output", "--video")]


@pytest.fixture
def workspace(tmp_path, monkeypatch):
    """A temporary folder with a copy of scenes/, a fiftieth of the hair in each patch."""
    (tmp_path / "scenes").mkdir()
    for scene in SCENES.glob("*.toml"):
        text = re.sub(r"(?m)^hairs = (\d+)", lambda m: f"hairs = {max(1, int(m.group(1)) // 50)}",
                      scene.read_text())
        (tmp_path / "scenes" / scene.name).write_text(text)
    shutil.copytree(SCENES / "guides", tmp_path / "scenes" / "guides")  # the guide files scenes/guides.toml reads
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _run_line(line, cwd, cheap):
    if line.startswith("tsvpov "):
        args = shlex.split(line, comments=True)[1:]
        result = CliRunner().invoke(main, args + _overrides(args, cwd, cheap))
        detail = result.output + (repr(result.exception) if result.exception else "")
        assert result.exit_code == 0, f"{line}\nexit {result.exit_code}\n{detail}"
        for out in _outputs(args):
            assert (cwd / out).exists(), f"{line}: no {out}"
        if not _outputs(args):
            assert result.output.strip(), f"{line}: printed nothing"
    elif line.split()[0] in SHELL:
        edited = shlex.split(line)[-1] if line.startswith("sed -i") else None
        before = (cwd / edited).read_text() if edited else None
        subprocess.run(line, shell=True, cwd=cwd, check=True)
        if edited:
            assert (cwd / edited).read_text() != before, f"{line}: the edit matched nothing"
    else:
        assert line.startswith(NOT_RUN), f"a recipe line of no known kind: {line}"


def test_recipes_found():
    titles = [title for title, _ in RECIPES]
    assert len(titles) >= 8, titles
    for title, lines in RECIPES:
        assert lines, f"recipe {title!r} has no ```sh block"
        for line in lines:
            assert line.startswith("tsvpov ") or line.split()[0] in SHELL or line.startswith(NOT_RUN), line


@pytest.mark.parametrize("index, lines", [
    pytest.param(i, lines, id=_slug(title), marks=[pytest.mark.povray] if _needs_povray(lines) else [])
    for i, (title, lines) in enumerate(RECIPES) if not all(line.startswith(NOT_RUN) for line in lines)
])
@pytest.mark.slow
def test_recipe_runs(index, lines, workspace):
    for line in lines:
        _run_line(line, workspace, cheap=index > 0)


# --- the commands the docs show ----------------------------------------------------------

def _doc_files():
    return [README, *sorted(DOCS.glob("*.md"))]


def _shown_commands(text):
    """Every ``tsvpov …`` the text shows: in fenced blocks (with their indented continuation
    lines) and in inline code."""
    commands = []
    for _, block in _FENCE.findall(text):
        for line in re.sub(r"\n[ \t]+(?=\[|-)", " ", block).splitlines():
            if line.startswith("tsvpov "):
                commands.append(line.split(" #")[0])
    bare = _FENCE.sub("", text)
    commands += re.findall(r"`(tsvpov [^`]+)`", bare)
    return commands


def _option_names(command):
    names = set()
    for param in command.params:
        if isinstance(param, click.Option):
            names.update(param.opts, param.secondary_opts)
    return names


@pytest.mark.parametrize("path", _doc_files(), ids=lambda p: p.name)
def test_shown_commands_exist(path):
    shown = _shown_commands(path.read_text())
    for line in shown:
        words = [w for w in re.split(r"[\s\[\]|/]+", line) if w][1:]
        while words and words[0].startswith("-"):
            assert words.pop(0) in _option_names(main) | {"-h"}, f"{path.name}: {line}"
        name = words[0] if words else ""
        if name not in main.commands:
            assert name.isupper() or name in ("COMMAND", "..."), f"{path.name}: no command {name!r}: {line}"
            continue
        known = _option_names(main.commands[name])
        for word in words[1:]:
            if word.startswith("-") and word not in ("-", "--"):
                option = word.split("=")[0].rstrip(",.;:")
                assert option in known, f"{path.name}: `tsvpov {name}` has no {option}: {line}"


#: Options of other programs that the docs mention: Dask's, for a cluster on TLS.
OTHER_OPTIONS = {"--tls-ca-file", "--tls-cert", "--tls-key"}


@pytest.mark.parametrize("path", [p for p in _doc_files() if p.name != "paper-notes.md"], ids=lambda p: p.name)
def test_mentioned_options_exist(path):
    """Every ``--option`` the page names anywhere is an option of some command."""
    known = _option_names(main) | {"--help"} | OTHER_OPTIONS
    for command in main.commands.values():
        known |= _option_names(command)
    unknown = set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", path.read_text())) - known
    assert not unknown, f"{path.name} names options no command has: {sorted(unknown)}"


# --- links and size -----------------------------------------------------------------------

def _slugs(path):
    """GitHub's anchors of the headings of ``path``."""
    seen, slugs = {}, set()
    bare = _FENCE.sub("", path.read_text())
    for heading in re.findall(r"^#{1,6} (.+)$", bare, re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        slugs.add(slug if n == 0 else f"{slug}-{n}")
    return slugs


def _links(path):
    bare = _FENCE.sub("", path.read_text())
    bare = re.sub(r"`[^`\n]*`", "", bare)
    return re.findall(r"\]\(([^)\s]+)\)", bare)


@pytest.mark.parametrize("path", _doc_files(), ids=lambda p: p.name)
def test_links_resolve(path):
    for link in _links(path):
        if re.match(r"[a-z]+:", link):
            continue
        target, _, anchor = link.partition("#")
        file = (path.parent / target).resolve() if target else path
        assert file.exists(), f"{path.name}: {link} leads nowhere"
        if anchor and file.suffix == ".md":
            assert anchor in _slugs(file), f"{path.name}: {link}: no heading #{anchor} in {file.name}"


def test_readme_links_every_page():
    linked = {link.partition("#")[0] for link in _links(README)}
    missing = [page for page in PAGES if f"docs/{page}" not in linked]
    assert not missing, f"README.md does not link to {missing}"


def test_readme_is_short():
    assert len(README.read_text().splitlines()) <= 300


# --- the examples of the formats ---------------------------------------------------------

def _toml_blocks(path):
    return [block for lang, block in _FENCE.findall(path.read_text()) if lang == "toml"]


@pytest.mark.slow
@pytest.mark.parametrize("path", [README, DOCS / "hairstyle.md", DOCS / "animation.md"], ids=lambda p: p.name)
def test_examples_check(path, workspace):
    for i, block in enumerate(_toml_blocks(path)):
        example = workspace / "scenes" / f"example{i}.toml"
        example.write_text(block)
        result = CliRunner().invoke(main, ["check", str(example)])
        assert result.exit_code == 0, f"{path.name}, example {i}:\n{result.output}"
