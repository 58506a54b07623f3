// Writing model.json and gains.json, and the human summary.
#pragma once

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>

#include "config.hpp"
#include "model.hpp"
#include "mrof.hpp"
#include "verify.hpp"

namespace beam {

inline constexpr int kModelFormatVersion = 1;
inline constexpr int kGainsFormatVersion = 1;
inline constexpr const char *kGeneratorName = "beamgen";

struct Result {
  Config cfg;
  BeamModel beam;
  StateSpace ss;
  Discrete d;
  Multirate mr;
  Design des;
  int nu = 0;                        // observability index of (Phi, C)
  std::vector<std::string> warnings; // sampling warnings
  std::string config_sha256, model_sha256;
  Verification ver;                  // filled by run_verification (empty: not verified)
  bool verified = false;             // run_verification was called
  bool allow_unverified = false;     // written although the verification failed (not deployable)
};

// Runs the whole pipeline; throws ConfigError for bad configurations (nothing is written).
// Progress lines (stage and timing) go to `progress` when it is not null.
Result generate(const Config &cfg, std::ostream *progress = nullptr);

// Spectral radii of the table's sampled closed loop on the truth plants of [verify]; fills r.ver.
// Throws ConfigError naming the worst case and the knobs that matter when the worst radius is
// above verify.max_radius, unless allow_unverified (the table is then marked not deployable).
void run_verification(Result &r, bool allow_unverified, std::ostream *progress = nullptr);

std::string sha256_hex(const std::string &data);
nlohmann::json gains_json(const Result &r);
nlohmann::json model_json(const Result &r);
void print_summary(const Result &r, std::ostream &os);

// Writes model.json and gains.json into dir atomically (temporary name, then rename).
void write_outputs(const Result &r, const std::string &dir);

}  // namespace beam
