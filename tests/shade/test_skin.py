"""The hair's shadow on the skin: sampling the head, the share of its light the hair leaves,
and the grid POV-Ray reads it from."""

import numpy as np
import pytest

from tsvpov.geometry.head import Mesh, default_head, vertex_normals
from tsvpov.shade.lights import Light
from tsvpov.shade.shadowmap import light_paths
from tsvpov.shade.skin import SKIN_AMBIENT, SKIN_DIFFUSE, SkinGrid, skin_grid, skin_shadow, surface_samples


def one_triangle():
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.5, 0.0]])
    f = np.array([[0, 1, 2]])
    return Mesh(v, vertex_normals(v, f), f)


def test_surface_samples_cover_a_triangle_no_farther_apart_than_asked():
    mesh = one_triangle()
    points, normals = surface_samples(mesh, np.array([0]), 0.05)
    assert np.all(points[:, 0] >= -1e-12) and np.all(points[:, 1] >= -1e-12)
    assert np.all(points[:, 0] + 2 * points[:, 1] <= 1 + 1e-9)  # inside the triangle
    for corner in mesh.vertices:
        assert np.min(np.linalg.norm(points - corner, axis=1)) < 1e-12
    # every point of the triangle is within the spacing of a sample
    rng = np.random.default_rng(1)
    u, v = rng.random((2, 2000))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    probe = np.stack([u, 0.5 * v, np.zeros_like(u)], axis=1)
    nearest = np.min(np.linalg.norm(probe[:, None] - points[None], axis=2), axis=1)
    assert nearest.max() <= 0.05
    assert np.allclose(normals, [0.0, 0.0, 1.0])


def grid_of(points, normals, cell=0.1):
    lo = points.min(axis=0) - cell
    shape = tuple(int(s) for s in np.ceil((points.max(axis=0) - points.min(axis=0)) / cell) + 3)
    return SkinGrid(lo, cell, shape, points, normals)


def test_the_share_left_is_the_diffuse_light_through_the_hair_over_the_light_without_it():
    points = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]])
    normals = np.tile([0.0, 1.0, 0.0], (3, 1))
    grid = grid_of(points, normals)
    lights = [Light((0.0, 10.0, 0.0), (1.0, 1.0, 1.0)), Light((10.0, 0.0, 0.0), (0.5, 0.5, 0.5))]
    crossings = np.array([[4.0, 0.0], [0.0, 0.0], [4.0, 4.0]])
    head = np.ones((3, 2))
    loss = np.array([0.1, 0.2, 0.4])
    shadow = skin_shadow(grid, crossings, head, lights, loss)
    # the second light lies along the surface: only the first one's light counts
    def expected(cos):
        return (SKIN_AMBIENT + SKIN_DIFFUSE * cos * np.exp(-4.0 * loss)) / (SKIN_AMBIENT + SKIN_DIFFUSE * cos)
    assert shadow is not None
    g = (points - shadow.lo) / shadow.cell
    node = np.rint(g).astype(int)
    assert np.allclose(g, node)  # the samples sit on nodes: each node holds its own sample's share
    assert np.allclose(shadow.share[tuple(node[0])], expected(1.0), rtol=1e-5)
    assert np.allclose(shadow.share[tuple(node[1])], 1.0)
    # the second light grazes the third sample and adds nothing: only the first one's counts
    assert np.allclose(shadow.share[tuple(node[2])], expected(10.0 / np.hypot(1.0, 10.0)), rtol=1e-5)
    # blue is stopped most by a hair: the shadow is warm
    assert shadow.share[tuple(node[0])][0] > shadow.share[tuple(node[0])][2]
    # the grid is cut down to the shadowed nodes and one round them
    assert shadow.share.shape[:3] == (11 + 2, 1 + 2, 1 + 2)


def test_light_the_head_hides_does_not_count_towards_the_share():
    points = np.zeros((1, 3))
    grid = grid_of(points, np.array([[0.0, 1.0, 0.0]]))
    lights = [Light((0.0, 10.0, 0.0), (1.0, 1.0, 1.0))]
    # in the head's own shadow only the ambient light is left, and the hair keeps it all
    assert skin_shadow(grid, np.array([[5.0]]), np.array([[0.0]]), lights, np.full(3, 0.5)) is None


def test_a_constant_share_spreads_to_the_same_share_at_every_node_a_sample_reaches_and_one_at_the_faces():
    rng = np.random.default_rng(2)
    points = rng.random((500, 3))
    lights = [Light((0.0, 0.0, 10.0), (1.0, 1.0, 1.0))]
    normals = (lights[0].position - points) / np.linalg.norm(lights[0].position - points, axis=1)[:, None]
    grid = grid_of(points, normals, cell=0.2)
    shadow = skin_shadow(grid, np.full((500, 1), 2.0), np.ones((500, 1)), lights, np.full(3, 0.5))
    expected = (SKIN_AMBIENT + SKIN_DIFFUSE * np.exp(-1.0)) / (SKIN_AMBIENT + SKIN_DIFFUSE)
    assert shadow is not None
    reached = np.any(shadow.share < 1.0, axis=-1)
    assert np.allclose(shadow.share[reached], expected, rtol=1e-5)
    g = (points - shadow.lo) / shadow.cell
    first = np.floor(g).astype(int)
    for corner in np.ndindex(2, 2, 2):  # every node around every sample holds it
        assert reached[tuple((first + corner).T)].all()
    for axis in range(3):  # POV-Ray wraps from the last node to the first: both stay at 1
        assert np.allclose(np.take(shadow.share, [0, -1], axis=axis), 1.0)


def test_the_grid_covers_the_skin_the_hair_can_shadow_and_nothing_else():
    head = default_head()
    # a lock above the crown
    hair = np.stack(np.meshgrid(np.linspace(-0.3, 0.3, 7), [1.2], np.linspace(-0.3, 0.3, 7), indexing="ij"),
                    axis=-1).reshape(-1, 1, 3) + np.array([[[0.0, 0.0, 0.0], [0.0, 0.1, 0.0]]])
    grid = skin_grid(head, hair)
    assert grid is not None
    extent = 0.6
    assert np.all(grid.points.min(axis=0) >= np.array([-0.3, 0.0, -0.3]) - 0.5 * extent - 0.2)
    assert np.all(grid.points[:, 1] > 0.4)  # the neck and shoulders are beyond its reach
    g = (grid.points - grid.lo) / grid.cell  # no sample reaches a node on the grid's faces
    assert np.all(g >= 1.0) and np.all(g < np.asarray(grid.shape) - 2)
    assert skin_grid(head, np.zeros((0, 2, 3))) is None
    assert skin_grid(head, hair + [0.0, 10.0, 0.0]) is None  # far above the head


def test_skin_under_a_layer_of_hair_reads_the_hairs_crossed_and_beside_it_none():
    # a layer of straight strands 0.002 apart, lying flat just above a floor at y = 0, lit
    # from straight above
    x = np.linspace(-0.5, 0.5, 501)
    strands = np.stack([np.repeat(x[:, None], 51, axis=1), np.full((501, 51), 0.02),
                        np.tile(np.linspace(-0.25, 0.25, 51), (501, 1))], axis=-1)
    radius = np.full(51, 0.0004)
    lights = [Light((0.0, 20.0, 0.0), (1.0, 1.0, 1.0))]
    # on the floor under the layer, over a few strands' spacing; beside it; off the light's map
    u, w = np.meshgrid(np.linspace(-0.01, 0.01, 41), np.linspace(0.09, 0.11, 21))
    under = np.stack([u.ravel(), np.zeros(u.size), w.ravel()], axis=1)
    probes = np.concatenate([under, [[0.9, 0.0, 0.0], [5.0, 0.0, 0.0]]])
    paths = light_paths(strands, radius, lights, probes=probes)
    assert paths.probes is not None
    crossed = paths.probes.crossings[:, 0, 0]
    expected = 2 * 0.0004 / 0.002  # hairs crossed straight down: a strand's width over their spacing
    assert crossed[:-2].mean() == pytest.approx(expected, rel=0.05)
    assert crossed[-2] == 0.0 and crossed[-1] == 0.0
    # the strand samples themselves, inside the layer, see none of it
    assert np.median(paths.crossings[..., 0]) < 0.1 * expected


def test_the_skin_counts_only_the_hair_in_front_of_the_head():
    head = default_head()
    # half a ring of strands round the back of the head, behind it as the light sees it
    angle = np.linspace(np.pi, 2.0 * np.pi, 2000)
    ring = np.stack([1.02 * np.cos(angle), np.zeros_like(angle), 1.08 * np.sin(angle)], axis=1)
    strands = ring[:, None, :] + np.linspace([0.0, -0.1, 0.0], [0.0, 0.1, 0.0], 5)[None]
    lights = [Light((0.0, 0.0, 20.0), (1.0, 1.0, 1.0))]
    lit = np.array([[0.0, 0.0, 0.96], [0.3, 0.0, 0.9]])  # skin facing the light, no hair in front
    paths = light_paths(strands, np.full(5, 0.01), lights, head=head, probes=lit)
    assert paths.probes is not None
    assert np.all(paths.probes.crossings[..., 0] == 0.0)  # the ring behind the head does not count
    assert np.all(paths.probes.head[..., 0] == 1.0)
    # the same half ring in front of the face does
    paths = light_paths(strands * [1.0, 1.0, -1.0], np.full(5, 0.01), lights, head=head, probes=lit)
    assert paths.probes is not None
    assert np.all(paths.probes.crossings[..., 0] > 0.0)
