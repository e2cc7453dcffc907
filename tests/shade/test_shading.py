import numpy as np
import pytest

from tsvpov.shade.lights import Light
from tsvpov.shade.shading import KNEE, SHOULDER, ShadingConstants, kajiya_kay, tone_map

K = ShadingConstants(ambient=0.0, diffuse=1.0, specular=1.0, exponent=1.0)
WHITE = (1.0, 1.0, 1.0)


def strand_along_x():
    x = np.linspace(-0.1, 0.1, 5)
    return np.stack([x, np.zeros(5), np.zeros(5)], axis=-1)[None]


def shade(points, light, eye, constants=K, shadow=1.0):
    base = np.ones((points.shape[0], 3))
    return kajiya_kay(points, base, np.full(points.shape[:2], shadow), eye=eye,
                      lights=[Light(light, WHITE)], constants=constants)


def test_diffuse_is_the_sine_between_tangent_and_light():
    no_spec = ShadingConstants(ambient=0.0, diffuse=1.0, specular=0.0, exponent=1.0)
    across = shade(strand_along_x(), (0, 1e6, 0), (0, 0, 10), no_spec)  # light ⟂ strand
    along = shade(strand_along_x(), (1e6, 0, 0), (0, 0, 10), no_spec)  # light along it
    np.testing.assert_allclose(across[0, 2], 1.0, atol=1e-6)
    np.testing.assert_allclose(along[0, 2], 0.0, atol=1e-3)


def test_specular_peaks_on_the_reflection_cone():
    only_spec = ShadingConstants(ambient=0.0, diffuse=0.0, specular=1.0, exponent=20.0)
    p = strand_along_x()
    light = (-1e6, 1e6, 0)  # 45° from the tangent, coming from -x
    on_cone = shade(p, light, (1e6, 1e6, 0), only_spec)[0, 2, 0]  # mirror: T·E = -T·L
    off_cone = shade(p, light, (-1e6, 1e6, 0), only_spec)[0, 2, 0]  # back towards the light
    assert on_cone == pytest.approx(1.0, abs=1e-6)
    assert off_cone < 1e-6


def test_shadow_multiplies_everything():
    c = ShadingConstants()
    lit = shade(strand_along_x(), (1, 2, 3), (0, 0, 5), c, shadow=1.0)
    dim = shade(strand_along_x(), (1, 2, 3), (0, 0, 5), c, shadow=0.25)
    np.testing.assert_allclose(dim, 0.25 * lit)


def test_lights_add_up():
    p = strand_along_x()
    base, shadow = np.ones((1, 3)), np.ones((1, 5))
    a, b = Light((0, 5, 1), (1, 0, 0)), Light((2, -3, 1), (0, 0, 1))
    both = kajiya_kay(p, base, shadow, eye=(0, 0, 4), lights=[a, b], constants=K)
    one = kajiya_kay(p, base, shadow, eye=(0, 0, 4), lights=[a], constants=K)
    two = kajiya_kay(p, base, shadow, eye=(0, 0, 4), lights=[b], constants=K)
    np.testing.assert_allclose(both, one + two)


def test_clip_is_the_papers_and_soft_rolls_highlights_off_keeping_their_hue():
    rng = np.random.default_rng(3)
    rgb = rng.uniform(0.0, 3.0, size=(2000, 3))
    np.testing.assert_array_equal(tone_map(rgb, "clip"), np.clip(rgb, 0.0, 1.0))
    soft = tone_map(rgb, "soft")
    m = rgb.max(axis=1)
    below = m <= KNEE
    np.testing.assert_array_equal(soft[below], rgb[below])  # the shadows and mid-tones untouched
    assert soft.max() < SHOULDER  # nothing reaches white
    above = ~below
    np.testing.assert_allclose(soft[above] / soft[above].max(axis=1, keepdims=True),
                               rgb[above] / m[above, None], rtol=1e-12)  # the same hue
    grey = np.linspace(0.0, 5.0, 5001)[:, None].repeat(3, axis=1)
    out = tone_map(grey, "soft")[:, 0]
    slope = np.diff(out) / np.diff(grey[:, 0])
    assert np.all(slope > 0) and np.abs(np.diff(slope)).max() < 0.01  # rising, and no kink at the knee
    with pytest.raises(ValueError, match="tone must be one of"):
        tone_map(rgb, "filmic")
