import numpy as np
import pytest

from tsvpov.shade.shading import Light, ShadingConstants, kajiya_kay, tangents

K = ShadingConstants(ambient=0.0, diffuse=1.0, specular=1.0, exponent=1.0)
WHITE = (1.0, 1.0, 1.0)


def strand_along_x():
    x = np.linspace(-0.1, 0.1, 5)
    return np.stack([x, np.zeros(5), np.zeros(5)], axis=-1)[None]


def shade(points, light, eye, constants=K, shadow=1.0):
    base = np.ones((points.shape[0], 3))
    return kajiya_kay(points, base, np.full(points.shape[:2], shadow), eye=eye,
                      lights=[Light(light, WHITE)], constants=constants)


def test_tangents_are_unit_and_follow_the_strand():
    t = tangents(strand_along_x())
    np.testing.assert_allclose(t, np.broadcast_to([1.0, 0, 0], t.shape))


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


# --- the fibre model ----------------------------------------------------------------------------

from tsvpov.shade.shading import (EUMELANIN, FibreConstants, absorption, fibre, fibre_lobes,  # noqa: E402
                            melanin_color)

F = FibreConstants()
T = np.array([1.0, 0.0, 0.0])  # the fibre's tangent, root to tip along +x


def direction(theta, phi):
    """A unit direction at angle ``theta`` out of the normal plane (towards the tip for
    θ > 0) and azimuth ``phi`` about the fibre, from +z."""
    return np.array([np.sin(theta), np.cos(theta) * np.sin(phi), np.cos(theta) * np.cos(phi)])


def lobes(theta_i, theta_o, phi, sigma=(0.0, 0.0, 0.0), constants=F):
    wi = np.array([direction(a, 0.0) for a in np.atleast_1d(theta_i)])
    wo = np.array([direction(b, c) for b, c in np.broadcast(np.atleast_1d(theta_o), np.atleast_1d(phi))])
    wi = np.broadcast_to(wi, wo.shape)
    return fibre_lobes(np.broadcast_to(T, wo.shape), wi, wo, np.broadcast_to(sigma, wo.shape), constants)


def test_primary_reflection_is_shifted_towards_the_root_and_untinted():
    # light at θi = 0; the eye swept through θo: R peaks where θh = (θi + θo)/2 = −α
    theta_o = np.radians(np.linspace(-40, 40, 801))
    r, _, _ = lobes(0.0, theta_o, 0.0, sigma=absorption([0.3, 0.15, 0.05]))
    peak = np.degrees(theta_o[np.argmax(r[:, 0])]) / 2.0
    assert peak == pytest.approx(-F.shift, abs=0.2)
    np.testing.assert_allclose(r[:, 0], r[:, 2])  # surface reflection: no colour of the hair
    # its width is the roughness: at θh = −α ± β the lobe falls to e^(−1/2) of its peak
    at = lambda deg: lobes(0.0, np.radians(2 * deg), 0.0)[0][0, 0]  # noqa: E731
    assert at(-F.shift + F.roughness) / at(-F.shift) == pytest.approx(np.exp(-0.5), rel=0.05)


def test_transmission_peaks_behind_the_fibre_tinted_by_one_pass_through_it():
    sigma = absorption([0.3, 0.15, 0.05])  # brown: blue absorbed most
    phi = np.radians(np.linspace(0, 180, 361))
    _, tt, _ = lobes(0.0, 0.0, phi, sigma=sigma)
    assert np.degrees(phi[np.argmax(tt[:, 0])]) == pytest.approx(180.0, abs=0.5)
    # the tint is e^(−2σa / cos θt): here θd = 0, cos θt = 1
    np.testing.assert_allclose(tt[-1] / tt[-1, 0], np.exp(-2 * sigma) / np.exp(-2 * sigma[0]), rtol=1e-9)
    # longitudinally it peaks at θh = α/2 and is half as wide as R
    theta_o = np.radians(np.linspace(-40, 40, 801))
    _, tt, _ = lobes(0.0, theta_o, np.pi, sigma=sigma)
    assert np.degrees(theta_o[np.argmax(tt[:, 0])]) / 2.0 == pytest.approx(F.shift / 2, abs=0.2)


def test_secondary_reflection_is_towards_the_tip_and_tinted_by_two_passes():
    sigma = absorption([0.3, 0.15, 0.05])
    theta_o = np.radians(np.linspace(-60, 60, 1201))
    r, _, trt = lobes(0.0, theta_o, 0.0, sigma=sigma)
    # towards the tip, where R is towards the root (its exact peak moves with the broad lobe's
    # other factors; the formula itself is checked below)
    assert np.degrees(theta_o[np.argmax(trt[:, 0])]) / 2.0 > F.shift
    # the tint is e^(−4σa / cos θt); at θi = θo, θd = 0 and cos θt = 1
    at = lobes(np.radians(1.5 * F.shift), np.radians(1.5 * F.shift), 0.0, sigma=sigma)[2][0]
    np.testing.assert_allclose(at / at[0], np.exp(-4 * sigma) / np.exp(-4 * sigma[0]), rtol=1e-9)
    # more saturated than the transmission, and weaker than the primary reflection at its peak
    assert trt[:, 0].max() < r[:, 0].max()


def test_melanin_gives_blonde_to_black_and_absorption_inverts_the_colour():
    blonde, brown, black = (melanin_color(m) for m in (0.3, 1.3, 8.0))
    assert np.all(blonde > brown) and np.all(brown > black)
    assert black.max() < 1e-3
    np.testing.assert_allclose(absorption(brown), 1.3 * EUMELANIN, rtol=1e-9)


def test_fibre_shading_is_lit_by_the_light_and_multiplied_by_the_shadow():
    x = np.linspace(-0.1, 0.1, 5)
    points = np.stack([x, np.zeros(5), np.zeros(5)], axis=-1)[None]
    base = np.full((1, 3), 0.3)
    light = [Light((0.0, 0.0, 10.0), WHITE)]
    lit = fibre(points, base, np.ones((1, 5)), eye=(0.0, 0.0, 10.0), lights=light, constants=F)
    dim = fibre(points, base, np.full((1, 5), 0.5), eye=(0.0, 0.0, 10.0), lights=light, constants=F)
    np.testing.assert_allclose(dim, 0.5 * lit)
    dark = fibre(points, base, np.ones((1, 5)), eye=(0.0, 0.0, 10.0), lights=light,
                 constants=FibreConstants(ambient=0.0), visible=np.zeros((1, 5, 1)))
    np.testing.assert_allclose(dark, 0.0)  # no light reaches it and no ambient: black


def test_each_lobe_is_its_formula():
    # the docstring's three formulas, written again with scalar math, at random directions
    import math

    rng = np.random.default_rng(2)
    a, b, bn, eta = math.radians(F.shift), math.radians(F.roughness), F.azimuthal, F.ior
    f0 = ((eta - 1) / (eta + 1)) ** 2

    def g(x, w):
        return math.exp(-0.5 * (x / w) ** 2) / (w * math.sqrt(2 * math.pi))

    def fresnel(c):
        return f0 + (1 - f0) * (1 - c) ** 5

    sigma = np.array([0.2, 0.5, 1.1])
    for _ in range(20):
        ti, to, phi = rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(0.0, math.pi)
        wi, wo = direction(ti, 0.0), direction(to, phi)
        r, tt, trt = fibre_lobes(T, wi, wo, sigma, F)
        th, td = (ti + to) / 2, (to - ti) / 2
        ct = math.sqrt(1 - (math.sin(td) / eta) ** 2)
        through = (1 - fresnel(math.cos(td))) ** 2
        k = 1 / math.cos(td) ** 2
        want_r = g(th + a, b) * 0.25 * math.cos(phi / 2) * fresnel(math.sqrt(0.5 + 0.5 * float(wi @ wo))) * k
        want_tt = g(th - a / 2, b / 2) * through * g(math.pi - phi, bn) * k * np.exp(-2 * sigma / ct)
        want_trt = (g(th - 1.5 * a, 2 * b) * through * fresnel(math.cos(td)) * 0.25 * math.cos(phi / 2) * k
                    * np.exp(-4 * sigma / ct))
        np.testing.assert_allclose(r, want_r, rtol=1e-9, atol=1e-300)
        np.testing.assert_allclose(tt, want_tt, rtol=1e-9, atol=1e-300)
        np.testing.assert_allclose(trt, want_trt, rtol=1e-9, atol=1e-300)
