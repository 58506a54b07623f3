/* cloop.c - the closed loop in one process (cloop.h). */
#include "cloop.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "mrof_law.h"

static int fail(char *err, size_t errlen, const char *fmt, ...) {
  if (err && errlen) {
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
  }
  return -1;
}

void cloop_config_default(cloop_config_t *cfg) {
  memset(cfg, 0, sizeof *cfg);
  plant_sim_config_default(&cfg->sim);
  cfg->sim.kind = PLANT_FULL;
  cfg->sim.integrator = PLANT_ZOH;
  plant_dist_config_default(&cfg->dist);
  cfg->dist.seed = 1;
  cfg->daq = (plant_daq_config_t){.noise_v = 0, .adc_bits = 0, .adc_range_v = PLANT_ADC_DEFAULT_RANGE_V, .seed = 1};
  cfg->plant_limit_v = NAN;
  cfg->law_limit_v = INFINITY;
  cfg->law = CLOOP_MROF;
  cfg->bb_modes = 1;
  cfg->bb_volts = NAN;
  cfg->periods = cloop_periods_for(1.0, 0.00296);
}

int64_t cloop_periods_for(double duration_s, double tau_s) {
  const int64_t k = (int64_t)ceil(duration_s / tau_s - 1e-9);
  return k < 1 ? 1 : k;
}

const char *cloop_law_name(cloop_law_t law) {
  switch (law) {
    case CLOOP_OPEN: return "open";
    case CLOOP_MROF: return "mrof";
    case CLOOP_BANGBANG: return "bangbang";
  }
  return "?";
}

void cloop_result_free(cloop_result_t *res) {
  if (!res) return;
  free(res->tip_w);
  free(res->tip_v);
  free(res->force);
  free(res->y);
  free(res->u);
  free(res->cmd_period);
  free(res->cmd_answers);
  free(res->cmd);
  free(res->cmd_demand);
  free(res->cmd_flags);
  memset(res, 0, sizeof *res);
}

/* The run's state: the simulator, the disturbance, the result being filled. */
typedef struct loop {
  const plant_model_t *md;
  const cloop_config_t *cfg;
  cloop_result_t *res;
  plant_sim_t *sim;
  plant_dist_t dist;
  int64_t i; /* the next sub-interval of the fine grid */
} loop_t;

/* Sub-interval i = kN + j with the voltages u held: the tip at its start, the step, the samples. */
static int advance(loop_t *L, const double *u, char *err, size_t errlen) {
  cloop_result_t *r = L->res;
  const int64_t i = L->i;
  plant_sim_tip(L->sim, &r->tip_w[i], &r->tip_v[i]);
  r->force[i] = plant_dist_force(&L->dist, i);
  double *y = r->y + (size_t)i * (size_t)r->p;
  if (plant_sim_step(L->sim, u, r->force[i], y) != 0)
    return fail(err, errlen, "simulation failed at t = %.6f s: %s", plant_sim_time(L->sim), plant_sim_error(L->sim));
  (void)plant_daq_sample(&L->cfg->daq, i, y, r->p);
  memcpy(r->u + (size_t)i * (size_t)r->m, u, (size_t)r->m * sizeof(double));
  L->i++;
  return 0;
}

/* One command of the controller into the result's list. */
static void note_cmd(cloop_result_t *r, int64_t period, int64_t answers, const mrof_status_t *st) {
  const int64_t c = r->ncmd++;
  r->cmd_period[c] = period;
  r->cmd_answers[c] = answers;
  r->cmd_flags[c] = st->flags;
  for (int q = 0; q < r->m; ++q) {
    r->cmd[(size_t)c * (size_t)r->m + (size_t)q] = st->u[q];
    r->cmd_demand[(size_t)c * (size_t)r->m + (size_t)q] = st->u_demand[q];
    const double d = fabs(st->u_demand[q]);
    if (d > r->peak_demand_v) r->peak_demand_v = d;
  }
  if (st->flags & MROF_ST_SATURATED) r->saturated++;
  if (st->flags & MROF_ST_REJECTED) r->rejected++;
}

/* The voltages the plant latches for a period: the command, clamped to the plant's limit. */
static void latch(cloop_result_t *r, const double *cmd, double *held) {
  if (plant_clamp_volts(cmd, held, r->m, r->plant_limit_v) > 0) r->plant_clamped++;
}

/* The law and the plant in lockstep (cloop.h, CLOOP_MROF). */
static int run_mrof(loop_t *L, const mrof_gains_t *g, char *err, size_t errlen) {
  cloop_result_t *r = L->res;
  const int m = r->m, N = r->N, lead = r->latch;
  mrof_gains_t *gl = malloc(sizeof *gl);
  mrof_law_t *law = malloc(sizeof *law);
  int rc = -1;
  if (!gl || !law) {
    rc = fail(err, errlen, "out of memory");
    goto out;
  }
  *gl = *g;
  if (L->cfg->law_limit_v < gl->voltage_limit_v) gl->voltage_limit_v = L->cfg->law_limit_v; /* beamctl --limit */
  r->law_limit_v = gl->voltage_limit_v;
  if (mrof_law_init(law, gl, NULL, err, errlen) != 0) goto out;
  mrof_status_t st;
  (void)mrof_law_start(law, NULL, 0, &st); /* the start request: u(0), the beam at rest */
  note_cmd(r, 0, -1, &st);
  if (lead) { /* latched one period later: u(1) with it, predicted from x0 and u(0) */
    (void)mrof_law_start_next(law, &st);
    note_cmd(r, 1, -1, &st);
  }
  double held[PLANT_MAX_M], echo[PLANT_MAX_M];
  latch(r, r->cmd, held);
  for (int64_t k = 0; k < r->periods; ++k) {
    for (int j = 0; j < N; ++j)
      if (advance(L, held, err, errlen) != 0) goto out;
    memcpy(echo, held, (size_t)m * sizeof(double)); /* what the batch of period k echoes */
    /* the command sent for period k + 1 (the start's u(1), or the answer to period k - 1) */
    const double *ahead = r->cmd + (size_t)(k + 1) * (size_t)m;
    (void)mrof_law_step_ahead(law, r->y + (size_t)k * (size_t)N * (size_t)r->p, (size_t)N * (size_t)r->p, echo,
                              lead ? ahead : NULL, (size_t)m, &st);
    note_cmd(r, k + 1 + lead, k, &st);
    latch(r, r->cmd + (size_t)(k + 1) * (size_t)m, held);
  }
  rc = 0;
out:
  free(gl);
  free(law);
  return rc;
}

static int run_open(loop_t *L, char *err, size_t errlen) {
  const double zero[PLANT_MAX_M] = {0};
  for (int64_t i = 0; i < L->res->samples; ++i)
    if (advance(L, zero, err, errlen) != 0) return -1;
  return 0;
}

/* The full-state bang-bang reference (cloop.h, CLOOP_BANGBANG). */
static int run_bangbang(loop_t *L, char *err, size_t errlen) {
  cloop_result_t *r = L->res;
  const plant_model_t *md = L->md;
  const int m = r->m, rr = md->r, K = L->cfg->bb_modes;
  double *xm = malloc((size_t)md->n * sizeof(double));
  if (!xm) return fail(err, errlen, "out of memory");
  double u[PLANT_MAX_M] = {0}, prev[PLANT_MAX_M] = {0};
  int rc = 0;
  for (int64_t i = 0; i < r->samples && rc == 0; ++i) {
    plant_sim_modal(L->sim, xm);
    for (int q = 0; q < m; ++q) {
      double s = 0; /* d/dt of the energy of modes 0..K-1 per volt of actuator q: Bq[i][q] a'_i */
      for (int k = 0; k < K; ++k) s += md->B[(size_t)(rr + k) * (size_t)m + (size_t)q] * xm[rr + k];
      u[q] = s > 0 ? -r->bb_volts : s < 0 ? r->bb_volts : 0.0;
      if (i > 0 && u[q] != prev[q]) r->switches++;
      prev[q] = u[q];
    }
    double held[PLANT_MAX_M];
    if (plant_clamp_volts(u, held, m, r->plant_limit_v) > 0) r->plant_clamped++;
    rc = advance(L, held, err, errlen);
  }
  free(xm);
  return rc;
}

/* The table fits the model: dimensions, sampling, the model it was made for. */
static int check_table(const plant_model_t *md, const mrof_gains_t *g, char *err, size_t errlen) {
  if (g->m != md->m || g->p != md->p || g->N != md->N)
    return fail(err, errlen, "the gain table (m %d, p %d, N %d) does not fit the model (m %d, p %d, N %d)", g->m, g->p,
                g->N, md->m, md->p, md->N);
  if (fabs(g->tau_s - md->tau_s) > 1e-12 * md->tau_s)
    return fail(err, errlen, "the gain table's tau %.17g s is not the model's %.17g s", g->tau_s, md->tau_s);
  if (strcasecmp(g->model_sha256, md->model_sha256) != 0)
    return fail(err, errlen, "the gain table was made for model %.16s..., not this model (%.16s...)", g->model_sha256,
                md->model_sha256);
  return 0;
}

static int check_config(const plant_model_t *md, const mrof_gains_t *g, const cloop_config_t *cfg, char *err,
                        size_t errlen) {
  if (cfg->periods < 1 || cfg->periods > 100000000 / md->N)
    return fail(err, errlen, "periods = %lld: expected 1 .. %d", (long long)cfg->periods, 100000000 / md->N);
  if (cfg->law == CLOOP_MROF && !g) return fail(err, errlen, "the MROF law needs a gain table");
  if (cfg->law == CLOOP_MROF && check_table(md, g, err, errlen) != 0) return -1;
  if (!(cfg->plant_limit_v > 0) && !isnan(cfg->plant_limit_v))
    return fail(err, errlen, "plant limit %g V: expected > 0 (or inf)", cfg->plant_limit_v);
  if (!(cfg->law_limit_v > 0)) return fail(err, errlen, "law limit %g V: expected > 0 (or inf)", cfg->law_limit_v);
  if (cfg->law == CLOOP_BANGBANG && (cfg->bb_modes < 1 || cfg->bb_modes > md->r))
    return fail(err, errlen, "bang-bang on %d modes: the model retains %d", cfg->bb_modes, md->r);
  if (plant_daq_check(&cfg->daq, err, errlen) != 0) return -1;
  return 0;
}

int cloop_run(const plant_model_t *md, const mrof_gains_t *g, const cloop_config_t *cfg, cloop_result_t *res,
              char *err, size_t errlen) {
  memset(res, 0, sizeof *res);
  if (!md || !cfg) return fail(err, errlen, "cloop_run: NULL argument");
  if (check_config(md, g, cfg, err, errlen) != 0) return -1;
  res->law = cfg->law;
  res->periods = cfg->periods;
  res->N = md->N;
  res->m = md->m;
  res->p = md->p;
  res->latch = cfg->law == CLOOP_MROF ? g->latch_periods : 0;
  res->tau_s = md->tau_s;
  res->delta_s = md->delta_s;
  res->plant_limit_v = isnan(cfg->plant_limit_v) ? md->voltage_limit_v : cfg->plant_limit_v;
  res->law_limit_v = INFINITY;
  res->bb_volts = isnan(cfg->bb_volts) ? res->plant_limit_v : cfg->bb_volts;
  if (cfg->law == CLOOP_BANGBANG && !(res->bb_volts > 0 && isfinite(res->bb_volts)))
    return fail(err, errlen, "bang-bang at %g V: needs a finite voltage (no limit given)", res->bb_volts);
  res->samples = res->periods * res->N;
  const size_t S = (size_t)res->samples, ncmd = (size_t)(res->periods + 2);
  res->tip_w = malloc(S * sizeof(double));
  res->tip_v = malloc(S * sizeof(double));
  res->force = malloc(S * sizeof(double));
  res->y = malloc(S * (size_t)res->p * sizeof(double));
  res->u = malloc(S * (size_t)res->m * sizeof(double));
  if (cfg->law == CLOOP_MROF) {
    res->cmd_period = malloc(ncmd * sizeof(int64_t));
    res->cmd_answers = malloc(ncmd * sizeof(int64_t));
    res->cmd = malloc(ncmd * (size_t)res->m * sizeof(double));
    res->cmd_demand = malloc(ncmd * (size_t)res->m * sizeof(double));
    res->cmd_flags = malloc(ncmd * sizeof(unsigned));
    if (!res->cmd_period || !res->cmd_answers || !res->cmd || !res->cmd_demand || !res->cmd_flags)
      return fail(err, errlen, "out of memory");
  }
  if (!res->tip_w || !res->tip_v || !res->force || !res->y || !res->u) return fail(err, errlen, "out of memory");
  loop_t L = {.md = md, .cfg = cfg, .res = res};
  if (plant_dist_init(&L.dist, &cfg->dist, md->delta_s, err, errlen) != 0) return -1;
  L.sim = plant_sim_create(md, &cfg->sim, err, errlen);
  if (!L.sim) return -1;
  int rc;
  switch (cfg->law) {
    case CLOOP_MROF: rc = run_mrof(&L, g, err, errlen); break;
    case CLOOP_BANGBANG: rc = run_bangbang(&L, err, errlen); break;
    default: rc = run_open(&L, err, errlen); break;
  }
  plant_sim_destroy(L.sim);
  return rc;
}
