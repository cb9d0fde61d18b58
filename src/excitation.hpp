// Calibration's free-space excitation (ttcaf_pin.scenario.calibration._run_python, its
// Python twin): a computed-torque law on the URDF model tracks the multisine about the
// start pose on the simulated arm (Plant), one control period at a time, and the log keeps
// what a real robot has (the measured q and v, the torque applied after the effort limit).
// Per sample the same operations as the Python loop: the measurement q + noise, v + noise
// (the noise drawn in Python, in the loop's order), crba and computeCoriolisMatrix and
// computeGeneralizedGravity (Robot.compute's M and h = C v + g), u = a_d + kd (v_d - v) +
// kp (q_d - q), tau = clip(M u + h), then `substeps` plant steps.
// (Included by native.cpp inside its anonymous namespace, after Plant.)

struct Excitation {
  pin::Model model;  // the controller's (URDF) model
  pin::Data data;
  bool plain = true;
  Plant plant;
  bool rk4 = true;

  // joint configuration q + dq (Robot.integrate)
  void integrate(const VectorXd & q, const VectorXd & dq, VectorXd & out) {
    if (plain) {
      out = q + dq;
    } else {
      VectorXd qq = q, dd = dq;
      pin::integrate(model, qq, dd, out);
    }
  }
  // q1 - q0 (Robot.difference)
  void difference(const VectorXd & q0, const VectorXd & q1, VectorXd & out) {
    if (plain) {
      out = q1 - q0;
    } else {
      VectorXd a = q0, b = q1;
      pin::difference(model, a, b, out);
    }
  }

  // Returns (Q, V, TAU, k_bad): the measured states and applied torques of every sample,
  // and the sample after which the state became non-finite (-1: none; the rows from it on
  // are left zero as the Python loop leaves them unwritten).
  py::tuple run(const RowMat & QD, const RowMat & VEL, const RowMat & ACC, double kp, double kd,
                const VectorXd & lim, const RowMat & NQ, const RowMat & NV, VectorXd q, double dt,
                int substeps) {
    const long N = QD.rows();
    const int nv = model.nv, nq = model.nq;
    const bool noisy = NQ.rows() == N && N > 0;
    RowMat Q = RowMat::Zero(N, nq), V = RowMat::Zero(N, nv), TAU = RowMat::Zero(N, nv);
    VectorXd v = VectorXd::Zero(nv), qm(nq), vm(nv), e(nv), u(nv), tau(nv), h(nv), qd(nq), dq(nv);
    const double hstep = dt / substeps;
    long bad = -1;
    for (long k = 0; k < N; ++k) {
      if (noisy) {
        dq = NQ.row(k).transpose();
        integrate(q, dq, qm);
        vm = v + NV.row(k).transpose();
      } else {
        qm = q;
        vm = v;
      }
      pin::crba(model, data, CRef(qm));
      data.M.triangularView<Eigen::StrictlyLower>() =
          data.M.transpose().triangularView<Eigen::StrictlyLower>();
      pin::computeCoriolisMatrix(model, data, CRef(qm), CRef(vm));
      pin::computeGeneralizedGravity(model, data, CRef(qm));
      h.noalias() = data.C * vm;
      h += data.g;
      qd = QD.row(k).transpose();
      difference(qm, qd, e);
      u = ACC.row(k).transpose();
      u += kd * (VEL.row(k).transpose() - vm);
      u += kp * e;
      tau.noalias() = data.M * u;
      tau += h;
      tau = tau.cwiseMax(-lim).cwiseMin(lim);
      Q.row(k) = qm.transpose();
      V.row(k) = vm.transpose();
      TAU.row(k) = tau.transpose();
      if (k == N - 1) break;
      for (int s = 0; s < substeps; ++s) plant.step(q, v, tau, hstep, rk4);
      if (!(q.allFinite() && v.allFinite())) {
        bad = k;
        break;
      }
    }
    return py::make_tuple(Q, V, TAU, bad);
  }
};

void register_excitation(py::module_ & m) {
  py::class_<Excitation>(m, "Excitation")
      .def(py::init([](py::handle ctrl_model, py::handle plant_model, const py::dict & plant_cfg,
                       bool plain, bool rk4) {
        auto x = std::make_unique<Excitation>();
        x->model = model_from(ctrl_model);
        x->data = pin::Data(x->model);
        x->plain = plain;
        x->rk4 = rk4;
        configure_plant(x->plant, plant_model, plant_cfg);
        return x;
      }))
      .def("run", &Excitation::run);
}
