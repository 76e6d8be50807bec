"""Mass properties of a closed mesh (part.mass_from_mesh, numpy, no trimesh import)."""

from __future__ import annotations

import numpy as np
import pytest

from gripselect.part import mass_from_mesh


def test_box_has_the_textbook_values():
    import trimesh

    m = trimesh.creation.box((10.0, 20.0, 30.0))
    mp = mass_from_mesh(m.vertices, m.faces)
    assert mp.volume == pytest.approx(6000.0, rel=1e-12)
    assert np.allclose(mp.centroid, 0.0, atol=1e-12)
    # a solid box: I_xx = V (b² + c²) / 12, products zero
    assert np.allclose(mp.inertia, np.diag([6000 * (400 + 900) / 12, 6000 * (100 + 900) / 12, 6000 * (100 + 400) / 12]),
                       rtol=1e-12, atol=1e-6)


@pytest.mark.parametrize("make", [lambda t: t.creation.icosphere(3, 7.0), lambda t: t.creation.annulus(3, 10, 20),
                                  lambda t: t.creation.cylinder(4, 25)])
def test_agrees_with_trimesh_in_any_pose(make):
    import trimesh

    m = make(trimesh)
    rng = np.random.default_rng(7)
    m.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
    m.apply_translation([3.0, -50.0, 17.0])
    mp = mass_from_mesh(m.vertices, m.faces)
    assert mp.volume == pytest.approx(m.volume, rel=1e-12)
    assert np.allclose(mp.centroid, m.center_mass, atol=1e-9)
    assert np.allclose(mp.inertia, m.moment_inertia, rtol=1e-9, atol=1e-9 * np.abs(m.moment_inertia).max())


def test_an_inside_out_boundary_is_refused():
    import trimesh

    m = trimesh.creation.box((1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="no positive volume"):
        mass_from_mesh(m.vertices, m.faces[:, ::-1])
