import numpy as np
import pytest

from tsvpov.model.particles import initial_strands
from tsvpov.model.reconstruct import along_strands, reconstruct, sample_t, strand_samples
from tsvpov.model.shell import Shell


def wavy(n=30, M=8, seed=0):
    stu = initial_strands(n, M, rng=np.random.default_rng(seed))
    stu[..., 0] = np.clip(stu[..., 0] + 0.05 * np.sin(7 * stu[..., 1]), 0, 1)
    return stu


@pytest.mark.parametrize("spp", [1, 2, 5])
def test_strands_pass_through_every_particle(spp, curved_patch):
    stu = wavy()
    shell = Shell(curved_patch, 0.2)
    t, samples = strand_samples(stu, spp)
    assert t.size == (stu.shape[1] - 1) * spp + 1
    np.testing.assert_allclose(samples[:, ::spp], stu, atol=1e-12)
    t, points = reconstruct(stu, shell, spp)
    np.testing.assert_allclose(points[:, ::spp], shell.to_world(stu[..., 0], stu[0, :, 1], stu[..., 2]),
                               atol=1e-12)


def test_samples_are_finer_and_smooth():
    stu = wavy(M=10)
    t, samples = strand_samples(stu, 4)
    np.testing.assert_allclose(np.diff(t), np.diff(t)[0])  # evenly spaced: knots are
    # a cubic through smooth data: second differences are small, no corners
    second = np.abs(np.diff(samples[..., 0], 2, axis=1)).max()
    assert second < 0.01
    assert np.all((samples >= 0) & (samples <= 1))


def test_sample_t_runs_from_first_to_last_particle():
    knots = np.array([0.1, 0.3, 0.9])
    np.testing.assert_allclose(sample_t(knots, 2), [0.1, 0.2, 0.3, 0.6, 0.9])


def test_shadow_is_carried_linearly():
    knots = np.array([0.0, 0.5, 1.0])
    values = np.array([[1.0, 0.5, 0.0]])
    np.testing.assert_allclose(along_strands(values, knots, np.array([0.25, 0.5, 0.75])), [[0.75, 0.5, 0.25]])


def test_strands_must_share_their_t_values():
    stu = wavy()
    stu[0, 3, 1] += 0.01
    with pytest.raises(ValueError, match="share"):
        strand_samples(stu, 2)
