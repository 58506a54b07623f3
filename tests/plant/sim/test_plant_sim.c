/*
 * test_plant_sim - the simulation library against independent references, with stated
 * tolerances (each test prints what it measured):
 *   - CVODE (default tolerances) against the exact zero-order hold over 1 s of the default
 *     scenario (10 N tip pulse for 60 ms, open loop), reduced and full model, and with a held
 *     voltage step: max |difference| <= CVODE_VS_ZOH_TOL x the peak of each signal;
 *   - the reduced model's free response against the closed-form damped oscillator of each mode
 *     (an independent formula, complex roots): ZOH <= 1e-9, CVODE <= 1e-6 of the peak;
 *   - energy: undamped model, free release from a static tip deflection: |E(t)/E(0) - 1| stays
 *     below 1e-9 (ZOH) and 1e-5 (CVODE: BDF's own numerical dissipation) over 1 s (about 110
 *     cycles of the first mode; 20 ms for the full model with CVODE, whose undamped top modes
 *     up to 87 kHz it must resolve); damped model: E never increases (by more than 1e-9 E(0))
 *     and falls below 1e-12 E(0) within 1 s; the reduced model's energy follows the closed-form
 *     modes to 1e-9 E(0) (ZOH) and 1e-6 E(0) (CVODE);
 *   - reduced against full model: the full state projected on the retained modes (T' M d) equals
 *     the reduced state to REDUCED_VS_FULL_TOL of the peak (Rayleigh damping does not couple the
 *     modes); the difference in tip displacement and sensor volts is the spillover (printed);
 *   - a 10 N step held for 1 s settles on the static deflection K^-1 f r (both models, both
 *     integrators) to 1e-6;
 *   - sampling and hold conventions, CVodeReInit bookkeeping, refusals.
 * usage: test_plant_sim MODEL_DIR (containing model/, model_undamped/, model_nofull/,
 *        model_sparse/, model_siso/ written by beamgen)
 */
#include <complex.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "plant_dist.h"
#include "plant_model.h"
#include "plant_sim.h"

#define CVODE_VS_ZOH_TOL 1e-6
#define REDUCED_VS_FULL_TOL 1e-6

static const char *g_dir;
static plant_model_t *g_def, *g_undamped, *g_nofull, *g_sparse, *g_siso;

static plant_model_t *load(const char *sub) {
  char path[1024], err[1024];
  snprintf(path, sizeof path, "%s/%s/model.json", g_dir, sub);
  plant_model_t *md = NULL;
  if (plant_model_load_file(path, NULL, &md, err, sizeof err) != 0) {
    fprintf(stderr, "cannot load %s: %s\n", path, err);
    exit(1);
  }
  return md;
}

static bool g_nodal; /* CVODE on the full model's nodal state (dense LU) instead of its modes */

static plant_sim_t *make(const plant_model_t *md, plant_kind_t kind, plant_integrator_t integ) {
  plant_sim_config_t c;
  plant_sim_config_default(&c);
  c.kind = kind;
  c.integrator = integ;
  c.cvode_nodal = g_nodal;
  char err[512];
  plant_sim_t *s = plant_sim_create(md, &c, err, sizeof err);
  if (!s) fprintf(stderr, "plant_sim_create: %s\n", err);
  assert_non_null(s);
  return s;
}

/* Per sub-interval, before the step: tip w, v, the p sensor volts, the 2 r modal states, energy. */
typedef struct trace {
  int64_t n;
  int p, r2;
  double *w, *v, *y, *xm, *e;
} trace_t;

static void trace_alloc(trace_t *t, int64_t n, int p, int r2) {
  t->n = n;
  t->p = p;
  t->r2 = r2;
  t->w = calloc((size_t)n, sizeof(double));
  t->v = calloc((size_t)n, sizeof(double));
  t->e = calloc((size_t)n, sizeof(double));
  t->y = calloc((size_t)n * p, sizeof(double));
  t->xm = calloc((size_t)n * r2, sizeof(double));
  assert_true(t->w && t->v && t->e && t->y && t->xm);
}
static void trace_free(trace_t *t) {
  free(t->w);
  free(t->v);
  free(t->e);
  free(t->y);
  free(t->xm);
}

/* Runs n sub-intervals from the current state: force from d (NULL = none), volts u (NULL = 0). */
static void run(plant_sim_t *s, int64_t n, const plant_dist_t *d, const double *u, trace_t *t) {
  const int p = plant_sim_p(s);
  for (int64_t j = 0; j < n; ++j) {
    plant_sim_tip(s, &t->w[j], &t->v[j]);
    plant_sim_modal(s, t->xm + (size_t)j * t->r2);
    t->e[j] = plant_sim_energy(s);
    const double r = d ? plant_dist_force(d, plant_sim_index(s)) : 0.0;
    const int rc = plant_sim_step(s, u, r, t->y + (size_t)j * p);
    if (rc) fprintf(stderr, "plant_sim_step: %s\n", plant_sim_error(s));
    assert_int_equal(rc, 0);
  }
}

/* max |a - b| / max |b| over n values with stride (column `off`). */
static double rel_err(const double *a, const double *b, int64_t n, int stride, int off) {
  double d = 0, m = 0;
  for (int64_t j = 0; j < n; ++j) {
    d = fmax(d, fabs(a[j * stride + off] - b[j * stride + off]));
    m = fmax(m, fabs(b[j * stride + off]));
  }
  return m > 0 ? d / m : d;
}
static double peak(const double *a, int64_t n, int stride, int off) {
  double m = 0;
  for (int64_t j = 0; j < n; ++j) m = fmax(m, fabs(a[j * stride + off]));
  return m;
}

static plant_dist_t default_pulse(const plant_model_t *md) {
  plant_dist_config_t c;
  plant_dist_config_default(&c);
  plant_dist_t d;
  char err[256];
  assert_int_equal(plant_dist_init(&d, &c, md->delta_s, err, sizeof err), 0);
  return d;
}

static int64_t subs(const plant_model_t *md, double seconds) { return (int64_t)llround(seconds / md->delta_s); }

/* ---- CVODE against the exact ZOH ---- */

static void cvode_vs_zoh(const plant_model_t *md, plant_kind_t kind, double seconds, const double *u, const char *what) {
  const int64_t n = subs(md, seconds);
  const plant_dist_t d = default_pulse(md);
  trace_t a, b;
  trace_alloc(&a, n, md->p, 2 * md->r);
  trace_alloc(&b, n, md->p, 2 * md->r);
  plant_sim_t *sc = make(md, kind, PLANT_CVODE), *sz = make(md, kind, PLANT_ZOH);
  run(sc, n, &d, u, &a);
  run(sz, n, &d, u, &b);
  const double ew = rel_err(a.w, b.w, n, 1, 0), ev = rel_err(a.v, b.v, n, 1, 0);
  double ey = 0, ex = 0;
  for (int i = 0; i < md->p; ++i) ey = fmax(ey, rel_err(a.y, b.y, n, md->p, i));
  for (int i = 0; i < 2 * md->r; ++i) ex = fmax(ex, rel_err(a.xm, b.xm, n, 2 * md->r, i));
  plant_sim_stats_t st;
  plant_sim_get_stats(sc, &st);
  printf("  %-7s %-26s %.1f s: CVODE vs ZOH, max error / peak: tip w %.2e, tip v %.2e, y %.2e, modal states %.2e "
         "(tolerance %.0e; peak tip w %.3e m; %ld CVODE steps, %ld re-inits)\n",
         plant_kind_name(kind), what, seconds, ew, ev, ey, ex, CVODE_VS_ZOH_TOL, peak(b.w, n, 1, 0), st.steps,
         st.reinits);
  assert_true(ew <= CVODE_VS_ZOH_TOL);
  assert_true(ev <= CVODE_VS_ZOH_TOL);
  assert_true(ey <= CVODE_VS_ZOH_TOL);
  assert_true(ex <= CVODE_VS_ZOH_TOL);
  plant_sim_destroy(sc);
  plant_sim_destroy(sz);
  trace_free(&a);
  trace_free(&b);
}

static void test_cvode_vs_zoh_reduced(void **st) {
  (void)st;
  cvode_vs_zoh(g_def, PLANT_REDUCED, 1.0, NULL, "default pulse, open loop");
}
static void test_cvode_vs_zoh_full(void **st) {
  (void)st;
  cvode_vs_zoh(g_def, PLANT_FULL, 1.0, NULL, "default pulse, open loop");
}
static void test_cvode_vs_zoh_voltage(void **st) {
  (void)st;
  const double u[2] = {150.0, -80.0}; /* held from t = 0, on top of the pulse */
  cvode_vs_zoh(g_def, PLANT_REDUCED, 0.3, u, "pulse + held 150/-80 V");
  cvode_vs_zoh(g_def, PLANT_FULL, 0.3, u, "pulse + held 150/-80 V");
}
static void test_cvode_vs_zoh_full_nodal(void **st) {
  (void)st;
  const double u[2] = {150.0, -80.0};
  g_nodal = true;
  cvode_vs_zoh(g_def, PLANT_FULL, 0.3, u, "nodal form, + 150/-80 V");
  g_nodal = false;
}
static void test_cvode_vs_zoh_siso(void **st) {
  (void)st;
  assert_int_equal(g_siso->m, 1);
  assert_int_equal(g_siso->p, 1);
  const double u[1] = {100.0};
  cvode_vs_zoh(g_siso, PLANT_REDUCED, 0.3, u, "SISO, pulse + 100 V");
  cvode_vs_zoh(g_siso, PLANT_FULL, 0.3, u, "SISO, pulse + 100 V");
}

/* ---- closed form of each damped mode ---- */

/* [a(t); a'(t)] of a'' + c a' + w2 a = 0 from (a0, v0), by the two complex roots. */
static void oscillator(double w2, double c, double a0, double v0, double t, double *a, double *v) {
  const double complex disc = csqrt((double complex)(c * c - 4 * w2));
  const double complex l1 = (-c + disc) / 2, l2 = (-c - disc) / 2;
  const double complex k1 = (v0 - l2 * a0) / (l1 - l2), k2 = (l1 * a0 - v0) / (l1 - l2);
  *a = creal(k1 * cexp(l1 * t) + k2 * cexp(l2 * t));
  *v = creal(k1 * l1 * cexp(l1 * t) + k2 * l2 * cexp(l2 * t));
}

static void test_reduced_closed_form(void **st) {
  (void)st;
  const plant_model_t *md = g_def;
  const int r = md->r, n = md->n;
  const int64_t N = subs(md, 1.0);
  double x0[2 * PLANT_MAX_MODES];
  for (int i = 0; i < r; ++i) {
    x0[i] = 1e-5 / (1 + i);       /* modal displacement */
    x0[r + i] = 0.3 * (i % 2 ? -1 : 1); /* and velocity */
  }
  const plant_integrator_t integs[2] = {PLANT_ZOH, PLANT_CVODE};
  const double tols[2] = {1e-9, 1e-6};
  for (int k = 0; k < 2; ++k) {
    plant_sim_t *s = make(md, PLANT_REDUCED, integs[k]);
    assert_int_equal(plant_sim_reset(s, x0, (size_t)2 * r), 0);
    double err = 0, pk = 0, eerr = 0, e0 = plant_sim_energy(s);
    for (int64_t j = 1; j <= N; ++j) {
      assert_int_equal(plant_sim_step(s, NULL, 0.0, NULL), 0);
      const double *x = plant_sim_state(s);
      double e = 0;
      for (int i = 0; i < r; ++i) {
        const double w2 = -md->A[(size_t)(r + i) * n + i], c = -md->A[(size_t)(r + i) * n + r + i];
        double a, v;
        oscillator(w2, c, x0[i], x0[r + i], (double)j * md->delta_s, &a, &v);
        err = fmax(err, fmax(fabs(x[i] - a) * sqrt(w2), fabs(x[r + i] - v)));
        pk = fmax(pk, fmax(fabs(a) * sqrt(w2), fabs(v)));
        e += 0.5 * (v * v + w2 * a * a);
      }
      eerr = fmax(eerr, fabs(plant_sim_energy(s) - e) / e0);
    }
    printf("  reduced %-5s free response vs closed-form modes over 1 s: max error / peak %.2e (tolerance %.0e), "
           "energy error / E(0) %.2e\n", plant_integrator_name(integs[k]), err / pk, tols[k], eerr);
    assert_true(err / pk <= tols[k]);
    assert_true(eerr <= tols[k]);
    plant_sim_destroy(s);
  }
}

/* ---- energy ---- */

static void energy_run(const plant_model_t *md, plant_kind_t kind, plant_integrator_t integ, double seconds,
                       double *drift, double *max_rise, double *final_ratio) {
  plant_sim_t *s = make(md, kind, integ);
  const size_t nx = plant_sim_nstates(s);
  double *x0 = calloc(nx, sizeof(double));
  assert_non_null(x0);
  assert_int_equal(plant_sim_static_state(s, 10.0, x0, nx), 0); /* released from a 10 N static tip load */
  assert_int_equal(plant_sim_reset(s, x0, nx), 0);
  const double e0 = plant_sim_energy(s);
  assert_true(e0 > 0);
  double prev = e0, d = 0, rise = 0;
  const int64_t N = subs(md, seconds);
  for (int64_t j = 0; j < N; ++j) {
    assert_int_equal(plant_sim_step(s, NULL, 0.0, NULL), 0);
    const double e = plant_sim_energy(s);
    d = fmax(d, fabs(e / e0 - 1));
    rise = fmax(rise, (e - prev) / e0);
    prev = e;
  }
  *drift = d;
  *max_rise = rise;
  *final_ratio = prev / e0;
  free(x0);
  plant_sim_destroy(s);
}

static void test_energy_undamped(void **st) {
  (void)st;
  assert_true(g_undamped->alpha == 0 && g_undamped->beta == 0);
  for (int kind = 0; kind < 2; ++kind)
    for (int integ = 0; integ < 2; ++integ) {
      double drift, rise, ratio;
      /* Undamped, the full model's top modes (up to 87 kHz) keep ringing and CVODE must resolve them
       * (about 9 steps per microsecond): 20 ms there, 1 s everywhere else. */
      const double seconds = kind == PLANT_FULL && integ == PLANT_CVODE ? 0.02 : 1.0;
      energy_run(g_undamped, (plant_kind_t)kind, (plant_integrator_t)integ, seconds, &drift, &rise, &ratio);
      /* BDF is slightly dissipative on an undamped oscillator; energy is quadratic in the state */
      const double tol = integ == PLANT_ZOH ? 1e-9 : 1e-5;
      printf("  undamped %-7s %-5s free response, %g s: max |E(t)/E(0) - 1| = %.2e (tolerance %.0e)\n",
             plant_kind_name((plant_kind_t)kind), plant_integrator_name((plant_integrator_t)integ), seconds, drift, tol);
      assert_true(drift <= tol);
    }
}

static void test_energy_damped(void **st) {
  (void)st;
  const plant_model_t *md = g_def;
  const double c1 = -md->A[(size_t)md->r * md->n + md->r]; /* alpha + beta w_1^2 = 2 zeta_1 w_1 */
  printf("  (mode 1 alone: exp(-2 zeta_1 w_1 t) = exp(-%.2f) = %.3e at t = 1 s)\n", c1, exp(-c1));
  for (int kind = 0; kind < 2; ++kind)
    for (int integ = 0; integ < 2; ++integ) {
      double drift, rise, ratio;
      energy_run(g_def, (plant_kind_t)kind, (plant_integrator_t)integ, 1.0, &drift, &rise, &ratio);
      printf("  damped   %-7s %-5s free response, 1 s: E(1 s)/E(0) = %.3e, largest rise between samples %.1e E(0) "
             "(allowed 1e-9)\n", plant_kind_name((plant_kind_t)kind), plant_integrator_name((plant_integrator_t)integ),
             ratio, rise);
      assert_true(rise <= 1e-9);
      assert_true(ratio < 1e-12); /* mode 1 alone decays as exp(-2 zeta w t) = exp(-47.7) over 1 s */
    }
}

/* ---- reduced against full ---- */

static void test_reduced_vs_full(void **st) {
  (void)st;
  const plant_model_t *md = g_def;
  const int64_t n = subs(md, 1.0);
  const int r2 = 2 * md->r, p = md->p;
  const plant_dist_t d = default_pulse(md);
  for (int integ = 1; integ >= 0; --integ) {
    trace_t a, b;
    trace_alloc(&a, n, p, r2);
    trace_alloc(&b, n, p, r2);
    plant_sim_t *sr = make(md, PLANT_REDUCED, (plant_integrator_t)integ), *sf = make(md, PLANT_FULL, (plant_integrator_t)integ);
    run(sr, n, &d, NULL, &a);
    run(sf, n, &d, NULL, &b);
    double ex = 0;
    for (int i = 0; i < r2; ++i) ex = fmax(ex, rel_err(b.xm, a.xm, n, r2, i));
    const double ew = rel_err(a.w, b.w, n, 1, 0);
    double ey[PLANT_MAX_P];
    for (int i = 0; i < p; ++i) ey[i] = rel_err(a.y, b.y, n, p, i);
    printf("  %-5s reduced vs full, default pulse 1 s: retained-mode states agree to %.2e of the peak (tolerance %.0e);"
           " spillover (unmodelled modes): tip w differs by %.2e, y by", plant_integrator_name((plant_integrator_t)integ),
           ex, REDUCED_VS_FULL_TOL, ew);
    for (int i = 0; i < p; ++i) printf(" %.2e", ey[i]);
    printf(" of the full model's peak\n");
    assert_true(ex <= REDUCED_VS_FULL_TOL);
    assert_true(ew < 0.05); /* the retained modes carry the tip motion */
    plant_sim_destroy(sr);
    plant_sim_destroy(sf);
    trace_free(&a);
    trace_free(&b);
  }
}

/* ---- static limit ---- */

static void test_step_settles_on_static(void **st) {
  (void)st;
  const plant_model_t *md = g_def;
  plant_dist_config_t c;
  plant_dist_config_default(&c);
  c.kind = PLANT_DIST_STEP;
  c.duration_s = INFINITY;
  plant_dist_t d;
  char err[256];
  assert_int_equal(plant_dist_init(&d, &c, md->delta_s, err, sizeof err), 0);
  for (int kind = 0; kind < 2; ++kind) {
    double w_static = 0;
    for (int integ = 0; integ < 2; ++integ) {
      plant_sim_t *s = make(md, (plant_kind_t)kind, (plant_integrator_t)integ);
      const size_t nx = plant_sim_nstates(s);
      double *xs = calloc(nx, sizeof(double));
      assert_int_equal(plant_sim_static_state(s, 10.0, xs, nx), 0);
      double ws = 0;
      if (kind == PLANT_FULL) ws = xs[md->tip_dof];
      else
        for (int i = 0; i < md->r; ++i) ws += md->T[(size_t)md->tip_dof * md->r + i] * xs[i];
      w_static = ws;
      const int64_t n = subs(md, 1.0);
      for (int64_t j = 0; j < n; ++j) assert_int_equal(plant_sim_step(s, NULL, plant_dist_force(&d, j), NULL), 0);
      double w, v;
      plant_sim_tip(s, &w, &v);
      printf("  %-7s %-5s 10 N step, tip after 1 s %.9e m, static K^-1 f r %.9e m: relative %.2e (tolerance 1e-6)\n",
             plant_kind_name((plant_kind_t)kind), plant_integrator_name((plant_integrator_t)integ), w, ws,
             fabs(w - ws) / fabs(ws));
      assert_true(fabs(w - ws) <= 1e-6 * fabs(ws));
      free(xs);
      plant_sim_destroy(s);
    }
    (void)w_static;
  }
}

/* ---- conventions and bookkeeping ---- */

static void test_sampling_before_step(void **st) {
  (void)st;
  const plant_model_t *md = g_def;
  const int n = md->n, m = md->m, p = md->p;
  plant_sim_t *s = make(md, PLANT_REDUCED, PLANT_ZOH);
  double y[PLANT_MAX_P], y2[PLANT_MAX_P], u[2] = {20.0, -10.0};
  /* at rest: the first sample is taken before the force acts */
  assert_int_equal(plant_sim_step(s, u, 10.0, y), 0);
  for (int i = 0; i < p; ++i) assert_true(y[i] == 0.0);
  assert_true(plant_sim_time(s) == md->delta_s);
  /* the state after one sub-interval is Phi 0 + Gamma u + GammaE r, and the next sample is C x */
  const double *x = plant_sim_state(s);
  double xref[2 * PLANT_MAX_MODES];
  for (int i = 0; i < n; ++i) {
    xref[i] = md->GammaE[i] * 10.0;
    for (int k = 0; k < m; ++k) xref[i] += md->Gamma[(size_t)i * m + k] * u[k];
    assert_true(fabs(x[i] - xref[i]) <= 1e-15 * (fabs(xref[i]) + 1e-300));
  }
  plant_sim_output(s, y2);
  assert_int_equal(plant_sim_step(s, u, 10.0, y), 0);
  for (int i = 0; i < p; ++i) {
    double c = 0;
    for (int k = 0; k < n; ++k) c += md->C[(size_t)i * n + k] * xref[k];
    assert_true(y[i] == y2[i]);
    assert_true(fabs(y[i] - c) <= 1e-14 * fabs(c));
  }
  plant_sim_destroy(s);
}

static void test_reinit_bookkeeping(void **st) {
  (void)st;
  plant_sim_t *s = make(g_def, PLANT_REDUCED, PLANT_CVODE);
  plant_sim_stats_t a;
  double u[2] = {1, 2};
  for (int j = 0; j < 5; ++j) assert_int_equal(plant_sim_step(s, u, 0.0, NULL), 0);
  plant_sim_get_stats(s, &a);
  assert_int_equal(a.reinits, 1); /* the first sub-interval only: the inputs were held */
  u[1] = 3;
  assert_int_equal(plant_sim_step(s, u, 0.0, NULL), 0);
  plant_sim_get_stats(s, &a);
  assert_int_equal(a.reinits, 2); /* a voltage change */
  assert_int_equal(plant_sim_step(s, u, 5.0, NULL), 0);
  plant_sim_get_stats(s, &a);
  assert_int_equal(a.reinits, 3); /* a force change */
  plant_sim_mark_discontinuity(s);
  assert_int_equal(plant_sim_step(s, u, 5.0, NULL), 0);
  assert_int_equal(plant_sim_step(s, u, 5.0, NULL), 0);
  plant_sim_get_stats(s, &a);
  assert_int_equal(a.reinits, 4); /* asked for */
  assert_int_equal(a.intervals, 9);
  assert_true(a.steps > 0 && a.rhs_evals >= a.steps);
  assert_true(a.lin_setups == 0 && a.jac_evals == 0); /* modal form: closed-form solves, no LU */
  assert_true(fabs(plant_sim_time(s) - 9 * g_def->delta_s) < 1e-18);
  plant_sim_destroy(s);
  /* the nodal form factorises (I - gamma J) */
  g_nodal = true;
  s = make(g_def, PLANT_FULL, PLANT_CVODE);
  g_nodal = false;
  for (int j = 0; j < 5; ++j) assert_int_equal(plant_sim_step(s, u, 0.0, NULL), 0);
  plant_sim_get_stats(s, &a);
  assert_true(a.steps > 0 && a.lin_setups > 0 && a.jac_evals > 0);
  plant_sim_destroy(s);
}

static void test_refusals(void **st) {
  (void)st;
  char err[512];
  plant_sim_config_t c;
  plant_sim_config_default(&c);
  c.kind = PLANT_FULL;
  assert_null(plant_sim_create(g_nofull, &c, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "full model is not in the file"));
  c.integrator = PLANT_ZOH;
  assert_null(plant_sim_create(g_sparse, &c, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "no exact zero-order hold"));
  c.integrator = PLANT_CVODE; /* the full model of the sparse file still runs with CVODE */
  plant_sim_t *s = plant_sim_create(g_sparse, &c, err, sizeof err);
  assert_non_null(s);
  plant_sim_destroy(s);
  plant_sim_config_default(&c);
  c.rtol = -1;
  assert_null(plant_sim_create(g_def, &c, err, sizeof err));
  assert_non_null(strstr(err, "rtol"));
  plant_sim_config_default(&c);
  s = plant_sim_create(g_def, &c, err, sizeof err);
  assert_non_null(s);
  const double bad[2] = {NAN, 0};
  assert_int_equal(plant_sim_step(s, bad, 0.0, NULL), -1);
  assert_non_null(strstr(plant_sim_error(s), "not finite"));
  assert_int_equal(plant_sim_step(s, NULL, INFINITY, NULL), -1);
  double x[3] = {0};
  assert_int_equal(plant_sim_reset(s, x, 3), -1);
  char want[32];
  snprintf(want, sizeof want, "expected %d", 2 * g_def->r);
  assert_non_null(strstr(plant_sim_error(s), want));
  plant_sim_destroy(s);
}

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: test_plant_sim MODEL_DIR\n");
    return 2;
  }
  g_dir = argv[1];
  g_def = load("model");
  g_undamped = load("model_undamped");
  g_nofull = load("model_nofull");
  g_sparse = load("model_sparse");
  g_siso = load("model_siso");
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_cvode_vs_zoh_reduced), cmocka_unit_test(test_cvode_vs_zoh_full),
      cmocka_unit_test(test_cvode_vs_zoh_full_nodal),
      cmocka_unit_test(test_cvode_vs_zoh_voltage), cmocka_unit_test(test_cvode_vs_zoh_siso),
      cmocka_unit_test(test_reduced_closed_form),  cmocka_unit_test(test_energy_undamped),
      cmocka_unit_test(test_energy_damped),        cmocka_unit_test(test_reduced_vs_full),
      cmocka_unit_test(test_step_settles_on_static), cmocka_unit_test(test_sampling_before_step),
      cmocka_unit_test(test_reinit_bookkeeping),   cmocka_unit_test(test_refusals),
  };
  const int rc = cmocka_run_group_tests(tests, NULL, NULL);
  plant_model_free(g_def);
  plant_model_free(g_undamped);
  plant_model_free(g_nofull);
  plant_model_free(g_sparse);
  plant_model_free(g_siso);
  return rc;
}
