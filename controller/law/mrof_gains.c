#include "mrof_gains.h"
#include "mrof_err.h"

#include "sb_schema.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>

int mrof_fail(char *err, size_t errlen, const char *fmt, ...) {
  if (err && errlen > 0) {
    va_list ap;
    va_start(ap, fmt);
    /* The message is advisory: a truncated one is still NUL-terminated by vsnprintf. */
    (void)vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
  }
  return -1;
}

/* The struct stores every matrix with its own row stride, so one walker serves all of them. */
static int check_finite(const double *a, int rows, int cols, size_t stride, const char *name,
                        char *err, size_t errlen) {
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const double v = a[(size_t)i * stride + (size_t)j];
      if (!isfinite(v)) return mrof_fail(err, errlen, "%s[%d][%d]: not finite (%g)", name, i, j, v);
    }
  return 0;
}

#define CHECK_MAT(field, rows, cols)                                                        \
  do {                                                                                      \
    if (check_finite(&g->field[0][0], (rows), (cols), sizeof g->field[0] / sizeof(double),  \
                     #field, err, errlen) != 0)                                             \
      return -1;                                                                            \
  } while (0)
#define CHECK_VEC(field, len)                                                               \
  do {                                                                                      \
    if (check_finite(g->field, 1, (len), 0, #field, err, errlen) != 0) return -1;           \
  } while (0)

static int check_dim(int v, int max, const char *name, const char *maxname, char *err, size_t errlen) {
  if (v < 1) return mrof_fail(err, errlen, "dims.%s = %d: must be >= 1", name, v);
  if (v > max) return mrof_fail(err, errlen, "dims.%s = %d exceeds the maximum %d (%s)", name, v, max, maxname);
  return 0;
}

int mrof_gains_check(const mrof_gains_t *g, char *err, size_t errlen) {
  if (err && errlen > 0) err[0] = '\0';
  if (!g) return mrof_fail(err, errlen, "no gain table (NULL)");
  if (check_dim(g->n, MROF_MAX_N, "n", "MROF_MAX_N", err, errlen) ||
      check_dim(g->m, MROF_MAX_M, "m", "MROF_MAX_M", err, errlen) ||
      check_dim(g->p, MROF_MAX_P, "p", "MROF_MAX_P", err, errlen) ||
      check_dim(g->N, MROF_MAX_SAMPLES, "N", "MROF_MAX_SAMPLES", err, errlen))
    return -1;
  const int n = g->n, m = g->m, p = g->p, N = g->N, Np = g->Np;
  if (Np != N * p) return mrof_fail(err, errlen, "dims.Np = %d: expected N*p = %d*%d = %d", Np, N, p, N * p);
  /* P Gamma_tau must be invertible (m <= n) and C0 must have full column rank (Np >= n). */
  if (m > n) return mrof_fail(err, errlen, "dims: m = %d actuators exceed n = %d states", m, n);
  if (Np < n)
    return mrof_fail(err, errlen, "dims: N*p = %d stacked outputs cannot reconstruct n = %d states", Np, n);
  if (g->structure != MROF_STRUCTURE_MIMO && g->structure != MROF_STRUCTURE_SISO)
    return mrof_fail(err, errlen, "structure: unknown value %d", (int)g->structure);
  if (g->structure == MROF_STRUCTURE_SISO && (m != 1 || p != 1))
    return mrof_fail(err, errlen, "structure: \"siso\" needs m = p = 1, got m = %d, p = %d", m, p);

  if (!(g->tau_s >= MROF_MIN_TAU_S && g->tau_s <= MROF_MAX_TAU_S)) /* also refuses NaN */
    return mrof_fail(err, errlen, "tau_s = %g: expected %g to %g s (MROF_MIN_TAU_S..MROF_MAX_TAU_S)", g->tau_s,
                MROF_MIN_TAU_S, MROF_MAX_TAU_S);
  if (!(isfinite(g->delta_s) && fabs(g->delta_s * N - g->tau_s) <= SB_TIMING_RTOL * g->tau_s))
    return mrof_fail(err, errlen, "delta_s = %.17g: expected tau_s/N = %.17g", g->delta_s, g->tau_s / N);
  if (!(g->delta_s >= MROF_MIN_DELTA_S))
    return mrof_fail(err, errlen, "delta_s = %g (tau_s %g / N %d): expected >= %g s (MROF_MIN_DELTA_S): fewer samples "
                             "per period or a longer period", g->delta_s, g->tau_s, N, MROF_MIN_DELTA_S);
  if (g->observability_index < 1 || g->observability_index > N)
    return mrof_fail(err, errlen, "observability_index = %d: must be in 1..N = %d (N below nu cannot "
                             "reconstruct the state)", g->observability_index, N);

#define X_MATRIX(key, rows, cols) CHECK_MAT(key, rows, cols);
#define X_VECTOR(key, len) CHECK_VEC(key, len);
  SB_GAINS_MATRICES(X_MATRIX)
  SB_GAINS_VECTORS(X_VECTOR)
#undef X_MATRIX
#undef X_VECTOR
  for (int i = 0; i < m; ++i) {
    if (g->delta_zeta[i] < 0) return mrof_fail(err, errlen, "delta_zeta[%d] = %g: must be >= 0", i, g->delta_zeta[i]);
    if (g->delta_o[i] < 0) return mrof_fail(err, errlen, "delta_o[%d] = %g: must be >= 0", i, g->delta_o[i]);
  }
  if (g->n_star < 1) return mrof_fail(err, errlen, "n_star = %d: must be >= 1", g->n_star);
  if (g->latch_periods < 0 || g->latch_periods > MROF_MAX_LATCH)
    return mrof_fail(err, errlen, "latch_periods = %d: expected 0 (latched at the period boundary) or 1 (one period "
                                  "later)", g->latch_periods);
  if (g->latch_periods == 0)
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < m; ++j)
        if (g->F_ahead[i][j] != 0)
          return mrof_fail(err, errlen, "F_ahead[%d][%d] = %g: must be 0 with latch_periods = 0 (no command is sent "
                                        "ahead)", i, j, g->F_ahead[i][j]);
      if (g->f0_second[i] != 0)
        return mrof_fail(err, errlen, "f0_second[%d] = %g: must be 0 with latch_periods = 0", i, g->f0_second[i]);
    }
  if (!(g->voltage_limit_v > 0)) /* also refuses NaN; +INFINITY means no limit */
    return mrof_fail(err, errlen, "voltage_limit_v = %g: must be > 0 (or no limit)", g->voltage_limit_v);

  /* PGamma_inv is applied to Sd blindly by the law: make sure it is the inverse the
   * generator claims, since a stale or hand-edited table would silently mis-scale Sd. */
  double worst = 0;
  int wi = 0, wj = 0;
  for (int i = 0; i < m; ++i) {
    double pg[MROF_MAX_M];
    for (int j = 0; j < m; ++j) {
      double s = 0;
      for (int l = 0; l < n; ++l) s += g->P[i][l] * g->Gamma_tau[l][j];
      pg[j] = s;
    }
    for (int j = 0; j < m; ++j) {
      double s = 0;
      for (int l = 0; l < m; ++l) s += pg[l] * g->PGamma_inv[l][j];
      double e = fabs(s - (i == j ? 1.0 : 0.0));
      if (isnan(e)) e = INFINITY; /* overflow in the product: as bad as it gets */
      if (e > worst) {
        worst = e;
        wi = i;
        wj = j;
      }
    }
  }
  if (!(worst <= MROF_PGAMMA_TOL))
    return mrof_fail(err, errlen,
                "PGamma_inv: P*Gamma_tau*PGamma_inv differs from the identity by %.3g at [%d][%d] "
                "(tolerance %g)", worst, wi, wj, MROF_PGAMMA_TOL);
  return 0;
}
