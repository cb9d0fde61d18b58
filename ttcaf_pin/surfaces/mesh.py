"""A closed triangle mesh (STL/OBJ/PLY, read by ``trimesh``) touched from outside.

Distance queries are exact on the triangles: the closest point of each
candidate triangle (Ericson, *Real-Time Collision Detection*, 5.1.5, by
Voronoi regions), the nearest of them, and the sign from the **angle-weighted
pseudo-normal** of the feature the closest point lies on (face, edge or
vertex; Baerentzen and Aanaes 2005), which is exact for a closed, consistently
wound mesh. The outward normal is the gradient of the signed distance,
``sign (p - c) / |p - c|`` (the feature's pseudo-normal on the boundary itself).

Per step, :meth:`Mesh.local` searches only a cached candidate set: when a
query point ``p`` lies within ``cache_radius`` of the cache's center ``o``,
the triangles farther than ``d(o) + 2 cache_radius`` from ``o`` cannot hold
the closest point of ``p`` (triangle inequality), so the cache is exact; it is
rebuilt (one pass over every triangle) when ``p`` leaves that ball.

With ``smooth``, the contact surface is the smooth surface the mesh stands for
(:meth:`Mesh.smooth_local`): a query point ``p`` is projected along the
interpolated vertex-normal field (``p = X(b) + s N(b)``, ``X`` on a facet with
barycentric coordinates ``b``, ``N(b) = sum b_i n_i``; Newton's method on the
facet, walking to the neighbour across an edge a coordinate leaves), and the
surface point on that normal line lies at the Phong-tessellation height
(Boubekeur and Alexa 2008) with shape factor :data:`PHONG_ALPHA`. Where the
flat closest point turns at every edge (its velocity jumps with the facets'
normals), this surface point moves with a continuous tangent plane.

A mesh that is not closed (watertight) or not consistently wound is refused:
its inside is not defined. Inward-wound meshes (negative volume) are flipped.
"""

from __future__ import annotations

import math
import os
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import ConfigurationError
from ..validate import positive, vector3
from .base import Surface

__all__ = ["Mesh", "closest_on_triangles", "PHONG_ALPHA", "DEFAULT_CREASE_ANGLE"]

#: The dihedral angle (degrees) above which a mesh edge is a feature (``crease_angle``):
#: CAD exporters tessellate a curved face with at most ~10-30 degrees between facets
#: (their angular tolerance); a part's own edges (90 degrees, a 45-degree chamfer) are above.
DEFAULT_CREASE_ANGLE = 30.0

#: Phong tessellation's shape factor of the smooth mesh: the surface point on the
#: normal line of ``b`` lies ``alpha sum_i b_i ((v_i - X) . n_i) (n_i . n)`` above the
#: facet point ``X``. With exact vertex normals of a surface of curvature ``k`` the
#: facet lies ``t (1 - t) L^2 k / 2`` below it along an edge of length ``L`` (``t``
#: the edge parameter) and the sum is ``t (1 - t) L^2 k``: ``1/2`` reproduces the
#: surface to second order (on a sphere ``sum_i b_i (v_i - X) . n_i = (R^2 - |X - c|^2)
#: / R`` exactly, twice the facet's depth to leading order). Boubekeur and Alexa's
#: 3/4 is a visual compromise.
PHONG_ALPHA = 0.5
#: Newton's method on one facet: iterations at most, and the step below which it
#: stops (barycentric; ``s`` relative to the facet's first edge).
_NEWTON_MAX, _NEWTON_TOL = 12, 1e-13
#: Plus the rounding of the residual: ``_ROUND`` times the largest coordinate (m) of the
#: query point or the facet's first vertex (a 2 mm facet 0.6 m from the origin does not
#: reach ``1e-13`` relative: its residual rounds at ~1e-16 m).
_ROUND = 16 * 2.220446049250313e-16
#: Facets walked at most from the flat closest point's, and the barycentric
#: coordinate below which a solution lies in a neighbour.
_WALKS, _BARY_TOL = 16, 1e-12
#: Points whose :meth:`Mesh.smooth_local` answers are remembered at most.
_MEMO_SIZE = 100_000


def closest_on_triangles(P: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray):
    """Closest points of triangles ``(A, B, C)`` (each M x 3) to points ``P`` (M x 3 or 3,).

    Returns ``(X, bary)``: closest points (M x 3) and their barycentric
    coordinates (M x 3, each >= 0, summing to 1).
    """
    P = np.broadcast_to(np.asarray(P, dtype=float), A.shape)
    ab, ac, ap = B - A, C - A, P - A
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = P - B
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = P - C
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    m = A.shape[0]
    bary = np.empty((m, 3))
    done = np.zeros(m, dtype=bool)

    def put(mask, u, v, w):
        nonlocal done
        mask = mask & ~done
        bary[mask, 0], bary[mask, 1], bary[mask, 2] = u[mask], v[mask], w[mask]
        done |= mask

    one, zero = np.ones(m), np.zeros(m)
    with np.errstate(divide="ignore", invalid="ignore"):
        put((d1 <= 0) & (d2 <= 0), one, zero, zero)  # vertex A
        put((d3 >= 0) & (d4 <= d3), zero, one, zero)  # vertex B
        t = d1 / (d1 - d3)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t, t, zero)  # edge AB
        put((d6 >= 0) & (d5 <= d6), zero, zero, one)  # vertex C
        t = d2 / (d2 - d6)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t, zero, t)  # edge AC
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), zero, 1 - t, t)  # edge BC
        den = 1.0 / (va + vb + vc)
        v, w = vb * den, vc * den
        put(np.ones(m, dtype=bool), 1 - v - w, v, w)  # face interior
    X = bary[:, :1] * A + bary[:, 1:2] * B + bary[:, 2:] * C
    return X, bary


def _rpy_matrix(rpy) -> np.ndarray:
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


class Mesh(Surface):
    """A closed triangle mesh touched from outside.

    Args:
        file: Mesh file (STL, OBJ, PLY, anything ``trimesh.load`` reads), or
            ``None`` with ``vertices``/``faces`` given.
        position: Translation of the mesh (3,), m, world.
        rpy: Rotation ``[roll, pitch, yaw]`` (rad), ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
        scale: Uniform scale (> 0) applied to the file's coordinates (e.g. 1e-3 for mm).
        vertices, faces: The mesh itself (V x 3 in m, F x 3 vertex indices), instead of a file.
        cache_radius: Radius (m) of the per-step candidate cache (exact; a tuning knob only).
        smooth: Contact with the smooth surface the mesh stands for instead of the
            facets (:meth:`smooth_local`): the point on each query point's line of the
            interpolated vertex normals at the Phong-tessellation height
            (:data:`PHONG_ALPHA`), penetration along that normal. Its tangent plane
            turns continuously across the edges, where the facets' closest point
            turns by the angle between two facets (a 5120-facet sphere: 82 m/s^2
            spikes in the projected reference's acceleration, 0.44 m/s^2 smooth).
        crease_angle: Dihedral angle (degrees, between the two facets' normals) above
            which an edge is a feature of the part (a box's edge, a cylinder's rim,
            a chamfer) rather than a tessellated curve: the vertex normals are
            averaged on each side of it separately (a flat face keeps its own normal
            up to its edges) and the smooth surface does not continue across it
            (near it the contact is the facets'). Default 30: CAD exporters'
            angular tolerance between facets of a curved face is below it.
        nominal: Point whose closest surface point is the nominal tangent plane's
            (default: above the top of the bounding box's center).

    Raises:
        ConfigurationError: Missing/unreadable file, a mesh that is not closed or
            not consistently wound, bad numbers.
    """

    name: ClassVar[str] = "mesh"

    def __init__(
        self,
        file: str | os.PathLike | None = None,
        position: ArrayLike = (0.0, 0.0, 0.0),
        rpy: ArrayLike = (0.0, 0.0, 0.0),
        scale: float = 1.0,
        *,
        vertices: ArrayLike | None = None,
        faces: ArrayLike | None = None,
        cache_radius: float = 0.005,
        smooth: bool = False,
        crease_angle: float = DEFAULT_CREASE_ANGLE,
        nominal: ArrayLike | None = None,
    ):
        self.smooth = bool(smooth)
        self.crease_angle = float(crease_angle)
        if not 0.0 < self.crease_angle <= 180.0:
            raise ConfigurationError(
                f"mesh: crease_angle = {crease_angle!r} must be in (0, 180] degrees"
            )
        try:
            import trimesh
        except ImportError as exc:  # pragma: no cover - trimesh comes with yourdfpy
            raise ConfigurationError(f"mesh surfaces need trimesh ({exc})") from None
        self.file = None if file is None else os.fspath(file)
        self.position = vector3("mesh", "position", position)
        self.rpy = vector3("mesh", "rpy", rpy)
        self.scale = positive("mesh", "scale", scale)
        self.cache_radius = positive("mesh", "cache_radius", cache_radius)
        if self.file is not None:
            if not os.path.isfile(self.file):
                raise ConfigurationError(f"mesh: file {self.file!r} does not exist")
            try:
                tm = trimesh.load(self.file, force="mesh", process=True)
            except Exception as exc:  # trimesh raises many kinds
                raise ConfigurationError(f"mesh: cannot read file {self.file!r}: {exc}") from None
            if not isinstance(tm, trimesh.Trimesh) or len(tm.faces) == 0:
                raise ConfigurationError(f"mesh: file {self.file!r} holds no triangles")
        else:
            if vertices is None or faces is None:
                raise ConfigurationError("mesh: give a file or vertices and faces")
            tm = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, int), process=True)
        where = "the mesh" if self.file is None else f"file {self.file!r}"
        if not tm.is_watertight:
            raise ConfigurationError(
                f"mesh: {where} is not closed (watertight): its inside is not defined"
            )
        if not tm.is_winding_consistent:
            raise ConfigurationError(f"mesh: {where} is not consistently wound")
        V = np.asarray(tm.vertices, dtype=float) * self.scale
        F = np.asarray(tm.faces, dtype=np.int64)
        if tm.volume < 0:
            F = F[:, ::-1].copy()
        R = _rpy_matrix(self.rpy)
        V = V @ R.T + self.position
        self.vertices, self.faces = V, F
        self._setup(trimesh.Trimesh(V, F, process=False))
        lo, hi = V.min(axis=0), V.max(axis=0)
        top = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2] + 1.0])
        self._set_nominal(nominal, top)

    def _setup(self, tm) -> None:
        V, F = self.vertices, self.faces
        self._A, self._B, self._C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
        fn = np.cross(self._B - self._A, self._C - self._A)
        fn /= np.linalg.norm(fn, axis=1)[:, None]
        self._fn = fn
        # angle-weighted vertex pseudo-normals
        ang = np.asarray(tm.face_angles)
        vn = np.zeros_like(V)
        for k in range(3):
            np.add.at(vn, F[:, k], ang[:, k, None] * fn)
        vn /= np.linalg.norm(vn, axis=1)[:, None]
        # edge pseudo-normals: the sum of the two faces' normals; per face edge (AB, BC, CA)
        fe = np.asarray(tm.faces_unique_edges)  # (F, 3): edges (v0v1, v1v2, v2v0)
        en = np.zeros((len(tm.edges_unique), 3))
        for k in range(3):
            np.add.at(en, fe[:, k], fn)
        en /= np.linalg.norm(en, axis=1)[:, None]
        self._vn, self._en_face = vn, en[fe]  # (F, 3, 3): AB, BC, CA
        # per-step form: plane of each face with a barycentric map, and its three edges
        A, B, C = self._A, self._B, self._C
        e1, e2 = B - A, C - A
        g11, g12, g22 = (np.einsum("ij,ij->i", e1, e1), np.einsum("ij,ij->i", e1, e2),
                         np.einsum("ij,ij->i", e2, e2))  # fmt: skip
        det = g11 * g22 - g12 * g12
        # (v, w) = M (x - A) with M rows (g22 e1 - g12 e2, g11 e2 - g12 e1) / det
        self._Mv = (g22[:, None] * e1 - g12[:, None] * e2) / det[:, None]
        self._Mw = (g11[:, None] * e2 - g12[:, None] * e1) / det[:, None]
        self._E0 = np.stack([A, B, C], axis=1)  # (F, 3 edges, 3): AB, BC, CA start
        self._ED = np.stack([B - A, C - B, A - C], axis=1)
        self._EI = 1.0 / np.einsum("ijk,ijk->ij", self._ED, self._ED)
        self._centroid = (A + B + C) / 3.0
        self._rad = np.max(np.stack([np.linalg.norm(X - self._centroid, axis=1)
                                     for X in (A, B, C)]), axis=0)  # fmt: skip
        # the smooth surface walks across edges, not across feature edges (creases)
        self._nbr = self._neighbours(len(V), F)
        cos_c = math.cos(math.radians(self.crease_angle))
        self._feature = np.einsum("ij,ikj->ik", fn, fn[self._nbr]) < cos_c  # (F, 3)
        self._cn = self._corner_normals(ang, fn, vn)  # (F, 3, 3)
        self._balls: list = []
        self._memo: dict = {}  # smooth_local's answers by point
        self._cache_idx = None
        self._cache = None
        self._tm = tm

    @staticmethod
    def _neighbours(nv: int, F: np.ndarray) -> np.ndarray:
        """(F, 3) the face across the edge opposite each vertex (closed mesh: every
        edge has exactly two faces)."""
        E = np.stack([F[:, [1, 2]], F[:, [2, 0]], F[:, [0, 1]]], axis=1)
        E.sort(axis=2)
        key = (E[..., 0] * nv + E[..., 1]).reshape(-1)
        order = np.argsort(key, kind="stable")
        ks = key[order]
        if len(ks) % 2 or np.any(ks[0::2] != ks[1::2]) or np.any(ks[1:-1:2] == ks[2::2]):
            raise ConfigurationError("mesh: an edge is not shared by exactly two faces")
        pair = order.reshape(-1, 2)
        nbr = np.empty(len(key), dtype=np.int64)
        nbr[pair[:, 0]], nbr[pair[:, 1]] = pair[:, 1] // 3, pair[:, 0] // 3
        return nbr.reshape(-1, 3)

    def _corner_normals(self, ang: np.ndarray, fn: np.ndarray, vn: np.ndarray) -> np.ndarray:
        """(F, 3, 3) the normal of each face's corner: the vertex normal, or at a vertex
        on a feature edge the angle-weighted normal of the faces around it that are
        reached from this face without crossing a feature edge."""
        F, nbr, feat = self.faces, self._nbr, self._feature
        cn = vn[F].copy()
        if not feat.any():
            return cn
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        nf = len(F)
        f, k = np.nonzero(~feat)  # smooth edge opposite corner k of face f, to face g
        g = nbr[f, k]
        rows, cols = [], []
        for j in (1, 2):  # the edge's two vertices, as corners of f and of g
            a = F[f, (k + j) % 3]
            ka = np.argmax(F[g] == a[:, None], axis=1)
            rows.append(3 * f + (k + j) % 3)
            cols.append(3 * g + ka)
        r, c = np.concatenate(rows), np.concatenate(cols)
        graph = coo_matrix((np.ones(len(r)), (r, c)), shape=(3 * nf, 3 * nf))
        _, label = connected_components(graph, directed=False)
        acc = np.zeros((3 * nf, 3))
        np.add.at(acc, label, (ang[:, :, None] * fn[:, None, :]).reshape(-1, 3))
        grp = acc[label]
        grp /= np.linalg.norm(grp, axis=1)[:, None]
        on = np.zeros(len(self.vertices), dtype=bool)  # vertices on a feature edge
        fe, ke = np.nonzero(feat)
        on[F[fe, (ke + 1) % 3]] = on[F[fe, (ke + 2) % 3]] = True
        sel = on[F.reshape(-1)]
        cn.reshape(-1, 3)[sel] = grp[sel]
        return cn

    # ------------------------------------------------------------ queries
    def _query(self, p: np.ndarray, idx: np.ndarray | None):
        A, B, C = (self._A, self._B, self._C) if idx is None else (
            self._A[idx], self._B[idx], self._C[idx])  # fmt: skip
        X, bary = closest_on_triangles(p, A, B, C)
        d2 = np.einsum("ij,ij->i", X - p, X - p)
        i = int(np.argmin(d2))
        f = i if idx is None else int(idx[i])
        return X[i], bary[i], f, math.sqrt(float(d2[i])), d2

    def _pseudo_normal(self, f: int, b: np.ndarray) -> np.ndarray:
        eps = 1e-12
        zero = b <= eps
        nz = int(zero.sum())
        if nz == 0:
            return self._fn[f]
        if nz >= 2:  # a vertex: the one with barycentric 1
            return self._vn[self.faces[f, int(np.argmax(b))]]
        k = int(np.argmax(zero))  # the vertex opposite the edge
        return self._en_face[f, (k + 1) % 3]  # b0 = 0: BC (1), b1 = 0: CA (2), b2 = 0: AB (0)

    def _candidates(self, p: np.ndarray) -> np.ndarray:
        """Select (or build) the cached candidate set whose ball holds ``p``.

        A few balls are kept (least recently used replaced), so that queries
        that alternate between places (the plant's contact point, the path's
        point above the surface) do not rebuild each time.
        """
        r2 = self.cache_radius * self.cache_radius
        balls = self._balls
        for k, (o, idx, arrays) in enumerate(balls):
            w = p - o
            if float(w @ w) <= r2:
                if k:
                    balls.insert(0, balls.pop(k))
                self._cache_idx, self._cache = idx, arrays
                return idx
        idx = self._ball(p)
        arrays = (self._A[idx], self._fn[idx], self._Mv[idx], self._Mw[idx],
                  self._E0[idx].reshape(-1, 3), self._ED[idx].reshape(-1, 3),
                  self._EI[idx].reshape(-1))  # fmt: skip
        balls.insert(0, (p.copy(), idx, arrays))
        del balls[4:]
        self._cache_idx, self._cache = idx, arrays
        return idx

    def _ball(self, p: np.ndarray) -> np.ndarray:
        """Triangles that can hold the closest point of any point within
        ``cache_radius`` of ``p``: bounding spheres prune, exact distances decide."""
        r = self.cache_radius
        dc = np.linalg.norm(self._centroid - p, axis=1)
        ub = float(np.min(dc + self._rad))  # every point of that triangle is this close
        pre = np.flatnonzero(dc - self._rad <= ub + 2.0 * r)
        _, _, _, _, d2 = self._query(p, pre)
        d0 = math.sqrt(float(d2.min()))
        return pre[d2 <= (d0 + 2.0 * r) ** 2]

    def _fast(self, p: np.ndarray):
        """Closest point among the cached candidates: ``(X, bary, face, distance)``.

        The same answer as :func:`closest_on_triangles` over them (a test checks
        it), in fewer array passes: the projection onto each face's plane where
        it falls inside the face, else the nearest point of the three edges.
        """
        idx = self._cache_idx
        A, fn, Mv, Mw, E0, ED, EI = self._cache
        w = p - A
        h = np.einsum("ij,ij->i", w, fn)
        bv = np.einsum("ij,ij->i", Mv, w)
        bw = np.einsum("ij,ij->i", Mw, w)
        inside = (bv >= 0.0) & (bw >= 0.0) & (bv + bw <= 1.0)
        best, X, bary, face = math.inf, None, None, -1
        if inside.any():
            hh = np.where(inside, np.abs(h), np.inf)
            i = int(np.argmin(hh))
            best = float(hh[i])
            X = p - h[i] * fn[i]
            bary = np.array((1.0 - bv[i] - bw[i], bv[i], bw[i]))
            face = int(idx[i])
        t = np.einsum("ij,ij->i", p - E0, ED) * EI
        np.clip(t, 0.0, 1.0, out=t)
        Q = E0 + t[:, None] * ED
        D = Q - p
        d2 = np.einsum("ij,ij->i", D, D)
        j = int(np.argmin(d2))
        dj = math.sqrt(float(d2[j]))
        if dj < best:
            best, X = dj, Q[j]
            f, e = divmod(j, 3)
            face = int(idx[f])
            tj = float(t[j])
            bary = np.zeros(3)
            bary[e], bary[(e + 1) % 3] = 1.0 - tj, tj  # edge e runs from vertex e to e + 1
        return X, bary, face, best

    def _signed(self, p: np.ndarray, idx):
        X, b, f, dist = self._fast(p)
        pn = self._pseudo_normal(f, b)
        w = p - X
        sign = 1.0 if float(w @ pn) >= 0.0 else -1.0
        n = sign * w / dist if dist > 1e-12 else pn
        return sign * dist, n, X

    def _newton(self, p: np.ndarray, f: int, v: float, w: float, s: float):
        """``(v, w, s)`` with ``p = X(b) + s N(b)`` on facet ``f`` (``b = (1 - v - w, v,
        w)``, extended beyond the facet), or ``None`` when Newton's method fails.
        Plain floats (3-vectors as tuples): a call per step, numpy's small-array
        overhead would dominate."""
        i, j, k = self.faces[f].tolist()
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = self.vertices[[i, j, k]].tolist()
        (nax, nay, naz), (nbx, nby, nbz), (ncx, ncy, ncz) = self._cn[f].tolist()
        px, py, pz = p.tolist()
        e1x, e1y, e1z, e2x, e2y, e2z = bx - ax, by - ay, bz - az, cx - ax, cy - ay, cz - az
        d1x, d1y, d1z, d2x, d2y, d2z = (nbx - nax, nby - nay, nbz - naz,
                                        ncx - nax, ncy - nay, ncz - naz)  # fmt: skip
        scale = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
        rnd = _ROUND * max(abs(px), abs(py), abs(pz), abs(ax), abs(ay), abs(az))
        tol_b, tol_s = _NEWTON_TOL + rnd / scale, _NEWTON_TOL * scale + rnd
        for _ in range(_NEWTON_MAX):
            nx, ny, nz = nax + v * d1x + w * d2x, nay + v * d1y + w * d2y, naz + v * d1z + w * d2z
            rx = ax + v * e1x + w * e2x + s * nx - px
            ry = ay + v * e1y + w * e2y + s * ny - py
            rz = az + v * e1z + w * e2z + s * nz - pz
            c1x, c1y, c1z = e1x + s * d1x, e1y + s * d1y, e1z + s * d1z
            c2x, c2y, c2z = e2x + s * d2x, e2y + s * d2y, e2z + s * d2z
            # Cramer's rule on [c1 c2 N] (dv, dw, ds) = r
            xx, xy, xz = c2y * nz - c2z * ny, c2z * nx - c2x * nz, c2x * ny - c2y * nx
            det = c1x * xx + c1y * xy + c1z * xz
            if not abs(det) > 0.0:
                return None
            dv = (rx * xx + ry * xy + rz * xz) / det
            yx, yy, yz = ry * nz - rz * ny, rz * nx - rx * nz, rx * ny - ry * nx
            dw = (c1x * yx + c1y * yy + c1z * yz) / det
            zx, zy, zz = c2y * rz - c2z * ry, c2z * rx - c2x * rz, c2x * ry - c2y * rx
            ds = (c1x * zx + c1y * zy + c1z * zz) / det
            v, w, s = v - dv, w - dw, s - ds
            if abs(dv) + abs(dw) <= tol_b and abs(ds) <= tol_s:
                return v, w, s
        return None

    def _height(self, f: int, b: np.ndarray):
        """Unit interpolated normal ``n``, facet point ``X`` and Phong height ``h`` (m)
        of the smooth surface above ``X`` along ``n`` at barycentric ``b`` of facet ``f``."""
        Vf, Nf = self.vertices[self.faces[f]], self._cn[f]
        X = b @ Vf
        N = b @ Nf
        n = N / math.sqrt(float(N @ N))
        h = PHONG_ALPHA * float(np.sum(b * np.einsum("ij,ij->i", Vf - X, Nf) * (Nf @ n)))
        return n, X, h

    def smooth_local(self, p: ArrayLike):
        """The smooth surface at ``p`` (m): ``(delta, n, c)``, penetration (m), unit
        interpolated normal and the surface point ``c = p + delta n`` on ``p``'s normal line.

        ``p = X(b) + s N(b)`` is solved on the flat closest point's facet by Newton's
        method (from its barycentric coordinates), moving to the neighbour across the
        edge whose coordinate is negative (at most 16 facets); the surface point is
        ``c = X + h n`` with ``n = N / |N|`` and ``h`` the Phong height
        (:data:`PHONG_ALPHA`), so ``delta = h - s |N|``. Where no facet holds a solution
        (far from a sharply curved mesh) the flat closest point's ``b`` is taken with
        ``s |N| = (p - X) . n``.

        Results are remembered per point (up to :data:`_MEMO_SIZE` points, then forgotten
        at once): planning asks for the same path points several times (the projection
        and its normal, the finite differences' neighbours, a second plan); the answer
        is a function of ``p`` alone (the candidate cache is exact), returned as copies."""
        p = np.asarray(p, dtype=float)
        key = p.tobytes()
        hit = self._memo.get(key)
        if hit is None:
            if len(self._memo) >= _MEMO_SIZE:
                self._memo.clear()
            hit = self._memo[key] = self._smooth_local(p)
        d, n, c = hit
        return d, n.copy(), c.copy()

    def _smooth_local(self, p: np.ndarray):
        """:meth:`smooth_local` itself (no memory)."""
        self._candidates(p)
        X0, b0, f0, _ = self._fast(p)
        nb = b0 @ self._cn[f0]
        f, v, w = f0, float(b0[1]), float(b0[2])
        s = float((p - X0) @ nb) / float(nb @ nb)
        for _ in range(_WALKS):
            res = self._newton(p, f, v, w, s)
            if res is None:
                break
            v, w, s = res
            b = np.array((1.0 - v - w, v, w))
            k = int(np.argmin(b))
            if b[k] >= -_BARY_TOL:
                n, X, h = self._height(f, b)
                N = b @ self._cn[f]
                delta = h - s * math.sqrt(float(N @ N))
                return delta, n, X + h * n
            if self._feature[f, k]:  # the normal line leaves across a crease: the facets'
                sd, n, X = self._signed(p, None)
                return -sd, n, X
            f = int(self._nbr[f, k])
            q = p - self._A[f]
            v, w = float(self._Mv[f] @ q), float(self._Mw[f] @ q)
        n, X, h = self._height(f0, b0)
        delta = h - float((p - X) @ n)
        return delta, n, X + h * n

    def smooth_normal_at(self, p):
        """The normal the task reference uses: with ``smooth`` that of
        :meth:`smooth_local`; faceted, the Phong normal at the flat closest point (the
        angle-weighted vertex normals interpolated with its barycentric coordinates,
        normalised: continuous across edges, unlike the facets' normals)."""
        p = np.asarray(p, dtype=float)
        if self.smooth:
            return self.smooth_local(p)[1]
        self._candidates(p)
        _, b, f, _ = self._fast(p)
        n = b @ self._cn[f]
        return n / np.linalg.norm(n)

    def smooth_normals(self, P):
        return np.array([self.smooth_normal_at(p) for p in np.asarray(P, float).reshape(-1, 3)])

    def local(self, x, y, z):
        p = np.array((x, y, z))
        if self.smooth:
            d, n, _ = self.smooth_local(p)
            return float(d), float(n[0]), float(n[1]), float(n[2])
        sd, n, _ = self._signed(p, self._candidates(p))
        return -sd, float(n[0]), float(n[1]), float(n[2])

    def facet_local(self, x: float, y: float, z: float) -> tuple[float, float, float, float]:
        """:meth:`local` of the facets as they are (what ``smooth = false`` gives):
        penetration (m) and the outward normal at ``(x, y, z)`` (m)."""
        p = np.array((x, y, z))
        sd, n, _ = self._signed(p, self._candidates(p))
        return -sd, float(n[0]), float(n[1]), float(n[2])

    def _each(self, P):
        P = np.asarray(P, dtype=float).reshape(-1, 3)
        if self.smooth:
            return [(-d, n, c) for d, n, c in map(self.smooth_local, P)]
        out = [self._signed(p, self._candidates(p)) for p in P]
        return out

    def signed_distances(self, P):
        return np.array([s for s, _, _ in self._each(P)])

    def normals(self, P):
        return np.array([n for _, n, _ in self._each(P)]).reshape(-1, 3)

    def closest_points(self, P):
        return np.array([x for _, _, x in self._each(P)]).reshape(-1, 3)

    def native_spec(self) -> dict:
        """The arrays the compiled plant's mesh query reads (the same per-face forms
        :meth:`local` uses): face point ``A``, ``face_normals``, barycentric maps
        ``Mv``/``Mw``, edges ``E0``/``ED``/``EI`` (3 per face: AB, BC, CA),
        ``vertex_normals``, ``edge_normals`` (3 per face), bounding ``centroids`` and
        ``radii``, ``faces`` (flattened vertex indices), ``cache_radius`` (m), ``smooth``;
        for the smooth surface ``vertices`` (m), ``neighbours`` (flattened: the face
        across the edge opposite each vertex), ``features`` (1 where that edge is a
        crease), ``corner_normals`` (3 per face) and ``phong_alpha``."""
        c = np.ascontiguousarray
        return {
            "kind": "mesh",
            "normal": np.array(self._nominal_normal, dtype=float),
            "A": c(self._A), "face_normals": c(self._fn), "Mv": c(self._Mv), "Mw": c(self._Mw),
            "E0": c(self._E0.reshape(-1, 3)), "ED": c(self._ED.reshape(-1, 3)),
            "EI": c(self._EI.reshape(-1)), "vertex_normals": c(self._vn),
            "edge_normals": c(self._en_face.reshape(-1, 3)), "centroids": c(self._centroid),
            "radii": c(self._rad), "faces": self.faces.reshape(-1).tolist(),
            "cache_radius": float(self.cache_radius), "smooth": self.smooth,
            "vertices": c(self.vertices), "neighbours": self._nbr.reshape(-1).tolist(),
            "phong_alpha": PHONG_ALPHA, "corner_normals": c(self._cn.reshape(-1, 3)),
            "features": self._feature.reshape(-1).astype(int).tolist(),
        }  # fmt: skip

    @property
    def trimesh(self):
        """The transformed mesh as a ``trimesh.Trimesh`` (for drawing and checks)."""
        return self._tm

    def params(self) -> dict:
        out: dict = {
            "position": self.position.tolist(),
            "rpy": self.rpy.tolist(),
            "scale": self.scale,
        }
        if self.file is not None:
            out = {"file": self.file, **out}
        else:  # already transformed: rebuild with identity placement
            out = {"vertices": self.vertices.tolist(), "faces": self.faces.tolist()}
        if self.cache_radius != 0.005:
            out["cache_radius"] = self.cache_radius
        if self.smooth:
            out["smooth"] = True
        if self.crease_angle != DEFAULT_CREASE_ANGLE:
            out["crease_angle"] = self.crease_angle
        if self._nominal_arg is not None:
            out["nominal"] = self._nominal_arg.tolist()
        return out
