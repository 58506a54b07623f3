// Discretisation and MROF tests: Phi, Gamma against the closed-form exponential of each damped
// modal oscillator; Phi_tau = Phi^N; exact state reconstruction from the output stack; the
// equivalent-control closed loop; the observability index; DARE and pole placement.
#include <random>
#include <unsupported/Eigen/MatrixFunctions>

#include "mrof.hpp"
#include "output.hpp"
#include "testutil.hpp"

using namespace beam;

// e^{A t} and int_0^t e^{A s} ds B for x = [a; da/dt] with decoupled modes (closed form).
static void modal_exact(const StateSpace &ss, double t, Eigen::MatrixXd &Phi, Eigen::MatrixXd &Gam,
                        Eigen::MatrixXd &GamE) {
  const int r = static_cast<int>(ss.omega.size()), n = 2 * r;
  Phi = Eigen::MatrixXd::Zero(n, n);
  Eigen::MatrixXd Ainv = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < r; ++i) {
    // complex omega_d covers the over-damped modes (zeta > 1) with the same formula
    using cd = std::complex<double>;
    const double w = ss.omega(i), z = ss.zeta(i), s = z * w;
    const cd wd = w * std::sqrt(cd(1 - z * z, 0)), c = std::cos(wd * t), sn = std::sin(wd * t);
    const double e = std::exp(-s * t);
    Phi(i, i) = e * (c + s / wd * sn).real();
    Phi(i, r + i) = e * (sn / wd).real();
    Phi(r + i, i) = -e * w * w * (sn / wd).real();
    Phi(r + i, r + i) = e * (c - s / wd * sn).real();
    // inverse of [[0, 1], [-w^2, -2 z w]]
    Ainv(i, i) = -2 * z / w;
    Ainv(i, r + i) = -1 / (w * w);
    Ainv(r + i, i) = 1;
  }
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  Gam = Ainv * (Phi - I) * ss.B;
  GamE = Ainv * (Phi - I) * ss.E;
}

// Relative error in scaled coordinates x_s = diag(omega, 1) x.
static double srel(const Eigen::MatrixXd &X, const Eigen::MatrixXd &R, const Eigen::VectorXd &s, bool square) {
  const Eigen::MatrixXd a = square ? Eigen::MatrixXd(s.asDiagonal() * X * s.cwiseInverse().asDiagonal())
                                   : Eigen::MatrixXd(s.asDiagonal() * X);
  const Eigen::MatrixXd b = square ? Eigen::MatrixXd(s.asDiagonal() * R * s.cwiseInverse().asDiagonal())
                                   : Eigen::MatrixXd(s.asDiagonal() * R);
  return (a - b).norm() / b.norm();
}

static void check_discretisation(const std::vector<std::string> &sets) {
  const Result r = generate(default_config(sets));
  const Eigen::VectorXd s = state_scaling(r.ss);
  Eigen::MatrixXd Phi, Gam, GamE;
  modal_exact(r.ss, r.d.delta, Phi, Gam, GamE);
  std::printf("  [%s] Phi %.2e, Gamma %.2e, GammaE %.2e", sets.empty() ? "default" : sets[0].c_str(),
              srel(r.d.Phi, Phi, s, true), srel(r.d.Gamma, Gam, s, false), srel(r.d.GammaE, GamE, s, false));
  ASSERT_LE(srel(r.d.Phi, Phi, s, true), 1e-12, "Phi vs closed form");
  ASSERT_LE(srel(r.d.Gamma, Gam, s, false), 1e-12, "Gamma vs closed form");
  ASSERT_LE(srel(r.d.GammaE, GamE, s, false), 1e-12, "GammaE vs closed form");
  modal_exact(r.ss, r.d.tau, Phi, Gam, GamE);
  std::printf(", Phi_tau %.2e, Gamma_tau %.2e\n", srel(r.d.Phi_tau, Phi, s, true), srel(r.d.Gamma_tau, Gam, s, false));
  ASSERT_LE(srel(r.d.Phi_tau, Phi, s, true), 1e-11, "Phi_tau vs closed form e^{A tau}");
  ASSERT_LE(srel(r.d.Gamma_tau, Gam, s, false), 1e-11, "Gamma_tau vs closed form");
  ASSERT_LE(srel(r.d.GammaE_tau, GamE, s, false), 1e-11, "GammaE_tau vs closed form");
  // Phi_tau = Phi^N
  Eigen::MatrixXd PN = Eigen::MatrixXd::Identity(Phi.rows(), Phi.cols());
  for (int i = 0; i < r.d.N; ++i) PN = r.d.Phi * PN;
  ASSERT_LE(srel(r.d.Phi_tau, PN, s, true), 1e-14, "Phi_tau = Phi^N");
}

static void test_phi_gamma_closed_form(void **) {
  check_discretisation({});
  check_discretisation({"control.structure=siso"});
  check_discretisation({"sampling.tau_s=0.0005", "sampling.samples_per_period=20"});
  check_discretisation({"model.modes=5"});
}

// Simulates one period at the Delta rate from x with held u, returning the output stack and
// the state at the period's end. r: disturbance sample per Delta.
static void simulate_period(const Discrete &d, const Eigen::MatrixXd &C, Eigen::VectorXd &x,
                            const Eigen::VectorXd &u, const std::vector<double> &r, Eigen::VectorXd &ystack) {
  const int p = static_cast<int>(C.rows());
  ystack.resize(d.N * p);
  for (int j = 0; j < d.N; ++j) {
    ystack.segment(j * p, p) = C * x;
    x = d.Phi * x + d.Gamma * u + d.GammaE * r[j];
  }
}

static void check_reconstruction(const std::vector<std::string> &sets) {
  const Result r = generate(default_config(sets));
  std::mt19937 rng(7);
  std::normal_distribution<double> nd;
  const int n = static_cast<int>(r.d.Phi.rows()), m = static_cast<int>(r.d.Gamma.cols());
  const Eigen::VectorXd s = state_scaling(r.ss);
  double worst = 0;
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::VectorXd x(n), u(m), y;
    for (int i = 0; i < n; ++i) x(i) = nd(rng) / s(i);  // comparable modal energies
    for (int i = 0; i < m; ++i) u(i) = 100 * nd(rng);
    simulate_period(r.d, r.ss.C, x, u, std::vector<double>(r.d.N, 0.0), y);
    const Eigen::VectorXd xr = r.mr.Ly * y + r.mr.Lu * u;
    const double e = (s.asDiagonal() * (xr - x)).norm() / (s.asDiagonal() * x).norm();
    worst = std::max(worst, e);
  }
  std::printf("  [%s] reconstruction x(k) = Ly y_k + Lu u(k-1): worst relative error %.2e (cond C0 %.2e)\n",
              sets.empty() ? "mimo" : sets[0].c_str(), worst, r.mr.cond_C0);
  ASSERT_LE(worst, 1e-9, "MROF reconstruction");
  // With a disturbance held over the period, the error is exactly Lzeta * GammaE_tau * r.
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n), u = Eigen::VectorXd::Zero(m), y;
  simulate_period(r.d, r.ss.C, x, u, std::vector<double>(r.d.N, 10.0), y);
  const Eigen::VectorXd err = x - (r.mr.Ly * y + r.mr.Lu * u);
  const Eigen::VectorXd pred = r.mr.Lzeta * r.d.GammaE_tau * 10.0;
  ASSERT_LE((s.asDiagonal() * (err - pred)).norm() / (s.asDiagonal() * pred).norm(), 1e-8, "Lzeta term");
}

static void test_mrof_reconstruction(void **) {
  check_reconstruction({});
  check_reconstruction({"control.structure=siso"});
  check_reconstruction({"control.structure=siso", "control.siso_actuator=A2", "control.siso_sensor=S2"});
}

// `got` must be `want` (each within tol) plus poles at zero (each below zero_tol).
static void check_poles(std::vector<std::complex<double>> got, const std::vector<std::complex<double>> &want,
                        double tol, double zero_tol, const char *what) {
  for (const auto &z : want) {
    size_t best = 0;
    for (size_t i = 1; i < got.size(); ++i)
      if (std::abs(got[i] - z) < std::abs(got[best] - z)) best = i;
    // a designed pole inside the zero cluster can only be resolved to the cluster's spread
    if (!(std::abs(got[best] - z) <= (std::abs(z) < zero_tol ? zero_tol : tol))) fail_msg("%s: designed pole %g%+gj missing", what, z.real(), z.imag());
    got.erase(got.begin() + best);
  }
  for (const auto &z : got)
    if (!(std::abs(z) <= zero_tol)) fail_msg("%s: extra pole %g%+gj is not at zero", what, z.real(), z.imag());
}

static void test_equivalent_control_poles(void **) {
  for (const char *st : {"mimo", "siso"}) {
    const Result r = generate(default_config({std::string("control.structure=") + st}));
    const int m = static_cast<int>(r.d.Gamma.cols()), n = static_cast<int>(r.d.Phi.rows());
    // designed poles: damping ratio 0.5 on modes 1, 2 (and a real pole at mode 3 for SISO)
    std::vector<std::complex<double>> want;
    for (int k = 0; k < (n - m) / 2; ++k) {
      const double w = r.ss.omega(k);
      const std::complex<double> sp(-0.5 * w, w * std::sqrt(0.75));
      want.push_back(std::exp(sp * r.d.tau));
      want.push_back(std::exp(std::conj(sp) * r.d.tau));
    }
    if ((n - m) % 2) want.push_back(std::exp(-r.ss.omega((n - m) / 2) * r.d.tau));
    // equivalent control: the designed poles and m poles at zero
    check_poles(r.des.equivalent_poles, want, 1e-8, 1e-6, "equivalent-control closed loop");
    // the MROF loop on [x(k-1); u(k-1)]: the same, with 2m poles at zero (a defective cluster,
    // so its computed spread is about eps^(1/(2m)))
    check_poles(r.des.mrof_poles, want, 1e-7, 1e-4, "MROF closed loop");
    // independent check of the equivalent-control matrix with numpy-free algebra: S(k+1) = 0
    const Eigen::MatrixXd Acl = r.d.Phi_tau - r.d.Gamma_tau * r.des.PGamma_inv * r.des.P * r.d.Phi_tau;
    const Eigen::MatrixXd PA = r.des.P * Acl;
    ASSERT_LE(PA.norm() / (r.des.P * r.d.Phi_tau).norm(), 1e-12, "P (Phi - Gamma PGinv P Phi) = 0");
  }
}

static void test_observability_index(void **) {
  assert_int_equal(generate(default_config()).nu, 3);                               // 6 states, 2 outputs
  assert_int_equal(generate(default_config({"control.structure=siso"})).nu, 6);    // 6 states, 1 output
  assert_int_equal(generate(default_config({"model.modes=4"})).nu, 4);             // 8 states, 2 outputs
  // a state the output cannot see: C picks modal velocities of mode 1 only
  StateSpace ss = generate(default_config()).ss;
  const Discrete d = discretise(ss, 1e-3, 10);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(1, 6);
  C(0, 3) = 1;
  assert_int_equal(observability_index(d.Phi, C, state_scaling(ss), 1e-12, 6), -1);
}

static void test_dare_and_lqr(void **) {
  // DARE against the Riccati difference iteration (a second method) on a random system.
  std::mt19937 rng(3);
  std::normal_distribution<double> nd;
  Eigen::MatrixXd A(4, 4), B(4, 2);
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) A(i, j) = 0.5 * nd(rng);
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 2; ++j) B(i, j) = nd(rng);
  const Eigen::MatrixXd Q = Eigen::MatrixXd::Identity(4, 4), R = 2 * Eigen::MatrixXd::Identity(2, 2);
  const Eigen::MatrixXd X = dare(A, B, Q, R);
  Eigen::MatrixXd Xi = Q;
  for (int it = 0; it < 5000; ++it)
    Xi = A.transpose() * Xi * A - A.transpose() * Xi * B * (R + B.transpose() * Xi * B).inverse() * B.transpose() * Xi * A + Q;
  ASSERT_LE(rel_err(X, Xi), 1e-10, "DARE vs Riccati iteration");
  // LQR design: the sliding dynamics are stable
  const Result r = generate(default_config({"surface.method=lqr"}));
  for (const auto &z : r.des.sliding_poles) assert_true(std::abs(z) < 1);
}

static void test_place(void **) {
  std::mt19937 rng(5);
  std::normal_distribution<double> nd;
  Eigen::MatrixXd A(5, 5), B(5, 2);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) A(i, j) = nd(rng);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 2; ++j) B(i, j) = nd(rng);
  const std::vector<std::complex<double>> want = {{0.5, 0.2}, {0.5, -0.2}, {-0.3, 0}, {0.1, 0.4}, {0.1, -0.4}};
  const Eigen::MatrixXd K = place(A, B, want);
  const auto got = eigenvalues(A - B * K);
  for (const auto &z : want) {
    double best = INFINITY;
    for (const auto &e : got) best = std::min(best, std::abs(e - z));
    ASSERT_LE(best, 1e-9, "placed pole");
  }
}

static Eigen::MatrixXd from_json(const nlohmann::json &j) {
  Eigen::MatrixXd X(j.size(), j[0].size());
  for (size_t i = 0; i < j.size(); ++i)
    for (size_t k = 0; k < j[i].size(); ++k) X(i, k) = j[i][k].get<double>();
  return X;
}

static void test_full_model_zoh(void **) {
  // model.json's exact ZOH of the full 20-DOF model (through all modes) against a direct matrix
  // exponential of the nodal system [[A B]; 0] Delta (a second method, no modal transformation).
  const Result r = generate(default_config());
  const nlohmann::json j = model_json(r);
  const auto &f = j["full"];
  const int n = f["ndof"];
  const Eigen::MatrixXd M = from_json(f["M"]), K = from_json(f["K"]), g = from_json(f["g"]);
  const Eigen::MatrixXd Cd = r.cfg.alpha * M + r.cfg.beta * K;
  Eigen::MatrixXd Z = Eigen::MatrixXd::Zero(2 * n + g.cols(), 2 * n + g.cols());
  Z.block(0, n, n, n).setIdentity();
  Z.block(n, 0, n, n) = -M.ldlt().solve(K);
  Z.block(n, n, n, n) = -M.ldlt().solve(Cd);
  Z.block(n, 2 * n, n, g.cols()) = M.ldlt().solve(g);
  // Diagonal similarity scaling sqrt(K_ii / M_ii) on the displacements keeps Pade accurate on
  // this stiff system (unscaled, the 1e10 entries of M^-1 K cost about 1e-3 of accuracy).
  Eigen::VectorXd sc = Eigen::VectorXd::Ones(2 * n + g.cols());
  for (int i = 0; i < n; ++i) sc(i) = std::sqrt(K(i, i) / M(i, i));
  const Eigen::MatrixXd Xs = (sc.asDiagonal() * Z * sc.cwiseInverse().asDiagonal() * r.d.delta).exp();
  const Eigen::MatrixXd X = sc.cwiseInverse().asDiagonal() * Xs * sc.asDiagonal();
  const double ep = rel_err(from_json(f["zoh"]["Phi"]), X.topLeftCorner(2 * n, 2 * n));
  const double eg = rel_err(from_json(f["zoh"]["Gamma"]), X.topRightCorner(2 * n, g.cols()));
  std::printf("  full-model ZOH vs direct expm: Phi %.2e, Gamma %.2e\n", ep, eg);
  ASSERT_LE(ep, 1e-9, "full Phi");
  ASSERT_LE(eg, 1e-9, "full Gamma");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_phi_gamma_closed_form),
      cmocka_unit_test(test_mrof_reconstruction),
      cmocka_unit_test(test_equivalent_control_poles),
      cmocka_unit_test(test_observability_index),
      cmocka_unit_test(test_dare_and_lqr),
      cmocka_unit_test(test_place),
      cmocka_unit_test(test_full_model_zoh),
  };
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
