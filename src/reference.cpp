// Compiled joint-reference planner of ttcaf-pin (issue 25): the sample loop of
// ttcaf_pin/reference.py (_ReferenceSolver.next with inverse_kinematics), in the same
// order of operations. reference.py is the reference; this file only executes it on
// task-space samples the Python side computes (TaskReference.point_samples), so no
// path, force profile or contact law is duplicated here. Registered into the
// _ttcaf_pin_native module by register_reference() (called from native.cpp).

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/spatial.hpp>

#include <boost/python.hpp>

#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>

namespace py = pybind11;
namespace bp = boost::python;
namespace pin = pinocchio;

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using CRef = Eigen::Ref<const VectorXd>;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

const pin::Model & planner_model_from(py::handle obj) {
  bp::extract<pin::Model &> ex(obj.ptr());
  if (!ex.check()) throw py::type_error("expected a pinocchio.Model");
  return ex();
}

// numpy.linalg.pinv(J, rcond): singular values <= rcond * max are dropped
MatrixXd pinv(const MatrixXd & J, double rcond) {
  Eigen::JacobiSVD<MatrixXd> svd(J, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const VectorXd & s = svd.singularValues();
  const double cut = s.size() ? rcond * s.maxCoeff() : 0.0;
  VectorXd sinv = VectorXd::Zero(s.size());
  for (int i = 0; i < s.size(); ++i)
    if (s[i] > cut) sinv[i] = 1.0 / s[i];
  return svd.matrixV() * sinv.asDiagonal() * svd.matrixU().transpose();
}

// One planner: reference.py's _ReferenceSolver (state between calls of solve()).
struct ReferencePlanner {
  pin::Model model;
  pin::Data data;
  pin::FrameIndex fid = 0;
  int dim = 3, nq = 0, nv = 0;
  bool redundant = false;
  double gain = 0.0, dt = 0.0, tol = 1e-11;
  int max_iter = 30;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  VectorXd q0, q, v, a_seed, v_prev, zero;
  long k = -1;
  double residual = 0.0;  // of the last inverse kinematics (m / rad)
  pin::Data::Matrix6x J6;

  ReferencePlanner(py::handle model_obj, long frame, const VectorXd & q_start, const MatrixXd & Rt,
                   bool redundant_, double gain_, double dt_, double tol_, int max_iter_)
      : model(planner_model_from(model_obj)), data(model), fid(frame), redundant(redundant_),
        gain(gain_), dt(dt_), tol(tol_), max_iter(max_iter_), q0(q_start) {
    nq = model.nq;
    nv = model.nv;
    if (q0.size() != nq) throw py::value_error("q_start has the wrong size");
    if (frame < 0 || frame >= (long)model.nframes) throw py::value_error("frame id out of range");
    if (Rt.size() == 9) {
      dim = 6;
      R = Rt;
    } else if (Rt.size() != 0) {
      throw py::value_error("R_target must be 3x3 or empty (position only)");
    }
    J6 = pin::Data::Matrix6x::Zero(6, nv);
    zero = VectorXd::Zero(nv);
    restart();
  }

  void restart() {
    k = -1;
    q = q0;
    v = VectorXd::Zero(nv);
    a_seed = v;
    v_prev.resize(0);
  }

  void integrate(const VectorXd & x, const VectorXd & dx, VectorXd & out) {
    VectorXd xx = x, dd = dx;  // the precompiled instantiation takes VectorXd
    pin::integrate(model, xx, dd, out);
  }

  // _task_error: (p_target - p, log3(R_target R^T))
  void task_error(const VectorXd & x, const Eigen::Vector3d & p_target, VectorXd & err) {
    pin::forwardKinematics(model, data, CRef(x));
    pin::updateFramePlacement(model, data, fid);
    const pin::SE3 & oMf = data.oMf[fid];
    err.head<3>() = p_target - oMf.translation();
    if (dim == 6) {
      const Eigen::Matrix3d Re = R * oMf.rotation().transpose();
      err.tail<3>() = pin::log3(Re);
    }
  }

  MatrixXd jacobian(const VectorXd & x) {
    J6.setZero();
    pin::computeFrameJacobian(model, data, CRef(x), fid, pin::LOCAL_WORLD_ALIGNED, J6);
    return J6.topRows(dim);
  }

  // inverse_kinematics(..., tol, max_iter, posture_gain=0, wrap=False); false: no solution
  bool inverse_kinematics(const Eigen::Vector3d & p_target, VectorXd & x) {
    VectorXd err(dim), e2(dim), dq(nv), xn(nq);
    task_error(x, p_target, err);
    double norm = err.norm();
    double damping = 1e-9;
    const MatrixXd eye = MatrixXd::Identity(dim, dim);
    for (int it = 0; it < max_iter; ++it) {
      if (norm < tol) break;
      const MatrixXd J = jacobian(x);
      const MatrixXd JJt = J * J.transpose();
      bool accepted = false;
      double n2 = 0.0;
      for (int i = 0; i < 16; ++i) {
        const MatrixXd Ad = JJt + damping * eye;
        dq = J.transpose() * Ad.partialPivLu().solve(err);
        integrate(x, dq, xn);
        task_error(xn, p_target, e2);
        n2 = e2.norm();
        if (n2 < norm || n2 < tol) {
          accepted = true;
          damping = std::max(damping * 0.1, 1e-12);
          break;
        }
        damping *= 10.0;
      }
      if (!accepted) break;
      x = xn;
      err = e2;
      norm = n2;
    }
    residual = norm;
    return !(norm > std::max(tol * 1e3, 1e-8));
  }

  // Samples k+1 .. k+n from P, Pd, Pdd (n x 3 each, task.point at t = j dt).
  // Returns (Q, V, A, solved, residual): solved < n when sample k+1+solved has no
  // inverse kinematics solution (residual is its residual).
  py::tuple solve(const RowMat & P, const RowMat & Pd, const RowMat & Pdd) {
    const long n = P.rows();
    if (P.cols() != 3 || Pd.rows() != n || Pd.cols() != 3 || Pdd.rows() != n || Pdd.cols() != 3)
      throw py::value_error("P, Pd, Pdd must be n x 3");
    RowMat Q(n, nq), V(n, nv), A(n, nv);
    VectorXd xdot = VectorXd::Zero(dim), xddot = VectorXd::Zero(dim), seed(nq), dx(nv), dqn(nv);
    const MatrixXd eye = MatrixXd::Identity(nv, nv);
    long done = 0;
    for (long i = 0; i < n; ++i) {
      const long kk = k + 1;
      const Eigen::Vector3d p = P.row(i).transpose();
      if (kk == 0) {
        seed = q;
      } else {
        dx = v * dt + ((0.5 * a_seed) * dt) * dt;
        integrate(q, dx, seed);
      }
      if (!inverse_kinematics(p, seed)) break;
      const VectorXd & qk = seed;
      const MatrixXd J = jacobian(qk);
      const MatrixXd Jp = pinv(J, 1e-10);
      xdot.head<3>() = Pd.row(i).transpose();
      VectorXd vk = Jp * xdot;
      if (redundant) {
        VectorXd qq = qk, q00 = q0;
        pin::difference(model, qq, q00, dqn);
        vk += (eye - Jp * J) * (gain * dqn);
      }
      pin::forwardKinematics(model, data, CRef(qk), CRef(vk), CRef(zero));
      const pin::Motion acc =
          pin::getFrameClassicalAcceleration(model, data, fid, pin::LOCAL_WORLD_ALIGNED);
      xddot.head<3>() = Pdd.row(i).transpose() - acc.linear();
      if (dim == 6) xddot.tail<3>() = -acc.angular();
      const VectorXd ak = Jp * xddot;
      a_seed = (redundant && kk > 0) ? VectorXd((vk - v_prev) / dt) : ak;
      v_prev = vk;
      k = kk;
      q = qk;
      v = vk;
      Q.row(i) = qk.transpose();
      V.row(i) = vk.transpose();
      A.row(i) = ak.transpose();
      ++done;
    }
    // copies: make_tuple would reference the blocks of these locals
    return py::make_tuple(RowMat(Q.topRows(done)), RowMat(V.topRows(done)),
                          RowMat(A.topRows(done)), done, residual);
  }
};

}  // namespace

void register_reference(py::module_ & m) {
  py::class_<ReferencePlanner>(m, "ReferencePlanner")
      .def(py::init<py::handle, long, const VectorXd &, const MatrixXd &, bool, double, double,
                    double, int>(),
           py::arg("model"), py::arg("frame_id"), py::arg("q_start"), py::arg("R_target"),
           py::arg("redundant"), py::arg("posture_gain"), py::arg("dt"), py::arg("tol") = 1e-11,
           py::arg("max_iter") = 30)
      .def("solve", &ReferencePlanner::solve)
      .def("restart", &ReferencePlanner::restart)
      .def_readonly("k", &ReferencePlanner::k);
}
