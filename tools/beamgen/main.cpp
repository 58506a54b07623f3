// beamgen: finite-element model of the smart sandwich beam, modal state space, multirate
// discretisation and MROF-DSMC gain tables. See README.md ("beamgen").
#include <CLI/CLI.hpp>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "config.hpp"
#include "output.hpp"
#include "smartbeam_version.h"

int main(int argc, char **argv) {
  CLI::App app{
      "beamgen: builds the FE model of the smart sandwich beam, reduces it to modal state space,\n"
      "discretises it for multirate output sampling and computes the MROF-DSMC gain table.\n"
      "Writes DIR/model.json (model, matrices, and the gains under \"controller\") and\n"
      "DIR/gains.json (what the controller loads). Exit status: 0 done, 1 bad configuration\n"
      "(nothing written), 2 bad command line, 3 numerical or I/O failure (nothing written: the\n"
      "two files are replaced together or not at all)."};
  std::string config, out, write_config;
  std::vector<std::string> sets;
  bool quiet = false, progress = false, print_default = false, allow_unverified = false;
  app.add_option("-c,--config", config, "configuration file (TOML); default: the shipped beam.toml")
      ->check(CLI::ExistingFile);
  app.add_option("-o,--out", out, "output directory (created if missing)");
  app.add_option("-s,--set", sets,
                 "override one configuration value, e.g. --set control.structure=siso "
                 "--set control.voltage_limit_v=inf (repeatable)");
  app.add_flag("-q,--quiet", quiet, "do not print the summary");
  app.add_flag("-p,--progress", progress, "print stage progress to stderr");
  app.add_flag("--allow-unverified", allow_unverified,
               "write the table even when its verification against the truth plants of [verify] fails "
               "(for comparison, e.g. the paper's design; marked not deployable)");
  app.add_option("--write-config", write_config,
                 "also write the configuration as generated (the file with every --set applied, in canonical "
                 "TOML without comments; its config_sha256 is the table's) to FILE: a ready configuration");
  app.add_flag("--print-default-config", print_default, "print the path of the default configuration and exit");
  app.set_version_flag("--version", std::string("beamgen (smartbeam) ") + SMARTBEAM_VERSION + "\n" +
                                         SMARTBEAM_VERSION_COMMIT_LINE,
                       "print the version (smartbeam's, with the git commit) and exit");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError &e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  // Over the file-size limit (RLIMIT_FSIZE) a write fails with EFBIG and the old outputs stay,
  // rather than the process dying of SIGXFSZ mid-write.
  std::signal(SIGXFSZ, SIG_IGN);
  if (config.empty()) config = beam::default_config_path(argv[0]);
  if (print_default) {
    std::cout << config << "\n";
    return 0;
  }
  if (out.empty()) {
    std::cerr << "beamgen: --out DIR is required (see --help)\n";
    return 2;
  }
  beam::Result r;
  std::string canonical;
  try {
    const beam::Config cfg = beam::load_config(config, sets);
    canonical = cfg.canonical;
    r = beam::generate(cfg, progress ? &std::cerr : nullptr);
    beam::run_verification(r, allow_unverified, progress ? &std::cerr : nullptr);
  } catch (const beam::ConfigError &e) {
    std::cerr << "beamgen: error: " << e.what() << "\nbeamgen: nothing written\n";
    return 1;
  } catch (const std::exception &e) {
    std::cerr << "beamgen: error: " << config << ": " << e.what() << "\nbeamgen: nothing written\n";
    return 3;
  }
  try {
    beam::write_outputs(r, out);
  } catch (const std::exception &e) {
    std::cerr << "beamgen: error: " << e.what() << "\n";
    return 3;
  }
  if (!write_config.empty()) {
    std::ofstream f(write_config, std::ios::binary | std::ios::trunc);
    f << "# beamgen configuration written by --write-config (every --set applied; config_sha256 " << r.config_sha256
      << ")\n" << canonical;
    f.close();
    if (!f) {
      std::cerr << "beamgen: error: " << write_config << ": cannot write the configuration\n";
      return 3;
    }
  }
  if (!quiet) {
    beam::print_summary(r, std::cout);
    std::cout << "  wrote " << (std::filesystem::path(out) / "model.json").string() << " and "
              << (std::filesystem::path(out) / "gains.json").string() << "\n";
  }
  return 0;
}
