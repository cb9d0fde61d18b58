"""Geometry of the animation's scene (m, world axes): rotations and transforms, the
surface's basis, a round arrow scale, and the robot's drawn geometry and its extent."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

__all__ = [
    "rotation_y_to",
    "homogeneous",
    "plane_basis",
    "nice_number",
    "stick_figure",
    "with_computed_normals",
    "geometry_points",
]

_STICK_COLOR = np.array([0.55, 0.6, 0.68, 1.0])


def rotation_y_to(d: np.ndarray) -> np.ndarray:
    """A rotation matrix whose y column is the unit vector ``d``."""
    y = np.array([0.0, 1.0, 0.0])
    c = float(np.dot(y, d))
    if c > 1.0 - 1e-12:
        return np.eye(3)
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    axis = np.cross(y, d)
    axis /= np.linalg.norm(axis)
    return pin.AngleAxis(math.acos(max(-1.0, min(1.0, c))), axis).toRotationMatrix()


def homogeneous(R: np.ndarray | None = None, p=None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def plane_basis(plane) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    p0 = np.asarray(plane.point, dtype=float).reshape(3)
    n = np.asarray(plane.normal, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    tangents = getattr(plane, "tangents", None)
    if tangents is not None:
        tangents = np.asarray(tangents, dtype=float)
        t1, t2 = tangents[:, 0], tangents[:, 1]
    else:
        a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        t1 = np.cross(a, n)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
    if np.linalg.det(np.column_stack([t1, t2, n])) < 0:
        t2 = -t2
    return p0, n, t1, t2


def nice_number(x: float) -> float:
    """The nearest (in ratio) of 1, 2 or 5 times a power of ten."""
    if not (x > 0 and math.isfinite(x)):
        return 1.0
    e = math.floor(math.log10(x))
    cands = [m * 10.0**k for k in (e - 1, e, e + 1) for m in (1.0, 2.0, 5.0)]
    return min(cands, key=lambda c: abs(math.log(c / x)))


def stick_figure(model: pin.Model, frame_id: int, radius: float) -> pin.GeometryModel:
    """Spheres at the joints and cylinders along the links, for URDFs without visuals.

    A link is drawn from each joint to its child joints and to the contact frame.
    """
    import coal

    gm = pin.GeometryModel()

    def segment(name, joint, start, end):
        offset = np.asarray(end, dtype=float) - np.asarray(start, dtype=float)
        length = float(np.linalg.norm(offset))
        if length > 1e-6:
            # coal cylinders are along z; rotate z onto the segment.
            R = pin.Quaternion.FromTwoVectors(
                np.array([0.0, 0.0, 1.0]), offset / length
            ).toRotationMatrix()
            link = pin.GeometryObject(
                name, joint, pin.SE3(R, (start + end) / 2), coal.Cylinder(radius, length)
            )
            link.meshColor = _STICK_COLOR
            gm.addGeometryObject(link)

    def ball(name, joint, where, r):
        sphere = pin.GeometryObject(name, joint, pin.SE3(np.eye(3), where), coal.Sphere(r))
        sphere.meshColor = _STICK_COLOR
        gm.addGeometryObject(sphere)

    zero = np.zeros(3)
    for j in range(1, model.njoints):
        ball(f"joint_{j}", j, zero, 1.6 * radius)
        segment(f"link_{j}", model.parents[j], zero, model.jointPlacements[j].translation)
    frame = model.frames[frame_id]
    tip = frame.placement.translation
    segment("link_tip", frame.parentJoint, zero, tip)
    ball("tip", frame.parentJoint, tip, 1.3 * radius)
    return gm


def with_computed_normals(gm: pin.GeometryModel) -> pin.GeometryModel:
    """A copy whose STL meshes are sent as triangles, not as the file.

    Many STL files store zero facet normals, which Meshcat's STL loader keeps
    (the mesh renders black). Sent as vertices and faces (Pinocchio's
    ``loadMesh`` path, taken when ``meshPath`` is empty), the normals are
    computed by the viewer. The loaded vertices are already scaled.
    """
    try:
        import coal
    except ImportError:  # pragma: no cover - Pinocchio without coal has no meshes at all
        return gm
    if not any(
        isinstance(g.geometry, coal.BVHModelBase) and g.meshPath.lower().endswith(".stl")
        for g in gm.geometryObjects
    ):
        return gm
    out = pin.GeometryModel()
    for g in gm.geometryObjects:
        c = g.copy()
        if isinstance(g.geometry, coal.BVHModelBase) and g.meshPath.lower().endswith(".stl"):
            c.meshPath = ""
            c.meshScale = np.ones(3)
        out.addGeometryObject(c)
    return out


def geometry_points(model: pin.Model, gm: pin.GeometryModel, qs: np.ndarray) -> np.ndarray:
    """World corners of the geometry objects' bounding boxes at the configurations ``qs``."""
    boxes = []  # (geometry index, corners): skipped geometries keep the others' indices
    for gid, g in enumerate(gm.geometryObjects):
        try:
            g.geometry.computeLocalAABB()
            lo = np.asarray(g.geometry.aabb_local.min_, dtype=float)
            hi = np.asarray(g.geometry.aabb_local.max_, dtype=float)
        except Exception:  # a geometry without a bounding box: its origin only
            lo = hi = np.zeros(3)
        # Unbounded shapes (half-spaces, planes) report +-DBL_MAX: useless for framing.
        if not (np.all(np.abs(lo) < 1e6) and np.all(np.abs(hi) < 1e6)):
            continue
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        boxes.append((gid, corners * np.asarray(g.meshScale, dtype=float)))
    if not boxes:
        return np.zeros((0, 3))
    data, gdata = model.createData(), pin.GeometryData(gm)
    out = []
    for q in qs:
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, gm, gdata)
        for gid, corners in boxes:
            M = gdata.oMg[gid]
            out.append(corners @ M.rotation.T + M.translation)
    return np.vstack(out) if out else np.zeros((0, 3))
