// MuJoCo as the compiled loop's plant (ttcaf_pin/sim/mujoco_plant.py, MujocoPlant).
//
// Compiled only when MuJoCo's headers were found at build time (setup.py defines
// TTCAF_PIN_MUJOCO). Nothing links against libmujoco: the library the Python package
// `mujoco` has loaded already is opened by its path (dlopen, RTLD_NOLOAD first) when a
// run asks for it, and its version must equal the headers' (mjVERSION_HEADER), since
// the structs are read directly. The plant's MjModel and MjData are the Python
// objects' (their `._address`): the loop leaves MuJoCo's state as the Python loop does.
//
// Per sample, the same MuJoCo calls on the same MjData as MujocoPlant.contact_force and
// MujocoPlant.advance (identity joint map; a contact mode without per-sample Python):
// qpos, qvel set; mj_forward; the contact point site_xpos; the force on the tool from
// mj_contactForce in each contact's frame (on geom[1] from geom[0]); then qpos, qvel,
// qfrc_applied set, the timestep, n mj_step.
#pragma once

#include <dlfcn.h>
#include <mujoco/mujoco.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

struct MujocoPlant {
  bool on = false;
  mjModel * m = nullptr;
  mjData * d = nullptr;
  int site = 0, tool = 0, nq = 0, nv = 0;
  void (*forward)(const mjModel *, mjData *) = nullptr;
  void (*step)(const mjModel *, mjData *) = nullptr;
  void (*contact_force_fn)(const mjModel *, const mjData *, int, mjtNum *) = nullptr;
  void (*kinematics)(const mjModel *, mjData *) = nullptr;
  mjtNum f6[6] = {0, 0, 0, 0, 0, 0};
  // a calibrated Hunt-Crossley law re-linearised at every sample (MujocoPlant._relinearise)
  // and the surface geom placed for it (SurfaceGeom.place: plane, sphere, cylinder)
  // (SurfaceGeom.place: plane, sphere, cylinder; a mesh's geom moved along the normal at
  // the contact point at every sample, re-linearised or not)
  bool track = false, moves = false;
  double hc_k = 0, hc_c15 = 0, hc_n = 1, delta_min = 0, scale = 0;
  double shift = 0;  // MujocoPlant._shift: the calibration's, or the last re-linearisation's
  // 0: a plane's position, 1: a sphere's or cylinder's size, 2: a mesh's position
  int place_kind = 0, geom = 0;
  double tool_r = 0, radius = 0, rbound_extra = 0;
  double point[3] = {0, 0, 0}, normal[3] = {0, 0, 0};  // plane; a mesh: point = pos0
  // mujoco_contact = "law": the scenario's law (the compiled Contact, through law_fn)
  // applied as -J^T f at every MuJoCo stage by a passive-force callback
  // (MujocoPlant._passive), installed around the steps as MujocoPlant.advance does
  bool law = false;
  double (*law_fn)(void *, const Eigen::Vector3d &, const Eigen::Vector3d &,
                   Eigen::Vector3d &) = nullptr;  // returns delta; f out
  void * law_ctx = nullptr;
  mjfGeneric * passive_slot = nullptr;  // &mjcb_passive
  void (*jac_site)(const mjModel *, const mjData *, mjtNum *, mjtNum *, int) = nullptr;
  std::vector<mjtNum> jacp;  // 3 x nv, row-major

  // mju_error's handler slot: MuJoCo's default handler exits the process (the Python
  // bindings intercept it call by call); around the compiled calls it throws instead
  // (a RuntimeError in Python), and the previous handler and callback come back
  void (**user_error)(const char *) = nullptr;
  static void raise_error(const char * msg) {
    throw std::runtime_error(std::string("MuJoCo error: ") + msg);
  }
  struct Guard {
    MujocoPlant & plant;
    void (*prev_error)(const char *);
    mjfGeneric prev_passive;
    MujocoPlant * prev_active;
    bool passive;
    Guard(MujocoPlant & p, bool with_passive)
        : plant(p), prev_error(*p.user_error), prev_passive(*p.passive_slot),
          prev_active(active()), passive(with_passive) {
      *p.user_error = &MujocoPlant::raise_error;
      if (passive) {
        active() = &p;
        *p.passive_slot = &MujocoPlant::passive;
      }
    }
    ~Guard() {
      *plant.user_error = prev_error;
      if (passive) {
        *plant.passive_slot = prev_passive;
        active() = prev_active;
      }
    }
  };

  static MujocoPlant *& active() {
    static thread_local MujocoPlant * plant = nullptr;
    return plant;
  }
  // p, pdot = J qvel of the contact site (after a kinematics pass); J in jacp
  void site_motion(const mjModel * mm, const mjData * dd, Eigen::Vector3d & p,
                   Eigen::Vector3d & pdot) {
    jac_site(mm, dd, jacp.data(), nullptr, site);
    const mjtNum * x = dd->site_xpos + 3 * site;
    p = Eigen::Vector3d(x[0], x[1], x[2]);
    for (int r = 0; r < 3; ++r) {
      double acc = 0.0;
      for (int j = 0; j < nv; ++j) acc += jacp[r * nv + j] * dd->qvel[j];
      pdot[r] = acc;
    }
  }
  static void passive(const mjModel * mm, mjData * dd) {
    MujocoPlant * self = active();
    if (self == nullptr) return;
    Eigen::Vector3d p, pdot, f;
    self->site_motion(mm, dd, p, pdot);
    const double delta = self->law_fn(self->law_ctx, p, pdot, f);
    if (delta > 0.0) {
      const int n = self->nv;
      const mjtNum * J = self->jacp.data();
      for (int j = 0; j < n; ++j)
        dd->qfrc_passive[j] -= f[0] * J[j] + f[1] * J[n + j] + f[2] * J[2 * n + j];
    }
  }

  template <class T>
  static T symbol(void * lib, const char * name) {
    void * s = dlsym(lib, name);
    if (s == nullptr) throw std::runtime_error(std::string("MuJoCo library lacks ") + name);
    return reinterpret_cast<T>(s);
  }

  // library: the path of the libmujoco the Python package loaded; model, data: addresses
  void init(const std::string & library, std::uintptr_t model, std::uintptr_t data, int site_id,
            int tool_geom) {
    void * lib = dlopen(library.c_str(), RTLD_NOW | RTLD_NOLOAD);
    if (lib == nullptr) lib = dlopen(library.c_str(), RTLD_NOW);
    if (lib == nullptr) throw std::runtime_error("cannot open " + library);
    const int version = symbol<int (*)(void)>(lib, "mj_version")();
    if (version != mjVERSION_HEADER)
      throw std::runtime_error("MuJoCo " + std::to_string(version) + " is not the headers' " +
                               std::to_string(mjVERSION_HEADER));
    forward = symbol<void (*)(const mjModel *, mjData *)>(lib, "mj_forward");
    step = symbol<void (*)(const mjModel *, mjData *)>(lib, "mj_step");
    contact_force_fn =
        symbol<void (*)(const mjModel *, const mjData *, int, mjtNum *)>(lib, "mj_contactForce");
    kinematics = symbol<void (*)(const mjModel *, mjData *)>(lib, "mj_kinematics");
    jac_site = symbol<void (*)(const mjModel *, const mjData *, mjtNum *, mjtNum *, int)>(
        lib, "mj_jacSite");
    passive_slot = symbol<mjfGeneric *>(lib, "mjcb_passive");
    user_error = symbol<void (**)(const char *)>(lib, "mju_user_error");
    m = reinterpret_cast<mjModel *>(model);
    d = reinterpret_cast<mjData *>(data);
    site = site_id;
    tool = tool_geom;
    nq = m->nq;
    nv = m->nv;
    jacp.assign(3 * nv, 0.0);
    on = true;
  }

  // the joint map Pinocchio q/v <-> MuJoCo qpos/qvel (MujocoPlant._map_joints) when it
  // is not the identity: per joint, q and v indices, a continuous joint's (cos, sin)
  // pair as one angle, MuJoCo's addresses
  bool identity = true;
  std::vector<long> map_iq, map_iv, map_qadr, map_dadr;
  std::vector<bool> map_cont;

  // MujocoPlant._set_state
  void set_state(const Eigen::VectorXd & q, const Eigen::VectorXd & v) {
    if (identity) {
      for (int i = 0; i < nq; ++i) d->qpos[i] = q[i];
      for (int i = 0; i < nv; ++i) d->qvel[i] = v[i];
      return;
    }
    for (size_t j = 0; j < map_iq.size(); ++j) {
      const long iq = map_iq[j];
      d->qpos[map_qadr[j]] = map_cont[j] ? std::atan2(q[iq + 1], q[iq]) : q[iq];
      d->qvel[map_dadr[j]] = v[map_iv[j]];
    }
  }
  // MujocoPlant._get_state (q, v of the Pinocchio sizes they have)
  void get_state(Eigen::VectorXd & q, Eigen::VectorXd & v) const {
    if (identity) {
      for (int i = 0; i < nq; ++i) q[i] = d->qpos[i];
      for (int i = 0; i < nv; ++i) v[i] = d->qvel[i];
      return;
    }
    q.setZero();
    v.setZero();
    for (size_t j = 0; j < map_iq.size(); ++j) {
      const long iq = map_iq[j];
      const double a = d->qpos[map_qadr[j]];
      if (map_cont[j]) {
        q[iq] = std::cos(a);
        q[iq + 1] = std::sin(a);
      } else {
        q[iq] = a;
      }
      v[map_iv[j]] = d->qvel[map_dadr[j]];
    }
  }

  // MujocoPlant._relinearise: the law's tangent at max(delta, delta_min) into the pair's
  // solref (HuntCrossley.normal_force, stiffness, damping as Python computes them);
  // returns the plane shift
  double relinearise(double delta) {
    const double dl = std::max(delta, delta_min);
    double F = dl <= 0.0 ? 0.0 : hc_k * std::pow(dl, hc_n) * (1.0 + hc_c15 * 0.0);
    if (!(F > 0.0)) F = 0.0;
    const double dd = std::max(dl, 0.0);
    double K = hc_n == 1.0 ? hc_k : hc_n * hc_k * std::pow(dd, hc_n - 1.0);
    double shift = K > 0 ? dl - F / K : 0.0;
    if (shift < 0.0 || !(K > 0)) {  // softening: secant, no force before touching
      K = F / dl;
      shift = 0.0;
    }
    const double B = std::max(hc_c15 * hc_k * std::pow(dd, hc_n), 0.0);
    m->pair_solref[0] = -K * scale;
    m->pair_solref[1] = -B * scale;
    return shift;
  }
  // SurfaceGeom.place; x: the contact point (a mesh's local normal and, when smooth, the
  // smooth surface's height over the facets there)
  template <class Surf>
  void place(double sh, const Eigen::Vector3d & x, Surf & surface) {
    double off = tool_r + sh;
    if (place_kind == 0) {
      for (int i = 0; i < 3; ++i) m->geom_pos[3 * geom + i] = point[i] - off * normal[i];
    } else if (place_kind == 1) {
      m->geom_size[3 * geom] = radius - off;
      m->geom_rbound[geom] = radius - off + rbound_extra;
    } else {
      Eigen::Vector3d nl, nf;
      const double delta = surface.local(x, nl);
      if (surface.mesh.smooth) {  // Mesh.facet_local: the facets as they are
        surface.mesh.smooth = false;
        const double flat = surface.local(x, nf);
        surface.mesh.smooth = true;
        off -= delta - flat;
      }
      for (int i = 0; i < 3; ++i) m->geom_pos[3 * geom + i] = point[i] - off * nl[i];
    }
  }

  // MujocoPlant.contact_force's f (N, world, by the robot on the environment) and p;
  // surface: the plant's (its penetration for a re-linearised law)
  template <class Surf>
  void contact_force(const Eigen::VectorXd & q, const Eigen::VectorXd & v, Eigen::Vector3d & f,
                     Eigen::Vector3d & p, Surf & surface) {
    const Guard guard(*this, false);
    set_state(q, v);
    if (track || moves) {
      kinematics(m, d);
      const mjtNum * xp = d->site_xpos + 3 * site;
      const Eigen::Vector3d x(xp[0], xp[1], xp[2]);
      Eigen::Vector3d nl;
      if (track) shift = relinearise(surface.local(x, nl));
      place(shift, x, surface);
    }
    forward(m, d);
    if (law) {  // the law at the site's motion (MuJoCo's own contact is off)
      Eigen::Vector3d pdot;
      site_motion(m, d, p, pdot);
      law_fn(law_ctx, p, pdot, f);
      return;
    }
    const mjtNum * x = d->site_xpos + 3 * site;
    p = Eigen::Vector3d(x[0], x[1], x[2]);
    f.setZero();
    for (int i = 0; i < d->ncon; ++i) {
      const mjContact & c = d->contact[i];
      if (c.geom[0] != tool && c.geom[1] != tool) continue;
      contact_force_fn(m, d, i, f6);
      const mjtNum * F = c.frame;  // rows: normal, tangents (world)
      const Eigen::Vector3d w(F[0] * f6[0] + F[3] * f6[1] + F[6] * f6[2],
                              F[1] * f6[0] + F[4] * f6[1] + F[7] * f6[2],
                              F[2] * f6[0] + F[5] * f6[1] + F[8] * f6[2]);
      if (c.geom[1] == tool) {
        f -= w;
      } else {
        f += w;
      }
    }
  }

  // MujocoPlant.advance: n steps of h seconds under tau; q, v updated in place
  void advance(Eigen::VectorXd & q, Eigen::VectorXd & v, const Eigen::VectorXd & tau, double h,
               int n) {
    if (m->opt.timestep != h) m->opt.timestep = h;
    set_state(q, v);
    if (identity) {
      for (int i = 0; i < nv; ++i) d->qfrc_applied[i] = tau[i];
    } else {  // MujocoPlant._to_mj_dofs
      for (int i = 0; i < nv; ++i) d->qfrc_applied[i] = 0.0;
      for (size_t j = 0; j < map_iv.size(); ++j) d->qfrc_applied[map_dadr[j]] = tau[map_iv[j]];
    }
    {
      const Guard guard(*this, law);  // law: the passive-force callback around the steps
      for (int s = 0; s < n; ++s) step(m, d);
    }
    get_state(q, v);
  }
};
