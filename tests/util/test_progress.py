"""Progress of the long, once silent stages: shading and shadow maps, the plates, POV-Ray's
parse. No test waits: the reports' throttle is set to 0 or driven by a fake clock."""

import hashlib
import threading

import numpy as np
import pytest

from conftest import SCENES
from tsvpov.util import progress as progress_module
from tsvpov.shade import fibre, shading
from tsvpov.shade import shadowmap
from tsvpov.model.build import build
from tsvpov.geometry.head import head_mesh
from tsvpov.render.still import shade_groom
from tsvpov.render.pov import povray as pov
from tsvpov.render.pov.scene import _TOKEN, estimated_tokens
from tsvpov.util.progress import Meter, counter, time_left


@pytest.fixture
def every_step(monkeypatch):
    """Every report told at once: no throttle."""
    monkeypatch.setattr(progress_module, "REPORT_EVERY", 0.0)
    monkeypatch.setattr(pov, "_REPORT_EVERY", 0.0)


# --- the meter ------------------------------------------------------------------------------

def test_meter_waits_for_its_interval_then_tells_share_and_time_left():
    now = [100.0]
    told = []
    m = Meter(told.append, "shading", clock=lambda: now[0])
    now[0] += 1.0
    m(10, 100)
    assert told == []  # a stage shorter than the interval says nothing
    now[0] += 1.5  # 2.5 s in, a quarter done: three quarters take 7.5 s more
    m(25, 100)
    assert told == ["shading: 25%, about 8 s left"]
    now[0] += 0.5
    m(30, 100)
    assert len(told) == 1  # at most one report an interval
    now[0] += 300.0
    m(100, 100)
    assert told[-1] == "shading: 100%, 303.0 s"
    assert time_left(200) == "about 3 min left" and time_left(0.2) == "about 1 s left"


def test_counter_tells_a_running_total_in_order_from_threads():
    seen = []
    add = counter(lambda done, total: seen.append((done, total)), 8 * 1000)
    threads = [threading.Thread(target=lambda: [add(1) for _ in range(1000)]) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert [d for d, _ in seen] == list(range(1, 8001)) and {t for _, t in seen} == {8000}
    counter(None, 5)(3)  # no progress: nothing to tell, nothing fails


# --- shading and shadow maps ----------------------------------------------------------------

@pytest.fixture(scope="module")
def small():
    from tsvpov.style.hairstyle import load

    style = load(SCENES / "plate1.toml").with_overrides(hairs=80)
    head = head_mesh(style.render.head, source=style.source)
    return style, build(style, head=head), head


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["kajiya-kay", "fibre"])
def test_shading_and_shadow_maps_report_their_share_done(small, every_step, monkeypatch, mode):
    style, groom, head = small
    # small blocks, so that a small groom is worked through in several steps
    monkeypatch.setattr(shading, "SHADING_BLOCK", 10 * groom.points.shape[1])
    monkeypatch.setattr(fibre, "FIBRE_BLOCK", 10 * groom.points.shape[1])
    monkeypatch.setattr(shadowmap, "STRANDS_PER_BLOCK", 16)
    told = []
    shade_groom(groom, style.render, mode, shadow="lights", head=head, progress=told.append)
    maps = [m for m in told if m.startswith("shadow maps")]
    shaded = [m for m in told if m.startswith("shading")]
    assert maps[0] == f"shadow maps: {len(style.render.lights)} light(s), {groom.n_strands} strands"
    assert shaded[0] == f"shading: {mode}, {groom.n_strands} strands"
    for steps in (maps[1:], shaded[1:]):
        assert len(steps) >= 3 and "s left" in steps[0] and steps[-1].split(": ")[1].startswith("100%,")
        shares = [int(m.split(": ")[1].split("%")[0]) for m in steps]
        assert shares == sorted(shares)
    assert told.index(maps[-1]) < told.index(shaded[0])  # the maps first, then the shading


def _digest(colors):
    return hashlib.sha256(np.ascontiguousarray(colors.rgb).tobytes()).hexdigest()


@pytest.mark.slow
@pytest.mark.parametrize("mode, shadow", [("kajiya-kay", "tsv"), ("kajiya-kay", "lights"), ("fibre", "lights")])
def test_shading_in_blocks_gives_the_same_bytes_as_in_one(small, monkeypatch, mode, shadow):
    style, groom, head = small
    whole = _digest(shade_groom(groom, style.render, mode, shadow=shadow, head=head))
    monkeypatch.setattr(shading, "SHADING_BLOCK", 7 * groom.points.shape[1])  # blocks of 7 strands
    monkeypatch.setattr(fibre, "FIBRE_BLOCK", 7 * groom.points.shape[1])
    assert _digest(shade_groom(groom, style.render, mode, shadow=shadow, head=head,
                               progress=lambda message: None)) == whole


@pytest.mark.povray
def test_render_prints_shading_progress_and_quiet_silences_it(run, tmp_path, every_step):
    args = ["render", SCENES / "plate1.toml", "--hairs", "40", "--width", "16", "--height", "16", "--preview",
            "--shading", "kajiya-kay", "--shadow", "lights"]
    result = run(*args, "-o", tmp_path / "a.png")
    assert result.exit_code == 0, result.output
    assert "] shadow maps: 2 light(s), 40 strands" in result.output
    assert "] shadow maps: 100%" in result.output and "] shading: kajiya-kay, 40 strands" in result.output
    quiet = run(*args, "-o", tmp_path / "b.png", "-q")
    assert quiet.exit_code == 0 and quiet.output == ""


# --- the plates -----------------------------------------------------------------------------

@pytest.mark.povray
def test_plates_tells_each_panel(run, tmp_path, monkeypatch):
    from tsvpov.cli import plates

    def tiny(out, options, **kwargs):
        return plates.plate1(out, options, **{**kwargs, "scale": 0.01})

    monkeypatch.setitem(plates.PLATES, 1, (tiny, 2))
    result = run("plates", "-o", tmp_path, "--plates", "1", "--size", "32")
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    panels = [l.split("] ", 1)[1] for l in lines if "] Plate 1, panel" in l]
    assert panels == ["Plate 1, panel 1 of 2: each patch its own colour",
                      "Plate 1, panel 2 of 2: natural colour and shading"]
    assert any("] POV-Ray: 32x32" in l for l in lines)  # each panel's render tells its stages
    assert (tmp_path / "plate1.png").is_file()


# --- POV-Ray's parse, with a total ----------------------------------------------------------

def test_parse_message_carries_the_estimated_total():
    assert pov.parse_message(1_200_000, 3_400_000) == "POV-Ray parsing: 1.2M of ~3.4M tokens (35%)"
    assert pov.parse_message(1_200_000) == "POV-Ray parsing: 1.2M tokens"
    assert pov.parse_message(7_000_000, 6_600_000) == "POV-Ray parsing: 7.0M tokens, more than the ~6.6M estimated"
    assert pov.parse_message(40_000, 90_000) == "POV-Ray parsing: 40K of ~90K tokens (44%)"


def test_run_reports_povray_parse_against_the_estimate(every_step):
    told = []
    script = "printf 'Parsing 1200K tokens\\r' >&2; printf 'Parsing 2400K tokens\\r' >&2"
    code, log, _ = pov._run(["/bin/sh", "-c", script], env={"PATH": "/usr/bin:/bin"}, timeout=60,
                            progress=told.append, image_limit=1 << 20, tokens=3_400_000)
    assert code == 0 and "Parsing 2400K tokens" in log
    assert told[-1] == "POV-Ray parsing: 2.4M of ~3.4M tokens (70%)"
    assert all(m.startswith("POV-Ray parsing: ") and " of ~3.4M tokens (" in m for m in told)


def test_token_count_is_povray_s():
    # measured against POV-Ray 3.7.0.10's own "Parsing NK tokens": a minus sign is a token,
    # a number with its exponent is one, comments are none
    text = b'#declare A = <-0.5, 1e-3, .2>; // a comment\n/* and\nanother */ sphere{0, 1 pigment{rgb 1}} "s t"\n'
    tokens = [m.group() for m in _TOKEN.finditer(text) if not m.group().startswith((b"//", b"/*"))]
    assert tokens[:12] == [b"#declare", b"A", b"=", b"<", b"-", b"0.5", b",", b"1e-3", b",", b".2", b">", b";"]
    assert len(tokens) == 12 + 11 + 1


@pytest.mark.slow
def test_estimated_tokens_of_a_written_scene_is_close_to_its_count(small, tmp_path):
    from tsvpov.render.still import write_scene_folder
    from tsvpov.render.pov.template import resolve_template
    from tsvpov.render.options import RenderOptions

    style = small[0]
    write_scene_folder(style, tmp_path / "scene", RenderOptions(width=32, height=32),
                       template=resolve_template("default"))
    exact = sum(sum(1 for m in _TOKEN.finditer(f.read_bytes()) if not m.group().startswith((b"//", b"/*")))
                for f in (tmp_path / "scene").iterdir())
    assert abs(estimated_tokens(tmp_path / "scene") - exact) <= 0.05 * exact
    (tmp_path / "scene" / "link.inc").symlink_to("/dev/zero")  # not followed, not read
    assert abs(estimated_tokens(tmp_path / "scene") - exact) <= 0.05 * exact
    assert estimated_tokens(tmp_path / "missing") == 0


@pytest.mark.povray
def test_render_passes_the_scene_s_estimate_to_povray(run, tmp_path, monkeypatch, every_step):
    fake = tmp_path / "tools" / "povray"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\ncase \"$1\" in --version) echo 'POV-Ray 3.7.0.10' >&2; exit 0;; esac\n"
                    "printf 'Parsing 10K tokens\\r' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("TSVPOV_POVRAY", str(fake))
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10", "--width", "8",
                 "--height", "8")
    assert result.exit_code == 1
    line = next(l for l in result.output.splitlines() if "POV-Ray parsing" in l)
    assert " of ~" in line and line.endswith("%)")
