/*
 * fake_plant - a lockstep test peer for beamctl. It simulates the sampled beam at the period
 * level with the gain table's own exact matrices (x(k+1) = Phi_tau x(k) + Gamma_tau u(k),
 * y_{k+1} = C0 x(k) + D0 u(k)), publishes each period's samples with the echo of what it held
 * over the period (SPEC.md section 8), waits for the command, and checks it bit for bit against
 * an in-process copy of the law fed the same samples and the same echo.
 *
 * The timing contract is the table's latch_periods L (docs/design/timing.md), and the plant's
 * messages say so: the command answering period k is for period k + 1 + L. With L = 1 a start
 * request is answered with u(0) and u(1) (mrof_law_start, mrof_law_start_next), and the command
 * answering k is predicted with the command sent for period k + 1 (mrof_law_step_ahead,
 * mrof_law_restart_ahead: the one the plant received for it, or what it held over k when none came).
 * Every command received is kept by period (the newest for a period wins): the plant latches at the
 * boundary of period k + 1 the command received for it (L = 0: the answer to k, just received;
 * L = 1: the answer to k - 1, or u(1)), and holds the previous voltages when none came (echo HELD).
 * In lockstep it waits after each batch for the answer to it (for period k + 1 + L).
 *
 * usage: fake_plant GAINS URL SCENARIO CTL_PID
 *   basic   300 periods from a displaced state: commands identical, the vibration decays
 *   fault   as basic, but the plant goes silent for 10 periods' worth of controller timeouts:
 *           the controller must answer with the safe output and FAULT, then restart from the
 *           echoed 0 V of the plant's watchdog
 *   sample  per-sample input with one duplicated and one missing sample, and a period whose
 *           samples carry two different echoes (dropped)
 *   echo    beamctl --out-gain 0.5; the plant holds the previous command at every 7th period
 *           and clamps at every 11th: beamctl must use the echo (bit-identical to the in-process
 *           law fed the same echo) and count each differing period in echo_mismatch. The batch
 *           times are on CLOCK_MONOTONIC, the deadline 20 ms ahead, but 3 ms past for the
 *           periods whose command the plant then holds (a late command): beamctl must report
 *           slack_ns < 0 and count them in late, and slack_ns > 0 for the others
 * In basic, fault and sample the batch times are simulated: every status must carry a slack of
 * at most Delta (estimated: Delta - (publish - arrival)), positive in most of them.
 *   realtime  beamctl on its realtime clock, batches at irregular times stamped on
 *           CLOCK_MONOTONIC: each command follows its batch within a bound (no wake grid), the
 *           slack is reported and sane; then a 40-period silence (safe output, FAULT, recovery)
 *   garbage   random, truncated and wrong-sized messages, bad echoes, then a non-finite batch;
 *           periods out of order (stale, repeated, a jump); with L = 1 two new periods queued
 *           together (beamctl stopped meanwhile): both answered
 *   forge_period, forge_start, sample_forge   a forger beside the genuine plant (issue 13): lone
 *           periods 2^62 / INT64_MAX, jumps and old counts, a restarted count; start requests
 *           mid-run; forged and duplicated samples and one incomplete period (forge_scenario).
 *           FAKE_PLANT_STEPS=conflict,missing,dup,forge,restart runs only those steps
 *   backlog   beamctl --clock realtime stopped (SIGSTOP) for 1 s while the batches go on: no
 *           command afterwards for a period the plant has left behind
 *   contract, sample_contract   a source of the other timing contract (latch_periods 1 - L): its
 *           start requests are not answered; after 40 periods of the table's contract, 4 periods of
 *           the other one get no command from the law, only the lockstep timeouts' safe outputs and
 *           FAULT; the table's contract again is controlled (a restart).
 *           Prints the count of messages of the other contract sent ("contract: N messages of
 *           latch_periods X"), which beamctl must report refused
 * FAKE_PLANT_SPIN_US=US (shm://): its waits poll the segment this long before they sleep.
 * At the end it sends SIGTERM to CTL_PID and expects a last command flagged SHUTDOWN at 0 V (in the
 * lockstep scenarios for the first period no command was sent for, and nothing after it).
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
static int L;         /* the table's latch_periods: the command answering period k is for k + 1 + L */
static int src_latch; /* the contract the plant's messages say it latches by (the table's; the
                         contract scenario also the other) */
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
/* The echo the next sensor messages carry: what the plant held over their period, in
 * command-channel units (the plant's), and the source time of the period's first sample. */
static struct {
  int64_t period;  /* applied_period */
  int32_t flags;   /* APPLIED_* */
  int n;           /* nactuators */
  double v[MROF_MAX_M];
  int64_t t0_ns;   /* 0: the period's index times tau (a simulated clock) */
} E = {.period = -1};
static double out_gain = 1.0; /* beamctl's --out-gain in this scenario: command volts per actuator volt */

/* The echo of the command cmd_volts latched for `period` (command units), and the actuator volts
 * the plant applies for it. */
static void latch(int64_t period, int32_t flags, const double *cmd_volts, double *u) {
  E.period = period;
  E.flags = flags;
  E.n = G.m;
  for (int i = 0; i < G.m; ++i) {
    E.v[i] = cmd_volts[i];
    u[i] = cmd_volts[i] / out_gain;
  }
}
/* u(k-1) as beamctl must take it: the echo converted to actuator volts. */
static void echo_actuator(double *u) {
  for (int i = 0; i < G.m; ++i) u[i] = E.v[i] / out_gain;
}

static int64_t mono_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

static smartbeam_actuator_cmd_t last_cmd;
static double last_volts[MROF_MAX_M];
static int have_cmd;

/* Every command received, by period (the newest for a period wins), numbered in arrival order:
 * what the plant latches at a period's boundary and, latched one period later, the command as it
 * was sent for the period after the data's. Cleared when the plant's count starts again. */
enum { CS_N = 64 };
typedef struct cs_entry {
  int64_t period, answers, seq;
  int32_t flags;
  double v[MROF_MAX_M];
} cs_entry_t;
static cs_entry_t CS[CS_N];
static int64_t cs_seq; /* commands received so far */
static void cs_clear(void) {
  for (int i = 0; i < CS_N; ++i) CS[i].period = INT64_MIN;
}
static const cs_entry_t *cs_get(int64_t period) {
  const cs_entry_t *e = &CS[(uint64_t)period % CS_N];
  return e->period == period ? e : NULL;
}
static smartbeam_controller_status_t last_status;
static int have_status;

static void (*cmd_hook)(void), (*status_hook)(void); /* run on every message (a handle may run several) */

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
  cs_entry_t *e = &CS[(uint64_t)m.period % CS_N];
  *e = (cs_entry_t){.period = m.period, .answers = m.answers, .seq = ++cs_seq, .flags = m.flags};
  memcpy(e->v, last_volts, sizeof e->v);
  smartbeam_actuator_cmd_t_decode_cleanup(&m);
  have_cmd = 1;
  if (cmd_hook) cmd_hook();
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
  if (status_hook) status_hook();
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

/* Waits up to ms for the command for `period` answering `answers` (-2: whatever it answers)
 * received after the command numbered `since` (cs_seq before the request): the kept one, or the
 * next to come. */
static const cs_entry_t *wait_answer(sb_tp_t *l, int64_t period, int64_t answers, int64_t since, int ms) {
  struct timespec t0;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (;;) {
    const cs_entry_t *e = cs_get(period);
    if (e && e->seq > since && (answers == -2 || e->answers == answers)) return e;
    const int el = ms_since(&t0);
    if (el >= ms) return NULL;
    sb_tp_handle(l, ms - el);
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

static int64_t delta_ns(void) { return llround(G.delta_s * 1e9); }

/* Sends SIGTERM to beamctl: 1 when its SHUTDOWN command (the safe output, last) follows within 3 s;
 * with period >= 0 it must be for that period (the first one no command was sent for), at 0 V, and
 * nothing may follow it. */
static int stop_with_shutdown(sb_tp_t *l, pid_t ctl, int64_t period) {
  kill(ctl, SIGTERM);
  for (int w = 0; w < 30; ++w)
    if (wait_cmd(l, -1, 100) && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN)) {
      if (period < 0) return 1;
      const smartbeam_actuator_cmd_t sd = last_cmd;
      CHECK(sd.period == period && sd.answers == -1 && (sd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE),
            "the SHUTDOWN command is for period %lld (answers %lld, flags %d), expected period %lld (latch_periods %d)",
            (long long)sd.period, (long long)sd.answers, sd.flags, (long long)period, L);
      for (int i = 0; i < G.m; ++i) CHECK(last_volts[i] == 0.0, "the SHUTDOWN command is not 0 V");
      CHECK(!wait_cmd(l, -1, 200), "a command after the SHUTDOWN (period %lld)", (long long)last_cmd.period);
      return 1;
    }
  return 0;
}

/* A command received against the in-process law's status st: bit for bit, in command-channel
 * volts (out_gain times the law's actuator volts). */
static int same_cmd(const cs_entry_t *c, const mrof_status_t *st) {
  double want[MROF_MAX_M];
  for (int i = 0; i < G.m; ++i) want[i] = out_gain * st->u[i];
  return c && !memcmp(c->v, want, sizeof(double) * (size_t)G.m);
}

/* The in-process law's answer to period k's samples y with the echo uh (actuator volts): afresh
 * (a restart from the outputs) or its step; latched one period later, predicted with the command
 * sent for period k + 1 as the plant received it, or what it held over k when none came (with
 * L = 0 these are mrof_law_restart_from and mrof_law_step_applied). */
static int ref_answer(int64_t k, const double *y, const double *uh, int fresh, mrof_status_t *st) {
  const cs_entry_t *c = cs_get(k + 1);
  double ua[MROF_MAX_M];
  for (int i = 0; i < G.m; ++i) ua[i] = c ? c->v[i] / out_gain : uh[i];
  return fresh ? mrof_law_restart_ahead(&ref, y, (size_t)G.Np, uh, ua, (size_t)G.m, st)
               : mrof_law_step_ahead(&ref, y, (size_t)G.Np, uh, ua, (size_t)G.m, st);
}

/* The start request, sent again until u(0) comes (the controller may not be subscribed yet), then
 * with L = 1 u(1): each checked bit for bit against the in-process law's start (the beam at rest),
 * answering nothing. 1 when answered. */
static void publish_batch(sb_tp_t *l, int64_t period, const double *y, int nvalues);
static int start_handshake(sb_tp_t *l, int tries) {
  const int64_t since = cs_seq;
  const cs_entry_t *u0 = NULL;
  for (int t = 0; t < tries && !u0; ++t) {
    publish_batch(l, -1, NULL, 0);
    u0 = wait_answer(l, 0, -2, since, 100);
  }
  CHECK(u0, "no answer to the start request");
  if (!u0) return 0;
  mrof_status_t st;
  mrof_law_start(&ref, NULL, 0, &st);
  CHECK(same_cmd(u0, &st), "u(0) differs from the in-process law");
  CHECK(u0->answers == -1, "u(0) answers %lld", (long long)u0->answers);
  if (!L) return 1;
  const cs_entry_t *u1 = wait_answer(l, 1, -2, since, 1000);
  CHECK(u1, "no u(1) after u(0) (latch_periods 1)");
  if (!u1) return 0;
  mrof_law_start_next(&ref, &st);
  CHECK(same_cmd(u1, &st), "u(1) differs from the in-process law");
  CHECK(u1->answers == -1, "u(1) answers %lld", (long long)u1->answers);
  return 1;
}

/* The plant's latch at the boundary of period k: the command received for it, else the previous
 * voltages held (echo HELD). u receives what is applied. Returns the command latched, or NULL. */
static const cs_entry_t *latch_at(int64_t k, double *u) {
  const cs_entry_t *c = cs_get(k);
  if (c) latch(k, 0, c->v, u);
  else E.flags = SMARTBEAM_SENSOR_BATCH_T_APPLIED_HELD; /* E.period, E.v and u stay */
  return c;
}

/* A batch with the echo E (a start request, nvalues 0, carries none). */
static void publish_batch(sb_tp_t *l, int64_t period, const double *y, int nvalues) {
  const int64_t tau_ns = llround(G.tau_s * 1e9);
  smartbeam_sensor_batch_t b = {.schema = SMARTBEAM_SENSOR_BATCH_T_SCHEMA, .period = period,
                                .first_sample = period * G.N, .t0_ns = E.t0_ns ? E.t0_ns : period * tau_ns,
                                .dt_ns = (int32_t)delta_ns(),
                                .nsamples = (int16_t)(nvalues ? G.N : 0), .nchannels = (int16_t)(nvalues ? G.p : 0),
                                .nvalues = nvalues, .volts = (double *)y, .applied_period = nvalues ? E.period : -1,
                                .applied_flags = nvalues ? E.flags : 0, .nactuators = (int16_t)(nvalues ? E.n : 0),
                                .applied_volts = E.v, .latch_periods = (int8_t)src_latch};
  const int n = smartbeam_sensor_batch_t_encode(enc, 0, sizeof enc, &b);
  if (n > 0) sb_tp_publish(l, "BEAM_SENSORS", enc, (size_t)n);
}

/* The samples of a period with the echo E; sample odd_j (>= 0) carries another echo; sample dup_j
 * is sent twice, identical, sample conflict_j twice, the second copy with another value. */
static void publish_samples2(sb_tp_t *l, int64_t period, const double *y, int skip_j, int dup_j, int odd_j,
                             int conflict_j) {
  const int64_t tau_ns = llround(G.tau_s * 1e9);
  for (int j = 0; j < G.N; ++j) {
    if (j == skip_j) continue;
    double other[MROF_MAX_M];
    for (int i = 0; i < E.n; ++i) other[i] = E.v[i] + 1.0;
    smartbeam_sensor_sample_t s = {.schema = SMARTBEAM_SENSOR_SAMPLE_T_SCHEMA, .sample = period * G.N + j,
                                   .t_ns = period * tau_ns + j * delta_ns(),
                                   .nchannels = (int16_t)G.p, .volts = (double *)(y + j * G.p),
                                   .applied_period = E.period, .applied_flags = E.flags, .nactuators = (int16_t)E.n,
                                   .applied_volts = j == odd_j ? other : E.v, .latch_periods = (int8_t)src_latch};
    const int n = smartbeam_sensor_sample_t_encode(enc, 0, sizeof enc, &s);
    if (n > 0) sb_tp_publish(l, "BEAM_SAMPLES", enc, (size_t)n);
    if (n > 0 && j == dup_j) sb_tp_publish(l, "BEAM_SAMPLES", enc, (size_t)n);
    if (j == conflict_j) {
      double v2[MROF_MAX_P];
      for (int c = 0; c < G.p; ++c) v2[c] = y[j * G.p + c] + 1e-3;
      s.volts = v2;
      const int n2 = smartbeam_sensor_sample_t_encode(enc, 0, sizeof enc, &s);
      if (n2 > 0) sb_tp_publish(l, "BEAM_SAMPLES", enc, (size_t)n2);
    }
  }
}
static void publish_samples(sb_tp_t *l, int64_t period, const double *y, int skip_j, int dup_j, int odd_j) {
  publish_samples2(l, period, y, skip_j, dup_j, odd_j, -1);
}

/* One well-formed sensor message from a forger beside the genuine source: a batch of period
 * `period` with the samples y and the current echo (period -1: a start request, t0_ns > 0 a
 * realtime warm-up one), or a single sample of index `period`. */
static void forge_batch(sb_tp_t *l, int64_t period, const double *y, int64_t t0_ns) {
  const int start = period == -1;
  smartbeam_sensor_batch_t b = {.schema = SMARTBEAM_SENSOR_BATCH_T_SCHEMA, .period = period,
                                .first_sample = start ? -1 : 0, .t0_ns = t0_ns, .dt_ns = (int32_t)delta_ns(),
                                .nsamples = (int16_t)(start ? 0 : G.N), .nchannels = (int16_t)(start ? 0 : G.p),
                                .nvalues = start ? 0 : G.Np, .volts = (double *)y, .applied_period = start ? -1 : E.period,
                                .applied_flags = 0, .nactuators = (int16_t)(start ? 0 : E.n), .applied_volts = E.v,
                                .latch_periods = (int8_t)src_latch};
  const int n = smartbeam_sensor_batch_t_encode(enc, 0, sizeof enc, &b);
  if (n > 0) sb_tp_publish(l, "BEAM_SENSORS", enc, (size_t)n);
}
static void forge_sample(sb_tp_t *l, int64_t sample, const double *y) {
  smartbeam_sensor_sample_t s = {.schema = SMARTBEAM_SENSOR_SAMPLE_T_SCHEMA, .sample = sample, .t_ns = 0,
                                 .nchannels = (int16_t)G.p, .volts = (double *)y, .applied_period = E.period,
                                 .applied_flags = E.flags, .nactuators = (int16_t)E.n, .applied_volts = E.v,
                                 .latch_periods = (int8_t)src_latch};
  const int n = smartbeam_sensor_sample_t_encode(enc, 0, sizeof enc, &s);
  if (n > 0) sb_tp_publish(l, "BEAM_SAMPLES", enc, (size_t)n);
}

static double norm(const double *x, int n) {
  double s = 0;
  for (int i = 0; i < n; ++i) s += x[i] * x[i];
  return sqrt(s);
}

static int cmp_i64(const void *a, const void *b);
static int cmp_i32(const void *a, const void *b);

/* The slack of every status received in the lockstep scenarios, by command period. */
enum { LS_K = 512 };
static struct {
  int32_t slack[LS_K];
  char has[LS_K], safe[LS_K];
} LS;
static void ls_on_status(void) {
  const int64_t pk = last_status.period;
  if (pk < 0 || pk >= LS_K) return;
  LS.slack[pk] = last_status.slack_ns;
  LS.has[pk] = 1;
  LS.safe[pk] = (last_status.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE) != 0;
}

/* Realtime: batches at irregular times (0.6 to 1.4 tau apart, a source whose clock beamctl does
 * not know in advance), each stamped on CLOCK_MONOTONIC as if its last sample had just been
 * taken (t0_ns = now - (N-1) Delta, so the deadline is now + Delta). beamctl must answer each
 * batch as soon as it arrives: the command follows the batch within a bound whatever the
 * spacing (a wake grid would answer up to a period later), and its status carries slack_ns =
 * deadline - publish time, at most Delta (latched one period later, Delta + tau: the deadline is
 * one tau later, and the median slack is above Delta, which no command latched at the boundary
 * can have). The plant latches the command for period k when it has arrived by the end of period
 * k and echoes what it held. Then 40 periods of silence: the safe output, FAULT, and control again
 * soon after the data returns. Timing bounds are generous (two cores, other tests beside): this
 * checks behaviour, not latency figures. */
enum { RT_K = 1500, RT_P0 = 600, RT_P1 = 640 };
static struct {
  int k; /* the period whose batch is next */
  int64_t sent_at[RT_K], rtt[RT_K];
  int32_t slack[RT_K];
  char has_slack[RT_K];
  int law_cmds, all_cmds, k_fault, k_back;
} R;
static void rt_on_cmd(void) {
  const int k = R.k;
  R.all_cmds++;
  const int64_t pk = last_cmd.period;
  const int safe = last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE;
  if (!safe && pk <= RT_P0) R.law_cmds++;
  if (k >= RT_P0 && k <= RT_P1 && R.k_fault < 0 && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_FAULT) && safe)
    R.k_fault = k;
  if (k > RT_P1 && R.k_back < 0 && !safe) R.k_back = k;
  if (k >= 1 && last_cmd.answers == k - 1 && R.rtt[k - 1] < 0) R.rtt[k - 1] = mono_ns() - R.sent_at[k - 1];
}
static void rt_on_status(void) {
  const int64_t j = last_status.period - 1 - L; /* the batch it answers */
  if (j >= 0 && j < RT_K && !(last_status.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE)) {
    R.slack[j] = last_status.slack_ns;
    R.has_slack[j] = 1;
  }
}

static int realtime_scenario(sb_tp_t *l, pid_t ctl) {
  const int n = G.n, Np = G.Np, K = RT_K, p0 = RT_P0, p1 = RT_P1;
  const int64_t tau = (int64_t)llround(G.tau_s * 1e9), dt = delta_ns();
  double x[MROF_MAX_N] = {0}, u[MROF_MAX_M] = {0}, y[MROF_MAX_NP];
  for (int i = 0; i < n / 2; ++i) x[i] = 1e-7 / (1 + i);
  R.k_fault = R.k_back = -1;
  for (int k = 0; k < K; ++k) R.rtt[k] = -1;
  cmd_hook = rt_on_cmd;
  status_hook = rt_on_status;
  int followed = 0, late_seen = 0, bad_slack = 0;
  unsigned seed = 4242;
  int64_t next = mono_ns() + 50 * tau, held_period = -1;
  for (int k = 0; k < K; ++k) {
    R.k = k;
    const int silent = k >= p0 && k < p1;
    /* until the next send time, take what arrives (the newest command for period k that came
       before the period's end is latched for it) */
    for (;;) {
      const int64_t left = next - mono_ns();
      if (left <= 0) break;
      if (left > 1000000) {
        sb_tp_handle(l, 1);
      } else { /* the last ms: poll in 20 us steps */
        sb_tp_handle(l, 0);
        const struct timespec ts = {0, left < 20000 ? (long)left : 20000L};
        nanosleep(&ts, NULL);
      }
    }
    /* period k ends: what was held over it */
    const cs_entry_t *c = cs_get(k);
    if (c) {
      latch(k, 0, c->v, u);
      held_period = k;
    } else if (held_period >= 0) {
      E.flags = SMARTBEAM_SENSOR_BATCH_T_APPLIED_HELD;
    }
    sample_period(x, u, y);
    const int64_t now = mono_ns();
    E.t0_ns = now - (G.N - 1) * dt;
    if (!silent) publish_batch(l, k, y, Np);
    R.sent_at[k] = now;
    advance(x, u);
    next = now + (int64_t)((double)tau * (0.6 + 0.8 * (rand_r(&seed) / (double)RAND_MAX)));
  }
  R.k = K;
  for (int w = 0; w < 20; ++w) sb_tp_handle(l, 10); /* the statuses of the last commands */
  cmd_hook = status_hook = NULL;
  const int64_t late_reported = have_status ? last_status.late : -1;
  int64_t *rtt = R.rtt;
  int32_t *slack = R.slack;
  char *has_slack = R.has_slack;
  const int law_cmds = R.law_cmds, all_cmds = R.all_cmds, k_fault = R.k_fault, k_back = R.k_back;
  /* command latency after each batch, and the slack (at most Delta, one tau more latched one
     period later) */
  static int64_t lat[RT_K];
  static int32_t sl[RT_K];
  int nl = 0, nslack = 0;
  const int64_t bound = tau / 2; /* a grid would put about half the commands beyond tau / 2 */
  for (int k = 0; k < K; ++k) {
    if (k >= p0 - 1 && k <= p1 + 5) continue; /* around the pause */
    if (k < 5) continue;                      /* beamctl's start (the first batches may be lost) */
    if (rtt[k] >= 0) {
      lat[nl++] = rtt[k];
      followed += rtt[k] <= bound;
    }
    if (has_slack[k]) {
      sl[nslack++] = slack[k];
      late_seen += slack[k] < 0;
      bad_slack += !(slack[k] <= dt + L * tau && slack[k] > -20 * tau);
    }
  }
  qsort(lat, (size_t)nl, sizeof lat[0], cmp_i64);
  qsort(sl, (size_t)nslack, sizeof sl[0], cmp_i32);
  printf("  realtime: %d commands, %d of %d periods before the pause from the law; FAULT %d periods into the pause, "
         "control %d periods after it\n", all_cmds, law_cmds, p0, k_fault - p0, k_back - p1);
  if (nl > 0)
    printf("  batch to command [us] over %d periods: median %.1f, p90 %.1f, p99 %.1f, max %.1f; %d within tau/2\n", nl,
           lat[nl / 2] / 1e3, lat[(int)(0.9 * (nl - 1))] / 1e3, lat[(int)(0.99 * (nl - 1))] / 1e3, lat[nl - 1] / 1e3,
           followed);
  printf("  slack over %d statuses: median %.1f us, %d negative (late), %d outside (-20 tau, Delta + %d tau]; status "
         "reports late %lld\n", nslack, nslack > 0 ? sl[nslack / 2] / 1e3 : 0.0, late_seen, bad_slack, L,
         (long long)late_reported);
  CHECK(law_cmds > p0 / 2, "most periods before the pause should be controlled (%d of %d)", law_cmds, p0);
  CHECK(nl > 0.9 * (K - (p1 - p0) - 10), "only %d of the batches were answered", nl);
  /* a wake grid would answer uniformly over the period: about half beyond tau/2, median tau/2
     (the median bound leaves room for a loaded machine: 0.2-0.25 tau seen over udpm) */
  CHECK(nl > 0 && followed >= 0.9 * nl && lat[nl / 2] < 2 * tau / 5,
        "commands do not follow their batch: %d of %d within tau/2, median %.1f us", followed, nl,
        nl > 0 ? lat[nl / 2] / 1e3 : 0.0);
  CHECK(nslack > 0.9 * nl, "slack_ns in only %d statuses", nslack);
  CHECK(bad_slack == 0, "%d statuses with a slack outside (-20 tau, Delta + %d tau]", bad_slack, L);
  /* latched one period later the deadline is one tau later: most commands have more than Delta */
  if (L) CHECK(nslack > 0 && sl[nslack / 2] > dt, "median slack %.1f us, not above Delta (%.1f us): the deadline is "
               "not one tau later", nslack > 0 ? sl[nslack / 2] / 1e3 : 0.0, dt / 1e3);
  CHECK(late_reported >= late_seen && late_reported <= late_seen + (K - nslack) + 20,
        "status late %lld, %d negative slacks seen", (long long)late_reported, late_seen);
  CHECK(k_fault >= 0 && k_fault - p0 <= 20, "safe FAULT output did not follow the missing data");
  CHECK(k_back >= 0 && k_back - p1 <= 20, "control did not resume after the data returned");
  CHECK(stop_with_shutdown(l, ctl, -1), "no SHUTDOWN command after SIGTERM");
  return 0;
}

static int cmp_i32(const void *a, const void *b) {
  const int32_t x = *(const int32_t *)a, y = *(const int32_t *)b;
  return x < y ? -1 : x > y;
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
  int got = start_handshake(l, 50);
  const int64_t t_start = mono_ns();
  int done = 0;
  for (int k = 0; got && k < K; ++k) {
    for (int i = 0; i < G.Np; ++i) y[i] = 1e-3 * sin(0.01 * (k * G.Np + i));
    const int64_t t0 = mono_ns(), since = cs_seq;
    publish_batch(l, k, y, G.Np);
    got = wait_answer(l, k + 1 + L, k, since, 1000) != NULL; /* the batch's answer */
    rtt[k] = mono_ns() - t0;
    double u[MROF_MAX_M];
    if (got) latch_at(k + 1, u);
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
  int got = start_handshake(l, 50);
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
  /* bad echoes, refused like bad samples: m - 1 or no values, m + 1 values, NaN or Inf, an
     applied_period below -1 */
  double av[MROF_MAX_M + 1] = {0};
  for (int kind = 0; kind < 6; ++kind) {
    bad = b;
    bad.applied_period = 0;
    bad.nactuators = (int16_t)G.m;
    bad.applied_volts = av;
    for (int i = 0; i <= G.m; ++i) av[i] = 0.5;
    if (kind == 0) bad.nactuators = (int16_t)(G.m - 1);
    if (kind == 1) bad.nactuators = 0;
    if (kind == 2) bad.nactuators = (int16_t)(G.m + 1);
    if (kind == 3) av[G.m - 1] = NAN;
    if (kind == 4) av[0] = INFINITY;
    if (kind == 5) bad.applied_period = -2;
    for (int i = 0; i < 2; ++i, ++sent) {
      const int n = smartbeam_sensor_batch_t_encode(enc, 0, sizeof enc, &bad);
      gpublish(l, enc, (size_t)n);
    }
  }
  CHECK(!wait_cmd(l, -1, 100), "a batch with a bad echo was answered (command %lld)", (long long)last_cmd.period);
  /* the controller still answers a start request */
  got = start_handshake(l, 20);
  CHECK(got, "no u(0) after the garbage");
  /* a batch with NaN and Inf: rejected by the law, answered with the safe output */
  y[0] = NAN;
  y[3] = INFINITY;
  int64_t since = cs_seq;
  publish_batch(l, 0, y, G.Np);
  const cs_entry_t *c = wait_answer(l, 1 + L, 0, since, 1000);
  CHECK(c && (c->flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_REJECTED) && (c->flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE),
        "a non-finite batch was not rejected with the safe output");
  for (int i = 0; c && i < G.m; ++i) CHECK(c->v[i] == 0.0, "safe output is not 0 V");
  /* and controls again on the next clean periods (with L = 1 up to period 2, so that the two
     periods answered last are both the law's) */
  y[0] = y[3] = 0.001;
  const int64_t newest = 1 + L;
  cs_entry_t first[2]; /* the answers to newest - 1 and newest */
  for (int64_t j = 1; j <= newest; ++j) {
    since = cs_seq;
    publish_batch(l, j, y, G.Np);
    c = wait_answer(l, j + 1 + L, j, since, 1000);
    CHECK(c && !(c->flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE), "no control after a clean period (%lld)", (long long)j);
    if (c) first[j - newest + 1] = *c;
  }
  if (!c) return 0;
  /* period indices out of order: an older period (newest - 1 - L) is stale (dropped, no command),
   * the last one again gets the same answer bit for bit, and latched one period later so does the
   * one before it (its command, for the period after the last one's data, is the one a plant that
   * lacks it asks for again), alone and followed at once by the last one (as beamsim re-publishes);
   * a jump ahead is held until the next period confirms it, then restarts from that period's
   * samples (all within beamctl's lockstep timeout, 0.5 s here, so no safe output comes in between) */
  publish_batch(l, newest - 1 - L, y, G.Np);
  CHECK(!wait_cmd(l, -1, 100), "a stale period (%lld after %lld) was answered with command %lld",
        (long long)(newest - 1 - L), (long long)newest, (long long)last_cmd.period);
  for (int back = 0; back <= L; ++back) {
    const cs_entry_t *want = &first[1 - back];
    since = cs_seq;
    publish_batch(l, newest - back, y, G.Np);
    c = wait_answer(l, want->period, want->answers, since, 1000);
    CHECK(c && c->flags == want->flags && !memcmp(c->v, want->v, sizeof(double) * (size_t)G.m),
          "period %lld repeated: the answer differs from the first (or none)", (long long)(newest - back));
    CHECK(wait_status(l, want->period, 1000), "no status for the repeated period %lld (command %lld)",
          (long long)want->answers, (long long)want->period);
  }
  if (L) { /* the two again back to back: both answered, as they were */
    since = cs_seq;
    publish_batch(l, newest - 1, y, G.Np);
    publish_batch(l, newest, y, G.Np);
    for (int i = 0; i < 2; ++i) {
      c = wait_answer(l, first[i].period, first[i].answers, since, 1000);
      CHECK(c && !memcmp(c->v, first[i].v, sizeof(double) * (size_t)G.m),
            "periods %lld and %lld again back to back: no answer to %lld like its first", (long long)(newest - 1),
            (long long)newest, (long long)first[i].answers);
    }
  }
  const int64_t missed_before = last_status.missed;
  publish_batch(l, newest + 3, y, G.Np);
  CHECK(!wait_cmd(l, -1, 100), "a lone jump to period %lld was answered (command %lld)", (long long)(newest + 3),
        (long long)last_cmd.period);
  since = cs_seq;
  publish_batch(l, newest + 4, y, G.Np);
  c = wait_answer(l, newest + 5 + L, newest + 4, since, 1000);
  CHECK(c && !(c->flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE), "no control after the jump %lld -> %lld, %lld",
        (long long)newest, (long long)(newest + 3), (long long)(newest + 4));
  CHECK(wait_status(l, newest + 5 + L, 1000), "no status for the confirmed jump (command %lld)",
        (long long)(newest + 5 + L));
  CHECK(last_status.missed == missed_before, "a new count is no missed period: missed rose by %lld",
        (long long)(last_status.missed - missed_before));
  printf("  out of order: stale period %lld dropped, period %lld repeated answered identically%s, a lone jump to %lld "
         "held, answered when %lld continued it\n", (long long)(newest - 1 - L), (long long)newest,
         L ? " (and the one before it, alone and back to back)" : "", (long long)(newest + 3), (long long)(newest + 4));
  int64_t last = newest + 4; /* the period answered last */
  if (L) {
    /* latched one period later a lockstep plant publishes period k right after k - 1 when it holds
       the command for k already (beamsim does): two new periods queued together, here while
       beamctl is stopped, are both answered, in order (the answer to the first is for the period
       after the second's, the one the plant latches next), as the run's steps: nothing missed,
       nothing dropped */
    const int64_t dropped_before = last_status.backlog_dropped;
    kill(ctl, SIGSTOP);
    since = cs_seq;
    publish_batch(l, last + 1, y, G.Np);
    publish_batch(l, last + 2, y, G.Np);
    const struct timespec ts = {0, 20000000};
    nanosleep(&ts, NULL);
    kill(ctl, SIGCONT);
    for (int64_t j = last + 1; j <= last + 2; ++j) {
      c = wait_answer(l, j + 1 + L, j, since, 1000);
      CHECK(c && !(c->flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE), "periods %lld and %lld queued together: no "
            "control for %lld", (long long)(last + 1), (long long)(last + 2), (long long)j);
    }
    CHECK(wait_status(l, last + 3 + L, 1000), "no status for command %lld", (long long)(last + 3 + L));
    CHECK(last_status.missed == missed_before && last_status.backlog_dropped == dropped_before,
          "periods %lld and %lld queued together: missed rose by %lld, backlog dropped by %lld", (long long)(last + 1),
          (long long)(last + 2), (long long)(last_status.missed - missed_before),
          (long long)(last_status.backlog_dropped - dropped_before));
    printf("  periods %lld and %lld queued together (beamctl stopped meanwhile)\n", (long long)(last + 1),
           (long long)(last + 2));
    last += 2;
  }
  printf("  garbage: %d bad messages sent; status counts %lld rejected (messages + law), %lld lost in transport\n", sent,
         (long long)last_status.rejected, (long long)last_status.lost_messages);
  CHECK(have_status && last_status.lost_messages == 0 && last_status.rejected == sent + 1,
        "rejected %lld + lost %lld, expected %d", (long long)last_status.rejected,
        (long long)last_status.lost_messages, sent + 1);
  CHECK(stop_with_shutdown(l, ctl, last + 2 + L), "no SHUTDOWN command after SIGTERM");
  return 0;
}

/* Commands the forger's messages must not draw: every command while a scenario waits for the
 * command of period F.expect is checked against it. While the plant speaks another contract
 * (F.refusing) the lockstep timeouts' safe outputs are what comes: counted apart, and any command
 * from the law then (answering a period) is counted in F.law_refusing. */
static struct {
  int64_t expect;
  int other;
  int64_t other_period[4];
  int contract, refusing, safe_refusing, fault_refusing, law_refusing;
} F;
static void forge_on_cmd(void) {
  /* the contract scenario: the timeouts' safe outputs (the last may come as the plant returns) */
  if (F.contract && last_cmd.answers == -1 && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE)) {
    F.safe_refusing++;
    F.fault_refusing |= (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_FAULT) != 0;
    return;
  }
  if (F.refusing && last_cmd.answers >= 0) F.law_refusing++;
  if (last_cmd.period == F.expect || (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN)) return;
  if (F.other < 4) F.other_period[F.other] = last_cmd.period;
  F.other++;
}
static void report_other(void) {
  CHECK(F.other == 0, "%d commands for other periods than the genuine plant's (first: %lld %lld)", F.other,
        (long long)F.other_period[0], (long long)F.other_period[1]);
}

/* One lockstep period of the genuine plant: publishes period idx (batch, or its samples with the
 * faults asked for) and waits for its answer (the command for idx + 1 + L), sending again when UDP
 * lost it (not when the period must stay unanswered: then it waits must_not_ms). */
static const cs_entry_t *ls_exchange(sb_tp_t *l, int64_t idx, const double *y, int per_sample, int must_not_ms,
                                     int skip_j, int dup_j, int conflict_j) {
  F.expect = idx + 1 + L;
  const cs_entry_t *got = NULL;
  for (int tries = 0; tries < (must_not_ms ? 1 : 4) && !got; ++tries) {
    const int64_t since = cs_seq;
    if (per_sample) publish_samples2(l, idx, y, skip_j, dup_j, -1, conflict_j);
    else publish_batch(l, idx, y, G.Np);
    got = wait_answer(l, idx + 1 + L, idx, since, must_not_ms ? must_not_ms : 500);
  }
  return got;
}

/* FAKE_PLANT_STEPS=a,b,...: only these steps of the forge scenarios (to show one at a time what
 * a controller does with it); unset: all. */
static int step_on(const char *name) {
  const char *e = getenv("FAKE_PLANT_STEPS");
  return !e || strstr(e, name) != NULL;
}

/* Forged messages beside the genuine lockstep plant (issue 13): well-formed, with the right
 * fingerprint, on the sensor channel.
 *   forge_period  a lone batch of period 2^62, one of INT64_MAX (period + 1 overflows), a lone
 *                 jump ahead and a lone old count: none is answered, and the genuine plant is
 *                 controlled throughout bit for bit as the in-process law (no restart, no FAULT);
 *                 then the plant's count starts from 0 again without a start request (a DAQ
 *                 restarted): the lower count is followed after one period, as a fresh start
 *   forge_start   start requests (period -1; one a realtime warm-up) mid-run: ignored (the law is
 *                 not reset) and counted in the status; after a silence that ends in FAULT a
 *                 start request is a restarted plant's, and is answered with u(0)
 *   sample_forge  per-sample input: a conflicting duplicate (same index, another value: the period
 *                 unused, counted) at 20; a period missing a sample whose silence lasts one beamctl
 *                 timeout at 30: missed rises by 1, not 2; an identical duplicate (the period used)
 *                 at 40; a lone sample 2^62 at 50 and one INT64_MAX at 55 (no FAULT, the periods
 *                 around them used); the source's count restarting at 0 at 70: followed after one
 *                 period
 *   contract, sample_contract  the plant's own messages by the other timing contract
 *                 (latch_periods 1 - L): its start requests after the start, before any data (when
 *                 one of the table's contract would be answered again), are not answered; periods
 *                 40 .. 43 are not answered by the law, only by the lockstep timeouts' safe outputs
 *                 (FAULT from the third); period 44, by the table's contract again, is controlled
 *                 (a restart from the outputs) */
static int forge_scenario(sb_tp_t *l, pid_t ctl, const char *what) {
  const int n = G.n, K = 100;
  const int starts = !strcmp(what, "forge_start"), contract = strstr(what, "contract") != NULL;
  const int forged = !contract && !starts; /* forge_period, sample_forge */
  const int ps = !strcmp(what, "sample_forge") || !strcmp(what, "sample_contract");
  const int k_refuse = 40, n_refuse = 4; /* contract: the periods of the other contract */
  double x[MROF_MAX_N] = {0}, u[MROF_MAX_M] = {0}, y[MROF_MAX_NP], uh[MROF_MAX_M];
  for (int i = 0; i < n / 2; ++i) x[i] = 1e-6 / (1 + i);
  mrof_status_t st;
  int refused = 0; /* contract: messages of the other contract sent */
  if (!ps) { /* start request; the controller may not be subscribed yet: repeat until answered */
    if (!start_handshake(l, 50)) return 0;
    latch_at(0, u);
  }
  if (contract && !ps) { /* start requests by the other contract, where one of ours would be taken
                            again (no data yet): nothing comes */
    src_latch = 1 - L;
    for (int tries = 0; tries < 3; ++tries, ++refused) { /* (within beamctl's lockstep timeout) */
      const int64_t since = cs_seq;
      publish_batch(l, -1, NULL, 0);
      CHECK(!wait_answer(l, 0, -1, since, 50), "a start request of latch_periods %d was answered with u(0)", src_latch);
    }
    src_latch = L;
  }
  cmd_hook = forge_on_cmd;
  F.contract = contract;
  int mismatches = 0, timeouts = 0, restart_next = ps; /* per-sample: the first period starts the law */
  int64_t base = 0, missed_before = -1, missed_after = -1;
  const int k_restart = 70;
  for (int k = 0; k < K; ++k) {
    if (k == k_restart && !starts && !contract && step_on("restart")) {
      base = k_restart; /* the count starts again from 0: what was received is for the old one's periods */
      cs_clear();
    }
    const int64_t idx = k - base;
    sample_period(x, u, y);
    double uk[MROF_MAX_M];
    memcpy(uk, u, sizeof uk);
    /* the forger, just before the genuine message */
    F.expect = idx + 1 + L;
    if (!ps && !starts && !contract && step_on("forge")) {
      if (k == 20) forge_batch(l, INT64_C(1) << 62, y, 0);
      if (k == 30) forge_batch(l, INT64_MAX, y, 0);
      if (k == 40) forge_batch(l, idx + 7, y, 0);
      if (k == 50) forge_batch(l, idx - 30, y, 0);
    } else if (starts) {
      if (k == 20) forge_batch(l, -1, NULL, 0);
      if (k == 30) forge_batch(l, -1, NULL, mono_ns() + 20000000); /* a warm-up request */
      if (k == 40) {
        forge_batch(l, -1, NULL, 0);
        forge_batch(l, -1, NULL, 0);
      }
    } else if (ps && !contract && step_on("forge")) {
      if (k == 50) forge_sample(l, INT64_C(1) << 62, y);
      if (k == 55) forge_sample(l, INT64_MAX, y);
    }
    /* periods that must stay unanswered: the conflicting duplicate (20), the missing sample (30),
       the first period of a new count (its first sample is held until the next confirms it), the
       periods of the other contract */
    const int conflict = forged && ps && k == 20 && step_on("conflict");
    const int missing = forged && ps && k == 30 && step_on("missing");
    const int refuse = contract && k >= k_refuse && k < k_refuse + n_refuse;
    const int must_not = conflict || missing || refuse || (forged && k == k_restart && base == k_restart);
    if (missing) {
      F.expect = idx + L; /* the command answering the period before, for its status */
      if (wait_status(l, idx + L, 1000)) missed_before = last_status.missed;
    }
    src_latch = refuse ? 1 - L : L;
    F.refusing = refuse;
    if (refuse) refused += ps ? G.N : 1;
    /* a period of the other contract: beamctl hears nothing, so one lockstep timeout (0.2 s) passes
       in each */
    const int64_t before = cs_seq;
    const cs_entry_t *got = ls_exchange(l, idx, y, ps, must_not ? (refuse ? 250 : 60) : 0, missing ? 3 : -1,
                                        ps && k == 40 && step_on("dup") && !contract ? 4 : -1, conflict ? 5 : -1);
    src_latch = L;
    F.refusing = 0;
    echo_actuator(uh); /* u(k-1) of this step: what the plant says it held over period k */
    if (must_not) {
      CHECK(!got, "period %d (%s) was answered", k,
            conflict ? "a conflicting duplicate sample" : missing ? "a missing sample"
            : refuse ? "another timing contract" : "the first of a new count");
      if (missing) { /* one beamctl timeout passes: its safe output for the period awaited */
        F.expect = idx + 1 + L;
        const cs_entry_t *safe = wait_answer(l, idx + 1 + L, -1, before, 2000);
        CHECK(safe && (safe->flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE), "no safe output for period %lld after "
              "beamctl's timeout", (long long)idx + 1 + L);
      }
      restart_next = 1;
    } else if (!got) {
      timeouts++;
      printf("  no command for period %lld (plant period %d)\n", (long long)(idx + 1 + L), k);
      break;
    } else {
      /* after an unusable period or a new count: afresh, as beamctl restarts */
      ref_answer(idx, y, uh, restart_next, &st);
      restart_next = 0;
      if (!same_cmd(got, &st)) {
        if (mismatches < 3) printf("  period %d: controller %.17g, in-process %.17g\n", k, got->v[0], out_gain * st.u[0]);
        mismatches++;
      }
      if (ps && k == 31 && step_on("missing") && !contract && wait_status(l, idx + 1 + L, 1000))
        missed_after = last_status.missed;
    }
    latch_at(idx + 1, u); /* what was sent for it (a safe output after a timeout), else held */
    advance(x, uk);
  }
  CHECK(timeouts == 0, "the controller stopped answering the genuine plant");
  CHECK(mismatches == 0, "%d commands differ from the in-process law (a forged message reset or moved it)", mismatches);
  report_other();
  const int64_t last_period = K - base + L; /* the command answering the last period */
  CHECK(wait_status(l, last_period, 1000), "no status for command %lld", (long long)last_period);
  printf("  %s: status periods %lld, missed %lld, faults %lld, stale %lld, start requests ignored %lld, "
         "rejected %lld, duplicate samples %lld\n", what, (long long)last_status.periods, (long long)last_status.missed,
         (long long)last_status.faults, (long long)last_status.stale, (long long)last_status.start_ignored,
         (long long)last_status.rejected, (long long)last_status.duplicate_samples);
  CHECK(last_status.faults == contract && last_status.state == SMARTBEAM_CONTROLLER_STATUS_T_STATE_RUNNING,
        "faults %lld, state %d: %s", (long long)last_status.faults, last_status.state,
        contract ? "the periods of another contract must end in one FAULT, and control return"
                 : "forged messages must not make the genuine plant FAULT");
  if (starts) CHECK(last_status.start_ignored == 4, "start requests ignored %lld, expected 4", (long long)last_status.start_ignored);
  if (!ps && forged) /* 2^62 and INT64_MAX are refused by the decoder; the jump, the old count, new count 0: held */
    CHECK(getenv("FAKE_PLANT_STEPS") || last_status.stale == 3, "stale %lld, expected 3 (jump, old count, the new count's first period)",
          (long long)last_status.stale);
  if (ps && forged) {
    printf("  missed %lld before the period missing a sample, %lld after it (one timeout in between)\n",
           (long long)missed_before, (long long)missed_after);
    CHECK(!step_on("missing") || (missed_before >= 0 && missed_after - missed_before == 1), "missed rose by %lld for one incomplete period, expected 1",
          (long long)(missed_after - missed_before));
    CHECK(getenv("FAKE_PLANT_STEPS") || last_status.duplicate_samples >= 2, "duplicates counted %lld, expected 2 or more",
          (long long)last_status.duplicate_samples);
  }
  if (contract) {
    printf("  contract: %d messages of latch_periods %d refused; while the plant spoke it, %d safe outputs (FAULT %s), "
           "%d commands from the law\n", refused, 1 - L, F.safe_refusing, F.fault_refusing ? "seen" : "not seen",
           F.law_refusing);
    CHECK(F.law_refusing == 0, "%d commands from the law for periods of another contract", F.law_refusing);
    CHECK(F.safe_refusing >= 3 && F.fault_refusing, "%d safe outputs (FAULT %s) while the plant spoke another contract, "
          "expected 3 or more and FAULT", F.safe_refusing, F.fault_refusing ? "seen" : "not seen");
    CHECK(last_status.rejected == refused, "rejected %lld, expected the %d messages of another contract",
          (long long)last_status.rejected, refused);
  }
  if (starts) {
    /* the plant goes away: FAULT; then a start request (a restarted plant) is answered */
    cmd_hook = NULL;
    int fault = 0;
    for (int w = 0; w < 40 && !fault; ++w)
      if (wait_cmd(l, -1, 100) && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_FAULT)) fault = 1;
    CHECK(fault, "no FAULT while the plant was silent");
    CHECK(start_handshake(l, 30), "a restarted plant's start request (after FAULT) was not answered with u(0)");
  }
  cmd_hook = NULL;
  CHECK(stop_with_shutdown(l, ctl, starts ? 1 + L : K - base + 1 + L), "no SHUTDOWN command after SIGTERM");
  return 0;
}

/* Backlog (issue 13, item 9): beamctl on its realtime clock, batches every tau stamped on
 * CLOCK_MONOTONIC (a source on a period clock); beamctl is stopped (SIGSTOP) for 1 s while the
 * batches go on, then continued. Every command it sends afterwards must be for a period the plant
 * has not left behind: at least the newest period published - 3 + L (a command answering data k is
 * for k + 1 + L; the udpm socket keeps the oldest of what came meanwhile, which today is answered
 * first). Control must resume. */
static struct {
  int64_t newest, worst_period, worst_newest;
  int after, bad, law_after, n_after;
} B;
static void bl_on_cmd(void) {
  if (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN) return;
  if (B.after) {
    B.n_after++;
    if (last_cmd.period < B.newest - 3 + L) {
      if (B.bad++ == 0 || last_cmd.period - B.newest < B.worst_period - B.worst_newest) {
        B.worst_period = last_cmd.period;
        B.worst_newest = B.newest;
      }
    }
    if (!(last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE)) B.law_after++;
  }
}

static int backlog_scenario(sb_tp_t *l, pid_t ctl) {
  const int64_t tau = (int64_t)llround(G.tau_s * 1e9), dt = delta_ns(), stop_ns = 1000000000;
  double x[MROF_MAX_N] = {0}, u[MROF_MAX_M] = {0}, y[MROF_MAX_NP];
  for (int i = 0; i < G.n / 2; ++i) x[i] = 1e-7 / (1 + i);
  B.newest = -1;
  cmd_hook = bl_on_cmd;
  int64_t next = mono_ns() + 50 * tau, stopped_at = 0, k_cont = -1;
  const int k_stop = 200;
  for (int64_t k = 0;; ++k) {
    for (;;) { /* until the period's end, take what arrives */
      const int64_t left = next - mono_ns();
      if (left <= 0) break;
      if (left > 1000000) {
        sb_tp_handle(l, 1);
      } else {
        sb_tp_handle(l, 0);
        const struct timespec ts = {0, left < 20000 ? (long)left : 20000L};
        nanosleep(&ts, NULL);
      }
    }
    latch_at(k, u); /* the command for k came before its period's end: latched for it */
    sample_period(x, u, y);
    const int64_t now = mono_ns();
    E.t0_ns = now - (G.N - 1) * dt;
    publish_batch(l, k, y, G.Np);
    B.newest = k;
    advance(x, u);
    if (k == k_stop) {
      kill(ctl, SIGSTOP);
      stopped_at = now;
    }
    if (stopped_at && k_cont < 0 && now - stopped_at >= stop_ns) {
      kill(ctl, SIGCONT);
      B.after = 1;
      k_cont = k;
    }
    if (k_cont >= 0 && k >= k_cont + 300) break;
    next += tau;
    if (mono_ns() - next > tau) next = mono_ns(); /* this process was late: no burst to catch up */
  }
  for (int w = 0; w < 20; ++w) sb_tp_handle(l, 10);
  cmd_hook = NULL;
  printf("  backlog: stopped at period %d for %.1f s, continued at %lld; after it %d commands, %d from the law, %d "
         "for a period more than %d behind the newest published (worst: period %lld when %lld was published)\n",
         k_stop, stop_ns / 1e9, (long long)k_cont, B.n_after, B.law_after, B.bad, 3 - L, (long long)B.worst_period,
         (long long)B.worst_newest);
  CHECK(B.bad == 0, "%d commands after SIGCONT for periods the plant had left behind (worst: period %lld, newest "
        "published %lld)", B.bad, (long long)B.worst_period, (long long)B.worst_newest);
  CHECK(B.law_after > 150, "control did not resume after SIGCONT (%d law commands in 300 periods)", B.law_after);
  if (have_status)
    printf("  status: backlog dropped %lld, stale %lld, missed %lld\n", (long long)last_status.backlog_dropped,
           (long long)last_status.stale, (long long)last_status.missed);
  CHECK(stop_with_shutdown(l, ctl, -1), "no SHUTDOWN command after SIGTERM");
  return 0;
}

int main(int argc, char **argv) {
  if (argc != 5 && argc != 6) {
    fprintf(stderr, "usage: fake_plant GAINS URL basic|fault|sample|echo|realtime|garbage|bench|forge_period|"
                    "forge_start|sample_forge|backlog|contract|sample_contract CTL_PID [PERIODS]\n");
    return 2;
  }
  const char *scenario = argv[3];
  const pid_t ctl = (pid_t)atol(argv[4]);
  const int per_sample = !strcmp(scenario, "sample"), fault = !strcmp(scenario, "fault");
  if (strcmp(scenario, "basic") && strcmp(scenario, "echo") && !per_sample && !fault && strcmp(scenario, "realtime") &&
      strcmp(scenario, "garbage") && strcmp(scenario, "bench") && strncmp(scenario, "forge_", 6) &&
      strcmp(scenario, "sample_forge") && strcmp(scenario, "backlog") && !strstr(scenario, "contract")) {
    fprintf(stderr, "fake_plant: unknown scenario %s\n", scenario);
    return 2;
  }
  char err[512];
  if (mrof_gains_load_file(argv[1], NULL, &G, err, sizeof err)) { fprintf(stderr, "%s\n", err); return 2; }
  if (mrof_law_init(&ref, &G, NULL, err, sizeof err)) { fprintf(stderr, "%s\n", err); return 2; }
  E.n = G.m; /* every data message carries an echo of m volts (0 V, applied_period -1 at first) */
  L = src_latch = G.latch_periods;
  cs_clear();
  if (getenv("FAKE_PLANT_DUMP")) dump = fopen(getenv("FAKE_PLANT_DUMP"), "w");
  const long pace_us = getenv("FAKE_PLANT_PACE_US") ? atol(getenv("FAKE_PLANT_PACE_US")) : 0;
  sb_tp_t *l = sb_tp_create(argv[2], err, sizeof err);
  if (!l) { fprintf(stderr, "%s\n", err); return 2; }
  sb_tp_subscribe(l, "BEAM_CMD", on_cmd, NULL);
  sb_tp_subscribe(l, "BEAM_CTRL_STATUS", on_status, NULL);
  /* FAKE_PLANT_SPIN_US: shm://, poll this long for the command before sleeping (beamsim's lockstep
     loop does, --spin-us); default 0 */
  if (getenv("FAKE_PLANT_SPIN_US")) sb_tp_set_spin_ns(l, llround(atof(getenv("FAKE_PLANT_SPIN_US")) * 1e3));
  if (!strcmp(scenario, "bench")) {
    bench_scenario(l, ctl, argc > 5 ? atoi(argv[5]) : 5000);
    sb_tp_destroy(l);
    printf("%d passed, %d failed\n", passed, failed);
    return failed ? 1 : 0;
  }
  if (!strcmp(scenario, "realtime") || !strcmp(scenario, "garbage") || !strncmp(scenario, "forge_", 6) ||
      !strcmp(scenario, "sample_forge") || !strcmp(scenario, "backlog") || strstr(scenario, "contract")) {
    if (!strcmp(scenario, "realtime")) realtime_scenario(l, ctl);
    else if (!strcmp(scenario, "backlog")) backlog_scenario(l, ctl);
    else if (strcmp(scenario, "garbage")) forge_scenario(l, ctl, scenario);
    else garbage_scenario(l, ctl);
    sb_tp_destroy(l);
    printf("%d passed, %d failed\n", passed, failed);
    return failed ? 1 : 0;
  }

  const int n = G.n, m = G.m, Np = G.Np;
  const int echo = !strcmp(scenario, "echo");
  status_hook = ls_on_status;
  if (echo) out_gain = 0.5; /* run_process_test.sh starts beamctl with --out-gain 0.5 */
  double x[MROF_MAX_N] = {0}, u[MROF_MAX_M] = {0}, y[MROF_MAX_NP], uh[MROF_MAX_M];
  /* a displaced beam: modal displacements of a few micrometres */
  for (int i = 0; i < n / 2; ++i) x[i] = 1e-6 / (1 + i);
  const double x_start = norm(x, n);
  mrof_status_t st;

  int64_t k = 0;
  if (!per_sample) { /* u(0) (and with L = 1 u(1)), checked; the plant latches u(0) at period 0 */
    if (!start_handshake(l, 50)) goto out;
    latch_at(0, u);
  }
  int mismatches = 0, timeouts = 0, saw_fault = 0, recovered_at = -1, resent = 0, differing = 0;
  /* echo: the periods whose command is late (the plant then holds the previous one, see below):
     the batch it answers is stamped on CLOCK_MONOTONIC with the command's deadline (the batch's
     boundary, L tau later) 3 ms in the past; the others with the deadline 20 ms ahead. beamctl
     must report slack_ns < 0 and count them in late. */
  const int64_t late_by = 3000000, ahead = 20000000, t_per = (int64_t)G.N * delta_ns(),
                lead = L * llround(G.tau_s * 1e9);
#define LATE_PERIOD(k) (echo && ((k) + 1) % 7 == 3) /* the command for period k + 1 comes late */
  int planned_late = 0;
  const int K = 300, pause_at = 100;
  for (; k < K; ++k) {
    sample_period(x, u, y);  /* samples of period k, under the u held over it (echoed in E) */
    if (fault && k == pause_at) {
      /* go silent: the controller times out and must say so, with the safe output */
      saw_fault = 0;
      for (int w = 0; w < 40 && !saw_fault; ++w)
        if (wait_cmd(l, -1, 100) && (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_FAULT) &&
            (last_cmd.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE))
          saw_fault = 1;
      CHECK(saw_fault, "no safe FAULT command while the plant was silent");
      for (int i = 0; i < m; ++i) CHECK(last_cmd.volts[i] == 0.0, "safe output is not 0 V");
      /* the plant's watchdog: 0 V for 5 periods (no command), then it resumes with period k + 5,
         echoing the watchdog's 0 V */
      const double zero[MROF_MAX_M] = {0};
      latch(-1, SMARTBEAM_SENSOR_BATCH_T_APPLIED_WATCHDOG, zero, u);
      for (int s = 0; s < 5; ++s) advance(x, u);
      k += 5;
      sample_period(x, u, y);
    }
    double uk[MROF_MAX_M]; /* u(k), held over period k: the latch below sets u to u(k+1) */
    memcpy(uk, u, sizeof uk);
    if (pace_us > 0) {  /* FAKE_PLANT_PACE_US: a logger on UDP keeps up with a paced loop */
      const struct timespec ts = {0, pace_us * 1000L};
      nanosleep(&ts, NULL);
    }
    /* per-sample: period 50 misses a sample, period 70 has one sample with another echo; neither
       may be answered */
    const int unanswered = per_sample && (k == 50 || k == 70);
    const cs_entry_t *got = NULL; /* the answer to period k: the command for k + 1 + L */
    for (int tries = 0; tries < 5 && !got; ++tries) {  /* UDP may drop: ask again */
      if (tries > 0) resent++;
      const int64_t since = cs_seq;
      if (per_sample) publish_samples(l, k, y, k == 50 ? 3 : -1, k == 60 ? 4 : -1, k == 70 ? 6 : -1);
      else {
        if (echo) E.t0_ns = mono_ns() - t_per - lead + (LATE_PERIOD(k + L) ? -late_by : ahead);
        publish_batch(l, k, y, Np);
      }
      got = wait_answer(l, k + 1 + L, k, since, unanswered ? 50 : 500);
      if (unanswered) break;  /* the unusable period gets no answer */
    }
    echo_actuator(uh); /* u(k-1) of this step: what the plant says it held over period k */
    if (unanswered) {
      CHECK(!got, "period %lld (a %s) was answered", (long long)k, k == 50 ? "missing sample" : "period of two echoes");
    } else if (!got) {
      timeouts++;
      break;
    } else {
      /* a fresh start from the reconstructed state and the echoed held voltages, as beamctl must
         do: the plant's return after its silence; per-sample after an unusable period, and at the
         start (per-sample input has no start request) */
      const int fresh = (fault && k == pause_at + 5) || (per_sample && (k == 51 || k == 71 || k == 0));
      if (fault && k == pause_at + 5) {
        recovered_at = (int)k;
        CHECK(!(got->flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE), "no control right after the plant returned");
      }
      ref_answer(k, y, uh, fresh, &st);
      if (!same_cmd(got, &st)) {
        if (mismatches < 3) printf("  period %lld: controller %.17g, in-process %.17g\n", (long long)(k + 1 + L), got->v[0], out_gain * st.u[0]);
        mismatches++;
      }
    }
    /* the latch for period k + 1: the command received for it (L = 0: the answer just received; L =
       1: the answer to k - 1, or u(1)), except in the echo scenario where the plant sometimes holds
       the previous one (as when a command comes late) or clamps it; none came: the plant holds */
    const cs_entry_t *c = cs_get(k + 1);
    if (!c) {
      E.flags = SMARTBEAM_SENSOR_BATCH_T_APPLIED_HELD; /* E.period, E.v and u stay */
    } else if (LATE_PERIOD(k)) { /* the command came after the latch: held, never applied inside the period */
      E.flags = SMARTBEAM_SENSOR_BATCH_T_APPLIED_HELD;
      differing++;
      planned_late++;
    } else if (echo && (k + 1) % 11 == 5) {
      double v[MROF_MAX_M];
      for (int i = 0; i < m; ++i) v[i] = 0.9 * c->v[i];
      latch(k + 1, SMARTBEAM_SENSOR_BATCH_T_APPLIED_CLAMPED, v, u);
      differing++;
    } else {
      latch(k + 1, 0, c->v, u);
    }
    advance(x, uk);  /* x(k+1) = Phi_tau x(k) + Gamma_tau u(k) (not u(k+1), latched above) */
  }
  CHECK(timeouts == 0, "controller stopped answering at period %lld", (long long)k);
  CHECK(mismatches == 0, "%d commands differ from the in-process law", mismatches);
  const double decay = norm(x, n) / x_start;
  printf("  %s: %lld periods, state norm %.3e of the start\n", scenario, (long long)k, decay);
  CHECK(decay < 1e-3, "the vibration did not decay (%.3e)", decay);
  if (fault) CHECK(recovered_at == pause_at + 5, "no recovery");
  if (echo) printf("  echo: %d periods held the previous command or clamped it\n", differing);
  wait_status(l, last_cmd.period, 1000);  /* the counters below as of the last command */
  {
    /* The slack, in every status of a law command. With the batch times on a simulated clock
       (basic, fault, sample) beamctl estimates it as Delta - (publish - arrival): at most Delta,
       and positive when it keeps up (lockstep on a loaded machine may miss a few). echo: the
       deadline on CLOCK_MONOTONIC, 20 ms ahead or 3 ms past. */
    static int32_t sl[LS_K];
    int ns = 0, pos = 0, above = 0, neg = 0, absent = 0, late_seen = 0, late_ok = 0, ahead_bad = 0;
    const int32_t dt = (int32_t)delta_ns();
    for (int pk = 2; pk <= K + L && pk < LS_K; ++pk) {
      if (!LS.has[pk]) { absent++; continue; }
      if (LS.safe[pk]) continue;
      const int32_t sv = LS.slack[pk];
      neg += sv < 0;
      if (LATE_PERIOD(pk - 1)) {
        late_seen++;
        late_ok += sv < -late_by + dt && sv > -late_by - 500000000;
        continue;
      }
      sl[ns++] = sv;
      pos += sv > 0;
      if (echo) ahead_bad += !(sv > 0 && sv <= ahead);
      else above += sv > dt + lead;
    }
    qsort(sl, (size_t)ns, sizeof sl[0], cmp_i32);
    if (ns > 0)
      printf("  slack over %d law commands [us]: median %.1f, min %.1f, max %.1f, %d positive; %d late commands "
             "reported as late: %d of %d; status late %lld\n", ns, sl[ns / 2] / 1e3, sl[0] / 1e3, sl[ns - 1] / 1e3, pos,
             late_seen, late_ok, late_seen, have_status ? (long long)last_status.late : -1LL);
    /* beamctl's status telemetry may drop statuses when its I/O thread falls behind a
       free-running peer (it never blocks the control path for them; counted as out overflow):
       every status that arrived is checked, the counts against beamctl's cumulative counters */
    CHECK(ns >= 10, "slack_ns in only %d statuses", ns);
    if (echo) {
      CHECK(late_seen >= 1 && late_ok == late_seen && have_status && last_status.late >= planned_late,
            "late commands: %d of %d statuses (of %d planned) with slack_ns near -%lld us; status late %lld",
            late_ok, late_seen, planned_late, (long long)(late_by / 1000),
            have_status ? (long long)last_status.late : -1LL);
      CHECK(ahead_bad == 0, "%d statuses of commands due 20 ms ahead with a slack outside (0, 20 ms]", ahead_bad);
    } else {
      CHECK(above == 0, "%d statuses with a slack above Delta + L tau = %lld ns", above, (long long)(dt + lead));
      /* how many are positive depends on the host's load (a publish more than Delta after the
         arrival is late): at least some, the distribution itself is run_bench.sh's slack rows */
      CHECK(pos >= 1, "slack positive in none of %d statuses (median %d ns)", ns, ns > 0 ? sl[ns / 2] : 0);
    }
    CHECK(have_status && last_status.late >= neg && last_status.late <= neg + absent + 2, /* + commands 0 and 1 */
          "status late %lld, %d negative slacks seen (%d statuses missing)", have_status ? (long long)last_status.late : -1LL,
          neg, absent);
  }
  if (have_status) {
    printf("  status: periods %lld, missed %lld, faults %lld, dropped %lld, duplicate %lld, compute %d ns; "
           "periods sent again %d\n",
           (long long)last_status.periods, (long long)last_status.missed, (long long)last_status.faults,
           (long long)last_status.dropped_samples, (long long)last_status.duplicate_samples, last_status.compute_ns,
           resent);
    if (fault) CHECK(last_status.faults >= 1, "fault not counted");
    if (echo)  /* the last period's echo is counted when its batch arrives, after the last status */
      CHECK(last_status.echo_mismatch == differing - (K % 7 == 3 || K % 11 == 5),
            "echo_mismatch %lld, expected %d", (long long)last_status.echo_mismatch, differing);
    else
      CHECK(last_status.echo_mismatch == 0, "echo_mismatch %lld with a plant that latched every command",
            (long long)last_status.echo_mismatch);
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
  /* SIGTERM: the last command is the safe output, flagged SHUTDOWN, for the first period no command
     was sent for (the last period's answer was for K + L) */
  CHECK(stop_with_shutdown(l, ctl, K + 1 + L), "no SHUTDOWN command after SIGTERM");
out:
  sb_tp_destroy(l);
  if (dump) fclose(dump);
  printf("%d passed, %d failed\n", passed, failed);
  return failed ? 1 : 0;
}
