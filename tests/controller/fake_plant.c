/*
 * fake_plant - a lockstep test peer for beamctl. It simulates the sampled beam at the period
 * level with the gain table's own exact matrices (x(k+1) = Phi_tau x(k) + Gamma_tau u(k),
 * y_{k+1} = C0 x(k) + D0 u(k)), publishes each period's samples, waits for the command, and
 * checks it bit for bit against an in-process copy of the law fed the same samples.
 *
 * usage: fake_plant GAINS URL SCENARIO CTL_PID
 *   basic   300 periods from a displaced state: commands identical, the vibration decays
 *   fault   as basic, but the plant goes silent for 10 periods' worth of controller timeouts:
 *           the controller must answer with the safe output and FAULT, then restart
 *   sample  per-sample input with one duplicated and one missing sample
 *   realtime  beamctl on its realtime clock, batches paced at tau, a 40-period silence
 *   garbage   random, truncated and wrong-sized messages, then a non-finite batch
 * At the end it sends SIGTERM to CTL_PID and expects a last command flagged SHUTDOWN at 0 V.
 * Prints "N passed, M failed" and exits non-zero on any failure.
 */
#define _GNU_SOURCE
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mrof_gains_load.h"
#include "mrof_law.h"
#include "sb_transport.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_controller_status_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"

static mrof_gains_t G;
static mrof_law_t ref;
static int passed, failed;
#define CHECK(cond, ...)                     \
  do {                                       \
    if (cond) {                              \
      passed++;                              \
    } else {                                 \
      failed++;                              \
      printf("FAIL: " __VA_ARGS__);          \
      printf("\n");                          \
    }                                        \
  } while (0)

/* The table's own exact period-level model: the samples of a period, y = C0 x + D0 u, and the
 * state one period later, x <- Phi_tau x + Gamma_tau u. */
static void sample_period(const double *x, const double *u, double *y) {
  for (int r = 0; r < G.Np; ++r) {
    double acc = 0;
    for (int c = 0; c < G.n; ++c) acc += G.C0[r][c] * x[c];
    for (int c = 0; c < G.m; ++c) acc += G.D0[r][c] * u[c];
    y[r] = acc;
  }
}
static void advance(double *x, const double *u) {
  double xn[MROF_MAX_N];
  for (int r = 0; r < G.n; ++r) {
    double acc = 0;
    for (int c = 0; c < G.n; ++c) acc += G.Phi_tau[r][c] * x[c];
    for (int c = 0; c < G.m; ++c) acc += G.Gamma_tau[r][c] * u[c];
    xn[r] = acc;
  }
  memcpy(x, xn, sizeof(double) * (size_t)G.n);
}
/* The in-process law restarted as beamctl restarts: from x0 = Ly y + Lu u_held, with u_held the
 * 0 V safe output the plant held (same summation order, so the results are bit-identical). */
static void restart_ref(const double *y, mrof_status_t *st) {
  double x0[MROF_MAX_N];
  for (int r = 0; r < G.n; ++r) {
    double acc = 0;
    for (int j = 0; j < G.Np; ++j) acc += G.Ly[r][j] * y[j];
    for (int j = 0; j < G.m; ++j) acc += G.Lu[r][j] * 0.0;
    x0[r] = acc;
  }
  mrof_law_start(&ref, x0, (size_t)G.n, st);
}

static int64_t mono_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

static smartbeam_actuator_cmd_t last_cmd;
static double last_volts[MROF_MAX_M];
static int have_cmd;
static smartbeam_controller_status_t last_status;
static int have_status;

static FILE *dump;  /* FAKE_PLANT_DUMP=FILE: every command received, 17 digits (determinism tests) */

static void on_cmd(const char *ch, const void *data, size_t len, void *u) {
  (void)ch; (void)u;
  smartbeam_actuator_cmd_t m;
  if (smartbeam_actuator_cmd_t_decode(data, 0, (int)len, &m) < 0) return;
  if (dump) {
    fprintf(dump, "%lld %lld %d", (long long)m.period, (long long)m.answers, m.flags);
    for (int i = 0; i < m.nchannels; ++i) fprintf(dump, " %.17g", m.volts[i]);
    fprintf(dump, "\n");
  }
  last_cmd = m;
  for (int i = 0; i < m.nchannels && i < MROF_MAX_M; ++i) last_volts[i] = m.volts[i];
  last_cmd.volts = last_volts;
  smartbeam_actuator_cmd_t_decode_cleanup(&m);
  have_cmd = 1;
}
static void on_status(const char *ch, const void *data, size_t len, void *u) {
  (void)ch; (void)u;
  smartbeam_controller_status_t m;
  if (smartbeam_controller_status_t_decode(data, 0, (int)len, &m) < 0) return;
  last_status = m;
  smartbeam_controller_status_t_decode_cleanup(&m);
  last_status.sliding = last_status.sd = last_status.band = last_status.demanded_volts = NULL;
  last_status.n_star = NULL;
  have_status = 1;
}
static uint8_t enc[65536];

/* Milliseconds since t0 (CLOCK_MONOTONIC). */
static int ms_since(const struct timespec *t0) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (int)((t.tv_sec - t0->tv_sec) * 1000 + (t.tv_nsec - t0->tv_nsec) / 1000000);
}

/* Waits up to ms for a new command for `period` (any period when period < 0). */
static int wait_cmd(sb_tp_t *l, int64_t period, int ms) {
  struct timespec t0;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  have_cmd = 0;
  for (;;) {
    const int el = ms_since(&t0);
    if (el >= ms) return 0;
    sb_tp_handle(l, ms - el);
    if (have_cmd && (period < 0 || last_cmd.period == period)) return 1;
    have_cmd = 0;
  }
}

/* Waits up to ms for a status message of command `period`. Status travels apart from the
 * command (through beamctl's I/O thread), so it may arrive after the next command. */
static int wait_status(sb_tp_t *l, int64_t period, int ms) {
  struct timespec t0;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  if (have_status && last_status.period == period) return 1;
  for (;;) {
    const int el = ms_since(&t0);
    if (el >= ms) return 0;
    sb_tp_handle(l, ms - el);
    if (have_status && last_status.period == period) return 1;
  }
}

static void publish_batch(sb_tp_t *l, int64_t period, const double *y, int nvalues) {
  smartbeam_sensor_batch_t b = {.schema = SMARTBEAM_SENSOR_BATCH_T_SCHEMA, .period = period,
                                .first_sample = period * G.N, .dt_ns = (int32_t)llround(G.delta_s * 1e9),
                                .nsamples = (int16_t)(nvalues ? G.N : 0), .nchannels = (int16_t)(nvalues ? G.p : 0),
                                .nvalues = nvalues, .volts = (double *)y};
  const int n = smartbeam_sensor_batch_t_encode(enc, 0, sizeof enc, &b);
  if (n > 0) sb_tp_publish(l, "BEAM_SENSORS", enc, (size_t)n);
}

static void publish_samples(sb_tp_t *l, int64_t period, const double *y, int skip_j, int dup_j) {
  for (int j = 0; j < G.N; ++j) {
    if (j == skip_j) continue;
    smartbeam_sensor_sample_t s = {.schema = SMARTBEAM_SENSOR_SAMPLE_T_SCHEMA, .sample = period * G.N + j,
                                   .nchannels = (int16_t)G.p, .volts = (double *)(y + j * G.p)};
    const int n = smartbeam_sensor_sample_t_encode(enc, 0, sizeof enc, &s);
    if (n > 0) sb_tp_publish(l, "BEAM_SAMPLES", enc, (size_t)n);
    if (n > 0 && j == dup_j) sb_tp_publish(l, "BEAM_SAMPLES", enc, (size_t)n);
  }
}

static double norm(const double *x, int n) {
  double s = 0;
  for (int i = 0; i < n; ++i) s += x[i] * x[i];
  return sqrt(s);
}

/* Realtime: publish one batch per tau of wall-clock time, go silent for 40 periods, resume.
 * The controller must fall back to the safe output and FAULT while the data is missing, and
 * control again soon after it returns. Limits are generous: this checks behaviour, not timing. */
static int realtime_scenario(sb_tp_t *l, pid_t ctl) {
  const int n = G.n, m = G.m, Np = G.Np, K = 1500, p0 = 600, p1 = 640;
  const int64_t tau = (int64_t)llround(G.tau_s * 1e9), t0 = mono_ns() + 50 * tau;
  double x[MROF_MAX_N] = {0}, u[MROF_MAX_M] = {0}, y[MROF_MAX_NP];
  for (int i = 0; i < n / 2; ++i) x[i] = 1e-7 / (1 + i);
  int law_cmds = 0, all_cmds = 0, k_fault = -1, k_back = -1;
  for (int k = 0; k < K; ++k) {
    const struct timespec ts = {.tv_sec = (t0 + (int64_t)(k + 1) * tau) / 1000000000,
                                .tv_nsec = (t0 + (int64_t)(k + 1) * tau) % 1000000000};
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
    const int silent = k >= p0 && k < p1;
    if (!silent) {
      sample_period(x, u, y);
      publish_batch(l, k, y, Np);
    }
    have_cmd = 0;
    while (sb_tp_handle(l, 0) > 0) {
      if (!have_cmd) continue;
      have_cmd = 0;
      all_cmds++;
      const int safe = last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE;
      if (!safe && k < p0) law_cmds++;
      if (silent && k_fault < 0 && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_FAULT) && safe) k_fault = k;
      if (k >= p1 && k_back < 0 && !safe) k_back = k;
      memcpy(u, last_cmd.volts, sizeof(double) * m);  /* applied on arrival, like a DAQ */
    }
    advance(x, u);
  }
  printf("  realtime: %d commands, %d of %d periods before the pause from the law; FAULT %d periods into the pause, "
         "control %d periods after it\n", all_cmds, law_cmds, p0, k_fault - p0, k_back - p1);
  CHECK(law_cmds > p0 / 2, "most periods before the pause should be controlled (%d of %d)", law_cmds, p0);
  CHECK(k_fault >= 0 && k_fault - p0 <= 20, "safe FAULT output did not follow the missing data");
  CHECK(k_back >= 0 && k_back - p1 <= 20, "control did not resume after the data returned");
  kill(ctl, SIGTERM);
  int shutdown = 0;
  for (int w = 0; w < 30 && !shutdown; ++w)
    if (wait_cmd(l, -1, 100) && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN)) shutdown = 1;
  CHECK(shutdown, "no SHUTDOWN command after SIGTERM");
  return 0;
}

static int cmp_i64(const void *a, const void *b) {
  const int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
  return x < y ? -1 : x > y;
}

/* Bench: a lockstep run of K periods; for each, the time from publishing the batch to receiving
 * the command (the plant-controller round trip, through both of beamctl's threads), and the
 * periods per second of the whole loop. Prints figures; fails only if the loop stops. */
static int bench_scenario(sb_tp_t *l, pid_t ctl, int K) {
  int64_t *rtt = calloc((size_t)K, sizeof *rtt);
  double y[MROF_MAX_NP] = {0};
  int got = 0;
  for (int tries = 0; tries < 50 && !got; ++tries) {
    publish_batch(l, -1, NULL, 0);
    got = wait_cmd(l, 0, 100);
  }
  CHECK(got, "no answer to the start request");
  const int64_t t_start = mono_ns();
  int done = 0;
  for (int k = 0; got && k < K; ++k) {
    for (int i = 0; i < G.Np; ++i) y[i] = 1e-3 * sin(0.01 * (k * G.Np + i));
    const int64_t t0 = mono_ns();
    publish_batch(l, k, y, G.Np);
    got = wait_cmd(l, k + 1, 1000);
    rtt[k] = mono_ns() - t0;
    done += got;
  }
  const double wall = (mono_ns() - t_start) * 1e-9;
  qsort(rtt, (size_t)done, sizeof *rtt, cmp_i64);
  if (done > 0)
    printf("round trip over %d periods [us]: median %.1f p99 %.1f max %.1f; lockstep throughput %.0f periods/s "
           "(%.1f simulated s per wall s at tau = %g s)\n",
           done, rtt[done / 2] / 1e3, rtt[(int)(0.99 * (done - 1))] / 1e3, rtt[done - 1] / 1e3, done / wall,
           done * G.tau_s / wall, G.tau_s);
  CHECK(done == K, "the loop stopped after %d of %d periods", done, K);
  free(rtt);
  kill(ctl, SIGTERM);
  return 0;
}

/* Garbage: random bytes, truncated and wrong-sized messages on the sensor channel must be
 * rejected and counted; a non-finite batch is answered with the safe output; the controller
 * keeps working throughout. */
/* Sends paced 200 us apart: a burst could overrun a socket buffer or a shm ring, which is not
 * what this scenario tests (ring overrun has its own test). */
static void gpublish(sb_tp_t *l, const void *data, size_t len) {
  sb_tp_publish(l, "BEAM_SENSORS", data, len);
  const struct timespec ts = {0, 200000};
  nanosleep(&ts, NULL);
}

static int garbage_scenario(sb_tp_t *l, pid_t ctl) {
  /* the controller must be up before anything is sent: messages before it subscribes are lost */
  int got = 0;
  for (int tries = 0; tries < 50 && !got; ++tries) {
    publish_batch(l, -1, NULL, 0);
    got = wait_cmd(l, 0, 100);
  }
  CHECK(got, "no u(0)");
  uint8_t buf[4096];
  unsigned seed = 12345;
  int sent = 0;
  for (int i = 0; i < 100; ++i, ++sent) {  /* random bytes, random length */
    const int len = 1 + (int)(rand_r(&seed) % 400);
    for (int j = 0; j < len; ++j) buf[j] = (uint8_t)rand_r(&seed);
    gpublish(l, buf, (size_t)len);
  }
  double y[MROF_MAX_NP] = {0};
  smartbeam_sensor_batch_t b = {.schema = SMARTBEAM_SENSOR_BATCH_T_SCHEMA, .period = 0, .nsamples = (int16_t)G.N,
                                .nchannels = (int16_t)G.p, .nvalues = G.Np, .volts = y};
  const int full = smartbeam_sensor_batch_t_encode(buf, 0, sizeof buf, &b);
  for (int cut = 1; cut <= 20; ++cut, ++sent) gpublish(l, buf, (size_t)(full * cut / 21));  /* truncated */
  smartbeam_sensor_batch_t bad = b;
  bad.schema = 99;  /* another schema */
  for (int i = 0; i < 5; ++i, ++sent) {
    const int n = smartbeam_sensor_batch_t_encode(enc, 0, sizeof enc, &bad);
    gpublish(l, enc, (size_t)n);
  }
  bad = b;
  bad.nsamples = (int16_t)(G.N - 1);  /* wrong sample count, consistent nvalues */
  bad.nvalues = (G.N - 1) * G.p;
  for (int i = 0; i < 5; ++i, ++sent) {
    const int n = smartbeam_sensor_batch_t_encode(enc, 0, sizeof enc, &bad);
    gpublish(l, enc, (size_t)n);
  }
  bad = b;
  bad.nchannels = (int16_t)(G.p + 1);  /* wrong channel count */
  bad.nvalues = G.N * (G.p + 1);
  double ybig[MROF_MAX_NP + MROF_MAX_SAMPLES] = {0};
  bad.volts = ybig;
  for (int i = 0; i < 5; ++i, ++sent) {
    const int n = smartbeam_sensor_batch_t_encode(enc, 0, sizeof enc, &bad);
    gpublish(l, enc, (size_t)n);
  }
  /* the controller still answers a start request */
  got = 0;
  for (int tries = 0; tries < 20 && !got; ++tries) {
    publish_batch(l, -1, NULL, 0);
    got = wait_cmd(l, 0, 200);
  }
  CHECK(got, "no u(0) after the garbage");
  /* a batch with NaN and Inf: rejected by the law, answered with the safe output */
  y[0] = NAN;
  y[3] = INFINITY;
  publish_batch(l, 0, y, G.Np);
  got = wait_cmd(l, 1, 1000);
  CHECK(got && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_REJECTED) && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE),
        "a non-finite batch was not rejected with the safe output");
  for (int i = 0; got && i < G.m; ++i) CHECK(last_cmd.volts[i] == 0.0, "safe output is not 0 V");
  /* and controls again on the next clean period */
  y[0] = y[3] = 0.001;
  publish_batch(l, 1, y, G.Np);
  got = wait_cmd(l, 2, 1000);
  CHECK(got && !(last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE), "no control after a clean period");
  /* period indices out of order: an older period is stale (dropped, no command), the last one
   * again gets the same answer bit for bit, a jump ahead restarts from that period's samples
   * (all within beamctl's 0.2 s lockstep timeout, so no safe output comes in between) */
  double v2[MROF_MAX_M];
  const int64_t f2 = last_cmd.flags;
  memcpy(v2, last_volts, sizeof v2);
  publish_batch(l, 0, y, G.Np);
  CHECK(!wait_cmd(l, -1, 100), "a stale period (0 after 1) was answered with command %lld", (long long)last_cmd.period);
  publish_batch(l, 1, y, G.Np);
  got = wait_cmd(l, 2, 1000);
  CHECK(got && last_cmd.flags == f2 && !memcmp(v2, last_volts, sizeof(double) * (size_t)G.m),
        "period 1 repeated: the answer differs from the first");
  CHECK(wait_status(l, 2, 1000), "no status for the repeated period 1 (command 2)");
  const int64_t missed_before = last_status.missed;
  publish_batch(l, 4, y, G.Np);
  got = wait_cmd(l, 5, 1000);
  CHECK(got && !(last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE), "no control after a jump to period 4");
  CHECK(wait_status(l, 5, 1000), "no status for the jump to period 4 (command 5)");
  CHECK(last_status.missed - missed_before == 2, "periods 2, 3 skipped: missed rose by %lld, expected 2",
        (long long)(last_status.missed - missed_before));
  printf("  out of order: stale period 0 dropped, period 1 repeated answered identically, jump 1 -> 4 counted 2 missed\n");
  printf("  garbage: %d bad messages sent; status counts %lld rejected (messages + law), %lld lost in transport\n", sent,
         (long long)last_status.rejected, (long long)last_status.lost_messages);
  CHECK(have_status && last_status.lost_messages == 0 && last_status.rejected == sent + 1,
        "rejected %lld + lost %lld, expected %d", (long long)last_status.rejected,
        (long long)last_status.lost_messages, sent + 1);
  kill(ctl, SIGTERM);
  int shutdown = 0;
  for (int w = 0; w < 30 && !shutdown; ++w)
    if (wait_cmd(l, -1, 100) && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN)) shutdown = 1;
  CHECK(shutdown, "no SHUTDOWN command after SIGTERM");
  return 0;
}

int main(int argc, char **argv) {
  if (argc != 5 && argc != 6) {
    fprintf(stderr, "usage: fake_plant GAINS URL basic|fault|sample|realtime|garbage|bench CTL_PID [PERIODS]\n");
    return 2;
  }
  const char *scenario = argv[3];
  const pid_t ctl = (pid_t)atol(argv[4]);
  const int per_sample = !strcmp(scenario, "sample"), fault = !strcmp(scenario, "fault");
  char err[512];
  if (mrof_gains_load_file(argv[1], NULL, &G, err, sizeof err)) { fprintf(stderr, "%s\n", err); return 2; }
  if (mrof_law_init(&ref, &G, NULL, err, sizeof err)) { fprintf(stderr, "%s\n", err); return 2; }
  if (getenv("FAKE_PLANT_DUMP")) dump = fopen(getenv("FAKE_PLANT_DUMP"), "w");
  const long pace_us = getenv("FAKE_PLANT_PACE_US") ? atol(getenv("FAKE_PLANT_PACE_US")) : 0;
  sb_tp_t *l = sb_tp_create(argv[2], err, sizeof err);
  if (!l) { fprintf(stderr, "%s\n", err); return 2; }
  sb_tp_subscribe(l, "BEAM_CMD", on_cmd, NULL);
  sb_tp_subscribe(l, "BEAM_CTRL_STATUS", on_status, NULL);
  if (!strcmp(scenario, "bench")) {
    bench_scenario(l, ctl, argc > 5 ? atoi(argv[5]) : 5000);
    sb_tp_destroy(l);
    printf("%d passed, %d failed\n", passed, failed);
    return failed ? 1 : 0;
  }
  if (!strcmp(scenario, "realtime") || !strcmp(scenario, "garbage")) {
    if (!strcmp(scenario, "realtime")) realtime_scenario(l, ctl);
    else garbage_scenario(l, ctl);
    sb_tp_destroy(l);
    printf("%d passed, %d failed\n", passed, failed);
    return failed ? 1 : 0;
  }

  const int n = G.n, m = G.m, Np = G.Np;
  double x[MROF_MAX_N] = {0}, u[MROF_MAX_M] = {0}, y[MROF_MAX_NP];
  /* a displaced beam: modal displacements of a few micrometres */
  for (int i = 0; i < n / 2; ++i) x[i] = 1e-6 / (1 + i);
  const double x_start = norm(x, n);
  mrof_status_t st;

  int64_t k = 0;
  if (!per_sample) {
    /* start request; the controller may not be subscribed yet: repeat until answered */
    int got = 0;
    for (int tries = 0; tries < 50 && !got; ++tries) {
      publish_batch(l, -1, NULL, 0);
      got = wait_cmd(l, 0, 100);
    }
    CHECK(got, "no answer to the start request");
    if (!got) goto out;
    mrof_law_start(&ref, NULL, 0, &st);
    CHECK(!memcmp(last_cmd.volts, st.u, sizeof(double) * m), "u(0) differs from the in-process law");
    CHECK(last_cmd.answers == -1, "u(0) answers %lld", (long long)last_cmd.answers);
    memcpy(u, last_cmd.volts, sizeof(double) * m);
  }
  int mismatches = 0, timeouts = 0, saw_fault = 0, recovered_at = -1, resent = 0;
  const int K = 300, pause_at = 100;
  for (; k < K; ++k) {
    sample_period(x, u, y);  /* samples of period k */
    if (fault && k == pause_at) {
      /* go silent: the controller times out and must say so, with the safe output */
      saw_fault = 0;
      for (int w = 0; w < 40 && !saw_fault; ++w)
        if (wait_cmd(l, -1, 100) && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_FAULT) &&
            (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE))
          saw_fault = 1;
      CHECK(saw_fault, "no safe FAULT command while the plant was silent");
      for (int i = 0; i < m; ++i) CHECK(last_cmd.volts[i] == 0.0, "safe output is not 0 V");
      /* the plant held 0 V for 5 periods, then resumes with period k + 5 */
      for (int i = 0; i < m; ++i) u[i] = 0;
      for (int s = 0; s < 5; ++s) advance(x, u);
      k += 5;
      sample_period(x, u, y);
    }
    if (pace_us > 0) {  /* FAKE_PLANT_PACE_US: a logger on UDP keeps up with a paced loop */
      const struct timespec ts = {0, pace_us * 1000L};
      nanosleep(&ts, NULL);
    }
    int got = 0;
    for (int tries = 0; tries < 5 && !got; ++tries) {  /* UDP may drop: ask again */
      if (tries > 0) resent++;
      if (per_sample) publish_samples(l, k, y, k == 50 ? 3 : -1, k == 60 ? 4 : -1);
      else publish_batch(l, k, y, Np);
      got = wait_cmd(l, k + 1, per_sample && k == 50 ? 50 : 500);
      if (per_sample && k == 50) break;  /* the incomplete period gets no answer */
    }
    if (per_sample && k == 50) {
      CHECK(!got, "a period with a missing sample was answered");
      /* the plant holds the safe output (0 V) for period 51 */
      for (int i = 0; i < m; ++i) u[i] = 0;
    } else if (!got) {
      timeouts++;
      break;
    } else {
      if (fault && k == pause_at + 5) {
        restart_ref(y, &st);  /* a fresh start from the reconstructed state, as beamctl must do */
        recovered_at = (int)k;
        CHECK(!(last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE), "no control right after the plant returned");
      } else if (per_sample && (k == 51 || k == 0)) {
        /* after the incomplete period 50, and at the start (per-sample input has no start
           request), beamctl restarts from the reconstructed state */
        restart_ref(y, &st);
      } else {
        mrof_law_step(&ref, y, (size_t)Np, &st);
      }
      if (memcmp(last_cmd.volts, st.u, sizeof(double) * m)) {
        if (mismatches < 3) printf("  period %lld: controller %.17g, in-process %.17g\n", (long long)k + 1, last_cmd.volts[0], st.u[0]);
        mismatches++;
      }
      memcpy(u, last_cmd.volts, sizeof(double) * m);
    }
    advance(x, u);  /* x(k+1) = Phi_tau x(k) + Gamma_tau u(k) */
  }
  CHECK(timeouts == 0, "controller stopped answering at period %lld", (long long)k);
  CHECK(mismatches == 0, "%d commands differ from the in-process law", mismatches);
  const double decay = norm(x, n) / x_start;
  printf("  %s: %lld periods, state norm %.3e of the start\n", scenario, (long long)k, decay);
  CHECK(decay < 1e-3, "the vibration did not decay (%.3e)", decay);
  if (fault) CHECK(recovered_at == pause_at + 5, "no recovery");
  wait_status(l, last_cmd.period, 1000);  /* the counters below as of the last command */
  if (have_status) {
    printf("  status: periods %lld, missed %lld, faults %lld, dropped %lld, duplicate %lld, compute %d ns; "
           "periods sent again %d\n",
           (long long)last_status.periods, (long long)last_status.missed, (long long)last_status.faults,
           (long long)last_status.dropped_samples, (long long)last_status.duplicate_samples, last_status.compute_ns,
           resent);
    if (fault) CHECK(last_status.faults >= 1, "fault not counted");
    if (per_sample) {
      CHECK(last_status.dropped_samples >= 1, "missing sample not counted");
      /* the one sent twice on purpose, plus those of periods sent again after a lost datagram
         (each of their samples that had arrived the first time is a duplicate too) */
      const long long dup = last_status.duplicate_samples, most = 1 + (long long)resent * G.N;
      CHECK(dup >= 1 && dup <= most, "duplicate samples counted %lld, expected 1..%lld (%d periods sent again)", dup,
            most, resent);
    }
  }
  CHECK(have_status, "no status messages");
  /* SIGTERM: the last command is the safe output, flagged SHUTDOWN */
  kill(ctl, SIGTERM);
  int shutdown = 0;
  for (int w = 0; w < 30 && !shutdown; ++w)
    if (wait_cmd(l, -1, 100) && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN)) shutdown = 1;
  CHECK(shutdown, "no SHUTDOWN command after SIGTERM");
  if (shutdown)
    for (int i = 0; i < m; ++i) CHECK(last_cmd.volts[i] == 0.0, "shutdown output is not 0 V");
out:
  sb_tp_destroy(l);
  if (dump) fclose(dump);
  printf("%d passed, %d failed\n", passed, failed);
  return failed ? 1 : 0;
}
