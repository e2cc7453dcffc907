"""The fibre model: each lobe returns, over all directions out, exactly its attenuation; the
renderer's tables agree with the quadrature that defines them; the lobes lie where hair
puts them."""

import math
from dataclasses import replace

import numpy as np
import pytest

from tsvpov.shade.fibre import (EUMELANIN, FibreConstants, absorption, fibre, forward_loss, fresnel, lobes,
                                longitudinal, melanin_color, scattering, strand_variation)
from tsvpov.shade.lights import Light
from tsvpov.shade.shadowmap import LightPaths

F = FibreConstants()
FLAT = replace(F, shift_spread=0.0, roughness_spread=0.0, strength_spread=0.0)  # every strand alike
T = np.array([0.0, 1.0, 0.0])  # the fibre along +y, root to tip; its normal plane is x-z
WHITE = (1.0, 1.0, 1.0)
BROWN = absorption([0.28, 0.17, 0.075])  # scenes/long.toml's colour


def sphere(n=100):
    """Directions over the whole sphere and their solid angles (midpoint rule in θ, φ)."""
    theta = (np.arange(n) + 0.5) / n * math.pi - math.pi / 2
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * math.pi - math.pi
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    w = np.stack([np.cos(th) * np.cos(ph), np.sin(th), np.cos(th) * np.sin(ph)], axis=-1)
    return w, np.cos(th) * (math.pi / n) * (math.pi / n)


def direction(theta, phi=0.0):
    """The unit direction ``theta`` out of the normal plane (towards the tip for θ > 0),
    ``phi`` about the fibre from +x."""
    return np.array([math.cos(theta) * math.cos(phi), math.sin(theta), math.cos(theta) * math.sin(phi)])


def mean_attenuations(theta_i, sigma, eta=F.ior, nodes=4000):
    """``⟨A_p⟩`` over the fibre's width, written again from the formulas with scalar maths:
    the light that enters at offset ``h``, its Fresnel reflectance and its path inside."""
    out = np.zeros((4, 3))
    sin_i, cos_i = math.sin(theta_i), math.cos(theta_i)
    eta_p = math.sqrt(eta * eta - sin_i * sin_i) / cos_i
    cos_t = math.sqrt(1 - (sin_i / eta) ** 2)
    for h in (np.arange(nodes) + 0.5) / nodes * 2 - 1:  # midpoints over [−1, 1]
        f = float(fresnel(cos_i * math.cos(math.asin(h)), eta))
        tr = np.exp(-np.asarray(sigma) * 2 * math.cos(math.asin(h / eta_p)) / cos_t)
        a = [np.full(3, f), (1 - f) ** 2 * tr, (1 - f) ** 2 * f * tr ** 2, (1 - f) ** 2 * f * f * tr ** 3 / (1 - f * tr)]
        out += np.array(a) / nodes
    return out


@pytest.mark.parametrize("theta_i", [0.0, 40.0, 75.0])
@pytest.mark.parametrize("constants", [F, FibreConstants(roughness=20.0, azimuthal=0.7, shift=2.0)],
                         ids=["default", "rough"])
def test_each_lobe_returns_its_attenuation_over_all_directions_out(theta_i, constants):
    wo, d_omega = sphere()
    shape = wo.shape
    t, wi = np.broadcast_to(T, shape), np.broadcast_to(direction(math.radians(theta_i)), shape)
    for sigma in (np.zeros(3), BROWN):
        returned = [np.einsum("ijc,ij->c", lobe, d_omega)
                    for lobe in scattering(t, wi, wo, np.broadcast_to(sigma, shape), constants, nodes=48)]
        want = mean_attenuations(math.radians(theta_i), sigma, constants.ior)
        np.testing.assert_allclose(returned, want, atol=2e-3)
        if not sigma.any():  # nothing absorbed: all the light comes back out, and no more
            np.testing.assert_allclose(np.sum(returned, axis=0), 1.0, atol=2e-3)


def test_the_longitudinal_lobe_is_normalised_in_the_eye_angle():
    theta = (np.arange(20000) + 0.5) / 20000 * math.pi - math.pi / 2
    for v in (0.005, 0.08, 0.3, 2.0):
        for a in (0.0, 0.5, 1.4):
            m = longitudinal(math.sin(a), math.cos(a), np.sin(theta), np.cos(theta), v)
            assert float(np.sum(m * np.cos(theta)) * math.pi / 20000) == pytest.approx(1.0, abs=1e-4)


@pytest.mark.parametrize("color, within", [((0.28, 0.17, 0.075), 0.02), ((0.7, 0.55, 0.35), 0.02),
                                           ((0.02, 0.015, 0.012), 0.06)], ids=["brown", "blonde", "black"])
def test_the_renderers_tables_agree_with_the_quadrature(color, within):
    # within 2% of each lobe's peak; for black hair, whose TT and TRT are a thousandth of its
    # R, the absorption taken to first order errs most: 6%
    rng = np.random.default_rng(5)
    wi, wo = rng.normal(size=(2, 4000, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    t = np.broadcast_to(T, wi.shape)
    sigma = np.broadcast_to(absorption(color), wi.shape)
    exact = scattering(t, wi, wo, sigma, F)
    fast = lobes(t, wi, wo, sigma, F)
    for e, f in zip(exact, fast):
        assert np.abs(f - e).max() <= within * e.max() + 1e-6
    # and in single precision, as the renderer runs them
    single = lobes(t.astype(np.float32), wi.astype(np.float32), wo.astype(np.float32), sigma.astype(np.float32), F)
    for e, f in zip(exact, single):
        assert f.dtype == np.float32 and np.abs(f - e).max() <= within * e.max() + 1e-5


def test_primary_reflection_is_towards_the_root_and_untinted():
    # light at θi = 0 across the fibre, the eye swept in θo on the same side: R peaks where
    # θh = (θi + θo)/2 = −α, towards the root
    theta_o = np.radians(np.linspace(-40, 40, 801))
    wo = np.array([direction(a) for a in theta_o])
    shape = wo.shape
    r = lobes(np.broadcast_to(T, shape), np.broadcast_to(direction(0.0), shape), wo,
              np.broadcast_to(BROWN, shape), F)[0]
    assert np.degrees(theta_o[np.argmax(r[:, 0])]) / 2 == pytest.approx(-F.shift, abs=0.3)
    np.testing.assert_allclose(r[:, 0], r[:, 2])  # reflected at the surface: no colour of the hair


def test_transmission_is_behind_the_fibre_and_tinted_by_one_pass():
    phi = np.radians(np.linspace(0, 180, 361))
    wo = np.array([direction(0.0, p) for p in phi])
    shape = wo.shape
    args = np.broadcast_to(T, shape), np.broadcast_to(direction(0.0), shape), wo
    tt = lobes(*args, np.broadcast_to(BROWN, shape), F)[1]
    assert np.degrees(phi[np.argmax(tt[:, 0])]) == pytest.approx(180.0, abs=1.0)
    clear = lobes(*args, np.zeros(shape), F)[1]
    tint = tt[-1] / clear[-1]
    assert np.all(np.diff(tint) < 0)  # blue absorbed most
    path = -np.log(tint) / BROWN  # straight through: one chord, a little under two radii
    np.testing.assert_allclose(path, path[0], rtol=1e-3)
    assert 1.8 < path[0] < 2.0


def test_secondary_reflection_is_towards_the_tip_and_more_tinted():
    theta_o = np.radians(np.linspace(-60, 60, 1201))
    wo = np.array([direction(a) for a in theta_o])
    shape = wo.shape
    r, tt, trt, _ = lobes(np.broadcast_to(T, shape), np.broadcast_to(direction(0.0), shape), wo,
                          np.broadcast_to(BROWN, shape), F)
    assert np.degrees(theta_o[np.argmax(trt[:, 0])]) / 2 > F.shift
    peak = np.argmax(trt[:, 0])
    straight = lobes(T, direction(0.0), direction(0.0, math.pi), BROWN, F)[1]
    assert trt[peak, 2] / trt[peak, 0] < straight[2] / straight[0]  # two passes through brown hair, not one


def test_melanin_gives_blonde_to_black_and_absorption_inverts_the_colour():
    blonde, brown, black = (melanin_color(m) for m in (0.3, 1.3, 8.0))
    assert np.all(blonde > brown) and np.all(brown > black)
    assert black.max() < 1e-3
    np.testing.assert_allclose(absorption(brown), 1.3 * EUMELANIN, rtol=1e-9)


def strand():
    y = np.linspace(-0.1, 0.1, 5)
    return np.stack([np.zeros(5), y, np.zeros(5)], axis=-1)[None]


def open_air(samples=5, lights=1, crossings=0.0, head=1.0):
    """Light paths with ``crossings`` hairs and ``head`` of the light on the way."""
    shape = (1, samples, lights)
    return LightPaths(np.full(shape, crossings, dtype=np.float32), np.full(shape, head, dtype=np.float32))


def test_fibre_shading_is_the_lobes_times_pi_and_the_light():
    base = np.array([[0.28, 0.17, 0.075]])
    light, eye = (1e6, 0.0, 0.0), (0.0, 0.0, 1e6)  # across the fibre, the eye at 90° about it
    got = fibre(strand(), base, np.ones((1, 5)), eye=eye, lights=[Light(light, (0.5, 0.5, 0.5))],
                constants=replace(FLAT, ambient=0.0, diffuse=0.0), paths=open_air())
    wi = np.broadcast_to(direction(0.0), (5, 3))
    wo = np.broadcast_to(direction(0.0, math.pi / 2), (5, 3))
    want = sum(lobes(np.broadcast_to(T, (5, 3)), wi, wo, np.broadcast_to(absorption(base), (5, 3)), F))
    np.testing.assert_allclose(got[0], math.pi * 0.5 * want, rtol=1e-4)


def test_light_through_hair_is_dimmed_by_what_each_hair_stops_and_reddened():
    base = np.array([[0.28, 0.17, 0.075]])
    kwargs = dict(eye=(0.0, 0.0, 1e6), lights=[Light((1e6, 0.0, 0.0), WHITE)], constants=replace(FLAT, ambient=0.0))
    clear = fibre(strand(), base, np.ones((1, 5)), paths=open_air(), **kwargs)[0, 2]
    deep = fibre(strand(), base, np.ones((1, 5)), paths=open_air(crossings=4.0), **kwargs)[0, 2]
    loss = forward_loss(absorption(base[0]), F)
    assert np.all(deep < clear)
    assert np.all(np.diff(deep / clear) < 0)  # blue lost fastest: the light inside hair is warm
    # the light scattered once goes as each hair's loss; what scatters on among many as half of it
    assert np.all(deep / clear >= np.exp(-4.0 * loss) - 1e-6) and np.all(deep / clear <= np.exp(-2.0 * loss))
    hidden = fibre(strand(), base, np.ones((1, 5)), paths=open_air(head=0.0), **kwargs)
    np.testing.assert_allclose(hidden, 0.0)  # behind the head, no ambient: black


def test_fibre_shading_without_light_paths_is_multiplied_by_the_shadow():
    base, light = np.full((1, 3), 0.3), [Light((0.0, 0.0, 10.0), WHITE)]
    lit = fibre(strand(), base, np.ones((1, 5)), eye=(0.0, 0.0, 10.0), lights=light, constants=F)
    dim = fibre(strand(), base, np.full((1, 5), 0.5), eye=(0.0, 0.0, 10.0), lights=light, constants=F)
    np.testing.assert_allclose(dim, 0.5 * lit, rtol=1e-6)


def test_strands_vary_in_light_by_lock_and_by_their_own_seeded_draw():
    rng = np.random.default_rng(0)
    roots = rng.uniform(-1.0, 1.0, size=(4000, 3))
    a, b = strand_variation(roots, 7, 0.1), strand_variation(roots, 7, 0.1)
    assert np.array_equal(a, b) and not np.array_equal(a, strand_variation(roots, 8, 0.1))
    np.testing.assert_allclose(a.std(axis=0), 1.0, atol=0.1)
    # pairs of strands rooted a hair's breadth apart share their lock's half; far apart, nothing
    for offset, low, high in ((0.002, 0.4, 0.6), (3.0, -0.2, 0.2)):
        pairs = strand_variation(np.stack([roots, roots + offset], axis=1).reshape(-1, 3), 7, 0.1)
        for c in range(3):
            assert low < np.corrcoef(pairs[0::2, c], pairs[1::2, c])[0, 1] < high, (offset, c)
