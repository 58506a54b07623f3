/*
 * The real-time calls allocate nothing: the law's step and the supervisor's period functions. This executable is linked with
 * -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free, so every call to those functions
 * from code linked statically into it (the controller libraries and this file) goes through the
 * counters below; they count only while `counting` is set. The instrument is checked first, so a
 * broken wrap cannot make the test pass vacuously.
 * argv[1]: the generated default gains.json (fixture controller_tables: latched one period later,
 * the step ahead, u(1) and the restart ahead), argv[2]: default_latch0 (latched at the boundary).
 */
#include "ctl_seq.h"
#include "ctl_supervisor.h"
#include "ctl_test_util.h"
#include "mrof_gains_load.h"
#include "mrof_law.h"

void *__real_malloc(size_t size);
void *__real_calloc(size_t nmemb, size_t size);
void *__real_realloc(void *ptr, size_t size);
void __real_free(void *ptr);
void *__wrap_malloc(size_t size);
void *__wrap_calloc(size_t nmemb, size_t size);
void *__wrap_realloc(void *ptr, size_t size);
void __wrap_free(void *ptr);

static volatile int counting;
static volatile unsigned long n_malloc, n_calloc, n_realloc, n_free;

void *__wrap_malloc(size_t size) {
  if (counting) ++n_malloc;
  return __real_malloc(size);
}
void *__wrap_calloc(size_t nmemb, size_t size) {
  if (counting) ++n_calloc;
  return __real_calloc(nmemb, size);
}
void *__wrap_realloc(void *ptr, size_t size) {
  if (counting) ++n_realloc;
  return __real_realloc(ptr, size);
}
void __wrap_free(void *ptr) {
  if (counting) ++n_free;
  __real_free(ptr);
}

static const char *g_path, *g0_path;
static mrof_gains_t g, g0;
static mrof_law_t law;

static unsigned long total(void) { return n_malloc + n_calloc + n_realloc + n_free; }
static void begin(void) {
  n_malloc = n_calloc = n_realloc = n_free = 0;
  counting = 1;
}
static void end(void) { counting = 0; }

static void test_counter_sees_allocations(void **state) {
  (void)state;
  begin();
  void *volatile p = malloc(64); /* volatile: the compiler may not elide the pair */
  free(p);
  void *volatile q = calloc(4, 8);
  q = realloc(q, 128);
  free(q);
  end();
  assert_int_equal(n_malloc, 1);
  assert_int_equal(n_calloc, 1);
  assert_int_equal(n_realloc, 1);
  assert_int_equal(n_free, 2);
  /* And the loader, which is allowed to allocate, is seen doing so: the wrap reaches the library. */
  char err[512];
  begin();
  const int rc = mrof_gains_load_file(g_path, NULL, &g, err, sizeof err);
  end();
  if (rc != 0) fail_msg("%s", err);
  assert_true(n_calloc + n_malloc > 0);
}

/* 10,000 periods through every path of the step: normal, saturated, reaching, re-armed, rejected
 * (NaN, Inf, range, size), plus init, reset and start. */
static void run_paths(const mrof_gains_t *t, const mrof_law_options_t *o, unsigned long *steps) {
  char err[256];
  static double y[MROF_MAX_NP];
  double x0[MROF_MAX_N];
  mrof_status_t st;
  uint64_t rng = 42;
  assert_int_equal(mrof_law_init(&law, t, o, err, sizeof err), 0);
  for (int j = 0; j < t->n; ++j) x0[j] = 1e-3 * (j + 1);
  (void)mrof_law_start(&law, x0, (size_t)t->n, &st);
  for (int k = 1; k <= 10000; ++k) {
    for (int j = 0; j < t->Np; ++j) y[j] = (k % 97 == 0 ? 50.0 : 1.0) * (test_urand(&rng) - 0.5);
    size_t ny = (size_t)t->Np;
    switch (k % 211) {
      case 3: y[0] = NAN; break;
      case 5: y[t->Np - 1] = INFINITY; break;
      case 7: y[1 % t->Np] = 2e4; break;
      case 11: ny = (size_t)t->Np - 1; break;
      case 13: (void)mrof_law_step(&law, NULL, ny, &st); break;
      case 17: mrof_law_reset(&law); (void)mrof_law_start(&law, NULL, 0, &st); break;
      default: break;
    }
    (void)mrof_law_step(&law, y, ny, &st);
    ++*steps;
  }
}

/* Both generated tables: latched one period later (default) and at the boundary (default_latch0). */
static void load_tables(void) {
  char err[512];
  if (mrof_gains_load_file(g_path, NULL, &g, err, sizeof err) != 0) fail_msg("%s", err);
  if (mrof_gains_load_file(g0_path, NULL, &g0, err, sizeof err) != 0) fail_msg("%s", err);
  assert_int_equal(g.latch_periods, 1);
  assert_int_equal(g0.latch_periods, 0);
}

static void test_step_allocates_nothing(void **state) {
  (void)state;
  load_tables();
  static mrof_gains_t tiny;
  tiny_table(&tiny);
  tiny.voltage_limit_v = 3.0;
  mrof_law_options_t o;
  mrof_law_options_default(&o);
  o.rearm = MROF_REARM_ON;
  unsigned long steps = 0;
  begin();
  run_paths(&g, NULL, &steps);  /* the generated MIMO table, 200 V limit */
  run_paths(&g, &o, &steps);    /* with re-arming */
  run_paths(&g0, &o, &steps);   /* latched at the boundary */
  run_paths(&tiny, &o, &steps); /* SISO, re-arming, a low limit */
  end();
  assert_int_equal(steps, 40000);
  if (total() != 0)
    fail_msg("the law allocated during %lu steps: malloc %lu, calloc %lu, realloc %lu, free %lu", steps,
             n_malloc, n_calloc, n_realloc, n_free);
}

/* The supervisor's period functions (ctl_supervisor.h) on both clocks: start requests, periods in
 * sequence, repeats, stale and rejected periods, gaps, new counts (restarts from the outputs),
 * timeouts into FAULT and a stall, the backlog queue and the last word. */
static ctl_sup_t sup;
static ctl_sup_queue_t q;
static ctl_in_t in;
static int64_t now_ns(void) { static int64_t t; return t += 1000; }
static void run_supervisor(const mrof_gains_t *t, bool realtime, unsigned long *calls) {
  char err[256];
  const ctl_sup_opts_t o = {.realtime = realtime, .source_monotonic = true, .fault_after = 3, .out_gain = 0.5,
                            .clock_ns = now_ns};
  assert_int_equal(ctl_sup_init(&sup, t, NULL, &o, err, sizeof err), 0);
  ctl_out_t out;
  uint64_t rng = 7;
  int64_t k = 0, clock = 0;
  memset(&in, 0, sizeof in);
  in.period = -1;
  begin();
  ctl_sup_rt_begin(&sup, clock);
  (void)ctl_sup_on_input(&sup, &in, clock, &out);
  for (int i = 0; i < 10000; ++i, ++*calls) {
    clock += 1000000;
    if (i % 50 == 7) { /* the data stops for a while */
      for (int j = 0; j < 5; ++j) (void)ctl_sup_on_timeout(&sup, clock + j * 3000000, &out);
      k += 5;
    }
    in.period = i % 97 == 3 ? k - 3 : k; /* now and then a stale one */
    in.seq = i % 89 == 5 ? CTL_SEQ_RESTART : i % 13 == 4 ? CTL_SEQ_REPEAT : CTL_SEQ_NEXT;
    if (in.seq == CTL_SEQ_REPEAT) in.period = k - 1;
    in.arrival_ns = clock;
    in.deadline_ns = clock + 100000;
    in.nvalues = t->Np;
    in.nactuators = (int16_t)t->m;
    in.applied_period = out.period;
    for (int j = 0; j < t->m; ++j) in.applied[j] = out.out_volts[j];
    for (int j = 0; j < t->Np; ++j) in.y[j] = (i % 61 == 9 ? 3e4 : 1.0) * (test_urand(&rng) - 0.5);
    ctl_sup_queue_clear(&q);
    ctl_sup_queue_add(&sup, &q, &in);
    if (i % 31 == 2) ctl_sup_queue_add(&sup, &q, &in);
    (void)ctl_sup_on_input(&sup, &q.data, clock + 500, &out);
    if (in.seq != CTL_SEQ_REPEAT) ++k;
  }
  ctl_sup_shutdown(&sup, &out);
  end();
  assert_true(sup.faults > 0 && sup.stale > 0 && sup.missed > 0);
}

static void test_supervisor_allocates_nothing(void **state) {
  (void)state;
  load_tables();
  unsigned long calls = 0, allocs = 0;
  const mrof_gains_t *tables[] = {&g, &g0};
  for (int t = 0; t < 2; ++t)
    for (int realtime = 0; realtime <= 1; ++realtime) {
      run_supervisor(tables[t], realtime, &calls);
      allocs += total();
    }
  assert_int_equal(calls, 40000);
  if (allocs != 0)
    fail_msg("the supervisor allocated during %lu periods: malloc %lu, calloc %lu, realloc %lu, free %lu", calls,
             n_malloc, n_calloc, n_realloc, n_free);
}

int main(int argc, char **argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: %s GAINS.JSON GAINS_LATCH0.JSON\n", argv[0]);
    return 2;
  }
  g_path = argv[1];
  g0_path = argv[2];
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_counter_sees_allocations),
      cmocka_unit_test(test_step_allocates_nothing),
      cmocka_unit_test(test_supervisor_allocates_nothing),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
