// Verification of a gain table against truth plants (SPEC.md section 8): the exact spectral
// radius of the sampled linear closed loop in the sliding phase (Sd = 0, no saturation).
#pragma once

#include <Eigen/Dense>
#include <ostream>
#include <string>
#include <vector>

#include "config.hpp"
#include "model.hpp"

namespace beam {

// A truth plant in modal coordinates: dx/dt = A x + B u, y = C x, x = [a; da/dt] over all of
// its modes (Rayleigh damping keeps the full-order model modal). `scale` = diag(omega, 1).
struct TruthPlant {
  std::string name;         // short key: "design", "full", "stiffness_x0.9", ...
  std::string what;         // one line for people
  Eigen::MatrixXd A, B, C;
  Eigen::VectorXd scale;
  int dof = 0;              // FE degrees of freedom (0 for the design model)
  int modes = 0;            // modes in the truth (all of the mesh unless capped)
  double delay_s = 0;       // command delay: u(k) takes effect at k tau + delay_s
};

struct VerifyCase {
  std::string name, what;
  int states = 0;           // size of the closed-loop matrix Z
  double delay_s = 0;
  double radius = 0;        // spectral radius of Z
  double decay_per_s = 0;   // -ln(radius) / tau: the slowest closed-loop decay rate [1/s]
};

struct Verification {
  double max_radius = 0;
  bool passed = false;
  int worst = -1;           // index into cases
  std::vector<VerifyCase> cases;
  double worst_radius() const { return worst >= 0 ? cases[worst].radius : 0; }
};

// Closed-loop matrix of a truth plant sampled with period tau and N samples per period, exact
// zero-order hold over the sub-intervals split at the command delay (0 <= delay < tau), under
// latch 0: u(k) = F_y y_k + F_u u(k-1), z(k) = [x((k-1) tau); u(k-2); u(k-1)] (SPEC.md section 8);
// latch 1: u(k+1) = F_y y_k + F_u u(k-1) + F_ahead u(k), z(k) = [x((k-1) tau); u(k-2); u(k-1); u(k)]
// (SPEC.md 8.1; the delay counts from the latch). Returned in scaled coordinates (x by `scale`, u by
// `u_scale`), which leave the eigenvalues alone.
Eigen::MatrixXd closed_loop_matrix(const TruthPlant &t, double tau, int N, int latch, const Eigen::MatrixXd &F_y,
                                   const Eigen::MatrixXd &F_u, const Eigen::MatrixXd &F_ahead,
                                   const Eigen::VectorXd &u_scale);
double spectral_radius(const Eigen::MatrixXd &Z);

// The truth plants of the configuration's [verify] section, the design model first.
std::vector<TruthPlant> truth_plants(const Config &c, const BeamModel &design_beam, const StateSpace &design_ss,
                                     std::ostream *progress = nullptr);

Verification verify(const Config &c, const std::vector<TruthPlant> &truths, const Eigen::MatrixXd &F_y,
                    const Eigen::MatrixXd &F_u, const Eigen::MatrixXd &F_ahead, const Eigen::VectorXd &u_scale);

// Modal truth plant of a beam model whose modes are all solved (omega2, T over all DOF).
TruthPlant modal_truth(const BeamModel &b, const Config &c, double alpha, double beta, int max_modes);

}  // namespace beam
