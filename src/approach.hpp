// The approach phase of a simulate run (ttcaf_pin/task/approach.py, ApproachReference):
// the state machine of ApproachReference.joint_reference (approach along the believed
// normal on the pre-solved joint samples of the approach line, contact detection on the
// previous sample's normal force estimate, the quintic force ramp, then tracking on its
// own clock) and the desired force of its PhasedForce. Everything is read from
// ApproachReference.native_spec() (its tables and its state after reset); the state is
// handed back through Sim.state()["approach"] (ApproachReference.native_write_back).
// Included by native.cpp (after its helpers: get, RowMat).

struct Approach {
  bool on = false;
  // the approach profile, one row per sample: depth s (m below the believed surface), s', s''
  VectorXd S, Sd, Sdd;
  // the approach line's joint samples on a uniform depth grid (count x nq, count x nv)
  RowMat LQ, LdQ, LddQ;
  double ds = 1.0, s_lo = 0.0, s0 = 0.0, dt = 1e-3, threshold = 0.0, ramp_time = 0.5;
  long hold_samples = 0;  // detection off before this sample (ApproachReference.hold)
  long confirm_samples = 1, above = 0;  // samples above the threshold: needed, so far
  long count = 0, traj_last = 0;
  Vector3d p0 = Vector3d::Zero(), n = Vector3d::Zero();
  // the belief (0 spring, 1 kelvin-voigt, 2 hunt-crossley): normal_force(s, 0), stiffness(s)
  int b_kind = 0;
  double b_k = 0.0, b_b = 0.0, b_c15 = 0.0, b_n = 1.0;
  // state: phase 0 approach, 1 ramp, 2 track
  int phase = 0;
  double t_contact = std::numeric_limits<double>::infinity();
  double t_track = std::numeric_limits<double>::infinity();
  bool detected = false;
  double c[6] = {0, 0, 0, 0, 0, 0};
  double ramp_T = 0.5;
  Vector3d p_ref = Vector3d::Zero();
  double f_n_hat = 0.0;  // the controller's -f_hat . n of the previous sample (N)
  // an unknown surface (ApproachReference.search): the ramp re-anchored on the contact,
  // shift = s - belief.penetration_for(threshold) (search_pen) at detection
  bool search = false;
  double search_pen = 0.0, shift = 0.0;

  void init(const py::dict & a, long traj_len) {
    on = true;
    S = get<VectorXd>(a, "S");
    Sd = get<VectorXd>(a, "Sd");
    Sdd = get<VectorXd>(a, "Sdd");
    LQ = get<RowMat>(a, "line_q");
    LdQ = get<RowMat>(a, "line_dq");
    LddQ = get<RowMat>(a, "line_ddq");
    ds = get<double>(a, "ds");
    s_lo = get<double>(a, "s_lo");
    s0 = get<double>(a, "s0");
    dt = get<double>(a, "dt");
    threshold = get<double>(a, "threshold");
    hold_samples = get<long>(a, "hold_samples");
    confirm_samples = get<long>(a, "confirm_samples");
    above = get<long>(a, "above");
    ramp_time = get<double>(a, "ramp_time");
    count = LQ.rows();
    traj_last = traj_len - 1;
    p0 = get<Vector3d>(a, "p0");
    n = get<Vector3d>(a, "normal");
    b_kind = get<int>(a, "belief_kind");
    b_k = get<double>(a, "belief_k");
    b_b = get<double>(a, "belief_b");
    b_c15 = get<double>(a, "belief_c15");
    b_n = get<double>(a, "belief_exponent");
    phase = get<int>(a, "phase");
    t_contact = get<double>(a, "t_contact");
    t_track = get<double>(a, "t_track");
    detected = get<bool>(a, "detected");
    const VectorXd cc = get<VectorXd>(a, "ramp");
    for (int i = 0; i < 6; ++i) c[i] = cc[i];
    ramp_T = get<double>(a, "ramp_T");
    p_ref = get<Vector3d>(a, "p_ref");
    f_n_hat = get<double>(a, "f_n_hat");
    search = a.contains("search_pen");
    search_pen = search ? get<double>(a, "search_pen") : 0.0;
    shift = a.contains("shift") ? get<double>(a, "shift") : 0.0;
    if (S.size() < 1 || count < 1 || LdQ.rows() != count || LddQ.rows() != count ||
        Sd.size() != S.size() || Sdd.size() != S.size())
      throw py::value_error("native approach: inconsistent tables");
  }

  // ApproachReference.depth
  void depth(double t, double & s, double & sd, double & sdd) const {
    if (t >= t_contact) {
      const double tau = std::min(t - t_contact, ramp_T);
      s = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))));
      sd = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])));
      sdd = 2 * c[2] + tau * (6 * c[3] + tau * (12 * c[4] + tau * 20 * c[5]));
      return;
    }
    long k = static_cast<long>(t / dt + 0.5);
    k = std::min<long>(std::max<long>(k, 0), S.size() - 1);
    s = S[k];
    sd = Sd[k];
    sdd = Sdd[k];
  }

  // approach._quintic: (s0, v0, a0) to (s1, 0, 0) in T
  void quintic(double sa, double v0, double a0, double s1, double T) {
    Eigen::Matrix3d Am;  // as numpy's: T**k is pow
    Am(0, 0) = std::pow(T, 3);
    Am(0, 1) = std::pow(T, 4);
    Am(0, 2) = std::pow(T, 5);
    Am(1, 0) = 3 * std::pow(T, 2);
    Am(1, 1) = 4 * std::pow(T, 3);
    Am(1, 2) = 5 * std::pow(T, 4);
    Am(2, 0) = 6 * T;
    Am(2, 1) = 12 * std::pow(T, 2);
    Am(2, 2) = 20 * std::pow(T, 3);
    const Vector3d b(s1 - sa - v0 * T - 0.5 * a0 * T * T, -v0 - a0 * T, -a0);
    const Vector3d x = Am.partialPivLu().solve(b);
    c[0] = sa;
    c[1] = v0;
    c[2] = 0.5 * a0;
    c[3] = x[0];
    c[4] = x[1];
    c[5] = x[2];
  }

  // ApproachReference.joint_reference(t, f_n_hat): (q_d, v_d, a_d); the tracking plan's
  // (Q, V, A, P) rows in the track phase
  void reference(double t, const pin::Model & model, bool plain, const RowMat & Q,
                 const RowMat & V, const RowMat & A, const RowMat & P, VectorXd & q_d,
                 VectorXd & v_d, VectorXd & a_d) {
    if (phase == 0) {
      const long k = static_cast<long>(t / dt + 0.5);
      const bool ran_out = k >= S.size() - 1;
      above = f_n_hat > threshold ? above + 1 : 0;
      if ((above >= confirm_samples && k >= hold_samples) || ran_out) {
        double s, sd, sdd;
        depth(t, s, sd, sdd);
        detected = !ran_out;
        double target = s0;
        if (search) {  // re-anchored on the contact
          shift = s - search_pen;
          target += shift;
        }
        const double gap = target - s;
        double T = ramp_time;
        if (gap > 0 && sd > 0) {
          T = std::min(T, std::max(2.0 * gap / sd, 0.02));
        } else if (sd > 0) {
          T = std::min(T, 0.1);
        }
        t_contact = t;
        t_track = t + T;
        quintic(s, sd, sdd, target, T);
        ramp_T = T;
        phase = 1;
      }
    }
    if (phase == 1 && t >= t_track - 1e-12) phase = 2;
    if (phase == 2) {
      long k = static_cast<long>((t - t_track) / dt + 0.5);
      k = std::min<long>(std::max<long>(k, 0), traj_last);
      p_ref = P.row(k).transpose();
      q_d = Q.row(k).transpose();
      v_d = V.row(k).transpose();
      a_d = A.row(k).transpose();
      return;
    }
    double s, sd, sdd;
    depth(t, s, sd, sdd);
    p_ref = p0 - n * s;
    // ApproachReference._joint_at
    long i = static_cast<long>(std::nearbyint((s - s_lo) / ds));  // round half to even
    i = i < 0 ? 0 : (i >= count ? count - 1 : i);
    const double h = s - (s_lo + i * ds);
    const auto dQ = LdQ.row(i).transpose();
    const auto ddQ = LddQ.row(i).transpose();
    const VectorXd dq = dQ + ddQ * h;
    const VectorXd step = dQ * h + 0.5 * ddQ * h * h;
    if (plain) {
      q_d = LQ.row(i).transpose() + step;
    } else {
      const VectorXd q0 = LQ.row(i).transpose();
      q_d.resize(q0.size());
      pin::integrate(model, q0, step, q_d);
    }
    v_d = dq * sd;
    a_d = ddQ * (sd * sd) + dq * sdd;
  }

  // PhasedForce: (value, rate) of the desired normal force at t (N, N/s); the track's
  // sine profile on the clock t - t_track (another profile: Sim's table of the tracking
  // clock, native_spec.tracking_spec)
  void force(double t, double f_off, double f_amp, double f_freq, double & f,
             double & rate) const {
    if (t >= t_track) {
      const double tt = t - t_track;
      f = f_off + f_amp * std::sin(2.0 * M_PI * f_freq * tt);
      const double w = 2.0 * M_PI * f_freq;
      rate = f_amp * w * std::cos(w * tt);
      return;
    }
    f = rate = 0.0;
    if (t < t_contact) return;
    double s, sd, sdd;
    depth(t, s, sd, sdd);
    s -= shift;
    if (s <= 0.0) return;
    double k = b_k;
    if (b_kind == 2) {
      f = b_k * std::pow(s, b_n) * (1.0 + b_c15 * 0.0);
      if (!(f > 0.0)) f = 0.0;
      if (b_n != 1.0) k = b_n * b_k * std::pow(std::max(s, 0.0), b_n - 1.0);
    } else if (b_kind == 1) {
      f = b_k * s + b_b * 0.0;
      if (!(f > 0.0)) f = 0.0;
    } else {
      f = b_k * s;
    }
    rate = k * sd;
  }

  py::dict state() const {
    py::dict d;
    d["phase"] = phase;
    d["t_contact"] = t_contact;
    d["t_track"] = t_track;
    d["detected"] = detected;
    VectorXd cc(6);
    for (int i = 0; i < 6; ++i) cc[i] = c[i];
    d["ramp"] = cc;
    d["ramp_T"] = ramp_T;
    d["p_ref"] = p_ref;
    d["f_n_hat"] = f_n_hat;
    d["above"] = above;
    d["shift"] = shift;
    return d;
  }
};
