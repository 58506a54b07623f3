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
inline constexpr int kGainsFormatVersion = 2; // 2: latch_periods, F_ahead, f0_second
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
  std::string gains_sha256;          // the gain table's own hash (gains_hash)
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
// SHA-256 of the gain table as the controller re-computes it (controller/law/mrof_gains_load.h,
// mrof_gains_hash): the model hash, structure, dims, sampling, n*, rearm, the limit and every
// matrix and vector of the law, printed "%.17g" as for model_sha256.
std::string gains_hash(const Result &r);
nlohmann::json gains_json(const Result &r);
nlohmann::json model_json(const Result &r);
void print_summary(const Result &r, std::ostream &os);

// Writes model.json and gains.json into dir as a pair: both to private temporary names
// (O_EXCL | O_NOFOLLOW, 0600, fsync), renamed into place only when both are complete, the old
// gains.json put back if model.json cannot be renamed (RENAME_EXCHANGE), the directory fsynced.
// On any error the old pair is left as it was and no temporary remains; a link or FIFO planted
// in the directory is never opened. Throws std::runtime_error naming the file and the cause.
void write_outputs(const Result &r, const std::string &dir);

}  // namespace beam
