#include "verify.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <unsupported/Eigen/MatrixFunctions>

#include "mrof.hpp"

namespace beam {

namespace {

// Exact zero-order hold over dt in scaled states: (Phi, Gamma) with x(t+dt) = Phi x + Gamma u.
void zoh(const TruthPlant &t, double dt, Eigen::MatrixXd &Phi, Eigen::MatrixXd &Gam) {
  const int n = static_cast<int>(t.A.rows()), m = static_cast<int>(t.B.cols());
  const Eigen::VectorXd &s = t.scale;
  Eigen::MatrixXd Z = Eigen::MatrixXd::Zero(n + m, n + m);
  Z.topLeftCorner(n, n) = s.asDiagonal() * t.A * s.cwiseInverse().asDiagonal() * dt;
  Z.topRightCorner(n, m) = s.asDiagonal() * t.B * dt;
  const Eigen::MatrixXd X = Z.exp();
  Phi = X.topLeftCorner(n, n);   // scaled
  Gam = X.topRightCorner(n, m);  // scaled states per volt
}

// A truth plant of retained modes (every one beamgen builds: reduce()): x = [a; a'], A = [0 I; -W -C]
// with W, C diagonal, B = [0; Bq]. Its exact ZOH is then one 2x2 block per mode (the mode's
// coordinate and rate, rows i and r + i), each the exponential of that mode's (2 + m) x (2 + m)
// augmented matrix: the same numbers as the dense exponential to rounding, for O(r m^3) instead of
// O(n^3), and each period's propagation is O(n^2) instead of O(n^3) (the 80-DOF truth took most of
// the verification's time).
bool is_modal(const TruthPlant &t) {
  const Eigen::MatrixXd &A = t.A, &B = t.B;
  const int n = static_cast<int>(A.rows()), r = n / 2;
  if (n % 2 || A.cols() != n) return false;
  for (int a = 0; a < n; ++a)
    for (int b = 0; b < n; ++b) {
      const bool pair = (a % r == b % r);
      if (!pair && A(a, b) != 0) return false;
    }
  for (int i = 0; i < r; ++i)
    if (A(i, i) != 0 || A(i, r + i) != 1) return false;
  return B.topRows(r).isZero(0);
}

struct ModalZoh {
  int r = 0;
  std::vector<Eigen::Matrix2d> P;  // per mode, on the scaled (a_i, a'_i)
  Eigen::MatrixXd G;               // n x m, scaled states per volt
};

ModalZoh modal_zoh(const TruthPlant &t, double dt) {
  const int n = static_cast<int>(t.A.rows()), r = n / 2, m = static_cast<int>(t.B.cols());
  const Eigen::VectorXd &s = t.scale;
  ModalZoh z;
  z.r = r;
  z.P.resize(r);
  z.G = Eigen::MatrixXd::Zero(n, m);
  Eigen::MatrixXd Z(2 + m, 2 + m);
  for (int i = 0; i < r; ++i) {
    const int idx[2] = {i, r + i};
    Z.setZero();
    for (int a = 0; a < 2; ++a) {
      for (int b = 0; b < 2; ++b) Z(a, b) = s(idx[a]) * t.A(idx[a], idx[b]) / s(idx[b]) * dt;
      for (int k = 0; k < m; ++k) Z(a, 2 + k) = s(idx[a]) * t.B(idx[a], k) * dt;
    }
    const Eigen::MatrixXd X = Z.exp();
    z.P[i] = X.topLeftCorner(2, 2);
    z.G.row(i) = X.block(0, 2, 1, m);
    z.G.row(r + i) = X.block(1, 2, 1, m);
  }
  return z;
}

// Phi X for the modal Phi of z.
Eigen::MatrixXd apply(const ModalZoh &z, const Eigen::MatrixXd &X) {
  Eigen::MatrixXd Y(X.rows(), X.cols());
  for (int i = 0; i < z.r; ++i) {
    const Eigen::Matrix2d &P = z.P[i];
    Y.row(i) = P(0, 0) * X.row(i) + P(0, 1) * X.row(z.r + i);
    Y.row(z.r + i) = P(1, 0) * X.row(i) + P(1, 1) * X.row(z.r + i);
  }
  return Y;
}

std::string fmt(double v, int prec = 3) {
  std::ostringstream os;
  os << std::setprecision(prec) << v;
  return os.str();
}

}  // namespace

Eigen::MatrixXd closed_loop_matrix(const TruthPlant &t, double tau, int N, int latch, const Eigen::MatrixXd &F_y,
                                   const Eigen::MatrixXd &F_u, const Eigen::MatrixXd &F_ahead,
                                   const Eigen::VectorXd &u_scale) {
  const int n = static_cast<int>(t.A.rows()), m = static_cast<int>(t.B.cols()), p = static_cast<int>(t.C.rows());
  if (!(t.delay_s >= 0 && t.delay_s < tau)) throw std::runtime_error("command delay outside [0, tau)");
  const double dl = tau / N;
  Eigen::MatrixXd Phi, Gam;
  if (!is_modal(t)) zoh(t, dl, Phi, Gam);
  const Eigen::MatrixXd Cs = t.C * t.scale.cwiseInverse().asDiagonal();  // y from scaled states
  // x_j = X x0 + Uo u(k-2) + Un u(k-1), all in scaled states; y_j = Cs x_j.
  Eigen::MatrixXd X = Eigen::MatrixXd::Identity(n, n), Uo = Eigen::MatrixXd::Zero(n, m),
                  Un = Eigen::MatrixXd::Zero(n, m);
  Eigen::MatrixXd Yx(N * p, n), Yo(N * p, m), Yn(N * p, m);
  const double d = t.delay_s;
  const bool modal = is_modal(t);
  ModalZoh mz;
  if (modal) mz = modal_zoh(t, dl);
  for (int j = 0; j < N; ++j) {
    Yx.middleRows(j * p, p) = Cs * X;
    Yo.middleRows(j * p, p) = Cs * Uo;
    Yn.middleRows(j * p, p) = Cs * Un;
    const double t0 = j * dl, t1 = (j + 1) * dl;
    if (modal) {  // the same steps with the modal blocks
      if (d >= t1) {
        X = apply(mz, X); Uo = apply(mz, Uo) + mz.G; Un = apply(mz, Un);
      } else if (d <= t0) {
        X = apply(mz, X); Uo = apply(mz, Uo); Un = apply(mz, Un) + mz.G;
      } else {
        const ModalZoh z1 = modal_zoh(t, d - t0), z2 = modal_zoh(t, t1 - d);
        X = apply(z2, apply(z1, X));
        Uo = apply(z2, apply(z1, Uo) + z1.G);
        Un = apply(z2, apply(z1, Un)) + z2.G;
      }
      continue;
    }
    if (d >= t1) {  // the old command holds over the whole sub-interval
      X = Phi * X; Uo = Phi * Uo + Gam; Un = Phi * Un;
    } else if (d <= t0) {  // the new one
      X = Phi * X; Uo = Phi * Uo; Un = Phi * Un + Gam;
    } else {  // the switch falls inside: split exactly
      Eigen::MatrixXd P1, G1, P2, G2;
      zoh(t, d - t0, P1, G1);
      zoh(t, t1 - d, P2, G2);
      X = P2 * P1 * X;
      Uo = P2 * (P1 * Uo + G1);
      Un = P2 * P1 * Un + G2;
    }
  }
  const Eigen::MatrixXd Su = u_scale.asDiagonal(), Sui = u_scale.cwiseInverse().asDiagonal();
  if (latch == 1) {
    // z = [x; u(k-2); u(k-1); u(k)] -> [x(k tau); u(k-1); u(k); u(k+1)] (SPEC.md 8.1, with the
    // delay: u(k-2) before it in period k-1, u(k-1) after), u(k+1) = F_y y_k + F_u u(k-1) + F_ahead u(k)
    Eigen::MatrixXd Z = Eigen::MatrixXd::Zero(n + 3 * m, n + 3 * m);
    Z.block(0, 0, n, n) = X;
    Z.block(0, n, n, m) = Uo * Su;
    Z.block(0, n + m, n, m) = Un * Su;
    Z.block(n, n + m, m, m).setIdentity();
    Z.block(n + m, n + 2 * m, m, m).setIdentity();
    Z.block(n + 2 * m, 0, m, n) = Sui * F_y * Yx;
    Z.block(n + 2 * m, n, m, m) = Sui * F_y * Yo * Su;
    Z.block(n + 2 * m, n + m, m, m) = Sui * (F_y * Yn + F_u) * Su;
    Z.block(n + 2 * m, n + 2 * m, m, m) = Sui * F_ahead * Su;
    return Z;
  }
  if (latch != 0) throw std::runtime_error("closed_loop_matrix: latch must be 0 or 1");
  // z = [x; u(k-2); u(k-1)] -> [x(k tau); u(k-1); u(k)], u(k) = F_y y_k + F_u u(k-1), u in volts;
  // scaled u: u = Su * v.
  Eigen::MatrixXd Z = Eigen::MatrixXd::Zero(n + 2 * m, n + 2 * m);
  Z.block(0, 0, n, n) = X;
  Z.block(0, n, n, m) = Uo * Su;
  Z.block(0, n + m, n, m) = Un * Su;
  Z.block(n, n + m, m, m).setIdentity();
  Z.block(n + m, 0, m, n) = Sui * F_y * Yx;
  Z.block(n + m, n, m, m) = Sui * F_y * Yo * Su;
  Z.block(n + m, n + m, m, m) = Sui * (F_y * Yn + F_u) * Su;
  return Z;
}

// Diagonal balancing (Parlett and Reinsch, as LAPACK's gebal without permutations): D^-1 Z D
// with powers of two, so that rows and columns have comparable norms. Eigen's EigenSolver does
// not balance, and the closed-loop matrices mix entries many orders of magnitude apart (a fine
// mesh's fast modes beside gains of 1e6): unbalanced, their eigenvalues come out wrong.
static Eigen::MatrixXd balanced(Eigen::MatrixXd Z) {
  const int n = static_cast<int>(Z.rows());
  bool converged = false;
  for (int it = 0; it < 100 && !converged; ++it) {
    converged = true;
    for (int i = 0; i < n; ++i) {
      double c = 0, r = 0;
      for (int j = 0; j < n; ++j)
        if (j != i) {
          c += std::fabs(Z(j, i));
          r += std::fabs(Z(i, j));
        }
      if (c == 0 || r == 0) continue;
      double f = 1;
      const double s = c + r;
      while (c < r / 2) { c *= 2; r /= 2; f *= 2; }
      while (c >= r * 2) { c /= 2; r *= 2; f /= 2; }
      if ((c + r) < 0.95 * s) {
        converged = false;
        Z.row(i) /= f;
        Z.col(i) *= f;
      }
    }
  }
  return Z;
}

double spectral_radius(const Eigen::MatrixXd &Z) {
  Eigen::EigenSolver<Eigen::MatrixXd> es(balanced(Z), false);
  if (es.info() != Eigen::Success) throw std::runtime_error("eigensolver failed on the closed-loop matrix");
  return es.eigenvalues().cwiseAbs().maxCoeff();
}

TruthPlant modal_truth(const BeamModel &b, const Config &c, double alpha, double beta, int max_modes) {
  Config cc = c;
  cc.alpha = alpha;
  cc.beta = beta;
  const int r = std::min<int>(static_cast<int>(b.omega2.size()), max_modes);
  const StateSpace ss = reduce(b, cc, r);
  TruthPlant t;
  t.A = ss.A;
  t.B = ss.B;
  t.C = ss.C;
  t.scale = state_scaling(ss);
  t.dof = b.mesh.ndof();
  t.modes = r;
  return t;
}

std::vector<TruthPlant> truth_plants(const Config &c, const BeamModel &design_beam, const StateSpace &design_ss,
                                     std::ostream *progress) {
  std::vector<TruthPlant> out;
  TruthPlant d;
  d.name = "design";
  d.what = "design model (" + std::to_string(c.modes) + " modes)";
  d.A = design_ss.A;
  d.B = design_ss.B;
  d.C = design_ss.C;
  d.scale = state_scaling(design_ss);
  d.modes = c.modes;
  out.push_back(d);

  auto solved = [&](const Config &cc, double kscale) {
    BeamModel b = build_beam(cc);
    if (kscale != 1) b.K *= kscale;
    const int ndof = b.mesh.ndof();
    const bool dense = ndof <= cc.dense_max_dof;
    const int nev = dense ? ndof : std::min(ndof - 1, c.verify_max_modes);
    if (progress) *progress << "beamgen: verification: solving " << ndof << " DOF (" << (dense ? "dense" : "sparse") << ")" << std::endl;
    solve_modes(b, nev, dense);
    return b;
  };
  auto label = [&](const TruthPlant &t) {
    std::string s = "full order (" + std::to_string(t.dof) + " DOF";
    if (t.modes < t.dof) s += ", lowest " + std::to_string(t.modes) + " modes";
    return s + ")";
  };
  // The design mesh, full order: the design beam may hold only some modes; solve it again whole.
  const BeamModel full = design_beam.all_frequencies ? design_beam : solved(c, 1.0);
  TruthPlant f = modal_truth(full, c, c.alpha, c.beta, c.verify_max_modes);
  f.name = "full";
  f.what = label(f);
  out.push_back(f);
  for (double ks : c.verify_stiffness) {
    TruthPlant t = modal_truth(solved(c, ks), c, c.alpha, c.beta, c.verify_max_modes);
    t.name = "stiffness_x" + fmt(ks);
    t.what = label(t) + ", stiffness x" + fmt(ks);
    out.push_back(t);
  }
  if (c.verify_mesh_factor > 1) {
    Config fine = c;
    fine.elements = c.elements * c.verify_mesh_factor;
    for (auto *patches : {&fine.actuators, &fine.sensors})  // the same patches on the finer grid
      for (auto &pt : *patches) {
        pt.first *= c.verify_mesh_factor;
        pt.last = (pt.last + 1) * c.verify_mesh_factor - 1;
      }
    TruthPlant t = modal_truth(solved(fine, 1.0), fine, c.alpha, c.beta, c.verify_max_modes);
    t.name = "mesh_x" + std::to_string(c.verify_mesh_factor);
    t.what = label(t) + ", " + std::to_string(c.verify_mesh_factor) + "x finer mesh (" +
             std::to_string(fine.elements) + " elements)";
    out.push_back(t);
  }
  for (double bs : c.verify_beta) {
    TruthPlant t = modal_truth(full, c, c.alpha, c.beta * bs, c.verify_max_modes);
    t.name = "beta_x" + fmt(bs);
    t.what = label(t) + ", Rayleigh beta x" + fmt(bs) + " (" + fmt(c.beta * bs) + " s)";
    out.push_back(t);
  }
  // Declared command-delay range, on the full-order plant of the design mesh (0 is "full"):
  // delay_points across it, and just before every sample instant j Delta inside it. A command that
  // takes effect shortly before a sample changes that sample through the fast modes, which the
  // large F_y amplifies: the radius has a narrow peak there (measured on the default: 0.75 just
  // below Delta, 3.8 at 2 Delta - 0.1 us, 0.60 at 2 Delta itself), which a uniform grid misses.
  std::vector<double> delays;
  const int np = c.verify_delay_max > c.verify_delay_min ? std::max(2, c.verify_delay_points) : 1;
  for (int i = 0; i < np; ++i)
    delays.push_back(np == 1 ? c.verify_delay_min
                             : c.verify_delay_min + (c.verify_delay_max - c.verify_delay_min) * i / (np - 1));
  const double dl = c.tau / c.N;
  for (int j = 1; j < c.N && np > 1; ++j) {
    const double sj = j * dl;
    if (sj <= c.verify_delay_min || sj > c.verify_delay_max * (1 + 1e-12)) continue;
    for (double e : {1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0}) {
      const double dly = sj - dl * std::pow(10.0, -e);
      if (dly >= c.verify_delay_min) delays.push_back(dly);
    }
  }
  std::sort(delays.begin(), delays.end());
  delays.erase(std::unique(delays.begin(), delays.end()), delays.end());
  for (double dly : delays) {
    if (dly == 0) continue;
    TruthPlant t = f;
    t.delay_s = dly;
    t.name = "delay_" + fmt(dly * 1e6, 9) + "us";
    t.what = label(t) + ", command delay " + fmt(dly * 1e6, 9) + " us";
    out.push_back(t);
  }
  return out;
}

Verification verify(const Config &c, const std::vector<TruthPlant> &truths, const Eigen::MatrixXd &F_y,
                    const Eigen::MatrixXd &F_u, const Eigen::MatrixXd &F_ahead, const Eigen::VectorXd &u_scale) {
  Verification v;
  v.max_radius = c.verify_max_radius;
  for (const auto &t : truths) {
    VerifyCase k;
    k.name = t.name;
    k.what = t.what;
    k.delay_s = t.delay_s;
    const Eigen::MatrixXd Z = closed_loop_matrix(t, c.tau, c.N, c.latch, F_y, F_u, F_ahead, u_scale);
    k.states = static_cast<int>(Z.rows());
    k.radius = spectral_radius(Z);
    k.decay_per_s = k.radius > 0 ? -std::log(k.radius) / c.tau : INFINITY;
    v.cases.push_back(k);
    if (v.worst < 0 || k.radius > v.cases[v.worst].radius) v.worst = static_cast<int>(v.cases.size()) - 1;
  }
  v.passed = v.worst >= 0 && v.cases[v.worst].radius <= v.max_radius;
  return v;
}

}  // namespace beam
