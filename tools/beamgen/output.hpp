// Writing model.json and gains.json, and the human summary.
#pragma once

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>

#include "config.hpp"
#include "model.hpp"
#include "mrof.hpp"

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
};

// Runs the whole pipeline; throws ConfigError for bad configurations (nothing is written).
// Progress lines (stage and timing) go to `progress` when it is not null.
Result generate(const Config &cfg, std::ostream *progress = nullptr);

std::string sha256_hex(const std::string &data);
nlohmann::json gains_json(const Result &r);
nlohmann::json model_json(const Result &r);
void print_summary(const Result &r, std::ostream &os);

// Writes model.json and gains.json into dir atomically (temporary name, then rename).
void write_outputs(const Result &r, const std::string &dir);

}  // namespace beam
