// Multirate output sampling and the MROF-DSMC design (SPEC.md sections 4-5).
#pragma once

#include <Eigen/Dense>
#include <complex>
#include <string>
#include <vector>

#include "config.hpp"
#include "model.hpp"

namespace beam {

struct Discrete {
  double tau = 0, delta = 0;
  int N = 0;
  Eigen::MatrixXd Phi, Gamma, GammaE;               // Delta-rate
  Eigen::MatrixXd Phi_tau, Gamma_tau, GammaE_tau;   // tau-rate
};

// Zero-order-hold discretisation with one matrix exponential of [[A B E]; 0] * Delta,
// computed in states scaled by diag(omega, 1) and inputs scaled to unit column norm.
// `scale` holds the diagonal state scaling (size n).
Discrete discretise(const StateSpace &ss, double tau, int N);
Eigen::VectorXd state_scaling(const StateSpace &ss);

// Observability index nu of (Phi, C): least j with rank O_j = rank O_{j+1}; -1 when rank < n.
int observability_index(const Eigen::MatrixXd &Phi, const Eigen::MatrixXd &C,
                        const Eigen::VectorXd &scale, double rank_tol, int max_j);

struct Multirate {
  Eigen::MatrixXd C0, D0, Czeta;    // (N p) x n, (N p) x m, (N p) x n
  Eigen::MatrixXd C0pinv;           // n x (N p), SVD left pseudo-inverse
  Eigen::MatrixXd Ly, Lu, Lzeta;    // n x (N p), n x m, n x n
  Eigen::MatrixXd W, H;             // Delta-rate disturbance maps (n x N, (N p) x N)
  double cond_C0 = 0;
};
Multirate multirate(const Discrete &d, const Eigen::MatrixXd &C, const Eigen::VectorXd &scale);

struct Design {
  Eigen::MatrixXd P;                // m x n: S = P x (P^T of SPEC.md)
  Eigen::MatrixXd PGamma, PGamma_inv;
  double cond_PGamma = 0;
  std::vector<std::complex<double>> sliding_poles;      // n - m
  std::vector<std::complex<double>> equivalent_poles;   // eig(Phi_tau - Gamma_tau PGinv P Phi_tau)
  std::vector<std::complex<double>> mrof_poles;         // eig of the [x(k-1); u(k-1) (; u(k))] closed loop
  std::vector<std::complex<double>> open_loop_poles;    // eig(Phi_tau)
  std::string method_note;
  // bounds
  Eigen::VectorXd zeta0, o0, delta_zeta, delta_o;
  // precomputed control law (latch 0): u(k) = F_y y_k + F_u u(k-1) + f0 + PGamma_inv Sd(k+1);
  // latch 1: u(k+1) = F_y y_k + F_u u(k-1) + F_ahead u(k) + f0 + PGamma_inv Sd(k+2) (F_ahead = 0 for
  // latch 0). F_x = -PGamma_inv P Phi_tau: u(0) = F_x x0 + f0_first + PGamma_inv Sd(1); latch 1 also
  // u(1) = F_x (Phi_tau x0 + Gamma_tau u(0)) + f0_second + PGamma_inv Sd(2) (f0_second = 0 for latch 0)
  Eigen::MatrixXd F_y, F_u, F_ahead, F_x;
  Eigen::VectorXd f0, f0_first, f0_second;
  Eigen::MatrixXd S_y, S_u;         // S(k) = S_y y_k + S_u u(k-1)
};

// Sliding surface, bounds and gains. Throws std::runtime_error with a clear message when
// P^T Gamma_tau is singular or the requested poles cannot be placed.
Design design(const Config &c, const StateSpace &ss, const Discrete &d, const Multirate &mr,
              const Eigen::VectorXd &scale);

// Solves the DARE X = A^T X A - A^T X B (R + B^T X B)^{-1} B^T X A + Q by the structure-
// preserving doubling algorithm; returns X. Throws if it does not converge.
Eigen::MatrixXd dare(const Eigen::MatrixXd &A, const Eigen::MatrixXd &B, const Eigen::MatrixXd &Q,
                     const Eigen::MatrixXd &R);

// Gain K with eig(A - B K) = poles (real-block form, conjugates implied), by the Sylvester
// method with the best-conditioned of several seeded trials.
Eigen::MatrixXd place(const Eigen::MatrixXd &A, const Eigen::MatrixXd &B,
                      const std::vector<std::complex<double>> &poles);

std::vector<std::complex<double>> eigenvalues(const Eigen::MatrixXd &A);

}  // namespace beam
