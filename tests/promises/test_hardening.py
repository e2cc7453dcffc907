"""Hairstyles, animations, templates and meshes from strangers: each failure an audit found,
reproduced, and the fuzz test that keeps the promises (exit 0 or 2, no traceback, nothing
left behind, no numpy warning)."""

import errno
import fcntl
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import SCENES, SMALL
from tsvpov.anim.interpolate import Interpolator
from tsvpov.anim.keys import load_animation
from tsvpov.util.errors import HairstyleError
from tsvpov.render.pov.template import bundled_templates

HAIR_ONLY = bundled_templates()["hair-only"].read_text()


def tiny_render(run, tmp_path, template_text, *options):
    """``render`` Plate 2 (10 hairs, 8×8) with a template of ``template_text`` : Result."""
    template = tmp_path / "template.pov"
    template.write_text(template_text)
    return run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10", "--width", "8",
               "--height", "8", "--template", template, *options, "-q")


def fake_povray(folder, body, *, image_out=False):
    """A stand-in POV-Ray: says it is 3.7 when asked, else runs ``body`` (sh), whose
    standard output goes where POV-Ray's messages go (standard error) unless ``image_out``
    (where POV-Ray sends the image)."""
    folder.mkdir(parents=True, exist_ok=True)
    fake = folder / "povray"
    fake.write_text("#!/bin/sh\ncase \"$1\" in --version) echo 'POV-Ray 3.7.0.10' >&2; exit 0;; esac\n"
                    + ("" if image_out else "exec 1>&2\n") + body)
    fake.chmod(0o755)
    return fake


# --- 1. the sandbox, as root too ------------------------------------------------------------

@pytest.mark.povray
def test_sandbox_keeps_a_root_povray_from_remounting_and_sees_no_secrets(run, tmp_path, monkeypatch):
    tools = tmp_path / "tools"
    escaped = tools / "escaped.txt"
    fake = fake_povray(tools, textwrap.dedent(f"""\
        for arg; do case "$arg" in +I*) scene="${{arg#+I}}";; esac; done
        mount -o remount,rw,bind {tools} 2>/dev/null; echo "remount=$?"
        echo pwned > {escaped} 2>/dev/null; echo "tools-write=$?"
        touch "$(dirname "$scene")/planted" 2>/dev/null; echo "scene-write=$?"
        echo "uid=$(id -u) caps=$(grep CapEff /proc/self/status | tr -d '\\t')"
        echo "secret=${{TSV_TEST_SECRET:-absent}}"
        exit 1
        """))
    monkeypatch.setenv("TSVPOV_POVRAY", str(fake))
    monkeypatch.setenv("TSV_TEST_SECRET", "hunter2")
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10", "--width", "8",
                 "--height", "8")
    assert result.exit_code == 1 and "POV-Ray failed" in result.output
    report = result.output.replace("\n", " ")
    assert "remount=0" not in report and "tools-write=0" not in report and "scene-write=0" not in report
    assert "uid=65534" in report and "caps=CapEff:0000000000000000" in report
    assert "secret=absent" in report and "hunter2" not in report
    assert not escaped.exists() and not (tmp_path / "out.png").exists()


# --- 2. budgets before work -----------------------------------------------------------------

def _patches(count, hairs):
    patch = SMALL[SMALL.index("[[patch]]"):SMALL.index("[[patch.comb]]")]
    return "".join(patch.replace('"sheet"', f'"p{i}"').replace("hairs = 300", f"hairs = {hairs}")
                   for i in range(count))


@pytest.mark.parametrize("text, key, words", [
    # four patches of 200k hairs: each under the per-patch budget, together over it
    (SMALL[:SMALL.index("[[patch]]")].replace("[10, 8, 5]", "[10, 20, 5]") + _patches(4, 250_000),
     "patch[0].hairs", "strand samples"),
    # 600 comb passes over 100k hairs
    (SMALL.replace("hairs = 300", "hairs = 100000").replace("resolution = [10, 8, 5]", "resolution = [10, 20, 5]")
     + SMALL[SMALL.index("[[patch.comb]]"):] * 599, "patch[0].comb", "particle comb steps"),
    # 10,000 teeth over 200k hairs
    (SMALL.replace("hairs = 300", "hairs = 200000").replace("resolution = [10, 8, 5]", "resolution = [10, 20, 5]")
     .replace("teeth = 5", "teeth = 10000").replace("z0 = 0.08", "z0 = 0.00004").replace("z1 = 0.16", "z1 = 0.00004")
     .replace("variation = 0.005", "variation = 0.0"), "patch[0].comb[0].teeth", "tooth tests"),
])
@pytest.mark.slow
def test_check_refuses_what_would_take_hours_or_gigabytes(run, write_style, text, key, words):
    path = write_style(text)
    assert path.stat().st_size < 200_000
    result = run("check", path)
    assert result.exit_code == 2, result.output
    assert f"{path}: {key}: this asks for" in result.output and words in result.output
    assert "--limit" in result.output
    build = run("build", path, "-o", path.with_suffix(".npz"))
    assert build.exit_code == 2 and not path.with_suffix(".npz").exists()


def test_limits_can_be_raised_and_check_reports_the_costs(run, write_style):
    path = write_style(SMALL[:SMALL.index("[[patch]]")] + _patches(2, 300))
    text = run("check", path, "--limit", "samples=10000").output
    assert "Error" in text and "samples" in text
    ok = run("check", path, "--limit", "samples=1e9")
    assert ok.exit_code == 0 and "cost samples" in ok.output and "of at most 1,000,000,000" in ok.output
    assert run("check", path, "--limit", "wrong=1").exit_code == 2
    assert run("check", path, "--limit", "samples=lots").exit_code == 2


def test_render_refuses_huge_images_and_scenes_before_any_work(run, tmp_path, monkeypatch):
    monkeypatch.setenv("TSVPOV_POVRAY", str(tmp_path / "never-reached"))
    big = run("render", SCENES / "plate2.toml", "-o", tmp_path / "x.png", "--width", "8192", "--height", "8192")
    assert big.exit_code == 2 and "pixels" in big.output and "--width and --height" in big.output
    heavy = run("render", SCENES / "plate2.toml", "-o", tmp_path / "x.png", "--hairs", "120000")
    assert heavy.exit_code == 2 and "bytes of POV-Ray memory" in heavy.output
    assert list(tmp_path.iterdir()) == []


def test_thousands_of_keys_are_refused_before_they_are_read(run, tmp_path, write_style):
    write_style(SMALL, "a.toml")
    anim = tmp_path / "anim.toml"
    anim.write_text("".join(f'[[key]]\nframe = {i + 1}\nhairstyle = "a.toml"\n' for i in range(1001)))
    result = run("animate", anim, "-o", tmp_path / "frames")
    assert result.exit_code == 2 and "1,001 key hairstyles" in result.output and f"{anim}: key:" in result.output


def test_only_a_few_combed_keys_are_kept(tmp_path, write_style):
    write_style(SMALL.replace("hairs = 300", "hairs = 20"), "a.toml")
    anim = tmp_path / "anim.toml"
    anim.write_text("".join(f'[[key]]\nframe = {i + 1}\nhairstyle = "a.toml"\n' for i in range(8)))
    frames = Interpolator(load_animation(anim))
    for number in range(1, 9):
        frames.frame(number)
        assert len(frames._combed) <= Interpolator.CACHED_KEYS


# --- 3. limits on POV-Ray -------------------------------------------------------------------

@pytest.mark.povray
def test_a_template_that_never_ends_is_stopped(run, tmp_path):
    result = tiny_render(run, tmp_path, HAIR_ONLY + "\n#while (1) #end\n", "--time-limit", "2")
    assert result.exit_code == 1 and "time limit of 2 s" in result.output
    assert not (tmp_path / "out.png").exists()


@pytest.mark.povray
def test_a_template_that_fills_memory_is_stopped(run, tmp_path):
    greedy = HAIR_ONLY + "\n#declare A = array[400000000];\n#for (I, 0, 399999999) #declare A[I] = <I, I, I>; #end\n"
    result = tiny_render(run, tmp_path, greedy, "--memory-limit", "600M", "--time-limit", "120")
    assert result.exit_code == 1 and "out of memory within the limit of 600M" in result.output


@pytest.mark.povray
def test_a_frame_over_the_time_limit_fails_and_the_others_render(run, tmp_path, write_style):
    write_style(SMALL.replace("hairs = 300", "hairs = 20"), "a.toml")
    anim = tmp_path / "anim.toml"
    anim.write_text('[[key]]\nframe = 1\nhairstyle = "a.toml"\n[[key]]\nframe = 3\nhairstyle = "a.toml"\n')
    slow = tmp_path / "slow.pov"
    slow.write_text(HAIR_ONLY + "\n#if (TSV_Frame = 2) #while (1) #end #end\n")
    out = tmp_path / "frames"
    result = run("animate", anim, "-o", out, "--width", "8", "--height", "8", "--preview", "--template", slow,
                 "--time-limit", "2", "-q")
    assert result.exit_code == 1 and "frame 2:" in result.output and "time limit" in result.output
    assert sorted(p.name for p in out.glob("frame_*.png")) == ["frame_0001.png", "frame_0003.png"]


# --- 4. rendering a scene folder, confined ------------------------------------------------------

@pytest.mark.povray
def test_trace_renders_a_scene_folder_like_render_and_confined(run, tmp_path):
    folder = tmp_path / "scene"
    assert run("scene", SCENES / "plate2.toml", "-o", folder, "--hairs", "100", "--width", "24", "--height", "16",
               "-q").exit_code == 0
    traced = run("trace", folder, "-o", tmp_path / "traced.png", "-q")
    assert traced.exit_code == 0, traced.output
    rendered = run("render", SCENES / "plate2.toml", "-o", tmp_path / "rendered.png", "--hairs", "100", "--width", "24",
                   "--height", "16", "-q")
    assert rendered.exit_code == 0
    assert (tmp_path / "traced.png").read_bytes() == (tmp_path / "rendered.png").read_bytes()
    # a template that reads a file outside its folder: POV-Ray by hand would show it; trace does not
    secret = tmp_path / "secret.txt"
    secret.write_text('"hunter2"')
    nosy = tmp_path / "nosy.pov"
    nosy.write_text(HAIR_ONLY + f'\n#fopen F "{secret}" read\n#read (F, S)\n#debug S\n')
    assert run("scene", SCENES / "plate2.toml", "-o", folder, "--hairs", "10", "--template", nosy,
               "-q").exit_code == 0
    result = run("trace", folder, "-o", tmp_path / "nosy.png")  # the path is seen before POV-Ray runs
    assert result.exit_code == 2 and "outside the scene folder" in result.output and "hunter2" not in result.output
    # spelled so that no check can see it, the sandbox still shows POV-Ray nothing outside
    nosy.write_text(HAIR_ONLY + f'\n#fopen F concat(chr(47), "{str(secret)[1:]}") read\n#read (F, S)\n#debug S\n')
    assert run("scene", SCENES / "plate2.toml", "-o", folder, "--hairs", "10", "--template", nosy,
               "-q").exit_code == 0
    result = run("trace", folder, "-o", tmp_path / "nosy.png")
    assert result.exit_code == 1 and "hunter2" not in result.output and not (tmp_path / "nosy.png").exists()


@pytest.mark.slow
def test_scene_says_trace_is_the_way_and_labels_povray_unsafe(run, tmp_path):
    result = run("scene", SCENES / "plate2.toml", "-o", tmp_path / "scene", "--hairs", "10")
    assert result.exit_code == 0
    assert f"render them with: tsvpov trace {tmp_path / 'scene'} -o" in result.output
    assert "or, unconfined (only for hairstyles and templates you trust): povray" in result.output


# --- 5. damaged frames ----------------------------------------------------------------------

@pytest.mark.povray
def test_damaged_frames_are_rendered_again_and_never_encoded(run, tmp_path, write_style):
    write_style(SMALL.replace("hairs = 300", "hairs = 20"), "a.toml")
    anim = tmp_path / "anim.toml"
    anim.write_text('[[key]]\nframe = 1\nhairstyle = "a.toml"\n[[key]]\nframe = 4\nhairstyle = "a.toml"\n')
    out = tmp_path / "frames"
    args = ("animate", anim, "-o", out, "--width", "16", "--height", "16", "--preview", "--template", "hair-only", "-q")
    assert run(*args).exit_code == 0
    frames = sorted(out.glob("frame_*.png"))
    good = frames[1].read_bytes()
    frames[1].write_bytes(good[:len(good) // 2])  # truncated
    frames[2].write_bytes(b"")  # emptied
    frames[3].write_bytes(os.urandom(len(good)))  # replaced
    refused = run("encode", out, "-o", tmp_path / "video.mp4")
    assert refused.exit_code == 2 and "3 frame(s) are damaged" in refused.output
    assert "frame_0002.png" in refused.output and not (tmp_path / "video.mp4").exists()
    again = run(*args[:-1])
    assert again.exit_code == 0 and "3 frame(s) rendered" in again.output
    assert frames[1].read_bytes() == good
    assert run("encode", out, "-o", tmp_path / "video.gif").exit_code == 0


def test_frames_without_a_manifest_must_decode(run, tmp_path):
    import OpenImageIO as oiio

    for i in range(3):
        buf = oiio.ImageBuf(oiio.ImageSpec(8, 8, 3, "uint8"))
        buf.write(str(tmp_path / f"frame_{i + 1:04d}.png"))
    (tmp_path / "frame_0002.png").write_bytes(b"\x89PNG\r\n\x1a\nbroken")
    result = run("encode", tmp_path, "-o", tmp_path / "v.mp4")  # ffmpeg would drop the frame, not fail
    assert result.exit_code == 2 and "frame_0002.png" in result.output and not (tmp_path / "v.mp4").exists()


# --- 6. links out of the folder --------------------------------------------------------------

def test_links_out_of_the_folder_are_refused(tmp_path, small_text):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "h.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (outside / "a.toml").write_text(small_text)
    inside = tmp_path / "inside"
    inside.mkdir()
    (inside / "h.obj").symlink_to(outside / "h.obj")
    (inside / "a.toml").symlink_to(outside / "a.toml")
    style = inside / "style.toml"
    style.write_text(small_text + '\n[render]\nhead = "h.obj"\n')
    from tsvpov.style.hairstyle import load

    with pytest.raises(HairstyleError, match="is a link to .* outside the hairstyle's folder") as info:
        load(style)
    assert info.value.key == "render.head"
    anim = inside / "anim.toml"
    anim.write_text('[[key]]\nframe = 1\nhairstyle = "a.toml"\n')
    with pytest.raises(HairstyleError, match="outside the animation's folder") as info:
        load_animation(anim)
    assert info.value.key == "key[0].hairstyle"


# --- 7. user strings in messages ---------------------------------------------------------------

@pytest.mark.parametrize("key", ["\x1b]0;pwned\x07\x1b[2J", "two\nlines", "k" * 100_000])
def test_keys_are_quoted_and_shortened_in_messages(run, write_style, small_text, key):
    path = write_style(small_text.replace("[strands]\n", f"[strands]\n{json.dumps(key)} = 1\n"))
    result = run("check", path)
    assert result.exit_code == 2
    message = result.output
    assert "\x1b" not in message and "\x07" not in message
    assert message.count("\n") == 1 and len(message) < 1500


# --- 8. bad input is exit 2, with the file and the key ------------------------------------------

@pytest.mark.parametrize("change, key, words", [
    (("seed = 7", "seed = " + "[" * 1000 + "]" * 1000), "", "nested too deeply"),
    (("seed = 7", "seed = " + "9" * 4301), "", "cannot be read"),
    ((None, "\n[render]\ncamera_location = [1e308, 0.0, 0.0]\n"), "render.camera_location[0]", "between"),
    (("u1 = [[0.0, 0.0, 0.0]", "u1 = [[1e150, 0.0, 0.0]"), "patch[0].u1[0][0]", "between"),
    (("u1 = [[0.0, 0.0, 0.0]", "u1 = [[5e-324, 0.0, 0.0]"), "patch[0].u1[0][0]", "between"),
    (("thickness = 0.1", "thickness = 1e308"), "patch[0].thickness", "between"),
    (("th = 0.05", "th = " + "9" * 400), "shadow.th", "between"),
])
def test_hostile_values_are_bad_input(run, write_style, small_text, change, key, words):
    old, new = change
    path = write_style(small_text.replace(old, new) if old else small_text + new)
    result = run("build", path, "-o", path.with_suffix(".npz"))
    assert result.exit_code == 2, result.output
    assert (f"{path}: {key}: " if key else f"{path}: ") in result.output and words in result.output
    assert "Traceback" not in result.output and "internal error" not in result.output


def test_a_fold_between_the_check_points_is_found(small_text):
    from tsvpov.style.hairstyle import loads

    # A flat sheet whose sides run down, back up a little and down again: it folds over
    # itself twice in t, where the normal turns over between the points the check samples.
    curves = {"u1": "[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]", "u2": "[[0.0, -1.0, 0.0], [1.0, -1.0, 0.0]]",
              "v1": "[[0.0, 0.0, 0.0], [0.0, -0.6, 0.0], [0.0, -0.45, 0.0], [0.0, -1.0, 0.0]]",
              "v2": "[[1.0, 0.0, 0.0], [1.0, -0.6, 0.0], [1.0, -0.45, 0.0], [1.0, -1.0, 0.0]]"}
    folded = small_text
    for name, points in curves.items():
        start = folded.index(f"{name} = ")
        end = folded.index("\n", start)
        folded = folded[:start] + f"{name} = {points}" + folded[end:]
    with pytest.raises(HairstyleError, match="folds over itself near") as info:
        loads(folded)
    assert info.value.key == "patch[0]"


def test_a_pose_invalid_at_one_frame_is_found_before_any_frame(run, tmp_path, write_style, monkeypatch):
    write_style(SMALL.replace("hairs = 300", "hairs = 20"), "a.toml")
    anim = tmp_path / "anim.toml"
    # frame 6 squashes the tip curve U2 onto the root curve U1: no area there
    anim.write_text(textwrap.dedent("""\
        [[key]]
        frame = 1
        hairstyle = "a.toml"
        [[key]]
        frame = 8
        hairstyle = "a.toml"
        [[pose]]
        frame = 1
        [[pose]]
        frame = 6
        [pose.curves.sheet]
        u2 = [[0.0, 1.0, -0.2], [0.0, 0.9, -0.3], [0.0, 1.0, -0.2]]
        v1 = [[0.0, 0.0, 0.0], [0.0, 0.5, -0.15], [0.0, 1.0, -0.2]]
        v2 = [[0.0, 0.0, 0.0], [0.0, 0.5, -0.15], [0.0, 1.0, -0.2]]
        [[pose]]
        frame = 8
        """))
    monkeypatch.setenv("TSVPOV_POVRAY", str(fake_povray(tmp_path / "tools", "exit 1\n")))
    result = run("animate", anim, "-o", tmp_path / "frames")
    assert result.exit_code == 2 and f"{anim}: pose: at frame 6, patch 'sheet'" in result.output
    assert not (tmp_path / "frames").exists()
    assert run("check", anim).exit_code == 2


@pytest.mark.parametrize("special", ["fifo", "/dev/zero"])
def test_a_fifo_or_device_is_not_read(run, tmp_path, special):
    path = tmp_path / "style.toml"
    if special == "fifo":
        os.mkfifo(path)
    else:
        path = Path(special)
    result = run("build", path, "-o", tmp_path / "x.npz")
    assert result.exit_code == 2 and "not a regular file" in result.output


@pytest.mark.parametrize("name, data", [
    ("h.obj", b"v 1 2\nf 1 2 3 4 5\n\xff\xfe garbage"),
    ("h.stl", os.urandom(300)),
    ("h.obj", b"v 1e300 0 0\nv 0 1e300 0\nv 0 0 1e300\nf 1 2 3\n"),
])
def test_a_broken_head_mesh_is_bad_input_naming_the_key(run, tmp_path, small_text, name, data, monkeypatch):
    monkeypatch.setenv("TSVPOV_POVRAY", str(fake_povray(tmp_path / "tools", "exit 1\n")))
    (tmp_path / name).write_bytes(data)
    style = tmp_path / "style.toml"
    style.write_text(small_text + f'\n[render]\nhead = "{name}"\n')
    result = run("render", style, "-o", tmp_path / "out.png")
    assert result.exit_code == 2, result.output
    assert f"{style}: render.head: " in result.output and "Traceback" not in result.output


# --- 9. faults of the machine ---------------------------------------------------------------

def test_a_full_disk_or_read_only_folder_is_reported_as_such(run, tmp_path, write_style, small_text, monkeypatch):
    style = write_style(small_text)
    real = os.replace

    def refuse(src, dst):
        raise PermissionError(errno.EACCES, "Permission denied", str(dst))

    monkeypatch.setattr(os, "replace", refuse)
    result = run("build", style, "-o", tmp_path / "x.npz", "-q")
    assert result.exit_code == 1 and "cannot write" in result.output and "permission denied" in result.output
    assert "internal error" not in result.output and sorted(p.name for p in tmp_path.iterdir()) == [style.name]
    monkeypatch.setattr(os, "replace", real)

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savetxt", full)
    result = run("build", style, "-o", tmp_path / "x.obj", "-q")
    assert result.exit_code == 1 and "the disk is full" in result.output and "internal error" not in result.output


def test_an_output_that_is_a_folder(run, tmp_path, write_style, small_text):
    (tmp_path / "x.npz").mkdir()
    result = run("build", write_style(small_text), "-o", tmp_path / "x.npz")
    assert result.exit_code == 2 and "is a directory" in result.output
    from tsvpov.util.files import OutputError, atomic_path

    with pytest.raises(OutputError, match="is a folder"):
        with atomic_path(tmp_path / "x.npz"):
            pass


def test_an_image_write_that_fails_without_a_reason_suspects_the_disk(monkeypatch, tmp_path):
    import shutil

    from tsvpov.render import image

    class Usage:
        free = 1024

    monkeypatch.setattr(shutil, "disk_usage", lambda path: Usage)
    import OpenImageIO as oiio

    assert image._why(oiio, tmp_path / "x.exr") == "the disk is full"


# --- 10. debris of killed runs --------------------------------------------------------------

def test_temporaries_of_dead_runs_are_removed(tmp_path, write_style, small_text, run):
    from tsvpov.util.files import temporary_base, temporary_folder

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    stale = Path(temporary_base()) / f"tsvpov-render-{dead}-abc"
    (stale / "inside").mkdir(parents=True)
    mine = Path(temporary_base()) / f"tsvpov-render-{os.getpid()}-keep"
    mine.mkdir()
    with temporary_folder("render"):
        assert not stale.exists() and mine.exists()
    mine.rmdir()
    partial = tmp_path / f".x.{dead}.abc123.obj"
    partial.write_text("half a file")
    assert run("build", write_style(small_text), "-o", tmp_path / "x.obj", "-q").exit_code == 0
    assert not partial.exists() and (tmp_path / "x.obj").is_file()


@pytest.mark.povray
def test_pool_workers_die_with_a_killed_animate(tmp_path, write_style):
    write_style(SMALL.replace("hairs = 300", "hairs = 20"), "a.toml")
    anim = tmp_path / "anim.toml"
    anim.write_text('[[key]]\nframe = 1\nhairstyle = "a.toml"\n[[key]]\nframe = 400\nhairstyle = "a.toml"\n')
    proc = subprocess.Popen([sys.executable, "-m", "tsvpov", "animate", str(anim), "-o", str(tmp_path / "frames"),
                             "--width", "8", "--height", "8", "--preview", "--jobs", "2", "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)

    def children():
        found = []
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == proc.pid:
                found.append(int(stat.parent.name))
        return found

    for _ in range(600):  # until its pool is up (a bounded wait, not a measurement)
        if len(children()) >= 2 or proc.poll() is not None:
            break
        time.sleep(0.05)
    workers = children()
    assert len(workers) >= 2, "the pool did not start"
    os.kill(proc.pid, signal.SIGKILL)  # the client only, not its group
    proc.wait()
    for _ in range(200):
        alive = [w for w in workers if Path(f"/proc/{w}").exists()
                 and Path(f"/proc/{w}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"]
        if not alive:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # clean up whatever is left, pass or fail
    assert not alive, f"workers {alive} outlived their run"


# --- 11. one run per folder -------------------------------------------------------------------

def test_a_second_animate_into_the_same_folder_refuses(run, tmp_path, write_style, monkeypatch):
    write_style(SMALL.replace("hairs = 300", "hairs = 20"), "a.toml")
    anim = tmp_path / "anim.toml"
    anim.write_text('[[key]]\nframe = 1\nhairstyle = "a.toml"\n')
    monkeypatch.setenv("TSVPOV_POVRAY", str(fake_povray(tmp_path / "tools", "exit 1\n")))
    out = tmp_path / "frames"
    out.mkdir()
    with open(out / ".lock", "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        held.write("process 12345\n")
        held.flush()
        result = run("animate", anim, "-o", out)
    assert result.exit_code == 1 and "another `tsvpov animate` (process 12345)" in result.output


# --- 12. paths POV-Ray can open ---------------------------------------------------------------

@pytest.mark.povray
def test_a_non_ascii_temporary_folder_still_renders(run, tmp_path, monkeypatch):
    import tempfile

    odd = tmp_path / "tëmp"
    odd.mkdir()
    monkeypatch.setenv("TMPDIR", str(odd))
    monkeypatch.setattr(tempfile, "tempdir", None)
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10", "--width", "8",
                 "--height", "8", "-q")
    assert result.exit_code == 0, result.output


def test_a_scene_folder_povray_cannot_open_is_refused(run, tmp_path):
    result = run("scene", SCENES / "plate2.toml", "-o", tmp_path / "scène", "--hairs", "10", "-q")
    assert result.exit_code == 2 and "plain ASCII" in result.output and not (tmp_path / "scène").exists()


@pytest.mark.povray
def test_a_template_cannot_plant_a_povray_ini(run, tmp_path):
    planting = HAIR_ONLY + '\n#fopen F "povray.ini" write\n#write (F, "Width=13\\nHeight=13\\n")\n#fclose F\n'
    result = tiny_render(run, tmp_path, planting, "--aa", "accumulate", "--samples", "2")
    assert result.exit_code == 1 and "povray.ini" in result.output  # its working folder is read-only


# --- the fuzz test ------------------------------------------------------------------------------

@pytest.mark.slow
def test_fuzzed_hairstyles_and_animations_exit_0_or_2_and_leave_nothing(tmp_path):
    """1,200 generated files (seeded): every run ends in 0 or 2, with no traceback, no
    internal error, no numpy warning (pytest makes warnings errors, which would show as an
    internal error), and nothing left in the folder but its inputs."""
    from hypothesis import HealthCheck, given, seed, settings
    from hypothesis import strategies as st

    from fuzzing import animations, hairstyles, run_in

    @seed(2026)
    @settings(max_examples=900, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(hairstyles())
    def fuzz_hairstyles(text):
        run_in(tmp_path, "build", text)

    @seed(2027)
    @settings(max_examples=300, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(animations(), st.data())
    def fuzz_animations(text, data):
        run_in(tmp_path, "check", text, key_hairstyle=SMALL.replace("hairs = 300", "hairs = 12"))

    fuzz_hairstyles()
    fuzz_animations()


def test_scene_memory_is_estimated_for_each_strand_form():
    from tsvpov.util.budget import BYTES_PER_PIECE_SEGMENT, BYTES_PER_SEGMENT, render_costs
    from tsvpov.style.hairstyle import load
    from tsvpov.render.options import RenderOptions

    style = load(SCENES / "plate2.toml")  # 4000 hairs of 76 segments, 20 particles
    memory = {form: render_costs(style, RenderOptions(strands=form))[0].value
              for form in ("segments", "pieces", "smooth")}
    assert memory["segments"] == 4000 * 76 * BYTES_PER_SEGMENT
    assert memory["pieces"] == 4000 * 76 * BYTES_PER_PIECE_SEGMENT < memory["segments"]
    assert memory["smooth"] == 4000 * 22 * BYTES_PER_SEGMENT
