// The surface tracker, compiled (included by native.cpp inside its namespace, after
// identification.hpp: IdBelief, IdRLS::dot).
//
// ttcaf_pin/estimation/tracking.py (SurfaceTracker, the identifier "track") and its optional
// normal estimator ttcaf_pin/estimation/surface_normal.py (SurfaceNormalEstimator): the
// own momentum observer inverted to the mean contact torque of the period, the normal force
// along the believed (or estimated) normal, the contact gate on the controller's estimate,
// the Newton step on the belief for the surface offset, the constant-acceleration filter
// and the trust count; the estimator's forgetting least squares over the unit normal. Same
// operations in the same order as the Python reference (numpy's elementwise expressions
// written out, dot products summed left to right); the smallest eigenvector of the
// estimator's 3x3 matrix is Eigen's (LAPACK's in Python: the same vector to rounding, the
// sign fixed along the guess). The state comes from SurfaceTracker.native_spec() and goes
// back through SurfaceTracker.native_write_back(state).

// SurfaceNormalEstimator.update
struct NormalEst {
  Vector3d n0 = Vector3d::UnitZ(), normal = Vector3d::UnitZ();
  double f_min = 0.5, v_min = 5e-3, w_f = 1, w_v = 1, w_rest = 0.02, v_full2 = 0;
  double lam = 1, lam_rest = 1, v_rest2 = 0;
  Eigen::Matrix3d prior = Eigen::Matrix3d::Zero(), A = Eigen::Matrix3d::Zero(),
                  A_rest = Eigen::Matrix3d::Zero();
  long samples = 0, sliding = 0;

  static double dot3(const Vector3d & a, const Vector3d & b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  }
  void init(const py::dict & s) {
    n0 = get<Vector3d>(s, "n0");
    normal = get<Vector3d>(s, "normal");
    f_min = get<double>(s, "f_min");
    v_min = get<double>(s, "v_min");
    w_f = get<double>(s, "w_f");
    w_v = get<double>(s, "w_v");
    w_rest = get<double>(s, "w_rest");
    v_full2 = get<double>(s, "v_full2");
    lam = get<double>(s, "lam");
    lam_rest = get<double>(s, "lam_rest");
    v_rest2 = get<double>(s, "v_rest2");
    prior = get<Eigen::Matrix3d>(s, "prior");
    A = get<Eigen::Matrix3d>(s, "A");
    A_rest = get<Eigen::Matrix3d>(s, "A_rest");
    samples = get<long>(s, "samples");
    sliding = get<long>(s, "sliding");
  }
  void state(py::dict & d) const {
    d["ne_A"] = A;
    d["ne_A_rest"] = A_rest;
    d["ne_normal"] = normal;
    d["ne_samples"] = samples;
    d["ne_sliding"] = sliding;
  }
  bool update(const Vector3d & f, const Vector3d & v) {
    const double fm = std::sqrt(dot3(f, f));
    const double vv = dot3(v, v);
    if (!(fm > f_min) || !std::isfinite(fm + vv)) return false;
    const Vector3d & n = normal;
    const double vn = dot3(v, n);
    Vector3d vt;
    for (int i = 0; i < 3; ++i) vt[i] = v[i] - vn * n[i];
    const double vtm = std::sqrt(dot3(vt, vt));
    const double g = dot3(v, n0);
    const double gt = std::sqrt(std::max(vv - g * g, 0.0));
    A *= lam;
    if (gt > v_min && std::abs(g) < gt && vtm > 1e-9) {
      const double vm = std::sqrt(vv);
      Vector3d vh, th, b;
      for (int i = 0; i < 3; ++i) {
        vh[i] = v[i] / vm;
        th[i] = vt[i] / vtm;
      }
      // numpy.cross
      b[0] = f[1] * th[2] - f[2] * th[1];
      b[1] = f[2] * th[0] - f[0] * th[2];
      b[2] = f[0] * th[1] - f[1] * th[0];
      const double bm = std::sqrt(dot3(b, b));
      if (bm > 1e-12) {
        for (int i = 0; i < 3; ++i) b[i] /= bm;
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) A(i, j) += w_f * (b[i] * b[j]);
      }
      const double cw = w_v * vtm * vtm / (vtm * vtm + v_full2);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) A(i, j) += cw * (vh[i] * vh[j]);
      sliding += 1;
    } else if (sliding == 0 && vv < v_rest2) {
      Vector3d u;
      for (int i = 0; i < 3; ++i) u[i] = f[i] / fm;
      A_rest *= lam;
      const double cr = w_rest * w_f;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) A_rest(i, j) += cr * ((i == j ? 1.0 : 0.0) - u[i] * u[j]);
    }
    samples += 1;
    if (sliding > 0) A_rest *= lam_rest;
    Eigen::Matrix3d M;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) M(i, j) = (A(i, j) + prior(i, j)) + A_rest(i, j);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
    Vector3d m = es.eigenvectors().col(0);
    normal = dot3(m, n0) >= 0.0 ? m : Vector3d(-m);
    return true;
  }
};

// SurfaceTracker
struct Tracker {
  // settings
  double gain = 0.5e3, dt = 1e-3, time_constant = 0.3, fs = 1, threshold = 0;
  double l1 = 0, l2 = 0, l3 = 0, a = 0, k_op = 0, k_floor = 0, plane_d = 0;
  long trust_after = 1, record_every = 10;
  Vector3d n = Vector3d::Zero();
  IdBelief belief;
  bool estimate_normal = false;
  NormalEst est;
  // state
  VectorXd r, p_hat, s_beta, beta_new, r_prev, tau, c;
  bool s_first = true;
  double s = 0, s_dot = 0, s_dd = 0, d_prev = 0, v_prev = 0;
  bool has_prev = false;
  long held = 0, lost = 0;
  bool trusted = false, has_t_trusted = false, contact = false;
  double t_trusted = 0, d_meas = 0, v_meas = 0, y = 0, z = 0, search = 0;
  Vector3d force_normal_ = Vector3d::Zero();
  // the recorder's held estimates (stiffness, surface_offset, exponent, damping,
  // residual, then the normal's x, y, z)
  bool have_est = false;
  double est_v[8] = {0, 0, 0, 0, 0, 0, 0, 0};

  void init(const py::dict & s_) {
    gain = get<double>(s_, "gain");
    dt = get<double>(s_, "dt");
    time_constant = get<double>(s_, "time_constant");
    fs = get<double>(s_, "fs");
    threshold = get<double>(s_, "threshold");
    l1 = get<double>(s_, "l1");
    l2 = get<double>(s_, "l2");
    l3 = get<double>(s_, "l3");
    k_op = get<double>(s_, "k_op");
    k_floor = get<double>(s_, "k_floor");
    plane_d = get<double>(s_, "plane_d");
    n = get<Vector3d>(s_, "normal");
    trust_after = get<long>(s_, "trust_after");
    record_every = get<long>(s_, "record_every");
    belief.init(s_);
    estimate_normal = get<bool>(s_, "estimate_normal");
    if (estimate_normal) est.init(get<py::dict>(s_, "normal_estimator"));
    force_normal_ = estimate_normal ? est.normal : n;
    a = get<double>(s_, "src_a");
    r = get<VectorXd>(s_, "src_r");
    p_hat = get<VectorXd>(s_, "src_p_hat");
    s_beta = get<VectorXd>(s_, "src_beta");
    s_first = get<bool>(s_, "src_first");
    r_prev = get<VectorXd>(s_, "r_prev");
    const long nv = r.size();
    beta_new = VectorXd::Zero(nv);
    tau = VectorXd::Zero(nv);
    c = VectorXd::Zero(nv);
    s = get<double>(s_, "s");
    s_dot = get<double>(s_, "s_dot");
    s_dd = get<double>(s_, "s_dd");
    has_prev = !s_["d_prev"].is_none();
    d_prev = has_prev ? get<double>(s_, "d_prev") : 0.0;
    v_prev = has_prev ? get<double>(s_, "v_prev") : 0.0;
    held = get<long>(s_, "held");
    lost = get<long>(s_, "lost_samples");
    trusted = get<bool>(s_, "trusted");
    has_t_trusted = !s_["t_trusted"].is_none();
    t_trusted = has_t_trusted ? get<double>(s_, "t_trusted") : 0.0;
    contact = get<bool>(s_, "contact");
    d_meas = get<double>(s_, "d_meas");
    v_meas = get<double>(s_, "v_meas");
    y = get<double>(s_, "y");
    z = get<double>(s_, "z");
    search = get<double>(s_, "search");
    have_est = false;
  }

  py::dict state() const {
    py::dict d;
    d["src_r"] = r;
    d["src_p_hat"] = p_hat;
    d["src_beta"] = s_beta;
    d["src_first"] = s_first;
    d["r_prev"] = r_prev;
    d["tau"] = tau;
    d["c"] = c;
    d["s"] = s;
    d["s_dot"] = s_dot;
    d["s_dd"] = s_dd;
    d["d_prev"] = has_prev ? py::object(py::float_(d_prev)) : py::object(py::none());
    d["v_prev"] = has_prev ? py::object(py::float_(v_prev)) : py::object(py::none());
    d["held"] = held;
    d["lost_samples"] = lost;
    d["trusted"] = trusted;
    d["t_trusted"] = has_t_trusted ? py::object(py::float_(t_trusted)) : py::object(py::none());
    d["contact"] = contact;
    d["d_meas"] = d_meas;
    d["v_meas"] = v_meas;
    d["y"] = y;
    d["z"] = z;
    d["search"] = search;
    if (estimate_normal) est.state(d);
    return d;
  }

  // ------------------------------------------------------------ the law
  double surface_rate() const { return trusted ? s_dot : 0.0; }
  double surface_accel() const { return trusted ? s_dd : 0.0; }
  // the normal the law's feed-forward acts along (nullptr: the believed one)
  const Vector3d * force_normal() const { return estimate_normal ? &force_normal_ : nullptr; }
  double force(double d, double v) const { return belief.normal_force(d - s, v - surface_rate()); }
  double slope(double d) const { return std::max(belief.stiffness(std::max(d - s, 0.0)), k_floor); }
  // ContactIdentifier.inverse (from d0)
  double inverse(double f, double d0, double v) const {
    double d = d0;
    for (int i = 0; i < 8; ++i) {
      const double k = slope(d);
      const double step = (f - force(d, v)) / k;
      d += step;
      if (std::abs(step) < 1e-13) break;
    }
    return d;
  }
  void move_prior(double shift) {
    search = shift;
    if (!trusted) s = search;
  }
  // ContactIdentifier.estimates(): stiffness, surface_offset, exponent, damping, residual
  // (and the normal's components with estimate_normal)
  void estimates(double * out) const {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    out[0] = k_op;
    out[1] = s;
    out[2] = out[3] = out[4] = nan;
    if (estimate_normal)
      for (int i = 0; i < 3; ++i) out[5 + i] = force_normal_[i];
  }

  // ------------------------------------------------------------ sample
  void update(double t, const MatrixXd & M, const MatrixXd & Mdot, const VectorXd & h,
              const MatrixXd & J, const Vector3d & p, const Vector3d & pdot, const VectorXd & v,
              const VectorXd & tau_prev, const Vector3d & f_hat, const Vector3d &) {
    const double d = plane_d - (p[0] * n[0] + p[1] * n[1] + p[2] * n[2]);
    const double dv = -(pdot[0] * n[0] + pdot[1] * n[1] + pdot[2] * n[2]);
    d_meas = d;
    v_meas = dv;
    const long nv = v.size();
    matched_momentum_update(M, Mdot, h, v, tau_prev, dt, gain, beta_new, s_beta, p_hat, r,
                            s_first);
    // the mean contact torque of the period: (r - a r_prev) / (1 - a)
    for (long i = 0; i < nv; ++i) {
      tau[i] = (r_prev[i] * -a + r[i]) / (1.0 - a);
      r_prev[i] = r[i];
    }
    Eigen::Matrix3d A3;
    damped_gram3(J, A3);
    const double * Jd = J.data();  // 3 x nv, column-major
    Vector3d nn = n;
    if (estimate_normal) {  // the force along the estimated normal (tracking.py)
      const double rel = dv - s_dot;
      Vector3d vs;
      for (int i = 0; i < 3; ++i) vs[i] = n[i] * rel + pdot[i];
      est.update(f_hat, vs);
      force_normal_ = est.normal;
      nn = est.normal;
    }
    const Vector3d w = A3.partialPivLu().solve(nn);
    for (long k = 0; k < nv; ++k)
      c[k] = Jd[3 * k] * w[0] + Jd[1 + 3 * k] * w[1] + Jd[2 + 3 * k] * w[2];
    const double f = IdRLS::dot(c.data(), tau.data(), (int)nv);
    y = f;
    const double d_mid = has_prev ? 0.5 * (d + d_prev) : d;
    const double v_mid = has_prev ? 0.5 * (dv + v_prev) : dv;
    d_prev = d;
    v_prev = dv;
    has_prev = true;
    // predict
    double ps = s, sd = s_dot, sdd = s_dd;
    ps += dt * sd + 0.5 * dt * dt * sdd;
    sd += dt * sdd;
    const double f_c = -(f_hat[0] * nn[0] + f_hat[1] * nn[1] + f_hat[2] * nn[2]);
    const bool in_contact = (std::isfinite(f_c) ? f_c : f) > threshold;
    contact = in_contact;
    if (!in_contact) {
      held = 0;
      lost += 1;
      s_dot = 0.0;
      s_dd = 0.0;
      return;
    }
    held += 1;
    lost = 0;
    double zz = ps - 0.5 * dt * sd;
    for (int i = 0; i < 4; ++i) {
      const double pen = d_mid - zz;
      const double k = belief.stiffness(std::max(pen, 0.0));
      if (!(k > 0.0)) break;
      const double step = (belief.normal_force(pen, v_mid - sd) - f) / k;
      zz += step;
      if (std::abs(step) < 1e-12) break;
    }
    z = zz;
    const double e = zz - (ps - 0.5 * dt * sd);
    s = ps + l1 * e;
    s_dot = sd + l2 * e;
    s_dd = sdd + l3 * e;
    if (!trusted && held >= trust_after) {
      trusted = true;
      has_t_trusted = true;
      t_trusted = t;
    }
  }
};
