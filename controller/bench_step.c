/*
 * bench_step - times mrof_law_step on a gain table.
 *
 *   bench_step GAINS.JSON [CALLS]     (default 200000 calls)
 *
 * Each call is timed on its own with clock_gettime(CLOCK_MONOTONIC); the cost of an empty timing
 * pair is measured the same way and reported, and subtracted in the "net" figures. The inputs
 * cycle through a pool of pseudo-random bounded sample vectors so that the branch predictor and
 * caches see varied data, as in a loop. Exit status 0 on success, 1 on bad arguments or a table
 * the loader refuses, 2 on a clock failure.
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
  qsort(t, n, sizeof *t, cmp_i64);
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

static uint64_t rng = 0x9e3779b97f4a7c15ull;
static double urand(void) { /* xorshift64*: reproducible, no libc state */
  rng ^= rng >> 12;
  rng ^= rng << 25;
  rng ^= rng >> 27;
  return (double)((rng * 0x2545f4914f6cdd1dull) >> 11) * (1.0 / 9007199254740992.0);
}

int main(int argc, char **argv) {
  if (argc < 2 || argc > 3) {
    fprintf(stderr, "usage: %s GAINS.JSON [CALLS]\n", argv[0]);
    return 1;
  }
  size_t calls = 200000;
  if (argc == 3) {
    char *end = NULL;
    const unsigned long long c = strtoull(argv[2], &end, 10);
    if (!end || *end || c < 100) {
      fprintf(stderr, "bench_step: CALLS must be an integer >= 100, got \"%s\"\n", argv[2]);
      return 1;
    }
    calls = (size_t)c;
  }
  static mrof_gains_t gains; /* large: keep it off the stack */
  static mrof_law_t law;
  char err[512];
  if (mrof_gains_load_file(argv[1], NULL, &gains, err, sizeof err) != 0) {
    fprintf(stderr, "bench_step: %s\n", err);
    return 1;
  }
  if (mrof_law_init(&law, &gains, NULL, err, sizeof err) != 0) {
    fprintf(stderr, "bench_step: mrof_law_init: %s\n", err);
    return 1;
  }
  const int Np = gains.Np;
  static double pool[POOL][MROF_MAX_NP];
  for (int i = 0; i < POOL; ++i)
    for (int j = 0; j < Np; ++j) pool[i][j] = 2.0 * urand() - 1.0; /* +-1 V sensor signals */

  int64_t *t_step = malloc(calls * sizeof *t_step), *t_empty = malloc(calls * sizeof *t_empty);
  if (!t_step || !t_empty) {
    fprintf(stderr, "bench_step: out of memory for %zu samples\n", calls);
    return 1;
  }
  mrof_status_t st;
  (void)mrof_law_start(&law, NULL, 0, &st);
  double sink = 0;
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
  printf("bench_step: %s: n = %d, m = %d, p = %d, N = %d (N*p = %d), %zu calls, %zu rejected, "
         "%llu saturated periods\n", argv[1], gains.n, gains.m, gains.p, gains.N, Np, calls, rejected,
         (unsigned long long)st.saturated_count);
  report("timer", t_empty, calls, -1);
  const int64_t overhead = quantile(t_empty, calls, 0.5);
  report("step", t_step, calls, overhead);
  printf("(checksum %g; target: median under 200 ns)\n", sink);
  free(t_step);
  free(t_empty);
  return rejected ? 1 : 0;
}
