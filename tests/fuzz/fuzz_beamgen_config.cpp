// Harness: beamgen's configuration loader (beam::load_config_text: the code load_config runs
// after reading the file), TOML parse, overrides and every check.
// Input: the TOML text; if it holds NUL bytes, the text before the first one is the
// configuration and each NUL-separated piece after it a --set override ("key=value").
// Any exception other than beam::ConfigError escapes and counts as a crash: beamgen reports
// only ConfigError as a bad configuration (exit status 1).
#include <string>
#include <string_view>
#include <vector>

#include "config.hpp"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  const std::string_view all(reinterpret_cast<const char *>(data), size);
  const size_t nul = all.find('\0');
  const std::string_view text = all.substr(0, nul);
  std::vector<std::string> sets;
  for (size_t pos = nul; pos != std::string_view::npos && pos < size;) {
    const size_t next = all.find('\0', pos + 1);
    sets.emplace_back(all.substr(pos + 1, next == std::string_view::npos ? std::string_view::npos : next - pos - 1));
    pos = next;
  }
  try {
    const beam::Config c = beam::load_config_text(text, "fuzz.toml", sets);
    FUZZ_CHECK(c.elements >= 1 && c.modes >= 1 && c.N >= 1 && !c.actuators.empty() && !c.sensors.empty());
    for (const auto *v : {&c.actuators, &c.sensors})
      for (const auto &pt : *v) FUZZ_CHECK(pt.first >= 0 && pt.first <= pt.last && pt.last < c.elements);
    FUZZ_CHECK(c.siso_actuator >= 0 && c.siso_actuator < static_cast<int>(c.actuators.size()));
    FUZZ_CHECK(c.siso_sensor >= 0 && c.siso_sensor < static_cast<int>(c.sensors.size()));
    fuzz_verdict = 1;
  } catch (const beam::ConfigError &e) {
    FUZZ_CHECK(e.what()[0] != '\0');
    fuzz_verdict = 0;
  }
  return 0;
}
