/*
 * beamloop - the closed loop in one process (cloop.h): beamgen's model.json and gains.json in, one
 * or more runs of the law (or open loop, or the full-state bang-bang reference) on the simulated
 * beam, a JSON summary on stdout and the arrays in a raw file (--arrays) or CSV files (--csv).
 * What the study (smartbeam.study) and the report's bound (smartbeam.bound) run; the commands are
 * those of beamctl + beamsim in lockstep on the same table, bit for bit (tests/cloop).
 *
 * Exit status: 0 done; 1 refused (a file, a table that does not fit the model, an unverified table
 * without --allow-unverified, bad values); 2 bad command line; 3 the simulation failed or an output
 * could not be written.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include "cloop.h"
#include "mrof_gains_load.h"
#include "sb_cli.h"
#include "smartbeam_version.h"

enum { EXIT_OK_ = 0, EXIT_REFUSED = 1, EXIT_USAGE = 2, EXIT_RUNTIME = 3 };
#define MAX_RUNS 16

typedef struct run_spec {
  char name[32];
  cloop_law_t law;
  int bb_modes;
} run_spec_t;

typedef struct opts {
  const char *model_file, *gains_file, *arrays_file, *csv_dir;
  double duration_s, limit_v, bb_volts;
  bool limit_given, allow_unverified, quiet, dist_duration_given;
  cloop_config_t cfg;
  run_spec_t runs[MAX_RUNS];
  int nruns;
} opts_t;

static void usage(FILE *f) {
  fprintf(f,
          "Usage: beamloop --model-file MODEL.json [--gains GAINS.json] [--run NAME=LAW ...] [options]\n"
          "Runs the closed loop in one process: the MROF-DSMC law (controller/law) and the simulated\n"
          "beam (plant/sim) stepped as beamctl and beamsim step them in lockstep (the same commands, bit\n"
          "for bit), open loop, or the full-state bang-bang reference. Prints a JSON summary on stdout.\n\n"
          "Runs (repeatable; default one run named mrof):\n"
          "      --run NAME=LAW        LAW: mrof (the gain table's law), open (0 V), bangbangK (each\n"
          "                            actuator at +-U against the sign of its rate on the lowest K\n"
          "                            retained modes, from the true state, every Delta; bangbang = K 1)\n"
          "  -f, --model-file FILE     model.json written by beamgen; required\n"
          "  -g, --gains FILE          gains.json (default: gains.json beside the model); mrof runs only\n"
          "      --allow-unverified    run a table whose verification failed (for comparison)\n"
          "      --model reduced|full  what the plant integrates (default full)\n"
          "      --integrator zoh|cvode  exact zero-order hold or CVODE (default zoh)\n"
          "      --duration S          simulated time [s], rounded up to whole periods (default 1)\n"
          "      --limit V|inf         the plant's clamp and the law's limit (it may only lower the\n"
          "                            table's), as beamsim --limit and beamctl --limit (default: the table's)\n"
          "      --bang-volts V        the bang-bang reference's U [V] (default: the limit)\n\n"
          "Disturbance and data acquisition (as beamsim's options of the same names):\n"
          "      --disturbance pulse|step|impulse|sine|noise|none   (default pulse: 10 N for 60 ms)\n"
          "      --dist-amplitude N, --dist-start S, --dist-duration S, --dist-frequency HZ,\n"
          "      --dist-bandwidth HZ, --seed N, --sensor-noise V, --adc-bits B, --adc-range V\n\n"
          "Outputs:\n"
          "      --arrays FILE         the arrays named in the summary's \"arrays\" (raw little-endian\n"
          "                            float64, in that order: per run tip_w, tip_v, force, y, u, and for\n"
          "                            mrof cmd_period, cmd_answers, cmd, cmd_demand, cmd_flags)\n"
          "      --csv DIR             DIR/NAME.csv per run (t_s, tip_w_m, tip_v_m_s, force_n, y.., u..)\n"
          "                            and DIR/NAME_cmd.csv for mrof (period, answers, flags, u.., demanded..)\n"
          "  -q, --quiet               no progress on stderr\n"
          "  -h, --help                this text\n"
          "      --version             the version (smartbeam's, with the git commit)\n\n"
          "Exit status: 0 done, 1 refused (files, values, an unverified table), 2 bad command line,\n"
          "3 the simulation failed or an output could not be written.\n");
}

/* NAME=LAW into a run spec; 0, or -1 (message printed). */
static int parse_run(const char *arg, run_spec_t *r) {
  const char *eq = strchr(arg, '=');
  const char *law = eq ? eq + 1 : arg;
  const size_t nlen = eq ? (size_t)(eq - arg) : strlen(arg);
  if (nlen == 0 || nlen >= sizeof r->name) {
    fprintf(stderr, "beamloop: --run %s: expected NAME=LAW with a name of 1 to %zu characters\n", arg,
            sizeof r->name - 1);
    return -1;
  }
  for (size_t i = 0; i < nlen; ++i)
    if (!(arg[i] == '_' || arg[i] == '-' || (arg[i] >= '0' && arg[i] <= '9') || (arg[i] >= 'a' && arg[i] <= 'z') ||
          (arg[i] >= 'A' && arg[i] <= 'Z'))) {
      fprintf(stderr, "beamloop: --run %s: the name may hold letters, digits, '_' and '-' only\n", arg);
      return -1;
    }
  memcpy(r->name, arg, nlen);
  r->name[nlen] = 0;
  r->bb_modes = 1;
  if (!strcmp(law, "mrof")) r->law = CLOOP_MROF;
  else if (!strcmp(law, "open")) r->law = CLOOP_OPEN;
  else if (!strncmp(law, "bangbang", 8)) {
    r->law = CLOOP_BANGBANG;
    long k = 1;
    if (law[8] && (sb_parse_long(law + 8, &k) != 0 || k < 1 || k > PLANT_MAX_MODES)) {
      fprintf(stderr, "beamloop: --run %s: bangbangK needs K = 1 .. %d\n", arg, PLANT_MAX_MODES);
      return -1;
    }
    r->bb_modes = (int)k;
  } else {
    fprintf(stderr, "beamloop: --run %s: LAW is mrof, open or bangbangK\n", arg);
    return -1;
  }
  return 0;
}

static int parse_options(int argc, char **argv, opts_t *o) {
  memset(o, 0, sizeof *o);
  cloop_config_default(&o->cfg);
  o->duration_s = 1.0;
  o->limit_v = INFINITY;
  o->bb_volts = NAN;
  enum { O_RUN = 256, O_ALLOW, O_MODEL, O_INTEG, O_DUR, O_LIMIT, O_BBV, O_DIST, O_DAMP, O_DSTART, O_DDUR, O_DFREQ,
         O_DBW, O_SEED, O_NOISE, O_BITS, O_RANGE, O_ARRAYS, O_CSV, O_VERSION };
  static const struct option lo[] = {
      {"run", required_argument, 0, O_RUN}, {"model-file", required_argument, 0, 'f'},
      {"gains", required_argument, 0, 'g'}, {"allow-unverified", no_argument, 0, O_ALLOW},
      {"model", required_argument, 0, O_MODEL}, {"integrator", required_argument, 0, O_INTEG},
      {"duration", required_argument, 0, O_DUR}, {"limit", required_argument, 0, O_LIMIT},
      {"bang-volts", required_argument, 0, O_BBV}, {"disturbance", required_argument, 0, O_DIST},
      {"dist-amplitude", required_argument, 0, O_DAMP}, {"dist-start", required_argument, 0, O_DSTART},
      {"dist-duration", required_argument, 0, O_DDUR}, {"dist-frequency", required_argument, 0, O_DFREQ},
      {"dist-bandwidth", required_argument, 0, O_DBW}, {"seed", required_argument, 0, O_SEED},
      {"sensor-noise", required_argument, 0, O_NOISE}, {"adc-bits", required_argument, 0, O_BITS},
      {"adc-range", required_argument, 0, O_RANGE}, {"arrays", required_argument, 0, O_ARRAYS},
      {"csv", required_argument, 0, O_CSV}, {"quiet", no_argument, 0, 'q'}, {"help", no_argument, 0, 'h'},
      {"version", no_argument, 0, O_VERSION}, {0, 0, 0, 0}};
  /* the options that take a number, and where it goes */
  struct { int id; double *dst; } nums[] = {
      {O_DUR, &o->duration_s}, {O_LIMIT, &o->limit_v}, {O_BBV, &o->bb_volts},
      {O_DAMP, &o->cfg.dist.amplitude_n}, {O_DSTART, &o->cfg.dist.start_s}, {O_DDUR, &o->cfg.dist.duration_s},
      {O_DFREQ, &o->cfg.dist.frequency_hz}, {O_DBW, &o->cfg.dist.bandwidth_hz}, {O_NOISE, &o->cfg.daq.noise_v},
      {O_RANGE, &o->cfg.daq.adc_range_v}};
  int c, idx = 0;
  while ((c = getopt_long(argc, argv, "f:g:qh", lo, &idx)) != -1) {
    bool done = false;
    for (size_t i = 0; i < sizeof nums / sizeof nums[0]; ++i)
      if (nums[i].id == c) {
        if (sb_parse_double(optarg, nums[i].dst) != 0) {
          fprintf(stderr, "beamloop: --%s %s: not a number\n", lo[idx].name, optarg);
          return EXIT_USAGE;
        }
        done = true;
      }
    if (done) {
      if (c == O_LIMIT) o->limit_given = true;
      if (c == O_DDUR) o->dist_duration_given = true;
      continue;
    }
    long l;
    switch (c) {
      case 'f': o->model_file = optarg; break;
      case 'g': o->gains_file = optarg; break;
      case O_ALLOW: o->allow_unverified = true; break;
      case O_ARRAYS: o->arrays_file = optarg; break;
      case O_CSV: o->csv_dir = optarg; break;
      case 'q': o->quiet = true; break;
      case O_RUN:
        if (o->nruns == MAX_RUNS) {
          fprintf(stderr, "beamloop: at most %d --run\n", MAX_RUNS);
          return EXIT_USAGE;
        }
        if (parse_run(optarg, &o->runs[o->nruns]) != 0) return EXIT_USAGE;
        for (int i = 0; i < o->nruns; ++i)
          if (!strcmp(o->runs[i].name, o->runs[o->nruns].name)) {
            fprintf(stderr, "beamloop: --run %s: the name is given twice\n", optarg);
            return EXIT_USAGE;
          }
        o->nruns++;
        break;
      case O_MODEL:
      case O_INTEG:
      case O_DIST: {
        static const char *const kinds[] = {"reduced", "full"}, *const integs[] = {"cvode", "zoh"},
                                 *const dists[] = {"none", "pulse", "step", "impulse", "sine", "noise"};
        /* the words in the order of their enums (plant_kind_t, plant_integrator_t, plant_dist_kind_t) */
        const char *const *words = c == O_MODEL ? kinds : c == O_INTEG ? integs : dists;
        const int n = c == O_MODEL ? 2 : c == O_INTEG ? 2 : 6;
        int k = -1;
        for (int i = 0; i < n; ++i)
          if (!strcmp(optarg, words[i])) k = i;
        if (k < 0) {
          fprintf(stderr, "beamloop: --%s %s: expected one of", lo[idx].name, optarg);
          for (int i = 0; i < n; ++i) fprintf(stderr, " %s", words[i]);
          fputc('\n', stderr);
          return EXIT_USAGE;
        }
        if (c == O_MODEL) o->cfg.sim.kind = (plant_kind_t)k;
        else if (c == O_INTEG) o->cfg.sim.integrator = (plant_integrator_t)k;
        else o->cfg.dist.kind = (plant_dist_kind_t)k;
        break;
      }
      case O_SEED: {
        char *end = NULL;
        errno = 0;
        const unsigned long long seed = optarg[0] == '-' ? 0 : strtoull(optarg, &end, 10);
        if (!end || end == optarg || *end || errno) {
          fprintf(stderr, "beamloop: --seed %s: expected a non-negative integer\n", optarg);
          return EXIT_USAGE;
        }
        o->cfg.dist.seed = o->cfg.daq.seed = seed;
        break;
      }
      case O_BITS:
        if (sb_parse_long(optarg, &l) != 0 || l < 0 || l > PLANT_ADC_MAX_BITS) {
          fprintf(stderr, "beamloop: --adc-bits %s: expected 0 .. %d\n", optarg, PLANT_ADC_MAX_BITS);
          return EXIT_USAGE;
        }
        o->cfg.daq.adc_bits = (int)l;
        break;
      case 'h': usage(stdout); exit(EXIT_OK_);
      case O_VERSION: printf("beamloop (smartbeam) %s\n%s\n", SMARTBEAM_VERSION, SMARTBEAM_VERSION_COMMIT_LINE); exit(0);
      default: fprintf(stderr, "beamloop: see --help\n"); return EXIT_USAGE;
    }
  }
  if (optind < argc || !o->model_file) {
    if (optind < argc) fprintf(stderr, "beamloop: unexpected argument \"%s\" (see --help)\n", argv[optind]);
    else fprintf(stderr, "beamloop: --model-file MODEL.json is required (see --help)\n");
    return EXIT_USAGE;
  }
  if (o->nruns == 0) (void)parse_run("mrof=mrof", &o->runs[o->nruns++]);
  /* beamsim's rule: a pulse lasts the paper's 60 ms unless told, anything else for ever */
  if (!o->dist_duration_given)
    o->cfg.dist.duration_s = o->cfg.dist.kind == PLANT_DIST_PULSE ? PLANT_DIST_DEFAULT_PULSE_S : INFINITY;
  return 0;
}

/* The values that need no file; 0 or EXIT_REFUSED (said). */
static int check_values(const opts_t *o) {
  if (!(o->duration_s > 0 && o->duration_s <= 1e4)) {
    fprintf(stderr, "beamloop: --duration %g: expected 0 < S <= 1e4\n", o->duration_s);
    return EXIT_REFUSED;
  }
  if (!(o->limit_v > 0)) {
    fprintf(stderr, "beamloop: --limit %g: expected > 0 V, or inf\n", o->limit_v);
    return EXIT_REFUSED;
  }
  if (!isnan(o->bb_volts) && !(o->bb_volts > 0 && isfinite(o->bb_volts))) {
    fprintf(stderr, "beamloop: --bang-volts %g: expected a finite U > 0\n", o->bb_volts);
    return EXIT_REFUSED;
  }
  return 0;
}

static bool needs_gains(const opts_t *o) {
  for (int i = 0; i < o->nruns; ++i)
    if (o->runs[i].law == CLOOP_MROF) return true;
  return false;
}

/* The gain table beside the model unless given; refused when unverified without the option. */
static int load_gains(const opts_t *o, mrof_gains_t *g, char *path, size_t pathlen) {
  char err[1024];
  if (o->gains_file) snprintf(path, pathlen, "%s", o->gains_file);
  else {
    const char *slash = strrchr(o->model_file, '/');
    snprintf(path, pathlen, "%.*sgains.json", slash ? (int)(slash - o->model_file + 1) : 0, o->model_file);
  }
  if (mrof_gains_load_file(path, NULL, g, err, sizeof err) != 0) {
    fprintf(stderr, "beamloop: refusing to start: %s\n", err);
    return EXIT_REFUSED;
  }
  const mrof_verification_t *v = &g->verification;
  const bool ok = v->present && v->verified && v->passed && v->deployable;
  if (!ok && !o->allow_unverified) {
    fprintf(stderr, "beamloop: refusing to start: %s: its verification %s (worst case \"%s\", radius %.4g): not "
                    "deployable; --allow-unverified runs it for comparison\n", path,
            !v->present || !v->verified ? "never ran" : "failed", v->worst_case, v->worst_radius);
    return EXIT_REFUSED;
  }
  return 0;
}

/* ---- output ---- */

/* A JSON string (quotes, backslashes and control characters escaped). */
static void json_str(FILE *f, const char *s) {
  fputc('"', f);
  for (; *s; ++s) {
    const unsigned char ch = (unsigned char)*s;
    if (ch == '"' || ch == '\\') fprintf(f, "\\%c", ch);
    else if (ch < 0x20) fprintf(f, "\\u%04x", ch);
    else fputc(ch, f);
  }
  fputc('"', f);
}

static void json_num(FILE *f, double v) {
  if (isfinite(v)) fprintf(f, "%.17g", v);
  else fprintf(f, "null");
}

typedef struct arrays {
  FILE *f;
  bool first;
  long offset; /* in doubles */
} arrays_t;

/* One array into the raw file (as float64) and its entry into the summary's list. */
static int put_array(arrays_t *A, FILE *js, const char *run, const char *name, const void *data, size_t rows,
                     size_t cols, char kind) {
  fprintf(js, "%s\n    {\"name\": \"%s.%s\", \"offset\": %ld, \"shape\": [%zu, %zu]}", A->first ? "" : ",", run, name,
          A->offset, rows, cols);
  A->first = false;
  const size_t n = rows * cols;
  A->offset += (long)n;
  if (!A->f) return 0;
  for (size_t i = 0; i < n; ++i) {
    double v = kind == 'd' ? ((const double *)data)[i]
               : kind == 'l' ? (double)((const int64_t *)data)[i] : (double)((const unsigned *)data)[i];
    if (fwrite(&v, sizeof v, 1, A->f) != 1) return -1;
  }
  return 0;
}

static int put_arrays(arrays_t *A, FILE *js, const char *run, const cloop_result_t *r) {
  const size_t S = (size_t)r->samples, C = (size_t)r->ncmd;
  int rc = put_array(A, js, run, "tip_w", r->tip_w, S, 1, 'd') | put_array(A, js, run, "tip_v", r->tip_v, S, 1, 'd') |
           put_array(A, js, run, "force", r->force, S, 1, 'd') |
           put_array(A, js, run, "y", r->y, S, (size_t)r->p, 'd') | put_array(A, js, run, "u", r->u, S, (size_t)r->m, 'd');
  if (r->law == CLOOP_MROF)
    rc |= put_array(A, js, run, "cmd_period", r->cmd_period, C, 1, 'l') |
          put_array(A, js, run, "cmd_answers", r->cmd_answers, C, 1, 'l') |
          put_array(A, js, run, "cmd", r->cmd, C, (size_t)r->m, 'd') |
          put_array(A, js, run, "cmd_demand", r->cmd_demand, C, (size_t)r->m, 'd') |
          put_array(A, js, run, "cmd_flags", r->cmd_flags, C, 1, 'u');
  return rc;
}

static int write_csv(const char *dir, const char *run, const cloop_result_t *r) {
  char path[4096];
  snprintf(path, sizeof path, "%s/%s.csv", dir, run);
  FILE *f = fopen(path, "w");
  if (!f) return -1;
  fprintf(f, "t_s,tip_w_m,tip_v_m_s,force_n");
  for (int i = 0; i < r->p; ++i) fprintf(f, ",y%d", i);
  for (int i = 0; i < r->m; ++i) fprintf(f, ",u%d", i);
  fputc('\n', f);
  for (int64_t i = 0; i < r->samples; ++i) {
    fprintf(f, "%.9f,%.17g,%.17g,%.17g", (double)i * r->delta_s, r->tip_w[i], r->tip_v[i], r->force[i]);
    for (int q = 0; q < r->p; ++q) fprintf(f, ",%.17g", r->y[(size_t)i * (size_t)r->p + (size_t)q]);
    for (int q = 0; q < r->m; ++q) fprintf(f, ",%.17g", r->u[(size_t)i * (size_t)r->m + (size_t)q]);
    fputc('\n', f);
  }
  int bad = ferror(f);
  if (fclose(f) != 0 || bad) return -1;
  if (r->law != CLOOP_MROF) return 0;
  snprintf(path, sizeof path, "%s/%s_cmd.csv", dir, run);
  if (!(f = fopen(path, "w"))) return -1;
  fprintf(f, "period,answers,flags");
  for (int i = 0; i < r->m; ++i) fprintf(f, ",u%d", i);
  for (int i = 0; i < r->m; ++i) fprintf(f, ",demanded%d", i);
  fputc('\n', f);
  for (int64_t c = 0; c < r->ncmd; ++c) {
    fprintf(f, "%lld,%lld,%u", (long long)r->cmd_period[c], (long long)r->cmd_answers[c], r->cmd_flags[c]);
    for (int q = 0; q < r->m; ++q) fprintf(f, ",%.17g", r->cmd[(size_t)c * (size_t)r->m + (size_t)q]);
    for (int q = 0; q < r->m; ++q) fprintf(f, ",%.17g", r->cmd_demand[(size_t)c * (size_t)r->m + (size_t)q]);
    fputc('\n', f);
  }
  bad = ferror(f);
  return fclose(f) != 0 || bad ? -1 : 0;
}

static void run_summary(FILE *js, const run_spec_t *s, const cloop_result_t *r, double cpu_s, bool first) {
  fprintf(js, "%s\n    \"%s\": {\"law\": \"%s\", \"bb_modes\": %d, \"periods\": %lld, \"samples\": %lld, "
              "\"plant_limit_v\": ", first ? "" : ",", s->name, cloop_law_name(r->law),
          r->law == CLOOP_BANGBANG ? s->bb_modes : 0, (long long)r->periods, (long long)r->samples);
  json_num(js, r->plant_limit_v);
  fprintf(js, ", \"law_limit_v\": ");
  json_num(js, r->law == CLOOP_MROF ? r->law_limit_v : NAN);
  fprintf(js, ", \"bang_volts\": ");
  json_num(js, r->law == CLOOP_BANGBANG ? r->bb_volts : NAN);
  fprintf(js, ", \"latch_periods\": %d, \"commands\": %lld, \"saturated_commands\": %lld, \"rejected_commands\": %lld, "
              "\"plant_clamped\": %lld, \"switches\": %lld, \"peak_demand_v\": ",
          r->latch, (long long)r->ncmd, (long long)r->saturated, (long long)r->rejected, (long long)r->plant_clamped,
          (long long)r->switches);
  json_num(js, r->law == CLOOP_MROF ? r->peak_demand_v : NAN);
  fprintf(js, ", \"cpu_s\": %.6f}", cpu_s);
}

static double cpu_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char **argv) {
  static opts_t o;
  int rc = parse_options(argc, argv, &o);
  if (rc) return rc;
  if ((rc = check_values(&o)) != 0) return rc;
  char err[1024], gpath[4096] = "";
  const double t_load = cpu_now();
  plant_model_t *md = NULL;
  if (plant_model_load_file(o.model_file, NULL, &md, err, sizeof err) != 0) {
    fprintf(stderr, "beamloop: refusing to start: %s\n", err);
    return EXIT_REFUSED;
  }
  static mrof_gains_t g;
  const bool with_gains = needs_gains(&o);
  if (with_gains && (rc = load_gains(&o, &g, gpath, sizeof gpath)) != 0) {
    plant_model_free(md);
    return rc;
  }
  o.cfg.periods = cloop_periods_for(o.duration_s, md->tau_s);
  if (o.limit_given) {
    o.cfg.plant_limit_v = o.limit_v;
    o.cfg.law_limit_v = o.limit_v;
    if (with_gains && isfinite(o.limit_v) && o.limit_v > g.voltage_limit_v) {
      fprintf(stderr, "beamloop: refusing to start: --limit %g V is above the table's limit %g V (beamctl refuses it "
                      "too)\n", o.limit_v, g.voltage_limit_v);
      plant_model_free(md);
      return EXIT_REFUSED;
    }
  }
  o.cfg.bb_volts = o.bb_volts;
  const double load_s = cpu_now() - t_load;
  if (o.csv_dir && mkdir(o.csv_dir, 0755) != 0 && errno != EEXIST) {
    fprintf(stderr, "beamloop: %s: %s\n", o.csv_dir, strerror(errno));
    plant_model_free(md);
    return EXIT_RUNTIME;
  }
  arrays_t A = {.first = true};
  if (o.arrays_file && !(A.f = fopen(o.arrays_file, "wb"))) {
    fprintf(stderr, "beamloop: %s: %s\n", o.arrays_file, strerror(errno));
    plant_model_free(md);
    return EXIT_RUNTIME;
  }
  /* the summary is built in memory and printed whole at the end (nothing half-written on failure) */
  char *runs_txt = NULL, *arr_txt = NULL;
  size_t runs_len = 0, arr_len = 0;
  FILE *jr = open_memstream(&runs_txt, &runs_len), *ja = open_memstream(&arr_txt, &arr_len);
  if (!jr || !ja) {
    fprintf(stderr, "beamloop: out of memory\n");
    return EXIT_RUNTIME;
  }
  for (int i = 0; i < o.nruns && rc == 0; ++i) {
    const run_spec_t *s = &o.runs[i];
    cloop_config_t cfg = o.cfg;
    cfg.law = s->law;
    cfg.bb_modes = s->bb_modes;
    cloop_result_t r;
    const double t0 = cpu_now();
    if (cloop_run(md, s->law == CLOOP_MROF ? &g : NULL, &cfg, &r, err, sizeof err) != 0) {
      fprintf(stderr, "beamloop: run %s (%s): %s\n", s->name, cloop_law_name(s->law), err);
      rc = strstr(err, "simulation failed") ? EXIT_RUNTIME : EXIT_REFUSED;
    } else {
      const double cpu = cpu_now() - t0;
      run_summary(jr, s, &r, cpu, i == 0);
      if (put_arrays(&A, ja, s->name, &r) != 0) {
        fprintf(stderr, "beamloop: %s: %s\n", o.arrays_file, strerror(errno));
        rc = EXIT_RUNTIME;
      }
      if (rc == 0 && o.csv_dir && write_csv(o.csv_dir, s->name, &r) != 0) {
        fprintf(stderr, "beamloop: %s: writing run %s failed: %s\n", o.csv_dir, s->name, strerror(errno));
        rc = EXIT_RUNTIME;
      }
      if (!o.quiet)
        fprintf(stderr, "beamloop: %s (%s): %lld periods in %.4f s CPU\n", s->name, cloop_law_name(s->law),
                (long long)r.periods, cpu);
    }
    cloop_result_free(&r);
  }
  fclose(jr);
  fclose(ja);
  if (A.f && fclose(A.f) != 0 && rc == 0) {
    fprintf(stderr, "beamloop: %s: %s\n", o.arrays_file, strerror(errno));
    rc = EXIT_RUNTIME;
  }
  if (rc == 0) {
    const plant_dist_config_t *d = &o.cfg.dist;
    printf("{\n  \"format\": \"smartbeam-loop\", \"version\": 1, \"generator\": \"beamloop %s\",\n", SMARTBEAM_VERSION);
    printf("  \"model\": ");
    json_str(stdout, o.model_file);
    printf(", \"model_sha256\": \"%s\", \"gains\": ", md->model_sha256);
    if (with_gains) {
      json_str(stdout, gpath);
      printf(", \"gains_sha256\": \"%s\",\n", g.gains_sha256);
    } else {
      printf("null, \"gains_sha256\": null,\n");
    }
    printf("  \"plant\": \"%s\", \"integrator\": \"%s\", \"tau_s\": %.17g, \"delta_s\": %.17g, \"N\": %d, \"m\": %d, "
           "\"p\": %d, \"periods\": %lld,\n", plant_kind_name(o.cfg.sim.kind), plant_integrator_name(o.cfg.sim.integrator),
           md->tau_s, md->delta_s, md->N, md->m, md->p, (long long)o.cfg.periods);
    printf("  \"disturbance\": {\"kind\": \"%s\", \"amplitude_n\": ", plant_dist_kind_name(d->kind));
    json_num(stdout, d->amplitude_n);
    printf(", \"start_s\": ");
    json_num(stdout, d->start_s);
    printf(", \"duration_s\": ");
    json_num(stdout, d->duration_s);
    printf(", \"frequency_hz\": ");
    json_num(stdout, d->frequency_hz);
    printf(", \"bandwidth_hz\": ");
    json_num(stdout, d->bandwidth_hz);
    printf(", \"seed\": %llu},\n  \"load_cpu_s\": %.6f,\n", (unsigned long long)d->seed, load_s);
    printf("  \"runs\": {%s\n  },\n  \"arrays_file\": ", runs_txt);
    if (o.arrays_file) json_str(stdout, o.arrays_file);
    else printf("null");
    printf(",\n  \"arrays\": [%s\n  ]\n}\n", arr_txt);
    if (fflush(stdout) != 0) rc = EXIT_RUNTIME;
  }
  free(runs_txt);
  free(arr_txt);
  plant_model_free(md);
  return rc;
}
