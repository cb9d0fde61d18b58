// The "momentum-corrected" estimator's online robot-model correction in contact
// (ttcaf_pin/estimation/corrected.py, CorrectedMomentumObserver.update after the momentum
// observer's own update), for simulate's compiled loop: the gravity (and optionally joint
// friction) regressor through the observer's first-order response, the exponentially
// weighted least squares on the part of the residual no normal contact force produces, the
// Jacobi-normalised ridge solve every 10 samples with its trust test, the blend weight, the
// correction of the residual and the model torque the controller adds. In numpy's order.
// Included by native.cpp (uses its get<> and the Eigen / Pinocchio names).

struct CorrectedFit {
  int nv = 0, p = 0, n_g = 0;
  std::vector<int> scale_bodies;  // joint index j of each mass-scale column
  RowMat theta_urdf;              // (njoints - 1) x 4: each body's mass and first moment
  int tool_col = -1;              // first column of the tool body in the full regressor
  bool friction = false;
  double v_eps = 1.0, ridge = 0, warmup = 0, trust = 0, f_ref = 1, lam = 0, a = 0, dt = 0;
  double damping = 0;
  Vector3d n = Vector3d::Zero();
  pin::Data data;
  MatrixXd Y, Y_prev, Yf, AA, PY;
  bool have_prev = false;
  VectorXd bb, theta, correction, model_torque, res_c, zero, Pr, e, w;
  long k = 0;
  double s2 = 0, std_normal = std::numeric_limits<double>::infinity(), weight = 0;
  bool trusted = false;

  void init(const pin::Model & model, const py::dict & c) {
    data = pin::Data(model);
    nv = model.nv;
    p = get<int>(c, "p");
    n_g = get<int>(c, "n_g");
    scale_bodies = get<std::vector<int>>(c, "scale_bodies");
    theta_urdf = get<RowMat>(c, "theta_urdf");
    tool_col = get<int>(c, "tool_col");
    friction = get<bool>(c, "friction");
    v_eps = get<double>(c, "v_eps");
    ridge = get<double>(c, "ridge");
    warmup = get<double>(c, "warmup");
    trust = get<double>(c, "trust");
    f_ref = get<double>(c, "f_ref");
    lam = get<double>(c, "lam");
    a = get<double>(c, "a");
    dt = get<double>(c, "dt");
    damping = get<double>(c, "damping");
    n = get<Vector3d>(c, "normal");
    // the carried state (after reset: zeros, no previous regressor)
    theta = get<VectorXd>(c, "theta");
    AA = get<MatrixXd>(c, "AA");
    bb = get<VectorXd>(c, "bb");
    Yf = get<MatrixXd>(c, "Yf");
    have_prev = !c["Y_prev"].is_none();
    Y_prev = have_prev ? get<MatrixXd>(c, "Y_prev") : MatrixXd::Zero(nv, p);
    k = get<long>(c, "k");
    s2 = get<double>(c, "s2");
    weight = get<double>(c, "weight");
    trusted = get<bool>(c, "trusted");
    std_normal = get<double>(c, "std_normal");
    Y = MatrixXd::Zero(nv, p);
    correction = VectorXd::Zero(nv);
    model_torque = VectorXd::Zero(nv);
    zero = VectorXd::Zero(nv);
  }

  void regressor(const pin::Model & model, const VectorXd & q, const VectorXd & v) {
    pin::computeJointTorqueRegressor(model, data, q, zero, zero);
    const auto & full = data.jointTorqueRegressor;
    const int ns = static_cast<int>(scale_bodies.size());
    for (int c = 0; c < ns; ++c) {
      const int j = scale_bodies[c];
      Y.col(c).noalias() = full.middleCols(10 * (j - 1), 4) * theta_urdf.row(j - 1).transpose();
    }
    if (tool_col >= 0) Y.middleCols(ns, 4) = full.middleCols(tool_col, 4);
    if (friction) {
      for (int i = 0; i < nv; ++i) {
        Y(i, n_g + i) = std::tanh(v[i] / v_eps);
        Y(i, n_g + nv + i) = v[i];
      }
    }
  }

  void solve(const MatrixXd & J) {
    VectorXd d = AA.diagonal().cwiseSqrt();
    const double dmax = std::max(d.maxCoeff(), 1e-300);
    std::vector<int> live;
    for (int i = 0; i < p; ++i)
      if (d[i] > 1e-12 * dmax) live.push_back(i);
    if (live.empty()) return;
    const int m = static_cast<int>(live.size());
    VectorXd dl(m);
    for (int i = 0; i < m; ++i) dl[i] = d[live[i]];
    MatrixXd An(m, m);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j) An(i, j) = AA(live[i], live[j]) / (dl[i] * dl[j]);
    An.diagonal().array() += ridge;
    Eigen::Matrix3d JJ = J * J.transpose();
    JJ += damping * Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d Bm = JJ.partialPivLu().inverse();
    const Eigen::RowVector3d nB = n.transpose() * Bm;
    const Eigen::RowVectorXd nBJ = nB * J;
    const Eigen::RowVectorXd gfull = nBJ * Yf;
    MatrixXd rhs(m, 2);
    for (int i = 0; i < m; ++i) {
      rhs(i, 0) = bb[live[i]] / dl[i];
      rhs(i, 1) = -gfull[live[i]] / dl[i];
    }
    const MatrixXd sol = An.partialPivLu().solve(rhs);
    theta.setZero();
    for (int i = 0; i < m; ++i) theta[live[i]] = sol(i, 0) / dl[i];
    const double s2n = s2 / std::max(1, nv - 1);
    std_normal = std::sqrt(std::max(0.0, s2n * rhs.col(1).dot(sol.col(1))));
    trusted = static_cast<double>(k) * dt >= warmup && std_normal < trust * f_ref;
  }

  // After the momentum observer's update (residual res, its f_hat): the fit, and the
  // corrected f_hat when the correction is blended in.
  void update(const pin::Model & model, const VectorXd & q, const VectorXd & v,
              const MatrixXd & J, const VectorXd & res, Vector3d & f_hat) {
    if (have_prev) {
      Yf *= a;
      Yf += (1.0 - a) * Y_prev;
    }
    regressor(model, q, v);
    Y_prev = Y;
    have_prev = true;
    w.noalias() = J.transpose() * n;
    const double ww = w.dot(w);
    if (ww > 1e-12) {
      const Eigen::RowVectorXd wY = (w.transpose() * Yf) / ww;
      PY = Yf;
      PY.noalias() -= w * wY;
      Pr = res - w * (w.dot(res) / ww);
    } else {
      PY = Yf;
      Pr = res;
    }
    AA *= lam;
    AA.noalias() += PY.transpose() * PY;
    bb *= lam;
    bb.noalias() += PY.transpose() * Pr;
    e = Pr;
    e.noalias() -= PY * theta;
    s2 = lam * s2 + (1.0 - lam) * e.dot(e);
    ++k;
    if (k % 10 == 0) solve(J);
    const double step = dt / 0.3;
    const double target = trusted ? 1.0 : 0.0;
    weight += std::max(-step, std::min(step, target - weight));
    correction.noalias() = Yf * theta;
    correction *= weight;
    model_torque.noalias() = Y_prev * theta;
    model_torque *= -weight;
    if (weight == 0.0) return;
    res_c = res - correction;
    Eigen::Matrix3d A3 = J * J.transpose();
    A3.diagonal().array() += damping;
    const Vector3d Jr = J * res_c;
    f_hat = -A3.partialPivLu().solve(Jr);
  }

  py::dict state() const {
    py::dict d;
    d["theta"] = theta;
    d["correction"] = correction;
    d["model_torque"] = model_torque;
    d["AA"] = AA;
    d["bb"] = bb;
    d["Yf"] = Yf;
    d["Y_prev"] = have_prev ? py::cast(Y_prev) : py::none();
    d["k"] = k;
    d["s2"] = s2;
    d["weight"] = weight;
    d["trusted"] = trusted;
    d["std_normal"] = std_normal;
    return d;
  }
};
