"""The compiled path on curved surfaces (issue 23): sphere, cylinder and mesh equal the
Python path per step to 1e-12 relative.

The plant's contact (penetration, outward normal, closest point, the force along the
normal with friction) at random states straddling each surface, the controller's step
with the local normal of a curved task, and a short closed loop sample by sample on
the cases of the generality test (which then run on the compiled path).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from surface_cases import case

from ttcaf_pin import native
from ttcaf_pin.contact import Friction, HuntCrossley, KelvinVoigt
from ttcaf_pin.controllers import make_controller
from ttcaf_pin.scenario import Scenario
from ttcaf_pin.simulation import Plant, simulate
from ttcaf_pin.surfaces import Cylinder, Mesh, Sphere

if not native.available():
    pytest.skip(
        f"compiled extension absent: {native.unavailable_reason()}", allow_module_level=True
    )

RTOL = 1e-12


def _close(a, b, what):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(float(np.linalg.norm(a)), 1e-9)
    err = float(np.linalg.norm(a - b))
    assert err <= RTOL * scale, f"{what}: |python - native| = {err:.3g}, |python| = {scale:.3g}"
    return err / scale


_BUILT: dict = {}


def _built(shape, path="circle"):
    key = (shape, path)
    if key not in _BUILT:
        _BUILT[key] = Scenario.from_dict(case("ur5", shape, path, 0.3)).build()
    return _BUILT[key]


def _surfaces(p0, n):
    """Each built-in curved shape touching ``p0`` with outward normal ``n`` there."""
    import trimesh

    R = 0.2
    c = p0 - R * n
    t = np.cross(n, [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    ico = trimesh.creation.icosphere(subdivisions=2, radius=R)  # 320 coarse facets
    V = np.asarray(ico.vertices) + c
    return [
        Sphere(c, R),
        Cylinder(c, t, R),
        Mesh(vertices=V, faces=ico.faces),
        Mesh(vertices=V, faces=ico.faces, smooth=True),
    ]


@pytest.mark.parametrize(
    "contact",
    [HuntCrossley(5e4, 0.3, 1.5, friction=0.3), KelvinVoigt(2000.0, 5.0, friction=Friction(0.2))],
    ids=["hunt-crossley", "kelvin-voigt"],
)
def test_plant_contact_matches_python_on_each_shape(contact):
    b = _built("sphere")
    robot, q0 = b["robot"], b["q0"]
    p0 = robot.frame_position(q0)
    n = -robot.frame_pose(q0).rotation[:, 2]
    rng = np.random.default_rng(5)
    for surf in _surfaces(p0, -n):
        plant = Plant(robot, surf, contact)
        ctrl = make_controller("no-force", robot, b["controller"].task, b["controller"].traj)
        ctrl.reset(0.0, q0, np.zeros(robot.nv))
        nat = native.NativeLoop(ctrl, plant, len(ctrl.traj))
        touched = 0
        for _ in range(40):
            q = robot.integrate(q0, rng.normal(0.0, 3e-3, robot.nv))
            v = rng.normal(0.0, 0.3, robot.nv)
            tau = rng.normal(0.0, 1.0, robot.nv)
            f, delta, _, _ = plant.contact_force(q, v)
            fn, dn, pn = nat.contact_force(q, v)
            what = f"{surf.name} smooth={getattr(surf, 'smooth', False)}"
            touched += delta > 0
            _close(plant.point, pn, f"contact point, {what}")
            assert abs(delta - dn) <= RTOL * 1e-2, (what, delta, dn)  # m, on a 0.2 m shape
            d_py, *n_py = surf.local(*plant.point)
            d_nat, n_nat = nat.surface_local(plant.point)
            assert abs(d_py - d_nat) <= RTOL * 1e-2
            _close(n_py, n_nat, f"outward normal, {what}")
            _close(surf.closest_point(plant.point), plant.point + d_nat * n_nat, "closest point")
            if delta > 0:
                _close(f, fn, f"contact force, {what}")
            else:
                assert not np.any(fn)
            qp, vp = plant.step(q, v, tau, 1e-3, "rk4")
            qn, vn = nat.advance(q, v, tau, 1e-3, 1, "rk4")
            _close(qp, qn, f"q after rk4, {what}")
            _close(vp, vn, f"v after rk4, {what}")
        assert 5 < touched < 35, (surf.name, touched)  # the states straddle the surface


@pytest.mark.parametrize("shape", ["icosphere", "box", "capsule", "cylinder", "wavy"])
def test_smooth_mesh_query_matches_python_per_point(shape):
    """The smooth mesh's query (Newton's method along the normal field, the walk
    across edges: 18-33 % of these points, the Phong height; the facets' answer where
    the normal line leaves across a crease: the box's and the cylinder's rims) per
    point to 1e-12, from 3 cm inside (the box's middle) to 5 cm outside; on a wavy
    plate of 2 mm facets (the Newton tolerance's rounding floor)."""
    import trimesh
    from surface_cases import wavy_plate

    if shape == "wavy":
        tm = wavy_plate(np.array([0.5, 0.1, 0.0]), np.array([0.0, 0.0, 1.0]),
                        np.array([1.0, 0.0, 0.0]), 0.05)  # fmt: skip
    elif shape == "cylinder":
        tm = trimesh.creation.cylinder(radius=0.08, height=0.2)
    elif shape == "icosphere":
        tm = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    elif shape == "box":
        tm = trimesh.creation.box([0.2, 0.1, 0.05])
    else:
        tm = trimesh.creation.capsule(height=0.1, radius=0.05)
    surf = Mesh(vertices=tm.vertices, faces=tm.faces, smooth=True)
    b = _built("sphere")
    robot = b["robot"]
    plant = Plant(robot, surf, b["contact"])
    ctrl = make_controller("no-force", robot, b["controller"].task, b["controller"].traj)
    nat = native.NativeLoop(ctrl, plant, len(ctrl.traj))
    rng = np.random.default_rng(11)
    flat = Mesh(vertices=tm.vertices, faces=tm.faces)
    P = rng.uniform(-0.15, 0.15, (400, 3)) + np.asarray(tm.bounds).mean(axis=0)
    X = flat.closest_points(P)
    U = (P - X) / np.linalg.norm(P - X, axis=1)[:, None]
    P = X + rng.uniform(-0.03, 0.05, (400, 1)) * U  # near the surface, both sides
    for p in P:
        d_py, *n_py = surf.local(*p)
        d_nat, n_nat = nat.surface_local(p)
        assert abs(d_py - d_nat) <= RTOL * 0.1, (shape, p, d_py, d_nat)
        _close(n_py, n_nat, f"smooth normal, {shape}")


@pytest.mark.parametrize("law", ["ttcaf", "ttca", "spr"])
def test_controller_step_with_the_local_normal_matches_python(law):
    """The law's rho term and the outer loop act along the local normal at t."""
    b = _built("sphere")
    robot, c0 = b["robot"], b["controller"]
    task, traj = c0.task, c0.traj
    assert task.curved
    rng = np.random.default_rng(2)
    est = "sensor" if law != "ttcaf" else "momentum"
    py, cn = (make_controller(law, robot, task, traj, estimator=est) for _ in range(2))
    for c in (py, cn):
        c.reset(0.0, traj.q[0], traj.v[0])
    nat = native.NativeLoop(cn, Plant(robot, b["plane"], b["contact"]), len(traj))
    turned = 0.0
    for k in range(0, 300, 3):
        q = robot.integrate(traj.q[k], rng.normal(0.0, 2e-3, robot.nv))
        v = traj.v[k] + rng.normal(0.0, 0.05, robot.nv)
        f = rng.normal(0.0, 2.0, 3) - 5.0 * task.normal(k * py.dt)
        _close(py.step(k * py.dt, q, v, f), nat.step(k, q, v, f), f"tau {law} {k}")
        _close(py.f_hat, nat.outputs()["f_hat"], f"f_hat {law} {k}")
        turned = max(turned, float(np.linalg.norm(py.n - task.plane.normal)))
    assert turned > 1e-3  # the local normal did turn away from the nominal one


def _profiled(shape):
    """The sphere case with a piecewise-linear force profile (a ramp, then a hold)."""
    d = case("ur5", shape, "circle", 0.3)
    f = d["task"]["force"]
    peak = float(f.get("offset", 5.0)) + float(f.get("amplitude", 0.0))
    d["task"]["force"] = {"times": [0.0, 0.15, 0.3], "values": [0.5 * peak, peak, peak]}
    return Scenario.from_dict(d).build()


@pytest.mark.parametrize("shape", ["sphere", "cylinder", "mesh", "sphere-piecewise"])
def test_closed_loop_on_a_curved_surface_matches_python_sample_by_sample(shape):
    if shape == "sphere-piecewise":
        b = _profiled("sphere")
        assert b["controller"].task.force.name == "piecewise-linear"
    else:
        b = _built(shape, "waypoints" if shape == "cylinder" else "circle")
    out = {}
    for backend in ("python", "native"):
        config = replace(b["config"], backend=backend)
        ctrl = b["controller"]
        out[backend] = simulate(b["robot"], b["plane"], b["contact"], ctrl, config, b["q0"])
    py, nat = out["python"], out["native"]
    assert py.metrics["backend"] == "python" and nat.metrics["backend"] == "native"
    assert nat.metrics.get("backend_reason") is None
    assert float(np.max(py.delta)) > 0.0  # in contact
    for key in ("q", "v", "tau", "f", "f_hat", "p", "delta"):
        a, c = getattr(py, key), getattr(nat, key)
        assert a.shape == c.shape
        scale = max(float(np.abs(a).max()), 1e-9)
        for k in range(len(a)):  # round-off grows along a run: 1e-9 over 300 samples
            err = float(np.linalg.norm(np.atleast_1d(a[k] - c[k])))
            assert err <= 1e-9 * scale, (shape, key, k, err)


def test_a_surface_subclass_takes_the_python_path():
    class Bumpy(Sphere):
        def local(self, x, y, z):
            return super().local(x, y, z)

    s = Bumpy([0.0, 0.0, 0.0], 0.2)
    assert native.surface_spec(s) is None
    assert native.surface_spec(Sphere([0.0, 0.0, 0.0], 0.2))["kind"] == "sphere"
