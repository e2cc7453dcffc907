"""Strands that vary (tsvpov.model.variation): length, cut and colour, seeded, off for the plates."""

import numpy as np
import pytest

from conftest import SCENES
from tsvpov.model.build import build
from tsvpov.util.errors import HairstyleError
from tsvpov.exchange.formats import write
from tsvpov.style.hairstyle import load, loads
from tsvpov.model.variation import Variation, cut_strands, strand_ends, vary_colors


def with_variation(text, table):
    return text + "\n[variation]\n" + table + "\n"


def test_no_variation_is_the_papers_hair_to_the_byte(small_text, tmp_path):
    a, b = build(loads(small_text)), build(loads(with_variation(small_text, "length = 0.0")))
    write(a, tmp_path / "a.npz")
    write(b, tmp_path / "b.npz")
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    assert np.all(a.length == 1.0)


def test_length_variation_spreads_the_tips(small_text):
    g = build(loads(with_variation(small_text, "length = 0.3")))
    assert g.length.min() >= 0.7 - 1e-12 and g.length.max() <= 1.0
    assert np.percentile(g.length, 95) - np.percentile(g.length, 5) > 0.05  # at least 5% of the length
    # past its end, a strand's samples sit on its end point: zero-length segments
    step = np.linalg.norm(np.diff(g.points, axis=1), axis=-1)
    past = g.t[:-1][None, :] >= g.length[:, None]  # segments that start at or past the end
    assert np.all(step[past] == 0.0) and np.all(step[~past] > 0.0)


def test_a_cut_line_sets_where_the_hair_ends(small_text):
    g = build(loads(with_variation(small_text, "cut = [[0.0, 1.0], [0.5, 0.6], [1.0, 1.0]]")))
    s = g.stu[:, 0, 0]
    middle, sides = g.length[np.abs(s - 0.5) < 0.05], g.length[np.abs(s - 0.5) > 0.45]
    assert middle.max() < 0.7 and sides.min() > 0.9


def test_cut_strands_ends_exactly_at_the_cut():
    t = np.linspace(0.0, 1.0, 5)
    points = np.stack([t, np.zeros(5), np.zeros(5)], axis=-1)[None].repeat(2, axis=0)
    out = cut_strands(points, t, np.array([0.6, 1.0]))
    np.testing.assert_allclose(out[0, :, 0], [0.0, 0.25, 0.5, 0.6, 0.6])
    np.testing.assert_array_equal(out[1], points[1])


def test_colour_variation_stays_near_the_base_and_in_range():
    rng = np.random.default_rng(0)
    base = np.tile([[0.3, 0.2, 0.1]], (5000, 1))
    out = vary_colors(base, Variation(color=0.1, hue=0.02), rng)
    assert np.all((out >= 0) & (out <= 1)) and not np.allclose(out, base)
    np.testing.assert_allclose(out.mean(axis=0), base[0], atol=0.01)
    ratio = out.sum(axis=1) / base.sum(axis=1)
    assert 0.85 < ratio.min() and ratio.max() < 1.15


def test_variation_is_seeded(small_text):
    text = with_variation(small_text, "length = 0.2\ncolor = 0.1\nhue = 0.02")
    a, b = build(loads(text)), build(loads(text))
    c = build(loads(text).with_overrides(seed=8))
    assert np.array_equal(a.points, b.points) and np.array_equal(a.color, b.color)
    assert not np.array_equal(a.length, c.length)


@pytest.mark.parametrize("table, key", [
    ("length = 0.95", "variation.length"),
    ("cut = [[0.0, 1.2], [1.0, 1.0]]", "variation.cut"),
    ("cut = [[0.5, 1.0], [0.5, 0.8]]", "variation.cut"),
    ("hue = 0.8", "variation.hue"),
    ("colour = 0.1", "variation.colour"),
])
def test_bad_variation(small_text, table, key):
    with pytest.raises(HairstyleError) as info:
        loads(with_variation(small_text, table))
    assert info.value.key == key


def test_the_radius_follows_the_hair_count_unless_fixed():
    style = load(SCENES / "plate2.toml")
    quarter = style.with_overrides(hairs=1000)  # a quarter of the hair, twice as thick
    assert quarter.look.root_radius == pytest.approx(2 * style.look.root_radius)
    assert quarter.look.tip_radius == pytest.approx(2 * style.look.tip_radius)
    text = (SCENES / "plate2.toml").read_text().replace("[strands]\n", "[strands]\nfixed_radius = true\n")
    fixed = loads(text).with_overrides(hairs=1000)
    assert fixed.look.root_radius == style.look.root_radius


def test_plates_set_no_variation():
    for path in sorted(SCENES.glob("plate*.toml")):
        if "[[patch]]" in path.read_text():
            assert not load(path).variation.any, path.name


def test_strand_ends_without_variation_are_one():
    assert np.all(strand_ends(np.linspace(0, 1, 7), Variation(), np.random.default_rng(0)) == 1.0)


def test_frizz_and_strays_wander_smoothly_from_the_root(small_text):
    small_text += '\n[render]\nhead = "none"\n'  # free wander: no head to keep out of
    plain = build(loads(small_text))
    text = with_variation(small_text, "frizz = 0.01\nstrays = 0.1\nstray_reach = 0.2")
    g = build(loads(text))
    move = np.linalg.norm(g.points - plain.points, axis=-1)
    assert np.all(move[:, 0] == 0.0)  # roots stay
    assert move.max() <= 0.01 + 0.2 + 1e-9 and move[:, -1].mean() > 0.001
    far = move[:, -1] > 0.02  # the flyaways reach past the frizz
    assert 0.03 < far.mean() < 0.2
    # smooth: the second difference along the strand is small next to the displacement
    bend = np.linalg.norm(np.diff(g.points - plain.points, 2, axis=1), axis=-1)
    assert bend.max() < 0.6 * move.max()  # white noise would bend about twice its size
    assert np.array_equal(g.points, build(loads(text)).points)  # seeded


def test_frizz_keeps_hair_out_of_the_head():
    from tsvpov.geometry.head import default_head, inside

    head = default_head()
    style = load(SCENES / "plate2.toml").with_overrides(hairs=300)
    text = (SCENES / "plate2.toml").read_text().replace("[[patch]]", "[variation]\nfrizz = 0.2\n\n[[patch]]", 1)
    wild = loads(text).with_overrides(hairs=300)
    g = build(wild, head=head)
    assert not inside(head, g.points).any()
    assert not np.allclose(g.points, build(style, head=head).points)


def test_build_finds_the_head_to_keep_frizz_out_of():
    # Plate 2 rooted on its surface, with strong frizz, built without a head given: build
    # reads render.head itself, and no sample sinks into it
    from tsvpov.geometry.head import default_head, inside

    text = (SCENES / "plate2.toml").read_text().replace("[[patch]]", "[variation]\nfrizz = 0.2\n\n[[patch]]", 1)
    text = text.replace('root = "scalp"\n', "")
    g = build(loads(text).with_overrides(hairs=200))  # no head given: build reads render.head
    assert not inside(default_head(), g.points).any()


def with_gradient(text, strands="tip_color = [0.8, 0.6, 0.3]\ntip_start = 0.4", patch=""):
    text = text.replace("samples_per_segment = 3", "samples_per_segment = 3\n" + strands)
    return text.replace("thickness = 0.1", patch + "\nthickness = 0.1")


def test_a_gradient_turns_the_colour_towards_the_tips(small_text, tmp_path):
    from tsvpov.exchange.npz import read_npz

    plain, g = build(loads(small_text)), build(loads(with_gradient(small_text)))
    root = np.array(loads(small_text).look.color)
    base = g.base_colors()
    frac = (g.t - g.t[0]) / (g.t[-1] - g.t[0])
    np.testing.assert_array_equal(base[:, frac <= 0.4], np.broadcast_to(root, base[:, frac <= 0.4].shape))
    np.testing.assert_allclose(base[:, -1], np.broadcast_to([0.8, 0.6, 0.3], base[:, -1].shape))
    assert np.all(np.diff(base[..., 0], axis=1) >= 0.0)  # red rises steadily to the tip
    # the geometry is the paper's; without a gradient the base colour is the patch's, per sample
    np.testing.assert_array_equal(g.points, plain.points)
    np.testing.assert_array_equal(plain.base_colors(), np.broadcast_to(plain.color[:, None], base.shape))
    # carried through the .npz
    write(g, tmp_path / "g.npz")
    back = read_npz(tmp_path / "g.npz")
    np.testing.assert_array_equal(back.base_colors(), base)


def test_a_patch_sets_its_own_tip_colour_and_variation_turns_both_ends_alike(small_text):
    text = with_variation(with_gradient(small_text, strands="", patch="color = [0.2, 0.1, 0.05]\n"
                                        "tip_color = [0.4, 0.2, 0.1]"), "color = 0.2")
    g = build(loads(text))
    np.testing.assert_allclose(g.tip_color, 2.0 * g.color)  # each strand scaled alike at both ends
    assert g.color[:, 0].std() > 0.01


def test_a_gradient_is_used_by_the_shading(small_text):
    from tsvpov.render.still import shade_groom

    style = loads(with_gradient(small_text))
    a, b = shade_groom(build(loads(small_text)), style.render, "povray"), shade_groom(build(style), style.render, "povray")
    np.testing.assert_array_equal(a.rgb[:, :2], b.rgb[:, :2])
    assert np.all(b.rgb[:, -1, 0] > a.rgb[:, -1, 0])


@pytest.mark.parametrize("strands, key", [
    ("tip_color = [1.2, 0.5, 0.5]", "strands.tip_color[0]"),
    ("tip_start = 1.0", "strands.tip_start"),
    ("tip_colour = [0.5, 0.5, 0.5]", "strands.tip_colour"),
    ("push_out = 1", "strands.push_out"),
])
def test_bad_gradient_keys(small_text, strands, key):
    with pytest.raises(HairstyleError) as info:
        loads(with_gradient(small_text, strands=strands))
    assert info.value.key == key
