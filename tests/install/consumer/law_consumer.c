/*
 * An outside program on the installed law: loads GAINS.JSON with mrof_gains_load_file, runs
 * mrof_law_start and PERIODS steps on a deterministic sensor sequence (small: no clamping), and
 * checks every command against the law's formula written out here from the table's own matrices:
 *   S(k) = S_y y_k + S_u u(k-1),  u(k) = F_y y_k + F_u u(k-1) + f0 + PGamma_inv Sd(k+1), or latched
 *   one period later (latch_periods 1, after u(1) from mrof_law_start_next)
 *   u(k+1) = F_y y_k + F_u u(k-1) + F_ahead u(k) + f0 + PGamma_inv Sd(k+2)
 * (Sd as the law reports it), relative to 1e-12 of the largest term. Prints the largest
 * deviation; exit 0 when within tolerance, 1 otherwise, 2 on a usage or load error.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "mrof_gains_load.h"
#include "mrof_law.h"

static mrof_gains_t G;
static mrof_law_t L;

int main(int argc, char **argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: law_consumer GAINS.JSON PERIODS\n");
    return 2;
  }
  char err[512];
  if (mrof_gains_load_file(argv[1], NULL, &G, err, sizeof err) != 0) {
    fprintf(stderr, "law_consumer: %s\n", err);
    return 2;
  }
  mrof_law_options_t opt;
  mrof_law_options_default(&opt);
  if (mrof_law_init(&L, &G, &opt, err, sizeof err) != 0) {
    fprintf(stderr, "law_consumer: %s\n", err);
    return 2;
  }
  const int m = G.m, Np = G.Np, periods = atoi(argv[2]);
  mrof_status_t st;
  if (mrof_law_start(&L, NULL, 0, &st) != 0) return fprintf(stderr, "law_consumer: start refused\n"), 1;
  /* u_prev: the echo u(k-1); u_ahead: latched one period later, the command sent for period k */
  double u_prev[MROF_MAX_M], u_ahead[MROF_MAX_M] = {0}, y[MROF_MAX_NP], worst = 0;
  for (int i = 0; i < m; ++i) u_prev[i] = st.u[i];
  if (G.latch_periods) {
    if (mrof_law_start_next(&L, &st) != 0) return fprintf(stderr, "law_consumer: u(1) refused\n"), 1;
    for (int i = 0; i < m; ++i) u_ahead[i] = st.u[i];
  }
  for (int k = 1; k <= periods; ++k) {
    for (int j = 0; j < Np; ++j) y[j] = 1e-3 * sin(0.37 * k + 0.11 * j);
    if (mrof_law_step(&L, y, (size_t)Np, &st) != 0) return fprintf(stderr, "law_consumer: step %d refused\n", k), 1;
    for (int i = 0; i < m; ++i) {
      double s = 0, u = G.f0[i], scale = fabs(G.f0[i]);
      for (int j = 0; j < Np; ++j) {
        s += G.S_y[i][j] * y[j];
        u += G.F_y[i][j] * y[j];
        scale = fmax(scale, fabs(G.F_y[i][j] * y[j]));
      }
      for (int j = 0; j < m; ++j) {
        s += G.S_u[i][j] * u_prev[j];
        u += G.F_u[i][j] * u_prev[j] + G.F_ahead[i][j] * u_ahead[j] + G.PGamma_inv[i][j] * st.Sd_next[j];
        scale = fmax(scale, fmax(fabs(G.F_u[i][j] * u_prev[j]), fabs(G.PGamma_inv[i][j] * st.Sd_next[j])));
        scale = fmax(scale, fabs(G.F_ahead[i][j] * u_ahead[j]));
      }
      const double du = fabs(u - st.u_demand[i]) / fmax(scale, 1e-300);
      const double ds = fabs(s - st.S[i]) / fmax(fabs(s), 1e-300);
      worst = fmax(worst, fmax(du, ds));
    }
    for (int i = 0; i < m; ++i) {
      if (G.latch_periods) { /* the one held over the next period was sent one step ago */
        u_prev[i] = u_ahead[i];
        u_ahead[i] = st.u[i];
      } else {
        u_prev[i] = st.u[i];
      }
    }
  }
  printf("law_consumer: %s: %d periods, m %d, Np %d, latch_periods %d: largest deviation from the formula %.2e "
         "(tolerance 1e-12)\n", argv[1], periods, m, Np, G.latch_periods, worst);
  return worst <= 1e-12 ? 0 : 1;
}
