"""The smooth mesh (``smooth = true``, issue 23): the surface a mesh stands for.

On a tessellated sphere, the smooth surface lies on the sphere to a small share of
the facets' depth, its point and normal move without the kink the facets' closest
point has at every edge (the projected reference of a circle path), a point placed
``dd`` below it along its normal has penetration ``dd`` with the same normal, and
the faceted mesh (``smooth = false``) keeps the exact distances to the facets.
"""

from __future__ import annotations

import numpy as np
import pytest

from ttcaf_pin.surfaces import Mesh, Sphere

R = 0.15


def _ico(subdivisions=3, smooth=True):
    import trimesh

    tm = trimesh.creation.icosphere(subdivisions=subdivisions, radius=R)
    return Mesh(vertices=tm.vertices, faces=tm.faces, smooth=smooth)


def _circle(r=0.04, height=0.0, n=2000):
    """A circle in the tangent plane at the top (``height`` above it), dt = 1 ms."""
    s = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.column_stack([r * np.cos(s), r * np.sin(s), np.full(n, R + height)])


def _reference(surf, P, dd=4e-3):
    """The projected reference of Surface.local: closest point minus ``dd`` along the normal."""
    out = []
    for p in P:
        d, *n = surf.local(*p)
        n = np.array(n)
        out.append(p + d * n - dd * n)
    return np.array(out)


def _acc(Y):
    return np.linalg.norm(np.diff(Y, 2, axis=0), axis=1)


def test_smooth_mesh_lies_on_the_sphere_it_tessellates():
    m, flat = _ico(), _ico(smooth=False)
    P = _circle() + np.random.default_rng(1).normal(0.0, 3e-3, (2000, 3))
    C, F = m.closest_points(P), flat.closest_points(P)
    err, err_flat = (np.abs(np.linalg.norm(X, axis=1) - R).max() for X in (C, F))
    # measured: 20 um smooth, 0.65 mm faceted (1280 facets, R = 0.15 m, points up to
    # ~1 cm off the surface)
    assert err_flat > 3e-4
    assert err < 0.05 * err_flat, (err, err_flat)
    # the normal is the sphere's within 5.2 mrad (the facets' angles: ~0.14 rad)
    N = m.normals(P)
    cos = np.einsum("ij,ij->i", N, C / np.linalg.norm(C, axis=1)[:, None])
    assert np.arccos(np.clip(cos, -1, 1)).max() < 1e-2


def test_smooth_mesh_reference_has_no_kink_at_the_edges():
    """The facets' closest point: the reference's second difference spikes where the
    path crosses an edge (measured 1.9e-4 m per ms^2 on 1280 facets, 510x the
    analytic sphere's 3.7e-7; what the flat closest point gave ``smooth`` before);
    the smooth surface's 8.0e-7 (2.2x)."""
    P = _circle(height=1e-3)
    a_sphere = _acc(_reference(Sphere((0.0, 0.0, 0.0), R), P)).max()
    a_flat = _acc(_reference(_ico(smooth=False), P)).max()
    a_smooth = _acc(_reference(_ico(), P)).max()
    assert a_flat > 100 * a_sphere
    assert a_smooth < 3.0 * a_sphere, (a_smooth, a_sphere)


def test_smooth_mesh_penetration_below_its_surface_point():
    m = _ico(subdivisions=2)
    rng = np.random.default_rng(3)
    for p in rng.normal(0.0, 1.0, (200, 3)):
        p = p / np.linalg.norm(p) * R * rng.uniform(0.95, 1.1)
        delta, n, c = m.smooth_local(p)
        np.testing.assert_allclose(p + delta * n, c, atol=1e-15)
        for dd in (-3e-3, 0.0, 5e-3):
            d2, n2, c2 = m.smooth_local(c - dd * n)
            assert d2 == pytest.approx(dd, abs=1e-13)
            np.testing.assert_allclose(n2, n, atol=1e-11)
            np.testing.assert_allclose(c2, c, atol=1e-13)


def test_smooth_mesh_is_continuous_on_a_box_without_creases():
    """``crease_angle = 180`` (every edge smooth): the normal lines fan out around a
    box's edges (angle-weighted vertex normals), the surface stays continuous along a
    path over an edge and a corner, inside and outside (a rounded blob)."""
    import trimesh

    tm = trimesh.creation.box([0.2, 0.1, 0.05])
    m = Mesh(vertices=tm.vertices, faces=tm.faces, smooth=True, crease_angle=180.0)
    s = np.linspace(0.0, 1.0, 4001)
    for h in (-3e-3, 0.0, 2e-3, 2e-2):
        P = np.column_stack([-0.12 + 0.24 * s, 0.06 * s - 0.01, np.full_like(s, 0.025 + h)])
        P[:, 2] -= 0.03 * s
        out = [m.smooth_local(p) for p in P]
        D = np.array([d for d, _, _ in out])
        N = np.array([n for _, n, _ in out])
        assert np.abs(np.diff(D)).max() < 1e-3
        assert np.einsum("ij,ij->i", N[1:], N[:-1]).min() > np.cos(np.radians(5.0))
        assert np.allclose(np.linalg.norm(N, axis=1), 1.0)


def test_smooth_box_keeps_its_flat_faces_and_edges():
    """A box's edges are creases (90 degrees > ``crease_angle``): each face keeps its
    own normal up to its edges, so the smooth surface is the box itself (it bulged
    25 mm above the top face's middle when the corner normals, tilted 55 degrees,
    were interpolated over it), and beside an edge the distance is the edge's."""
    import trimesh

    tm = trimesh.creation.box([0.2, 0.1, 0.05])
    m = Mesh(vertices=tm.vertices, faces=tm.faces, smooth=True)
    flat = Mesh(vertices=tm.vertices, faces=tm.faces)
    rng = np.random.default_rng(4)
    P = rng.uniform([-0.13, -0.08, -0.05], [0.13, 0.08, 0.05], (500, 3))
    for p in P:
        d, n, c = m.smooth_local(p)
        d_f, *n_f = flat.local(*p)
        assert d == pytest.approx(d_f, abs=1e-15)
        np.testing.assert_allclose(n, n_f, atol=1e-12)
    # over the top face and past its edge, above it (the normal turns around the edge)
    s = np.linspace(0.0, 1.0, 2001)
    for h in (2e-3, 2e-2):
        P = np.column_stack([np.zeros_like(s), -0.02 + 0.1 * s, np.full_like(s, 0.025 + h)])
        out = [m.smooth_local(p) for p in P]
        D = np.array([d for d, _, _ in out])
        N = np.array([n for _, n, _ in out])
        assert np.abs(np.diff(D)).max() < 1e-4
        assert np.einsum("ij,ij->i", N[1:], N[:-1]).min() > np.cos(np.radians(5.0))


def test_smooth_cylinder_mesh_is_the_cylinder():
    """``trimesh.creation.cylinder``: long thin side facets from rim to rim, sharp
    rims. The side is the cylinder to a small share of the facets' depth (it bulged
    by 45 mm when the rims' 45-degree vertex normals were interpolated along it)."""
    import trimesh

    r, H = 0.15, 0.4
    tm = trimesh.creation.cylinder(radius=r, height=H)  # axis z, 32 sections
    m = Mesh(vertices=tm.vertices, faces=tm.faces, smooth=True)
    rng = np.random.default_rng(6)
    phi, zz = rng.uniform(0, 2 * np.pi, 300), rng.uniform(-0.15, 0.15, 300)
    rr = r + rng.uniform(-5e-3, 1e-2, 300)
    P = np.column_stack([rr * np.cos(phi), rr * np.sin(phi), zz])
    err = max(abs(m.smooth_local(p)[0] - (r - np.hypot(p[0], p[1]))) for p in P)
    sagitta = r * (1.0 - np.cos(np.pi / 32))  # the facets' depth: 0.72 mm
    assert err < 0.05 * sagitta, (err, sagitta)  # measured 7 um


def test_smooth_wavy_plate_is_continuous_and_follows_its_height_map():
    """A concave part (the polishing part of ``surface_cases.wavy_plate``: 2 mm waves
    5 cm long, valleys of 32 mm radius, a 2 mm grid): along a circle from 5 mm inside
    to 1 cm outside, Newton's method always finds the point's normal line (no
    fallback), the depth and normal move continuously, and the smooth surface lies on
    the height map to a small share of the facets' depth."""
    from surface_cases import wavy_plate

    z, t = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    tm = wavy_plate(np.zeros(3), z, t, 0.05)
    m = Mesh(vertices=tm.vertices, faces=tm.faces, smooth=True)
    flat = Mesh(vertices=tm.vertices, faces=tm.faces)
    calls = {"fail": 0}
    newton = m._newton

    def counted(*a):
        r = newton(*a)
        calls["fail"] += r is None
        return r

    m._newton = counted
    k = 2 * np.pi / 0.05
    s = np.linspace(0.0, 2 * np.pi, 1500, endpoint=False)
    C = np.column_stack([0.03 * np.cos(s), 0.03 * np.sin(s), np.zeros_like(s)])
    for h in (-5e-3, 0.0, 1e-2):
        out = [m.smooth_local(p) for p in C + [0.0, 0.0, h]]
        D = np.array([d for d, _, _ in out])
        N = np.array([n for _, n, _ in out])
        X = np.array([c for _, _, c in out])
        step = 0.03 * (s[1] - s[0])  # 0.13 mm; the surface's slope is at most 0.25
        assert np.abs(np.diff(D)).max() < 0.3 * step
        assert np.einsum("ij,ij->i", N[1:], N[:-1]).min() > np.cos(3 * 32.0 * step)
        err = np.abs(X[:, 2] - 2e-3 * np.sin(k * X[:, 0]) * np.sin(k * X[:, 1])).max()
        Xf = flat.closest_points(C + [0.0, 0.0, h])
        err_f = np.abs(Xf[:, 2] - 2e-3 * np.sin(k * Xf[:, 0]) * np.sin(k * Xf[:, 1])).max()
        assert err < 0.3 * err_f, (h, err, err_f)
    assert calls["fail"] == 0


def test_faceted_mesh_keeps_the_facet_distances():
    m = _ico(smooth=False)
    P = _circle(height=2e-3)
    X = m.closest_points(P)
    # on a facet: within rounding of the facets' planes, inside the sphere
    assert np.all(np.linalg.norm(X, axis=1) <= R + 1e-12)
    assert np.abs(np.linalg.norm(X, axis=1) - R).max() > 3e-4
