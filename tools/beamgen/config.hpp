// beamgen configuration: one human-edited TOML file, validated strictly.
// Every key is required (the shipped default file lists them all); unknown keys are refused.
#pragma once

#include <complex>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "fe.hpp"

namespace beam {

// A configuration error: the message names the file, the key and the value.
struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Patch {
  std::string name;
  double from_m = 0, to_m = 0;
  int first = 0, last = 0;  // 0-based element range [first, last]
};

struct Config {
  std::string file;          // path the configuration came from
  std::string canonical;     // canonical TOML text after overrides (hashed into the outputs)

  // beam
  double length = 0, width = 0, t_face = 0, t_core = 0, kappa = 0;
  int elements = 0;
  Material face, piezo, foam;
  ActuatorForm act_form = ActuatorForm::ShearResultant;
  double signal_gain = 0;
  std::vector<Patch> actuators, sensors;
  // damping
  double alpha = 0, beta = 0;
  // model
  int modes = 0;
  std::string eigensolver;   // auto | dense | sparse
  int dense_max_dof = 0, full_matrices_max_dof = 0;
  // sampling
  double tau = 0;
  int N = 0;
  double pathological_margin = 0, rank_tol = 0;
  // control
  bool siso = false;
  int siso_actuator = 0, siso_sensor = 0;   // indices into actuators / sensors
  double voltage_limit = 0;                 // [V]; +inf = no limit
  int n_star = 0;
  bool rearm = false;
  // the timing contract (SPEC.md 8.1): the command computed from the samples of period k-1 is
  // latched at (k + latch) tau: 0 = at k tau (Delta of slack), 1 = one period later (tau of slack)
  int latch = 0;
  // surface
  std::string surface_method;               // poles | lqr
  double damping_ratio = 0, frequency_scale = 0, lqr_q = 0, lqr_r = 0;
  std::vector<double> lqr_mode_weights;      // lqr: per retained mode factor on lqr_q (empty: all 1)
  std::vector<std::complex<double>> poles;  // explicit z-plane poles (one of each conjugate pair)
  // disturbance bounds
  double r_min = 0, r_max = 0;
  bool rate_sample = false;                 // true: r may change every Delta; false: held over tau
  // verification against truth plants (SPEC.md section 8)
  double verify_max_radius = 0;             // refuse a table whose worst spectral radius exceeds this
  std::vector<double> verify_stiffness;     // stiffness scales of the full-order truths
  int verify_mesh_factor = 0;               // finer mesh: elements x this (1 = none)
  std::vector<double> verify_beta;          // Rayleigh beta scales of the full-order truths
  double verify_delay_min = 0, verify_delay_max = 0;  // declared command delay range [s]
  int verify_delay_points = 0;              // delays checked across the range
  int verify_max_modes = 0;                 // modes of a truth at most (the lowest)

  double element_length() const { return length / elements; }
};

// Loads and validates; `overrides` are "dotted.key=value" strings applied before validation
// (value in TOML syntax; a bare word is taken as a string). Throws ConfigError.
Config load_config(const std::string &path, const std::vector<std::string> &overrides);
// The same from the text of a configuration; `path` names it in messages and in Config::file.
Config load_config_text(std::string_view text, const std::string &path,
                        const std::vector<std::string> &overrides);

// Location of the shipped default configuration (installed or in the source tree).
std::string default_config_path(const char *argv0);

}  // namespace beam
