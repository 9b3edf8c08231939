"""Prism obstacles: nearest point against a brute-force oracle (dense surface sampling) and containment."""

import numpy as np
import pytest
import shapely

from uas_controller.obstacles import Prism, load_obstacles

RNG = np.random.default_rng(7)
L_SHAPE = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 5.0], [5.0, 5.0], [5.0, 15.0], [0.0, 15.0]])


def surface_samples(prism: Prism, n: int = 60) -> np.ndarray:
    """Dense samples of the prism's side walls, roof and floor."""
    poly = shapely.Polygon(prism.footprint)
    ring = poly.exterior
    side = [(*ring.interpolate(s, normalized=True).coords[0], z)
            for s in np.linspace(0, 1, 8 * n) for z in np.linspace(prism.z_min, prism.z_max, n)]
    xs = np.linspace(*poly.bounds[0::2], n)
    ys = np.linspace(*poly.bounds[1::2], n)
    caps = [(x, y, z) for x in xs for y in ys if poly.intersects(shapely.Point(x, y))
            for z in (prism.z_min, prism.z_max)]
    return np.array(side + caps)


def test_nearest_point_matches_dense_sampling():
    prism = Prism(L_SHAPE, 0.0, 25.0)
    samples = surface_samples(prism)
    for _ in range(60):
        x = RNG.uniform([-15, -15, -10], [35, 30, 40])
        if prism.contains(x):
            continue
        d = np.linalg.norm(x - prism.nearest_point(x))
        d_ref = np.linalg.norm(samples - x, axis=1).min()
        assert d <= d_ref + 1e-9 and d >= d_ref - 0.6  # sampling resolution


def test_contains_and_nearest_inside_is_identity():
    prism = Prism(L_SHAPE, 2.0, 25.0)
    assert prism.contains(np.array([2.0, 10.0, 10.0]))
    assert not prism.contains(np.array([10.0, 10.0, 10.0]))  # in the L's notch
    assert not prism.contains(np.array([2.0, 10.0, 1.0]))    # below the floor
    x = np.array([2.0, 10.0, 10.0])
    np.testing.assert_allclose(prism.nearest_point(x), x)


@pytest.mark.parametrize(("footprint", "z_max", "field"), [
    ([[0, 0], [1, 0]], 5.0, "footprint"),
    ([[0, 0], [1, 1], [1, 0], [0, 1]], 5.0, "footprint"),  # bow tie: self-intersecting
    ([[0, 0], [1, 0], [0, 1]], -1.0, "z_max"),
])
def test_invalid_prisms_name_the_field(footprint, z_max, field):
    with pytest.raises(ValueError, match=rf"obstacle\.x\.{field}"):
        Prism(np.array(footprint, dtype=float), 0.0, z_max, name="x")


def test_load_obstacles_from_yaml_shape():
    (tower,) = load_obstacles([{"name": "tower", "footprint": [[0, 0], [4, 0], [4, 4], [0, 4]], "z_max": 30}])
    assert tower.name == "tower" and tower.z_min == 0.0 and tower.contains(np.array([2.0, 2.0, 29.0]))
