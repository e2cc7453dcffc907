"""Scene folders given to ``trace`` and frames folders given to ``encode`` by someone else:
a fuzz family of hostile folders (FIFOs, links to ``/dev/zero`` and ``/etc/shadow``, paths
out of the folder, huge files, zero and absurd sizes and frame rates). Each is bad input:
exit 2, one line, no traceback, nothing written, and nothing hangs: FIFOs are never
opened blocking, and a guard keeps even a blocking reader from waiting for ever."""

import os
import shlex
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import SMALL
from tsvpov.render.pov.scene import HEADER_LINES, scene_header

SHADOW = Path("/etc/shadow") if Path("/etc/shadow").exists() else Path("/etc/passwd")


def assert_refused(result, *words, output=None):
    """Exit 2, one line of error naming ``words``, no traceback, ``output`` not written."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and "internal error" not in result.output
    errors = [line for line in result.output.splitlines() if line.startswith("Error")]
    assert len(errors) == 1, result.output
    if not result.output.startswith("Usage:"):
        assert result.output.strip() == errors[0], result.output  # the error is all there is
    for word in words:
        assert word in errors[0], errors[0]
    assert len(errors[0]) < 700, errors[0]
    assert output is None or not Path(output).exists()


@pytest.fixture
def fifo():
    """``fifo(path)``: make a FIFO at ``path``. A guard process opens its other end each time
    a reader opens it and closes it at once, so that a reader that opens it blocking (the
    bug) gets end of file instead of waiting for ever. A process, not a thread: a library
    blocked in ``open`` may hold the GIL. It is stopped at the end of the test."""
    guards = []

    def make(path):
        os.mkfifo(path)
        guards.append(subprocess.Popen(["/bin/sh", "-c", 'while :; do : > "$1" || exit; done', "sh", str(path)],
                                       stdin=subprocess.DEVNULL))
        return path

    yield make
    for guard in guards:
        guard.kill()
        guard.wait()


# --- scene folders given to trace -------------------------------------------------------------

@pytest.fixture(scope="module")
def written_scene(tmp_path_factory):
    """A scene folder as `tsvpov scene` writes it: 10 hairs framed for 32x16."""
    from click.testing import CliRunner

    from tsvpov.cli import main

    base = tmp_path_factory.mktemp("written")
    (base / "style.toml").write_text(SMALL)
    result = CliRunner().invoke(main, ["scene", str(base / "style.toml"), "-o", str(base / "scene"), "--hairs", "10",
                                       "--width", "32", "--height", "16", "-q"])
    assert result.exit_code == 0, result.output
    return base / "scene"


@pytest.fixture
def scene_folder(written_scene, tmp_path):
    """``scene_folder(template=None)``: a fresh copy of ``written_scene`` in this test's
    folder, its header naming its own includes (as if written there), with the template's
    text replaced by ``template`` when given."""

    def make(template=None, name="scene"):
        folder = tmp_path / name
        shutil.copytree(written_scene, folder)
        lines = (folder / "scene.pov").read_text().split("\n")
        body = lines[HEADER_LINES:] if template is None else [template]
        (folder / "scene.pov").write_text("\n".join(scene_header(folder) + body))
        return folder

    return make


def _fifo_include(folder, fifo):
    (folder / "tsv_hair.inc").unlink()
    fifo(folder / "tsv_hair.inc")


def _fifo_scene(folder, fifo):
    (folder / "scene.pov").unlink()
    fifo(folder / "scene.pov")


def _link(name, target):
    def change(folder, fifo):
        (folder / name).unlink()
        (folder / name).symlink_to(target)
    return change


def _include(path_of):
    def change(folder, fifo):
        text = (folder / "scene.pov").read_text()
        (folder / "scene.pov").write_text(text + f'\n#include "{path_of(folder)}"\n')
    return change


def _huge(folder, fifo):
    from tsvpov.render.folder import TRACE_FILE_LIMIT

    with open(folder / "tsv_hair.inc", "r+b") as f:
        f.truncate(TRACE_FILE_LIMIT + 1)  # sparse: no disk, and never read


def _huge_scene(folder, fifo):
    from tsvpov.render.folder import SCENE_POV_LIMIT

    with open(folder / "scene.pov", "r+b") as f:
        f.truncate(SCENE_POV_LIMIT + 1)


def _linked_subfolder(folder, fifo):
    (folder / "textures").symlink_to("/etc", target_is_directory=True)


def _fifo_in_subfolder(folder, fifo):
    (folder / "a" / "b").mkdir(parents=True)
    fifo(folder / "a" / "b" / "pipe.inc")


def _size(width, height):
    def change(folder, fifo):
        text = (folder / "tsv_setup.inc").read_text()
        (folder / "tsv_setup.inc").write_text(text.replace("TSV_ImageWidth = 32;", f"TSV_ImageWidth = {width};")
                                              .replace("TSV_ImageHeight = 16;", f"TSV_ImageHeight = {height};"))
    return change


HOSTILE_SCENES = {
    "fifo include": (_fifo_include, ["tsv_hair.inc", "FIFO"]),
    "fifo scene.pov": (_fifo_scene, ["scene.pov", "FIFO"]),
    "include linked to /dev/zero": (_link("tsv_head.inc", "/dev/zero"), ["tsv_head.inc", "symbolic link"]),
    "scene.pov linked to /etc/shadow": (_link("scene.pov", SHADOW), ["scene.pov", "symbolic link"]),
    "setup include linked outside": (_link("tsv_setup.inc", "/etc/hostname"), ["tsv_setup.inc", "symbolic link"]),
    "include of /etc/shadow": (_include(lambda folder: SHADOW), ["line", str(SHADOW), "outside the scene folder"]),
    "include out of the folder with ..": (_include(lambda folder: f"{folder}/../../secret.inc"),
                                          ["../../secret.inc", "outside the scene folder"]),
    "huge include": (_huge, ["tsv_hair.inc", "bytes"]),
    "huge scene.pov": (_huge_scene, ["scene.pov", "bytes"]),
    "sub-folder linked to /etc": (_linked_subfolder, ["textures", "symbolic link"]),
    "fifo in a sub-folder": (_fifo_in_subfolder, ["pipe.inc", "FIFO"]),
    "zero width recorded": (_size(0, 16), ["tsv_setup.inc", "0 by 16"]),
    "zero height recorded": (_size(32, 0), ["tsv_setup.inc", "32 by 0"]),
    "400-digit width recorded": (_size("9" * 400, 16), ["tsv_setup.inc", "over 10^12"]),
    "5000-digit height recorded": (_size(32, "7" * 5000), ["tsv_setup.inc", "over 10^12"]),
    "over the largest size recorded": (_size(20000, 16), ["tsv_setup.inc", "20,000 by 16"]),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", HOSTILE_SCENES)
def test_a_hostile_scene_folder_is_refused_before_povray_sees_it(run, scene_folder, fifo, tmp_path, case):
    change, words = HOSTILE_SCENES[case]
    folder = scene_folder()
    change(folder, fifo)
    out = tmp_path / "out.png"
    # the limits bound what the code before the copy did with these folders (POV-Ray read them)
    result = run("trace", folder, "-o", out, "--preview", "--time-limit", "60", "--memory-limit", "1G")
    assert_refused(result, *words, output=out)
    assert not list(tmp_path.glob(".out.*")) and not list(Path(folder).glob("*.png"))


def test_a_device_in_a_scene_folder_is_refused_unopened(run, scene_folder, tmp_path):
    folder = scene_folder()
    try:
        os.mknod(folder / "zero.inc", 0o600 | 0o020000, os.makedev(1, 5))  # /dev/zero's numbers
    except PermissionError:
        pytest.skip("making a device node needs root")
    assert_refused(run("trace", folder, "-o", tmp_path / "out.png"), "zero.inc", "device", output=tmp_path / "out.png")


def test_a_folder_over_the_total_bound_is_refused(run, scene_folder, tmp_path, monkeypatch):
    import tsvpov.render.folder

    monkeypatch.setattr(tsvpov.render.folder, "TRACE_TOTAL_LIMIT", 100_000)  # the head include is 300 KB
    assert_refused(run("trace", scene_folder(), "-o", tmp_path / "out.png"), "GiB")


def test_too_many_entries_are_refused(run, scene_folder, tmp_path, monkeypatch):
    import tsvpov.render.folder

    monkeypatch.setattr(tsvpov.render.folder, "TRACE_ENTRIES", 8)
    folder = scene_folder()
    for i in range(8):
        (folder / f"extra{i}.inc").write_text("// nothing\n")
    assert_refused(run("trace", folder, "-o", tmp_path / "out.png"), "more than 8 files")


@pytest.mark.parametrize("args, words", [
    (("--width", "0"), ["--width", "0 is not a number of pixels"]),
    (("--height", "0"), ["--height", "0 is not a number of pixels"]),
    (("--width", "9" * 400), ["--width", "…", "not a number of pixels"]),
    (("--height", "-3"), ["--height"]),
    (("--width", "1e3"), ["--width"]),
])
def test_zero_and_absurd_sizes_on_the_command_line_are_one_line(run, scene_folder, tmp_path, args, words):
    assert_refused(run("trace", scene_folder(), "-o", tmp_path / "out.png", *args), *words, output=tmp_path / "out.png")


def test_a_derived_side_over_the_largest_is_refused(run, scene_folder, tmp_path):
    # framed for 32x16: a height of 9000 makes the width 18,000
    assert_refused(run("trace", scene_folder(), "-o", tmp_path / "out.png", "--height", "9000"), "width 18,000")


def test_a_folder_without_scene_pov_and_a_missing_folder_are_both_bad_input(run, tmp_path, fifo):
    (tmp_path / "empty").mkdir()
    assert_refused(run("trace", tmp_path / "empty", "-o", tmp_path / "out.png"), "has no scene.pov")
    assert_refused(run("trace", tmp_path / "missing", "-o", tmp_path / "out.png"), "does not exist")
    assert_refused(run("trace", fifo(tmp_path / "pipe"), "-o", tmp_path / "out.png"), "not a folder")


def test_the_users_folder_is_left_as_it_was(run, scene_folder, tmp_path):
    folder = scene_folder()
    text = (folder / "scene.pov").read_text()
    (folder / "scene.pov").write_text(text + '\n#include "/etc/hostname"\n')
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    assert_refused(run("trace", folder, "-o", tmp_path / "out.png"), "/etc/hostname")
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_point_at_copy_rewrites_only_the_folders_paths(tmp_path):
    from tsvpov.render.folder import SceneFolderError, point_at_copy, uses_alpha

    folder, copy = tmp_path / "scene", Path("/tmp/tsvpov-trace-1-x")
    text = (f'#declare TSV_SetupFile = "/old/place/tsv_setup.inc";\n'
            f'#include "{folder}/extra/a.inc"  // "{folder}/in a comment"\n'
            f'/* "/etc/passwd" /* nested */ "/etc/shadow" */\n'
            f'#include "colors.inc" #include "/usr/share/povray-3.7/include/stones.inc"\n'
            f'#declare S = "say \\"/etc/x\\"";\n').encode()
    out = point_at_copy(text, folder, copy, source="scene.pov").decode()
    assert f'"{copy}/tsv_setup.inc"' in out and f'"{copy}/extra/a.inc"' in out
    assert f'// "{folder}/in a comment"' in out and '"/etc/passwd"' in out  # comments left alone
    assert '"/usr/share/povray-3.7/include/stones.inc"' in out and '"colors.inc"' in out
    assert out.count("\n") == text.count(b"\n")  # POV-Ray's line numbers still match
    with pytest.raises(SceneFolderError, match="line 2 names /etc/passwd"):
        point_at_copy(b'// "/etc/a"\n#include "/etc/passwd"', folder, copy, source="scene.pov")
    # a header declaration names only its own include
    with pytest.raises(SceneFolderError, match="outside the scene folder"):
        point_at_copy(b'#declare TSV_SetupFile = "/etc/shadow";', folder, copy, source="scene.pov")
    assert uses_alpha("background { color TSV_Background transmit TSV_Alpha }")
    assert not uses_alpha("// TSV_Alpha is 1 when ...\n/* TSV_Alpha */ background { rgb 1 }")


@pytest.mark.povray
def test_a_copied_folder_traces_at_the_scenes_aspect(run, scene_folder, tmp_path):
    from tsvpov.render.image import read_linear

    folder = scene_folder()
    moved = tmp_path / "moved"
    shutil.copytree(folder, moved)  # its header still names the first folder's includes
    shutil.rmtree(folder)
    result = run("trace", moved, "-o", tmp_path / "a.png", "--preview", "--width", "16")
    assert result.exit_code == 0, result.output
    assert "wrote" in result.output and "(16x8)" in result.output and "warning" not in result.output
    assert read_linear(tmp_path / "a.png").shape[:2] == (8, 16)
    result = run("trace", moved, "-o", tmp_path / "b.png", "--preview", "--height", "4", "-q")
    assert result.exit_code == 0 and read_linear(tmp_path / "b.png").shape[:2] == (4, 8)
    result = run("trace", moved, "-o", tmp_path / "c.png", "--preview", "--width", "16", "--height", "16")
    assert result.exit_code == 0
    warnings = [line for line in result.output.splitlines() if line.startswith("warning")]
    assert len(warnings) == 1 and "stretched" in warnings[0] and "32x16" in warnings[0]
    assert read_linear(tmp_path / "c.png").shape[:2] == (16, 16)
    # POV-Ray's errors name the user's files, not the copy's
    with open(moved / "tsv_hair.inc", "a") as f:
        f.write("sphere { 0 1 garbage\n")
    broken = run("trace", moved, "-o", tmp_path / "d.png", "--preview", "-q")
    assert broken.exit_code == 1 and f"File '{moved}/tsv_hair.inc'" in broken.output, broken.output
    assert "tsvpov-trace" not in broken.output

@pytest.mark.povray
def test_alpha_with_a_template_without_tsv_alpha_says_so(run, write_style, tmp_path):
    style = write_style(SMALL)
    common = ("--hairs", "10", "--width", "8", "--height", "8", "--preview", "--alpha")
    studio = run("render", style, "-o", tmp_path / "studio.png", "--template", "studio", *common)
    assert studio.exit_code == 0, studio.output
    said = [line for line in studio.output.splitlines() if "TSV_Alpha" in line]
    assert len(said) == 1 and "studio" in said[0] and "opaque" in said[0]
    plain = run("render", style, "-o", tmp_path / "default.png", *common)
    assert plain.exit_code == 0 and "TSV_Alpha" not in plain.output
    assert run("scene", style, "-o", tmp_path / "scene", "--template", "studio", "--hairs", "10", "--width", "8",
               "--height", "8", "-q").exit_code == 0
    traced = run("trace", tmp_path / "scene", "-o", tmp_path / "traced.png", "--preview", "--alpha")
    assert traced.exit_code == 0
    said = [line for line in traced.output.splitlines() if "TSV_Alpha" in line]
    assert len(said) == 1 and "scene.pov" in said[0]


# --- frames folders given to encode ------------------------------------------------------------

@pytest.fixture
def frames(tmp_path):
    """``frames(n=3)``: a folder of ``n`` 8x8 PNG frames, no manifest."""

    def make(n=3, name="frames"):
        from tsvpov.render.image import write_image

        folder = tmp_path / name
        folder.mkdir()
        for i in range(n):
            write_image(folder / f"frame_{i + 1:04d}.png", np.full((8, 8, 3), 0.1 * i))
        return folder

    return make


def _private_frame(folder, fifo):
    private = folder.parent / "private.png"
    shutil.copy(folder / "frame_0001.png", private)
    private.chmod(0o600)
    (folder / "frame_0002.png").unlink()
    (folder / "frame_0002.png").symlink_to(private)


def _frame_link(target):
    def change(folder, fifo):
        (folder / "frame_0002.png").unlink()
        (folder / "frame_0002.png").symlink_to(target)
    return change


def _fifo_frame(folder, fifo):
    (folder / "frame_0002.png").unlink()
    fifo(folder / "frame_0002.png")


def _folder_frame(folder, fifo):
    (folder / "frame_0002.png").unlink()
    (folder / "frame_0002.png").mkdir()


def _huge_frame(folder, fifo):
    from tsvpov.anim.video import FRAME_LIMIT

    with open(folder / "frame_0002.png", "r+b") as f:
        f.truncate(FRAME_LIMIT + 1)


def _fps(value):
    def change(folder, fifo):
        (folder / "manifest.json").write_text(f'{{"tsvpov": "0", "fps": {value}, "frames": {{}}}}')
    return change


HOSTILE_FRAMES = {
    "frame linked to /dev/zero": (_frame_link("/dev/zero"), ["frame_0002.png", "symbolic link"]),
    "frame linked to /etc/shadow": (_frame_link(SHADOW), ["frame_0002.png", "symbolic link"]),
    "frame linked to a private file": (_private_frame, ["frame_0002.png", "symbolic link"]),
    "fifo frame": (_fifo_frame, ["frame_0002.png", "FIFO"]),
    "frame that is a folder": (_folder_frame, ["frame_0002.png", "folder"]),
    "huge frame": (_huge_frame, ["frame_0002.png", "bytes"]),
    "fps 1e-300": (_fps("1e-300"), ["manifest.json", "1e-300"]),
    "fps 1e300": (_fps("1e300"), ["manifest.json", "frame rate"]),
    "fps 5000": (_fps("5000"), ["manifest.json", "5000"]),
}


@pytest.mark.parametrize("video", ["v.mp4", "v.gif"])
@pytest.mark.parametrize("case", HOSTILE_FRAMES)
def test_a_hostile_frames_folder_is_refused(run, frames, fifo, tmp_path, case, video):
    change, words = HOSTILE_FRAMES[case]
    folder = frames()
    change(folder, fifo)
    assert_refused(run("encode", folder, "-o", tmp_path / video), *words, output=tmp_path / video)
    assert not list(tmp_path.glob(".v.*"))


def test_a_frame_swapped_for_a_link_after_the_check_is_not_read(frames, tmp_path, monkeypatch):
    """Frames are read by tsvpov without following links, not handed to ffmpeg by path."""
    import tsvpov.anim.video as video
    from tsvpov.util.errors import TsvpovError

    folder = frames()
    paths = sorted(folder.glob("frame_*.png"))
    check = video.check_frame_files

    def check_then_swap(found):
        check(found)
        paths[1].unlink()
        paths[1].symlink_to("/dev/zero")

    monkeypatch.setattr(video, "check_frame_files", check_then_swap)
    for name in ("v.mp4", "v.gif"):
        with pytest.raises(TsvpovError, match="symbolic link") as caught:
            video.encode(paths, tmp_path / name, fps=24)
        assert caught.value.exit_code == 2 and not (tmp_path / name).exists()
        paths[1].unlink()
        shutil.copy(paths[0], paths[1])


@pytest.mark.parametrize("video", ["v.mp4", "v.gif"])
def test_plain_frames_still_encode(run, frames, tmp_path, video):
    folder = frames(4)
    result = run("encode", folder, "-o", tmp_path / video, "--fps", "12.5")
    assert result.exit_code == 0, result.output
    assert "4 frames at 12.5 fps" in result.output and (tmp_path / video).stat().st_size > 0
    if video.endswith(".mp4"):
        import imageio_ffmpeg

        probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(tmp_path / video), "-map", "0:v",
                                "-f", "null", "-"], capture_output=True, text=True)
        assert "frame=    4" in probe.stderr or "frame=4" in probe.stderr.replace(" ", "")


# --- an output that cannot be written; the docs ---------------------------------------------------

@pytest.mark.skipif(not Path("/sys").is_dir(), reason="needs /sys")
def test_an_unwritable_output_is_found_before_any_work_and_named(run, write_style, monkeypatch):
    import tsvpov.render.still

    def no_build(*args, **kwargs):
        raise AssertionError("built before the output was checked")

    monkeypatch.setattr(tsvpov.render.still, "build", no_build)
    result = run("render", write_style(SMALL), "-o", "/sys/x.png", "--hairs", "10", "--width", "8", "--height", "8",
                 "-q")
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert result.output.startswith("Error: /sys/x.png: cannot write") and "/sys/.x." not in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_the_docs_say_the_hand_command_scene_prints_and_blenders_axes():
    from tsvpov.render.pov.povray import hand_command

    docs = Path(__file__).parents[2] / "docs"
    cli = (docs / "cli.md").read_text()
    printed = shlex.join(hand_command("DIR/scene.pov", width=512, height=512))
    section = cli[cli.index("`scene` also prints the raw POV-Ray command"):]
    section = section[:section.index("\n\n")]
    assert f"`{printed}`" in section and "+A0.3" not in section and "not confined" in section
    hairstyle = (docs / "hairstyle.md").read_text()
    assert "y and z swapped" not in hairstyle and "(x, y, z) → (x, −z, y)" in hairstyle
