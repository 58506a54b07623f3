/*
 * The law in closed loop with the sampled beam, on the tables beamgen writes (fixture
 * controller_tables; argv[1] is the directory holding default/, siso/, nolimit/, siso_nolimit/,
 * default_latch0/, nolimit_latch0/). default and nolimit are latched one period later (the shipped
 * contract, latch_periods 1: the command computed from period k-1's samples holds over period k+1,
 * so the plant here applies each output one period after the law computed it); the *_latch0 and
 * the paper's SISO tables at the period boundary that follows the samples.
 *
 * The plant is simulated at the output rate Delta from the continuous reduced model in
 * model.json (A, B, C, E), discretised here by an independent matrix exponential (Taylor series
 * with scaling and squaring, in states scaled by diag(omega, 1)); the first test checks that this
 * reproduces the table's Phi_tau, Gamma_tau, GammaE_tau, C0 and D0. The tip force r is held over
 * each control period, as the table's bounds assume ("rate": "period"). The last test checks the
 * law's restart from measured outputs against the true state of that plant.
 */
#include <jansson.h>

#include "ctl_test_util.h"
#include "mrof_gains_load.h"
#include "mrof_law.h"

#define MAXD (MROF_MAX_N + MROF_MAX_M + 4) /* augmented [A B E] size */

typedef struct plant {
  int n, m, p, q, N;
  double tau_s;
  double Phi[MROF_MAX_N][MROF_MAX_N], Gamma[MROF_MAX_N][MROF_MAX_M], GammaE[MROF_MAX_N][4];
  double C[MROF_MAX_P][MROF_MAX_N];
  double scale[MROF_MAX_N]; /* diag(omega, 1) */
  double GammaE_tau[MROF_MAX_N][4]; /* from gains.json, for the consistency check */
  double r_min, r_max;      /* disturbance bounds the table was computed for [N] */
} plant_t;

typedef struct variant {
  const char *name;
  mrof_gains_t g;
  plant_t pl;
} variant_t;

static const char *g_dir;
static variant_t v_default = {.name = "default"}, v_siso = {.name = "siso"}, v_nolimit = {.name = "nolimit"},
                 v_siso_nolimit = {.name = "siso_nolimit"}, v_default0 = {.name = "default_latch0"},
                 v_nolimit0 = {.name = "nolimit_latch0"};
static mrof_law_t law, law2;

/* ---- small dense helpers ---------------------------------------------------------------- */

static void matmul(int r, int k, int c, const double *A, int lda, const double *B, int ldb, double *C, int ldc) {
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) {
      double s = 0;
      for (int l = 0; l < k; ++l) s += A[i * lda + l] * B[l * ldb + j];
      C[i * ldc + j] = s;
    }
}

/* exp(Z) for a d x d matrix (d <= MAXD): Taylor to machine precision after scaling the 1-norm
 * below 1/4, then repeated squaring. */
static void expm(int d, double Z[MAXD][MAXD], double X[MAXD][MAXD]) {
  double nrm = 0;
  for (int j = 0; j < d; ++j) {
    double s = 0;
    for (int i = 0; i < d; ++i) s += fabs(Z[i][j]);
    if (s > nrm) nrm = s;
  }
  int sq = 0;
  while (nrm > 0.25) {
    nrm /= 2;
    ++sq;
  }
  static double Zs[MAXD][MAXD], T[MAXD][MAXD], T2[MAXD][MAXD];
  const double f = ldexp(1.0, -sq);
  for (int i = 0; i < d; ++i)
    for (int j = 0; j < d; ++j) {
      Zs[i][j] = Z[i][j] * f;
      X[i][j] = T[i][j] = (i == j);
    }
  for (int term = 1; term <= 30; ++term) {
    matmul(d, d, d, &T[0][0], MAXD, &Zs[0][0], MAXD, &T2[0][0], MAXD);
    double tn = 0;
    for (int i = 0; i < d; ++i)
      for (int j = 0; j < d; ++j) {
        T[i][j] = T2[i][j] / term;
        X[i][j] += T[i][j];
        tn = fmax(tn, fabs(T[i][j]));
      }
    if (tn < 1e-20) break;
  }
  for (int s = 0; s < sq; ++s) {
    matmul(d, d, d, &X[0][0], MAXD, &X[0][0], MAXD, &T2[0][0], MAXD);
    memcpy(X, T2, sizeof T2);
  }
}

/* ---- loading ------------------------------------------------------------------------------ */

static int json_matrix(json_t *root, const char *key, int rows, int cols, double *dst, int ld) {
  json_t *a = json_object_get(root, key);
  if (!json_is_array(a) || (int)json_array_size(a) != rows) return -1;
  for (int i = 0; i < rows; ++i) {
    json_t *row = json_array_get(a, (size_t)i);
    if (!json_is_array(row) || (int)json_array_size(row) != cols) return -1;
    for (int j = 0; j < cols; ++j) {
      json_t *x = json_array_get(row, (size_t)j);
      if (!json_is_number(x)) return -1;
      dst[i * ld + j] = json_number_value(x);
    }
  }
  return 0;
}

static void load_variant(variant_t *v) {
  char path[4096], err[512];
  snprintf(path, sizeof path, "%s/%s/gains.json", g_dir, v->name);
  if (mrof_gains_load_file(path, NULL, &v->g, err, sizeof err) != 0) fail_msg("%s", err);
  json_error_t je;
  json_t *gj = json_load_file(path, 0, &je);
  if (!gj) fail_msg("%s: %s", path, je.text);
  plant_t *pl = &v->pl;
  json_t *db = json_object_get(gj, "disturbance_bound");
  assert_non_null(db);
  pl->r_min = json_number_value(json_object_get(db, "r_min_n"));
  pl->r_max = json_number_value(json_object_get(db, "r_max_n"));
  assert_string_equal(json_string_value(json_object_get(db, "rate")), "period");
  json_t *ge = json_object_get(gj, "GammaE_tau");
  assert_true(json_is_array(ge));
  pl->q = (int)json_array_size(json_array_get(ge, 0));
  assert_in_range(pl->q, 1, 4);
  assert_int_equal(json_matrix(gj, "GammaE_tau", v->g.n, pl->q, &pl->GammaE_tau[0][0], 4), 0);
  json_decref(gj);

  snprintf(path, sizeof path, "%s/%s/model.json", g_dir, v->name);
  json_t *mj = json_load_file(path, 0, &je);
  if (!mj) fail_msg("%s: %s", path, je.text);
  json_t *ss = json_object_get(mj, "state_space");
  assert_non_null(ss);
  const int n = v->g.n, m = v->g.m, p = v->g.p, q = pl->q;
  pl->n = n;
  pl->m = m;
  pl->p = p;
  pl->N = v->g.N;
  pl->tau_s = v->g.tau_s;
  static double A[MROF_MAX_N][MROF_MAX_N], B[MROF_MAX_N][MROF_MAX_M], E[MROF_MAX_N][4];
  assert_int_equal(json_matrix(ss, "A", n, n, &A[0][0], MROF_MAX_N), 0);
  assert_int_equal(json_matrix(ss, "B", n, m, &B[0][0], MROF_MAX_M), 0);
  assert_int_equal(json_matrix(ss, "C", p, n, &pl->C[0][0], MROF_MAX_N), 0);
  assert_int_equal(json_matrix(ss, "E", n, q, &E[0][0], 4), 0);
  json_decref(mj);

  /* x = [a; da/dt] with A = [0 I; -diag(omega^2) -C_r]: scale displacements by omega. */
  const int r = n / 2;
  for (int i = 0; i < r; ++i) {
    assert_true(A[r + i][i] < 0);
    pl->scale[i] = sqrt(-A[r + i][i]);
    pl->scale[r + i] = 1.0;
  }
  const double dt = v->g.delta_s;
  static double Z[MAXD][MAXD], X[MAXD][MAXD];
  memset(Z, 0, sizeof Z);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) Z[i][j] = pl->scale[i] * A[i][j] / pl->scale[j] * dt;
    for (int j = 0; j < m; ++j) Z[i][n + j] = pl->scale[i] * B[i][j] * dt;
    for (int j = 0; j < q; ++j) Z[i][n + m + j] = pl->scale[i] * E[i][j] * dt;
  }
  expm(n + m + q, Z, X);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) pl->Phi[i][j] = X[i][j] * pl->scale[j] / pl->scale[i];
    for (int j = 0; j < m; ++j) pl->Gamma[i][j] = X[i][n + j] / pl->scale[i];
    for (int j = 0; j < q; ++j) pl->GammaE[i][j] = X[i][n + m + j] / pl->scale[i];
  }
}

static int setup(void **state) {
  (void)state;
  load_variant(&v_default);
  load_variant(&v_siso);
  load_variant(&v_nolimit);
  load_variant(&v_siso_nolimit);
  load_variant(&v_default0);
  load_variant(&v_nolimit0);
  assert_int_equal(v_default.g.latch_periods, 1);
  assert_int_equal(v_nolimit.g.latch_periods, 1);
  assert_int_equal(v_default0.g.latch_periods, 0);
  assert_int_equal(v_nolimit0.g.latch_periods, 0);
  assert_int_equal(v_siso_nolimit.g.latch_periods, 0);
  return 0;
}

/* The commands in flight: `now` is held over the period being simulated. Latched one period later
 * (L = 1) the law's output from a period's samples is for the period after the next, so the one
 * for the next period (`next`) was computed one step earlier. */
typedef struct flight {
  int L;
  double now[MROF_MAX_M], next[MROF_MAX_M];
} flight_t;

/* After mrof_law_start (u(0) in st): with L = 1, u(1) from mrof_law_start_next. */
static void flight_start(flight_t *f, mrof_law_t *l, const mrof_gains_t *g, mrof_status_t *st) {
  f->L = g->latch_periods;
  memcpy(f->now, st->u, sizeof f->now);
  if (f->L) {
    assert_int_equal(mrof_law_start_next(l, st), 0);
    assert_int_equal(st->k, 1);
    memcpy(f->next, st->u, sizeof f->next);
  }
}

/* A step's output: held over the next period (L = 0) or the one after (L = 1). */
static void flight_push(flight_t *f, const mrof_status_t *st) {
  if (f->L) {
    memcpy(f->now, f->next, sizeof f->now);
    memcpy(f->next, st->u, sizeof f->next);
  } else {
    memcpy(f->now, st->u, sizeof f->now);
  }
}

/* ---- simulation --------------------------------------------------------------------------- */

/* One control period: record the N samples (oldest first, sample-major) while holding u and r. */
static void sim_period(const plant_t *pl, double *x, const double *u, double r, double *y) {
  double xn[MROF_MAX_N];
  for (int j = 0; j < pl->N; ++j) {
    for (int s = 0; s < pl->p; ++s) {
      double a = 0;
      for (int l = 0; l < pl->n; ++l) a += pl->C[s][l] * x[l];
      y[j * pl->p + s] = a;
    }
    for (int i = 0; i < pl->n; ++i) {
      double a = 0;
      for (int l = 0; l < pl->n; ++l) a += pl->Phi[i][l] * x[l];
      for (int l = 0; l < pl->m; ++l) a += pl->Gamma[i][l] * u[l];
      for (int l = 0; l < pl->q; ++l) a += pl->GammaE[i][l] * r;
      xn[i] = a;
    }
    memcpy(x, xn, (size_t)pl->n * sizeof *x);
  }
}

static void surface(const mrof_gains_t *g, const double *x, double *S) {
  for (int i = 0; i < g->m; ++i) {
    double a = 0;
    for (int l = 0; l < g->n; ++l) a += g->P[i][l] * x[l];
    S[i] = a;
  }
}

static double delta_of(const mrof_gains_t *g, int i) { return g->delta_zeta[i] + g->delta_o[i]; }

/* x0 with P x0 = S0 (minimum norm in the scaled states, so that no mode is excited wildly). */
static void state_for_surface(const variant_t *v, const double *S0, double *x0) {
  const mrof_gains_t *g = &v->g;
  const int m = g->m, n = g->n;
  double Ps[MROF_MAX_M][MROF_MAX_N], M[MROF_MAX_M][MROF_MAX_M + 1];
  for (int i = 0; i < m; ++i)
    for (int l = 0; l < n; ++l) Ps[i][l] = g->P[i][l] / v->pl.scale[l]; /* P in scaled states */
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < m; ++j) {
      double a = 0;
      for (int l = 0; l < n; ++l) a += Ps[i][l] * Ps[j][l];
      M[i][j] = a;
    }
    M[i][m] = S0[i];
  }
  for (int c = 0; c < m; ++c) { /* Gauss-Jordan with partial pivoting, m <= 8 */
    int piv = c;
    for (int i = c + 1; i < m; ++i)
      if (fabs(M[i][c]) > fabs(M[piv][c])) piv = i;
    for (int j = 0; j <= m; ++j) {
      const double t = M[c][j];
      M[c][j] = M[piv][j];
      M[piv][j] = t;
    }
    for (int i = 0; i < m; ++i)
      if (i != c) {
        const double f = M[i][c] / M[c][c];
        for (int j = c; j <= m; ++j) M[i][j] -= f * M[c][j];
      }
  }
  for (int l = 0; l < n; ++l) {
    double a = 0;
    for (int i = 0; i < m; ++i) a += Ps[i][l] * M[i][m] / M[i][i];
    x0[l] = a / v->pl.scale[l];
  }
}

static void init_law(mrof_law_t *l, const mrof_gains_t *g, mrof_rearm_t rearm) {
  mrof_law_options_t o;
  mrof_law_options_default(&o);
  o.rearm = rearm;
  char err[512];
  if (mrof_law_init(l, g, &o, err, sizeof err) != 0) fail_msg("mrof_law_init: %s", err);
}

/* ---- tests -------------------------------------------------------------------------------- */

/* max |a - b| <= tol * max |b| over an r x c block, in the scaled states where entries are O(1). */
static void compare_scaled(const char *what, int r, int c, const double *a, int lda, const double *b, int ldb,
                           const double *row_scale, const double *col_scale, double tol) {
  double worst = 0, big = 0;
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) {
      const double rs = row_scale ? row_scale[i] : 1.0, cs = col_scale ? col_scale[j] : 1.0;
      worst = fmax(worst, fabs(a[i * lda + j] - b[i * ldb + j]) * rs * cs);
      big = fmax(big, fabs(b[i * ldb + j]) * rs * cs);
    }
  if (!(worst <= tol * big)) fail_msg("%s: max difference %.3g exceeds %.1g * %.3g", what, worst, tol, big);
}

static void check_discretisation(const variant_t *v) {
  const plant_t *pl = &v->pl;
  const mrof_gains_t *g = &v->g;
  const int n = g->n, m = g->m, p = g->p;
  static double Pw[MROF_MAX_N][MROF_MAX_N], T[MROF_MAX_N][MROF_MAX_N], sum[MROF_MAX_N][MROF_MAX_N];
  static double C0[MROF_MAX_NP][MROF_MAX_N], D0[MROF_MAX_NP][MROF_MAX_M];
  double inv_scale[MROF_MAX_N];
  for (int i = 0; i < n; ++i) inv_scale[i] = 1.0 / pl->scale[i];
  memset(Pw, 0, sizeof Pw);
  memset(sum, 0, sizeof sum);
  for (int i = 0; i < n; ++i) Pw[i][i] = 1.0;
  for (int j = 0; j < pl->N; ++j) { /* C0 block j = C Phi^j, D0 block j = C sum_{i<j} Phi^i Gamma */
    matmul(p, n, n, &pl->C[0][0], MROF_MAX_N, &Pw[0][0], MROF_MAX_N, &C0[j * p][0], MROF_MAX_N);
    static double sg[MROF_MAX_N][MROF_MAX_M];
    matmul(n, n, m, &sum[0][0], MROF_MAX_N, &pl->Gamma[0][0], MROF_MAX_M, &sg[0][0], MROF_MAX_M);
    matmul(p, n, m, &pl->C[0][0], MROF_MAX_N, &sg[0][0], MROF_MAX_M, &D0[j * p][0], MROF_MAX_M);
    for (int a = 0; a < n; ++a)
      for (int b = 0; b < n; ++b) sum[a][b] += Pw[a][b];
    matmul(n, n, n, &pl->Phi[0][0], MROF_MAX_N, &Pw[0][0], MROF_MAX_N, &T[0][0], MROF_MAX_N);
    memcpy(Pw, T, sizeof T);
  }
  /* Pw = Phi^N, sum = sum_{i<N} Phi^i */
  static double Gt[MROF_MAX_N][MROF_MAX_M], Et[MROF_MAX_N][4];
  matmul(n, n, m, &sum[0][0], MROF_MAX_N, &pl->Gamma[0][0], MROF_MAX_M, &Gt[0][0], MROF_MAX_M);
  matmul(n, n, pl->q, &sum[0][0], MROF_MAX_N, &pl->GammaE[0][0], 4, &Et[0][0], 4);
  compare_scaled("Phi_tau", n, n, &Pw[0][0], MROF_MAX_N, &g->Phi_tau[0][0], MROF_MAX_N, pl->scale, inv_scale, 1e-9);
  compare_scaled("Gamma_tau", n, m, &Gt[0][0], MROF_MAX_M, &g->Gamma_tau[0][0], MROF_MAX_M, pl->scale, NULL, 1e-9);
  compare_scaled("GammaE_tau", n, pl->q, &Et[0][0], 4, &pl->GammaE_tau[0][0], 4, pl->scale, NULL, 1e-9);
  compare_scaled("C0", g->Np, n, &C0[0][0], MROF_MAX_N, &g->C0[0][0], MROF_MAX_N, NULL, inv_scale, 1e-9);
  compare_scaled("D0", g->Np, m, &D0[0][0], MROF_MAX_M, &g->D0[0][0], MROF_MAX_M, NULL, NULL, 1e-9);
}

static void test_discretisation_matches_table(void **state) {
  (void)state;
  check_discretisation(&v_default);
  check_discretisation(&v_siso);
}

/* |S_i(k)| <= delta_zeta_i + delta_o_i under random tip forces within [r_min, r_max]. With the beam
 * at rest at k = 0 there is no reaching phase, so the bound holds from k = 1 on, which contains
 * the guarantee's k >= max(n*, 2). The voltage is unlimited here: saturation voids the bound. */
static void bound_run(const variant_t *v, uint64_t seed, bool bang_bang, mrof_rearm_t rearm, double *worst) {
  const mrof_gains_t *g = &v->g;
  const plant_t *pl = &v->pl;
  init_law(&law, g, rearm);
  double x[MROF_MAX_N] = {0}, y[MROF_MAX_NP], S[MROF_MAX_M];
  mrof_status_t st;
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  flight_t f;
  flight_start(&f, &law, g, &st);
  uint64_t rng = seed;
  const int periods = 3000, kmin = g->n_star > 2 ? g->n_star : 2;
  for (int k = 0; k < periods; ++k) {
    const double w = test_urand(&rng);
    const double r = bang_bang ? (w < 0.5 ? pl->r_min : pl->r_max) : pl->r_min + (pl->r_max - pl->r_min) * w;
    sim_period(pl, x, f.now, r, y);
    assert_int_equal(mrof_law_step(&law, y, (size_t)g->Np, &st), 0);
    flight_push(&f, &st);
    assert_int_equal(st.flags & (MROF_ST_REJECTED | MROF_ST_SATURATED | MROF_ST_REARMED), 0);
    surface(g, x, S); /* S(k+1) */
    for (int i = 0; i < g->m; ++i) {
      const double d = delta_of(g, i), ratio = fabs(S[i]) / d;
      if (ratio > worst[i]) worst[i] = ratio;
      if (!(fabs(S[i]) <= d * (1 + 1e-9))) /* rounding only: the bound is worst-case tight */
        fail_msg("%s seed %llu: |S_%d(%d)| = %.6g > delta = %.6g (k >= max(n*, 2) = %d: %s)", v->name,
                 (unsigned long long)seed, i, k + 1, fabs(S[i]), d, kmin, k + 1 >= kmin ? "yes" : "no");
    }
  }
}

static void test_bound_under_random_disturbance(void **state) {
  (void)state;
  const variant_t *vs[3] = {&v_nolimit, &v_nolimit0, &v_siso_nolimit};
  for (int c = 0; c < 3; ++c) {
    double uni[MROF_MAX_M] = {0}, bang[MROF_MAX_M] = {0};
    for (uint64_t seed = 1; seed <= 3; ++seed) bound_run(vs[c], seed, false, MROF_REARM_TABLE, uni);
    bound_run(vs[c], 99, true, MROF_REARM_TABLE, bang);
    /* Inside the bounds re-arming has nothing to do (bound_run asserts no MROF_ST_REARMED). */
    bound_run(vs[c], 5, true, MROF_REARM_ON, bang);
    for (int i = 0; i < vs[c]->g.m; ++i) {
      print_message("  %s: max |S_%d| / delta_%d = %.6f (uniform r), %.9f (r = +-r_max)\n", vs[c]->name, i,
                    i, uni[i], bang[i]);
      assert_true(uni[i] > 0.3);     /* the runs do reach well into the band */
      assert_true(bang[i] > 0.999);  /* and the bound is tight: worst-case r meets it */
    }
  }
}

/* From S(0) = P x0 outside the band, S follows Sd(k) = (n* - k)/n* S(0) and then stays in the band. */
static void reaching_run(const variant_t *v, double ratio, int expect_n_star, bool disturbed) {
  const mrof_gains_t *g = &v->g;
  const plant_t *pl = &v->pl;
  const int m = g->m;
  double S0[MROF_MAX_M] = {0}, x[MROF_MAX_N], y[MROF_MAX_NP], S[MROF_MAX_M];
  for (int i = 0; i < m; ++i) S0[i] = (i % 2 ? -1.0 : 1.0) * ratio * 2.0 * delta_of(g, i);
  state_for_surface(v, S0, x);
  surface(g, x, S);
  for (int i = 0; i < m; ++i) ASSERT_NEAR(S[i], S0[i], 1e-9 * fabs(S0[i]));
  init_law(&law, g, MROF_REARM_TABLE);
  mrof_status_t st;
  assert_int_equal(mrof_law_start(&law, x, (size_t)g->n, &st), 0);
  for (int i = 0; i < m; ++i) {
    assert_int_equal(st.n_star[i], expect_n_star);
    ASSERT_NEAR(st.S[i], S0[i], 1e-9 * fabs(S0[i]));
    S0[i] = st.S[i]; /* the plan starts from the law's own P x0 (x0 carries rounding) */
  }
  flight_t f;
  flight_start(&f, &law, g, &st);
  const int L = g->latch_periods;
  uint64_t rng = 17;
  for (int k = 1; k <= 3 * expect_n_star + 20; ++k) {
    const double r = disturbed ? pl->r_min + (pl->r_max - pl->r_min) * test_urand(&rng) : 0.0;
    sim_period(pl, x, f.now, r, y);
    surface(g, x, S); /* S(k) */
    assert_int_equal(mrof_law_step(&law, y, (size_t)g->Np, &st), 0);
    flight_push(&f, &st);
    for (int i = 0; i < m; ++i) {
      const double sd = k <= expect_n_star ? (double)(expect_n_star - k) / expect_n_star * S0[i] : 0.0;
      const double tol = disturbed ? delta_of(g, i) * (1 + 1e-9) : 1e-8 * fabs(S0[i]);
      if (!(fabs(S[i] - sd) <= tol))
        fail_msg("%s: S_%d(%d) = %.9g, planned Sd = %.9g (tolerance %.3g)", v->name, i, k, S[i], sd, tol);
      if (!disturbed) /* without disturbance the outputs reconstruct S exactly */
        ASSERT_NEAR(st.S[i], S[i], 1e-8 * fabs(S0[i]));
      /* the output u(k + L) targets S(k + L + 1) */
      const int kt = k + 1 + L;
      const double sd_next = kt <= expect_n_star ? (double)(expect_n_star - kt) / expect_n_star * S0[i] : 0.0;
      ASSERT_NEAR(st.Sd_next[i], sd_next, 1e-12 * fabs(S0[i]));
    }
  }
}

static void test_reaching_phase_linear(void **state) {
  (void)state;
  const int ns = v_nolimit.g.n_star;
  reaching_run(&v_nolimit, 30.0, ns, false);       /* ratio 30 > n*: the table's n* */
  reaching_run(&v_nolimit, 30.0, ns, true);        /* same, disturbed: within delta of the plan */
  reaching_run(&v_nolimit, 3.4, 3, false);         /* n* clamped to 3 < 3.4 */
  reaching_run(&v_siso_nolimit, 30.0, ns, true);
  reaching_run(&v_nolimit0, 30.0, ns, false);      /* latched at the period boundary */
  reaching_run(&v_nolimit0, 30.0, ns, true);
  reaching_run(&v_nolimit0, 3.4, 3, false);
}

/* With the 200 V limit the law must feed back what the plant received: then the outputs still
 * reconstruct S exactly while the actuators saturate, and the loop recovers. */
static void saturation_run(const variant_t *v) {
  const mrof_gains_t *g = &v->g;
  const int m = g->m;
  assert_true(isfinite(g->voltage_limit_v));
  double S0[MROF_MAX_M] = {0}, x[MROF_MAX_N], y[MROF_MAX_NP], S[MROF_MAX_M];
  for (int i = 0; i < m; ++i) S0[i] = 2000.0 * 2.0 * delta_of(g, i);
  state_for_surface(v, S0, x);
  init_law(&law, g, MROF_REARM_TABLE);
  mrof_status_t st;
  assert_int_equal(mrof_law_start(&law, x, (size_t)g->n, &st), 0);
  double smax = 0;
  for (int i = 0; i < m; ++i) smax = fmax(smax, fabs(S0[i]));
  int saturated = (st.flags & MROF_ST_SATURATED) ? 1 : 0, last_sat = 0;
  flight_t f;
  flight_start(&f, &law, g, &st);
  if (st.flags & MROF_ST_SATURATED) saturated += f.L; /* u(1) of the start */
  for (int k = 1; k <= 2000; ++k) {
    for (int i = 0; i < m; ++i) assert_true(fabs(st.u[i]) <= g->voltage_limit_v);
    sim_period(&v->pl, x, f.now, 0.0, y);
    surface(g, x, S);
    assert_int_equal(mrof_law_step(&law, y, (size_t)g->Np, &st), 0);
    flight_push(&f, &st);
    if (st.flags & MROF_ST_SATURATED) {
      ++saturated;
      last_sat = k;
    }
    for (int i = 0; i < m; ++i) ASSERT_NEAR(st.S[i], S[i], 1e-8 * smax);
  }
  print_message("  %s table: %d saturated periods, the last at k = %d\n", v->name, saturated, last_sat);
  assert_true(saturated > 0);
  assert_true(last_sat < 1900);
  assert_int_equal(st.saturated_count, (uint64_t)saturated);
  for (int i = 0; i < m; ++i) assert_true(fabs(S[i]) <= delta_of(g, i)); /* recovered */
}

static void test_saturation_feeds_back_applied_voltage(void **state) {
  (void)state;
  saturation_run(&v_default);
  saturation_run(&v_default0);
}

/* A kick far outside the bounds: without re-arming it is absorbed at once (S back in the band two
 * periods later); with re-arming S follows a new linear plan from the last re-arm, and the peak
 * voltage is lower. */
static double kick_run(const variant_t *v, mrof_rearm_t rearm, int K, double kick) {
  const mrof_gains_t *g = &v->g;
  const plant_t *pl = &v->pl;
  const int m = g->m;
  init_law(&law2, g, rearm);
  double x[MROF_MAX_N] = {0}, y[MROF_MAX_NP], S[MROF_MAX_M];
  mrof_status_t st;
  assert_int_equal(mrof_law_start(&law2, NULL, 0, &st), 0);
  flight_t f;
  flight_start(&f, &law2, g, &st);
  const int L = f.L;
  uint64_t rng = 23;
  double umax = 0;
  uint64_t k0[MROF_MAX_M] = {0};
  int ns[MROF_MAX_M] = {0};
  double s0[MROF_MAX_M] = {0};
  int rearms = 0;
  for (int k = 0; k < K + 200; ++k) {
    const double r = k == K ? kick : pl->r_min + (pl->r_max - pl->r_min) * test_urand(&rng);
    sim_period(pl, x, f.now, r, y);
    surface(g, x, S); /* S(k+1) */
    assert_int_equal(mrof_law_step(&law2, y, (size_t)g->Np, &st), 0);
    flight_push(&f, &st);
    if (k + 1 > K) umax = fmax(umax, fmax(fabs(st.u[0]), m > 1 ? fabs(st.u[1]) : 0.0));
    for (int i = 0; i < m; ++i)
      if (st.rearmed_mask >> i & 1u) {
        assert_true(rearm == MROF_REARM_ON);
        /* only right after the kick, when S has left the band (L = 1: its prediction error reaches
           one period further) */
        assert_in_range(k + 1, K + 1, K + 2 + L);
        k0[i] = st.plan_origin[i]; /* k + 1 (L = 0: the measured S(k+1)); L = 1: k + 2, from S^(k+2) */
        ns[i] = st.n_star[i];
        s0[i] = st.plan_S0[i];
        assert_int_equal(k0[i], (uint64_t)(k + 1 + L));
        if (!L) assert_true(s0[i] == st.S[i]);
        ++rearms;
      }
    if (k + 1 <= K) continue;
    for (int i = 0; i < m; ++i) {
      const double d = delta_of(g, i);
      /* clean again once the command computed from the period after the kick's samples holds */
      const int clean = K + 3 + L;
      if (rearm == MROF_REARM_OFF) {
        if (k + 1 >= clean) assert_true(fabs(S[i]) <= d * (1 + 1e-9));
      } else if (k + 1 >= clean) {
        /* S(k+1) = Sd(k+1) + (terms within delta) once the re-arm used clean samples */
        const uint64_t t = (uint64_t)(k + 1) - k0[i];
        const double sd = ns[i] > 0 && t < (uint64_t)ns[i] ? (double)(ns[i] - (int)t) / ns[i] * s0[i] : 0.0;
        if (!(fabs(S[i] - sd) <= d * (1 + 1e-9)))
          fail_msg("re-arm: S_%d(%d) = %.6g, plan %.6g, delta %.6g", i, k + 1, S[i], sd, d);
      }
    }
  }
  if (rearm == MROF_REARM_ON) assert_true(rearms > 0);
  return umax;
}

static void test_rearm_absorbs_kick(void **state) {
  (void)state;
  const variant_t *vs[2] = {&v_nolimit, &v_nolimit0};
  for (int c = 0; c < 2; ++c) {
    const variant_t *v = vs[c];
    const double kick = 30.0 * v->pl.r_max;
    const double u_off = kick_run(v, MROF_REARM_OFF, 100, kick);
    const double u_on = kick_run(v, MROF_REARM_ON, 100, kick);
    print_message("  %s: kick of %g N: peak |u| %.4g V without re-arming, %.4g V with\n", v->name, kick, u_off, u_on);
    /* Latched one period later the plan starts at the first command's latch from the sliding value
       predicted there, and that prediction misses the part of the kick its period's samples did not
       see: here it lands inside the band, so re-arming leaves the peak where it was (a plan from the
       measured S would be followed by the command already in flight under the old plan, and re-arm
       again every period: measured, a higher peak). */
    if (v->g.latch_periods) assert_true(u_on <= u_off * (1 + 1e-12));
    else assert_true(u_on < u_off);
  }
}

/* mrof_law_restart_from on the generated tables: one period of this file's plant from a state
 * and a held voltage the law never saw; the restart from that period's samples and the held
 * voltage gives the u(0) and S(0) of mrof_law_start from the true state at the period's end (the
 * reconstruction x = Ly y + Lu u is exact for the design model, and this plant reproduces the
 * table's to 1e-9), within 1e-9 of the size of the terms: |F_x| and |P| times the state's scaled
 * magnitude, |PGamma_inv| times |Sd(1)| (measured: 1e-12). */
static void restart_run(const variant_t *v, uint64_t seed, double *worst) {
  const mrof_gains_t *g = &v->g;
  const plant_t *pl = &v->pl;
  const int n = g->n, m = g->m;
  uint64_t rng = seed;
  double x[MROF_MAX_N], y[MROF_MAX_NP], u[MROF_MAX_M] = {0};
  for (int l = 0; l < n; ++l) x[l] = 1e-3 * (test_urand(&rng) - 0.5) / pl->scale[l];
  for (int i = 0; i < m; ++i) u[i] = 100.0 * (test_urand(&rng) - 0.5);
  sim_period(pl, x, u, 0.0, y); /* x is now the state at the end of the period */
  double xs = 0;
  for (int l = 0; l < n; ++l) xs = fmax(xs, fabs(x[l] * pl->scale[l]));
  init_law(&law, g, MROF_REARM_TABLE);
  init_law(&law2, g, MROF_REARM_TABLE);
  mrof_status_t a, b;
  assert_int_equal(mrof_law_restart_from(&law, y, (size_t)g->Np, u, (size_t)m, &a), 0);
  assert_int_equal(mrof_law_start(&law2, x, (size_t)n, &b), 0);
  for (int i = 0; i < m; ++i) {
    double su = fabs(g->f0_first[i]), ss = 0;
    for (int l = 0; l < n; ++l) {
      su += fabs(g->F_x[i][l]) * xs / pl->scale[l];
      ss += fabs(g->P[i][l]) * xs / pl->scale[l];
    }
    for (int j = 0; j < m; ++j) su += fabs(g->PGamma_inv[i][j] * b.Sd_next[j]);
    assert_int_equal(a.n_star[i], b.n_star[i]);
    ASSERT_NEAR(a.S[i], b.S[i], 1e-9 * ss);
    ASSERT_NEAR(a.u[i], b.u[i], 1e-9 * su);
    worst[0] = fmax(worst[0], fabs(a.S[i] - b.S[i]) / ss);
    worst[1] = fmax(worst[1], fabs(a.u[i] - b.u[i]) / su);
  }
}

/* mrof_law_restart_ahead (latch one period later): from one period's samples, the held voltage
 * and the one held over the next period, the u(0) of mrof_law_start from the true state at the
 * end of that next period (the prediction Phi_tau x + Gamma_tau u_ahead is exact on this plant
 * without disturbance), to the same tolerance as restart_run; with L = 0 the u_ahead is unused. */
static void restart_ahead_run(const variant_t *v, uint64_t seed, double *worst) {
  const mrof_gains_t *g = &v->g;
  const plant_t *pl = &v->pl;
  const int n = g->n, m = g->m;
  uint64_t rng = seed;
  double x[MROF_MAX_N], y[MROF_MAX_NP], yn[MROF_MAX_NP], u[MROF_MAX_M] = {0}, ua[MROF_MAX_M] = {0};
  for (int l = 0; l < n; ++l) x[l] = 1e-3 * (test_urand(&rng) - 0.5) / pl->scale[l];
  for (int i = 0; i < m; ++i) {
    u[i] = 100.0 * (test_urand(&rng) - 0.5);
    ua[i] = 100.0 * (test_urand(&rng) - 0.5);
  }
  sim_period(pl, x, u, 0.0, y); /* the period the restart sees */
  if (g->latch_periods) sim_period(pl, x, ua, 0.0, yn); /* and the one its output does not reach */
  double xs = 0;
  for (int l = 0; l < n; ++l) xs = fmax(xs, fabs(x[l] * pl->scale[l]));
  init_law(&law, g, MROF_REARM_TABLE);
  init_law(&law2, g, MROF_REARM_TABLE);
  mrof_status_t a, b;
  assert_int_equal(mrof_law_restart_ahead(&law, y, (size_t)g->Np, u, ua, (size_t)m, &a), 0);
  assert_int_equal(mrof_law_start(&law2, x, (size_t)n, &b), 0);
  for (int i = 0; i < m; ++i) {
    double su = fabs(g->f0_first[i]), ss = 0;
    for (int l = 0; l < n; ++l) {
      su += fabs(g->F_x[i][l]) * xs / pl->scale[l];
      ss += fabs(g->P[i][l]) * xs / pl->scale[l];
    }
    for (int j = 0; j < m; ++j) su += fabs(g->PGamma_inv[i][j] * b.Sd_next[j]);
    ASSERT_NEAR(a.S[i], b.S[i], 1e-9 * ss);
    ASSERT_NEAR(a.u[i], b.u[i], 1e-9 * su);
    worst[0] = fmax(worst[0], fabs(a.S[i] - b.S[i]) / ss);
    worst[1] = fmax(worst[1], fabs(a.u[i] - b.u[i]) / su);
  }
  /* no lead after a restart: its output is from data */
  assert_int_equal(mrof_law_start_next(&law, &a), -1);
  assert_true(a.flags & MROF_ST_NO_LEAD);
}

static void test_restart_reconstructs_state(void **state) {
  (void)state;
  double worst[2] = {0, 0};
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    restart_run(&v_nolimit, seed, worst);
    restart_run(&v_siso_nolimit, seed, worst);
    restart_ahead_run(&v_nolimit, seed, worst);
    restart_ahead_run(&v_nolimit0, seed, worst);
  }
  print_message("  restart from outputs against the true state: S within %.3g, u within %.3g of the terms\n",
                worst[0], worst[1]);
}

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: %s TABLES_DIR (holding default/, siso/, nolimit/, siso_nolimit/)\n", argv[0]);
    return 2;
  }
  g_dir = argv[1];
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_discretisation_matches_table),
      cmocka_unit_test(test_bound_under_random_disturbance),
      cmocka_unit_test(test_reaching_phase_linear),
      cmocka_unit_test(test_saturation_feeds_back_applied_voltage),
      cmocka_unit_test(test_rearm_absorbs_kick),
      cmocka_unit_test(test_restart_reconstructs_state),
  };
  return cmocka_run_group_tests(tests, setup, NULL);
}
