// Online contact identification, compiled (included by native.cpp inside its namespace).
//
// The built-in identifiers of ttcaf_pin/estimation/identification/fit.py (BasisIdentifier:
// "linear", "hunt-crossley", "auto"): the identifier's own momentum observer and its
// matched filter (source.py), the exponentially weighted least squares with its ridge prior
// (least_squares.py), the contact gate, the delayed candidate rows, the outlier gate, the
// trust test, the choice of the basis in use with its blend, the clamped polynomial law,
// its inverse and the estimates the recorder logs. Same operations in the same order as
// the Python reference (dot products summed left to right, as numpy's BLAS does for these
// short vectors); the state comes from BasisIdentifier.native_spec() and goes back through
// BasisIdentifier.native_write_back(state).

// MatchedMomentumSource.update (source.py): the identifier's own momentum observer, matched
// to the controller's discretisation; the small products written out (sums in the order of
// the inner index). The built-in fits' source and the surface tracker's (tracking.hpp).
inline void matched_momentum_update(const MatrixXd & M, const MatrixXd & Mdot, const VectorXd & h,
                                    const VectorXd & v, const VectorXd & tau_prev, double dt,
                                    double gain, VectorXd & beta_new, VectorXd & s_beta,
                                    VectorXd & p_hat, VectorXd & r, bool & s_first) {
  const long nv = v.size();
  const double *Mdd = Mdot.data(), *Md = M.data();  // column-major nv x nv
  for (long i = 0; i < nv; ++i) {
    double sm = 0.0;
    for (long k = 0; k < nv; ++k) sm += Mdd[i + nv * k] * v[k];
    beta_new[i] = h[i] - sm;
  }
  if (s_first) {
    for (long i = 0; i < nv; ++i) {
      double sm = 0.0;
      for (long k = 0; k < nv; ++k) sm += Md[i + nv * k] * v[k];
      p_hat[i] = sm;
    }
    r.setZero();
    s_first = false;
  } else {
    for (long i = 0; i < nv; ++i) {
      p_hat[i] += (((tau_prev[i] - 0.5 * (s_beta[i] + beta_new[i])) + r[i]) * dt);
      double sm = 0.0;
      for (long k = 0; k < nv; ++k) sm += Md[i + nv * k] * v[k];
      r[i] = (sm - p_hat[i]) * gain;
    }
  }
  s_beta = beta_new;
}

// J J^T + 1e-9 I of the contact point's 3 x nv Jacobian, the products written out (sums in
// the order of the inner index): the identifiers' and the tracker's c^T = n^T (J J^T)^-1 J
inline void damped_gram3(const MatrixXd & J, Eigen::Matrix3d & A3) {
  const long nv = J.cols();
  const double * Jd = J.data();  // 3 x nv, column-major
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j) {
      double sij = 0.0;
      for (long k = 0; k < nv; ++k) sij += Jd[i + 3 * k] * Jd[j + 3 * k];
      A3(i, j) = sij;
      A3(j, i) = sij;
    }
  A3.diagonal().array() += 1e-9;
}

// Eigen's PartialPivLU<MatrixXd> on a small matrix (n <= 8), operation for operation: its
// unblocked factorisation (the first largest pivot, row swaps, the column divided by the
// pivot, the rank-1 update) and its triangular solves for one right-hand side (a single
// panel: the column form, a zero entry skipped), so the same numbers, without the
// dynamic-size machinery (blocking dispatch, the permutation matrix, the 1-norm) that costs
// more than the arithmetic at these sizes.
struct SmallLU {
  int n = 0;
  double a[64];  // column-major n x n: L below the diagonal (unit), U on and above
  int t[8];      // the row transpositions
  // false (the factors are still usable) when U has an exact zero on its diagonal
  bool compute(const MatrixXd & M) {
    n = static_cast<int>(M.rows());
    if (n > 8 || M.cols() != n) throw py::value_error("native: SmallLU is for n <= 8");
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) a[i + n * j] = M(i, j);
    for (int k = 0; k < n; ++k) {
      int r = k;
      double best = std::abs(a[k + n * k]);
      for (int i = k + 1; i < n; ++i) {
        const double sc = std::abs(a[i + n * k]);
        if (sc > best) {
          best = sc;
          r = i;
        }
      }
      t[k] = r;
      if (best != 0.0) {
        if (r != k)
          for (int j = 0; j < n; ++j) std::swap(a[k + n * j], a[r + n * j]);
        const double piv = a[k + n * k];
        for (int i = k + 1; i < n; ++i) a[i + n * k] /= piv;
      }
      for (int j = k + 1; j < n; ++j) {
        const double u = a[k + n * j];
        for (int i = k + 1; i < n; ++i) a[i + n * j] -= u * a[i + n * k];
      }
    }
    for (int i = 0; i < n; ++i)
      if (a[i + n * i] == 0.0) return false;
    return true;
  }
  // x = A^-1 b (x may be b)
  void solve(const double * b, double * x) const {
    if (x != b)
      for (int i = 0; i < n; ++i) x[i] = b[i];
    for (int k = 0; k < n; ++k) std::swap(x[k], x[t[k]]);
    for (int i = 0; i < n; ++i) {
      if (x[i] == 0.0) continue;
      const double xi = x[i];
      for (int sI = i + 1; sI < n; ++sI) x[sI] -= xi * a[sI + n * i];
    }
    for (int i = n - 1; i >= 0; --i) {
      if (x[i] == 0.0) continue;
      x[i] /= a[i + n * i];
      const double xi = x[i];
      for (int sI = 0; sI < i; ++sI) x[sI] -= xi * a[sI + n * i];
    }
  }
};

struct IdRLS {
  int p = 0;
  MatrixXd A;
  VectorXd b, theta, theta0;
  double lam = 1, w = 0, s2 = 0, syy = 0, neff = 0, last_error = 0;
  long n = 0;
  bool has_error = false;
  // work space, sized once (size(p)): the samples allocate nothing
  mutable SmallLU lu;
  mutable VectorXd th, gv, xv;

  void size() {
    th.resize(p);
    gv.resize(p);
    xv.resize(p);
  }
  static double dot(const double * a, const double * c, int m) {
    double s = 0.0;
    for (int i = 0; i < m; ++i) s += a[i] * c[i];
    return s;
  }
  double error(const double * g, double y) const { return y - dot(g, theta.data(), p); }
  // lu_of_A: lu holds the factors of A as it is now (A changes only in add, which
  // factors it again): prediction_std solves with them instead of factoring A again
  mutable bool lu_of_A = false, lu_ok = false;
  bool solve(const MatrixXd & M, const VectorXd & rhs, VectorXd & out) const {
    lu_ok = lu.compute(M);
    lu_of_A = &M == &A;
    if (!lu_ok) return false;  // numpy.linalg.solve raises: keep the last
    lu.solve(rhs.data(), out.data());
    return true;
  }
  void add(const double * g, double y) {
    lu_of_A = false;
    const double e = error(g, y);
    // element by element, the operations of A *= lam, the diagonal's += c, += g g^T
    const bool prior = w > 0.0 && lam < 1.0;
    const double c = prior ? (1.0 - lam) * w : 0.0;
    double * Ad = A.data();
    for (int j = 0; j < p; ++j)
      for (int i = 0; i < p; ++i) {
        double aij = Ad[i + p * j] * lam;
        if (prior && i == j) aij += c;
        Ad[i + p * j] = aij + g[i] * g[j];
      }
    for (int i = 0; i < p; ++i) {
      double bi = b[i] * lam;
      if (prior) bi += c * theta0[i];
      b[i] = bi + g[i] * y;
    }
    syy = lam * syy + (1.0 - lam) * w * dot(theta0.data(), theta0.data(), p) + y * y;
    neff = lam * neff + 1.0;
    n += 1;
    if (solve(A, b, th)) theta = th;
    const double res = syy - dot(b.data(), theta.data(), p);
    s2 = std::max(res, 0.0) / neff;
    last_error = e;
    has_error = true;
  }
  double prediction_std(const double * g) const {
    gv = Eigen::Map<const VectorXd>(g, p);
    if (lu_of_A) {
      if (!lu_ok) throw py::value_error("native identification: singular matrix");
      lu.solve(gv.data(), xv.data());
    } else if (!solve(A, gv, xv)) {
      throw py::value_error("native identification: singular matrix");
    }
    return std::sqrt(std::max(s2, 0.0) * std::max(dot(g, xv.data(), p), 0.0));
  }
};

struct IdFit {
  int kind = 0;  // 0 linear [1, d, v], 1 hunt-crossley [1, d, d^2, d^3, v, d v]
  int p = 3;
  bool trusted = false, polynomial = false;
  IdRLS rls;
  double phi[6], dphi[6];

  const double * basis(double d, double v) {
    phi[0] = 1.0;
    phi[1] = d;
    if (kind == 0) {
      phi[2] = v;
    } else {
      phi[2] = d * d;
      phi[3] = d * d * d;
      phi[4] = v;
      phi[5] = d * v;
    }
    return phi;
  }
  const double * dd(double d, double v) {
    phi[0] = 0.0;
    phi[1] = 1.0;
    if (kind == 0) {
      phi[2] = 0.0;
    } else {
      phi[2] = 2.0 * d;
      phi[3] = 3.0 * d * d;
      phi[4] = 0.0;
      phi[5] = v;
    }
    return phi;
  }
  const double * dv(double d, double) {
    for (int i = 0; i < p; ++i) phi[i] = 0.0;
    if (kind == 0) {
      phi[2] = 1.0;
    } else {
      phi[4] = 1.0;
      phi[5] = d;
    }
    return phi;
  }
};

// The believed contact law of the identifier (the built-in Spring, KelvinVoigt,
// HuntCrossley of ttcaf_pin/contact/laws.py): the estimates before trust
struct IdBelief {
  int kind = 0;  // 0 spring, 1 kelvin-voigt, 2 hunt-crossley
  double k = 0, b = 0, expo = 1, c15 = 0;
  // from an identifier's native_spec (its belief_* entries)
  void init(const py::dict & s) {
    kind = get<int>(s, "belief_kind");
    k = get<double>(s, "belief_k");
    b = get<double>(s, "belief_b");
    expo = get<double>(s, "belief_exponent");
    c15 = get<double>(s, "belief_c15");
  }
  double normal_force(double delta, double ddot) const {
    if (kind == 0) return delta > 0.0 ? k * delta : 0.0;
    if (delta <= 0.0) return 0.0;
    const double f = kind == 1 ? k * delta + b * ddot : k * std::pow(delta, expo) * (1.0 + c15 * ddot);
    return f > 0.0 ? f : 0.0;
  }
  double stiffness(double delta) const {
    if (kind != 2 || expo == 1.0) return k;
    return expo * k * std::pow(std::max(delta, 0.0), expo - 1.0);
  }
  double damping(double delta) const {
    if (kind == 0) return 0.0;
    if (kind == 1) return b;
    return c15 * k * std::pow(std::max(delta, 0.0), expo);
  }
};

struct Identifier {
  // settings
  int source = 0;  // 0 momentum, 1 fuzzy (the controller's last estimate), 2 sensor
  double gain = 20, dt = 1e-3, time_constant = 0.3, trust_tolerance = 0.005;
  double outlier_sigma = 5, auto_ratio = 0.8, bound_lo = 0.1, bound_hi = 10;
  long trust_samples = 1000, memory = 1, record_every = 10;
  double fs = 1, ds = 1, vs = 1, k_belief = 1, search = 0, threshold = 0;
  double plane_d = 0;
  Vector3d n = Vector3d::Zero();
  double pen_op = 0;  // belief.penetration_for(0.5 f_s): the operating point's start
  IdBelief belief;
  // state
  std::vector<IdFit> fits;
  int current = 0, previous = -1;
  double beta_blend = 1.0;
  bool trusted = false, contact = false, has_t_trusted = false;
  double t_trusted = 0;
  long held = 0, lost = 0, count = 0;
  double d_lo = 0, d_hi = 0, surf = 0, y = 0, d_meas = 0, v_meas = 0;
  RowMat ring_g;
  VectorXd ring_y, ring_d;
  std::vector<double> sw_t;
  std::vector<int> sw_fit;
  // the source observer
  double a = 0;
  VectorXd r, p_hat, s_beta, s_tmp, beta_new;
  MatrixXd G, u_prev, u;
  bool s_first = true;
  VectorXd c, gn;
  // the recorder's held estimates
  bool have_est = false;
  double est[5] = {0, 0, 0, 0, 0};

  void init(const py::dict & s) {
    source = get<int>(s, "source");
    gain = get<double>(s, "gain");
    dt = get<double>(s, "dt");
    time_constant = get<double>(s, "time_constant");
    trust_tolerance = get<double>(s, "trust_tolerance");
    outlier_sigma = get<double>(s, "outlier_sigma");
    auto_ratio = get<double>(s, "auto_ratio");
    bound_lo = get<double>(s, "bound_lo");
    bound_hi = get<double>(s, "bound_hi");
    trust_samples = get<long>(s, "trust_samples");
    memory = get<long>(s, "memory");
    record_every = get<long>(s, "record_every");
    fs = get<double>(s, "fs");
    ds = get<double>(s, "ds");
    vs = get<double>(s, "vs");
    k_belief = get<double>(s, "k_belief");
    search = get<double>(s, "search");
    threshold = get<double>(s, "threshold");
    plane_d = get<double>(s, "plane_d");
    n = get<Vector3d>(s, "normal");
    pen_op = get<double>(s, "pen_op");
    belief.init(s);
    auto fl = get<py::list>(s, "fits");
    fits.clear();
    for (auto item : fl) {
      py::dict f = item.cast<py::dict>();
      IdFit fit;
      fit.kind = get<int>(f, "kind");
      fit.p = fit.kind == 0 ? 3 : 6;
      fit.polynomial = fit.p > 3;
      fit.trusted = get<bool>(f, "trusted");
      IdRLS & q = fit.rls;
      q.p = fit.p;
      q.A = get<MatrixXd>(f, "A");
      q.b = get<VectorXd>(f, "b");
      q.theta = get<VectorXd>(f, "theta");
      q.theta0 = get<VectorXd>(f, "theta0");
      q.lam = get<double>(f, "forgetting");
      q.w = get<double>(f, "prior_weight");
      q.s2 = get<double>(f, "s2");
      q.syy = get<double>(f, "syy");
      q.neff = get<double>(f, "neff");
      q.n = get<long>(f, "n");
      q.has_error = false;
      q.size();
      fits.push_back(fit);
    }
    current = get<int>(s, "current");
    previous = get<int>(s, "previous");
    beta_blend = get<double>(s, "blend");
    trusted = get<bool>(s, "trusted");
    contact = get<bool>(s, "contact");
    has_t_trusted = !s["t_trusted"].is_none();
    t_trusted = has_t_trusted ? get<double>(s, "t_trusted") : 0.0;
    held = get<long>(s, "held");
    lost = get<long>(s, "lost_samples");
    count = get<long>(s, "count");
    d_lo = get<double>(s, "d_lo");
    d_hi = get<double>(s, "d_hi");
    surf = get<double>(s, "surface");
    y = get<double>(s, "y");
    d_meas = get<double>(s, "d_meas");
    v_meas = get<double>(s, "v_meas");
    ring_g = get<RowMat>(s, "ring_g");
    ring_y = get<VectorXd>(s, "ring_y");
    ring_d = get<VectorXd>(s, "ring_d");
    sw_t.clear();
    sw_fit.clear();
    a = get<double>(s, "src_a");
    r = get<VectorXd>(s, "src_r");
    p_hat = get<VectorXd>(s, "src_p_hat");
    s_beta = get<VectorXd>(s, "src_beta");
    G = get<MatrixXd>(s, "src_G");
    u_prev = get<MatrixXd>(s, "src_u_prev");
    s_first = get<bool>(s, "src_first");
    const long nv = r.size();
    s_tmp = VectorXd::Zero(nv);
    beta_new = VectorXd::Zero(nv);
    u = MatrixXd::Zero(nv, G.cols());
    c = VectorXd::Zero(nv);
    gn = VectorXd::Zero(nv);
    have_est = false;
  }

  py::dict state() const {
    py::dict s;
    py::list fl;
    for (const IdFit & f : fits) {
      py::dict d;
      d["trusted"] = f.trusted;
      d["A"] = f.rls.A;
      d["b"] = f.rls.b;
      d["theta"] = f.rls.theta;
      d["theta0"] = f.rls.theta0;
      d["s2"] = f.rls.s2;
      d["syy"] = f.rls.syy;
      d["neff"] = f.rls.neff;
      d["n"] = f.rls.n;
      if (f.rls.has_error) d["last_error"] = f.rls.last_error;
      fl.append(d);
    }
    s["fits"] = fl;
    s["search"] = search;
    s["current"] = current;
    s["previous"] = previous;
    s["blend"] = beta_blend;
    s["trusted"] = trusted;
    s["contact"] = contact;
    s["t_trusted"] = has_t_trusted ? py::object(py::float_(t_trusted)) : py::object(py::none());
    s["held"] = held;
    s["lost_samples"] = lost;
    s["count"] = count;
    s["d_lo"] = d_lo;
    s["d_hi"] = d_hi;
    s["surface"] = surf;
    s["y"] = y;
    s["d_meas"] = d_meas;
    s["v_meas"] = v_meas;
    s["ring_g"] = MatrixXd(ring_g);
    s["ring_y"] = ring_y;
    s["ring_d"] = ring_d;
    py::list sw;
    for (size_t i = 0; i < sw_t.size(); ++i) sw.append(py::make_tuple(sw_t[i], sw_fit[i]));
    s["switches"] = sw;
    s["src_r"] = r;
    s["src_p_hat"] = p_hat;
    s["src_beta"] = s_beta;
    s["src_G"] = G;
    s["src_u_prev"] = u_prev;
    s["src_first"] = s_first;
    return s;
  }

  // ------------------------------------------------------------ the law
  double clamped(const IdFit & f, double d, double & rest) const {
    rest = 0.0;
    if (f.polynomial && d_hi > d_lo) {
      if (d > d_hi) {
        rest = d - d_hi;
        return d_hi;
      }
      if (d < d_lo) {
        rest = d - d_lo;
        return d_lo;
      }
    }
    return d;
  }
  double fit_slope(IdFit & f, double d) {
    double rest;
    const double de = clamped(f, d, rest);
    const double * dphi = f.dd(de / ds, 0.0);
    return IdRLS::dot(f.rls.theta.data(), dphi, f.p) * fs / ds;
  }
  double fit_force(IdFit & f, double d, double v) {
    double rest;
    const double de = clamped(f, d, rest);
    const double * phi = f.basis(de / ds, v / vs);
    double out = IdRLS::dot(f.rls.theta.data(), phi, f.p) * fs;
    if (rest != 0.0) out += rest * fit_slope(f, de);
    return out;
  }
  double fit_damping(IdFit & f, double d) {
    double rest;
    const double de = clamped(f, d, rest);
    const double * dphi = f.dv(de / ds, 0.0);
    return IdRLS::dot(f.rls.theta.data(), dphi, f.p) * fs / vs;
  }
  // the law in use once trusted (before trust the controller reads the belief's only
  // through the contact gate and the estimates)
  double force(double d, double v) {
    double f = fit_force(fits[current], d, v);
    if (previous >= 0)
      f = beta_blend * f + (1.0 - beta_blend) * fit_force(fits[previous], d, v);
    return f;
  }
  double slope(double d) {
    double k = fit_slope(fits[current], d);
    if (previous >= 0) k = beta_blend * k + (1.0 - beta_blend) * fit_slope(fits[previous], d);
    return std::min(std::max(k, bound_lo * k_belief), bound_hi * k_belief);
  }
  double inverse(double f, double d0, double v) {
    double d = d0;
    for (int i = 0; i < 8; ++i) {
      const double k = slope(d);
      const double step = (f - force(d, v)) / k;
      d += step;
      if (std::abs(step) < 1e-13) break;
    }
    return d;
  }
  double surface_of(IdFit & f, double d) {
    for (int i = 0; i < 20; ++i) {
      const double k = fit_slope(f, d);
      if (!(k > 0)) break;
      const double step = -fit_force(f, d, 0.0) / k;
      d += step;
      if (std::abs(step) < 1e-12) break;
    }
    return d;
  }
  const double * regressor(IdFit & f, double d, double v) { return f.basis(d / ds, v / vs); }
  // what the law reads of a moving surface and an estimated normal: none here
  double surface_rate() const { return 0.0; }
  double surface_accel() const { return 0.0; }
  const Vector3d * force_normal() const { return nullptr; }

  // ------------------------------------------------------------ trust
  void check_trust(double t) {
    for (IdFit & f : fits) {
      if (f.trusted || f.rls.n < trust_samples) continue;
      bool ok = true;
      for (double d : {d_lo, d_hi}) {
        const double k = fit_slope(f, d);
        if (!(k > 0.0)) {
          ok = false;
          break;
        }
        double g[6];
        const double * phi = regressor(f, d, 0.0);
        for (int i = 0; i < f.p; ++i) g[i] = phi[i];
        if (f.rls.prediction_std(g) * fs > trust_tolerance * fs) {
          ok = false;
          break;
        }
      }
      if (ok) {
        const double k = fit_slope(f, 0.5 * (d_lo + d_hi));
        ok = bound_lo * k_belief <= k && k <= bound_hi * k_belief;
      }
      f.trusted = ok;
    }
    int best = fits[current].trusted ? current : -1;
    for (int i = 0; i < (int)fits.size(); ++i) {
      const IdFit & f = fits[i];
      if (!f.trusted || i == best) continue;
      if (best < 0) {
        best = i;
      } else if (f.rls.s2 < (auto_ratio * auto_ratio) * fits[best].rls.s2 && f.p > fits[best].p) {
        best = i;
      }
    }
    if (best >= 0) {
      if (trusted && best != current) {
        previous = current;
        beta_blend = 0.0;
        sw_t.push_back(t);
        sw_fit.push_back(best);
      }
      current = best;
      if (!trusted) {
        trusted = true;
        has_t_trusted = true;
        t_trusted = t;
        sw_t.push_back(t);
        sw_fit.push_back(best);
      }
    }
  }

  // ------------------------------------------------------------ sample
  void update(double t, const MatrixXd & M, const MatrixXd & Mdot, const VectorXd & h,
              const MatrixXd & J, const Vector3d & p, const Vector3d & pdot, const VectorXd & v,
              const VectorXd & tau_prev, const Vector3d & f_hat, const Vector3d & fm) {
    const double d = plane_d - (p[0] * n[0] + p[1] * n[1] + p[2] * n[2]);
    const double dv = -(pdot[0] * n[0] + pdot[1] * n[1] + pdot[2] * n[2]);
    d_meas = d;
    v_meas = dv;
    const long nv = v.size();
    if (source == 0) {
      matched_momentum_update(M, Mdot, h, v, tau_prev, dt, gain, beta_new, s_beta, p_hat, r,
                              s_first);
      // c^T = n^T (J J^T)^-1 J, the products written out
      Eigen::Matrix3d A3;
      damped_gram3(J, A3);
      const double * Jd = J.data();  // 3 x nv, column-major
      const Vector3d w = A3.partialPivLu().solve(n);
      for (long k = 0; k < nv; ++k)
        c[k] = Jd[3 * k] * w[0] + Jd[1 + 3 * k] * w[1] + Jd[2 + 3 * k] * w[2];
      y = IdRLS::dot(c.data(), r.data(), (int)nv);
    } else if (source == 2) {
      y = -(fm[0] * n[0] + fm[1] * n[1] + fm[2] * n[2]);
    } else {
      y = -(f_hat[0] * n[0] + f_hat[1] * n[1] + f_hat[2] * n[2]);
    }
    if (previous >= 0) {
      beta_blend += dt / time_constant;
      if (beta_blend >= 1.0) previous = -1;
    }
    bool in_contact;
    if (trusted) {
      in_contact = d > surf;
    } else {
      in_contact = y > threshold && belief.normal_force(d - search, 0.0) > 0.0;
    }
    contact = in_contact;
    if (in_contact) {
      held += 1;
      lost = 0;
    } else {
      held = 0;
      lost += 1;
    }
    if (source == 0) {
      const double * Jd = J.data();  // 3 x nv, column-major
      for (long i = 0; i < nv; ++i)
        gn[i] = Jd[3 * i] * n[0] + Jd[1 + 3 * i] * n[1] + Jd[2 + 3 * i] * n[2];
      if (in_contact) {
        int col = 0;
        for (IdFit & f : fits) {
          const double * phi = regressor(f, d, dv);
          for (long i = 0; i < nv; ++i)
            for (int j = 0; j < f.p; ++j) u(i, col + j) = gn[i] * phi[j];
          col += f.p;
        }
      } else {
        u.setZero();
      }
      // MatchedMomentumSource.filter, element by element
      const double cf = 0.5 * (1.0 - a);
      double *Gd = G.data(), *upd = u_prev.data();
      const double * ud = u.data();
      for (long i = 0, m = G.size(); i < m; ++i) {
        Gd[i] = Gd[i] * a + cf * (upd[i] + ud[i]);
        upd[i] = ud[i];
      }
    }
    if (!(in_contact && held >= memory)) return;
    const long ring = ring_y.size();
    const long slot = count % ring;
    count += 1;
    int col = 0;
    for (IdFit & f : fits) {
      if (source == 0) {
        for (int j = 0; j < f.p; ++j) {
          double s = 0.0;
          for (long i = 0; i < nv; ++i) s += c[i] * G(i, col + j);
          ring_g(slot, col + j) = s;
        }
      } else {
        const double * phi = regressor(f, d, dv);
        for (int j = 0; j < f.p; ++j) ring_g(slot, col + j) = phi[j];
      }
      col += f.p;
    }
    ring_y[slot] = y;
    ring_d[slot] = d;
    const long lag = ring - 1;
    if (held < memory + lag) return;
    const long old = (count - 1 - lag) % ring;
    const double yo = ring_y[old], dold = ring_d[old];
    col = 0;
    for (IdFit & f : fits) {
      double g[6];
      for (int j = 0; j < f.p; ++j) g[j] = ring_g(old, col + j);
      col += f.p;
      const double ys = yo / fs;
      IdRLS & q = f.rls;
      if (f.trusted && q.n > 10) {
        const double e = q.error(g, ys);
        if (e * e > (outlier_sigma * outlier_sigma) * q.s2) continue;
      }
      q.add(g, ys);
    }
    d_lo = std::min(d_lo, dold);
    d_hi = std::max(d_hi, dold);
    check_trust(t);
    if (trusted) {
      double s0 = std::isfinite(surf) ? surf : (std::isfinite(d_lo) ? d_lo : 0.0);
      surf = surface_of(fits[current], s0);
    }
  }

  // ------------------------------------------------------------ the recorder
  // ContactIdentifier.estimates() (stiffness, surface_offset, exponent, damping, residual)
  void estimates(double * out) {
    IdFit & f = fits[current];
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double hh = 0.01 * ds;
    double d, k, fo, b, k2;
    if (trusted) {
      d = inverse(0.5 * fs, pen_op + search, 0.0);
      k = fit_slope(f, d);
      fo = fit_force(f, d, 0.0);
      b = fit_damping(f, d);
      k2 = (fit_slope(f, d + hh) - fit_slope(f, d - hh)) / (2.0 * hh);
    } else {
      d = pen_op + search;
      const double x = d - search;
      k = belief.stiffness(x);
      fo = belief.normal_force(x, 0.0);
      b = belief.damping(x);
      k2 = (belief.stiffness(x + hh) - belief.stiffness(std::max(x - hh, 0.0))) / (2.0 * hh);
    }
    const double ratio = k > 0 ? fo * k2 / (k * k) : nan;
    const double expo = ratio < 1.0 ? 1.0 / (1.0 - ratio) : nan;
    out[0] = k;
    out[1] = (k > 0 && std::isfinite(expo)) ? d - expo * fo / k : nan;
    out[2] = expo;
    out[3] = b;
    out[4] = f.rls.n ? std::sqrt(f.rls.s2) * fs : nan;
  }
};

// The prior of each fit moved with the contact search (BasisIdentifier.move_prior):
// the least-squares fit of the belief over the task's grid, the basis shifted by `shift`
inline void id_move_prior(Identifier & id, const VectorXd & grid_d, const VectorXd & grid_v,
                          const VectorXd & grid_y, double shift) {
  id.search = shift;
  for (IdFit & f : id.fits) {
    MatrixXd Gm(grid_d.size() * grid_v.size(), f.p);
    long row = 0;
    for (long i = 0; i < grid_d.size(); ++i)
      for (long j = 0; j < grid_v.size(); ++j) {
        const double * phi = f.basis((grid_d[i] + shift) / id.ds, grid_v[j] / id.vs);
        for (int c = 0; c < f.p; ++c) Gm(row, c) = phi[c];
        ++row;
      }
    const VectorXd th0 = Gm.completeOrthogonalDecomposition().solve(grid_y);
    IdRLS & q = f.rls;  // RecursiveLeastSquares.shift_prior
    q.b += q.w * (th0 - q.theta0);
    q.syy += q.w * (IdRLS::dot(th0.data(), th0.data(), q.p) -
                    IdRLS::dot(q.theta0.data(), q.theta0.data(), q.p));
    q.theta0 = th0;
    if (!q.solve(q.A, q.b, q.th)) throw py::value_error("native identification: singular matrix");
    q.theta = q.th;
  }
}

// NormalCorrection (ttcaf_pin/control/ik_corrector.py): the planned joint reference moved
// exactly along the believed normal, Newton steps on its own Data. Its work space is sized
// once (init): a sample allocates nothing (the same Eigen expressions into buffers).
struct NormalCorr {
  pin::Data data;
  pin::FrameIndex fid = 0;
  int dim = 3;
  bool plain = true;
  VectorXd dq;
  Vector3d n = Vector3d::Zero();
  VectorXd Qk, Vk, Ak, xd, xdd, err, bv, zero, qn, dx, rhs, sol, x;
  MatrixXd J, Ap;
  pin::Data::Matrix6x J6;
  SmallLU lu;

  void init(const pin::Model & model, int frame, bool plain_, const Vector3d & normal,
            const VectorXd & dq0) {
    data = pin::Data(model);
    fid = static_cast<pin::FrameIndex>(frame);
    dim = model.nv >= 6 ? 6 : 3;
    plain = plain_;
    n = normal;
    dq = dq0;
    const long nq = model.nq, nv = model.nv;
    Qk.resize(nq);
    Vk.resize(nv);
    Ak.resize(nv);
    qn.resize(nq);
    zero = VectorXd::Zero(nv);
    dx.resize(nv);
    xd.resize(dim);
    xdd.resize(dim);
    err.resize(dim);
    bv.resize(dim);
    x.resize(dim);
    J.resize(dim, nv);
    J6 = pin::Data::Matrix6x::Zero(6, nv);
    const long m = std::min<long>(dim, nv);  // the normal equations' size
    Ap.resize(m, m);
    rhs.resize(m);
    sol.resize(m);
    // the frame's support: one-degree-of-freedom joints with a constant motion subspace?
    fast_bias = true;
    sup_v.clear();
    for (pin::JointIndex j : model.supports[model.frames[fid].parentJoint]) {
      if (j == 0) continue;
      const std::string nm = model.joints[j].shortname();
      static const char * ok[] = {"JointModelRX", "JointModelRY", "JointModelRZ",
                                  "JointModelRevoluteUnaligned", "JointModelRUBX",
                                  "JointModelRUBY", "JointModelRUBZ",
                                  "JointModelRevoluteUnboundedUnaligned", "JointModelPX",
                                  "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"};
      bool known = false;
      for (const char * o : ok) known = known || nm == o;
      if (!known || model.joints[j].nv() != 1) fast_bias = false;
      sup_v.push_back(model.joints[j].idx_v());
    }
  }
  void integ(const pin::Model & m, const VectorXd & q, const VectorXd & v, VectorXd & out) const {
    if (plain) {
      out = q + v;
    } else {
      pin::integrate(m, q, v, out);
    }
  }
  // out = J^+ x (J the member Jacobian, out of size nv); factor = false: J has not changed
  // since the last call, whose factorisation of the normal equations is reused. The
  // products are written out (sums in the order of the inner index), the small solve is
  // SmallLU's
  void pinv_apply(const VectorXd & xv, VectorXd & out, bool factor = true) {
    const long r = J.rows(), c = J.cols();
    const double * Jd = J.data();  // column-major: J(i, j) = Jd[i + r j]
    if (c <= r) {
      if (factor) {
        for (long i = 0; i < c; ++i)
          for (long j = i; j < c; ++j) {
            double s = 0.0;
            for (long k = 0; k < r; ++k) s += Jd[k + r * i] * Jd[k + r * j];
            Ap(i, j) = s;
            Ap(j, i) = s;
          }
        Ap.diagonal().array() += 1e-12;
        lu.compute(Ap);
      }
      for (long i = 0; i < c; ++i) {
        double s = 0.0;
        for (long k = 0; k < r; ++k) s += Jd[k + r * i] * xv[k];
        rhs[i] = s;
      }
      lu.solve(rhs.data(), out.data());
      return;
    }
    if (factor) {
      for (long i = 0; i < r; ++i)
        for (long j = i; j < r; ++j) {
          double s = 0.0;
          for (long k = 0; k < c; ++k) s += Jd[i + r * k] * Jd[j + r * k];
          Ap(i, j) = s;
          Ap(j, i) = s;
        }
      Ap.diagonal().array() += 1e-12;
      lu.compute(Ap);
    }
    lu.solve(xv.data(), sol.data());
    for (long i = 0; i < c; ++i) {
      double s = 0.0;
      for (long k = 0; k < r; ++k) s += Jd[k + r * i] * sol[k];
      out[i] = s;
    }
  }
  // x = y - J w (written out)
  void sub_jw(const VectorXd & y, const VectorXd & w, VectorXd & out) const {
    const long r = J.rows(), c = J.cols();
    const double * Jd = J.data();
    for (long i = 0; i < r; ++i) {
      double s = 0.0;
      for (long k = 0; k < c; ++k) s += Jd[i + r * k] * w[k];
      out[i] = y[i] - s;
    }
  }
  // The frame's classical acceleration at zero joint acceleration (LOCAL_WORLD_ALIGNED),
  // from the columns of J6 at q when every joint of the frame's support has one degree of
  // freedom and a constant motion subspace (revolute, prismatic: no joint bias): each
  // world column S_j moves as V_parent(j) x S_j, so the spatial acceleration at the
  // frame's point is sum_j (V_parent(j) x S_j) v_j, V the sum of the columns times v up
  // to that joint; the classical linear part adds w x v. The same quantity as
  // forwardKinematics(q, v, 0) then getFrameClassicalAcceleration, to rounding, without
  // a kinematics pass.
  bool fast_bias = false;
  std::vector<long> sup_v;
  void bias_fast(const VectorXd & vel, Vector3d & lin, Vector3d & ang) const {
    Vector3d Vl = Vector3d::Zero(), Vw = Vector3d::Zero();
    Vector3d Al = Vector3d::Zero(), Aw = Vector3d::Zero();
    for (const long c : sup_v) {
      const Vector3d l = J6.col(c).head<3>(), w = J6.col(c).tail<3>();
      const double vj = vel[c];
      Al += (Vw.cross(l) + Vl.cross(w)) * vj;
      Aw += Vw.cross(w) * vj;
      Vl += l * vj;
      Vw += w * vj;
    }
    lin = Al + Vw.cross(Vl);
    ang = Aw;
  }
  // J and data.oMf[fid] at q (the frame's placement as framesForwardKinematics gives it:
  // the same kinematics pass over the frame's support, the same product)
  void jacobian(const pin::Model & m, const VectorXd & q) {
    // (J6's columns outside the frame's support stay the zeros init set)
    pin::computeFrameJacobian(m, data, q, fid, pin::LOCAL_WORLD_ALIGNED, J6);
    J = J6.topRows(dim);
  }
  // (q, v, a) of sample k (Q, V, A: the plan's rows) with the contact point at
  // path(t) - n depth
  template <class Row>
  void solve(const pin::Model & m, const Row & Qr, const Row & Vr, const Row & Ar,
             const Vector3d & path_p, const Vector3d & path_v, const Vector3d & path_a,
             double depth, double rate, double acc, VectorXd & q, VectorXd & v, VectorXd & a) {
    Qk = Qr.transpose();
    Vk = Vr.transpose();
    Ak = Ar.transpose();
    xd.setZero();
    xdd.setZero();
    Eigen::Matrix3d R_ref;
    if (dim == 6) {
      pin::forwardKinematics(m, data, Qk, Vk, Ak);
      pin::updateFramePlacement(m, data, fid);
      R_ref = data.oMf[fid].rotation();
      xd.tail<3>() = pin::getFrameVelocity(m, data, fid, pin::LOCAL_WORLD_ALIGNED).angular();
      xdd.tail<3>() =
          pin::getFrameClassicalAcceleration(m, data, fid, pin::LOCAL_WORLD_ALIGNED).angular();
    }
    const Vector3d target = path_p - n * depth;
    integ(m, Qk, dq, q);
    // Newton from the last correction; the Jacobian's own kinematics pass gives the
    // placement the task error reads (so one pass per iterate, and the Jacobian at the
    // final iterate is the one the velocity and acceleration use)
    bool j_at_q = false;
    for (int it = 0; it < 2; ++it) {
      jacobian(m, q);
      j_at_q = true;
      const pin::SE3 & oMf = data.oMf[fid];
      err.head<3>() = target - oMf.translation();
      if (dim == 6) {
        const Eigen::Matrix3d Rerr = R_ref * oMf.rotation().transpose();
        err.tail<3>() = pin::log3(Rerr);
      }
      if (err.dot(err) < 1e-26) break;
      pinv_apply(err, dx);
      integ(m, q, dx, qn);
      q = qn;
      j_at_q = false;
    }
    if (!j_at_q) jacobian(m, q);
    xd.head<3>() = path_v - n * rate;
    xdd.head<3>() = path_a - n * acc;
    sub_jw(xd, Vk, x);
    pinv_apply(x, dx);
    v = Vk + dx;
    if (fast_bias) {
      Vector3d bl, ba;
      bias_fast(v, bl, ba);
      bv.head<3>() = bl;
      if (dim == 6) bv.tail<3>() = ba;
    } else {
      pin::forwardKinematics(m, data, q, v, zero);
      const pin::Motion bias =
          pin::getFrameClassicalAcceleration(m, data, fid, pin::LOCAL_WORLD_ALIGNED);
      bv.head<3>() = bias.linear();
      if (dim == 6) bv.tail<3>() = bias.angular();
    }
    x = xdd - bv;
    sub_jw(x, Ak, x);
    pinv_apply(x, dx, false);  // the same J: its factorisation again
    a = Ak + dx;
    if (plain) {
      dq = q - Qk;
    } else {
      pin::difference(m, Qk, q, dq);
    }
  }
};
