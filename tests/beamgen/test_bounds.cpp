// Disturbance bounds: a closed-loop simulation of the exact sampled plant under the MROF-DSMC law
// (written here from the matrices of SPEC.md section 5, not from the precomputed F_y, F_u) never
// leaves the band |S_i(k)| <= delta_zeta_i + delta_o_i for k >= max(n*, 2); a disturbance chosen
// adversarially reaches it (so the band is tight); the reaching phase follows Sd. The same latched
// one period later (control.latch_periods = 1, docs/design/timing.md): the law predicts the state
// to the latch with the command already sent, and the band holds and is reached with delta_o over
// the longer horizon.
#include <random>

#include "mrof.hpp"
#include "output.hpp"
#include "testutil.hpp"

using namespace beam;

struct Run {
  double worst_ratio = 0;        // max over k >= max(n*, 2), i of |S_i(k)| / delta_i
  double worst_reaching = 0;     // max over 2 <= k < n* of |S_i(k) - Sd_i(k)| / delta_i
  std::vector<Eigen::VectorXd> S;
};

// r[k][j]: disturbance of period k, sample j. x0: initial state. The contract is the configuration's
// (res.cfg.latch): 0, u(k) computed from the samples of period k-1 at k tau; 1, computed then for
// period k+1, from the state predicted there with u(k).
static Run simulate(const Result &res, const Eigen::VectorXd &x0, const std::vector<std::vector<double>> &r) {
  const Discrete &d = res.d;
  const Design &g = res.des;
  const Multirate &mr = res.mr;
  const int m = static_cast<int>(d.Gamma.cols()), p = static_cast<int>(res.ss.C.rows());
  const int nstar = res.cfg.n_star;
  const bool ahead = res.cfg.latch == 1;
  const Eigen::VectorXd delta = g.delta_zeta + g.delta_o;
  const Eigen::VectorXd S0 = g.P * x0;
  auto Sd = [&](int k) {
    Eigen::VectorXd v = Eigen::VectorXd::Zero(m);
    for (int i = 0; i < m; ++i)
      if (std::fabs(S0(i)) > 2 * delta(i) && k <= nstar) v(i) = double(nstar - k) / nstar * S0(i);
    return v;
  };
  const Eigen::MatrixXd PP = g.P * d.Phi_tau, PGi = g.PGamma.inverse();
  // u(1) (latched one period later) misses the disturbance of period 0: its offset is the centre of
  // P Phi_tau W r(0) over [r_min, r_max]
  const Eigen::VectorXd o_first = (PP * mr.W).rowwise().sum() * 0.5 * (res.cfg.r_min + res.cfg.r_max);
  Run out;
  std::vector<Eigen::VectorXd> u(r.size() + 2, Eigen::VectorXd::Zero(m));  // u[k]: held over period k
  Eigen::VectorXd x = x0, y(d.N * p);
  u[0] = -PGi * (PP * x0 + g.zeta0 - Sd(1));  // eq. 19
  if (ahead) u[1] = -PGi * (PP * (d.Phi_tau * x0 + d.Gamma_tau * u[0]) + g.zeta0 + o_first - Sd(2));
  for (size_t k = 0; k < r.size(); ++k) {
    out.S.push_back(g.P * x);
    if (k >= 2) {
      for (int i = 0; i < m; ++i) {
        const double s = out.S.back()(i);
        if (static_cast<int>(k) >= nstar) out.worst_ratio = std::max(out.worst_ratio, std::fabs(s) / delta(i));
        else out.worst_reaching = std::max(out.worst_reaching, std::fabs(s - Sd(static_cast<int>(k))(i)) / delta(i));
      }
    }
    for (int j = 0; j < d.N; ++j) {
      y.segment(j * p, p) = res.ss.C * x;
      x = d.Phi * x + d.Gamma * u[k] + d.GammaE * r[k][j];
    }
    const Eigen::VectorXd xr = mr.Ly * y + mr.Lu * u[k];  // x^(k+1), from period k's samples
    const int kk = static_cast<int>(k);
    if (!ahead)
      u[k + 1] = -PGi * (PP * xr + g.zeta0 + g.o0 - Sd(kk + 2));  // eq. 14
    else  // x^(k+2) = Phi_tau x^(k+1) + Gamma_tau u(k+1), u(k+1) already sent
      u[k + 2] = -PGi * (PP * (d.Phi_tau * xr + d.Gamma_tau * u[k + 1]) + g.zeta0 + g.o0 - Sd(kk + 3));
  }
  return out;
}

static void check_bounds(const std::vector<std::string> &sets) {
  const Result res = generate(default_config(sets));
  const Discrete &d = res.d;
  const int m = static_cast<int>(d.Gamma.cols()), N = d.N, K = 60;
  const double rmin = res.cfg.r_min, rmax = res.cfg.r_max;
  const bool per_sample = res.cfg.rate_sample;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uni(rmin, rmax);
  std::bernoulli_distribution coin(0.5);
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(d.Phi.rows());
  double worst = 0;
  // random disturbances: uniform and bang-bang, held per sample or per period
  for (int trial = 0; trial < 40; ++trial) {
    std::vector<std::vector<double>> r(K, std::vector<double>(N));
    for (int k = 0; k < K; ++k) {
      double v = trial % 2 ? uni(rng) : (coin(rng) ? rmax : rmin);
      for (int j = 0; j < N; ++j) {
        if (per_sample) v = trial % 2 ? uni(rng) : (coin(rng) ? rmax : rmin);
        r[k][j] = v;
      }
    }
    worst = std::max(worst, simulate(res, x0, r).worst_ratio);
  }
  // adversarial: maximise component i at period kc from the coefficient signs. S(kc) holds P W r(kc-1)
  // (zeta) and, latched at the boundary, P Phi_tau (W - Ly H) r(kc-2); one period later P Phi_tau W
  // r(kc-2) + P Phi_tau^2 (W - Ly H) r(kc-3) (the prediction over the longer horizon)
  const Eigen::MatrixXd cz = res.des.P * res.mr.W, recon = res.mr.W - res.mr.Ly * res.mr.H;
  const bool ahead = res.cfg.latch == 1;
  const Eigen::MatrixXd co = ahead ? Eigen::MatrixXd(res.des.P * d.Phi_tau * res.mr.W)
                                   : Eigen::MatrixXd(res.des.P * d.Phi_tau * recon);
  const Eigen::MatrixXd co2 = res.des.P * d.Phi_tau * d.Phi_tau * recon;
  double tight = INFINITY;
  for (int i = 0; i < m; ++i)
    for (int sign : {1, -1}) {
      const int kc = 20;
      std::vector<std::vector<double>> r(K, std::vector<double>(N, 0.5 * (rmin + rmax)));
      for (int j = 0; j < N; ++j) {
        const double a = per_sample ? cz(i, j) : cz.row(i).sum(), b = per_sample ? co(i, j) : co.row(i).sum();
        const double c = per_sample ? co2(i, j) : co2.row(i).sum();
        r[kc - 1][j] = sign * a > 0 ? rmax : rmin;  // zeta(kc - 1)
        r[kc - 2][j] = sign * b > 0 ? rmax : rmin;  // o(kc - 2), or the prediction's r(kc - 2)
        if (ahead) r[kc - 3][j] = sign * c > 0 ? rmax : rmin;  // its reconstruction's r(kc - 3)
      }
      const Run run = simulate(res, x0, r);
      worst = std::max(worst, run.worst_ratio);
      const double delta = res.des.delta_zeta(i) + res.des.delta_o(i);
      tight = std::min(tight, std::fabs(run.S[kc](i)) / delta);
    }
  std::string what;
  for (const auto &x : sets) what += (what.empty() ? "" : " ") + x;
  std::printf("  [%s] max |S_i|/delta_i: random and adversarial %.12f, adversarial reaches %.12f of the band\n",
              sets.empty() ? "default" : what.c_str(), worst, tight);
  ASSERT_LE(worst, 1 + 1e-9, "|S| stays within delta_zeta + delta_o");
  ASSERT_LE(1 - 1e-9, tight, "the band is reached by the worst-case disturbance");
}

static void test_band_default(void **) { check_bounds({}); }
static void test_band_siso(void **) { check_bounds({"control.structure=siso"}); }
static void test_band_per_sample(void **) { check_bounds({"disturbance.rate=sample"}); }
static void test_band_one_sided(void **) {
  // the paper's pulse pushes one way only: r in [0, 10] N gives offsets zeta0, o0 != 0
  const Result res = generate(default_config({"disturbance.r_min_n=0.0"}));
  assert_true(res.des.zeta0.norm() > 0 && res.des.o0.norm() > 0);
  check_bounds({"disturbance.r_min_n=0.0"});
}
static void test_band_lqr(void **) { check_bounds({"surface.method=lqr"}); }
// latched one period later: the same band checks with delta_o over the longer horizon
static void test_band_latch1(void **) {
  check_bounds({"control.latch_periods=1"});
  check_bounds({"control.structure=siso", "control.latch_periods=1"});
  check_bounds({"disturbance.rate=sample", "control.latch_periods=1"});
  check_bounds({"disturbance.r_min_n=0.0", "control.latch_periods=1"});
}

static void reaching_phase(const std::vector<std::string> &sets) {
  // Start away from the surface: S_i(0) >> 2 delta_i n*, so the reaching law is active.
  const Result res = generate(default_config(sets));
  const int n = static_cast<int>(res.d.Phi.rows()), K = 40, N = res.d.N;
  const Eigen::VectorXd s = state_scaling(res.ss);
  Eigen::VectorXd x0(n);
  for (int i = 0; i < n; ++i) x0(i) = (i % 3 ? 1.0 : -1.0) * 1e-3 * s(0) / s(i);  // ~1 mm-scale modal state
  const Eigen::VectorXd S0 = res.des.P * x0, delta = res.des.delta_zeta + res.des.delta_o;
  for (int i = 0; i < S0.size(); ++i) assert_true(std::fabs(S0(i)) / (2 * delta(i)) > 15);  // n* < |S(0)|/(2 delta)
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> uni(-10, 10);
  std::vector<std::vector<double>> r(K, std::vector<double>(N));
  for (auto &row : r) {
    const double v = uni(rng);
    for (auto &x : row) x = v;
  }
  const Run run = simulate(res, x0, r);
  std::printf("  reaching: |S - Sd|/delta <= %.6f for 2 <= k < n*, |S|/delta <= %.6f after; S(0) = %g\n",
              run.worst_reaching, run.worst_ratio, S0(0));
  ASSERT_LE(run.worst_reaching, 1 + 1e-9, "S follows Sd within the band during reaching");
  ASSERT_LE(run.worst_ratio, 1 + 1e-9, "band after n*");
  // without disturbance the surface follows Sd exactly: S(k) = (n* - k)/n* S(0)
  const std::vector<std::vector<double>> zero(K, std::vector<double>(N, 0.0));
  const Run clean = simulate(res, x0, zero);
  for (int k = 1; k <= 15; ++k)
    for (int i = 0; i < S0.size(); ++i)
      ASSERT_LE(std::fabs(clean.S[k](i) - (15.0 - k) / 15.0 * S0(i)), 1e-9 * std::fabs(S0(i)), "linear decrease of S");
}
static void test_reaching_phase(void **) {
  reaching_phase({"control.n_star=15"});
  reaching_phase({"control.n_star=15", "control.latch_periods=1"});
}

static void test_precomputed_gains_match_law(void **) {
  // F_y, F_u, f0, F_x, f0_first, S_y, S_u reproduce the law written from the matrices.
  const Result res = generate(default_config({"disturbance.r_min_n=-2.0"}));
  const auto &g = res.des;
  const Eigen::MatrixXd PGi = g.PGamma.inverse(), PP = g.P * res.d.Phi_tau;
  ASSERT_LE(rel_err(g.F_y, -PGi * PP * res.mr.Ly), 1e-12, "F_y");
  ASSERT_LE(rel_err(g.F_u, -PGi * PP * res.mr.Lu), 1e-12, "F_u");
  ASSERT_LE(rel_err(g.F_x, -PGi * PP), 1e-12, "F_x");
  ASSERT_LE(rel_err(g.f0, -PGi * (g.zeta0 + g.o0)), 1e-12, "f0");
  ASSERT_LE(rel_err(g.f0_first, -PGi * g.zeta0), 1e-12, "f0_first");
  ASSERT_LE(rel_err(g.S_y, g.P * res.mr.Ly), 1e-12, "S_y");
  ASSERT_LE(rel_err(g.PGamma_inv, PGi), 1e-12, "PGamma_inv");
  assert_true(g.F_ahead.isZero(0.0) && g.f0_second.isZero(0.0));  // latched at the boundary: nothing ahead
  // latched one period later (SPEC.md 8.1): F_x applied to x^(k+1) = Phi_tau (Ly y + Lu u(k-1)) + Gamma_tau u(k)
  const Result r1 = generate(default_config({"disturbance.r_min_n=-2.0", "control.latch_periods=1"}));
  const auto &h = r1.des;
  const Eigen::MatrixXd Fx = -h.PGamma.inverse() * h.P * r1.d.Phi_tau;
  ASSERT_LE(rel_err(h.F_x, Fx), 1e-12, "F_x (latch 1)");
  ASSERT_LE(rel_err(h.F_y, Fx * r1.d.Phi_tau * r1.mr.Ly), 1e-12, "F_y (latch 1)");
  ASSERT_LE(rel_err(h.F_u, Fx * r1.d.Phi_tau * r1.mr.Lu), 1e-12, "F_u (latch 1)");
  ASSERT_LE(rel_err(h.F_ahead, Fx * r1.d.Gamma_tau), 1e-12, "F_ahead (latch 1)");
  ASSERT_LE(rel_err(h.f0, -h.PGamma.inverse() * (h.zeta0 + h.o0)), 1e-12, "f0 (latch 1)");
  // the same P: the surface does not depend on the contract; delta_zeta neither, delta_o grows
  ASSERT_LE(rel_err(h.P, g.P), 1e-12, "P (latch 1)");
  ASSERT_LE(rel_err(h.delta_zeta, g.delta_zeta), 1e-12, "delta_zeta (latch 1)");
  for (int i = 0; i < h.delta_o.size(); ++i) assert_true(h.delta_o(i) > 0);
  // the offset of u(1): the centre of P Phi_tau W r(0) over [-2, 10] N, with zeta0
  const Eigen::VectorXd mid = (h.P * r1.d.Phi_tau * r1.mr.W).rowwise().sum() * 0.5 * (-2.0 + 10.0);
  ASSERT_LE(rel_err(h.f0_second, -h.PGamma.inverse() * (h.zeta0 + mid)), 1e-12, "f0_second (latch 1)");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_band_default),     cmocka_unit_test(test_band_siso),
      cmocka_unit_test(test_band_per_sample),  cmocka_unit_test(test_band_one_sided),
      cmocka_unit_test(test_band_lqr),         cmocka_unit_test(test_band_latch1),
      cmocka_unit_test(test_reaching_phase),
      cmocka_unit_test(test_precomputed_gains_match_law),
  };
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
