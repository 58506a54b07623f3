#include "mrof.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>
#include <unsupported/Eigen/MatrixFunctions>

namespace beam {

Eigen::VectorXd state_scaling(const StateSpace &ss) {
  const int r = static_cast<int>(ss.omega.size());
  Eigen::VectorXd s(2 * r);
  s.head(r) = ss.omega;
  s.tail(r).setOnes();
  return s;
}

static Eigen::VectorXd safe_col_norms(const Eigen::MatrixXd &X) {
  Eigen::VectorXd nb = X.colwise().norm().transpose();
  for (int j = 0; j < nb.size(); ++j)
    if (!(nb(j) > 0)) nb(j) = 1;
  return nb;
}

Discrete discretise(const StateSpace &ss, double tau, int N) {
  const int n = static_cast<int>(ss.A.rows()), m = static_cast<int>(ss.B.cols()),
            q = static_cast<int>(ss.E.cols());
  const Eigen::VectorXd s = state_scaling(ss);
  const Eigen::MatrixXd As = s.asDiagonal() * ss.A * s.cwiseInverse().asDiagonal();
  const Eigen::MatrixXd Bs = s.asDiagonal() * ss.B, Es = s.asDiagonal() * ss.E;
  const Eigen::VectorXd nb = safe_col_norms(Bs), ne = safe_col_norms(Es);
  Discrete d;
  d.tau = tau;
  d.N = N;
  d.delta = tau / N;
  Eigen::MatrixXd Z = Eigen::MatrixXd::Zero(n + m + q, n + m + q);
  Z.topLeftCorner(n, n) = As * d.delta;
  Z.block(0, n, n, m) = Bs * nb.cwiseInverse().asDiagonal() * d.delta;
  Z.block(0, n + m, n, q) = Es * ne.cwiseInverse().asDiagonal() * d.delta;
  const Eigen::MatrixXd X = Z.exp();
  d.Phi = s.cwiseInverse().asDiagonal() * X.topLeftCorner(n, n) * s.asDiagonal();
  d.Gamma = s.cwiseInverse().asDiagonal() * X.block(0, n, n, m) * nb.asDiagonal();
  d.GammaE = s.cwiseInverse().asDiagonal() * X.block(0, n + m, n, q) * ne.asDiagonal();
  d.Phi_tau = Eigen::MatrixXd::Identity(n, n);
  d.Gamma_tau = Eigen::MatrixXd::Zero(n, m);
  d.GammaE_tau = Eigen::MatrixXd::Zero(n, q);
  for (int i = 0; i < N; ++i) {  // Gamma_tau = sum_{i<N} Phi^i Gamma
    d.Gamma_tau += d.Phi_tau * d.Gamma;
    d.GammaE_tau += d.Phi_tau * d.GammaE;
    d.Phi_tau = d.Phi * d.Phi_tau;
  }
  return d;
}

static int numerical_rank(const Eigen::MatrixXd &X, double rel_tol) {
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(X);
  const auto &sv = svd.singularValues();
  if (sv.size() == 0 || !(sv(0) > 0)) return 0;
  int r = 0;
  for (int i = 0; i < sv.size(); ++i)
    if (sv(i) > rel_tol * sv(0)) ++r;
  return r;
}

static double condition(const Eigen::MatrixXd &X) {
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(X);
  const auto &sv = svd.singularValues();
  const double smin = sv(sv.size() - 1);
  return smin > 0 ? sv(0) / smin : INFINITY;
}

int observability_index(const Eigen::MatrixXd &Phi, const Eigen::MatrixXd &C,
                        const Eigen::VectorXd &scale, double rank_tol, int max_j) {
  const int n = static_cast<int>(Phi.rows()), p = static_cast<int>(C.rows());
  const Eigen::MatrixXd Ps = scale.asDiagonal() * Phi * scale.cwiseInverse().asDiagonal();
  const Eigen::MatrixXd Cs = C * scale.cwiseInverse().asDiagonal();
  Eigen::MatrixXd O(0, n);
  Eigen::MatrixXd blk = Cs;
  int prev = 0;
  for (int j = 1; j <= max_j; ++j) {
    O.conservativeResize(O.rows() + p, n);
    O.bottomRows(p) = blk;
    blk = blk * Ps;
    const int rk = numerical_rank(O, rank_tol);
    if (rk == n) return j;
    if (rk == prev) return -1;
    prev = rk;
  }
  return -1;
}

Multirate multirate(const Discrete &d, const Eigen::MatrixXd &C, const Eigen::VectorXd &scale) {
  const int n = static_cast<int>(d.Phi.rows()), m = static_cast<int>(d.Gamma.cols()),
            p = static_cast<int>(C.rows()), N = d.N, q = static_cast<int>(d.GammaE.cols());
  Multirate mr;
  mr.C0.resize(N * p, n);
  mr.D0.resize(N * p, m);
  mr.Czeta.resize(N * p, n);
  std::vector<Eigen::MatrixXd> Pw(N + 1);  // Phi^i
  Pw[0] = Eigen::MatrixXd::Identity(n, n);
  for (int i = 1; i <= N; ++i) Pw[i] = d.Phi * Pw[i - 1];
  Eigen::MatrixXd sumN = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < N; ++i) sumN += Pw[i];
  const Eigen::PartialPivLU<Eigen::MatrixXd> sumNt_lu(sumN.transpose());
  Eigen::MatrixXd sum_j = Eigen::MatrixXd::Zero(n, n);  // sum_{i<j} Phi^i
  for (int j = 0; j < N; ++j) {
    mr.C0.middleRows(j * p, p) = C * Pw[j];
    mr.D0.middleRows(j * p, p) = C * sum_j * d.Gamma;
    // C (sum_{i<j} Phi^i)(sum_{i<N} Phi^i)^{-1}
    mr.Czeta.middleRows(j * p, p) = sumNt_lu.solve((C * sum_j).transpose()).transpose();
    sum_j += Pw[j];
  }
  // Left pseudo-inverse by SVD in scaled states: C0+ = S^-1 (C0 S^-1)+ (exact for full column rank).
  const Eigen::MatrixXd C0s = mr.C0 * scale.cwiseInverse().asDiagonal();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(C0s, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd sv = svd.singularValues();
  mr.C0pinv = scale.cwiseInverse().asDiagonal() * svd.matrixV() * sv.cwiseInverse().asDiagonal() *
              svd.matrixU().transpose();
  mr.cond_C0 = condition(mr.C0);
  mr.Ly = d.Phi_tau * mr.C0pinv;
  mr.Lu = d.Gamma_tau - mr.Ly * mr.D0;
  mr.Lzeta = Eigen::MatrixXd::Identity(n, n) - mr.Ly * mr.Czeta;
  // Disturbance held over each Delta: sample j of the period (oldest first).
  mr.W.resize(n, N * q);
  mr.H = Eigen::MatrixXd::Zero(N * p, N * q);
  for (int j = 0; j < N; ++j) {
    mr.W.middleCols(j * q, q) = Pw[N - 1 - j] * d.GammaE;
    for (int jp = j + 1; jp < N; ++jp) mr.H.block(jp * p, j * q, p, q) = C * Pw[jp - 1 - j] * d.GammaE;
  }
  return mr;
}

std::vector<std::complex<double>> eigenvalues(const Eigen::MatrixXd &A) {
  std::vector<std::complex<double>> v;
  if (A.rows() == 0) return v;
  Eigen::EigenSolver<Eigen::MatrixXd> es(A, false);
  for (int i = 0; i < es.eigenvalues().size(); ++i) v.push_back(es.eigenvalues()(i));
  std::sort(v.begin(), v.end(), [](auto a, auto b) {
    if (std::abs(a) != std::abs(b)) return std::abs(a) > std::abs(b);
    if (a.real() != b.real()) return a.real() < b.real();
    return a.imag() > b.imag();
  });
  return v;
}

Eigen::MatrixXd dare(const Eigen::MatrixXd &A, const Eigen::MatrixXd &B, const Eigen::MatrixXd &Q,
                     const Eigen::MatrixXd &R) {
  const int n = static_cast<int>(A.rows());
  Eigen::MatrixXd Ak = A, Gk = B * R.ldlt().solve(B.transpose()), Hk = Q;
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  for (int it = 0; it < 200; ++it) {
    Eigen::PartialPivLU<Eigen::MatrixXd> lu(I + Gk * Hk);
    const Eigen::MatrixXd X1 = lu.solve(Ak), X2 = lu.solve(Gk);
    const Eigen::MatrixXd Hn = Hk + Ak.transpose() * Hk * X1;
    Gk = Gk + Ak * X2 * Ak.transpose();
    Gk = 0.5 * (Gk + Gk.transpose()).eval();
    Ak = Ak * X1;
    const double change = (Hn - Hk).norm();
    Hk = 0.5 * (Hn + Hn.transpose());
    if (change <= 1e-14 * Hk.norm()) {
      const Eigen::MatrixXd X = Hk;
      const Eigen::MatrixXd res = A.transpose() * X * A - X -
                                  A.transpose() * X * B * (R + B.transpose() * X * B).ldlt().solve(B.transpose() * X * A) + Q;
      if (!(res.norm() <= 1e-8 * (X.norm() + Q.norm())))
        throw std::runtime_error("DARE residual too large: (A, B) not stabilisable?");
      return X;
    }
  }
  throw std::runtime_error("DARE (doubling algorithm) did not converge");
}

static Eigen::MatrixXd real_block(const std::vector<std::complex<double>> &poles) {
  const int q = static_cast<int>(poles.size());
  Eigen::MatrixXd L = Eigen::MatrixXd::Zero(q, q);
  for (int i = 0; i < q;) {
    const auto z = poles[i];
    if (std::fabs(z.imag()) > 0 && i + 1 < q && std::abs(poles[i + 1] - std::conj(z)) < 1e-14) {
      L(i, i) = z.real(); L(i, i + 1) = z.imag();
      L(i + 1, i) = -z.imag(); L(i + 1, i + 1) = z.real();
      i += 2;
    } else {
      L(i, i) = z.real();
      i += 1;
    }
  }
  return L;
}

Eigen::MatrixXd place(const Eigen::MatrixXd &A, const Eigen::MatrixXd &B,
                      const std::vector<std::complex<double>> &poles) {
  const int q = static_cast<int>(A.rows()), m = static_cast<int>(B.cols());
  if (static_cast<int>(poles.size()) != q) throw std::runtime_error("place: wrong number of poles");
  const Eigen::MatrixXd L = real_block(poles);
  // Sylvester A X - X L = B G as a Kronecker system.
  const Eigen::MatrixXd Iq = Eigen::MatrixXd::Identity(q, q);
  Eigen::MatrixXd Kron = Eigen::MatrixXd::Zero(q * q, q * q);
  for (int a = 0; a < q; ++a)
    for (int b = 0; b < q; ++b) {
      Kron.block(a * q, b * q, q, q) -= L(b, a) * Iq;  // -(L^T kron I)
      if (a == b) Kron.block(a * q, b * q, q, q) += A;  // I kron A
    }
  const Eigen::FullPivLU<Eigen::MatrixXd> klu(Kron);
  std::mt19937 rng(12345);
  std::normal_distribution<double> nd;
  Eigen::MatrixXd best;
  double best_cond = INFINITY;
  for (int trial = 0; trial < 40; ++trial) {
    Eigen::MatrixXd G(m, q);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < q; ++j) G(i, j) = nd(rng);
    const Eigen::MatrixXd rhs = B * G;
    const Eigen::VectorXd x = klu.solve(Eigen::Map<const Eigen::VectorXd>(rhs.data(), q * q));
    const Eigen::MatrixXd X = Eigen::Map<const Eigen::MatrixXd>(x.data(), q, q);
    const double cx = condition(X);
    if (std::isfinite(cx) && cx < best_cond) {
      best_cond = cx;
      best = G * X.inverse();
    }
  }
  if (!std::isfinite(best_cond) || best_cond > 1e12)
    throw std::runtime_error("pole placement failed: the reduced sliding dynamics are not controllable");
  return best;
}

static std::vector<std::complex<double>> default_poles(const Config &c, const StateSpace &ss, int q) {
  std::vector<std::complex<double>> z;
  const double zt = c.damping_ratio;
  for (int k = 0; static_cast<int>(z.size()) + 1 < q; ++k) {
    const double w = c.frequency_scale * ss.omega(std::min<int>(k, ss.omega.size() - 1));
    std::complex<double> s1, s2;
    if (zt < 1) {
      s1 = {-zt * w, w * std::sqrt(1 - zt * zt)};
      s2 = std::conj(s1);
    } else {
      s1 = -w * (zt - std::sqrt(zt * zt - 1));
      s2 = -w * (zt + std::sqrt(zt * zt - 1));
    }
    z.push_back(std::exp(s1 * c.tau));
    z.push_back(std::exp(s2 * c.tau));
  }
  if (static_cast<int>(z.size()) < q) {
    const int k = static_cast<int>(z.size()) / 2;
    const double w = c.frequency_scale * ss.omega(std::min<int>(k, ss.omega.size() - 1));
    z.push_back(std::exp(-w * c.tau));
  }
  return z;
}

static std::vector<std::complex<double>> expand_conjugates(const std::vector<std::complex<double>> &p) {
  std::vector<std::complex<double>> z;
  for (const auto &x : p) {
    z.push_back(x);
    if (x.imag() != 0) z.push_back(std::conj(x));
  }
  return z;
}

static void bounds(const Eigen::MatrixXd &coef, double rmin, double rmax, Eigen::VectorXd &mid,
                   Eigen::VectorXd &half) {
  mid.resize(coef.rows());
  half.resize(coef.rows());
  for (int i = 0; i < coef.rows(); ++i) {
    double hi = 0, lo = 0;
    for (int j = 0; j < coef.cols(); ++j) {
      hi += std::max(coef(i, j) * rmin, coef(i, j) * rmax);
      lo += std::min(coef(i, j) * rmin, coef(i, j) * rmax);
    }
    mid(i) = 0.5 * (hi + lo);
    half(i) = 0.5 * (hi - lo);
  }
}

Design design(const Config &c, const StateSpace &ss, const Discrete &d, const Multirate &mr,
              const Eigen::VectorXd &scale) {
  const int n = static_cast<int>(d.Phi.rows()), m = static_cast<int>(d.Gamma.cols()), q = n - m;
  Design g;
  const Eigen::MatrixXd Gs = scale.asDiagonal() * d.Gamma_tau;
  const double cond_G = condition(Gs);
  if (!(cond_G < 1e12)) {
    std::ostringstream os;
    os << c.file << ": actuators (" << m << " used) with model.modes = " << c.modes
       << ": P^T Gamma_tau is singular (Gamma_tau has condition number " << cond_G
       << "): the actuators have no independent authority over the retained modes"
       << (c.piezo.d15 == 0 ? " (materials.piezo.d15_m_per_v = 0)" : "");
    throw ConfigError(os.str());
  }
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(Gs);
  const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd Tr(n, n);
  Tr.topRows(q) = Q.rightCols(q).transpose();
  Tr.bottomRows(m) = Q.leftCols(m).transpose();
  const Eigen::MatrixXd Pb = Tr * scale.asDiagonal() * d.Phi_tau * scale.cwiseInverse().asDiagonal() * Tr.transpose();
  const Eigen::MatrixXd P11 = Pb.topLeftCorner(q, q), P12 = Pb.topRightCorner(q, m);
  Eigen::MatrixXd K;
  std::vector<std::complex<double>> want;
  if (c.surface_method == "poles") {
    want = c.poles.empty() ? default_poles(c, ss, q) : expand_conjugates(c.poles);
    if (static_cast<int>(want.size()) != q) {
      std::ostringstream os;
      os << c.file << ": surface.poles: gives " << want.size() << " poles (conjugates included); the "
         << "reduced sliding dynamics have n - m = " << q;
      throw ConfigError(os.str());
    }
    K = place(P11, P12, want);
    std::ostringstream os;
    os << "pole placement (" << (c.poles.empty() ? "damping ratio " + std::to_string(c.damping_ratio) + " on the retained modes" : "explicit poles") << ")";
    g.method_note = os.str();
  } else {
    // Weights on the scaled modal states (mode i: both of its states times lqr_mode_weights[i]),
    // carried into the regular-form coordinates z = Tr x_s: the block on the q unactuated ones.
    Eigen::VectorXd w = Eigen::VectorXd::Ones(n);
    const int r = n / 2;
    for (int i = 0; i < static_cast<int>(c.lqr_mode_weights.size()) && i < r; ++i)
      w(i) = w(r + i) = c.lqr_mode_weights[static_cast<size_t>(i)];
    const Eigen::MatrixXd Wz = Tr * w.asDiagonal() * Tr.transpose();
    const Eigen::MatrixXd Qw = c.lqr_q * Wz.topLeftCorner(q, q),
                          Rw = c.lqr_r * Eigen::MatrixXd::Identity(m, m);
    const Eigen::MatrixXd X = dare(P11, P12, Qw, Rw);
    K = (Rw + P12.transpose() * X * P12).ldlt().solve(P12.transpose() * X * P11);
    std::string wn;
    for (double x : c.lqr_mode_weights) wn += (wn.empty() ? "" : ", ") + std::to_string(x);
    g.method_note = "discrete LQR on the reduced sliding dynamics (q = " + std::to_string(c.lqr_q) +
                    ", r = " + std::to_string(c.lqr_r) + (wn.empty() ? "" : ", mode weights [" + wn + "]") + ")";
  }
  g.sliding_poles = eigenvalues(P11 - P12 * K);
  if (!want.empty()) {
    // the placed poles must be the requested ones
    std::vector<bool> used(want.size(), false);
    for (const auto &z : g.sliding_poles) {
      int best = -1;
      double bd = INFINITY;
      for (size_t i = 0; i < want.size(); ++i)
        if (!used[i] && std::abs(z - want[i]) < bd) { bd = std::abs(z - want[i]); best = static_cast<int>(i); }
      if (best < 0 || bd > 1e-6) throw std::runtime_error("pole placement inaccurate: the sliding dynamics are ill-conditioned");
      used[best] = true;
    }
  }
  Eigen::MatrixXd KI(m, n);
  KI.leftCols(q) = K;
  KI.rightCols(m).setIdentity();
  g.P = KI * Tr * scale.asDiagonal();
  g.PGamma = g.P * d.Gamma_tau;
  g.cond_PGamma = condition(g.PGamma);
  if (!(g.cond_PGamma < 1e12)) {
    std::ostringstream os;
    os << c.file << ": surface.method = \"" << c.surface_method << "\": P^T Gamma_tau is singular (condition number "
       << g.cond_PGamma << ")";
    throw ConfigError(os.str());
  }
  g.PGamma_inv = g.PGamma.inverse();

  // Disturbance bounds. zeta: the disturbance of the period the command is held over (P W r);
  // o: what the state the law computes from misses. Latched at k tau (latch 0) that is the
  // reconstruction error of period k-1 carried over period k, P Phi_tau (W - Ly H) r(k-1); one
  // period later (latch 1, SPEC.md 8.1) the predicted state x^(k+1) = Phi_tau x^(k) + Gamma_tau u(k)
  // misses that error carried over two periods and the disturbance of period k:
  // P Phi_tau^2 (W - Ly H) r(k-1) + P Phi_tau W r(k), two independent values of r.
  auto held = [&](const Eigen::MatrixXd &X) -> Eigen::MatrixXd {  // r held over the whole period:
    return c.rate_sample ? X : Eigen::MatrixXd(X.rowwise().sum()); // its N samples share one value
  };
  const Eigen::MatrixXd recon = g.P * d.Phi_tau * (mr.W - mr.Ly * mr.H), ahead = g.P * d.Phi_tau * mr.W;
  const Eigen::MatrixXd cz = held(g.P * mr.W);
  Eigen::MatrixXd co;
  if (c.latch == 0) {
    co = held(recon);
  } else {
    const Eigen::MatrixXd a = held(g.P * d.Phi_tau * d.Phi_tau * (mr.W - mr.Ly * mr.H)), b = held(ahead);
    co.resize(m, a.cols() + b.cols());
    co << a, b;
  }
  bounds(cz, c.r_min, c.r_max, g.zeta0, g.delta_zeta);
  bounds(co, c.r_min, c.r_max, g.o0, g.delta_o);

  const Eigen::MatrixXd PP = g.P * d.Phi_tau;
  g.F_x = -g.PGamma_inv * PP;
  g.f0 = -g.PGamma_inv * (g.zeta0 + g.o0);
  g.f0_first = -g.PGamma_inv * g.zeta0;
  if (c.latch == 0) {  // u(k) = F_x x^(k), x^(k) = Ly y_k + Lu u(k-1)
    g.F_y = g.F_x * mr.Ly;
    g.F_u = g.F_x * mr.Lu;
    g.F_ahead = Eigen::MatrixXd::Zero(m, m);
    g.f0_second = Eigen::VectorXd::Zero(m);
  } else {  // u(k+1) = F_x x^(k+1), x^(k+1) = Phi_tau (Ly y_k + Lu u(k-1)) + Gamma_tau u(k)
    g.F_y = g.F_x * d.Phi_tau * mr.Ly;
    g.F_u = g.F_x * d.Phi_tau * mr.Lu;
    g.F_ahead = g.F_x * d.Gamma_tau;
    // u(1) from x^(1) = Phi_tau x0 + Gamma_tau u(0): it misses the disturbance of period 0 only
    Eigen::VectorXd o_mid, o_half;
    bounds(held(ahead), c.r_min, c.r_max, o_mid, o_half);
    g.f0_second = -g.PGamma_inv * (g.zeta0 + o_mid);
  }
  g.S_y = g.P * mr.Ly;
  g.S_u = g.P * mr.Lu;

  // Eigenvalues in scaled coordinates (states by diag(omega, 1), inputs by the column norms of
  // the scaled Gamma_tau): Eigen's EigenSolver does not balance, and the unscaled matrices mix
  // entries of 1e8 and 1.
  const Eigen::VectorXd si = scale.cwiseInverse();
  g.open_loop_poles = eigenvalues(scale.asDiagonal() * d.Phi_tau * si.asDiagonal());
  g.equivalent_poles = eigenvalues(scale.asDiagonal() * (d.Phi_tau - d.Gamma_tau * g.PGamma_inv * PP) * si.asDiagonal());
  Eigen::VectorXd sa(n + m);
  sa.head(n) = scale;
  sa.tail(m) = safe_col_norms(Gs);
  Eigen::MatrixXd Acl(n + m, n + m);
  if (c.latch == 0) {  // [x(k-1); u(k-1)] -> [x(k); u(k)]
    Acl << d.Phi_tau, d.Gamma_tau, g.F_y * mr.C0, g.F_y * mr.D0 + g.F_u;
  } else {  // [x(k-1); u(k-1); u(k)] -> [x(k); u(k); u(k+1)]
    sa.conservativeResize(n + 2 * m);
    sa.tail(m) = safe_col_norms(Gs);
    Acl = Eigen::MatrixXd::Zero(n + 2 * m, n + 2 * m);
    Acl.topLeftCorner(n, n) = d.Phi_tau;
    Acl.block(0, n, n, m) = d.Gamma_tau;
    Acl.block(n, n + m, m, m).setIdentity();
    Acl.block(n + m, 0, m, n) = g.F_y * mr.C0;
    Acl.block(n + m, n, m, m) = g.F_y * mr.D0 + g.F_u;
    Acl.block(n + m, n + m, m, m) = g.F_ahead;
  }
  g.mrof_poles = eigenvalues(sa.asDiagonal() * Acl * sa.cwiseInverse().asDiagonal());
  return g;
}

}  // namespace beam
