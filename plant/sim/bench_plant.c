/*
 * bench_plant - simulated seconds per wall second of the plant, default scenario (the paper's
 * 10 N, 60 ms tip pulse), open loop, for the reduced and the full model with CVODE and with the
 * exact ZOH, side by side; medians over repeated runs. Also two closed-loop patterns: CVODE
 * re-initialised at every period boundary at 0 V (the cost of the restart alone), and a new
 * command every period, +-200 V square waves of varying amplitude (full-scale jumps at every
 * boundary: a worst case for CVODE, whose steps after a restart grow with the jump relative to
 * the state; a controller's commands move less, see the lockstep rows of tools/run_bench.sh).
 *
 * usage: bench_plant [--rows LIST] [--machine] MODEL.json [REPEATS (default 5)] [DURATION_S (default 1)]
 *   --rows LIST  comma-separated subset of the rows, by key: reduced-cvode, reduced-zoh, full-cvode,
 *                full-zoh, reduced-cvode-reinit, full-cvode-reinit, reduced-cvode-volts,
 *                full-cvode-volts, reduced-zoh-volts, full-zoh-volts (default all)
 *   --machine    one line of key=value pairs per row instead of the table (tools/run_bench.sh)
 * Not a test: the figures depend on the machine. Build in Release for representative numbers.
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "plant_dist.h"
#include "plant_model.h"
#include "plant_sim.h"

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

typedef struct result {
  bool ok;
  double wall_median, wall_min, wall_max;
  long steps, reinits;
  double tip_peak;
} result_t;

/* What changes at each period boundary: nothing (open loop), a forced CVodeReInit at 0 V, or a
 * new command (what a saturating law does: +-200 V square waves of varying amplitude). */
typedef enum { PAT_OPEN = 0, PAT_REINIT = 1, PAT_VOLTS = 2 } pattern_t;

/* The command of period k of PAT_VOLTS (m <= PLANT_MAX_M volts). */
static void volts(int64_t k, double tau, int m, double *u) {
  const double sq = sin(2 * M_PI * 110.0 * (double)k * tau + 0.3) > 0 ? 1.0 : -1.0;
  for (int i = 0; i < m; ++i) {
    double v = 200.0 * sq * (i % 2 ? -1.0 : 1.0);
    if (k > 40) v *= (i % 2 ? 0.2 * sin((double)k) : 0.3 * cos((double)k));
    u[i] = v;
  }
}

static result_t bench(const plant_model_t *md, plant_kind_t kind, plant_integrator_t integ, pattern_t pattern,
                      int repeats, int64_t total, const plant_dist_t *dist) {
  result_t res = {0};
  plant_sim_config_t cfg;
  plant_sim_config_default(&cfg);
  cfg.kind = kind;
  cfg.integrator = integ;
  char err[512];
  plant_sim_t *s = plant_sim_create(md, &cfg, err, sizeof err);
  if (!s) {
    fprintf(stderr, "bench_plant: %s %s: %s\n", plant_kind_name(kind), plant_integrator_name(integ), err);
    return res;
  }
  double *walls = calloc((size_t)repeats, sizeof(double));
  double y[PLANT_MAX_P], u[PLANT_MAX_M] = {0};
  plant_sim_stats_t st0, st1;
  for (int rep = 0; rep < repeats && walls; ++rep) {
    plant_sim_reset(s, NULL, 0);
    plant_sim_get_stats(s, &st0);
    double peak = 0;
    const double t0 = now_s();
    for (int64_t j = 0; j < total; ++j) {
      if (pattern == PAT_REINIT && j % md->N == 0) plant_sim_mark_discontinuity(s);
      if (pattern == PAT_VOLTS && j % md->N == 0) volts(j / md->N, md->tau_s, md->m, u);
      if (plant_sim_step(s, pattern == PAT_VOLTS ? u : NULL, plant_dist_force(dist, j), y)) {
        fprintf(stderr, "bench_plant: %s\n", plant_sim_error(s));
        goto done;
      }
      double w;
      plant_sim_tip(s, &w, NULL);
      peak = fmax(peak, fabs(w));
    }
    walls[rep] = now_s() - t0;
    plant_sim_get_stats(s, &st1);
    res.steps = st1.steps - st0.steps;
    res.reinits = st1.reinits - st0.reinits;
    res.tip_peak = peak;
  }
  if (walls) {
    qsort(walls, (size_t)repeats, sizeof(double), cmp);
    res.wall_median = repeats % 2 ? walls[repeats / 2] : 0.5 * (walls[repeats / 2 - 1] + walls[repeats / 2]);
    res.wall_min = walls[0];
    res.wall_max = walls[repeats - 1];
    res.ok = true;
  }
done:
  free(walls);
  plant_sim_destroy(s);
  return res;
}

static void usage(FILE *f) {
  fprintf(f, "usage: bench_plant [--rows LIST] [--machine] MODEL.json [REPEATS (default 5)] [DURATION_S (default 1)]\n"
             "  --rows LIST  comma-separated subset of: reduced-cvode, reduced-zoh, full-cvode, full-zoh,\n"
             "               reduced-cvode-reinit, full-cvode-reinit, reduced-cvode-volts, full-cvode-volts,\n"
             "               reduced-zoh-volts, full-zoh-volts (default all)\n"
             "  --machine    one line of key=value pairs per row instead of the table\n");
}

/* The comma-separated words of a list, one per call: the next word from *p (its length in
 * *len, *p moved past it), or NULL at the end of the list (a trailing comma ends it too). */
static const char *next_word(const char **p, size_t *len) {
  if (!*p || !**p) return NULL;
  const char *w = *p, *e = strchr(w, ',');
  *len = e ? (size_t)(e - w) : strlen(w);
  *p = e ? e + 1 : NULL;
  return w;
}

static bool word_is(const char *w, size_t len, const char *key) { return strlen(key) == len && !strncmp(w, key, len); }

/* Whether KEY is one of the words of LIST (NULL: every key). */
static bool listed(const char *list, const char *key) {
  if (!list) return true;
  size_t len;
  for (const char *p = list, *w; (w = next_word(&p, &len));)
    if (word_is(w, len, key)) return true;
  return false;
}

int main(int argc, char **argv) {
  const char *rows_list = NULL, *pos[3] = {NULL, NULL, NULL};
  bool machine = false;
  int npos = 0;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
      usage(stdout);
      return 0;
    } else if (!strcmp(argv[i], "--machine")) {
      machine = true;
    } else if (!strcmp(argv[i], "--rows")) {
      if (++i == argc) {
        usage(stderr);
        return 2;
      }
      rows_list = argv[i];
    } else if (npos < 3) {
      pos[npos++] = argv[i];
    } else {
      usage(stderr);
      return 2;
    }
  }
  if (npos < 1) {
    usage(stderr);
    return 2;
  }
  const int repeats = npos > 1 ? atoi(pos[1]) : 5;
  const double duration = npos > 2 ? atof(pos[2]) : 1.0;
  if (repeats < 1 || repeats > 1000 || !(duration > 0 && duration <= 1000)) {
    fprintf(stderr, "bench_plant: REPEATS 1..1000, DURATION_S in (0, 1000]\n");
    return 2;
  }
  const struct {
    plant_kind_t kind;
    plant_integrator_t integ;
    pattern_t pattern;
    const char *label, *key;
  } rows[] = {{PLANT_REDUCED, PLANT_CVODE, PAT_OPEN, "cvode", "reduced-cvode"},
              {PLANT_REDUCED, PLANT_ZOH, PAT_OPEN, "zoh", "reduced-zoh"},
              {PLANT_FULL, PLANT_CVODE, PAT_OPEN, "cvode", "full-cvode"},
              {PLANT_FULL, PLANT_ZOH, PAT_OPEN, "zoh", "full-zoh"},
              {PLANT_REDUCED, PLANT_CVODE, PAT_REINIT, "cvode, re-init/period", "reduced-cvode-reinit"},
              {PLANT_FULL, PLANT_CVODE, PAT_REINIT, "cvode, re-init/period", "full-cvode-reinit"},
              {PLANT_REDUCED, PLANT_CVODE, PAT_VOLTS, "cvode, volts/period", "reduced-cvode-volts"},
              {PLANT_FULL, PLANT_CVODE, PAT_VOLTS, "cvode, volts/period", "full-cvode-volts"},
              {PLANT_REDUCED, PLANT_ZOH, PAT_VOLTS, "zoh, volts/period", "reduced-zoh-volts"},
              {PLANT_FULL, PLANT_ZOH, PAT_VOLTS, "zoh, volts/period", "full-zoh-volts"}};
  const size_t nrows = sizeof rows / sizeof rows[0];
  size_t len;
  for (const char *p = rows_list, *w; (w = next_word(&p, &len));) {
    bool known = false;
    for (size_t i = 0; i < nrows; ++i) known |= word_is(w, len, rows[i].key);
    if (!known) {
      fprintf(stderr, "bench_plant: --rows: unknown row \"%.*s\"\n", (int)len, w);
      usage(stderr);
      return 2;
    }
  }
  char err[1024];
  plant_model_t *md;
  if (plant_model_load_file(pos[0], NULL, &md, err, sizeof err)) {
    fprintf(stderr, "bench_plant: %s\n", err);
    return 1;
  }
  plant_dist_config_t dc;
  plant_dist_config_default(&dc);
  plant_dist_t dist;
  if (plant_dist_init(&dist, &dc, md->delta_s, err, sizeof err)) {
    fprintf(stderr, "bench_plant: %s\n", err);
    return 1;
  }
  const int64_t periods = (int64_t)ceil(duration / md->tau_s - 1e-9), total = periods * md->N;
  const double sim_s = (double)periods * md->tau_s;
  if (!machine) {
    printf("bench_plant: %s (model_sha256 %.12s...), %d retained modes, %d DOF\n", md->name, md->model_sha256, md->r,
           md->ndof);
    printf("  default scenario: tip pulse %g N for %g s, open loop (0 V); %.3f s simulated = %lld sub-intervals of %g s;\n"
           "  CVODE rtol %g atol %g, steps <= Delta/%d, full model in %s form; median (min..max) of %d runs\n\n",
           dc.amplitude_n, dc.duration_s, sim_s, (long long)total, md->delta_s, PLANT_DEFAULT_RTOL, PLANT_DEFAULT_ATOL,
           PLANT_DEFAULT_HMAX_DIV, md->full_modes ? "modal (full.modes)" : "nodal (no full.modes)", repeats);
    printf("  %-8s %-22s %16s %22s %12s %10s %9s\n", "model", "integrator", "sim s / wall s", "wall [s] (min..max)",
           "us / Delta", "steps", "re-inits");
  }
  pattern_t said = PAT_OPEN;
  for (size_t i = 0; i < nrows; ++i) {
    if (!listed(rows_list, rows[i].key)) continue;
    if (rows[i].pattern != said && !machine) {
      printf(rows[i].pattern == PAT_REINIT
                 ? "  closed-loop pattern (a new command, hence CVodeReInit, at every period boundary; 0 V):\n"
                 : "  worst-case pattern (a new command every period: +-200 V square waves, full-scale jumps):\n");
      said = rows[i].pattern;
    }
    const bool avail = rows[i].kind == PLANT_REDUCED || (md->full_written && (rows[i].integ == PLANT_CVODE || md->full_zoh));
    const result_t r = avail ? bench(md, rows[i].kind, rows[i].integ, rows[i].pattern, repeats, total, &dist)
                             : (result_t){0};
    if (machine) {
      if (r.ok)
        printf("row=%s ok=1 repeats=%d sim_s=%.6g wall_median_s=%.6g wall_min_s=%.6g wall_max_s=%.6g "
               "sim_per_wall=%.6g steps=%ld reinits=%ld\n",
               rows[i].key, repeats, sim_s, r.wall_median, r.wall_min, r.wall_max, sim_s / r.wall_median, r.steps,
               r.reinits);
      else
        printf("row=%s ok=0 reason=%s\n", rows[i].key, avail ? "failed" : "not-in-model.json");
      fflush(stdout);
      continue;
    }
    if (!avail) {
      printf("  %-8s %-22s %16s\n", plant_kind_name(rows[i].kind), rows[i].label, "not in model.json");
      continue;
    }
    if (!r.ok) {
      printf("  %-8s %-22s %16s\n", plant_kind_name(rows[i].kind), rows[i].label, "failed");
      continue;
    }
    char span[64];
    snprintf(span, sizeof span, "%.4f (%.4f..%.4f)", r.wall_median, r.wall_min, r.wall_max);
    printf("  %-8s %-22s %16.2f %22s %12.3f %10ld %9ld\n", plant_kind_name(rows[i].kind), rows[i].label,
           sim_s / r.wall_median, span, 1e6 * r.wall_median / (double)total, r.steps, r.reinits);
  }
  if (!machine) printf("\n  sim s / wall s above 1 can run --clock realtime (with margin for the bus and the OS).\n");
  plant_model_free(md);
  return 0;
}
