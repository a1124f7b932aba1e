"""Spheres covering an arm's links: they contain the hull, a few per link."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

from bt_envtool.skills.manipulation.arm_spheres import arm_sphere_model, fit_hull_spheres
from tests.skills.manipulation.planar_arms import LEFT


def test_fitted_spheres_cover_every_point_of_the_hull():
    rng = np.random.default_rng(0)
    vertices = rng.normal(size=(40, 3)) * (0.3, 0.06, 0.04)  # an elongated blob
    centers, radii = fit_hull_spheres(vertices)
    assert 1 <= len(radii) <= 4
    hull = vertices[ConvexHull(vertices).vertices]
    weights = rng.dirichlet(np.full(len(hull), 0.3), size=5000)  # points inside the hull
    points = np.vstack([weights @ hull, hull])
    dist = np.linalg.norm(points[:, None, :] - centers[None, :, :], axis=-1)
    assert np.all(np.any(dist <= radii[None, :] + 1e-9, axis=1))


def test_sphere_model_has_a_few_spheres_per_link(kin):
    model = arm_sphere_model(kin, LEFT)
    assert model.link_names == ("l_link0", "l_link1", "l_link2")
    counts = np.bincount(model.link_index)
    assert np.all((counts >= 1) & (counts <= 4))
