"""Curved surfaces on the MuJoCo engine (issue 23): each shape's geom has the library's
penetration and normal, a concave mesh is refused, and the sphere and mesh cases of
the generality test agree with the own plant within 0.5 point (peak % force error)."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from surface_cases import case  # noqa: E402

from ttcaf_pin.cli import main  # noqa: E402
from ttcaf_pin.exceptions import ConfigurationError  # noqa: E402
from ttcaf_pin.mujoco_plant import MujocoPlant  # noqa: E402
from ttcaf_pin.scenario import Scenario  # noqa: E402
from ttcaf_pin.surfaces import Cylinder, Mesh, Sphere  # noqa: E402

_BUILT: dict = {}


def _built():
    if not _BUILT:
        _BUILT.update(Scenario.from_dict(case("ur5", "sphere", "circle", 0.3)).build())
    return _BUILT


def _surfaces(p0, n, subdivisions=3):
    import trimesh

    R = 0.2
    c = p0 - R * n
    t = np.cross(n, [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    ico = trimesh.creation.icosphere(subdivisions=subdivisions, radius=R)
    return [
        Sphere(c, R),
        Cylinder(c, t, R),
        Mesh(vertices=np.asarray(ico.vertices) + c, faces=ico.faces),
    ]


def test_each_geom_has_the_library_penetration_and_normal():
    """MuJoCo's contact distance is ``-delta`` and its normal the outward normal
    (sphere and capsule: analytic, to 1e-9 m; the mesh: single-precision vertices
    and MuJoCo's convex solver, to 1e-6 m and 1e-3 rad)."""
    b = _built()
    robot, q0, contact = b["robot"], b["q0"], b["contact"]
    p0 = robot.frame_position(q0)
    n = -robot.frame_pose(q0).rotation[:, 2]
    rng = np.random.default_rng(1)
    for surf in _surfaces(p0, -n):
        pl = MujocoPlant(robot, surf, contact, mode="native")
        tol, tol_n = (1e-6, 1e-3) if surf.name == "mesh" else (1e-9, 1e-9)
        seen = 0
        for _ in range(12):
            q = robot.integrate(q0, rng.normal(0.0, 3e-3, robot.nv))
            _, delta, _, _ = pl.contact_force(q, np.zeros(robot.nv))
            cons = [pl.d.contact[i] for i in range(pl.d.ncon)]
            if delta <= 1e-5:
                continue
            seen += 1
            assert len(cons) == 1, (surf.name, delta)
            c = cons[0]
            assert abs(-c.dist - delta) <= tol, (surf.name, -c.dist, delta)
            normal = c.frame[:3] if c.geom1 == pl._geom.gid else -c.frame[:3]
            assert np.linalg.norm(normal - surf.normal_at(pl.point)) <= tol_n, surf.name
        assert seen >= 3, surf.name


def test_a_concave_mesh_is_refused_naming_the_reason(tmp_path, capsys):
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=2, radius=0.2)
    V = np.asarray(ico.vertices).copy()
    V[0] *= 0.6  # a dimple: still closed, no longer convex
    bowl = Mesh(vertices=V + [0.5, 0.0, 0.0], faces=ico.faces)
    assert not bowl.trimesh.is_convex
    b = _built()
    with pytest.raises(ConfigurationError, match="not convex; MuJoCo collides a mesh as its"):
        MujocoPlant(b["robot"], bowl, b["contact"])
    d = case("ur5", "mesh", "circle", 0.3)
    tm = trimesh.load(d["surface"]["file"], force="mesh")
    W = np.asarray(tm.vertices).copy()
    low = int(np.argmin(W[:, 2]))  # a dimple underneath, far from the task
    W[low] += 0.3 * (tm.vertices.mean(axis=0) - W[low])
    f = tmp_path / "dimple.stl"
    trimesh.Trimesh(W, tm.faces).export(f)
    d["surface"] = {"shape": "mesh", "file": str(f), "smooth": True}
    path = tmp_path / "s.toml"
    path.write_text(Scenario.from_dict(d).replace(**{"simulation.engine": "mujoco"}).to_toml())
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "not convex" in err[0], err


def _both_engines(shape: str) -> tuple[float, float]:
    d = case("ur5", shape, "circle", 3.0)
    out = []
    for eng in ("pinocchio", "mujoco"):
        m = Scenario.from_dict(d).replace(**{"simulation.engine": eng}).run().metrics
        assert m["engine_params"]["engine"] == eng
        out.append(m["force_error_peak_pct"])
    print(
        f"\n[ur5 {shape} circle] peak force error: pinocchio {out[0]:.4g} %, mujoco {out[1]:.4g} %"
    )
    return out[0], out[1]


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["sphere", "mesh"])
def test_curved_surface_in_both_engines(shape):
    """Done-when of issue 23: within 0.5 point (calibrated contact, Hunt-Crossley
    re-linearised per sample). Measured: sphere 0.101 / 0.106 %, mesh 0.103 / 0.251 %
    (1.097 / 1.055 % when the smooth mesh took the facets' closest point)."""
    a, b = _both_engines(shape)
    assert abs(a - b) <= 0.5
