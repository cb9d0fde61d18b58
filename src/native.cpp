// Compiled hot path of ttcaf-pin (issue 16): the built-in controller step, the plant
// and the whole sampled closed loop with its logging. The Python implementation in
// ttcaf_pin/{controllers,estimators,simulation}.py is the reference; this file only
// executes what ttcaf_pin/native.py reads from the Python objects (no tuning here).
// Every Pinocchio call takes Eigen::Ref<const VectorXd> arguments, so it binds to the
// instantiations precompiled in libpinocchio_default (fast to build).

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <boost/python.hpp>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#ifdef TTCAF_PIN_MUJOCO
#include "mujoco_plant.hpp"  // MuJoCo as the plant (when its headers were found)
#endif

namespace py = pybind11;
namespace bp = boost::python;
namespace pin = pinocchio;

using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;
using CRef = Eigen::Ref<const VectorXd>;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

namespace {

const pin::Model & model_from(py::handle obj) {
  bp::extract<pin::Model &> ex(obj.ptr());
  if (!ex.check()) throw py::type_error("expected a pinocchio.Model");
  return ex();
}

template <typename T> T get(const py::dict & d, const char * key) {
  if (!d.contains(key)) throw py::key_error(std::string("native config misses ") + key);
  return d[key].cast<T>();
}

// ------------------------------------------------------------------ surface
// A closed triangle mesh touched from outside (ttcaf_pin.surfaces.Mesh, whose
// native_spec() exports these arrays): the closest point among a cached candidate
// set (exact: every triangle that can hold the closest point of any point within
// `r` of the ball's center), by the projection onto each face's plane where it falls
// inside the face, else the nearest point of its three edges; the sign from the
// angle-weighted pseudo-normal of the feature the point lies on; with `smooth`, the
// smooth surface of Mesh.smooth_local: p = X(b) + s N(b) along the interpolated vertex
// normals (Newton's method from the flat closest point's facet, walking to the
// neighbour across an edge a coordinate leaves), the surface point at the Phong
// height h = alpha sum b_i ((v_i - X) . n_i) (n_i . n) above X, delta = h - s |N|; the
// normals are per face corner (split at creases), and a normal line that leaves
// across a crease takes the facets' answer.
struct MeshSurface {
  RowMat A, FN, MV, MW, E0, ED, VN, EN, cen;  // F x 3 (E0, ED, EN: 3F x 3), VN: V x 3
  VectorXd EI, rad;                           // 3F, F
  std::vector<long> faces;                    // F x 3 vertex indices
  RowMat V;                                   // V x 3 vertices (smooth)
  std::vector<long> nbr;                      // F x 3: the face across the edge opposite k
  std::vector<int> feat;                      // F x 3: 1 where that edge is a crease
  RowMat CN;                                  // 3F x 3 corner normals (smooth)
  double alpha = 0.5;
  double r = 0.005;
  bool smooth = false;
  static constexpr int kNewtonMax = 12, kWalks = 16;
  static constexpr double kNewtonTol = 1e-13, kBaryTol = 1e-12;
  static constexpr double kRound = 16 * 2.220446049250313e-16;  // Mesh._ROUND
  struct Ball {
    Vector3d o;
    std::vector<long> idx;
  };
  std::vector<Ball> balls;  // most recently used first, at most 4
  // faces grouped by a coarse grid cell of their centroid, each group bounded by a
  // sphere (center, radius over its faces' bounding spheres): a ball rebuild visits
  // only the groups that can hold a candidate, with the same candidates as a full pass
  std::vector<Vector3d> g_c;
  std::vector<double> g_r;
  std::vector<std::vector<long>> g_faces;

  void init(const py::dict & c) {
    A = get<RowMat>(c, "A");
    FN = get<RowMat>(c, "face_normals");
    MV = get<RowMat>(c, "Mv");
    MW = get<RowMat>(c, "Mw");
    E0 = get<RowMat>(c, "E0");
    ED = get<RowMat>(c, "ED");
    EI = get<VectorXd>(c, "EI");
    VN = get<RowMat>(c, "vertex_normals");
    EN = get<RowMat>(c, "edge_normals");
    cen = get<RowMat>(c, "centroids");
    rad = get<VectorXd>(c, "radii");
    faces = get<std::vector<long>>(c, "faces");
    r = get<double>(c, "cache_radius");
    smooth = get<bool>(c, "smooth");
    if (smooth) {
      V = get<RowMat>(c, "vertices");
      nbr = get<std::vector<long>>(c, "neighbours");
      alpha = get<double>(c, "phong_alpha");
      CN = get<RowMat>(c, "corner_normals");
      feat = get<std::vector<int>>(c, "features");
    }
    balls.clear();
    group();
  }
  void group() {
    const long F = A.rows();
    const Vector3d lo = cen.colwise().minCoeff().transpose(), hi = cen.colwise().maxCoeff().transpose();
    // a closed surface fills ~pi cells^2 of the cells^3: ~16 faces a group
    const int cells = std::max(1, static_cast<int>(std::sqrt(F / 50.0)));
    const Vector3d size = (hi - lo) / cells + Vector3d::Constant(1e-12);
    std::vector<std::vector<long>> by(cells * cells * cells);
    for (long i = 0; i < F; ++i) {
      int k[3];
      for (int a = 0; a < 3; ++a)
        k[a] = std::min(cells - 1, static_cast<int>((cen(i, a) - lo[a]) / size[a]));
      by[(k[0] * cells + k[1]) * cells + k[2]].push_back(i);
    }
    g_c.clear();
    g_r.clear();
    g_faces.clear();
    for (auto & fs : by) {
      if (fs.empty()) continue;
      Vector3d m = Vector3d::Zero();
      for (const long i : fs) m += cen.row(i).transpose();
      m /= static_cast<double>(fs.size());
      double r_g = 0.0;
      for (const long i : fs) r_g = std::max(r_g, (cen.row(i).transpose() - m).norm() + rad[i]);
      g_c.push_back(m);
      g_r.push_back(r_g * (1.0 + 1e-12) + 1e-15);
      g_faces.push_back(std::move(fs));
    }
  }
  // closest point of face i to p: squared distance, point, barycentric coordinates
  double face_closest(const Vector3d & p, long i, Vector3d & X, Vector3d & b) const {
    const Vector3d w = p - A.row(i).transpose();
    const double h = w.dot(FN.row(i).transpose());
    const double bv = MV.row(i).dot(w.transpose()), bw = MW.row(i).dot(w.transpose());
    double best = std::numeric_limits<double>::infinity();
    if (bv >= 0.0 && bw >= 0.0 && bv + bw <= 1.0) {
      best = h * h;
      X = p - h * FN.row(i).transpose();
      b = Vector3d(1.0 - bv - bw, bv, bw);
    }
    for (int e = 0; e < 3; ++e) {
      const long j = 3 * i + e;
      const Vector3d e0 = E0.row(j).transpose(), ed = ED.row(j).transpose();
      double t = (p - e0).dot(ed) * EI[j];
      t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
      const Vector3d Q = e0 + t * ed;
      const double d2 = (Q - p).squaredNorm();
      if (d2 < best) {
        best = d2;
        X = Q;
        b.setZero();
        b[e] = 1.0 - t;
        b[(e + 1) % 3] = t;
      }
    }
    return best;
  }
  const std::vector<long> & candidates(const Vector3d & p) {
    const double r2 = r * r;
    for (size_t k = 0; k < balls.size(); ++k) {
      if ((p - balls[k].o).squaredNorm() <= r2) {
        if (k) std::rotate(balls.begin(), balls.begin() + k, balls.begin() + k + 1);
        return balls[0].idx;
      }
    }
    // groups that can hold a face with dc - rad <= ub + 2 r (ub: the smallest dc + rad;
    // a group's faces all have dc + rad <= |p - c_g| + r_g and dc - rad >= |p - c_g| - r_g)
    const size_t G = g_c.size();
    std::vector<double> gd(G);
    double ub_g = std::numeric_limits<double>::infinity();
    for (size_t g = 0; g < G; ++g) {
      gd[g] = (g_c[g] - p).norm();
      ub_g = std::min(ub_g, gd[g] + g_r[g]);
    }
    std::vector<long> near;
    for (size_t g = 0; g < G; ++g)
      if (gd[g] - g_r[g] <= ub_g + 2.0 * r)
        near.insert(near.end(), g_faces[g].begin(), g_faces[g].end());
    std::sort(near.begin(), near.end());
    std::vector<double> dc(near.size());
    double ub = std::numeric_limits<double>::infinity();
    for (size_t k = 0; k < near.size(); ++k) {
      dc[k] = (cen.row(near[k]).transpose() - p).norm();
      ub = std::min(ub, dc[k] + rad[near[k]]);
    }
    std::vector<long> pre;
    std::vector<double> d2s;
    double d2min = std::numeric_limits<double>::infinity();
    Vector3d X, b;
    for (size_t k = 0; k < near.size(); ++k) {
      const long i = near[k];
      if (dc[k] - rad[i] <= ub + 2.0 * r) {
        pre.push_back(i);
        d2s.push_back(face_closest(p, i, X, b));
        d2min = std::min(d2min, d2s.back());
      }
    }
    const double lim = std::sqrt(d2min) + 2.0 * r;
    Ball ball;
    ball.o = p;
    for (size_t k = 0; k < pre.size(); ++k)
      if (d2s[k] <= lim * lim) ball.idx.push_back(pre[k]);
    balls.insert(balls.begin(), std::move(ball));
    if (balls.size() > 4) balls.resize(4);
    return balls[0].idx;
  }
  Vector3d vrow(const RowMat & M, long i) const { return M.row(i).transpose(); }
  // Mesh._newton: p = X(b) + s N(b) on facet f (b = (1 - v - w, v, w)); false on failure
  bool newton(const Vector3d & p, long f, double & v, double & w, double & s) const {
    const long i = faces[3 * f], j = faces[3 * f + 1], k = faces[3 * f + 2];
    const Vector3d A0 = vrow(V, i), NA = vrow(CN, 3 * f);
    const Vector3d e1 = vrow(V, j) - A0, e2 = vrow(V, k) - A0;
    const Vector3d d1 = vrow(CN, 3 * f + 1) - NA, d2 = vrow(CN, 3 * f + 2) - NA;
    const double scale = std::sqrt(e1.dot(e1));
    const double rnd = kRound * std::max({std::abs(p[0]), std::abs(p[1]), std::abs(p[2]),
                                          std::abs(A0[0]), std::abs(A0[1]), std::abs(A0[2])});
    const double tol_b = kNewtonTol + rnd / scale, tol_s = kNewtonTol * scale + rnd;
    for (int it = 0; it < kNewtonMax; ++it) {
      const Vector3d N = NA + v * d1 + w * d2;
      const Vector3d res = A0 + v * e1 + w * e2 + s * N - p;
      const Vector3d c1 = e1 + s * d1, c2 = e2 + s * d2;
      // Cramer's rule on [c1 c2 N] (dv, dw, ds) = res, in Mesh._newton's order
      const Vector3d x23(c2[1] * N[2] - c2[2] * N[1], c2[2] * N[0] - c2[0] * N[2],
                         c2[0] * N[1] - c2[1] * N[0]);
      const double det = c1[0] * x23[0] + c1[1] * x23[1] + c1[2] * x23[2];
      if (!(std::abs(det) > 0.0)) return false;
      const double dv = (res[0] * x23[0] + res[1] * x23[1] + res[2] * x23[2]) / det;
      const Vector3d y(res[1] * N[2] - res[2] * N[1], res[2] * N[0] - res[0] * N[2],
                       res[0] * N[1] - res[1] * N[0]);
      const double dw = (c1[0] * y[0] + c1[1] * y[1] + c1[2] * y[2]) / det;
      const Vector3d z(c2[1] * res[2] - c2[2] * res[1], c2[2] * res[0] - c2[0] * res[2],
                       c2[0] * res[1] - c2[1] * res[0]);
      const double ds = (c1[0] * z[0] + c1[1] * z[1] + c1[2] * z[2]) / det;
      v -= dv;
      w -= dw;
      s -= ds;
      if (std::abs(dv) + std::abs(dw) <= tol_b && std::abs(ds) <= tol_s)
        return true;
    }
    return false;
  }
  // Mesh._height: unit interpolated normal n, facet point X and Phong height h at b of f
  double height(long f, const Vector3d & b, Vector3d & n, Vector3d & X) const {
    Vector3d Vi[3], Ni[3];
    X.setZero();
    Vector3d N = Vector3d::Zero();
    for (int a = 0; a < 3; ++a) {
      Vi[a] = vrow(V, faces[3 * f + a]);
      Ni[a] = vrow(CN, 3 * f + a);
    }
    X = b[0] * Vi[0] + b[1] * Vi[1] + b[2] * Vi[2];
    N = b[0] * Ni[0] + b[1] * Ni[1] + b[2] * Ni[2];
    n = N / std::sqrt(N.dot(N));
    double h = 0.0;
    for (int a = 0; a < 3; ++a) h += b[a] * (Vi[a] - X).dot(Ni[a]) * Ni[a].dot(n);
    return alpha * h;
  }
  // Mesh.smooth_local from the flat closest point X0 (barycentric b0, facet f0); false
  // when the normal line leaves across a crease (the facets' answer is taken)
  bool smooth_local(const Vector3d & p, const Vector3d & X0, const Vector3d & b0, long f0,
                    Vector3d & n, double & delta) const {
    const Vector3d nb = b0[0] * vrow(CN, 3 * f0) + b0[1] * vrow(CN, 3 * f0 + 1) +
                        b0[2] * vrow(CN, 3 * f0 + 2);
    long f = f0;
    double v = b0[1], w = b0[2];
    double s = (p - X0).dot(nb) / nb.dot(nb);
    Vector3d X;
    for (int walk = 0; walk < kWalks; ++walk) {
      if (!newton(p, f, v, w, s)) break;
      const Vector3d b(1.0 - v - w, v, w);
      int k = 0;
      for (int a = 1; a < 3; ++a)
        if (b[a] < b[k]) k = a;
      if (b[k] >= -kBaryTol) {
        const double h = height(f, b, n, X);
        const Vector3d N = b[0] * vrow(CN, 3 * f) + b[1] * vrow(CN, 3 * f + 1) +
                           b[2] * vrow(CN, 3 * f + 2);
        delta = h - s * std::sqrt(N.dot(N));
        return true;
      }
      if (feat[3 * f + k]) return false;
      f = nbr[3 * f + k];
      const Vector3d q = p - vrow(A, f);
      v = MV.row(f).dot(q.transpose());
      w = MW.row(f).dot(q.transpose());
    }
    const double h = height(f0, b0, n, X);
    delta = h - (p - X).dot(n);
    return true;
  }
  // Surface.local: penetration (m) and unit outward normal at p
  double local(const Vector3d & p, Vector3d & n) {
    const std::vector<long> & idx = candidates(p);
    double best = std::numeric_limits<double>::infinity();
    long f = -1;
    Vector3d X = p, b = Vector3d::Zero(), Xi, bi;
    double best_d = std::numeric_limits<double>::infinity();
    for (const long i : idx) {
      // every point of face i is at least |p - centroid| - radius away: skip it if that
      // is already farther than the best (the same nearest face, fewer full tests)
      if ((cen.row(i).transpose() - p).norm() - rad[i] > best_d) continue;
      const double d2 = face_closest(p, i, Xi, bi);
      if (d2 < best) {
        best = d2;
        best_d = std::sqrt(d2);
        f = i;
        X = Xi;
        b = bi;
      }
    }
    if (smooth) {
      double delta;
      if (smooth_local(p, X, b, f, n, delta)) return delta;
    }
    const double dist = std::sqrt(best);
    Vector3d pn;
    int nz = 0, k0 = -1, kmax = 0;
    for (int k = 0; k < 3; ++k) {
      if (b[k] <= 1e-12) {
        if (k0 < 0) k0 = k;
        ++nz;
      }
      if (b[k] > b[kmax]) kmax = k;
    }
    if (nz == 0) {
      pn = FN.row(f).transpose();
    } else if (nz >= 2) {
      pn = VN.row(faces[3 * f + kmax]).transpose();
    } else {
      pn = EN.row(3 * f + (k0 + 1) % 3).transpose();
    }
    const Vector3d w = p - X;
    const double sign = w.dot(pn) >= 0.0 ? 1.0 : -1.0;
    n = dist > 1e-12 ? Vector3d(sign * w / dist) : pn;
    return -sign * dist;
  }
};

// The plant's contact surface (Surface.native_spec() of ttcaf_pin): Surface.local's
// penetration delta = -signed distance (m) and unit outward normal at a point.
struct Surface {
  int kind = 0;  // 0 plane, 1 sphere, 2 cylinder, 3 mesh
  double pd = 0;  // plane: p0 . n
  Vector3d n = Vector3d::Zero();  // plane normal; curved: the normal on the center/axis
  Vector3d c = Vector3d::Zero(), u = Vector3d::Zero();  // center or axis point, axis
  double radius = 0;
  MeshSurface mesh;

  void init(const py::dict & s) {
    const std::string k = get<std::string>(s, "kind");
    n = get<Vector3d>(s, "normal");
    if (k == "plane") {
      kind = 0;
      pd = get<double>(s, "plane_d");
    } else if (k == "sphere") {
      kind = 1;
      c = get<Vector3d>(s, "center");
      radius = get<double>(s, "radius");
    } else if (k == "cylinder") {
      kind = 2;
      c = get<Vector3d>(s, "point");
      u = get<Vector3d>(s, "axis");
      radius = get<double>(s, "radius");
    } else if (k == "mesh") {
      kind = 3;
      mesh.init(s);
    } else {
      throw py::value_error("native: unknown surface kind " + k);
    }
  }
  // delta (m); the normal in nl
  double local(const Vector3d & p, Vector3d & nl) {
    if (kind == 0) {
      nl = n;
      return pd - (p[0] * n[0] + p[1] * n[1] + p[2] * n[2]);
    }
    if (kind == 3) return mesh.local(p, nl);
    double wx = p[0] - c[0], wy = p[1] - c[1], wz = p[2] - c[2];
    if (kind == 2) {
      const double s = wx * u[0] + wy * u[1] + wz * u[2];
      wx = wx - s * u[0];
      wy = wy - s * u[1];
      wz = wz - s * u[2];
    }
    const double rho = std::sqrt(wx * wx + wy * wy + wz * wz);
    if (rho < 1e-15) {
      nl = n;
      return radius;
    }
    const double s = 1.0 / rho;
    nl = Vector3d(wx * s, wy * s, wz * s);
    return radius - rho;
  }
};

// ------------------------------------------------------------------ contact
struct Contact {
  int kind = 0;  // 0 spring, 1 kelvin-voigt, 2 hunt-crossley
  double k = 0, b = 0, c15 = 0, expo = 1;
  bool friction = false;
  double mu = 0, visc = 0, inv_eps = 0;
  Surface surface;

  double normal_force(double delta, double ddot) const {
    if (kind == 0) return delta > 0.0 ? k * delta : 0.0;
    if (delta <= 0.0) return 0.0;
    double f = kind == 1 ? k * delta + b * ddot : k * std::pow(delta, expo) * (1.0 + c15 * ddot);
    return f > 0.0 ? f : 0.0;
  }
  // f (world, N), returns delta; ddot out
  double force(const Vector3d & p, const Vector3d & pdot, Vector3d & f, double & ddot) {
    Vector3d n;
    const double delta = surface.local(p, n);
    const double nx = n[0], ny = n[1], nz = n[2];
    const double vn = pdot[0] * nx + pdot[1] * ny + pdot[2] * nz;
    ddot = -vn;
    f.setZero();
    if (delta <= 0.0) return delta;
    const double fn = normal_force(delta, ddot);
    if (fn <= 0.0) return delta;
    f[0] = -fn * nx;
    f[1] = -fn * ny;
    f[2] = -fn * nz;
    if (friction) {
      const double tx = pdot[0] - vn * nx, ty = pdot[1] - vn * ny, tz = pdot[2] - vn * nz;
      const double speed = std::sqrt(tx * tx + ty * ty + tz * tz);
      if (speed > 0.0) {
        double mag = 0.0;
        if (fn > 0.0) mag = mu * fn * std::tanh(speed * inv_eps) + visc * speed;
        const double s = mag / speed;
        f[0] += s * tx;
        f[1] += s * ty;
        f[2] += s * tz;
      }
    }
    return delta;
  }
};

// The contact frame's position, linear Jacobian (3 x nv) and velocity, read from the
// world joint Jacobian columns (at the world origin) and placements already on `data`
// (the plant's computeJointJacobians, the controller's computeCoriolisMatrix): each
// supporting column (v_o, w) gives the point's column v_o + w x p, as
// getFrameJacobian(LOCAL_WORLD_ALIGNED) does; the other columns stay zero.
struct FramePoint {
  pin::FrameIndex fid = 0;
  std::vector<Eigen::Index> cols;  // tangent columns of the joints supporting the frame

  void init(const pin::Model & model, pin::FrameIndex frame) {
    fid = frame;
    cols.clear();
    for (pin::JointIndex j : model.supports[model.frames[fid].parentJoint]) {
      if (j == 0) continue;
      const int iv = model.joints[j].idx_v(), nvj = model.joints[j].nv();
      for (int c = 0; c < nvj; ++c) cols.push_back(iv + c);
    }
  }
  // J must be 3 x nv and zero outside `cols` (as init leaves it)
  void eval(const pin::Model & model, pin::Data & data, const VectorXd & v, MatrixXd & J,
            Vector3d & p, Vector3d & pdot) const {
    pin::updateFramePlacement(model, data, fid);
    p = data.oMf[fid].translation();
    pdot.setZero();
    for (const Eigen::Index c : cols) {
      const auto col = data.J.col(c);
      const Vector3d jc = col.head<3>() + col.tail<3>().cross(p);
      J.col(c) = jc;
      pdot += jc * v[c];
    }
  }
};

// -------------------------------------------------------------------- plant
// Regularised Coulomb + viscous joint friction (plant_model.JointFriction.torque):
// viscous v + coulomb tanh(v / v_eps), in the order numpy computes it. The simulated
// arm's (Plant) and the controller's own model (control/terms.JointFrictionTerm).
struct JointFrictionModel {
  bool on = false, coulomb = false;
  VectorXd visc, coul;
  double inv_eps = 0.0;
  void init(const py::dict & c, const char * visc_key, const char * coul_key,
            const char * eps_key) {
    on = true;
    visc = get<VectorXd>(c, visc_key);
    coul = get<VectorXd>(c, coul_key);
    inv_eps = get<double>(c, eps_key);
    coulomb = (coul.array() > 0.0).any();
  }
  void torque(const VectorXd & v, VectorXd & out) const {
    out = visc.cwiseProduct(v);
    if (coulomb) {
      for (Eigen::Index i = 0; i < v.size(); ++i) out[i] += std::tanh(v[i] * inv_eps) * coul[i];
    }
  }
};

// pinocchio's AbaWorldConventionForwardStep2 without its "consistent output" (data.oa,
// data.of at the solution, which nothing here reads): the same ddq
struct AbaDdqStep : public pin::fusion::JointUnaryVisitorBase<AbaDdqStep> {
  typedef boost::fusion::vector<const pin::Model &, pin::Data &> ArgsType;
  template <typename JointModel>
  static void algo(const pin::JointModelBase<JointModel> & jmodel,
                   pin::JointDataBase<typename JointModel::JointDataDerived> & jdata,
                   const pin::Model & model, pin::Data & data) {
    typedef typename pin::SizeDepType<JointModel::NV>::template ColsReturn<
        pin::Data::Matrix6x>::Type ColBlock;
    ColBlock J_cols = jmodel.jointCols(data.J);
    const pin::JointIndex i = jmodel.id();
    const pin::JointIndex parent = model.parents[i];
    data.oa_gf[i] += data.oa_gf[parent];
    jmodel.jointVelocitySelector(data.ddq).noalias() =
        jdata.Dinv() * jmodel.jointVelocitySelector(data.u) -
        jdata.UDinv().transpose() * data.oa_gf[i].toVector();
    data.oa_gf[i].toVector().noalias() += J_cols * jmodel.jointVelocitySelector(data.ddq);
  }
};

struct Plant {
  pin::Model model;
  pin::Data data;
  FramePoint point;
  bool plain = true;
  Contact contact;
  MatrixXd J;  // 3 x nv
  Vector3d p = Vector3d::Zero(), pdot = Vector3d::Zero(), f = Vector3d::Zero();
  double delta = 0, ddot = 0;
  VectorXd tau2, a1, a2, a3, a4, v2, v3, v4, q2, q3, q4, qn, dq;
  // the last contact_force was at the state the next step starts from (its first stage)
  bool fresh = false;
  // joint friction of the simulated arm (plant_model.JointFriction): viscous v + coulomb tanh(v/eps)
  JointFrictionModel jf;
  VectorXd jf_t;
  // When set, the next acc() is at the state where the controller just evaluated its
  // model (the same pin.Model, exact measurement): a = M^-1 (tau_eff - h) with the
  // controller's M and h instead of a fresh aba pass (one RK4 stage in four).
  const MatrixXd * M_shared = nullptr;
  const VectorXd * h_shared = nullptr;
  Eigen::LLT<MatrixXd> llt;
  // a moving surface (ttcaf_pin/sim/moving_plant.py, MovingPlant over a MovingSurface):
  // the surface translated by o(t) = a sin(w t), evaluated at every integration stage's
  // time; the contact reads p - o(t) and the velocity relative to it, pdot - o'(t). The
  // clock m_t advances as MovingPlant's (t0 + i h per substep, t + h after a step)
  bool moving = false;
  Vector3d m_a = Vector3d::Zero(), m_o = Vector3d::Zero(), m_od = Vector3d::Zero();
  double m_w = 0.0, m_t = 0.0;

  // MovingSurface.set_time
  void set_time(double t) {
    m_t = t;
    const double sn = std::sin(m_w * t), cs = std::cos(m_w * t);
    const double w = m_w * cs;
    for (int i = 0; i < 3; ++i) {
      m_o[i] = m_a[i] * sn;
      m_od[i] = m_a[i] * w;
    }
  }
  // the contact force at (p, pdot) on the surface at the clock's time; returns delta
  double contact_at(const Vector3d & pp, const Vector3d & pv, Vector3d & fo, double & dd) {
    if (!moving) return contact.force(pp, pv, fo, dd);
    const Vector3d ps(pp[0] - m_o[0], pp[1] - m_o[1], pp[2] - m_o[2]);
    const Vector3d vs(pv[0] - m_od[0], pv[1] - m_od[1], pv[2] - m_od[2]);
    return contact.force(ps, vs, fo, dd);
  }

  void init(const pin::Model & m, int frame) {
    model = m;
    data = pin::Data(model);
    point.init(model, frame);
    int nv = model.nv, nq = model.nq;
    J = MatrixXd::Zero(3, nv);
    for (VectorXd * x : {&tau2, &a1, &a2, &a3, &a4, &v2, &v3, &v4, &dq}) *x = VectorXd::Zero(nv);
    for (VectorXd * x : {&q2, &q3, &q4, &qn}) *x = VectorXd::Zero(nq);
    llt = Eigen::LLT<MatrixXd>(nv);
  }
  void contact_force(const VectorXd & q, const VectorXd & v) {
    pin::computeJointJacobians(model, data, CRef(q));
    point.eval(model, data, v, J, p, pdot);
    delta = contact_at(p, pdot, f, ddot);
  }
  void acc(const VectorXd & q, const VectorXd & v, const VectorXd & tau, VectorXd & out) {
    if (fresh) {
      fresh = false;  // same (q, v): the same numbers, not recomputed
    } else if (M_shared == nullptr) {
      aba_fused(q, v, tau, out);
      return;
    } else {
      contact_force(q, v);
    }
    const VectorXd * t = applied(tau, v);
    if (M_shared != nullptr) {
      out = *t - *h_shared;
      llt.compute(*M_shared);
      llt.solveInPlace(out);
      M_shared = nullptr;
      return;
    }
    out = pin::aba(model, data, CRef(q), CRef(v), CRef(*t), pin::Convention::WORLD);
  }
  // the torque the joints' dynamics sees: tau less the contact's J^T f (in contact) and
  // the joint friction (tau itself when neither applies; else tau2, a member buffer)
  const VectorXd * applied(const VectorXd & tau, const VectorXd & v) {
    const VectorXd * t = &tau;
    if (delta > 0.0) {
      tau2.noalias() = tau - J.transpose() * f;
      t = &tau2;
    }
    if (jf.on) {
      jf.torque(v, jf_t);
      tau2 = *t - jf_t;
      t = &tau2;
    }
    return t;
  }
  // acc at a state nothing was evaluated at: pinocchio's aba (WORLD convention) with the
  // contact terms read between its first pass and its backward pass. That first pass
  // sets the joint placements and the world joint Jacobian columns with the same
  // operations as computeJointJacobians (jcalc, oMi = oMi[parent] liMi, oMi.act(S)), and
  // tau enters only the backward pass: the numbers of contact_force then aba, one
  // kinematics pass fewer (and its last pass skips the solution's body forces, which
  // nothing here reads).
  void aba_fused(const VectorXd & q, const VectorXd & v, const VectorXd & tau, VectorXd & out) {
    typedef pin::impl::AbaWorldConventionForwardStep1<double, 0, pin::JointCollectionDefaultTpl,
                                                      CRef, CRef>
        Pass1;
    typedef pin::impl::AbaWorldConventionBackwardStep<double, 0, pin::JointCollectionDefaultTpl>
        Pass2;
    typedef AbaDdqStep Pass3;
    const CRef qr(q), vr(v);
    const pin::JointIndex nj = static_cast<pin::JointIndex>(model.njoints);
    data.oa_gf[0] = -model.gravity;
    data.of[0].setZero();
    for (pin::JointIndex i = 1; i < nj; ++i)
      Pass1::run(model.joints[i], data.joints[i], Pass1::ArgsType(model, data, qr, vr));
    point.eval(model, data, v, J, p, pdot);
    delta = contact_at(p, pdot, f, ddot);
    const VectorXd * t = applied(tau, v);
    data.u = *t;
    for (pin::JointIndex i = nj - 1; i > 0; --i)
      Pass2::run(model.joints[i], data.joints[i], Pass2::ArgsType(model, data));
    for (pin::JointIndex i = 1; i < nj; ++i)
      Pass3::run(model.joints[i], data.joints[i], Pass3::ArgsType(model, data));
    out = data.ddq;
  }
  void integ(const VectorXd & q, const VectorXd & dv, VectorXd & out) {
    if (plain) {
      out = q + dv;
    } else {
      VectorXd qq = q, dd = dv;  // the precompiled instantiation takes VectorXd
      pin::integrate(model, qq, dd, out);
    }
  }
  // one step of h; q, v updated in place
  void step(VectorXd & q, VectorXd & v, const VectorXd & tau, double h, bool rk4) {
    const double t0 = m_t;  // (a moving surface: MovingPlant.step's stage times)
    if (rk4) {
      const double hh = 0.5 * h;
      if (moving) set_time(t0);
      acc(q, v, tau, a1);
      v2 = v + hh * a1;
      dq = hh * v;
      integ(q, dq, q2);
      if (moving) set_time(t0 + 0.5 * h);
      acc(q2, v2, tau, a2);
      v3 = v + hh * a2;
      dq = hh * v2;
      integ(q, dq, q3);
      if (moving) set_time(t0 + 0.5 * h);
      acc(q3, v3, tau, a3);
      v4 = v + h * a3;
      dq = h * v3;
      integ(q, dq, q4);
      if (moving) set_time(t0 + h);
      acc(q4, v4, tau, a4);
      v2 += v3;
      v2 *= 2.0;
      v2 += v;
      v2 += v4;
      v2 *= h / 6.0;
      a2 += a3;
      a2 *= 2.0;
      a2 += a1;
      a2 += a4;
      a2 *= h / 6.0;
      a2 += v;
      integ(q, v2, qn);
      q = qn;
      v = a2;
    } else {
      if (moving) set_time(t0);
      acc(q, v, tau, a1);
      v2 = v + h * a1;
      dq = h * v2;
      integ(q, dq, qn);
      q = qn;
      v = v2;
    }
    if (moving) set_time(t0 + h);
  }
  // MovingPlant.advance: n steps of h, the clock at t0 + i h before step i
  void advance(VectorXd & q, VectorXd & v, const VectorXd & tau, double h, int n, bool rk4) {
    const double t0 = m_t;
    for (int i = 0; i < n; ++i) {
      if (moving) m_t = t0 + i * h;
      step(q, v, tau, h, rk4);
    }
  }
};

// -------------------------------------------------------------- fuzzy input
struct Input {
  std::vector<double> c, w;  // centres, 1 / sigma
  // normalised memberships mu / sum(mu), log-domain safe
  void memberships(double x, std::vector<double> & out) const {
    const size_t n = c.size();
    out.resize(n);
    double m = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < n; ++i) {
      const double z = (x - c[i]) * w[i];
      out[i] = z * z;
      if (out[i] < m) m = out[i];
    }
    double tot = 0.0;
    for (size_t i = 0; i < n; ++i) {
      out[i] = std::exp(m - out[i]);
      tot += out[i];
    }
    for (size_t i = 0; i < n; ++i) out[i] = out[i] / tot;
  }
};

// A sample outside the joint reference (the Python path raises ReferenceEnded)
struct RefEnded {
  double t;
  long k;
};

// ------------------------------------------------------------------ the run
#include "identification.hpp"

#include "tracking.hpp"

#include "approach.hpp"

#include "corrected.hpp"

#include "measurement.hpp"

// The simulated arm from its export (sim.native.NativeLoop's init_plant dict: model,
// contact point, contact law, surface, joint friction)
void configure_plant(Plant & plant, py::handle plant_model, const py::dict & c) {
  plant.init(model_from(plant_model), get<int>(c, "frame_id"));
  plant.plain = get<bool>(c, "plain");
  Contact & ct = plant.contact;
  ct.kind = get<int>(c, "kind");
  ct.k = get<double>(c, "k");
  ct.b = get<double>(c, "b");
  ct.c15 = get<double>(c, "c15");
  ct.expo = get<double>(c, "exponent");
  ct.friction = get<bool>(c, "friction");
  ct.mu = get<double>(c, "mu");
  ct.visc = get<double>(c, "viscous");
  ct.inv_eps = get<double>(c, "inv_eps");
  ct.surface.init(get<py::dict>(c, "surface"));
  plant.moving = c.contains("motion");  // a moving plane (MovingPlant): its sine, its clock
  if (plant.moving) {
    const py::dict mo = get<py::dict>(c, "motion");
    plant.m_a = get<Vector3d>(mo, "amplitude");
    plant.m_w = get<double>(mo, "w");
    plant.set_time(get<double>(mo, "t"));
  }
  plant.jf = JointFrictionModel();
  if (get<bool>(c, "joint_friction")) plant.jf.init(c, "jf_viscous", "jf_coulomb", "jf_inv_eps");
}

#include "excitation.hpp"

#ifdef TTCAF_PIN_MUJOCO
// MujocoPlant's law_fn: the compiled contact law (ctx: a Contact) at p, pdot; f out
static double mujoco_contact_law(void * ctx, const Vector3d & p, const Vector3d & pdot,
                                 Vector3d & f) {
  double ddot = 0.0;
  return static_cast<Contact *>(ctx)->force(p, pdot, f, ddot);
}
#endif

struct Sim {
  // controller's model and terms
  pin::Model model;
  pin::Data data;
  FramePoint point;
  bool plain = true;
  int nq = 0, nv = 0;
  MatrixXd M, Mdot, B, K, Lam;
  VectorXd h, lam_d;
  bool lam_diag = false;
  MatrixXd J;
  // per joint of the controller's model: tangent index, size, subtree size (for M and g)
  std::vector<int> j_iv, j_nv, j_sub;
  pin::Motion a_gravity = pin::Motion::Zero();  // -gravity: the bias acceleration of g(q)
  Vector3d p = Vector3d::Zero(), pdot = Vector3d::Zero();
  // reference
  RowMat Q, V, A, P;
  double dt = 1e-3, rate = 1e3;
  long last = 0;
  double f_off = 0, f_amp = 0, f_freq = 0;
  VectorXd fd_tab, fdr_tab;  // a tabulated profile (piecewise linear): f_d, its rate per sample
  long k_now = 0;            // the sample of the step being computed
  Vector3d n = Vector3d::Zero();  // task normal
  RowMat normals;  // curved surface: the task's normal at each sample (samples x 3), else empty
  // law
  bool feedforward = false, use_rho = false, kd_identity = true, rho_bound_fe = true;
  Eigen::Matrix3d Kd = Eigen::Matrix3d::Identity();
  double W = 0, rho_max = 1, rho_r_min = 1e-6, rho_gain_max = 0;
  VectorXd limit;
  // the controller's own joint friction model (ctrl_friction): tau += tau_f(v), the
  // observer's input tau_prev = tau - tau_f (Controller.step)
  JointFrictionModel cf;
  VectorXd cf_t;
  bool finite_limit = false;
  double min_limit = 0;
  // force loop (-1: none, 0 spr, 1 ttc, 2 ttca)
  int loop = -1;
  double c0 = 0, k_f = 0, gamma = 0, c_hat = 0, c_min = 0, loop_delta_c = 0, loop_u = 0;
  bool loop_f_n_set = false;
  double loop_f_n = 0;
  VectorXd d_nom, dd_nom;  // reference penetration and rate per sample (loop only)
  bool pen_at_t = false;   // OwnStep: the penetration at the sample's own t is given
  double pen_d = 0, pen_dd = 0;
  // estimator (0 none, 1 fuzzy, 2 momentum, 3 sensor)
  int est = 0;
  Vector3d f_hat = Vector3d::Zero();
  // fuzzy
  double e_pd = 0;
  Vector3d e_n = Vector3d::Zero();
  Input in_delta, in_rate, in_vt;
  int m_comp = 1, n1 = 0, n_rules = 0;
  RowMat phi;   // m x N
  MatrixXd Bf;  // 3 x m
  double fz_step = 0;
  bool gate = false, bounded = false;
  VectorXd lo, hi;
  std::vector<double> ma, mb;
  // momentum
  double K_O = 0, damping = 0;
  VectorXd p_hat, res, beta, tmp;
  bool first = true;
  // est 4 ("momentum-corrected"): the momentum observer (est 2's state above) and its fit
  CorrectedFit mc;
  // sensor
  Vector3d bias = Vector3d::Zero();
  double s_a = 0;
  bool started = false;
  RowMat s_noise;  // (samples x 3) or empty
  // controller state
  VectorXd tau, tau_prev, e, edot, r, u, q_d, v_d;
  bool saturated = false, dfd_set = false;
  double delta_c = 0;
  Vector3d dfd_prev = Vector3d::Zero();
  // plant
  Plant plant;
  bool has_plant = false;
  bool share_terms = false;  // the plant simulates the controller's own model and frame
  bool computed = false;     // compute() already ran at the state of the next step()
  // online contact identification (identification.hpp): the identifier and its law's
  // outer-loop form (the identified law sets the force loop's compliance c0 once trusted)
  bool ident_on = false, id_replaces_rho = false;
  Identifier ident;
  // or the surface tracker (tracking.hpp: "track"), in place of ident
  bool use_tracker = false;
  Tracker tracker;
  // IdentifiedLaw's position (1) and force (2) laws (0: the outer-loop form): its
  // reference penetration, integral, contact search, feed-forward blend, force-law PI
  int id_mode = 0;
  NormalCorr corr;
  RowMat id_path, id_task;  // per sample: path (p, v, a); (f_d, rate, accel, d, d', d'')
  VectorXd grid_d, grid_v, grid_y;  // the prior's grid (BasisIdentifier.move_prior)
  double L_dc = 0, L_dcdot = 0, L_di = 0, L_w = 0, L_if = 0, L_search = 0, L_moved = 0;
  double L_bound = 0, L_kp = 0, L_ki = 0, id_k_i = 0, id_search_rate = 0, delta_ref = 0;
  long L_lost_limit = 1;
  bool id_sig_fhat = true, id_ff_model = true;
  VectorXd a_d;
  // an approach phase in front of tracking (approach.hpp): its own joint reference, the
  // desired force of its phases
  Approach appr;
  // after an approach the tracking plan's tables run on its own clock (t - t_track): Python
  // builds them when the approach hands over (run's status 7, set_tracking), rows from the
  // run's sample tab_k0 (0 without an approach: the tables are per sample of the run)
  bool trk_need = false, trk_ready = false;
  bool id_tracking = false;  // Controller._law_tracking: the identified law took over
  long tab_k0 = 0;
  // a Watchdog around the law (ttcaf_pin/control/watchdog.py): on a sample it refuses
  // (reason 0 invalid sample, 2 refused by the controller: past the reference's end, 3 a
  // non-finite torque) the gravity torque g(q) (hold 0) or the last valid torque (hold 1);
  // the next step's estimator input is the held torque (its tau_measured)
  bool wd_on = false, wd_use_meas = false, wd_have_last = false;
  int wd_hold = 0;
  double wd_timeout = std::numeric_limits<double>::infinity();
  long wd_holds = 0, wd_consecutive = 0;
  std::vector<int> wd_order;  // the reasons in the order they first came (Counter's)
  long wd_count[4] = {0, 0, 0, 0};
  VectorXd wd_tau_meas, wd_tau_last, wd_q_last;
  bool wd_last_held = false;  // the last sample's record is the held one
  int wd_last_reason = 0;
  pin::Data wd_data;

  // the realistic measurement model and the momentum observer's probe (measurement.hpp)
  Measurement meas;
  Probe probe;
  bool id_est_trusted = false;  // (a member: a run resumed after the probe carries it)

  const VectorXd & tau_input() const { return wd_use_meas ? wd_tau_meas : tau_prev; }

  void init(py::handle ctrl_model, py::dict c) {
    model = model_from(ctrl_model);
    data = pin::Data(model);
    point.init(model, get<int>(c, "frame_id"));
    plain = get<bool>(c, "plain");
    nq = model.nq;
    nv = model.nv;
    M = MatrixXd::Zero(nv, nv);
    Mdot = M;
    B = M;
    h = VectorXd::Zero(nv);
    J = MatrixXd::Zero(3, nv);
    j_iv.clear();
    j_nv.clear();
    j_sub.clear();
    for (pin::JointIndex i = 1; i < (pin::JointIndex)model.njoints; ++i) {
      j_iv.push_back(model.joints[i].idx_v());
      j_nv.push_back(model.joints[i].nv());
      j_sub.push_back(data.nvSubtree[i]);
    }
    a_gravity = -model.gravity;
    K = get<MatrixXd>(c, "K");
    Lam = get<MatrixXd>(c, "Lambda");
    lam_diag = get<bool>(c, "lambda_diag");
    lam_d = Lam.diagonal();
    Kd = get<Eigen::Matrix3d>(c, "K_delta");
    kd_identity = get<bool>(c, "K_delta_identity");
    W = get<double>(c, "W");
    rho_max = get<double>(c, "rho_max");
    rho_r_min = get<double>(c, "rho_r_min");
    rho_gain_max = get<double>(c, "rho_gain_max");
    rho_bound_fe = get<bool>(c, "rho_bound_force_error");
    feedforward = get<bool>(c, "feedforward");
    use_rho = get<bool>(c, "use_rho");
    Q = get<RowMat>(c, "Q");
    V = get<RowMat>(c, "V");
    A = get<RowMat>(c, "A");
    P = get<RowMat>(c, "P");
    dt = get<double>(c, "dt");
    rate = 1.0 / dt;
    last = Q.rows() - 1;
    f_off = get<double>(c, "f_offset");
    f_amp = get<double>(c, "f_amplitude");
    f_freq = get<double>(c, "f_frequency");
    n = get<Vector3d>(c, "normal");
    normals = RowMat();
    if (c.contains("normals")) normals = get<RowMat>(c, "normals");
    fd_tab = fdr_tab = VectorXd();
    if (c.contains("fd_values")) {
      fd_tab = get<VectorXd>(c, "fd_values");
      fdr_tab = get<VectorXd>(c, "fd_rates");
    }
    limit = get<VectorXd>(c, "limit");
    cf = JointFrictionModel();
    if (c.contains("ctrl_friction"))
      cf.init(get<py::dict>(c, "ctrl_friction"), "viscous", "coulomb", "inv_eps");
    finite_limit = limit.allFinite();
    min_limit = nv ? limit.minCoeff() : std::numeric_limits<double>::infinity();
    loop = get<int>(c, "loop");
    if (loop >= 0) {
      c0 = get<double>(c, "c0");
      k_f = get<double>(c, "k_f");
      gamma = get<double>(c, "gamma");
      c_hat = get<double>(c, "c_hat");
      c_min = get<double>(c, "c_min");
      loop_delta_c = get<double>(c, "loop_delta_c");
      loop_u = get<double>(c, "loop_u");
      d_nom = get<VectorXd>(c, "d_nom");
      dd_nom = get<VectorXd>(c, "dd_nom");
    }
    est = get<int>(c, "estimator");
    if (est == 1) {
      e_pd = get<double>(c, "est_plane_d");
      e_n = get<Vector3d>(c, "est_normal");
      in_delta.c = get<std::vector<double>>(c, "fz_c0");
      in_delta.w = get<std::vector<double>>(c, "fz_w0");
      in_rate.c = get<std::vector<double>>(c, "fz_c1");
      in_rate.w = get<std::vector<double>>(c, "fz_w1");
      phi = get<RowMat>(c, "phi");
      m_comp = phi.rows();
      n_rules = phi.cols();
      n1 = in_rate.c.size();
      if (m_comp > 1) {
        in_vt.c = get<std::vector<double>>(c, "fz_c2");
        in_vt.w = get<std::vector<double>>(c, "fz_w2");
      }
      Bf = get<MatrixXd>(c, "fz_B");
      fz_step = get<double>(c, "fz_step");
      gate = get<bool>(c, "fz_gate");
      bounded = get<bool>(c, "fz_bounded");
      if (bounded) {
        lo = get<VectorXd>(c, "fz_lo");
        hi = get<VectorXd>(c, "fz_hi");
      }
    } else if (est == 2 || est == 4) {
      if (est == 4) mc.init(model, get<py::dict>(c, "corrected"));
      K_O = get<double>(c, "mo_gain");
      damping = get<double>(c, "mo_damping");
      if (c.contains("mo_probe")) probe.init(get<long>(c, "mo_probe"), nq, nv);
      p_hat = VectorXd::Zero(nv);
      res = p_hat;
      beta = p_hat;
      tmp = p_hat;
      first = true;
    } else if (est == 3) {
      bias = get<Vector3d>(c, "se_bias");
      s_a = get<double>(c, "se_a");
      if (c.contains("se_noise") && !c["se_noise"].is_none()) s_noise = get<RowMat>(c, "se_noise");
      started = false;
    }
    tau = VectorXd::Zero(nv);
    tau_prev = tau;
    e = tau;
    edot = tau;
    r = tau;
    u = tau;
    q_d = Q.row(0).transpose();
    v_d = V.row(0).transpose();
    appr = Approach();
    trk_need = trk_ready = id_tracking = false;
    tab_k0 = 0;
    if (c.contains("approach")) {
      appr.init(get<py::dict>(c, "approach"), Q.rows());
      a_d = VectorXd::Zero(nv);
      const py::dict ac = get<py::dict>(c, "approach");
      trk_need = get<bool>(ac, "tabulated_force") ||
                 (ac.contains("tabulated_normal") && get<bool>(ac, "tabulated_normal"));
    }
    ident_on = c.contains("identifier");
    if (ident_on) {
      const py::dict idd = get<py::dict>(c, "identifier");
      use_tracker = idd.contains("tracker");
      if (use_tracker) {
        tracker.init(idd);
      } else {
        ident.init(idd);
      }
      id_replaces_rho = get<bool>(c, "id_replaces_rho");
      f_hat = get<Vector3d>(c, "id_f_hat");  // the last estimate, the identifier's input
      id_mode = get<int>(c, "id_mode");
      if (id_mode > 0) {
        py::dict l = get<py::dict>(c, "id_law");
        corr.init(model, get<int>(c, "frame_id"), plain, get<Vector3d>(l, "normal"),
                  get<VectorXd>(l, "corr_dq"));
        id_path = get<RowMat>(l, "path");
        id_task = get<RowMat>(l, "task");
        grid_d = get<VectorXd>(l, "grid_d");
        grid_v = get<VectorXd>(l, "grid_v");
        grid_y = get<VectorXd>(l, "grid_y");
        L_dc = get<double>(l, "delta_c");
        L_dcdot = get<double>(l, "delta_c_dot");
        L_di = get<double>(l, "delta_i");
        L_w = get<double>(l, "w");
        L_if = get<double>(l, "i_f");
        L_search = get<double>(l, "search");
        L_moved = get<double>(l, "moved");
        L_bound = get<double>(l, "bound");
        L_lost_limit = get<long>(l, "lost_limit");
        L_kp = get<double>(l, "force_k_p");
        L_ki = get<double>(l, "force_k_i");
        id_k_i = get<double>(l, "k_i");
        id_search_rate = get<double>(l, "search_rate");
        id_sig_fhat = get<bool>(l, "signal_is_estimate");
        id_ff_model = get<bool>(l, "feedforward_model");
        if (l.contains("tracking")) id_tracking = get<bool>(l, "tracking");
        a_d = VectorXd::Zero(nv);
      }
    }
    wd_on = c.contains("watchdog");
    if (wd_on) {
      py::dict w = get<py::dict>(c, "watchdog");
      wd_hold = get<int>(w, "hold");
      wd_timeout = get<double>(w, "timeout");
      wd_q_last = get<VectorXd>(w, "q_last");
      wd_have_last = get<bool>(w, "have_last");
      wd_tau_last = wd_have_last ? get<VectorXd>(w, "tau_last") : VectorXd::Zero(nv);
      wd_data = pin::Data(model);
      wd_holds = wd_consecutive = 0;
      wd_order.clear();
      for (long & x : wd_count) x = 0;
      wd_use_meas = wd_last_held = false;
    }
    if (appr.on && ((ident_on && id_mode > 0) || loop >= 0)) trk_need = true;
    if (c.contains("tracking")) set_tracking(get<py::dict>(c, "tracking"));
  }

  // The tracking plan's tables after an approach (native_spec.tracking_spec): the sample
  // of their first row, the profile's f_d and rate, the identified law's and the force
  // loop's tables (each only when the run has it)
  void set_tracking(const py::dict & c) {
    tab_k0 = get<long>(c, "k0");
    if (c.contains("fd_values")) {
      fd_tab = get<VectorXd>(c, "fd_values");
      fdr_tab = get<VectorXd>(c, "fd_rates");
    }
    if (c.contains("id_task")) {
      id_task = get<RowMat>(c, "id_task");
      id_path = get<RowMat>(c, "id_path");
    }
    if (c.contains("d_nom")) {
      d_nom = get<VectorXd>(c, "d_nom");
      dd_nom = get<VectorXd>(c, "dd_nom");
    }
    if (c.contains("normals")) normals = get<RowMat>(c, "normals");  // a curved surface's
    trk_ready = true;
  }

  // The approach hands over to tracking at t and the tables are not there yet
  bool tracking_due(double t) const {
    return trk_need && !trk_ready && appr.phase == 1 && t >= appr.t_track - 1e-12;
  }

  // a per-sample table's row of the run's sample ks (its first row: sample tab_k0)
  long row(long ks, long rows) const {
    return std::min<long>(std::max<long>(ks - tab_k0, 0), rows - 1);
  }

#ifdef TTCAF_PIN_MUJOCO
  MujocoPlant mj;  // on: MuJoCo is the plant (init_mujoco), the own plant its surface only
#endif
  // the plant's f, p, delta at (q, v): the own plant's or MuJoCo's
  void plant_contact(const VectorXd & q, const VectorXd & v) {
#ifdef TTCAF_PIN_MUJOCO
    if (mj.on) {
      mj.contact_force(q, v, plant.f, plant.p, plant.contact.surface);
      Vector3d nl;
      plant.delta = plant.contact.surface.local(plant.p, nl);
      return;
    }
#endif
    plant.contact_force(q, v);
  }
  // n plant steps of h seconds under tau (q, v in place)
  void plant_advance(VectorXd & q, VectorXd & v, const VectorXd & tau, double h, int n,
                     bool rk4) {
#ifdef TTCAF_PIN_MUJOCO
    if (mj.on) {
      mj.advance(q, v, tau, h, n);
      return;
    }
#endif
    plant.advance(q, v, tau, h, n, rk4);  // (a moving plane's clock with it)
  }

  void init_plant(py::handle plant_model, py::dict c) {
    configure_plant(plant, plant_model, c);
    share_terms = get<bool>(c, "share_terms");
    has_plant = true;
  }

  // Robot.compute's M, h = C v + g, Mdot = C + C^T and contact-point terms, from one
  // computeCoriolisMatrix pass. That pass leaves what crba and computeGeneralizedGravity
  // would recompute: the world joint Jacobian columns S_i (data.J), the composite
  // inertias Ic_i (data.oYcrb) and Ic_i S_i (data.Ag), all in the world frame. So
  //   M(i, subtree(i)) = S_i^T (Ic_j S_j)_{j in subtree(i)}   (crba, world convention),
  //   plus the armature on the diagonal
  //   g_i = S_i^T Ic_i (-gravity)                             (rnea at v = a = 0)
  // The Python reference calls crba and computeGeneralizedGravity; test_native compares.
  void compute(const VectorXd & q, const VectorXd & v) {
    pin::computeCoriolisMatrix(model, data, CRef(q), CRef(v));
    h.noalias() = data.C * v;
    for (size_t k = 0; k < j_iv.size(); ++k) {
      const int iv = j_iv[k], nvj = j_nv[k];
      const auto S = data.J.middleCols(iv, nvj);
      M.block(iv, iv, nvj, j_sub[k]).noalias() = S.transpose() * data.Ag.middleCols(iv, j_sub[k]);
      const pin::Force fg = data.oYcrb[k + 1] * a_gravity;
      h.segment(iv, nvj).noalias() += S.transpose() * fg.toVector();
    }
    M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
    M.diagonal() += model.armature;  // as crba (rotor inertia; aba adds it too)
    Mdot = data.C + data.C.transpose();
    point.eval(model, data, v, J, p, pdot);
  }

  double fd_value(double t) const {
    if (appr.on && !(fd_tab.size() && t >= appr.t_track)) {
      double f, rt;
      appr.force(t, f_off, f_amp, f_freq, f, rt);
      return f;
    }
    if (fd_tab.size()) return fd_tab[row(k_now, fd_tab.size())];
    return f_off + f_amp * std::sin(2.0 * M_PI * f_freq * t);
  }
  double fd_rate(double t) const {
    if (appr.on && !(fdr_tab.size() && t >= appr.t_track)) {
      double f, rt;
      appr.force(t, f_off, f_amp, f_freq, f, rt);
      return rt;
    }
    if (fdr_tab.size()) return fdr_tab[row(k_now, fdr_tab.size())];
    const double w = 2.0 * M_PI * f_freq;
    return f_amp * w * std::cos(w * t);
  }

  void fuzzy_update() {
    const double delta = e_pd - (p[0] * e_n[0] + p[1] * e_n[1] + p[2] * e_n[2]);
    if (gate && delta <= 0.0) {
      f_hat.setZero();
      return;
    }
    Vector3d Jr = J * r;
    f_hat.setZero();
    for (int c = 0; c < m_comp; ++c) {
      double x1;
      const Input * second = &in_rate;
      if (c == 0) {
        x1 = -(pdot[0] * e_n[0] + pdot[1] * e_n[1] + pdot[2] * e_n[2]);
      } else {
        x1 = Bf.col(c).dot(pdot);
        second = &in_vt;
      }
      in_delta.memberships(delta, ma);
      second->memberships(x1, mb);
      const int nb = static_cast<int>(mb.size());
      double comp = 0.0;
      for (size_t i = 0; i < ma.size(); ++i) {
        double row = 0.0;
        for (int j = 0; j < nb; ++j) row += phi(c, i * nb + j) * mb[j];
        comp += ma[i] * row;
      }
      f_hat += Bf.col(c) * comp;
      const double s = fz_step * Bf.col(c).dot(Jr);
      for (size_t i = 0; i < ma.size(); ++i) {
        const double as = ma[i] * s;
        for (int j = 0; j < nb; ++j) phi(c, i * nb + j) += as * mb[j];
      }
    }
    if (bounded) {
      for (int c = 0; c < m_comp; ++c)
        for (int i = 0; i < n_rules; ++i) phi(c, i) = std::min(std::max(phi(c, i), lo[c]), hi[c]);
    }
  }

  void momentum_update(const VectorXd & v, const VectorXd & tau_in) {
    if (first) {
      p_hat.noalias() = M * v;
      res.setZero();
      first = false;
    } else {
      tmp = tau_in - beta;
      tmp += res;
      tmp *= dt;
      p_hat += tmp;
      tmp.noalias() = M * v;
      res = tmp - p_hat;
      res *= K_O;
    }
    tmp.noalias() = Mdot * v;
    beta = h - tmp;
    Eigen::Matrix3d Am = J * J.transpose();
    Am.diagonal().array() += damping;
    Vector3d Jr = J * res;
    f_hat = -Am.partialPivLu().solve(Jr);
  }

  void sensor_update(long k, const Vector3d & fm) {
    Vector3d uu = fm + bias;
    if (s_noise.rows() > 0) uu += s_noise.row(k).transpose();
    if (!started || s_a == 0.0) {
      f_hat = uu;
      started = true;
    } else {
      f_hat *= s_a;
      f_hat += (1.0 - s_a) * uu;
    }
  }

  double rho_r(double t) {
    const double n0 = n[0], n1_ = n[1], n2 = n[2];
    const double fd = fd_value(t);
    const double h0 = f_hat[0], h1 = f_hat[1], h2 = f_hat[2];
    const double d0 = -n0 * fd - h0, d1 = -n1_ * fd - h1, d2 = -n2 * fd - h2;
    double e0, e1, e2;
    if (!dfd_set) {
      const double rt = fd_rate(t);
      e0 = -n0 * rt;
      e1 = -n1_ * rt;
      e2 = -n2 * rt;
    } else {
      e0 = (d0 - dfd_prev[0]) * rate;
      e1 = (d1 - dfd_prev[1]) * rate;
      e2 = (d2 - dfd_prev[2]) * rate;
    }
    dfd_prev = Vector3d(d0, d1, d2);
    dfd_set = true;
    const double rr = r.dot(r);
    if (rr < rho_r_min * rho_r_min) return 0.0;
    double num;
    if (kd_identity) {
      num = e0 * d0 + e1 * d1 + e2 * d2 + W;
    } else {
      num = Vector3d(e0, e1, e2).dot(Kd * Vector3d(d0, d1, d2)) + W;
    }
    const double mag = std::abs(num) / std::sqrt(rr);
    double bound = rho_max;
    if (rho_bound_fe) {
      VectorXd Jd = J.transpose() * Vector3d(d0, d1, d2);
      bound = std::min(bound, std::sqrt(Jd.dot(Jd)));
    }
    double scale = num / rr;
    if (mag > bound) scale *= bound / mag;
    if (std::abs(scale) > rho_gain_max) scale = std::copysign(rho_gain_max, scale);
    return scale;
  }

  void shifted_reference(double t, long ks, VectorXd & qd, VectorXd & vd) {
    const double fd = fd_value(t), fdr = fd_rate(t);
    const double f_n = loop_f_n_set ? loop_f_n : fd;
    // ForceLoop.update
    const double e_f = f_n - fd;
    const double fb = -k_f * c0 * e_f;
    double uu;
    if (loop == 0) {
      uu = fb;
    } else if (loop == 1) {
      uu = c0 * fdr + fb;
    } else {
      uu = c_hat * fdr + fb;
      c_hat = std::max(c_min, c_hat - dt * gamma * fdr * e_f);
    }
    const double dc = loop_delta_c;
    loop_u = uu;
    loop_delta_c += dt * uu;
    delta_c = dc;
    double dn = pen_d, ddn = pen_dd;
    if (!pen_at_t) {
      const long kk = row(ks, d_nom.size());
      dn = d_nom[kk];
      ddn = dd_nom[kk];
    }
    Eigen::JacobiSVD<MatrixXd> svd(J, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const VectorXd & s = svd.singularValues();
    const double cut = 1e-8 * (s.size() ? s.maxCoeff() : 0.0);
    VectorXd sinv = VectorXd::Zero(s.size());
    for (int i = 0; i < s.size(); ++i)
      if (s[i] > cut) sinv[i] = 1.0 / s[i];
    VectorXd col = svd.matrixV() * (sinv.asDiagonal() * (svd.matrixU().transpose() * (-n)));
    VectorXd dq = col * (dc - dn);
    if (plain) {
      qd = qd + dq;
    } else {
      VectorXd out(nq);
      pin::integrate(model, qd, dq, out);
      qd = out;
    }
    vd = vd + col * (loop_u - ddn);
  }

  // IdentifiedLaw.reference (position / force law): sample k of the plan, ks of the tables
  void id_move(Identifier & id, double shift) { id_move_prior(id, grid_d, grid_v, grid_y, shift); }
  void id_move(Tracker & id, double shift) { id.move_prior(shift); }
  template <class Id>
  void identified_reference(Id & ident, long k, long ks) {
    const long kt = row(ks, id_task.rows());
    const double fd = id_task(kt, 0), fd_dot = id_task(kt, 1), fd_dd = id_task(kt, 2);
    const double d_nom = id_task(kt, 3), dd_nom = id_task(kt, 4), ddd_nom = id_task(kt, 5);
    const double tc = ident.time_constant;
    double target, rate_t, acc_t;
    if (ident.trusted) {
      target = ident.inverse(fd, L_dc, L_dcdot);
      const double kk = ident.slope(target);
      const double hh = 1e-3 * std::abs(target) + 1e-9;
      const double k2 = (ident.slope(target + hh) - ident.slope(target - hh)) / (2.0 * hh);
      rate_t = fd_dot / kk;
      acc_t = (fd_dd - k2 * rate_t * rate_t) / kk;
      rate_t += ident.surface_rate();  // a tracked moving surface (0: a BasisIdentifier)
      acc_t += ident.surface_accel();
    } else {
      if (id_search_rate > 0.0 && !ident.contact && ident.lost > L_lost_limit && fd > 0.0) {
        L_search += dt * id_search_rate;
      } else if (ident.contact && L_search != L_moved) {
        id_move(ident, L_search);
        L_moved = L_search;
      }
      target = d_nom + L_search;
      rate_t = dd_nom;
      acc_t = ddd_nom;
    }
    L_dcdot = rate_t + (target - L_dc) / tc;
    double di_dot = 0.0;
    if (ident.trusted && id_mode == 1 && id_k_i > 0.0 && ident.contact) {
      const double dm = ident.d_meas;
      const double e_f = fd - ident.force(dm, ident.v_meas);
      di_dot = id_k_i * e_f / ident.slope(dm);
      const double nd = L_di + dt * di_dot;
      if (std::abs(nd) > L_bound) di_dot = 0.0;
    }
    delta_ref = L_dc + L_di;
    const double rate_ = L_dcdot + di_dot;
    L_dc += dt * L_dcdot;
    L_di += dt * di_dot;
    const long kp = row(ks, id_path.rows());
    const Vector3d pp = id_path.row(kp).segment<3>(0).transpose();
    const Vector3d pv = id_path.row(kp).segment<3>(3).transpose();
    const Vector3d pa = id_path.row(kp).segment<3>(6).transpose();
    corr.solve(model, Q.row(k), V.row(k), A.row(k), pp, pv, pa, delta_ref, rate_, acc_t, q_d,
               v_d, a_d);
  }

  // IdentifiedLaw.feedforward: the force fed forward in place of the estimate
  template <class Id>
  Vector3d identified_feedforward(Id & ident, long ks) {
    // along the identifier's estimated normal when it has one (an unknown surface)
    const Vector3d * fnp = ident.force_normal();
    const Vector3d nn = fnp ? *fnp : corr.n;
    const double f_hat_n = -(f_hat[0] * nn[0] + f_hat[1] * nn[1] + f_hat[2] * nn[2]);
    const double tc = ident.time_constant;
    double f_n;
    if (id_mode == 2) {
      const long kt = row(ks, id_task.rows());
      const double fd = id_task(kt, 0);
      double sig = id_sig_fhat ? f_hat_n : ident.y;
      if (ident.trusted && id_ff_model) {
        L_w += dt / tc * (1.0 - L_w);
        const double f_model = std::max(ident.force(ident.d_meas, ident.v_meas), 0.0);
        sig = L_w * f_model + (1.0 - L_w) * sig;
      }
      const double e_ = fd - sig;
      f_n = fd + L_kp * e_ + L_if;
      L_if += dt * L_ki * e_;
    } else {
      if (!ident.trusted || !id_ff_model) return f_hat;
      L_w += dt / tc * (1.0 - L_w);
      const double f_model = std::max(ident.force(ident.d_meas, ident.v_meas), 0.0);
      f_n = L_w * f_model + (1.0 - L_w) * f_hat_n;
    }
    Vector3d out = nn * (f_hat_n - f_n);
    out += f_hat;
    return out;
  }

  // Controller._law_after_approach: the law's reference once the approach has handed
  // over to tracking (the plan's sample and the path on the clock t - t_track, the tables
  // set_tracking's; the law's penetration command started where the ramp ended, moved by
  // the re-anchoring's shift on an unknown surface: IdentifiedLaw.start_tracking)
  template <class Id>
  void law_after_approach(Id & ident, double t, long ks) {
    const double t_rel = t - appr.t_track;
    const long kr = std::min<long>(std::max<long>(static_cast<long>(t_rel * rate + 0.5), 0), last);
    if (!id_tracking) {
      const long kt = row(ks, id_task.rows());
      double d = id_task(kt, 3);
      const double dd = id_task(kt, 4);
      const double shift = appr.shift;
      if (shift != 0.0) {
        d += shift;
        L_search = L_moved = shift;
        id_move(ident, shift);
      }
      L_dc = d;
      L_dcdot = dd;
      L_di = 0.0;
      corr.dq.setZero();
      id_tracking = true;
    }
    identified_reference(ident, kr, ks);
  }

  // Controller.step for the built-in laws; k: sample index of t (for per-sample tables)
  const VectorXd & step(double t, long ks, const VectorXd & q, const VectorXd & v,
                        const Vector3d & fm) {
    k_now = ks;
    if (computed) {
      computed = false;  // run() evaluated the terms at this (q, v) already
    } else {
      compute(q, v);
    }
    bool law_ref = false;  // the identified law's or the approach's (q_d, v_d, a_d)
    long k = 0;
    if (appr.on) {  // ApproachReference.joint_reference (no reference end: it clamps)
      appr.reference(t, model, plain, Q, V, A, P, q_d, v_d, a_d);
      law_ref = true;
      if (appr.phase == 2 && trk_need && !trk_ready)
        throw std::runtime_error("native: the approach handed over without its tracking tables");
    } else {
      const double x = t * rate + 0.5;  // the nearest sample (JointTrajectory.index)
      k = static_cast<long>(x);
      if (k > last || x < 0.0) throw RefEnded{t, k};  // as Controller._past_end: no clamp
      q_d = Q.row(k).transpose();
      v_d = V.row(k).transpose();
    }
    if (ident_on) {  // IdentifiedLaw.observe, then (with a force loop) its compliance
      if (use_tracker) {
        tracker.update(t, M, Mdot, h, J, p, pdot, v, tau_input(), f_hat, fm);
      } else {
        ident.update(t, M, Mdot, h, J, p, pdot, v, tau_input(), f_hat, fm);
      }
      const bool trusted = use_tracker ? tracker.trusted : ident.trusted;
      if (trusted && !id_replaces_rho) id_replaces_rho = true;
      if (loop >= 0) {
        if (trusted)
          c0 = 1.0 / (use_tracker ? tracker.slope(loop_delta_c) : ident.slope(loop_delta_c));
      } else if (id_mode > 0 && !appr.on) {
        if (use_tracker) {
          identified_reference(tracker, k, ks);
        } else {
          identified_reference(ident, k, ks);
        }
        delta_c = delta_ref;
        law_ref = true;
      } else if (id_mode > 0 && appr.phase == 2) {  // Controller._law_after_approach
        if (use_tracker) {
          law_after_approach(tracker, t, ks);
        } else {
          law_after_approach(ident, t, ks);
        }
        delta_c = delta_ref;
      }
    }
    if (loop >= 0 && (!appr.on || appr.phase == 2)) shifted_reference(t, ks, q_d, v_d);
    if (plain) {
      e = q_d - q;
    } else {
      VectorXd qq = q;
      pin::difference(model, qq, q_d, e);
    }
    edot = v_d - v;
    if (lam_diag) {
      r = edot + lam_d.cwiseProduct(e);
      if (law_ref) {
        u = a_d + lam_d.cwiseProduct(edot);
      } else {
        u = A.row(k).transpose() + lam_d.cwiseProduct(edot);
      }
    } else {
      r = edot + Lam * e;
      if (law_ref) {
        u = a_d + Lam * edot;
      } else {
        u = A.row(k).transpose() + Lam * edot;
      }
    }
    if (est == 1) {
      fuzzy_update();
    } else if (est == 2) {
      momentum_update(v, tau_input());
    } else if (est == 4) {  // the observer, then its model-error fit (measured q, v)
      momentum_update(v, tau_input());
      mc.update(model, q, v, J, res, f_hat);
    } else if (est == 3) {
      sensor_update(ks, fm);
    } else {
      f_hat.setZero();
    }
    if (normals.rows() > 0) {  // the force acts along the local normal at t (Controller.step)
      n = normals.row(row(ks, normals.rows())).transpose();
    }
    B = 0.5 * Mdot;
    B += K;
    tau.noalias() = M * u;
    tau += h;
    tau.noalias() += B * r;
    if (appr.on) appr.f_n_hat = -f_hat.dot(n);  // the phase switch's input, next sample
    if (feedforward) {
      if (ident_on && id_mode > 0 && (appr.on ? id_tracking : law_ref)) {
        const Vector3d ffv = use_tracker ? identified_feedforward(tracker, ks)
                                      : identified_feedforward(ident, ks);
        tau.noalias() += J.transpose() * ffv;
      } else {
        tau.noalias() += J.transpose() * f_hat;
      }
    }
    if (use_rho && !(ident_on && id_replaces_rho)) {
      const double rho = rho_r(t);
      if (rho != 0.0) tau += rho * r;
    }
    if (loop >= 0) {
      loop_f_n = -f_hat.dot(n);
      loop_f_n_set = true;
    }
    if (est == 4) tau += mc.model_torque;  // the fitted model error (ModelTorque)
    if (cf.on) {
      cf.torque(v, cf_t);
      tau += cf_t;
    }
    if (finite_limit) {
      const double peak = tau.cwiseAbs().maxCoeff();
      saturated = peak > min_limit && (tau.cwiseAbs().array() > limit.array()).any();
      if (saturated) tau = tau.cwiseMax(-limit).cwiseMin(limit);
    }
    tau_prev = tau;
    if (cf.on) tau_prev -= cf_t;
    return tau;
  }

  // ContactIdentifier.recorder's row j: the estimates every record_every rows and at the
  // last one (held in between; L_id[7..9] the normal's when logged), id_force, delta_c
  template <class Id>
  void record(Id & id, double * est_v, long j, long id_rows, const std::vector<double *> & L_id,
              bool * L_idt) {
    if (j % id.record_every == 0 || j == id_rows - 1 || !id.have_est) {
      id.estimates(est_v);
      id_est_trusted = id.trusted;
      id.have_est = true;
    }
    for (int i = 0; i < 5; ++i) L_id[i][j] = est_v[i];
    for (size_t i = 7; i < L_id.size(); ++i) L_id[i][j] = est_v[i - 2];
    L_idt[j] = id_est_trusted;
    if (id.trusted) L_id[5][j] = std::max(id.force(id.d_meas, id.v_meas), 0.0);
    L_id[6][j] = delta_c;
  }

  // The whole simulate() loop from sample k0 (log row j0). Returns (status, t, value,
  // rows, q, v): status 0 ok, 1 position error, 2 non-finite state, 3 joint speed, 4 past
  // the joint reference, 5 watchdog timeout, 6 the probe is full, 7 an approach hands over
  // to tracking and needs its tables (6, 7: value is the sample to resume at, q and v its
  // state; set_tracking, then run again from there).
  py::tuple run(VectorXd q, VectorXd v, long n_steps, long every, double hstep, int sub,
                bool rk4, double max_speed, double max_perr, py::object noise_obj,
                py::dict log, py::object id_log_obj, long k0, long j0) {
    if (!has_plant) throw std::runtime_error("native: no plant");
    auto L_q = log["q"].cast<py::array_t<double, py::array::c_style>>();
    auto L_v = log["v"].cast<py::array_t<double, py::array::c_style>>();
    auto L_tau = log["tau"].cast<py::array_t<double, py::array::c_style>>();
    auto L_qd = log["q_d"].cast<py::array_t<double, py::array::c_style>>();
    auto L_vd = log["v_d"].cast<py::array_t<double, py::array::c_style>>();
    auto L_e = log["e"].cast<py::array_t<double, py::array::c_style>>();
    auto L_ed = log["edot"].cast<py::array_t<double, py::array::c_style>>();
    auto L_p = log["p"].cast<py::array_t<double, py::array::c_style>>();
    auto L_f = log["f"].cast<py::array_t<double, py::array::c_style>>();
    auto L_fh = log["f_hat"].cast<py::array_t<double, py::array::c_style>>();
    auto L_delta = log["delta"].cast<py::array_t<double, py::array::c_style>>();
    auto L_sat = log["saturated"].cast<py::array_t<bool, py::array::c_style>>();
    double *pq = L_q.mutable_data(), *pv = L_v.mutable_data(), *ptau = L_tau.mutable_data();
    double *pqd = L_qd.mutable_data(), *pvd = L_vd.mutable_data(), *pe = L_e.mutable_data();
    double *ped = L_ed.mutable_data(), *pp = L_p.mutable_data(), *pf = L_f.mutable_data();
    double *pfh = L_fh.mutable_data(), *pdl = L_delta.mutable_data();
    bool * psat = L_sat.mutable_data();
    const bool noisy = !noise_obj.is_none();
    const bool exact = !noisy && !meas.on;  // the controller sees the true state
    RowMat noise;  // (n_steps + 1) x (nq-tangent nv for q, nv for v)
    if (noisy) noise = noise_obj.cast<RowMat>();
    const bool lim_finite = (limit.array().abs() < std::numeric_limits<double>::infinity()).any();
    const double lim_min = nv ? limit.minCoeff() : std::numeric_limits<double>::infinity();
    VectorXd qm(nq), vm(nv), tq(nv), dq(nv), tau_c(nv);
    // the identifier's recorder (ContactIdentifier.recorder): its estimates every
    // record_every rows and at the last one (held in between), id_force every row
    const bool id_rec = ident_on && !id_log_obj.is_none();
    std::vector<double *> L_id;
    bool * L_idt = nullptr;
    long id_rows = 0;
    if (id_rec) {
      py::dict il = id_log_obj.cast<py::dict>();
      for (const char * key : {"id_stiffness", "id_surface_offset", "id_exponent", "id_damping",
                               "id_residual", "id_force", "delta_c"}) {
        auto arr = il[key].cast<py::array_t<double, py::array::c_style>>();
        L_id.push_back(arr.mutable_data());
        id_rows = arr.size();
      }
      L_idt = il["id_trusted"].cast<py::array_t<bool, py::array::c_style>>().mutable_data();
      if (il.contains("id_normal_x"))  // the tracker's estimated normal (estimate_normal)
        for (const char * key : {"id_normal_x", "id_normal_y", "id_normal_z"})
          L_id.push_back(il[key].cast<py::array_t<double, py::array::c_style>>().mutable_data());
    }
    if (k0 == 0) id_est_trusted = false;
    long j = j0;
    for (long k = k0; k <= n_steps; ++k) {
      const double t = k * dt;
      if (probe.stop()) return py::make_tuple(6, t, static_cast<double>(k), j, q, v);
      if (tracking_due(t)) return py::make_tuple(7, t, static_cast<double>(k), j, q, v);
      if (share_terms && exact) {
        // the law sees the true state through the plant's own model: its one
        // kinematics pass gives the plant's contact point terms too
        compute(q, v);
        computed = true;
        plant.J = J;
        plant.p = p;
        plant.pdot = pdot;
        plant.delta = plant.contact_at(p, pdot, plant.f, plant.ddot);
      } else {
        plant_contact(q, v);
      }
      plant.fresh = false;
      const Vector3d fk = plant.f, pk = plant.p;
      const double dk = plant.delta;
      if (k % 10 == 0) {
        // with an approach: its reference point of the previous sample (task.p_ref)
        Vector3d d = pk - (appr.on ? appr.p_ref
                                   : Vector3d(P.row(std::min(k, (long)P.rows() - 1)).transpose()));
        const double pe_ = std::sqrt(d.dot(d));
        if (pe_ > max_perr) return py::make_tuple(1, t, pe_, j, q, v);
      }
      const VectorXd * qc = &q;
      const VectorXd * vc = &v;
      if (noisy) {
        dq = noise.row(k).head(nv).transpose();
        if (plain) {
          qm = q + dq;
        } else {
          pin::integrate(model, q, dq, qm);
        }
        vm = v + noise.row(k).tail(nv).transpose();
        qc = &qm;
        vc = &vm;
      } else if (meas.on) {
        meas.measure(model, k, q, v);
        qc = &meas.qm;
        vc = &meas.vm;
      }
      int held = -1;  // Watchdog.step: the reason of a held sample
      if (wd_on && !(std::isfinite(qc->dot(*qc)) && std::isfinite(vc->dot(*vc)))) {
        held = 0;
        computed = false;
      } else {
        try {
          tau_c = step(t, k, *qc, *vc, fk);
          if (probe.n) probe.record(t, *qc, *vc);
        } catch (const RefEnded & end) {
          if (!wd_on) return py::make_tuple(4, end.t, static_cast<double>(end.k), j, q, v);
          held = 2;
        }
        if (held < 0 && wd_on && !std::isfinite(tau_c.dot(tau_c))) held = 3;
      }
      bool sat = saturated;
      if (held >= 0) {  // Watchdog._hold
        ++wd_holds;
        ++wd_consecutive;
        if (wd_count[held]++ == 0) wd_order.push_back(held);
        wd_last_reason = held;
        if (wd_consecutive * dt > wd_timeout + 1e-12)
          return py::make_tuple(5, t, static_cast<double>(held), j, q, v);
        if (wd_hold == 1 && wd_have_last) {
          tau_c = wd_tau_last;
        } else {
          pin::computeGeneralizedGravity(model, wd_data, held == 0 ? CRef(wd_q_last) : CRef(*qc));
          tau_c = wd_data.g;
        }
        wd_tau_meas = tau_c;
        wd_use_meas = true;
        wd_last_held = true;
        sat = false;
      } else if (wd_on) {
        wd_q_last = *qc;
        if (wd_hold == 1) {
          wd_tau_last = tau_c;
          wd_have_last = true;
        }
        wd_consecutive = 0;
        wd_use_meas = wd_last_held = false;
      }
      if (lim_finite && tau_c.cwiseAbs().maxCoeff() > lim_min) {
        if ((tau_c.cwiseAbs().array() > limit.array()).any()) {
          tau_c = tau_c.cwiseMax(-limit).cwiseMin(limit);
          sat = true;
        }
      }
      if (k % every == 0) {
        Eigen::Map<VectorXd>(pq + j * nq, nq) = q;
        Eigen::Map<VectorXd>(pv + j * nv, nv) = v;
        Eigen::Map<VectorXd>(ptau + j * nv, nv) = tau_c;
        Eigen::Map<VectorXd>(pqd + j * nq, nq) = q_d;
        Eigen::Map<VectorXd>(pvd + j * nv, nv) = v_d;
        Eigen::Map<VectorXd>(pe + j * nv, nv) = e;
        Eigen::Map<VectorXd>(ped + j * nv, nv) = edot;
        Eigen::Map<Vector3d>(pf + j * 3) = fk;
        Eigen::Map<Vector3d>(pfh + j * 3) = f_hat;
        Eigen::Map<Vector3d>(pp + j * 3) = pk;
        pdl[j] = dk;
        psat[j] = sat;
        if (id_rec) {
          if (use_tracker) {
            record(tracker, tracker.est_v, j, id_rows, L_id, L_idt);
          } else {
            record(ident, ident.est, j, id_rows, L_id, L_idt);
          }
        }
        ++j;
      }
      if (k == n_steps) break;
      plant.fresh = true;  // the sample's contact terms are the first stage's
      if (share_terms && exact) {  // and so are the controller's M and h
        plant.M_shared = &M;
        plant.h_shared = &h;
      }
      plant_advance(q, v, tau_c, hstep, sub, rk4);
      if (!(v.allFinite() && q.allFinite())) return py::make_tuple(2, t + dt, 0.0, j, q, v);
      const double vmax = v.cwiseAbs().maxCoeff();
      if (vmax > max_speed) return py::make_tuple(3, t + dt, vmax, j, q, v);
    }
    return py::make_tuple(0, n_steps * dt, 0.0, j, q, v);
  }

  py::dict state() const {
    py::dict d;
    d["tau_prev"] = tau_prev;
    if (cf.on) d["tau"] = tau;  // (tau_prev lacks the friction model's torque)
    d["f_hat"] = f_hat;
    d["e"] = e;
    d["edot"] = edot;
    d["r"] = r;
    d["q_d"] = q_d;
    d["v_d"] = v_d;
    d["saturated"] = saturated;
    d["delta_c"] = delta_c;
    if (appr.on) d["approach"] = appr.state();
    if (wd_on) {
      py::dict w;
      w["holds"] = wd_holds;
      w["consecutive"] = wd_consecutive;
      py::list reasons;
      for (int r : wd_order) reasons.append(py::make_tuple(r, wd_count[r]));
      w["reasons"] = reasons;
      w["q_last"] = wd_q_last;
      w["have_last"] = wd_have_last;
      w["tau_last"] = wd_tau_last;
      w["last_held"] = wd_last_held;
      w["last_reason"] = wd_last_reason;
      w["held_tau"] = wd_tau_meas;
      d["watchdog"] = w;
    }
    if (ident_on) {
      d["identifier"] = use_tracker ? tracker.state() : ident.state();
      d["id_replaces_rho"] = id_replaces_rho;
      if (id_mode > 0) {
        py::dict l;
        l["delta_c"] = L_dc;
        l["delta_c_dot"] = L_dcdot;
        l["delta_i"] = L_di;
        l["w"] = L_w;
        l["i_f"] = L_if;
        l["search"] = L_search;
        l["moved"] = L_moved;
        l["delta_ref"] = delta_ref;
        l["corr_dq"] = corr.dq;
        l["tracking"] = id_tracking;
        d["id_law"] = l;
      }
    }
    if (loop >= 0) {
      d["c0"] = c0;
      d["loop_delta_c"] = loop_delta_c;
      d["loop_u"] = loop_u;
      d["c_hat"] = c_hat;
    }
    if (est == 1) d["phi"] = MatrixXd(phi);
    if (est == 2 || est == 4) {
      d["p_hat"] = p_hat;
      d["residual"] = res;
      d["beta"] = beta;
    }
    if (est == 4) d["corrected"] = mc.state();
    return d;
  }
};


// ---------------------------------------------------- the robot loop's step
// Controller.step from Python on the compiled path (ttcaf_pin/control/native_step.py):
// one Sim's law and estimator, stepped one sample at a time at the caller's t. The
// Python objects stay the state's owners: before each step the carried state is read
// from them and after it written back, with the StepRecord, so Python reads, a
// set_state or interleaved Python steps see and change the same state. Only public,
// documented attributes are read or written: the estimator's arrays (given in `bufs`,
// native_estimators.estimator_buffers) and its `started` flag (MomentumObserver,
// SensorEstimator), the ForceLoop's delta_c, u, c_hat, the LoopShift's f_n, the
// RhoTerm's dfd_prev, and the controller's last, tau_prev, r.
struct OwnStep {
  Sim sim;
  int est = 0;
  bool use_rho = false, has_loop = false;
  // the controller's estimator, ForceLoop, RhoTerm and LoopShift (no cycle: the
  // Controller itself is passed to each call)
  py::object estimator, floop, rho_term, loop_shift;
  py::object slow;         // native_step._slow(ctrl, t, q, v, f, dt, tau_m): the checks
  py::object penetration;  // task.penetration (with a force loop)
  double dt_ctrl = 0.0;
  // the estimator's own arrays (in and out) and the record's buffers (out)
  py::array_t<double> f_hat, phi, p_hat, residual, beta, e, edot, q_d, v_d, r;
  VectorXd qb, vb;
  py::str s_last, s_tau, s_f_hat, s_e, s_edot, s_q_d, s_v_d, s_r, s_tau_prev, s_sat, s_dc;
  py::str s_started, s_dfd, s_f_n, s_delta_c, s_u, s_c_hat;

  static py::array_t<double> arr(const py::dict & b, const char * key) {
    return get<py::array_t<double, py::array::c_style>>(b, key);
  }
  static double * ptr(py::array_t<double> & a) { return a.mutable_data(); }

  void init(py::handle model, py::dict cfg, py::object estimator_, py::object floop_,
            py::object rho_term_, py::object loop_shift_, py::dict bufs, py::object slow_,
            py::object penetration_) {
    sim.init(model, cfg);
    sim.pen_at_t = true;
    est = sim.est;
    if (est == 4)  // (its fit's state is the estimator's own; simulate only)
      throw py::value_error("native step: momentum-corrected is compiled for simulate only");
    use_rho = sim.use_rho;
    has_loop = sim.loop >= 0;
    estimator = estimator_;
    floop = floop_;
    rho_term = rho_term_;
    loop_shift = loop_shift_;
    if (use_rho && rho_term.is_none())
      throw py::value_error("native step: a rho term is configured but none is given");
    if (has_loop && (floop.is_none() || loop_shift.is_none()))
      throw py::value_error("native step: a force loop is configured but no loop is given");
    slow = slow_;
    penetration = penetration_;
    dt_ctrl = sim.dt;
    f_hat = arr(bufs, "f_hat");
    if (est == 1) phi = arr(bufs, "phi");
    if (est == 2) {
      p_hat = arr(bufs, "p_hat");
      residual = arr(bufs, "residual");
      beta = arr(bufs, "beta");
    }
    e = arr(bufs, "e");
    edot = arr(bufs, "edot");
    q_d = arr(bufs, "q_d");
    v_d = arr(bufs, "v_d");
    r = arr(bufs, "r");
    const long nv = sim.nv, nq = sim.nq;
    if (f_hat.size() != 3 || e.size() != nv || edot.size() != nv || q_d.size() != nq ||
        v_d.size() != nv || r.size() != nv ||
        (est == 1 && phi.size() != sim.phi.size()) ||
        (est == 2 && (p_hat.size() != nv || residual.size() != nv || beta.size() != nv)))
      throw py::value_error("native step: a state buffer has the wrong size");
    qb = VectorXd::Zero(nq);
    vb = VectorXd::Zero(nv);
    s_last = py::str("last");
    s_tau = py::str("tau");
    s_f_hat = py::str("f_hat");
    s_e = py::str("e");
    s_edot = py::str("edot");
    s_q_d = py::str("q_d");
    s_v_d = py::str("v_d");
    s_r = py::str("r");
    s_tau_prev = py::str("tau_prev");
    s_sat = py::str("saturated");
    s_dc = py::str("delta_c");
    s_started = py::str("started");
    s_dfd = py::str("dfd_prev");
    s_f_n = py::str("f_n");
    s_delta_c = py::str("delta_c");
    s_u = py::str("u");
    s_c_hat = py::str("c_hat");
  }

  void load(const CRef & tau_in) {
    if (est == 1) {
      std::copy_n(phi.data(), sim.phi.size(), sim.phi.data());
    } else if (est == 2) {
      std::copy_n(p_hat.data(), sim.nv, sim.p_hat.data());
      std::copy_n(residual.data(), sim.nv, sim.res.data());
      std::copy_n(beta.data(), sim.nv, sim.beta.data());
      sim.first = !estimator.attr(s_started).cast<bool>();
    } else if (est == 3) {
      std::copy_n(f_hat.data(), 3, sim.f_hat.data());
      sim.started = estimator.attr(s_started).cast<bool>();
    }
    if (use_rho) {
      py::object prev = rho_term.attr(s_dfd);
      sim.dfd_set = !prev.is_none();
      if (sim.dfd_set) {
        auto tup = prev.cast<py::tuple>();
        for (int i = 0; i < 3; ++i) sim.dfd_prev[i] = tup[i].cast<double>();
      }
    }
    if (has_loop) {
      sim.loop_delta_c = floop.attr(s_delta_c).cast<double>();
      sim.loop_u = floop.attr(s_u).cast<double>();
      sim.c_hat = floop.attr(s_c_hat).cast<double>();
      py::object fn = loop_shift.attr(s_f_n);
      sim.loop_f_n_set = !fn.is_none();
      if (sim.loop_f_n_set) sim.loop_f_n = fn.cast<double>();
    }
    sim.tau_prev = tau_in;  // the momentum observer's input: the last command or measured
  }

  void store() {
    std::copy_n(sim.f_hat.data(), 3, ptr(f_hat));
    if (est == 1) {
      std::copy_n(sim.phi.data(), sim.phi.size(), ptr(phi));
    } else if (est == 2) {
      std::copy_n(sim.p_hat.data(), sim.nv, ptr(p_hat));
      std::copy_n(sim.res.data(), sim.nv, ptr(residual));
      std::copy_n(sim.beta.data(), sim.nv, ptr(beta));
      estimator.attr(s_started) = py::bool_(!sim.first);
    } else if (est == 3) {
      estimator.attr(s_started) = py::bool_(sim.started);
    }
    if (use_rho && sim.dfd_set)
      rho_term.attr(s_dfd) = py::make_tuple(sim.dfd_prev[0], sim.dfd_prev[1], sim.dfd_prev[2]);
    if (has_loop) {
      floop.attr(s_delta_c) = py::float_(sim.loop_delta_c);
      floop.attr(s_u) = py::float_(sim.loop_u);
      floop.attr(s_c_hat) = py::float_(sim.c_hat);
      loop_shift.attr(s_f_n) = py::float_(sim.loop_f_n);
    }
    std::copy_n(sim.e.data(), sim.nv, ptr(e));
    std::copy_n(sim.edot.data(), sim.nv, ptr(edot));
    std::copy_n(sim.q_d.data(), sim.nq, ptr(q_d));
    std::copy_n(sim.v_d.data(), sim.nv, ptr(v_d));
    std::copy_n(sim.r.data(), sim.nv, ptr(r));
  }

  // One Controller.step at time t (s), from valid inputs (qb, vb set); dn, ddn:
  // task.penetration(t) for a force loop. Returns the torque, a new array, also left
  // as last.tau and tau_prev.
  py::object core(const py::object & ctrl, double t, const Vector3d & fm, const CRef & tau_in,
                  double dn, double ddn) {
    load(tau_in);
    sim.pen_d = dn;
    sim.pen_dd = ddn;
    const VectorXd * tau = nullptr;
    try {
      tau = &sim.step(t, 0, qb, vb, fm);
    } catch (const RefEnded & end) {
      throw py::index_error("t = " + std::to_string(end.t) + " s is outside the joint reference");
    }
    store();
    py::array_t<double> out(sim.nv);
    std::copy_n(tau->data(), sim.nv, out.mutable_data());
    py::object rec = ctrl.attr(s_last);
    rec.attr(s_tau) = out;
    rec.attr(s_f_hat) = f_hat;
    rec.attr(s_e) = e;
    rec.attr(s_edot) = edot;
    rec.attr(s_q_d) = q_d;
    rec.attr(s_v_d) = v_d;
    if (sim.finite_limit) rec.attr(s_sat) = py::bool_(sim.saturated);
    if (has_loop) rec.attr(s_dc) = py::float_(sim.delta_c);
    ctrl.attr(s_r) = r;
    if (sim.cf.on) {  // the observer's input lacks the friction model's torque
      py::array_t<double> prev(sim.nv);
      std::copy_n(sim.tau_prev.data(), sim.nv, prev.mutable_data());
      ctrl.attr(s_tau_prev) = prev;
    } else {
      ctrl.attr(s_tau_prev) = out;
    }
    return std::move(out);
  }

  // The checked entry (native_step._slow, after the Python checks).
  py::object step(py::object ctrl, double t, const CRef & q, const CRef & v, const Vector3d & fm,
                  const CRef & tau_in, double dn, double ddn) {
    if (q.size() != sim.nq || v.size() != sim.nv || tau_in.size() != sim.nv)
      throw py::value_error("native step: q, v or tau_in of the wrong size");
    qb = q;
    vb = v;
    return core(ctrl, t, fm, tau_in, dn, ddn);
  }

  // a float64 C-contiguous 1-D array of n entries (finite ones if `finite`), or nullptr
  static const double * vec(py::handle x, long n, bool finite = true) {
    if (!py::array_t<double, py::array::c_style>::check_(x)) return nullptr;
    auto a = py::reinterpret_borrow<py::array>(x);
    if (a.ndim() != 1 || a.shape(0) != n) return nullptr;
    const double * p = static_cast<const double *>(a.data());
    if (finite)
      for (long i = 0; i < n; ++i)
        if (!std::isfinite(p[i])) return nullptr;
    return p;
  }

  // Controller.step(t, q, v, f_measured, dt=, tau_measured=): the common case in C++;
  // anything else (a list, a bad sample, a sample past the reference, a sensor without
  // f_measured) goes to the Python checks, which raise or step as the Python path.
  py::object call(py::object ctrl, double t, py::handle q, py::handle v, py::handle fm,
                  py::handle dt, py::handle tau_m) {
    const long nq = sim.nq, nv = sim.nv;
    const double * pq = vec(q, nq, false);
    const double * pv = pq ? vec(v, nv, false) : nullptr;
    bool ok = pv != nullptr;
    if (ok) {  // as Controller._sample: q.q + v.v finite (NaN and inf both propagate)
      double ss = 0.0;
      for (long i = 0; i < nq; ++i) ss += pq[i] * pq[i];
      for (long i = 0; i < nv; ++i) ss += pv[i] * pv[i];
      ok = std::isfinite(ss);
    }
    const double * pt = nullptr;
    py::object tau_prev;
    if (ok) {
      if (tau_m.is_none()) {
        tau_prev = ctrl.attr(s_tau_prev);
        if (py::array_t<double, py::array::c_style>::check_(tau_prev) &&
            py::reinterpret_borrow<py::array>(tau_prev).size() == nv)
          pt = static_cast<const double *>(py::reinterpret_borrow<py::array>(tau_prev).data());
      } else {
        pt = vec(tau_m, nv);
      }
      ok = pt != nullptr;
    }
    if (ok && !dt.is_none()) {
      ok = PyFloat_Check(dt.ptr());
      if (ok) ok = std::abs(PyFloat_AS_DOUBLE(dt.ptr()) - dt_ctrl) <= 0.1 * dt_ctrl;
    }
    if (ok) {
      const double x = t * sim.rate + 0.5;
      const long k = static_cast<long>(x);
      ok = !(k > sim.last || x < 0.0);
    }
    Vector3d f = Vector3d::Zero();
    if (ok) {
      if (fm.is_none()) {
        ok = est != 3;
      } else {
        const double * pf = vec(fm, 3);
        ok = pf != nullptr;
        if (ok) f = Eigen::Map<const Vector3d>(pf);
      }
    }
    if (!ok) return slow(ctrl, t, q, v, fm, dt, tau_m);
    double dn = 0.0, ddn = 0.0;
    if (has_loop) {
      py::tuple pen = penetration(t);
      dn = pen[0].cast<double>();
      ddn = pen[1].cast<double>();
    }
    qb = Eigen::Map<const VectorXd>(pq, nq);
    vb = Eigen::Map<const VectorXd>(pv, nv);
    const Eigen::Map<const VectorXd> tin(pt, nv);
    return core(ctrl, t, f, tin, dn, ddn);
  }
};

void register_own_step(py::module_ & m) {
  py::class_<OwnStep>(m, "OwnStep")
      .def(py::init<>())
      .def("init", &OwnStep::init)
      .def("step", &OwnStep::step)
      .def("call", &OwnStep::call)
      // benchmark helper: n compiled steps at one state, without Python in between
      .def("repeat", [](OwnStep & s, double t, const VectorXd & q, const VectorXd & v, long n) {
        const Vector3d f = Vector3d::Zero();
        double acc = 0.0;
        for (long i = 0; i < n; ++i) acc += s.sim.step(t, 0, q, v, f)[0];
        return acc;
      });
}

}  // namespace

void register_reference(py::module_ & m);  // src/reference.cpp: the joint-reference planner

PYBIND11_MODULE(_ttcaf_pin_native, m) {
  m.doc() = "ttcaf-pin compiled hot path (see ttcaf_pin.native)";
  register_reference(m);
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
#ifdef TTCAF_PIN_MUJOCO
  m.attr("MUJOCO_HEADER_VERSION") = mjVERSION_HEADER;  // the MuJoCo the plant needs
#endif
  py::class_<Sim>(m, "Sim")
      .def(py::init<>())
      .def("init", &Sim::init)
      .def("init_plant", &Sim::init_plant)
      .def(
          "step",
          [](Sim & s, double t, long k, const VectorXd & q, const VectorXd & v,
             const Vector3d & f) {
            try {
              return VectorXd(s.step(t, k, q, v, f));
            } catch (const RefEnded & end) {
              throw py::index_error("t = " + std::to_string(end.t) +
                                    " s is outside the joint reference");
            }
          })
      .def("contact_force",
           [](Sim & s, const VectorXd & q, const VectorXd & v) {
             s.plant_contact(q, v);
             return py::make_tuple(Vector3d(s.plant.f), s.plant.delta, Vector3d(s.plant.p));
           })
      .def("surface_local",
           [](Sim & s, const Vector3d & p) {
             Vector3d nl;
             const double d = s.plant.contact.surface.local(p, nl);
             return py::make_tuple(d, nl);
           })
      .def("advance",
           [](Sim & s, VectorXd q, VectorXd v, const VectorXd & tau, double h, int n, bool rk4) {
             s.plant_advance(q, v, tau, h, n, rk4);
             return py::make_tuple(q, v);
           })
#ifdef TTCAF_PIN_MUJOCO
      .def("init_mujoco",
           [](Sim & s, const py::dict & c) {
             s.mj.init(get<std::string>(c, "library"), get<std::uintptr_t>(c, "model"),
                       get<std::uintptr_t>(c, "data"), get<int>(c, "site"),
                       get<int>(c, "tool_geom"));
             s.share_terms = false;  // MuJoCo's state, not the controller's model
             MujocoPlant & mj = s.mj;
             mj.identity = c["joint_map"].is_none();
             if (!mj.identity) {
               const py::dict jm = get<py::dict>(c, "joint_map");
               mj.map_iq = get<std::vector<long>>(jm, "iq");
               mj.map_iv = get<std::vector<long>>(jm, "iv");
               mj.map_qadr = get<std::vector<long>>(jm, "qadr");
               mj.map_dadr = get<std::vector<long>>(jm, "dadr");
               mj.map_cont = get<std::vector<bool>>(jm, "cont");
             }
             mj.law = get<bool>(c, "law");
             mj.law_fn = &mujoco_contact_law;
             mj.law_ctx = &s.plant.contact;
             mj.track = !c["track"].is_none();
             mj.shift = get<double>(c, "shift");
             if (mj.track) {
               const py::dict t = get<py::dict>(c, "track");
               mj.hc_k = get<double>(t, "k");
               mj.hc_c15 = get<double>(t, "c15");
               mj.hc_n = get<double>(t, "exponent");
               mj.delta_min = get<double>(t, "delta_min");
               mj.scale = get<double>(t, "scale");
             }
             if (!c["place"].is_none()) {
               const py::dict g = get<py::dict>(c, "place");
               mj.place_kind = get<int>(g, "kind");
               mj.geom = get<int>(g, "geom");
               mj.tool_r = get<double>(g, "tool_radius");
               mj.radius = get<double>(g, "radius");
               mj.rbound_extra = get<double>(g, "rbound_extra");
               const Vector3d pt = get<Vector3d>(g, "point"), nm = get<Vector3d>(g, "normal");
               for (int i = 0; i < 3; ++i) {
                 mj.point[i] = pt[i];
                 mj.normal[i] = nm[i];
               }
               mj.moves = mj.place_kind == 2;
               if (mj.moves && s.plant.contact.surface.kind != 3)
                 throw py::value_error("native: a mesh geom needs the plant's mesh surface");
             }
           })
#endif

      .def("terms",
           [](Sim & s, const VectorXd & q, const VectorXd & v) {
             s.compute(q, v);
             return py::make_tuple(MatrixXd(s.M), VectorXd(s.h), MatrixXd(s.Mdot), MatrixXd(s.J),
                                   Vector3d(s.p), Vector3d(s.pdot));
           })
      .def("run", &Sim::run)
      .def("tracking_due", &Sim::tracking_due)
      .def("set_tracking", &Sim::set_tracking)
      .def("init_measurement",
           [](Sim & s, const py::dict & c) { s.meas.init(c, s.nq, s.nv); })
      .def("measure",
           [](Sim & s, long k, const VectorXd & q, const VectorXd & v) {
             s.meas.measure(s.model, k, q, v);
             return py::make_tuple(VectorXd(s.meas.qm), VectorXd(s.meas.vm));
           })
      .def("probe", [](const Sim & s) { return py::make_tuple(
                         VectorXd(s.probe.t.head(s.probe.count)),
                         RowMat(s.probe.Q.topRows(s.probe.count)),
                         RowMat(s.probe.V.topRows(s.probe.count))); })
      .def("observer_gain",
           [](Sim & s, double K, long confirm) {
             // ProbedMomentum._switch: the new gain, p_hat so that the residual stays
             // (M and the v of the probe's last update: the last step's)
             s.K_O = K;
             s.tmp = s.res / K;
             s.p_hat.noalias() = s.M * s.probe.V.row(s.probe.count - 1).transpose();
             s.p_hat -= s.tmp;
             if (s.appr.on && confirm > 0) s.appr.confirm_samples = confirm;
           })
      // benchmark helpers: n controller steps (or controller + n_sub plant steps) at one state
      .def("repeat_step",
           [](Sim & s, const VectorXd & q, const VectorXd & v, const Vector3d & f, long n) {
             double acc = 0.0;
             for (long i = 0; i < n; ++i) acc += s.step(0.1, 100, q, v, f)[0];
             return acc;
           })
      .def("repeat_closed_loop",
           [](Sim & s, const VectorXd & q0, const VectorXd & v0, double h, int sub, long n) {
             VectorXd q = q0, v = v0, tau;
             double acc = 0.0;
             for (long i = 0; i < n; ++i) {
               s.plant.contact_force(q, v);
               tau = s.step(0.1, 100, q, v, s.plant.f);
               VectorXd qq = q, vv = v;  // every round from the same state
               s.plant.fresh = true;  // as run() does
               if (s.share_terms) {
                 s.plant.M_shared = &s.M;
                 s.plant.h_shared = &s.h;
               }
               for (int j = 0; j < sub; ++j) s.plant.step(qq, vv, tau, h, true);
               acc += vv[0];
             }
             return acc;
           })
      .def("plant_time", [](const Sim & s) { return s.plant.m_t; })
      .def("state", &Sim::state);
  // bare Pinocchio reference for the benchmark: computeAllTerms-free crba... aba
  m.def("bench_bare", [](py::handle model_obj, const VectorXd & q, const VectorXd & v,
                         const VectorXd & tau, int n) {
    const pin::Model & mo = model_from(model_obj);
    pin::Data d(mo);
    double acc = 0.0;
    for (int i = 0; i < n; ++i) {
      pin::computeAllTerms(mo, d, CRef(q), CRef(v));
      acc += pin::aba(mo, d, CRef(q), CRef(v), CRef(tau))[0];
    }
    return acc;
  });
  register_own_step(m);  // the robot loop's compiled Controller.step
  register_excitation(m);  // calibration's free-space excitation (src/excitation.hpp)
}
