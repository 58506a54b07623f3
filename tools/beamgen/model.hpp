// Whole-beam model: mesh, sections, patches, modal reduction to continuous state space
// (SPEC.md sections 1-3).
#pragma once

#include <Eigen/Dense>
#include <Eigen/SparseCore>
#include <string>
#include <vector>

#include "config.hpp"
#include "fe.hpp"

namespace beam {

struct BeamModel {
  Mesh mesh;
  std::vector<std::string> section_names;   // "foam", "piezo"
  std::vector<Section> sections;
  std::vector<Element> elements;            // one per section (uniform element length)
  Eigen::SparseMatrix<double> M, K;         // ndof x ndof
  Eigen::MatrixXd g;                        // ndof x n_act: actuator load per volt
  Eigen::MatrixXd bs;                       // n_sens x ndof: sensor rows (act on velocities)
  Eigen::VectorXd f;                        // ndof: unit tip force on w of the last node

  // Modal data
  Eigen::VectorXd omega2;                   // computed eigenvalues omega^2, ascending
  bool all_frequencies = false;             // true when omega2 holds every mode of the mesh
  Eigen::MatrixXd T;                        // ndof x r, mass-normalised, tip w >= 0
};

struct StateSpace {
  // x = [a; da/dt] (2r), continuous: dx/dt = A x + B u + E r, y = C x.
  Eigen::MatrixXd A, B, C, E;
  Eigen::VectorXd omega;                    // retained natural frequencies [rad/s]
  Eigen::VectorXd zeta;                     // modal damping ratios from Rayleigh damping
  std::vector<int> act_idx, sens_idx;       // which patches form the inputs and outputs
};

// Builds M, K, g, b, f from the configuration (no eigensolve).
BeamModel build_beam(const Config &c);

// Eigen-decomposition: dense (all modes) or Spectra shift-invert (nev lowest modes).
// nev is the number of modes to compute (>= retained modes).
void solve_modes(BeamModel &m, int nev, bool dense);

// Reduction to the retained modes (or to `modes` modes when > 0), inputs/outputs selected by
// the configuration.
StateSpace reduce(const BeamModel &m, const Config &c, int modes = 0);

// Natural frequencies of a homogeneous or layered cantilever mesh (for tests and tools).
Eigen::VectorXd cantilever_frequencies_hz(const Section &s, double length, int ne, int nmodes);

}  // namespace beam
