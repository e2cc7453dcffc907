"""Animations: the file, interpolation, frame ranges, resume, Dask, kills, videos."""

import subprocess
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tsvpov.anim.interpolate import Interpolator
from tsvpov.anim.keys import load_animation
from tsvpov.model.build import build, build_from_particles, comb_patch
from tsvpov.util.errors import HairstyleError, TsvpovError
from tsvpov.render.pov.template import bundled_templates, resolve_template
from tsvpov.render.options import RenderOptions
from tsvpov.anim.frames import FrameRangeError, animate, existing_frames, frames_fps, parse_frames
from tsvpov.anim.video import encode, gif_delay

TINY = RenderOptions(width=32, height=32, preview=True)
HAIR_ONLY = resolve_template("hair-only")


# --- the file and interpolation -----------------------------------------------------------------

def test_end_points_reproduce_the_hairstyles(animation_files):
    anim = load_animation(animation_files)
    frames = Interpolator(anim)
    for number, key in ((1, anim.keys[0]), (4, anim.keys[1])):
        frame = frames.frame(number)
        style = key.hairstyle
        for p, q in zip(frame.style.patches, style.patches):
            for c in ("u1", "u2", "v1", "v2"):
                np.testing.assert_array_equal(getattr(p.shell.surface, c).points, getattr(q.shell.surface, c).points)
        combed = [comb_patch(p, i, style) for i, p in enumerate(style.patches)]
        np.testing.assert_array_equal(frame.particles[0].stu, combed[0].stu)
        np.testing.assert_array_equal(build_from_particles(frame.style, list(frame.particles)).points,
                                      build(style).points)


def test_frames_between_keys_interpolate_particles_inside_the_shell(animation_files):
    frames = Interpolator(load_animation(animation_files))
    a, mid, b = frames.frame(1), frames.frame(2), frames.frame(4)
    w = 1 / 3
    w = w * w * (3 - 2 * w)  # smooth easing
    np.testing.assert_allclose(mid.particles[0].stu, a.particles[0].stu + w * (b.particles[0].stu - a.particles[0].stu))
    assert np.all((mid.particles[0].stu >= 0) & (mid.particles[0].stu <= 1))


def test_poses_rotate_the_reference_surfaces(animation_files):
    plain = Interpolator(load_animation(animation_files)).frame(3)
    animation_files.write_text(animation_files.read_text()
                               + "\n[[pose]]\nframe = 1\n\n[[pose]]\nframe = 3\nrotate = [0, 90, 0]\n")
    posed = Interpolator(load_animation(animation_files))
    # at the pose's own frame: a quarter turn about y through the centre (the origin here),
    # (x, y, z) -> (z, y, -x), applied to the morphed control points
    for c in ("u1", "u2", "v1", "v2"):
        q = getattr(plain.style.patches[0].shell.surface, c).points
        p = getattr(posed.frame(3).style.patches[0].shell.surface, c).points
        np.testing.assert_allclose(p, np.stack([q[:, 2], q[:, 1], -q[:, 0]], axis=1), atol=1e-12)
    # halfway between the poses (linear easing), half the turn
    r = posed.frame(2).pose.rotation
    assert np.degrees(np.arctan2(r[0, 2], r[0, 0])) == pytest.approx(45.0)


@pytest.mark.parametrize("change, words", [
    (("hairs = 60", "hairs = 61"), "hairs"),
    (('name = "sheet"', 'name = "other"'), "patch[0]"),
    (("u1 = [[0.0, 0.0, 0.0], [0.5, 0.1, 0.0], [1.0, 0.0, 0.0]]", "u1 = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]"),
     "control points"),
])
def test_morph_of_patches_that_do_not_match_is_refused(animation_files, change, words):
    b = animation_files.parent / "b.toml"
    b.write_text(b.read_text().replace(*change))
    with pytest.raises(HairstyleError, match="cannot be morphed") as info:
        load_animation(animation_files)
    assert words in str(info.value) and "b.toml" in str(info.value)


@pytest.mark.parametrize("text, key", [
    ('[[key]]\nframe = 1\nhairstyle = "../x.toml"\n', "key[0].hairstyle"),
    ('[[key]]\nframe = 1\nhairstyle = "missing.toml"\n', "key[0].hairstyle"),
    ('[[key]]\nframe = 3\nhairstyle = "a.toml"\n[[key]]\nframe = 2\nhairstyle = "a.toml"\n', "key[1].frame"),
    ('[[key]]\nframe = 1\nhairstyle = "a.toml"\neasing = "bouncy"\n', "key[0].easing"),
    ('[[key]]\nframe = 0\nhairstyle = "a.toml"\n', "key[0].frame"),
])
def test_bad_animation_files(animation_files, text, key):
    animation_files.write_text(text)
    with pytest.raises(HairstyleError) as info:
        load_animation(animation_files)
    assert info.value.key == key


# --- frame ranges -------------------------------------------------------------------------------

def test_frame_ranges():
    assert parse_frames("1-4", 1, 48) == [1, 2, 3, 4]
    assert parse_frames("1,5,10-12", 1, 48) == [1, 5, 10, 11, 12]
    assert parse_frames("3, 3,2-3", 1, 48) == [2, 3]


@pytest.mark.parametrize("text, words", [("5-1", "backwards"), ("a-b", "not a frame number"), ("0", "count from 1"),
                                         ("", "not a frame number"), ("40-60", "outside"), ("1-", "not a frame")])
def test_bad_frame_ranges(text, words):
    with pytest.raises(FrameRangeError, match=words):
        parse_frames(text, 1, 48)


def test_bad_frame_range_on_the_command_line(run, animation_files, tmp_path):
    result = run("animate", animation_files, "-o", tmp_path / "out", "--frames", "5-1")
    assert result.exit_code == 2 and "backwards" in result.output


# --- rendering, resume, manifest ----------------------------------------------------------------

@pytest.mark.povray
def test_resume_renders_only_what_is_missing_or_changed(animation_files, tmp_path):
    anim = load_animation(animation_files)
    out = tmp_path / "frames"
    first = animate(anim, out, template=HAIR_ONLY, frames=[1, 2], options=TINY, jobs=2)
    assert sorted(first.rendered) == [1, 2]
    reports = []
    again = animate(anim, out, template=HAIR_ONLY, frames=[1, 2, 3], options=TINY, jobs=2,
                    progress=lambda done, total: reports.append((done, total)))
    assert again.rendered == [3] and sorted(again.skipped) == [1, 2]
    assert reports == [(2, 3), (3, 3)]  # frames already done count from the start
    # a changed input: every frame depends on both hairstyles
    b = animation_files.parent / "b.toml"
    b.write_text(b.read_text().replace("variation = 0.005", "variation = 0.004"))
    changed = animate(load_animation(animation_files), out, template=HAIR_ONLY, frames=[1, 2, 3], options=TINY,
                      jobs=2)
    assert sorted(changed.rendered) == [1, 2, 3]
    # other render options are other frames too
    bigger = animate(load_animation(animation_files), out, template=HAIR_ONLY, frames=[1], options=RenderOptions(
        width=40, height=32, preview=True), jobs=1)
    assert bigger.rendered == [1]
    # and so is another template
    other = animate(load_animation(animation_files), out, template=resolve_template("default"), frames=[1],
                    options=RenderOptions(width=40, height=32, preview=True), jobs=1)
    assert other.rendered == [1]
    assert frames_fps(out) == 8.0  # the animation's, for `tsvpov encode`


@pytest.mark.povray
def test_a_failing_frame_does_not_stop_the_others(run, animation_files, tmp_path):
    template = tmp_path / "fails-on-2.pov"
    template.write_text(bundled_templates()["hair-only"].read_text()
                        + '\n#ifdef (TSV_Frame) #if (TSV_Frame = 2) #error "frame two is broken" #end #end\n')
    out = tmp_path / "frames"
    result = run("animate", animation_files, "-o", out, "--width", "32", "--height", "32", "--preview",
                 "--template", template, "-q")
    assert result.exit_code == 1
    assert "1 of 4 frame(s) failed" in result.output and "frame 2:" in result.output
    assert "frame two is broken" in result.output
    assert [n for n, _ in existing_frames(out)] == [1, 3, 4]


@pytest.mark.povray
def test_broken_template_in_an_animation_names_the_users_file_and_line(run, animation_files, tmp_path):
    broken = tmp_path / "broken.pov"
    text = bundled_templates()["hair-only"].read_text().replace("camera { TSV_Camera }", "camera { TSV_Camera")
    broken.write_text(text)
    line = text.splitlines().index("camera { TSV_Camera") + 1
    result = run("animate", animation_files, "-o", tmp_path / "frames", "--frames", "1", "--width", "16",
                 "--height", "16", "--preview", "--template", broken, "-q")
    assert result.exit_code == 1 and "Parse Error" in result.output
    assert f"File '{broken}' line" in result.output and "tsvpov-frame" not in result.output
    reported = int(result.output.split(f"File '{broken}' line ")[1].split(":")[0])
    assert line <= reported <= line + 2


@pytest.mark.povray
def test_dask_local_cluster_gives_the_same_frames_and_both_report_povray_per_frame(animation_files, tmp_path):
    anim = load_animation(animation_files)
    local, dask = tmp_path / "local", tmp_path / "dask"
    heard = {"local": [], "dask": []}
    animate(anim, local, template=HAIR_ONLY, frames=[1, 3], options=TINY, jobs=1,
            report=lambda n, m: heard["local"].append((n, m)))
    outcome = animate(anim, dask, template=HAIR_ONLY, frames=[1, 3], options=TINY, jobs=2, scheduler="local",
                      report=lambda n, m: heard["dask"].append((n, m)))
    assert sorted(outcome.rendered) == [1, 3]
    for (n, a), (m, b) in zip(existing_frames(local), existing_frames(dask)):
        assert n == m and a.read_bytes() == b.read_bytes()
    for messages in heard.values():  # POV-Ray's own progress, from the workers, for each frame
        assert {n for n, m in messages if m.startswith("POV-Ray")} == {1, 3}


# --- videos -------------------------------------------------------------------------------------

@pytest.fixture
def tiny_frames(tmp_path):
    import OpenImageIO as oiio

    frames = []
    for i in range(5):
        buf = oiio.ImageBuf(oiio.ImageSpec(34, 20, 3, "uint8"))
        oiio.ImageBufAlgo.fill(buf, (i / 5, 0.5, 1 - i / 5))
        path = tmp_path / f"frame_{i + 1:04d}.png"
        buf.write(str(path))
        frames.append(path)
    return frames


def test_mp4_has_every_frame_at_the_right_size(tiny_frames, tmp_path):
    import imageio_ffmpeg

    import re

    out = tmp_path / "video.mp4"
    encode(tiny_frames, out, fps=10)
    count, secs = imageio_ffmpeg.count_frames_and_secs(str(out))
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(out)],
                           capture_output=True, text=True).stderr
    stream = next(line for line in probe.splitlines() if "Video:" in line)
    assert count == 5 and secs == pytest.approx(0.5, abs=0.05)
    assert "h264" in stream and re.search(r"\b34x20\b", stream)


def _gif_frames(path):
    """Sizes of a GIF's frames, and the delays (hundredths of a second) it stores."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    sizes = []
    while inp.seek_subimage(len(sizes), 0):
        sizes.append((inp.spec().width, inp.spec().height))
    inp.close()
    data = path.read_bytes()
    delays, i = [], data.find(b"\x21\xf9\x04")  # each frame's graphic control extension
    while i >= 0:
        delays.append(int.from_bytes(data[i + 4:i + 6], "little"))
        i = data.find(b"\x21\xf9\x04", i + 1)
    return sizes, delays


def test_gif_has_every_frame_at_the_right_size(run, tiny_frames, tmp_path):
    out = tmp_path / "video.gif"
    result = run("encode", tmp_path, "-o", out, "--fps", "10")
    assert result.exit_code == 0, result.output
    sizes, delays = _gif_frames(out)
    assert sizes == [(34, 20)] * 5 and delays == [10] * 5


@pytest.mark.parametrize("fps, delay", [(6, 17), (24, 4), (7, 14), (0.5, 200)])
def test_gif_delay_is_the_nearest_to_the_frame_rate(tiny_frames, tmp_path, fps, delay):
    assert gif_delay(fps) == delay
    encode(tiny_frames, tmp_path / "video.gif", fps=fps)
    assert _gif_frames(tmp_path / "video.gif")[1] == [delay] * 5


def test_encode_takes_the_frame_rate_of_the_animation(run, tiny_frames, tmp_path):
    import hashlib
    import json

    records = {str(i + 1): {"inputs": "0" * 64, "size": p.stat().st_size,
                            "sha256": hashlib.sha256(p.read_bytes()).hexdigest()} for i, p in enumerate(tiny_frames)}
    (tmp_path / "manifest.json").write_text(json.dumps({"tsvpov": "0.1.0", "fps": 6, "frames": records}))
    assert frames_fps(tmp_path) == 6.0
    result = run("encode", tmp_path, "-o", tmp_path / "video.gif")
    assert result.exit_code == 0 and "at 6 fps" in result.output
    assert _gif_frames(tmp_path / "video.gif")[1] == [17] * 5
    (tmp_path / "manifest.json").unlink()
    assert frames_fps(tmp_path) is None
    assert "at 24 fps" in run("encode", tmp_path, "-o", tmp_path / "video.gif").output


def test_encode_refuses_frames_of_different_sizes(tiny_frames, tmp_path):
    import OpenImageIO as oiio

    oiio.ImageBuf(oiio.ImageSpec(10, 10, 3, "uint8")).write(str(tiny_frames[2]))
    with pytest.raises(TsvpovError, match="share a size"):
        encode(tiny_frames, tmp_path / "video.gif", fps=10)
    assert not (tmp_path / "video.gif").exists()


@pytest.mark.povray
def test_animate_with_dynamics_resumes_from_its_checkpoints_and_repeats_its_bytes(animation_files, tmp_path,
                                                                                   monkeypatch):
    from tsvpov.anim.dynamics import Simulation

    text = animation_files.read_text() + textwrap.dedent("""
        [[pose]]
        frame = 1

        [[pose]]
        frame = 3
        rotate = [0.0, 25.0, 0.0]

        [[pose]]
        frame = 5
        rotate = [0.0, 25.0, 0.0]

        [dynamics]
        substeps = 8
        """)
    animation_files.write_text(text)
    anim = load_animation(animation_files)
    steps = []
    real = Simulation.step
    monkeypatch.setattr(Simulation, "step", lambda self, *a, **k: (steps.append(1), real(self, *a, **k)))
    runs = []
    for name in ("a", "b"):
        out = tmp_path / name
        done = animate(anim, out, template=HAIR_ONLY, frames=[1, 2, 3, 4, 5], options=TINY, jobs=2)
        assert sorted(done.rendered) == [1, 2, 3, 4, 5]
        runs.append({p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*.*"))
                     if p.name != "manifest.json"})
    assert runs[0] == runs[1]  # frames and checkpoints, byte for byte
    assert {str(p) for p in runs[0] if p.parts[0] == "dynamics"} == {f"dynamics/state_{f:04d}.npz" for f in (2, 3, 4, 5)}
    # the last frames deleted: simulated again from the last checkpoint before them, not from frame 1
    out = tmp_path / "a"
    for f in (4, 5):
        (out / f"frame_{f:04d}.png").unlink()
        (out / f"dynamics/state_{f:04d}.npz").unlink()
    steps.clear()
    again = animate(load_animation(animation_files), out, template=HAIR_ONLY, frames=[1, 2, 3, 4, 5], options=TINY,
                    jobs=2)
    assert sorted(again.rendered) == [4, 5] and sorted(again.skipped) == [1, 2, 3]
    assert len(steps) == 2  # frames 4 and 5, from frame 3's state
    assert (out / "frame_0005.png").read_bytes() == runs[1][Path("frame_0005.png")]
