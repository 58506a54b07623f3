// Generator benchmark: wall time of the whole pipeline (assembly, eigensolve, reduction,
// discretisation, design, JSON serialisation) for several element counts. Prints medians.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <sstream>
#include <vector>

#include "config.hpp"
#include "output.hpp"

int main(int argc, char **argv) {
  CLI::App app{"beamgen_bench: median wall time of the generator pipeline per element count"};
  std::string config;
  std::vector<int> counts = {10, 1000, 10000};
  int repeats = 5, modes = 10;
  app.add_option("-c,--config", config, "base configuration (default: the shipped beam.toml)");
  app.add_option("-e,--elements", counts, "element counts to time")->expected(1, -1);
  app.add_option("-r,--repeats", repeats, "repetitions per count (median reported)")->check(CLI::Range(1, 1000));
  app.add_option("-m,--modes", modes, "retained modes for counts above 10")->check(CLI::Range(1, 50));
  CLI11_PARSE(app, argc, argv);
  if (config.empty()) config = beam::default_config_path(argv[0]);

  std::printf("%-10s %-7s %-7s %-8s %12s %12s %12s\n", "elements", "DOF", "modes", "solver",
              "median_s", "min_s", "max_s");
  for (int ne : counts) {
    if (ne % 10 != 0 && ne != 10) {
      std::cerr << "beamgen_bench: element counts must be multiples of 10 (patch edges)\n";
      return 2;
    }
    const int r = ne == 10 ? 3 : modes;
    std::vector<std::string> sets = {"beam.elements=" + std::to_string(ne), "model.modes=" + std::to_string(r)};
    const beam::Config cfg = beam::load_config(config, sets);
    std::vector<double> t;
    std::string solver;
    for (int i = 0; i < repeats; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      const beam::Result res = beam::generate(cfg);
      const std::string s = beam::model_json(res).dump(1);
      t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      solver = res.beam.all_frequencies ? "dense" : "sparse";
      if (s.empty()) return 3;
    }
    std::sort(t.begin(), t.end());
    std::printf("%-10d %-7d %-7d %-8s %12.6f %12.6f %12.6f\n", ne, 2 * ne, r, solver.c_str(),
                t[t.size() / 2], t.front(), t.back());
    std::fflush(stdout);
  }
  std::printf("(%d repetitions each, median reported)\n", repeats);
  return 0;
}
