/* Helpers shared by the controller tests (header-only: each test is one executable). */
#ifndef SMARTBEAM_CTL_TEST_UTIL_H
#define SMARTBEAM_CTL_TEST_UTIL_H

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* cmocka needs these before its header. */
#include <setjmp.h>
#include <cmocka.h>

#include "mrof_gains.h"

/* cmocka 1.1 compares only floats; the law needs doubles with a stated tolerance. */
#define ASSERT_NEAR(a, b, tol)                                                                  \
  do {                                                                                          \
    const double a_ = (a), b_ = (b), t_ = (tol);                                                \
    if (!(fabs(a_ - b_) <= t_))                                                                 \
      fail_msg("%s = %.17g, expected %s = %.17g (|diff| %.3g > tolerance %.3g)", #a, a_, #b, b_, \
               fabs(a_ - b_), t_);                                                              \
  } while (0)

/* Substring check with the full message shown on failure. */
#define ASSERT_CONTAINS(haystack, needle)                                                    \
  do {                                                                                       \
    const char *h_ = (haystack), *n_ = (needle);                                             \
    if (!h_ || !strstr(h_, n_)) fail_msg("message \"%s\" does not contain \"%s\"", h_ ? h_ : "(null)", n_); \
  } while (0)

/*
 * A tiny table: n = 2, m = 1, p = 1, N = 2, with round numbers so that the expected voltages
 * can be worked out by hand in the tests. It is not the discretisation of a physical plant; only
 * the parts the law uses matter, and P Gamma_tau PGamma_inv = 0.5 * 2 = 1 holds exactly.
 *   S    = 0.25 y0 + 0.5 y1 + 1.0 u(k-1)
 *   u(k) = 1.0 y0 - 2.0 y1 + 0.5 u(k-1) + 0.1 + 2 Sd(k+1)
 *   u(0) = -1.0 x0_0 + 0.5 x0_1 + 0.2 + 2 Sd(1),   S(0) = x0_0
 *   delta = 0.0625 + 0.0625, so 2 delta = 0.25 (binary fractions: ratios |S0|/(2 delta) exact)
 *   n_star = 4, no voltage limit, rearm off.
 */
static inline void tiny_table(mrof_gains_t *g) {
  memset(g, 0, sizeof *g);
  memset(g->model_sha256, '0', MROF_SHA256_HEX);
  memset(g->config_sha256, '1', MROF_SHA256_HEX);
  g->structure = MROF_STRUCTURE_SISO;
  g->n = 2;
  g->m = 1;
  g->p = 1;
  g->N = 2;
  g->Np = 2;
  strcpy(g->actuators[0], "A1");
  strcpy(g->sensors[0], "S1");
  g->tau_s = 1e-3;
  g->delta_s = 5e-4;
  g->observability_index = 2;
  g->Phi_tau[0][0] = 1.0;
  g->Phi_tau[0][1] = 0.1;
  g->Phi_tau[1][1] = 1.0;
  g->Gamma_tau[0][0] = 0.5;
  g->Gamma_tau[1][0] = 1.0;
  g->C0[0][0] = 1.0;
  g->C0[1][1] = 1.0;
  g->D0[1][0] = 0.5;
  g->Ly[0][0] = 1.0;
  g->Ly[1][1] = 1.0;
  g->Lu[1][0] = 0.5;
  g->P[0][0] = 1.0;
  g->PGamma_inv[0][0] = 2.0;
  g->F_y[0][0] = 1.0;
  g->F_y[0][1] = -2.0;
  g->F_u[0][0] = 0.5;
  g->F_x[0][0] = -1.0;
  g->F_x[0][1] = 0.5;
  g->S_y[0][0] = 0.25;
  g->S_y[0][1] = 0.5;
  g->S_u[0][0] = 1.0;
  g->f0[0] = 0.1;
  g->f0_first[0] = 0.2;
  g->delta_zeta[0] = 0.0625;
  g->delta_o[0] = 0.0625;
  g->n_star = 4;
  g->rearm = false;
  g->voltage_limit_v = INFINITY;
}

/* Reads a whole file into a NUL-terminated heap buffer (caller frees); NULL on failure. */
static inline char *read_text_file(const char *path, size_t *len_out) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  char *buf = NULL;
  size_t len = 0, cap = 0;
  for (;;) {
    if (len + 4096 + 1 > cap) {
      cap = (cap ? 2 * cap : 65536);
      char *nb = realloc(buf, cap);
      if (!nb) {
        free(buf);
        fclose(f);
        return NULL;
      }
      buf = nb;
    }
    const size_t got = fread(buf + len, 1, cap - len - 1, f);
    len += got;
    if (got == 0) break;
  }
  const int bad = ferror(f);
  fclose(f);
  if (bad) {
    free(buf);
    return NULL;
  }
  buf[len] = '\0';
  if (len_out) *len_out = len;
  return buf;
}

/* xorshift64*: deterministic across platforms, uniform in [0, 1). */
static inline double test_urand(uint64_t *s) {
  *s ^= *s >> 12;
  *s ^= *s << 25;
  *s ^= *s >> 27;
  return (double)((*s * 0x2545f4914f6cdd1dull) >> 11) * (1.0 / 9007199254740992.0);
}

#endif
