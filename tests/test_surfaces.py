"""The surface family: closed forms, finite differences of the distance, trimesh's queries."""

import numpy as np
import pytest

from ttcaf_pin.contact import Plane, Spring
from ttcaf_pin.exceptions import ConfigurationError
from ttcaf_pin.surfaces import SURFACES, Cylinder, Mesh, Sphere, make_surface

rng = np.random.default_rng(3)


def _fd_normal(s, p, h=1e-6):
    """Gradient of the signed distance by central differences."""
    g = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        g[i] = (s.signed_distance(p + e) - s.signed_distance(p - e)) / (2 * h)
    return g


def _shapes():
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=3, radius=0.12)
    return [
        Plane([0.1, 0.2, 0.3], np.array([1.0, 2.0, 2.0]) / 3.0),
        Sphere([0.4, 0.1, 0.2], 0.15),
        Cylinder([0.4, 0.0, 0.1], [1.0, 1.0, 0.0], 0.08),
        Mesh(vertices=ico.vertices, faces=ico.faces, position=[0.4, 0.0, 0.3]),
    ]


def test_registry_has_the_built_ins():
    assert {"plane", "sphere", "cylinder", "mesh"} <= set(SURFACES)
    s = make_surface("sphere", center=[0, 0, 0], radius=0.2)
    assert s == Sphere([0, 0, 0], 0.2)
    assert SURFACES["ttcaf_pin.surfaces:Cylinder"] is Cylinder


def test_sphere_and_cylinder_closed_forms():
    s = Sphere([0.4, 0.1, 0.2], 0.15)
    p = np.array([0.4, 0.1, 0.2]) + 0.2 * np.array([0.6, 0.0, 0.8])
    assert s.signed_distance(p) == pytest.approx(0.05, abs=1e-15)
    np.testing.assert_allclose(s.normal_at(p), [0.6, 0.0, 0.8], atol=1e-15)
    np.testing.assert_allclose(s.closest_point(p), [0.49, 0.1, 0.32], atol=1e-15)
    c = Cylinder([0.0, 0.0, 0.0], [0.0, 0.0, 2.0], 0.1)
    p = np.array([0.03, 0.04, 5.0])  # inside: radial 0.05
    assert c.signed_distance(p) == pytest.approx(-0.05, abs=1e-15)
    np.testing.assert_allclose(c.normal_at(p), [0.6, 0.8, 0.0], atol=1e-15)
    np.testing.assert_allclose(c.closest_point(p), [0.06, 0.08, 5.0], atol=1e-15)


@pytest.mark.parametrize("k", range(4))
def test_normal_is_the_gradient_and_vectorised_forms_agree(k):
    s = _shapes()[k]
    c = np.asarray(s.point)
    P = c + rng.normal(0.0, 0.01, (40, 3))
    d = s.signed_distances(P)
    N = s.normals(P)
    X = s.closest_points(P)
    for i, p in enumerate(P):
        delta, nx, ny, nz = s.local(*p)
        assert delta == pytest.approx(-d[i], abs=1e-14)
        np.testing.assert_allclose([nx, ny, nz], N[i], atol=1e-12)
        np.testing.assert_allclose(p + delta * N[i], X[i], atol=1e-12)
        if abs(d[i]) > 1e-4:  # away from the boundary and, for the mesh, away from edges
            g = _fd_normal(s, p)
            if k == 3 and abs(np.linalg.norm(g) - 1) > 1e-3:
                continue  # a finite difference across the medial axis of a facet edge
            np.testing.assert_allclose(g, N[i], atol=1e-5)
        # the closest point is on the surface
        assert abs(s.signed_distance(X[i])) < 1e-12


def test_mesh_matches_trimesh_queries():
    import trimesh

    base = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    for tm in (base, trimesh.creation.box([0.2, 0.1, 0.05])):
        m = Mesh(vertices=tm.vertices, faces=tm.faces)
        P = rng.uniform(-0.15, 0.15, (200, 3))
        X_ref, dist_ref, _ = trimesh.proximity.closest_point(tm, P)
        sd_ref = -trimesh.proximity.signed_distance(tm, P)  # trimesh: > 0 inside
        np.testing.assert_allclose(m.closest_points(P), X_ref, atol=1e-9)
        np.testing.assert_allclose(np.abs(m.signed_distances(P)), dist_ref, atol=1e-9)
        np.testing.assert_allclose(m.signed_distances(P), sd_ref, atol=1e-9)
    with pytest.raises(ConfigurationError, match="not closed"):
        open_part = trimesh.Trimesh(base.vertices, base.faces[:-3], process=False)
        Mesh(vertices=open_part.vertices, faces=open_part.faces)


def test_mesh_cache_is_exact_along_a_path():
    import trimesh

    tm = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    m = Mesh(vertices=tm.vertices, faces=tm.faces, cache_radius=0.003)
    ts = np.linspace(0, 1, 300)
    P = np.column_stack([0.098 * np.cos(3 * ts), 0.098 * np.sin(3 * ts), 0.01 * ts])
    fresh = Mesh(vertices=tm.vertices, faces=tm.faces, cache_radius=10.0)  # every triangle
    for p in P:
        a = m.local(*p)
        b = fresh.local(*p)
        np.testing.assert_allclose(a, b, atol=1e-13)


def test_mesh_file_errors(tmp_path):
    with pytest.raises(ConfigurationError, match="does not exist"):
        Mesh(tmp_path / "nope.stl")
    bad = tmp_path / "bad.stl"
    bad.write_text("this is not a mesh")
    with pytest.raises(ConfigurationError, match="mesh"):
        Mesh(bad)


def test_radius_must_be_positive():
    for bad in (0.0, -0.1):
        with pytest.raises(ConfigurationError, match="radius"):
            Sphere([0, 0, 0], bad)
        with pytest.raises(ConfigurationError, match="radius"):
            Cylinder([0, 0, 0], [0, 0, 1], bad)


def test_contact_force_on_a_sphere_acts_along_the_local_normal():
    s = Sphere([0.0, 0.0, 0.0], 0.2)
    law = Spring(1000.0)
    n = np.array([0.0, 0.6, 0.8])
    p = (0.2 - 0.003) * n
    f, delta, _ = law.force(s, p, np.zeros(3))
    assert delta == pytest.approx(0.003, abs=1e-15)
    np.testing.assert_allclose(f, -3.0 * n, atol=1e-12)
    # the plane's fast path is untouched and equal to the generic one
    pl = Plane([0.0, 0.0, 0.2], [0.0, 0.0, 1.0])
    f1, d1, _ = law.force(pl, np.array([0.1, 0.0, 0.199]), np.zeros(3))
    assert d1 == pytest.approx(0.001) and f1[2] == pytest.approx(-1.0)
