// Generator benchmark. For each element count it times, as medians over repeated runs:
//   model: assembly, eigensolve (dense or Spectra shift-invert) and reduction to `--modes` modes;
//   full:  the whole design pipeline with the configuration's retained modes (6 by default),
//          as beamgen runs it minus the verification: FE, eigensolve, reduction, multirate
//          matrices, surface design, bounds, hashes and the text of model.json (which holds
//          gains.json under "controller"); not the file write. Its peak resident memory
//          (peak_rss_mib) is measured in a fresh process (this program re-run with --peak-of).
//   verified: the same plus the verification against the truth plants of [verify] (SPEC.md
//          section 8), i.e. everything beamgen does before writing, for the counts up to
//          --verify-max elements (default 10, the shipped design): the truths hold up to
//          verify.max_modes modes of meshes up to verify.mesh_factor times finer, so their cost
//          grows with DOF x max_modes^2 (the Lanczos solves) plus cases x (2 max_modes)^3 (the
//          closed-loop eigenvalues), independent of how cheap the design pipeline is.
// Anchor: the dense eigensolver (all modes) on the same mesh, where the sparse one is used, up to
// 2,000 DOF. --machine prints one line of key=value pairs per figure (for tools/run_bench.sh).
#include <CLI/CLI.hpp>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <iostream>
#include <vector>

#include "config.hpp"
#include "output.hpp"

static double median_time(int repeats, const std::function<void()> &fn, double &lo, double &hi) {
  std::vector<double> t;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  lo = t.front();
  hi = t.back();
  return t[t.size() / 2];
}

// Runs the full pipeline once for `ne` elements (the --peak-of mode).
static void full_pipeline(const std::string &config, int ne) {
  const beam::Config cf = beam::load_config(config, {"beam.elements=" + std::to_string(ne)});
  const beam::Result r = beam::generate(cf);
  if (beam::model_json(r).dump(1).empty()) throw std::runtime_error("json");
}

// Peak resident memory [MiB] of the full pipeline at `ne` elements, in a fresh process (this
// program with --peak-of): the in-process runs would carry the heap of the earlier counts.
static double peak_rss_mib(const std::string &config, int ne) {
  const std::string n = std::to_string(ne);
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    execl("/proc/self/exe", "beamgen_bench", "--peak-of", n.c_str(), "-c", config.c_str(), static_cast<char *>(nullptr));
    _exit(127);
  }
  int st = 0;
  struct rusage ru {};
  if (wait4(pid, &st, 0, &ru) != pid || !WIFEXITED(st) || WEXITSTATUS(st) != 0) return -1;
  return ru.ru_maxrss / 1024.0;  // kilobytes on Linux
}

int main(int argc, char **argv) {
  CLI::App app{"beamgen_bench: median wall time of the generator per element count"};
  std::string config;
  std::vector<int> counts = {10, 1000, 10000};
  int repeats = 5, modes = 10, peak_of = 0, verify_max = 10;
  bool machine = false;
  app.add_option("-c,--config", config, "base configuration (default: the shipped beam.toml)");
  app.add_option("-e,--elements", counts, "element counts (multiples of 10: patch edges)")->expected(1, -1);
  app.add_option("-r,--repeats", repeats, "repetitions per figure (median reported)")->check(CLI::Range(1, 1000));
  app.add_option("-m,--modes", modes, "modes for the model-stage figure")->check(CLI::Range(1, 50));
  app.add_flag("--machine", machine, "one line of key=value pairs per figure instead of the table");
  app.add_option("--verify-max", verify_max, "time the verified pipeline up to this many elements")->check(CLI::Range(0, 1000000));
  app.add_option("--peak-of", peak_of, "run the full pipeline once for this many elements and exit "
                                       "(what the peak-memory figure measures)");
  CLI11_PARSE(app, argc, argv);
  // stage: model, dense-anchor or full
  auto line = [&](int ne, int ndof, const char *solver, const char *stage, int nmodes, double med, double lo,
                  double hi, double peak = -1) {
    std::printf("elements=%d dof=%d solver=%s stage=%s modes=%d repeats=%d median_s=%.9g min_s=%.9g max_s=%.9g", ne,
                ndof, solver, stage, nmodes, repeats, med, lo, hi);
    if (peak >= 0) std::printf(" peak_rss_mib=%.3f", peak);
    std::printf("\n");
    std::fflush(stdout);
  };
  if (config.empty()) config = beam::default_config_path(argv[0]);
  if (peak_of > 0) {
    try {
      full_pipeline(config, peak_of);
    } catch (const std::exception &e) {
      std::cerr << "beamgen_bench: " << e.what() << "\n";
      return 1;
    }
    return 0;
  }
  try {
    if (!machine)
      std::printf("%-9s %-6s %-7s %-24s %11s %11s %11s\n", "elements", "DOF", "solver", "stage", "median_s", "min_s",
                  "max_s");
    for (int ne : counts) {
      if (ne % 10 != 0) throw std::runtime_error("element counts must be multiples of 10");
      const beam::Config cm = beam::load_config(config, {"beam.elements=" + std::to_string(ne),
                                                         "model.modes=" + std::to_string(std::min(modes, 2 * ne - 1))});
      const beam::Config cf = beam::load_config(config, {"beam.elements=" + std::to_string(ne)});
      const int ndof = 2 * ne;
      const bool dense = ndof <= cm.dense_max_dof;
      double lo, hi;
      const double tm = median_time(repeats, [&] {
        beam::BeamModel m = beam::build_beam(cm);
        beam::solve_modes(m, dense ? ndof : std::max(cm.modes, 10), dense);
        const beam::StateSpace ss = beam::reduce(m, cm);
        if (ss.A.rows() != 2 * cm.modes) throw std::runtime_error("reduction");
      }, lo, hi);
      if (machine)
        line(ne, ndof, dense ? "dense" : "sparse", "model", cm.modes, tm, lo, hi);
      else
        std::printf("%-9d %-6d %-7s model, %2d modes          %11.6f %11.6f %11.6f\n", ne, ndof,
                    dense ? "dense" : "sparse", cm.modes, tm, lo, hi);
      if (!dense && ndof <= 2000) {  // anchor: the dense solver on the same mesh
        const double td = median_time(repeats, [&] {
          beam::BeamModel m = beam::build_beam(cm);
          beam::solve_modes(m, ndof, true);
        }, lo, hi);
        if (machine)
          line(ne, ndof, "dense", "dense-anchor", ndof, td, lo, hi);
        else
          std::printf("%-9d %-6d %-7s model, all modes (anchor)  %11.6f %11.6f %11.6f   dense/sparse = %.1f\n", ne,
                      ndof, "dense", td, lo, hi, td / tm);
      }
      const double tf = median_time(repeats, [&] {
        const beam::Result r = beam::generate(cf);
        if (beam::model_json(r).dump(1).empty()) throw std::runtime_error("json");
      }, lo, hi);
      const double peak = peak_rss_mib(config, ne);
      if (machine)
        line(ne, ndof, dense ? "dense" : "sparse", "full", cf.modes, tf, lo, hi, peak);
      else
        std::printf("%-9d %-6d %-7s full pipeline, %d modes   %11.6f %11.6f %11.6f   peak %.1f MiB\n", ne, ndof,
                    dense ? "dense" : "sparse", cf.modes, tf, lo, hi, peak);
      if (ne <= verify_max) {
        const double tv = median_time(repeats, [&] {
          beam::Result r = beam::generate(cf);
          beam::run_verification(r, false);
          if (beam::model_json(r).dump(1).empty()) throw std::runtime_error("json");
        }, lo, hi);
        if (machine)
          line(ne, ndof, dense ? "dense" : "sparse", "verified", cf.modes, tv, lo, hi);
        else
          std::printf("%-9d %-6d %-7s verified pipeline         %11.6f %11.6f %11.6f\n", ne, ndof,
                      dense ? "dense" : "sparse", tv, lo, hi);
      }
      std::fflush(stdout);
    }
    if (!machine) std::printf("(%d repetitions per figure, median reported; one process, one core)\n", repeats);
  } catch (const std::exception &e) {
    std::cerr << "beamgen_bench: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
