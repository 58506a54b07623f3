// Shared helpers for the generator tests (cmocka from C++).
#pragma once

#include <cstdarg>
#include <cstddef>
#include <csetjmp>
#include <cstdint>
extern "C" {
#include <cmocka.h>
}
#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "config.hpp"

// Relative difference in the max norm, reference-scaled.
inline double rel_err(const Eigen::MatrixXd &a, const Eigen::MatrixXd &ref) {
  const double s = ref.cwiseAbs().maxCoeff();
  return (a - ref).cwiseAbs().maxCoeff() / (s > 0 ? s : 1.0);
}

#define ASSERT_LE(x, y, what)                                                              \
  do {                                                                                     \
    const double _x = (x), _y = (y);                                                       \
    if (!(_x <= _y)) fail_msg("%s: %.6g > %.6g", what, _x, _y);                            \
  } while (0)

// The fixture of the unit tests: the paper's design (tools/config/beam-paper.toml: the shipped beam
// with 3 modes, tau = 1 ms, N = 10, pole placement), on which the numbers below were derived. The
// shipped default design is checked as a whole by beamgen.verify and the process tests.
inline beam::Config default_config(const std::vector<std::string> &sets = {}) {
  return beam::load_config(SMARTBEAM_FIXTURE_CONFIG, sets);
}
