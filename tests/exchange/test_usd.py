"""USD export (tsvpov.exchange.usd): the stage pxr reads back holds the groom, exactly."""

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdValidation

from tsvpov.exchange.npz import read_npz
from tsvpov.geometry.head import default_head


def validation_errors(path):
    """What USD's validators (the successors of UsdUtils.ComplianceChecker) find wrong."""
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    return [e.GetMessage() for e in UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))]


def curves_of(stage):
    return [p for p in stage.Traverse() if p.IsA(UsdGeom.BasisCurves)]


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".usda", ".usdc"])
def test_build_writes_the_groom_as_usd(run, scenes, tmp_path, suffix):
    out, npz = tmp_path / f"hair{suffix}", tmp_path / "hair.npz"
    for path in (out, npz):
        result = run("build", scenes / "plate1.toml", "--hairs", 400, "-o", path, "-q")
        assert result.exit_code == 0, result.output
    groom = read_npz(npz)
    n, K, _ = groom.points.shape
    M = groom.stu.shape[1]
    stage = Usd.Stage.Open(str(out))
    assert stage.GetDefaultPrim().GetPath() == "/Groom"
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.1)
    curves = curves_of(stage)
    assert [c.GetName() for c in curves] == list(groom.patch_names) == ["fringe", "right", "back", "left"]
    assert all(str(c.GetPath().GetParentPath()) == "/Groom/Hair" for c in curves)
    colors = groom.base_colors()
    for p, prim in enumerate(curves):
        rows = np.flatnonzero(groom.patch == p)
        c = UsdGeom.BasisCurves(prim)
        assert c.GetTypeAttr().Get() == UsdGeom.Tokens.linear
        assert np.array(c.GetCurveVertexCountsAttr().Get()).tolist() == [K] * rows.size
        np.testing.assert_array_equal(np.array(c.GetPointsAttr().Get()),
                                      groom.points[rows].reshape(-1, 3).astype(np.float32))
        assert c.GetWidthsInterpolation() == UsdGeom.Tokens.vertex
        np.testing.assert_array_equal(np.array(c.GetWidthsAttr().Get()),
                                      np.tile(2.0 * groom.radius, rows.size).astype(np.float32))
        api = UsdGeom.PrimvarsAPI(prim)
        color = api.GetPrimvar("displayColor")
        assert color.GetInterpolation() == UsdGeom.Tokens.vertex
        np.testing.assert_array_equal(np.array(color.Get()), colors[rows].reshape(-1, 3).astype(np.float32))
        shadow = api.GetPrimvar("tsv:shadow")
        assert shadow.GetInterpolation() == UsdGeom.Tokens.vertex
        np.testing.assert_array_equal(np.array(shadow.Get()), groom.shadow[rows].ravel().astype(np.float32))
        assert api.GetPrimvar("tsv:patch").Get() == groom.patch_names[p]
        combed = api.GetPrimvar("tsv:combed")
        assert combed.GetInterpolation() == UsdGeom.Tokens.uniform
        assert np.array(combed.Get()).tolist() == groom.combed[rows].tolist()
        stu = api.GetPrimvar("tsv:stu")
        assert stu.GetInterpolation() == UsdGeom.Tokens.uniform and stu.GetElementSize() == M
        np.testing.assert_array_equal(np.array(stu.Get()), groom.stu[rows].reshape(-1, 3).astype(np.float32))
        np.testing.assert_array_equal(np.array(api.GetPrimvar("tsv:length").Get()), groom.length[rows].astype(np.float32))
        lo, hi = np.array(c.GetExtentAttr().Get())
        assert np.all(lo <= groom.points[rows].reshape(-1, 3).min(axis=0) + 1e-6)
        assert np.all(hi >= groom.points[rows].reshape(-1, 3).max(axis=0) - 1e-6)
    assert sum(len(np.array(UsdGeom.BasisCurves(c).GetCurveVertexCountsAttr().Get())) for c in curves) == n
    head = UsdGeom.Mesh(stage.GetPrimAtPath("/Groom/Head"))
    mesh = default_head()
    assert len(head.GetFaceVertexCountsAttr().Get()) == len(mesh.faces)
    np.testing.assert_array_equal(np.array(head.GetPointsAttr().Get()), mesh.vertices.astype(np.float32))
    from tsvpov.style.hairstyle import load

    head_color = load(scenes / "plate1.toml").render.head_color  # the hairstyle's, as POV-Ray draws it
    np.testing.assert_allclose(np.array(UsdGeom.PrimvarsAPI(head).GetPrimvar("displayColor").Get())[0], head_color,
                               atol=1e-6)
    assert validation_errors(out) == []
    # the same file and seed, the same bytes
    again = tmp_path / f"again{suffix}"
    assert run("build", scenes / "plate1.toml", "--hairs", 400, "-o", again, "-q").exit_code == 0
    assert again.read_bytes() == out.read_bytes()


def test_meters_per_unit_comes_from_the_hairstyle(run, write_style, small_text, tmp_path):
    style = write_style("meters_per_unit = 0.01\n" + small_text)
    out = tmp_path / "hair.usd"
    assert run("build", style, "-o", out, "-q").exit_code == 0
    stage = Usd.Stage.Open(str(out))
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)
    assert [c.GetName() for c in curves_of(stage)] == ["sheet"]
    bad = run("build", write_style("meters_per_unit = 0\n" + small_text, "bad.toml"), "-o", tmp_path / "x.usda")
    assert bad.exit_code == 2 and "meters_per_unit" in bad.output and "must be > 0" in bad.output
    assert not (tmp_path / "x.usda").exists()


def test_without_usd_core_build_says_which_extra_to_install(run, small_text, write_style, tmp_path, monkeypatch):
    import importlib

    real = importlib.import_module

    def no_pxr(name, *args):
        if name == "pxr":
            raise ImportError("No module named 'pxr'")
        return real(name, *args)

    monkeypatch.setattr("tsvpov.util.extras.importlib.import_module", no_pxr)
    result = run("build", write_style(small_text), "-o", tmp_path / "hair.usda")
    assert result.exit_code != 0 and "Traceback" not in result.output
    assert "usd-core" in result.output and "tsvpov[usd]" in result.output
    assert list(tmp_path.glob("*.usd*")) == []


@pytest.mark.slow
def test_an_animation_is_built_into_usd_time_samples(run, scenes, tmp_path):
    from tsvpov.anim.interpolate import Interpolator
    from tsvpov.anim.keys import load_animation
    from tsvpov.model.build import build_from_particles

    out = tmp_path / "plate3.usdc"
    result = run("build", scenes / "plate3.toml", "--frames", "1-4", "-o", out, "-q")
    assert result.exit_code == 0, result.output
    anim = load_animation(scenes / "plate3.toml")
    stage = Usd.Stage.Open(str(out))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1, 4)
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == anim.fps
    curves = curves_of(stage)
    head = default_head()
    interpolator = Interpolator(anim)
    previous = None
    for number in range(1, 5):
        frame = interpolator.frame(number)
        posed = head.posed(frame.pose)
        groom = build_from_particles(frame.style, list(frame.particles), head=posed)
        assert [c.GetName() for c in curves] == list(groom.patch_names)
        for p, prim in enumerate(curves):
            points = UsdGeom.BasisCurves(prim).GetPointsAttr()
            assert points.GetTimeSamples() == [1.0, 2.0, 3.0, 4.0]
            rows = np.flatnonzero(groom.patch == p)
            np.testing.assert_array_equal(np.array(points.Get(number)), groom.points[rows].reshape(-1, 3).astype(np.float32))
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Groom/Head"))
        np.testing.assert_array_equal(np.array(mesh.GetPointsAttr().Get(number)), posed.vertices.astype(np.float32))
        if previous is not None:  # the head turns and the hair morphs
            assert not np.array_equal(previous, groom.points)
        previous = groom.points
    assert validation_errors(out) == []


@pytest.mark.slow
def test_an_animations_usd_carries_the_simulated_strands_free_hairs_included(run, free_swing, tmp_path):
    from tsvpov.anim.interpolate import Interpolator
    from tsvpov.anim.keys import load_animation
    from tsvpov.model.build import build_from_particles

    swing, out = free_swing(6), tmp_path / "swing.usdc"
    result = run("build", swing, "--frames", "9-11", "-o", out, "-q")
    assert result.exit_code == 0, result.output
    anim = load_animation(swing)
    stage = Usd.Stage.Open(str(out))
    curves = curves_of(stage)
    interpolator = Interpolator(anim)
    head = default_head()
    for number in range(9, 12):  # turning: the simulated hair trails, the free hairs most
        frame = interpolator.frame(number)
        posed = head.posed(frame.pose)
        groom = build_from_particles(frame.style, list(frame.particles), head=posed, free=frame.free)
        assert groom.free.sum() == 6 * len(curves)
        for p, prim in enumerate(curves):
            points = UsdGeom.BasisCurves(prim).GetPointsAttr()
            assert points.GetTimeSamples() == [9.0, 10.0, 11.0]
            rows = np.flatnonzero(groom.patch == p)
            np.testing.assert_array_equal(np.array(points.Get(number)), groom.points[rows].reshape(-1, 3).astype(np.float32))
            free = UsdGeom.PrimvarsAPI(prim).GetPrimvar("tsv:free").Get()
            np.testing.assert_array_equal(np.array(free, dtype=bool), groom.free[rows])
        moved = max(np.abs(f - r).max() for f, r in zip(frame.free, interpolator._free_rest(number)))
        assert moved > 0.05, number  # the free hairs in the file are the simulated ones
    assert validation_errors(out) == []


def test_an_animation_needs_a_usd_output(run, scenes, tmp_path, write_style, small_text):
    result = run("build", scenes / "plate3.toml", "-o", tmp_path / "x.npz")
    assert result.exit_code == 2 and "USD only" in result.output and "tsvpov animate" in result.output
    result = run("build", write_style(small_text), "--frames", "1-2", "-o", tmp_path / "x.usda")
    assert result.exit_code == 2 and "--frames applies to an animation" in result.output
    result = run("build", scenes / "plate3.toml", "--frames", "1-99", "-o", tmp_path / "x.usda")
    assert result.exit_code == 2 and "--frames" in result.output
    assert list(tmp_path.glob("x.*")) == []


def test_a_stage_usd_cannot_export_is_a_clear_error_and_leaves_nothing(run, write_style, small_text, tmp_path,
                                                                        monkeypatch):
    import contextlib

    @contextlib.contextmanager
    def into_a_folder(path):  # the temporary file is a folder: USD's export fails
        folder = tmp_path / ".hair.tmp.usdc"
        folder.mkdir()
        try:
            yield folder
        finally:
            folder.rmdir()

    monkeypatch.setattr("tsvpov.exchange.usd.atomic_path", into_a_folder)
    out = tmp_path / "hair.usdc"
    result = run("build", write_style(small_text), "-o", out)
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert f"cannot write {out}" in result.output
    assert not out.exists() and not (tmp_path / ".hair.tmp.usdc").exists()
