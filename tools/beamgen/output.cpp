#include "output.hpp"

#include "sb_canon.h"
#include "sb_schema.h"

#include <fcntl.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <optional>
#include <sstream>
#include <stdexcept>

namespace beam {
using nlohmann::json;

std::string sha256_hex(const std::string &data) {
  char hex[65];
  if (sb_sha256_hex(data.data(), data.size(), hex) != 0) throw std::runtime_error("SHA-256 failed");
  return hex;
}

// Arrays built in place with their size reserved (the mode shapes of a fine mesh are 10^6 numbers).
static json mat(const Eigen::MatrixXd &X) {
  json a = json::array();
  auto &rows = a.get_ref<json::array_t &>();
  rows.reserve(static_cast<size_t>(X.rows()));
  for (int i = 0; i < X.rows(); ++i) {
    rows.emplace_back(json::array());
    auto &row = rows.back().get_ref<json::array_t &>();
    row.reserve(static_cast<size_t>(X.cols()));
    for (int j = 0; j < X.cols(); ++j) row.emplace_back(X(i, j));
  }
  return a;
}
static json vec(const Eigen::VectorXd &v) {
  json a = json::array();
  auto &el = a.get_ref<json::array_t &>();
  el.reserve(static_cast<size_t>(v.size()));
  for (int i = 0; i < v.size(); ++i) el.emplace_back(v(i));
  return a;
}
static json cplx(const std::vector<std::complex<double>> &z) {
  json a = json::array();
  for (const auto &x : z) a.push_back({x.real(), x.imag()});
  return a;
}
// The canonical text of the controller and the plant (lcmtypes/runtime/sb_canon.h), Eigen being
// column-major.
static void hash_matrix(sb_canon_t &b, const char *name, const Eigen::MatrixXd &X) {
  sb_canon_matrix(&b, name, X.data(), static_cast<int>(X.rows()), static_cast<int>(X.cols()), 1,
                  static_cast<size_t>(X.rows()));
}
static std::string canon_sha256(sb_canon_t &b) {
  char hex[65];
  if (sb_canon_sha256(&b, hex) != 0) throw std::runtime_error("SHA-256 of the canonical text failed");
  return hex;
}

// The law's arrays by their gains.json names (lcmtypes/runtime/sb_schema.h: the one list the
// loader reads and hashes in the same order).
struct LawArrays {
#define X_MATRIX(key, rows, cols) const Eigen::MatrixXd *key = nullptr;
#define X_VECTOR(key, len) const Eigen::VectorXd *key = nullptr;
  SB_GAINS_MATRICES(X_MATRIX)
  SB_GAINS_VECTORS(X_VECTOR)
#undef X_MATRIX
#undef X_VECTOR
};
static LawArrays law_arrays(const Result &r) {
  const auto &d = r.d;
  const auto &g = r.des;
  LawArrays a;
  a.Phi_tau = &d.Phi_tau;
  a.Gamma_tau = &d.Gamma_tau;
  a.C0 = &r.mr.C0;
  a.D0 = &r.mr.D0;
  a.Ly = &r.mr.Ly;
  a.Lu = &r.mr.Lu;
  a.P = &g.P;
  a.PGamma_inv = &g.PGamma_inv;
  a.F_y = &g.F_y;
  a.F_u = &g.F_u;
  a.F_ahead = &g.F_ahead;
  a.F_x = &g.F_x;
  a.S_y = &g.S_y;
  a.S_u = &g.S_u;
  a.f0 = &g.f0;
  a.f0_first = &g.f0_first;
  a.f0_second = &g.f0_second;
  a.zeta0 = &g.zeta0;
  a.o0 = &g.o0;
  a.delta_zeta = &g.delta_zeta;
  a.delta_o = &g.delta_o;
#define X_MATRIX(key, rows, cols) \
  if (!a.key) throw std::logic_error("gains schema: " #key " not bound");
#define X_VECTOR(key, len) X_MATRIX(key, len, 1)
  SB_GAINS_MATRICES(X_MATRIX)
  SB_GAINS_VECTORS(X_VECTOR)
#undef X_MATRIX
#undef X_VECTOR
  return a;
}

// gains_sha256: the same canonical text as model_sha256, over what the controller computes with
// (controller/law/mrof_gains_load.h, mrof_gains_hash, re-computes it from the file and refuses a
// mismatch): the model hash, structure, dims, sampling, the integers and the limit, then every
// matrix and vector of the law in a fixed order.
std::string gains_hash(const Result &r) {
  const auto &d = r.d;
  const auto &c = r.cfg;
  sb_canon_t b{};
  sb_canon_add(&b, "model_sha256:%s;structure:%s;dims:%d,%d,%d,%d;", r.model_sha256.c_str(), c.siso ? "siso" : "mimo",
               static_cast<int>(d.Phi.rows()), static_cast<int>(d.Gamma.cols()), static_cast<int>(r.ss.C.rows()), d.N);
  sb_canon_add(&b, "tau_s:%.17g;delta_s:%.17g;observability_index:%d;n_star:%d;rearm:%d;voltage_limit_v:%.17g;",
               d.tau, d.delta, r.nu, c.n_star, c.rearm ? 1 : 0, c.voltage_limit);
  sb_canon_add(&b, "latch_periods:%d;", c.latch);
  const LawArrays a = law_arrays(r);
#define X_MATRIX(key, rows, cols) hash_matrix(b, #key, *a.key);
#define X_VECTOR(key, len) hash_matrix(b, #key, Eigen::MatrixXd(*a.key));
  SB_GAINS_MATRICES(X_MATRIX)
  SB_GAINS_VECTORS(X_VECTOR)
#undef X_MATRIX
#undef X_VECTOR
  return canon_sha256(b);
}

Result generate(const Config &cfg, std::ostream *progress) {
  using clk = std::chrono::steady_clock;
  const auto t0 = clk::now();
  auto stage = [&](const std::string &what) {
    if (progress)
      *progress << "beamgen: [" << std::fixed << std::setprecision(3)
                << std::chrono::duration<double>(clk::now() - t0).count() << " s] " << what << std::endl;
  };
  Result r;
  r.cfg = cfg;
  stage("assembling " + std::to_string(cfg.elements) + " elements");
  r.beam = build_beam(cfg);
  const int ndof = r.beam.mesh.ndof();
  const bool dense = cfg.eigensolver == "dense" || (cfg.eigensolver == "auto" && ndof <= cfg.dense_max_dof);
  if (cfg.eigensolver == "sparse" && cfg.modes >= ndof)
    throw ConfigError(cfg.file + ": model.eigensolver = \"sparse\": needs fewer modes than the " +
                      std::to_string(ndof) + " DOF");
  stage(std::string(dense ? "dense" : "sparse (Spectra shift-invert)") + " eigensolve, " + std::to_string(ndof) + " DOF");
  solve_modes(r.beam, dense ? ndof : std::min(ndof - 1, std::max(cfg.modes, 10)), dense);
  stage("reduction, discretisation and surface design");
  r.ss = reduce(r.beam, cfg);
  const Eigen::VectorXd scale = state_scaling(r.ss);
  r.d = discretise(r.ss, cfg.tau, cfg.N);
  const int n = static_cast<int>(r.ss.A.rows());
  r.nu = observability_index(r.d.Phi, r.ss.C, scale, cfg.rank_tol, n);
  if (r.nu < 0)
    throw ConfigError(cfg.file + ": sensors: (Phi, C) is not observable with the selected sensors "
                      "(rank of the observability matrix < " + std::to_string(n) + ")" +
                      (r.ss.C.isZero(0.0) ? std::string(": the sensors give no output (materials.piezo.d15_m_per_v = ") +
                                                std::to_string(cfg.piezo.d15) + ")"
                                          : std::string()));
  if (cfg.N < r.nu)
    throw ConfigError(cfg.file + ": sampling.samples_per_period = " + std::to_string(cfg.N) +
                      ": below the observability index nu = " + std::to_string(r.nu) +
                      " of (Phi, C); the multirate output stack cannot reconstruct the state");
  r.mr = multirate(r.d, r.ss.C, scale);
  r.des = design(cfg, r.ss, r.d, r.mr, scale);

  // Sampling warnings: omega_d tau or omega_d Delta near a multiple of pi (SPEC.md section 6).
  for (int i = 0; i < r.ss.omega.size(); ++i) {
    const double wd = r.ss.omega(i) * std::sqrt(std::max(0.0, 1 - r.ss.zeta(i) * r.ss.zeta(i)));
    for (const auto &[T, name] : {std::pair{cfg.tau, "tau"}, std::pair{r.d.delta, "Delta"}}) {
      const double x = wd * T / M_PI;
      const double k = std::round(x);
      if (k >= 1 && std::fabs(x - k) < cfg.pathological_margin) {
        std::ostringstream os;
        os << "mode " << i + 1 << ": omega_d*" << name << " = " << x << " pi is within "
           << cfg.pathological_margin << " pi of " << k << " pi (pathological sampling)";
        r.warnings.push_back(os.str());
      }
    }
  }
  const double nyq = 0.5 / r.d.delta;
  int above = 0;
  for (int i = 0; i < r.beam.omega2.size(); ++i)
    if (std::sqrt(r.beam.omega2(i)) / (2 * M_PI) > nyq) ++above;
  if (r.ss.omega.maxCoeff() / (2 * M_PI) > nyq) {
    r.warnings.push_back("a retained mode is above the output Nyquist frequency " + std::to_string(nyq) + " Hz");
  }
  if (above > 0 && r.beam.all_frequencies)
    r.warnings.push_back(std::to_string(above) + " unretained mode(s) above the output Nyquist frequency " +
                         std::to_string(nyq) + " Hz would alias if excited (the plant's full model shows them)");

  for (const Eigen::MatrixXd *X : {&r.d.Phi_tau, &r.d.Gamma_tau, &r.mr.Ly, &r.mr.Lu, &r.des.F_y, &r.des.F_u,
                                   &r.des.F_ahead, &r.des.P, &r.des.PGamma_inv})
    if (!X->allFinite()) throw std::runtime_error("non-finite value in the computed gains");
  if (!r.des.delta_zeta.allFinite() || !r.des.delta_o.allFinite())
    throw std::runtime_error("non-finite disturbance bound");
  r.config_sha256 = sha256_hex(cfg.canonical);
  sb_canon_t h{};
#define X_HASH(name, rows, cols) hash_matrix(h, #name, r.ss.name);
  SB_MODEL_MATRICES(X_HASH) // lcmtypes/runtime/sb_schema.h: the plant's loader hashes the same list
#undef X_HASH
  r.model_sha256 = canon_sha256(h);
  r.gains_sha256 = gains_hash(r);
  stage("done");
  return r;
}

void run_verification(Result &r, bool allow_unverified, std::ostream *progress) {
  const Config &c = r.cfg;
  const Eigen::VectorXd scale = state_scaling(r.ss);
  Eigen::VectorXd us = (scale.asDiagonal() * r.d.Gamma_tau).colwise().norm().transpose();
  for (int i = 0; i < us.size(); ++i)
    if (!(us(i) > 0)) us(i) = 1;
  us = us.cwiseInverse();  // volts per unit of scaled authority
  if (progress) *progress << "beamgen: verification: building the truth plants" << std::endl;
  const std::vector<TruthPlant> truths = truth_plants(c, r.beam, r.ss, progress);
  if (progress) *progress << "beamgen: verification: " << truths.size() << " closed loops" << std::endl;
  r.ver = verify(c, truths, r.des.F_y, r.des.F_u, r.des.F_ahead, us);
  r.verified = true;
  r.allow_unverified = allow_unverified;
  if (r.ver.passed) return;
  const VerifyCase &w = r.ver.cases[r.ver.worst];
  std::ostringstream os;
  os << c.file << ": verify.max_radius = " << c.verify_max_radius << ": the sampled closed loop on '" << w.what
     << "' has spectral radius " << std::setprecision(4) << w.radius
     << (w.radius >= 1 ? " (unstable)" : " (too little margin)")
     << "; the knobs that matter: model.modes (" << c.modes << "), sampling.tau_s (" << c.tau
     << "), sampling.samples_per_period (" << c.N << "), surface.method (\"" << c.surface_method << "\") and its "
     << (c.surface_method == "lqr" ? "lqr_q, lqr_r" : "damping_ratio, frequency_scale, poles")
     << "; the truth set is [verify]. beamgen --allow-unverified writes the table anyway, marked not deployable "
        "(beamctl refuses it without its own --allow-unverified)";
  if (!allow_unverified) throw ConfigError(os.str());
}

static json verification_json(const Result &r) {
  json v;
  if (!r.verified) {
    v["verified"] = false;
    return v;
  }
  v["verified"] = true;
  v["passed"] = r.ver.passed;
  v["deployable"] = r.ver.passed;
  v["max_radius"] = r.ver.max_radius;
  v["worst_radius"] = r.ver.worst_radius();
  v["worst_case"] = r.ver.worst >= 0 ? r.ver.cases[r.ver.worst].name : "";
  v["check"] = r.cfg.latch == 0
                   ? "spectral radius of the sampled linear closed loop, sliding phase (Sd = 0), no saturation, "
                     "z(k) = [x((k-1) tau); u(k-2); u(k-1)] with the truth plant's own (A, B, C) (SPEC.md section 8)"
                   : "spectral radius of the sampled linear closed loop, sliding phase (Sd = 0), no saturation, "
                     "latched one period later: z(k) = [x((k-1) tau); u(k-2); u(k-1); u(k)] with the truth plant's own "
                     "(A, B, C) (SPEC.md sections 8 and 8.1)";
  v["command_delay_s"] = {r.cfg.verify_delay_min, r.cfg.verify_delay_max};
  json cases = json::array();
  for (const auto &k : r.ver.cases)
    cases.push_back({{"name", k.name}, {"plant", k.what}, {"states", k.states}, {"command_delay_s", k.delay_s},
                     {"radius", k.radius}, {"decay_per_s", std::isfinite(k.decay_per_s) ? json(k.decay_per_s) : json(nullptr)}});
  v["cases"] = cases;
  return v;
}

// What both files begin with: their format and version, the generator, the hashes.
static json file_head(const char *format, int version, const Result &r) {
  json j;
  j["format"] = format;
  j["version"] = version;
  j["generator"] = kGeneratorName;
  j["config_sha256"] = r.config_sha256;
  j["model_sha256"] = r.model_sha256;
  return j;
}

json gains_json(const Result &r) {
  const auto &d = r.d;
  const auto &g = r.des;
  const auto &c = r.cfg;
  json j = file_head("smartbeam-mrof-gains", kGainsFormatVersion, r);
  j["gains_sha256"] = r.gains_sha256;
  j["structure"] = c.siso ? "siso" : "mimo";
  const int n = static_cast<int>(d.Phi.rows()), m = static_cast<int>(d.Gamma.cols()),
            p = static_cast<int>(r.ss.C.rows());
  j["dims"] = {{"n", n}, {"m", m}, {"p", p}, {"N", d.N}, {"Np", d.N * p}};
  json acts = json::array(), sens = json::array();
  for (int i : r.ss.act_idx) acts.push_back(c.actuators[i].name);
  for (int i : r.ss.sens_idx) sens.push_back(c.sensors[i].name);
  j["actuators"] = acts;
  j["sensors"] = sens;
  j["units"] = {{"u", "V (actuator volts)"}, {"y", "V (conditioned sensor volts)"}, {"tau", "s"},
                {"x", "[modal displacement; modal velocity]"}, {"r", "N (tip force)"}};
  // the timing contract the table is made for (SPEC.md 8, 8.1): the command computed from the samples
  // of period k-1 (y_k) is latched at (k + latch_periods) tau
  j["latch_periods"] = c.latch;
  if (c.latch == 0)
    j["law"] = "u(k) = F_y y_k + F_u u(k-1) + f0 + PGamma_inv Sd(k+1), latched at k tau; "
               "u(0) = F_x x0 + f0_first + PGamma_inv Sd(1); S(k) = S_y y_k + S_u u(k-1); "
               "y_k stacks the N samples of period k-1 oldest first, each sample p values; F_ahead = 0, f0_second = 0";
  else
    j["law"] = "u(k+1) = F_y y_k + F_u u(k-1) + F_ahead u(k) + f0 + PGamma_inv Sd(k+2), latched at (k+1) tau, "
               "u(k-1) the echo of what was held over period k-1, u(k) the command already sent for period k; "
               "u(0) = F_x x0 + f0_first + PGamma_inv Sd(1); u(1) = F_x (Phi_tau x0 + Gamma_tau u(0)) + f0_second + "
               "PGamma_inv Sd(2); S(k) = S_y y_k + S_u u(k-1); "
               "y_k stacks the N samples of period k-1 oldest first, each sample p values";
  j["tau_s"] = d.tau;
  j["N"] = d.N;
  j["delta_s"] = d.delta;
  j["observability_index"] = r.nu;
  const LawArrays a = law_arrays(r);
#define X_MATRIX(key, rows, cols) j[#key] = mat(*a.key);
#define X_VECTOR(key, len) j[#key] = vec(*a.key);
  SB_GAINS_MATRICES(X_MATRIX)
  SB_GAINS_VECTORS(X_VECTOR)
#undef X_MATRIX
#undef X_VECTOR
  j["GammaE_tau"] = mat(d.GammaE_tau); // not the law's: the disturbance path, for analysis
  j["n_star"] = c.n_star;
  j["rearm"] = c.rearm;
  if (std::isinf(c.voltage_limit))
    j["voltage_limit_v"] = nullptr;
  else
    j["voltage_limit_v"] = c.voltage_limit;
  j["disturbance_bound"] = {{"r_min_n", c.r_min}, {"r_max_n", c.r_max}, {"rate", c.rate_sample ? "sample" : "period"}};
  j["surface_design"] = g.method_note;
  j["sliding_poles"] = cplx(g.sliding_poles);
  j["equivalent_control_poles"] = cplx(g.equivalent_poles);
  j["mrof_closed_loop_poles"] = cplx(g.mrof_poles);
  j["cond_C0"] = r.mr.cond_C0;
  j["cond_PGamma"] = g.cond_PGamma;
  j["verification"] = verification_json(r);
  return j;
}

json model_json(const Result &r) {
  const auto &c = r.cfg;
  const auto &b = r.beam;
  json j = file_head("smartbeam-model", kModelFormatVersion, r);
  j["config_file"] = c.file;
  j["units"] = "SI: m, kg, s, N, V; frequencies in Hz; x = [a; da/dt] with a the mass-normalised modal coordinates";
  json layout = json::array();
  for (int e = 0; e < b.mesh.ne; ++e) layout.push_back(b.section_names[b.mesh.section_of[e]]);
  j["beam"] = {{"length_m", c.length}, {"width_m", c.width}, {"elements", b.mesh.ne},
               {"element_length_m", b.mesh.l}, {"face_thickness_m", c.t_face},
               {"core_thickness_m", c.t_core}, {"shear_correction", c.kappa},
               {"element_core", layout},
               {"actuator_form", c.act_form == ActuatorForm::PaperEq85 ? "paper-eq85" : "shear-resultant"},
               {"signal_gain", c.signal_gain}};
  json secs = json::object();
  for (size_t i = 0; i < b.sections.size(); ++i) {
    const Section &s = b.sections[i];
    secs[b.section_names[i]] = {{"A11_n", s.A11}, {"B11_nm", s.B11}, {"D11_nm2", s.D11}, {"A55_n", s.A55},
                                {"I1_kg_per_m", s.I1}, {"I2_kg", s.I2}, {"I3_kg_m", s.I3},
                                {"phi", b.elements[i].phi}};
  }
  j["sections"] = secs;
  auto patches = [](const std::vector<Patch> &v) {
    json a = json::array();
    for (const auto &p : v) {
      json el = json::array();
      for (int e = p.first; e <= p.last; ++e) el.push_back(e + 1);
      a.push_back({{"name", p.name}, {"from_m", p.from_m}, {"to_m", p.to_m}, {"elements", el}});
    }
    return a;
  };
  j["actuators"] = patches(c.actuators);
  j["sensors"] = patches(c.sensors);
  json f = json::array();
  for (int i = 0; i < b.omega2.size(); ++i) f.push_back(std::sqrt(b.omega2(i)) / (2 * M_PI));
  j["natural_frequencies_hz"] = f;
  j["natural_frequencies_complete"] = b.all_frequencies;
  j["retained_modes"] = c.modes;
  j["damping_ratios"] = vec(r.ss.zeta);
  j["mode_shapes"] = mat(b.T.leftCols(c.modes));
  j["dof_order"] = "node 2..ne+1, (w [m], theta [rad]) per node; node 1 is clamped";
  const auto &s = r.ss;
  json in = json::array(), out = json::array();
  for (int i : s.act_idx) in.push_back(c.actuators[i].name);
  for (int i : s.sens_idx) out.push_back(c.sensors[i].name);
  j["state_space"] = {{"n", s.A.rows()}, {"m", s.B.cols()}, {"p", s.C.rows()},
                      {"inputs", in}, {"outputs", out}, {"disturbance", "tip force r [N]"},
                      {"D", mat(Eigen::MatrixXd::Zero(s.C.rows(), s.B.cols()))},
                      {"zoh", {{"delta_s", r.d.delta}, {"Phi", mat(r.d.Phi)}, {"Gamma", mat(r.d.Gamma)},
                               {"GammaE", mat(r.d.GammaE)}}}};
#define X_WRITE(name, rows, cols) j["state_space"][#name] = mat(s.name);
  SB_MODEL_MATRICES(X_WRITE) // the hashed arrays, by the names the plant reads
#undef X_WRITE
  const int ndof = b.mesh.ndof();
  json full = {{"ndof", ndof}, {"rayleigh_alpha", c.alpha}, {"rayleigh_beta", c.beta},
               {"tip_dof", b.mesh.tip_w()}};
  if (ndof <= c.full_matrices_max_dof) {
    Eigen::MatrixXd gsel(ndof, s.act_idx.size()), bsel(s.sens_idx.size(), ndof);
    for (size_t i = 0; i < s.act_idx.size(); ++i) gsel.col(i) = b.g.col(s.act_idx[i]);
    for (size_t i = 0; i < s.sens_idx.size(); ++i) bsel.row(i) = b.bs.row(s.sens_idx[i]);
    full["M"] = mat(Eigen::MatrixXd(b.M));
    full["K"] = mat(Eigen::MatrixXd(b.K));
    full["g"] = mat(gsel);
    full["b"] = mat(bsel);
    full["f"] = vec(b.f);
    full["written"] = true;
    if (b.all_frequencies) {
      // Exact zero-order hold over Delta of the full model, state [d; d_dot]: through all
      // modes (Rayleigh damping is diagonal there), then back to nodal coordinates.
      const StateSpace fs = reduce(b, c, ndof);
      const Discrete fd = discretise(fs, r.d.tau, r.d.N);
      Eigen::MatrixXd Tb = Eigen::MatrixXd::Zero(2 * ndof, 2 * ndof), Tbi = Tb;
      const Eigen::MatrixXd TtM = b.T.transpose() * Eigen::MatrixXd(b.M);
      Tb.topLeftCorner(ndof, ndof) = b.T;
      Tb.bottomRightCorner(ndof, ndof) = b.T;
      Tbi.topLeftCorner(ndof, ndof) = TtM;
      Tbi.bottomRightCorner(ndof, ndof) = TtM;
      full["zoh"] = {{"delta_s", r.d.delta}, {"state", "[d; d_dot]"}, {"Phi", mat(Tb * fd.Phi * Tbi)},
                     {"Gamma", mat(Tb * fd.Gamma)}, {"GammaE", mat(Tb * fd.GammaE)}};
      // All ndof M-orthonormal modes (columns, ascending frequency; the first retained_modes are
      // mode_shapes): the plant's CVODE integrates the full model in these coordinates, where the
      // Rayleigh-damped system is one 2x2 block per mode.
      full["modes"] = mat(b.T);
    }
  } else {
    full["written"] = false;
    full["reason"] = "ndof " + std::to_string(ndof) + " > model.full_matrices_max_dof " +
                     std::to_string(c.full_matrices_max_dof);
  }
  j["full"] = full;
  j["sampling"] = {{"tau_s", r.d.tau}, {"N", r.d.N}, {"delta_s", r.d.delta}, {"warnings", r.warnings}};
  j["controller"] = gains_json(r);
  return j;
}

static std::string fmt_c(const std::complex<double> &z) {
  std::ostringstream os;
  os << std::setprecision(6);
  if (std::fabs(z.imag()) < 1e-300)
    os << z.real();
  else
    os << z.real() << (z.imag() < 0 ? " - " : " + ") << std::fabs(z.imag()) << "j";
  os << " (|z| " << std::setprecision(6) << std::abs(z) << ")";
  return os.str();
}

void print_summary(const Result &r, std::ostream &os) {
  const auto &c = r.cfg;
  const auto &b = r.beam;
  os << std::setprecision(6);
  os << "beamgen: " << c.file << "\n";
  os << "  beam " << c.length << " m x " << c.width << " m, " << b.mesh.ne << " elements, "
     << b.mesh.ndof() << " DOF; actuators:";
  for (const auto &p : c.actuators) os << " " << p.name << "[" << p.from_m << "-" << p.to_m << " m]";
  os << "; sensors:";
  for (const auto &p : c.sensors) os << " " << p.name << "[" << p.from_m << "-" << p.to_m << " m]";
  os << "\n  natural frequencies [Hz]" << (b.all_frequencies ? "" : " (lowest only, sparse solver)") << ":";
  for (int i = 0; i < std::min<int>(b.omega2.size(), 8); ++i) os << " " << std::sqrt(b.omega2(i)) / (2 * M_PI);
  if (b.omega2.size() > 8) os << " ...";
  os << "\n  retained " << c.modes << " modes, damping ratios:";
  for (int i = 0; i < r.ss.zeta.size(); ++i) os << " " << r.ss.zeta(i);
  os << "\n  structure " << (c.siso ? "SISO" : "MIMO") << ": n = " << r.ss.A.rows() << ", m = " << r.ss.B.cols()
     << ", p = " << r.ss.C.rows() << "; tau = " << c.tau * 1e3 << " ms, N = " << c.N << ", Delta = "
     << r.d.delta * 1e6 << " us; observability index nu = " << r.nu << "\n";
  for (const auto &w : r.warnings) os << "  warning: " << w << "\n";
  os << "  surface: " << r.des.method_note << "\n  sliding-mode poles (z):";
  for (const auto &z : r.des.sliding_poles) os << "\n    " << fmt_c(z);
  os << "\n  equivalent-control closed-loop poles (z):";
  for (const auto &z : r.des.equivalent_poles) os << "\n    " << fmt_c(z);
  os << "\n  MROF closed-loop poles, state " << (c.latch == 0 ? "[x(k-1); u(k-1)]" : "[x(k-1); u(k-1); u(k)]") << " (z):";
  for (const auto &z : r.des.mrof_poles) os << "\n    " << fmt_c(z);
  os << "\n  open-loop poles of Phi_tau (|z|):";
  for (const auto &z : r.des.open_loop_poles) os << " " << std::abs(z);
  os << "\n  bounds for r in [" << c.r_min << ", " << c.r_max << "] N held over "
     << (c.rate_sample ? "Delta" : "tau") << ":\n    delta_zeta:";
  for (int i = 0; i < r.des.delta_zeta.size(); ++i) os << " " << r.des.delta_zeta(i);
  os << "\n    delta_o:   ";
  for (int i = 0; i < r.des.delta_o.size(); ++i) os << " " << r.des.delta_o(i);
  os << "\n    zeta0, o0: ";
  for (int i = 0; i < r.des.zeta0.size(); ++i) os << " " << r.des.zeta0(i) << ", " << r.des.o0(i) << ";";
  os << "\n  n* = " << c.n_star << " periods; voltage limit "
     << (std::isinf(c.voltage_limit) ? std::string("none") : std::to_string(c.voltage_limit) + " V") << "\n";
  {
    // the timing contract: between the last sample the command uses, (k tau - Delta), and its latch
    const double slack = c.latch * c.tau + r.d.delta;
    os << "  timing contract: latch_periods = " << c.latch << ": the command computed from the samples of period k-1 "
       << "is latched at " << (c.latch == 0 ? "k tau" : "(k+1) tau") << "; " << slack * 1e3
       << " ms from the last sample it uses to its latch, " << (c.latch == 0 ? r.d.delta : c.tau) * 1e3
       << " ms from the end of period k-1 (the batch) to the latch\n";
  }
  os << "  cond(C0) = " << r.mr.cond_C0 << ", cond(P^T Gamma_tau) = " << r.des.cond_PGamma << "\n";
  if (r.verified) {
    os << "  verification: spectral radius of the sampled closed loop (sliding phase, no saturation), limit "
       << r.ver.max_radius << ":\n";
    for (const auto &k : r.ver.cases)
      os << "    " << std::left << std::setw(9) << std::setprecision(4) << k.radius << std::right << " "
         << (k.radius > r.ver.max_radius ? "FAIL " : "ok   ") << k.what << "\n";
    os << "  verification " << (r.ver.passed ? "passed" : "FAILED: the table is NOT deployable (written because of --allow-unverified)")
       << ": worst " << r.ver.worst_radius() << " (" << r.ver.cases[r.ver.worst].name << ")\n";
  }
  os << "  model sha256 " << r.model_sha256 << "  (A, B, C, E: beamctl/beamsim --expect-model)\n";
  os << "  gains sha256 " << r.gains_sha256 << "  (the gain table and the model hash: beamctl --expect-gains)\n";
}

namespace {

[[noreturn]] void sys_fail(const std::string &what) { throw std::runtime_error(what + ": " + std::strerror(errno)); }

// A file written under a private temporary name in the output directory: created with
// O_CREAT | O_EXCL | O_NOFOLLOW (a planted link or FIFO is never opened), mode 0600 until it is
// complete, and removed when it goes out of scope unless it was renamed into place.
class TempFile {
 public:
  TempFile(int dirfd, const std::string &dir, const std::string &final_name) : dirfd_(dirfd), shown_(dir + "/" + final_name) {
    for (int attempt = 0; attempt < 100; ++attempt) {
      unsigned char rnd[6];
      if (getrandom(rnd, sizeof rnd, 0) != static_cast<ssize_t>(sizeof rnd)) sys_fail(shown_ + ": getrandom");
      char suffix[16];
      std::snprintf(suffix, sizeof suffix, "%02x%02x%02x%02x%02x%02x", rnd[0], rnd[1], rnd[2], rnd[3], rnd[4], rnd[5]);
      name_ = "." + final_name + "." + suffix + ".tmp";
      fd_ = ::openat(dirfd_, name_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
      if (fd_ >= 0) return;
      if (errno != EEXIST) sys_fail(shown_ + ": creating the temporary " + name_);
    }
    throw std::runtime_error(shown_ + ": no free temporary name after 100 attempts");
  }
  TempFile(const TempFile &) = delete;
  TempFile &operator=(const TempFile &) = delete;
  ~TempFile() {
    if (fd_ >= 0) ::close(fd_);
    if (!name_.empty()) ::unlinkat(dirfd_, name_.c_str(), 0);
  }
  // Writes text, flushes it to the disk and gives it the mode of a normal new file.
  void write_all(const std::string &text, mode_t mode) {
    const char *p = text.data();
    size_t left = text.size();
    while (left > 0) {
      const ssize_t w = ::write(fd_, p, left);
      if (w < 0 && errno == EINTR) continue;
      if (w < 0) sys_fail(shown_ + ": writing the temporary " + name_);
      p += w;
      left -= static_cast<size_t>(w);
    }
    if (::fsync(fd_) != 0) sys_fail(shown_ + ": fsync of the temporary " + name_);
    if (::fchmod(fd_, mode) != 0) sys_fail(shown_ + ": chmod of the temporary " + name_);
    const int fd = fd_;
    fd_ = -1;
    if (::close(fd) != 0) sys_fail(shown_ + ": closing the temporary " + name_);
  }
  const std::string &name() const { return name_; }
  // The file now lives under another name (renamed into place): nothing to remove.
  void release() { name_.clear(); }
  // Removes the file now (before the directory is synced), not at the end of the scope.
  void discard() {
    if (!name_.empty()) ::unlinkat(dirfd_, name_.c_str(), 0);
    name_.clear();
  }

 private:
  int dirfd_;
  std::string shown_, name_;
  int fd_ = -1;
};

struct Dir {
  int fd;
  ~Dir() { ::close(fd); }
};

}  // namespace

void write_outputs(const Result &r, const std::string &dir) {
  namespace fs = std::filesystem;
  const std::string model = model_json(r).dump(1) + "\n";
  const std::string gains = gains_json(r).dump(1) + "\n";
  fs::create_directories(dir);
  const Dir d{::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC)};
  if (d.fd < 0) sys_fail("opening the directory " + dir);
  for (const char *name : {"gains.json", "model.json"}) {
    struct stat st;
    if (::fstatat(d.fd, name, &st, AT_SYMLINK_NOFOLLOW) == 0 && S_ISDIR(st.st_mode))
      throw std::runtime_error(dir + "/" + name + " is a directory (nothing written)");
  }
  const mode_t mask = ::umask(0);
  ::umask(mask);
  const mode_t mode = 0666 & ~mask;
  // Both files complete and on the disk before either replaces the old one: a full disk or a
  // file-size limit on the second one leaves the old pair as it was (and no temporaries).
  std::optional<TempFile> tg, tm;
  try {
    tg.emplace(d.fd, dir, "gains.json");
    tm.emplace(d.fd, dir, "model.json");
    tg->write_all(gains, mode);
    tm->write_all(model, mode);
  } catch (const std::runtime_error &e) {
    tm.reset(); // the temporaries are removed before the message goes out
    tg.reset();
    throw std::runtime_error(std::string(e.what()) + " (nothing replaced, no temporary left)");
  }
  // gains.json is exchanged with its temporary (the old table then sits under the temporary name)
  // so that it can be put back if model.json cannot be renamed; without an old one, or on a file
  // system without RENAME_EXCHANGE, a plain rename.
  bool exchanged = false, fresh = false;
  if (::renameat2(d.fd, tg->name().c_str(), d.fd, "gains.json", RENAME_EXCHANGE) == 0) {
    exchanged = true;
  } else {
    const int e = errno;
    if (e != ENOENT && e != EINVAL && e != ENOSYS) sys_fail(dir + "/gains.json: renaming the temporary " + tg->name());
    if (::renameat(d.fd, tg->name().c_str(), d.fd, "gains.json") != 0)
      sys_fail(dir + "/gains.json: renaming the temporary " + tg->name());
    fresh = e == ENOENT;
    tg->release();
  }
  if (::renameat(d.fd, tm->name().c_str(), d.fd, "model.json") != 0) {
    const int e = errno;
    std::string state = " (the old gains.json is back in place)";
    if (exchanged) {
      if (::renameat2(d.fd, tg->name().c_str(), d.fd, "gains.json", RENAME_EXCHANGE) != 0)
        state = " (and putting the old gains.json back failed: " + std::string(std::strerror(errno)) +
                "; " + dir + " holds the new gains.json beside the old model.json: run beamgen again)";
    } else if (fresh) {
      ::unlinkat(d.fd, "gains.json", 0);
      state = " (the new gains.json removed again)";
    } else {
      state = " (" + dir + " holds the new gains.json beside the old model.json: run beamgen again)";
    }
    errno = e;
    sys_fail(dir + "/model.json: renaming the temporary " + tm->name() + state);
  }
  tm->release();
  tg->discard(); // when exchanged, it holds the old gains.json
  if (::fsync(d.fd) != 0) sys_fail("fsync of the directory " + dir);
}

}  // namespace beam
