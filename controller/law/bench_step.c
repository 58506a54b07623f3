/*
 * bench_step - times mrof_law_step on a gain table.
 *
 *   bench_step [--machine] GAINS.JSON [CALLS]     (default 200000 calls)
 *
 * Each call is timed on its own with clock_gettime(CLOCK_MONOTONIC); the cost of an empty timing
 * pair is measured the same way and reported, and subtracted in the "net" figures. The inputs
 * cycle through a pool of pseudo-random bounded sample vectors so that the branch predictor and
 * caches see varied data, as in a loop. As an anchor, the same multiply-adds done plainly (a
 * 2m x (Np + m) matrix, [F_y F_u; S_y S_u], times [y; u]) are timed the same way: the step's
 * arithmetic without its checks, reaching law and saturation. --machine prints one line of
 * key=value pairs instead of the table (for tools/run_bench.sh). Exit status 0 on success, 1 on
 * bad arguments or a table the loader refuses, 2 on a clock failure.
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mrof_gains_load.h"
#include "mrof_law.h"

#define POOL 1024

static int64_t now_ns(void) {
  struct timespec ts;
  if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
    fprintf(stderr, "bench_step: clock_gettime(CLOCK_MONOTONIC): %s\n", strerror(errno));
    exit(2);
  }
  return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static int cmp_i64(const void *a, const void *b) {
  const int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
  return (x > y) - (x < y);
}

static int64_t quantile(const int64_t *sorted, size_t n, double q) {
  size_t i = (size_t)(q * (double)(n - 1) + 0.5);
  return sorted[i < n ? i : n - 1];
}

static void report(const char *what, int64_t *t, size_t n, int64_t overhead) {
  double mean = 0;
  for (size_t i = 0; i < n; ++i) mean += (double)t[i];
  mean /= (double)n;
  const int64_t med = quantile(t, n, 0.5), p99 = quantile(t, n, 0.99), p999 = quantile(t, n, 0.999);
  printf("%-9s median %5lld ns  p99 %5lld ns  p99.9 %6lld ns  max %8lld ns  mean %8.1f ns", what,
         (long long)med, (long long)p99, (long long)p999, (long long)t[n - 1], mean);
  if (overhead >= 0)
    printf("  | net of timer: median %lld ns, p99 %lld ns", (long long)(med - overhead),
           (long long)(p99 - overhead));
  printf("\n");
}

/* The anchor: out = A x for a rows x cols row-major matrix, kept out of line so that it is timed
 * as a call, like the step. */
__attribute__((noinline)) static void matvec(const double *A, int rows, int cols, const double *x, double *out) {
  for (int i = 0; i < rows; ++i) {
    const double *a = A + (size_t)i * (size_t)cols;
    double s = 0.0;
    for (int j = 0; j < cols; ++j) s += a[j] * x[j];
    out[i] = s;
  }
}

static uint64_t rng = 0x9e3779b97f4a7c15ull;
static double urand(void) { /* xorshift64*: reproducible, no libc state */
  rng ^= rng >> 12;
  rng ^= rng << 25;
  rng ^= rng >> 27;
  return (double)((rng * 0x2545f4914f6cdd1dull) >> 11) * (1.0 / 9007199254740992.0);
}

int main(int argc, char **argv) {
  int machine = 0;
  const char *pos[2] = {NULL, NULL};
  int npos = 0;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--machine")) machine = 1;
    else if (npos < 2) pos[npos++] = argv[i];
    else npos = 3;
  }
  if (npos < 1 || npos > 2) {
    fprintf(stderr, "usage: %s [--machine] GAINS.JSON [CALLS]\n", argv[0]);
    return 1;
  }
  size_t calls = 200000;
  if (npos == 2) {
    char *end = NULL;
    const unsigned long long c = strtoull(pos[1], &end, 10);
    if (!end || *end || c < 100) {
      fprintf(stderr, "bench_step: CALLS must be an integer >= 100, got \"%s\"\n", pos[1]);
      return 1;
    }
    calls = (size_t)c;
  }
  static mrof_gains_t gains; /* large: keep it off the stack */
  static mrof_law_t law;
  char err[512];
  if (mrof_gains_load_file(pos[0], NULL, &gains, err, sizeof err) != 0) {
    fprintf(stderr, "bench_step: %s\n", err);
    return 1;
  }
  if (mrof_law_init(&law, &gains, NULL, err, sizeof err) != 0) {
    fprintf(stderr, "bench_step: mrof_law_init: %s\n", err);
    return 1;
  }
  const int Np = gains.Np, m = gains.m;
  static double pool[POOL][MROF_MAX_NP + MROF_MAX_M];
  for (int i = 0; i < POOL; ++i)
    for (int j = 0; j < Np + m; ++j) pool[i][j] = 2.0 * urand() - 1.0; /* +-1 V sensor signals */

  /* the anchor's matrix: the table's own gains, in the order the step reads them */
  const int arows = 2 * m, acols = Np + m;
  static double A[2 * MROF_MAX_M * (MROF_MAX_NP + MROF_MAX_M)];
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < Np; ++j) {
      A[(size_t)(2 * i) * (size_t)acols + (size_t)j] = gains.F_y[i][j];
      A[(size_t)(2 * i + 1) * (size_t)acols + (size_t)j] = gains.S_y[i][j];
    }
    for (int j = 0; j < m; ++j) {
      A[(size_t)(2 * i) * (size_t)acols + (size_t)(Np + j)] = gains.F_u[i][j];
      A[(size_t)(2 * i + 1) * (size_t)acols + (size_t)(Np + j)] = gains.S_u[i][j];
    }
  }

  int64_t *t_step = malloc(calls * sizeof *t_step), *t_empty = malloc(calls * sizeof *t_empty),
          *t_mv = malloc(calls * sizeof *t_mv);
  if (!t_step || !t_empty || !t_mv) {
    fprintf(stderr, "bench_step: out of memory for %zu samples\n", calls);
    return 1;
  }
  mrof_status_t st;
  (void)mrof_law_start(&law, NULL, 0, &st);
  double sink = 0, out[2 * MROF_MAX_M];
  size_t rejected = 0;
  for (size_t i = 0; i < calls / 10; ++i) /* warm-up: caches, frequency ramp */
    if (mrof_law_step(&law, pool[i % POOL], (size_t)Np, &st) != 0) ++rejected;
  for (size_t i = 0; i < calls; ++i) {
    const int64_t a = now_ns();
    const int64_t b = now_ns();
    t_empty[i] = b - a;
  }
  for (size_t i = 0; i < calls; ++i) {
    const double *y = pool[i % POOL];
    const int64_t a = now_ns();
    const int rc = mrof_law_step(&law, y, (size_t)Np, &st);
    const int64_t b = now_ns();
    t_step[i] = b - a;
    if (rc != 0) ++rejected;
    sink += st.u[0];
  }
  for (size_t i = 0; i < calls / 10; ++i) matvec(A, arows, acols, pool[i % POOL], out);
  for (size_t i = 0; i < calls; ++i) {
    const double *x = pool[i % POOL];
    const int64_t a = now_ns();
    matvec(A, arows, acols, x, out);
    const int64_t b = now_ns();
    t_mv[i] = b - a;
    sink += out[0];
  }
  qsort(t_empty, calls, sizeof *t_empty, cmp_i64);
  qsort(t_step, calls, sizeof *t_step, cmp_i64);
  qsort(t_mv, calls, sizeof *t_mv, cmp_i64);
  const int64_t overhead = quantile(t_empty, calls, 0.5);
  if (machine) {
    printf("n=%d m=%d p=%d N=%d Np=%d calls=%zu rejected=%zu timer_median_ns=%lld "
           "step_median_ns=%lld step_p99_ns=%lld step_net_median_ns=%lld step_net_p99_ns=%lld "
           "matvec_rows=%d matvec_cols=%d matvec_median_ns=%lld matvec_p99_ns=%lld matvec_net_median_ns=%lld "
           "matvec_net_p99_ns=%lld checksum=%g\n",
           gains.n, m, gains.p, gains.N, Np, calls, rejected, (long long)overhead,
           (long long)quantile(t_step, calls, 0.5), (long long)quantile(t_step, calls, 0.99),
           (long long)(quantile(t_step, calls, 0.5) - overhead), (long long)(quantile(t_step, calls, 0.99) - overhead),
           arows, acols, (long long)quantile(t_mv, calls, 0.5), (long long)quantile(t_mv, calls, 0.99),
           (long long)(quantile(t_mv, calls, 0.5) - overhead), (long long)(quantile(t_mv, calls, 0.99) - overhead),
           sink);
  } else {
    printf("bench_step: %s: n = %d, m = %d, p = %d, N = %d (N*p = %d), %zu calls, %zu rejected, "
           "%llu saturated periods\n", pos[0], gains.n, m, gains.p, gains.N, Np, calls, rejected,
           (unsigned long long)st.saturated_count);
    report("timer", t_empty, calls, -1);
    report("step", t_step, calls, overhead);
    report("matvec", t_mv, calls, overhead);
    printf("(matvec: the step's multiply-adds alone, a %d x %d matrix times a vector; checksum %g; "
           "target: step median under 200 ns)\n", arows, acols, sink);
  }
  free(t_step);
  free(t_empty);
  free(t_mv);
  return rejected ? 1 : 0;
}
