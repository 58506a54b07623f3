// Whole-beam tests. Reference: the exact frequency equation of the uniform clamped-free
// Timoshenko beam (Huang, J. Appl. Mech. 28 (1961) 579-584; in the form of Han, Benaroya & Wei,
// J. Sound Vib. 225 (1999) 935-988, section 5), solved here by root bracketing of the 4x4
// boundary determinant of the analytic solution. Euler-Bernoulli reference: beta_n L =
// 1.87510407, 4.69409113, 7.85475744 (clamped-free).
#include "model.hpp"
#include "output.hpp"
#include "testutil.hpp"

using namespace beam;

struct Uniform {
  double EI, kGA, rhoA, rhoI, L;
};

// Boundary determinant at omega (below the cut-off frequency sqrt(kGA / rhoI)).
static double timoshenko_det(const Uniform &u, double w) {
  const double a = u.kGA * u.EI, b = w * w * (u.kGA * u.rhoI + u.rhoA * u.EI),
               c = u.rhoA * w * w * (u.rhoI * w * w - u.kGA);
  const double disc = std::sqrt(b * b - 4 * a * c);
  const double mu1 = (-b + disc) / (2 * a), mu2 = (-b - disc) / (2 * a);  // mu1 > 0 > mu2
  const double al = std::sqrt(mu1), be = std::sqrt(-mu2);
  const double q = (u.kGA * al * al + u.rhoA * w * w) / (u.kGA * al);
  const double p = (u.rhoA * w * w - u.kGA * be * be) / (u.kGA * be);
  const double L = u.L;
  const double ch = std::cosh(al * L), sh = std::sinh(al * L), cb = std::cos(be * L), sb = std::sin(be * L);
  // W = C1 cosh + C2 sinh + C3 cos + C4 sin; Theta = -q C1 sinh - q C2 cosh - p C3 sin + p C4 cos
  Eigen::Matrix4d D;
  D << 1, 0, 1, 0,                                                  // W(0) = 0
      0, -q, 0, p,                                                  // Theta(0) = 0
      -q * al * ch, -q * al * sh, -p * be * cb, -p * be * sb,       // Theta'(L) = 0 (moment)
      (al - q) * sh, (al - q) * ch, -(p + be) * sb, (p + be) * cb;  // Theta + W' = 0 (shear)
  return D.determinant() / (1 + ch * ch);
}

static std::vector<double> timoshenko_exact_hz(const Uniform &u, int nmodes) {
  std::vector<double> f;
  const double w_eb1 = 1.87510407 * 1.87510407 / (u.L * u.L) * std::sqrt(u.EI / u.rhoA);
  const double dw = w_eb1 * 1e-3;
  double w0 = dw * 0.5, d0 = timoshenko_det(u, w0);
  while (static_cast<int>(f.size()) < nmodes) {
    const double w1 = w0 + dw, d1 = timoshenko_det(u, w1);
    if (std::signbit(d0) != std::signbit(d1)) {
      double lo = w0, hi = w1, dlo = d0;
      for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; ++it) {
        const double mid = 0.5 * (lo + hi), dm = timoshenko_det(u, mid);
        if (std::signbit(dm) == std::signbit(dlo)) { lo = mid; dlo = dm; } else { hi = mid; }
      }
      f.push_back(0.5 * (lo + hi) / (2 * M_PI));
    }
    w0 = w1;
    d0 = d1;
    if (w0 * w0 * u.rhoI > u.kGA) fail_msg("reference above the cut-off frequency");
  }
  return f;
}

static Section uniform_section(const Uniform &u) {
  Section s;
  s.D11 = u.EI;
  s.A55 = u.kGA;
  s.I1 = u.rhoA;
  s.I3 = u.rhoI;
  return s;
}

// Solid steel beam of the paper's outer dimensions: L = 0.4, b = 0.02, h = 0.021.
static Uniform steel_beam() {
  const double b = 0.02, h = 0.021, E = 211e9, G = 78.7e9, rho = 8030;
  return {E * b * h * h * h / 12, 5.0 / 6.0 * G * b * h, rho * b * h, rho * b * h * h * h / 12, 0.4};
}

static void test_timoshenko_convergence(void **) {
  const Uniform u = steel_beam();
  const auto ref = timoshenko_exact_hz(u, 3);
  std::printf("  exact Timoshenko cantilever [Hz]: %.9g %.9g %.9g\n", ref[0], ref[1], ref[2]);
  std::printf("  %6s %14s %14s %14s   observed rate log2(e(n/2)/e(n))\n", "ne", "err1", "err2", "err3");
  double prev[3] = {0, 0, 0};
  for (int ne = 4; ne <= 128; ne *= 2) {
    const Eigen::VectorXd f = cantilever_frequencies_hz(uniform_section(u), u.L, ne, 3);
    double e[3];
    for (int i = 0; i < 3; ++i) e[i] = std::fabs(f(i) - ref[i]) / ref[i];
    std::printf("  %6d %14.3e %14.3e %14.3e", ne, e[0], e[1], e[2]);
    // Rayleigh-Ritz with a conforming element: frequencies converge from above.
    for (int i = 0; i < 3; ++i) assert_true(f(i) > ref[i]);
    if (ne > 4) {
      std::printf("   %5.2f %5.2f %5.2f", std::log2(prev[0] / e[0]), std::log2(prev[1] / e[1]), std::log2(prev[2] / e[2]));
      // The shear strain is constant in an element, so the energy error is O(h) and the
      // eigenvalue error O(h^2): the observed rate tends to 2 from above.
      for (int i = 0; i < 3; ++i)
        if (ne >= 32) {
          ASSERT_LE(1.9, std::log2(prev[i] / e[i]), "convergence rate >= 1.9");
          ASSERT_LE(std::log2(prev[i] / e[i]), 2.5, "convergence rate <= 2.5");
        }

    }
    std::printf("\n");
    for (int i = 0; i < 3; ++i) prev[i] = e[i];
  }
  ASSERT_LE(prev[0], 5e-8, "mode 1 error at 128 elements");
  ASSERT_LE(prev[2], 1e-5, "mode 3 error at 128 elements");
}

static void test_euler_bernoulli_limit(void **) {
  // Shear stiffness -> infinity and no rotary inertia: Timoshenko -> Euler-Bernoulli.
  Uniform u = steel_beam();
  const double bl[3] = {1.87510407, 4.69409113, 7.85475744};
  double eb[3];
  for (int i = 0; i < 3; ++i) eb[i] = bl[i] * bl[i] / (u.L * u.L) * std::sqrt(u.EI / u.rhoA) / (2 * M_PI);
  u.rhoI = 0;
  double last_gap = INFINITY;
  std::printf("  %10s %12s %12s %12s  (relative to Euler-Bernoulli)\n", "kGA scale", "mode1", "mode2", "mode3");
  for (double sc : {1.0, 1e2, 1e4, 1e6}) {
    Uniform v = u;
    v.kGA *= sc;
    const Eigen::VectorXd f = cantilever_frequencies_hz(uniform_section(v), v.L, 64, 3);
    double gap = 0;
    std::printf("  %10.0e", sc);
    for (int i = 0; i < 3; ++i) {
      const double e = std::fabs(f(i) - eb[i]) / eb[i];
      gap = std::max(gap, e);
      std::printf(" %12.3e", e);
    }
    std::printf("\n");
    ASSERT_LE(gap, last_gap, "gap to Euler-Bernoulli shrinks as kGA grows");
    last_gap = gap;
  }
  // what is left at kGA x 1e6 is the O(h^4) discretisation error of 64 elements (mode 3)
  ASSERT_LE(last_gap, 5e-7, "Euler-Bernoulli limit");
  // and the exact Timoshenko reference itself tends to Euler-Bernoulli
  Uniform v = u;
  v.kGA *= 1e6;  // (beyond ~1e8 the determinant loses digits to cancellation in p + beta)
  const auto ex = timoshenko_exact_hz(v, 3);
  for (int i = 0; i < 3; ++i) {
    std::printf("  exact Timoshenko, kGA x 1e6, no rotary inertia, mode %d: %.3e from Euler-Bernoulli\n", i + 1,
                std::fabs(ex[i] - eb[i]) / eb[i]);
    ASSERT_LE(std::fabs(ex[i] - eb[i]) / eb[i], 1e-6, "exact Timoshenko -> Euler-Bernoulli");
  }
}

static void test_dense_and_sparse_agree(void **) {
  Config c = default_config({"beam.elements=200", "model.modes=10", "model.eigensolver=\"dense\""});
  BeamModel d = build_beam(c), s = build_beam(c);
  solve_modes(d, d.mesh.ndof(), true);
  solve_modes(s, 10, false);
  // The dense solver's error is about eps * lambda_max / lambda_i (lambda_max/lambda_1 ~ 1e8
  // at 400 DOF); shift-invert resolves the low modes to its own tolerance.
  for (int i = 0; i < 10; ++i) ASSERT_LE(std::fabs(s.omega2(i) - d.omega2(i)) / d.omega2(i), 2e-8, "eigenvalue");
  // same mass-normalised shapes (signs are normalised on the tip)
  ASSERT_LE(rel_err(s.T.leftCols(10), d.T.leftCols(10)), 1e-6, "mode shapes");
  const Eigen::MatrixXd I = s.T.transpose() * s.M * s.T;
  ASSERT_LE(rel_err(I, Eigen::MatrixXd::Identity(10, 10)), 1e-10, "T^T M T = I");
}

static void test_default_beam(void **) {
  // SPEC.md section 2: the default sandwich beam's first three frequencies are close to
  // 110, 676 and 1870 Hz.
  const Result r = generate(default_config());
  const double expect[3] = {110, 676, 1870};
  for (int i = 0; i < 3; ++i) {
    const double f = std::sqrt(r.beam.omega2(i)) / (2 * M_PI);
    ASSERT_LE(std::fabs(f - expect[i]) / expect[i], 0.005, "default beam frequency");
  }
  assert_int_equal(r.beam.omega2.size(), 20);
  assert_true(r.beam.all_frequencies);
  for (int i = 1; i < 20; ++i) assert_true(r.beam.omega2(i) > r.beam.omega2(i - 1));
  // Reduced model: A = [0 I; -K_r -C_r] with C_r = alpha I + beta K_r
  const auto &A = r.ss.A;
  for (int i = 0; i < 3; ++i) {
    ASSERT_LE(std::fabs(-A(3 + i, i) - r.beam.omega2(i)) / r.beam.omega2(i), 1e-15, "K_r");
    ASSERT_LE(std::fabs(-A(3 + i, 3 + i) - (0.001 + 0.0001 * r.beam.omega2(i))), 1e-12, "C_r");
  }
  // B = [0; T^T g], C = [0, b^T T]: compare with the full model
  const Eigen::MatrixXd Tr = r.beam.T.leftCols(3);
  ASSERT_LE(rel_err(r.ss.B.bottomRows(3), Tr.transpose() * r.beam.g), 1e-14, "B");
  ASSERT_LE(rel_err(r.ss.C.rightCols(3), r.beam.bs * Tr), 1e-14, "C");
  ASSERT_LE(r.ss.B.topRows(3).norm() + r.ss.C.leftCols(3).norm(), 0.0, "zero blocks");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_timoshenko_convergence),
      cmocka_unit_test(test_euler_bernoulli_limit),
      cmocka_unit_test(test_dense_and_sparse_agree),
      cmocka_unit_test(test_default_beam),
  };
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
