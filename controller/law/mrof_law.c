#include "mrof_law.h"

#include "mrof_err.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define MROF_LAW_MAGIC 0x4d524f46u /* "MROF" */


void mrof_law_options_default(mrof_law_options_t *opt) {
  if (!opt) return;
  memset(opt, 0, sizeof *opt);
  opt->max_abs_y_v = MROF_DEFAULT_MAX_ABS_Y_V;
  opt->rearm = MROF_REARM_TABLE;
}

/* Packing to the actual dimensions keeps the step's inner loops on contiguous memory. */
static void pack(double *dst, const double *src, int rows, int cols, size_t stride) {
  for (int i = 0; i < rows; ++i)
    memcpy(dst + (size_t)i * (size_t)cols, src + (size_t)i * stride, (size_t)cols * sizeof(double));
}
#define PACK(dst, field, rows, cols) pack((dst), &g->field[0][0], (rows), (cols), sizeof g->field[0] / sizeof(double))

typedef struct mrof_phase phase_t;

static void clear_dynamic(mrof_law_t *law) {
  law->started = false;
  law->k = 0;
  memset(law->u_prev, 0, sizeof law->u_prev);
  memset(law->u_prev2, 0, sizeof law->u_prev2);
  memset(law->phase, 0, sizeof law->phase);
  law->x_start_ok = false;
}

/* A new output u becomes the last one (L = 1: the previous last one becomes the one before). */
static void shift_out(mrof_law_t *law, const double *u) {
  if (law->latch) memcpy(law->u_prev2, law->u_prev, sizeof law->u_prev2);
  for (int i = 0; i < law->m; ++i) law->u_prev[i] = u[i];
}

int mrof_law_init(mrof_law_t *law, const mrof_gains_t *g, const mrof_law_options_t *opt,
                  char *err, size_t errlen) {
  if (err && errlen > 0) err[0] = '\0';
  if (!law) return mrof_fail(err, errlen, "mrof_law_init: law is NULL");
  if (mrof_gains_check(g, err, errlen) != 0) return -1;
  mrof_law_options_t o;
  if (opt)
    o = *opt;
  else
    mrof_law_options_default(&o);
  if (!(o.max_abs_y_v > 0)) return mrof_fail(err, errlen, "options: max_abs_y_v = %g: must be > 0", o.max_abs_y_v);
  if (o.rearm != MROF_REARM_TABLE && o.rearm != MROF_REARM_OFF && o.rearm != MROF_REARM_ON)
    return mrof_fail(err, errlen, "options: rearm = %d: not a mrof_rearm_t value", (int)o.rearm);
  for (int i = 0; i < g->m; ++i)
    /* The safe output bypasses the clamp, so it must already be a voltage the plant accepts. */
    if (!(isfinite(o.safe_u_v[i]) && fabs(o.safe_u_v[i]) <= g->voltage_limit_v))
      return mrof_fail(err, errlen, "options: safe_u_v[%d] = %g: must be finite and within +-%g V", i,
                  o.safe_u_v[i], g->voltage_limit_v);

  /* Everything is validated: from here on nothing can fail, so *law changes all or nothing. */
  const int n = g->n, m = g->m, Np = g->Np;
  memset(law, 0, sizeof *law);
  law->n = n;
  law->m = m;
  law->Np = Np;
  PACK(law->F_y, F_y, m, Np);
  PACK(law->S_y, S_y, m, Np);
  PACK(law->F_u, F_u, m, m);
  PACK(law->S_u, S_u, m, m);
  PACK(law->F_x, F_x, m, n);
  PACK(law->P, P, m, n);
  PACK(law->PGinv, PGamma_inv, m, m);
  PACK(law->Ly, Ly, n, Np);
  PACK(law->Lu, Lu, n, m);
  law->latch = g->latch_periods;
  PACK(law->F_ahead, F_ahead, m, m);
  PACK(law->Phi_tau, Phi_tau, n, n);
  PACK(law->Gamma_tau, Gamma_tau, n, m);
  for (int i = 0; i < m; ++i) law->f0_second[i] = g->f0_second[i];
  for (int i = 0; i < m; ++i) {
    law->f0[i] = g->f0[i];
    law->f0_first[i] = g->f0_first[i];
    law->two_delta[i] = 2.0 * (g->delta_zeta[i] + g->delta_o[i]);
    law->safe_u[i] = o.safe_u_v[i];
  }
  law->n_star_table = g->n_star;
  law->rearm = o.rearm == MROF_REARM_TABLE ? g->rearm : o.rearm == MROF_REARM_ON;
  law->u_limit = g->voltage_limit_v;
  law->max_abs_y = o.max_abs_y_v;
  clear_dynamic(law);
  law->magic = MROF_LAW_MAGIC;
  return 0;
}

void mrof_law_reset(mrof_law_t *law) {
  if (!law || law->magic != MROF_LAW_MAGIC) return;
  clear_dynamic(law);
  law->rejected_count = 0;
  law->saturated_count = 0;
}

/* n* must satisfy n* < |S(k0)| / (2 delta) (Bartoszewicz): a longer phase would plan steps of
 * Sd smaller than the disturbance band, where the band, not the plan, decides S. */
static int clamp_n_star(int table, double S0, double two_delta) {
  if (!(two_delta > 0)) return table;
  const double ratio = fabs(S0) / two_delta;
  if (ratio > (double)table) return table;
  const int largest = (int)ceil(ratio) - 1; /* largest integer strictly below ratio */
  return largest < 1 ? 1 : largest;
}

/* A new plan from S0 at k0. Inside the band (|S0| <= 2 delta, possible when a kick pushes S
 * towards zero against the plan) the plan is no phase at all, as at k = 0. */
static void arm(const mrof_law_t *law, phase_t *ph, int i, uint64_t k0, double S0) {
  ph->origin = k0;
  ph->S0 = S0;
  ph->n = fabs(S0) > law->two_delta[i] ? clamp_n_star(law->n_star_table, S0, law->two_delta[i]) : 0;
}

static double sd_at(const phase_t *ph, uint64_t k) {
  if (ph->n == 0 || k < ph->origin) return 0.0;
  const uint64_t t = k - ph->origin;
  if (t >= (uint64_t)ph->n) return 0.0;
  return ((double)((uint64_t)ph->n - t) / (double)ph->n) * ph->S0;
}

static void fill_common(const mrof_law_t *law, mrof_status_t *out, uint64_t k, unsigned flags) {
  out->k = k;
  out->m = law->m;
  out->flags = flags;
  for (int i = 0; i < law->m; ++i) {
    out->n_star[i] = law->phase[i].n;
    out->plan_origin[i] = law->phase[i].origin;
    out->plan_S0[i] = law->phase[i].S0;
  }
  out->rejected_count = law->rejected_count;
  out->saturated_count = law->saturated_count;
}

/* Rejection is a defined period, not an error path that skips time: the plant holds the safe
 * output for the whole period, so it must become u(k-1) for the next reconstruction. */
static int reject(mrof_law_t *law, mrof_status_t *out, unsigned why, bool advance) {
  const uint64_t k = law->k;
  law->rejected_count++;
  for (int i = 0; i < law->m; ++i) {
    out->u[i] = law->safe_u[i];
    out->u_demand[i] = law->safe_u[i];
    out->S[i] = 0.0;
    out->Sd_next[i] = 0.0;
  }
  if (advance) {
    shift_out(law, law->safe_u);
    law->k = k + 1;
  }
  law->x_start_ok = false;
  out->saturated_mask = 0;
  out->reaching_mask = 0;
  out->rearmed_mask = 0;
  fill_common(law, out, k, why);
  return -1;
}

static int not_initialised(mrof_status_t *out) {
  memset(out, 0, sizeof *out);
  out->flags = MROF_ST_NOT_INITIALISED;
  return -1;
}

/* Common tail of start and step. v is the law without the Sd term, S the sliding value. The
 * components in `rearmed` had their phase (re)armed this period, their previous phase is in
 * before[]: if the voltage turns out unusable the period is rejected and the plan put back, so
 * that a rejected period never changes the reaching phase. (Restoring on the rare failure keeps
 * the normal path free of copies.) */
static int finish(mrof_law_t *law, mrof_status_t *out, const double *v, const double *S, uint32_t rearmed,
                  const phase_t *before) {
  const int m = law->m;
  const uint64_t k = law->k;
  double sd[MROF_MAX_M], u[MROF_MAX_M];
  uint32_t reaching = 0, sat = 0;
  for (int i = 0; i < m; ++i) {
    sd[i] = sd_at(&law->phase[i], k + 1);
    if (sd[i] != 0.0) reaching |= 1u << i;
  }
  bool finite = true;
  for (int i = 0; i < m; ++i) {
    double s = v[i];
    const double *row = law->PGinv + (size_t)i * (size_t)m;
    for (int j = 0; j < m; ++j) s += row[j] * sd[j];
    u[i] = s;
    finite = finite && isfinite(s);
  }
  if (!finite) {
    for (int i = 0; i < m; ++i)
      if (rearmed >> i & 1u) law->phase[i] = before[i];
    return reject(law, out, MROF_ST_REJECT_OUTPUT, true);
  }
  const double lim = law->u_limit;
  for (int i = 0; i < m; ++i) {
    out->u_demand[i] = u[i];
    double a = u[i];
    if (a > lim) {
      a = lim;
      sat |= 1u << i;
    } else if (a < -lim) {
      a = -lim;
      sat |= 1u << i;
    }
    out->u[i] = a;
    out->S[i] = S[i];
    out->Sd_next[i] = sd[i];
  }
  shift_out(law, out->u); /* what the plant receives, so what the next reconstruction must use */
  unsigned flags = 0;
  if (sat) {
    flags |= MROF_ST_SATURATED;
    law->saturated_count++;
  }
  if (reaching) flags |= MROF_ST_REACHING;
  if (rearmed) flags |= MROF_ST_REARMED;
  out->saturated_mask = sat;
  out->reaching_mask = reaching;
  out->rearmed_mask = rearmed;
  fill_common(law, out, k, flags);
  law->k = k + 1;
  return 0;
}

int mrof_law_start(mrof_law_t *law, const double *x0, size_t n_x0, mrof_status_t *out) {
  if (!out) return -1;
  if (!law || law->magic != MROF_LAW_MAGIC) return not_initialised(out);
  clear_dynamic(law);
  law->started = true;
  const int n = law->n, m = law->m;
  if (x0 == NULL ? n_x0 != 0 : n_x0 != (size_t)n) return reject(law, out, MROF_ST_REJECT_SIZE, true);
  if (x0)
    for (int j = 0; j < n; ++j)
      if (!isfinite(x0[j])) return reject(law, out, MROF_ST_REJECT_NONFINITE, true);
  double S[MROF_MAX_M], v[MROF_MAX_M];
  phase_t before[MROF_MAX_M]; /* the cleared phases, for finish() to restore on failure */
  uint32_t armed = 0;
  for (int i = 0; i < m; ++i) {
    double s = 0.0, w = law->f0_first[i];
    if (x0) {
      const double *prow = law->P + (size_t)i * (size_t)n, *frow = law->F_x + (size_t)i * (size_t)n;
      for (int j = 0; j < n; ++j) {
        s += prow[j] * x0[j];
        w += frow[j] * x0[j];
      }
    }
    S[i] = s;
    v[i] = w;
    if (fabs(s) > law->two_delta[i]) {
      before[i] = law->phase[i];
      arm(law, &law->phase[i], i, 0, s);
      armed |= 1u << i;
    }
  }
  const int rc = finish(law, out, v, S, armed, before);
  if (rc == 0) { /* mrof_law_start_next predicts from it (L = 1) */
    for (int j = 0; j < n; ++j) law->x_start[j] = x0 ? x0[j] : 0.0;
    law->x_start_ok = true;
  }
  return rc;
}

int mrof_law_start_next(mrof_law_t *law, mrof_status_t *out) {
  if (!out) return -1;
  if (!law || law->magic != MROF_LAW_MAGIC) return not_initialised(out);
  if (!law->started) return reject(law, out, MROF_ST_NOT_STARTED, false);
  if (!(law->latch == 1 && law->k == 1 && law->x_start_ok)) return reject(law, out, MROF_ST_NO_LEAD, true);
  law->x_start_ok = false;
  const int n = law->n, m = law->m;
  double x1[MROF_MAX_N], S[MROF_MAX_M], v[MROF_MAX_M];
  for (int r = 0; r < n; ++r) { /* x^(1) = Phi_tau x0 + Gamma_tau u(0) */
    const double *ph = law->Phi_tau + (size_t)r * (size_t)n, *ga = law->Gamma_tau + (size_t)r * (size_t)m;
    double acc = 0;
    for (int j = 0; j < n; ++j) acc += ph[j] * law->x_start[j];
    for (int j = 0; j < m; ++j) acc += ga[j] * law->u_prev[j];
    x1[r] = acc;
  }
  for (int i = 0; i < m; ++i) {
    const double *prow = law->P + (size_t)i * (size_t)n, *frow = law->F_x + (size_t)i * (size_t)n;
    double s = 0, w = law->f0_second[i];
    for (int j = 0; j < n; ++j) {
      s += prow[j] * x1[j];
      w += frow[j] * x1[j];
    }
    S[i] = s;
    v[i] = w;
  }
  return finish(law, out, v, S, 0, NULL);
}

/* x^ = Ly y + Lu u_held (each row summed over y first, then over u_held); with u_ahead then
 * predicted over one period, Phi_tau x^ + Gamma_tau u_ahead. */
static void reconstruct(const mrof_law_t *law, const double *y, const double *u_held, const double *u_ahead,
                        double *x) {
  const int n = law->n, m = law->m, Np = law->Np;
  for (int r = 0; r < n; ++r) {
    const double *ly = law->Ly + (size_t)r * (size_t)Np, *lu = law->Lu + (size_t)r * (size_t)m;
    double acc = 0;
    for (int j = 0; j < Np; ++j) acc += ly[j] * y[j];
    for (int j = 0; j < m; ++j) acc += lu[j] * u_held[j];
    x[r] = acc;
  }
  if (!u_ahead) return;
  double x1[MROF_MAX_N];
  for (int r = 0; r < n; ++r) {
    const double *ph = law->Phi_tau + (size_t)r * (size_t)n, *ga = law->Gamma_tau + (size_t)r * (size_t)m;
    double acc = 0;
    for (int j = 0; j < n; ++j) acc += ph[j] * x[j];
    for (int j = 0; j < m; ++j) acc += ga[j] * u_ahead[j];
    x1[r] = acc;
  }
  memcpy(x, x1, (size_t)n * sizeof(double));
}

/* L = 1: the sliding value predicted to the output's latch, P (Phi_tau x^ + Gamma_tau u_ahead). */
static void predict_S(const mrof_law_t *law, const double *y, const double *u_echo, const double *u_ahead,
                      double *S) {
  double x[MROF_MAX_N];
  reconstruct(law, y, u_echo, u_ahead, x);
  for (int i = 0; i < law->m; ++i) {
    const double *prow = law->P + (size_t)i * (size_t)law->n;
    double s = 0;
    for (int j = 0; j < law->n; ++j) s += prow[j] * x[j];
    S[i] = s;
  }
}

/* The step on u_echo as u(k-1) and (L = 1) u_ahead as u(k); the caller checked init and start. */
static int step(mrof_law_t *law, const double *y, size_t n_y, const double *u_echo, const double *u_ahead,
                mrof_status_t *out) {
  const int m = law->m, Np = law->Np;
  if (y == NULL || n_y != (size_t)Np) return reject(law, out, MROF_ST_REJECT_SIZE, true);
  /* One comparison per sample on the normal path; NaN fails it too. */
  const double ymax = law->max_abs_y;
  bool bad = false;
  for (int j = 0; j < Np; ++j) bad |= !(fabs(y[j]) <= ymax);
  if (bad) {
    unsigned why = 0;
    for (int j = 0; j < Np; ++j)
      why |= !isfinite(y[j]) ? MROF_ST_REJECT_NONFINITE : fabs(y[j]) > ymax ? MROF_ST_REJECT_RANGE : 0u;
    return reject(law, out, why, true);
  }

  const uint64_t k = law->k;
  double S[MROF_MAX_M], v[MROF_MAX_M];
  for (int i = 0; i < m; ++i) {
    const double *fy = law->F_y + (size_t)i * (size_t)Np, *sy = law->S_y + (size_t)i * (size_t)Np;
    const double *fu = law->F_u + (size_t)i * (size_t)m, *su = law->S_u + (size_t)i * (size_t)m;
    double a = law->f0[i], s = 0.0;
    for (int j = 0; j < Np; ++j) {
      a += fy[j] * y[j];
      s += sy[j] * y[j];
    }
    for (int j = 0; j < m; ++j) {
      a += fu[j] * u_echo[j];
      s += su[j] * u_echo[j];
    }
    if (law->latch) {
      const double *fa = law->F_ahead + (size_t)i * (size_t)m;
      for (int j = 0; j < m; ++j) a += fa[j] * u_ahead[j];
    }
    v[i] = a;
    S[i] = s;
  }
  phase_t before[MROF_MAX_M]; /* written only for re-armed components */
  uint32_t rearmed = 0;
  /* From S(2) on, S comes from a full period of samples taken under the law's own u, so a
   * departure from the plan larger than the band means a disturbance outside the bounds. The
   * sliding value measured is S(k - L) (L = 1: the output is u(k+1)); with L = 1 the new plan
   * starts at the output's latch, from the sliding value predicted there. */
  const uint64_t ks = k - (uint64_t)law->latch;
  double S_pred[MROF_MAX_M];
  bool predicted = false;
  if (law->rearm && k >= 2 + (uint64_t)law->latch)
    for (int i = 0; i < m; ++i)
      if (fabs(S[i] - sd_at(&law->phase[i], ks)) > law->two_delta[i]) {
        if (law->latch && !predicted) {
          predict_S(law, y, u_echo, u_ahead, S_pred);
          predicted = true;
        }
        before[i] = law->phase[i];
        arm(law, &law->phase[i], i, law->latch ? k : ks, law->latch ? S_pred[i] : S[i]);
        rearmed |= 1u << i;
      }
  return finish(law, out, v, S, rearmed, before);
}

int mrof_law_step(mrof_law_t *law, const double *y, size_t n_y, mrof_status_t *out) {
  if (!out) return -1;
  if (!law || law->magic != MROF_LAW_MAGIC) return not_initialised(out);
  if (!law->started) return reject(law, out, MROF_ST_NOT_STARTED, false);
  if (law->latch) { /* its own outputs as u(k-1) and u(k): copies, since the step replaces them */
    double echo[MROF_MAX_M], ahead[MROF_MAX_M];
    memcpy(echo, law->u_prev2, sizeof echo);
    memcpy(ahead, law->u_prev, sizeof ahead);
    return step(law, y, n_y, echo, ahead, out);
  }
  double echo[MROF_MAX_M];
  memcpy(echo, law->u_prev, sizeof echo);
  return step(law, y, n_y, echo, NULL, out);
}

static bool finite_m(const double *u, size_t n_u, int m) {
  if (u == NULL || n_u != (size_t)m) return false;
  bool finite = true;
  for (int i = 0; i < m; ++i) finite &= isfinite(u[i]) != 0;
  return finite;
}

int mrof_law_step_ahead(mrof_law_t *law, const double *y, size_t n_y, const double *u_applied,
                        const double *u_ahead, size_t n_u, mrof_status_t *out) {
  if (!out) return -1;
  if (!law || law->magic != MROF_LAW_MAGIC) return not_initialised(out);
  if (!law->latch) return mrof_law_step_applied(law, y, n_y, u_applied, n_u, out);
  if (!law->started) return reject(law, out, MROF_ST_NOT_STARTED, false);
  if (!finite_m(u_applied, n_u, law->m) || !finite_m(u_ahead, n_u, law->m))
    return reject(law, out, MROF_ST_REJECT_APPLIED, true);
  double echo[MROF_MAX_M], ahead[MROF_MAX_M]; /* the caller's arrays may be the law's own */
  memcpy(echo, u_applied, (size_t)law->m * sizeof(double));
  memcpy(ahead, u_ahead, (size_t)law->m * sizeof(double));
  return step(law, y, n_y, echo, ahead, out);
}

int mrof_law_step_applied(mrof_law_t *law, const double *y, size_t n_y, const double *u_applied, size_t n_u,
                          mrof_status_t *out) {
  if (!out) return -1;
  if (!law || law->magic != MROF_LAW_MAGIC) return not_initialised(out);
  if (!law->started) return reject(law, out, MROF_ST_NOT_STARTED, false);
  if (!finite_m(u_applied, n_u, law->m)) return reject(law, out, MROF_ST_REJECT_APPLIED, true);
  /* beyond the limit is still what was held: used as it is */
  double echo[MROF_MAX_M], ahead[MROF_MAX_M];
  memcpy(echo, u_applied, (size_t)law->m * sizeof(double));
  memcpy(ahead, law->u_prev, sizeof ahead); /* L = 1: the law's own last output is u(k) */
  return step(law, y, n_y, echo, ahead, out);
}

/* x0 = Ly y + Lu u_held (each row summed over y first, then over u_held), and with L = 1 and
 * u_ahead then Phi_tau x0 + Gamma_tau u_ahead; then a start from it. */
static int restart(mrof_law_t *law, const double *y, size_t n_y, const double *u_held, const double *u_ahead,
                   size_t n_u, mrof_status_t *out);

int mrof_law_restart_from(mrof_law_t *law, const double *y, size_t n_y, const double *u_held, size_t n_u,
                          mrof_status_t *out) {
  return restart(law, y, n_y, u_held, NULL, n_u, out);
}

int mrof_law_restart_ahead(mrof_law_t *law, const double *y, size_t n_y, const double *u_held,
                           const double *u_ahead, size_t n_u, mrof_status_t *out) {
  if (!out) return -1;
  if (!law || law->magic != MROF_LAW_MAGIC) return not_initialised(out);
  if (law->latch && !finite_m(u_ahead, n_u, law->m)) {
    clear_dynamic(law); /* a rejected start, as restart's own refusals */
    law->started = true;
    return reject(law, out, MROF_ST_REJECT_APPLIED, true);
  }
  return restart(law, y, n_y, u_held, law->latch ? u_ahead : NULL, n_u, out);
}

static int restart(mrof_law_t *law, const double *y, size_t n_y, const double *u_held, const double *u_ahead,
                   size_t n_u, mrof_status_t *out) {
  if (!out) return -1;
  if (!law || law->magic != MROF_LAW_MAGIC) return not_initialised(out);
  const int n = law->n, m = law->m, Np = law->Np;
  const bool bad_y = y == NULL || n_y != (size_t)Np;
  unsigned why = bad_y ? MROF_ST_REJECT_SIZE : u_held == NULL || n_u != (size_t)m ? MROF_ST_REJECT_APPLIED : 0u;
  if (!why) /* the samples held to max_abs_y_v as in mrof_law_step: a restart trusts no more than a step */
    for (int j = 0; j < Np; ++j)
      why |= !isfinite(y[j]) ? MROF_ST_REJECT_NONFINITE : fabs(y[j]) > law->max_abs_y ? MROF_ST_REJECT_RANGE : 0u;
  if (why) {
    /* a rejected start: what mrof_law_start does with an x0 it refuses */
    clear_dynamic(law);
    law->started = true;
    return reject(law, out, why, true);
  }
  double x0[MROF_MAX_N]; /* with u_ahead: predicted to the latch of the output */
  reconstruct(law, y, u_held, u_ahead, x0);
  const int rc = mrof_law_start(law, x0, (size_t)n, out);
  law->x_start_ok = false; /* a restart's output is computed from data: no lead after it */
  return rc;
}
