// What the controller of a simulate run receives (ttcaf_pin/realdata/measurement.py,
// MeasurementModel.measure, [simulation] measurement = "realistic"), and the momentum
// observer's probe of it (ttcaf_pin/realdata/probe.py, ProbedMomentum).
//
// Measurement: each sample, q rounded to q_quantum on the joint angles (continuous
// joints: the angle, then cos / sin), v delayed by velocity_lag (linear interpolation
// between the samples of a history of the true v) plus Gaussian noise, or with
// probability repeat + skip the previous measurement again; the loop's velocity the
// difference of the measured q over the samples since the last fresh one when the model
// chooses it (MeasurementModel.loop_velocity). The random numbers are the Python loop's:
// drawn upfront in its order (MeasurementModel.native_spec), one stale flag and one
// noise row per sample, so both paths consume the same stream.
//
// Probe: the controller's (t, q, v) of its first n estimator updates; simulate's run
// stops at the start of the sample after the last one (status 6), Python computes the
// gain from them (ProbedMomentum.native_probe_end) and the run resumes with it
// (Sim.observer_gain keeps the residual continuous, as ProbedMomentum._switch).
// Included by native.cpp (after its helpers: get, RowMat).

struct Measurement {
  bool on = false;
  bool difference = false;  // the loop's velocity: the difference of the measured q
  bool plain = true;        // q and v the same size (no continuous joints)
  long n = 2;               // history rows: ceil(lag / dt) + 2
  long i0 = 0, i1 = 0;      // the interpolation's rows
  double w = 0.0, dt = 1e-3, quantum = 0.0;
  std::vector<long> cq, cv;  // continuous joints: q index (cos, sin), v index
  std::vector<int> stale;    // per sample: the previous measurement again
  RowMat noise;              // per sample: the velocity noise (rad/s), or empty
  // state
  RowMat hist;  // ring of the true v, the newest at row head
  long head = 0, since = 1;
  bool have_last = false, have_prev = false;
  VectorXd qm, vm, q_prev, a, dq;

  void init(const py::dict & c, long nq, long nv) {
    on = true;
    difference = get<bool>(c, "difference");
    plain = get<bool>(c, "plain");
    n = get<long>(c, "history");
    i0 = get<long>(c, "i0");
    i1 = get<long>(c, "i1");
    w = get<double>(c, "w");
    dt = get<double>(c, "dt");
    quantum = get<double>(c, "q_quantum");
    cq = c["continuous_q"].cast<std::vector<long>>();
    cv = c["continuous_v"].cast<std::vector<long>>();
    stale = c["stale"].cast<std::vector<int>>();
    if (!c["noise"].is_none()) noise = get<RowMat>(c, "noise");
    hist = RowMat::Zero(n, nv);
    head = 0;
    since = 1;
    have_last = have_prev = false;
    qm = VectorXd::Zero(nq);
    vm = VectorXd::Zero(nv);
    q_prev = qm;
    a = vm;
    dq = vm;
  }

  // the measured (qm, vm) of sample k from the true (q, v)
  void measure(const pin::Model & model, long k, const VectorXd & q, const VectorXd & v) {
    if (k >= (long)stale.size()) throw std::runtime_error("measurement: sample out of range");
    if (!have_last) {  // the first call: the history is the initial v
      for (long r = 0; r < n; ++r) hist.row(r) = v.transpose();
    }
    head = (head + n - 1) % n;  // np.roll(hist, 1); hist[0] = v
    hist.row(head) = v.transpose();
    if (have_last && stale[k]) {
      ++since;
      return;
    }
    vm = (1.0 - w) * hist.row((head + i0) % n).transpose() +
         w * hist.row((head + i1) % n).transpose();
    if (noise.rows() > 0) vm += noise.row(k).transpose();
    qm = q;
    if (quantum > 0.0) {
      if (plain) {
        for (long i = 0; i < qm.size(); ++i) qm[i] = std::nearbyint(qm[i] / quantum) * quantum;
      } else {  // on the angles: Robot.angles_from_q, round, Robot.q_from_angles
        for (size_t c = 0; c < cq.size(); ++c) {
          const long iq = cq[c];
          const double ang = std::atan2(qm[iq + 1], qm[iq]);
          const double r = std::nearbyint(ang / quantum) * quantum;
          qm[iq] = std::cos(r);
          qm[iq + 1] = std::sin(r);
        }
        for (long i = 0; i < qm.size(); ++i) {
          if (is_continuous(i)) continue;
          qm[i] = std::nearbyint(qm[i] / quantum) * quantum;
        }
      }
    }
    if (difference) {
      if (have_prev) {
        if (plain) {
          dq = qm - q_prev;
        } else {
          pin::difference(model, q_prev, qm, dq);
        }
        vm = dq / (static_cast<double>(since) * dt);
      }
      q_prev = qm;
      have_prev = true;
    }
    since = 1;
    have_last = true;
  }

  bool is_continuous(long iq) const {
    for (long c : cq)
      if (iq == c || iq == c + 1) return true;
    return false;
  }
};

struct Probe {
  long n = 0, count = 0;
  bool handed = false;  // the run stopped for it already
  VectorXd t;
  RowMat Q, V;

  void init(long samples, long nq, long nv) {
    n = samples;
    count = 0;
    handed = false;
    t = VectorXd::Zero(n);
    Q = RowMat::Zero(n, nq);
    V = RowMat::Zero(n, nv);
  }
  // an estimator update at (t, q, v) (ProbedMomentum.update)
  void record(double tk, const VectorXd & q, const VectorXd & v) {
    if (count >= n) return;
    t[count] = tk;
    Q.row(count) = q.transpose();
    V.row(count) = v.transpose();
    ++count;
  }
  // at the start of a sample: the probe is full and Python has not had it yet
  bool stop() {
    if (n == 0 || count < n || handed) return false;
    handed = true;
    return true;
  }
};
