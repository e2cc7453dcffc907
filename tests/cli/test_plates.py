"""The plates: one small panel of each guarded by an image test, the contact sheets, the CLI."""

import numpy as np
import pytest

from tsvpov.style.hairstyle import load
from tsvpov.cli.plates import SCENES, contact_sheet, plate1, plate2, plate3, plate4, surface_mesh, tooth_curves
from tsvpov.render.options import RenderOptions

SMALL = RenderOptions(width=64, height=64)


@pytest.mark.povray
@pytest.mark.parametrize("make, pick, scale", [
    (plate1, 0, 0.1),   # patches in their own colours
    (plate2, 1, 0.1),   # the comb over the surface
    (plate3, 2, 0.05),  # a frame of the morph
    (plate4, 0, 0.1),   # 40 teeth
])
def test_one_panel_of_each_plate_matches_reference(tmp_path, compare_image, make, pick, scale):
    panels = make(tmp_path, SMALL, scale=scale, only=[pick])  # only the panel compared is rendered
    assert len(panels) == 1 and sorted(p.name for p in tmp_path.glob("*.png")) == [panels[0][1].name]
    label, path = panels[0]
    compare_image(path, f"{make.__name__}-{pick}-64")


@pytest.mark.povray
def test_plates_writes_plate3_panels_where_the_readme_says(run, tmp_path, monkeypatch):
    from tsvpov.cli import plates

    def two_frames(out, options, **kwargs):
        return plate3(out, options, **{**kwargs, "scale": 0.02, "only": [0, 5]})

    monkeypatch.setitem(plates.PLATES, 3, (two_frames, 6))
    result = run("plates", "-o", tmp_path, "--plates", "3", "--size", "24", "-q")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "plate3").glob("frame_*.png")) == ["frame_0001.png", "frame_0024.png"]
    assert (tmp_path / "plate3" / "manifest.json").is_file() and not (tmp_path / "plate3" / "plate3").exists()
    assert (tmp_path / "plate3.png").is_file()


def test_contact_sheet_grid_and_labels(tmp_path):
    import OpenImageIO as oiio

    panels = []
    for i in range(3):
        p = tmp_path / f"{i}.png"
        buf = oiio.ImageBuf(oiio.ImageSpec(40, 30, 3, "uint8"))
        oiio.ImageBufAlgo.fill(buf, (i / 3, 0.5, 0.5))
        buf.write(str(p))
        panels.append((f"panel {i}", p))
    out = tmp_path / "sheet.png"
    contact_sheet(panels, 2, out, title="Test")
    spec = oiio.ImageBuf(str(out)).spec()
    assert (spec.width, spec.height) == (80, 22 + 2 * (30 + 22))


def test_surface_mesh_and_tooth_curves_lie_on_the_patch():
    style = load(SCENES / "plate2.toml")
    shell = style.patches[0].shell
    mesh = surface_mesh(shell, n=8)
    assert mesh.vertices.shape == (81, 3) and mesh.faces.shape == (128, 3)
    g = np.linspace(0, 1, 9)
    s, t = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    np.testing.assert_allclose(mesh.vertices, shell.surface.evaluate(s, t)[0], atol=1e-12)
    comb = style.patches[0].combs[0]
    curves = tooth_curves(shell, comb, samples=16)
    assert curves.shape == (20, 16, 3)
    # each path point sits 1.15 shell thicknesses out from the surface at (C_k(t), t)
    tt = np.linspace(comb.t_range[0], comb.t_range[1], 16)
    ss = np.clip(np.stack([p(tt)[:, 0] for p in comb.paths]), 0, 1)
    base = shell.to_world(ss, tt, np.zeros_like(ss))
    np.testing.assert_allclose(np.linalg.norm(curves - base, axis=-1), 1.15 * shell.thickness, rtol=1e-9)


def test_plates_command_checks_its_list(run, tmp_path):
    result = run("plates", "-o", tmp_path, "--plates", "5")
    assert result.exit_code == 2 and "the plates are 1, 2, 3, 4" in result.output
