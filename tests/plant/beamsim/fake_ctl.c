/*
 * fake_ctl - a scripted controller on the bus that checks beamsim's side of the protocol. It
 * answers sensor periods with known voltages (dropping, withholding, misnumbering or flagging
 * some on purpose), records every batch / sample and truth message, and at the end replays the
 * run in process (plant_sim with the exact ZOH, the same model and disturbance, the voltages the
 * truth says were applied) to check the published samples and states to 1e-12. In every scenario
 * the echo of each sensor message (applied_period, applied_flags, applied_volts) must equal the
 * truth of its period bit for bit, the volts held must be those of the command it names, and every
 * sensor message must carry the plant's timing contract (latch_periods).
 *
 * usage: fake_ctl MODEL.json URL SCENARIO READY_FILE   (URL: any LCM URL or shm://NAME)
 *        fake_ctl MODEL.json - SCENARIO --args        beamsim's options for the scenario, one per
 *                                                     line (durations in periods of this model)
 *        fake_ctl MODEL.json - SCENARIO --report      what beamsim's stderr must show: "R ERE" lines
 *                                                     its final report must match, "W ERE" lines
 *                                                     exactly one line of it must match
 * Periods, not seconds: every scenario works on any tau and N.
 *
 * The timing contract is the model's gain table's, L = controller.latch_periods (the plant takes
 * the same from its model): batch k is answered with the command for period k + 1 + L (`lead`
 * 1 + L), answering k; a start request with u(0), and with L = 1 u(1) too (answers -1). With L = 1
 * the lockstep plant waits after batch k for the command of k + 1, which answers batch k - 1, and
 * re-publishes batches k - 1 and k when it does not come: "the batch never answered" and "the
 * command withheld" below are the answers to batches one period earlier than the command's period
 * minus one, and two batches are re-published where one is with L = 0.
 *   lockstep  beamsim --integrator zoh, 100 periods, --cmd-timeout 0.1 --retries 2 --gone-after 0
 *             start request answered; batch 20's first copy unanswered (the plant must re-publish);
 *             batch 40 never answered (3 copies, with L = 1 batch 41's too, then period 41 + L
 *             holds period 40 + L's volts, flagged NO_COMMAND, echo APPLIED_HELD); 500 V for period
 *             30 (clamped to the 200 V limit, FLAG_CLAMPED); the command for period 46 withheld
 *             (batch 45 re-published, with L = 1 batch 44 too) and sent late on purpose, after
 *             batch 46 (period 46 holds 45's volts, NO_COMMAND | LATE, and command 46 is never
 *             applied; with L = 1 the command for 47 goes out after it, so that the plant, which
 *             waits for 47 after batch 46, has seen the late one); stale and misnumbered commands
 *             before period 51's; SHUTDOWN with 3 / -3 V for period 70 (the plant applies 0 V from
 *             period 70, whatever the SHUTDOWN carries, and stops waiting; the watchdog stays
 *             armed: 71, 72 NO_COMMAND at 0 V, 73.. WATCHDOG)
 *   delay     as lockstep, with beamsim --cmd-delay 3 Delta: the replay holds the previous period's
 *             volts over the first 3 sub-intervals of each period (exact), and a replay that
 *             switches at k tau does not match the truth
 *   sample    beamsim --output sample --integrator zoh, 30 periods: per-sample messages
 *             assembled into periods; periods 0 .. L at 0 V (no start request: the first command a
 *             controller can send answers period 0's samples), then every command applied, but the
 *             one for period 20, sent late on purpose after period 20's samples (period 20 holds
 *             19's volts, NO_COMMAND | LATE, every sample's echo APPLIED_HELD); with L = 1 the
 *             answers to periods 27 and 28 go out in reverse order after period 28 (the one for
 *             period 30, never run, first: kept, and dropped uncounted when the run ends)
 *   openloop  beamsim --open-loop --integrator zoh, 100 periods: listen only; 0 V, no flags
 *   realtime  beamsim --clock realtime --integrator zoh, 300 periods: each batch answered at
 *             once; batch k published at (k+1) tau - Delta (its utime against batch 0's, and Delta
 *             before the truth of period k, which goes out at the latch of k + 1); period 0 holds
 *             u(0) (and period 1 u(1) with L = 1), the answer to the start requests the plant sends
 *             20 and 10 ms before it; the prompt answer latched at the boundary it names
 *             (applied_period == k, margin in (0, lead tau]) when it made its slack (Delta with
 *             L = 0, tau + Delta with L = 1; how often is the latency's business, reported, not
 *             required, but at least half the periods with L = 1; a miss is held and counted
 *             late), and never one sent after the latch (its send time against the batch's and the
 *             truth's publish times); the command for period 150 sent late on purpose (a slow step:
 *             tau/2 - Delta after batch 149, so it arrives inside period 150): never applied,
 *             period 150 holds 149's volts with NO_COMMAND | LATE; no answer after batch 259:
 *             periods 261 + L, 262 + L hold 260 + L's volts (HELD), then the watchdog's 0 V
 *             (WATCHDOG); the replay is exact
 *   realtime_sample  the same with --output sample: sample j of period k published at k tau + j
 *             Delta (its utime against sample 0's)
 *   realtime_early  realtime, the command a period ahead of its latch: the L = 1 contract (refused
 *             with an L = 0 model): each command waits for its own boundary (the replay is exact),
 *             and at least half the periods latch their own command whatever the transport's latency
 *   gone      beamsim --integrator zoh, 50 periods, --cmd-timeout 0.05 --retries 1 --gone-after 3:
 *             answers batches 0..9 only (the last command for period 10 + L); then periods
 *             11 + L, 12 + L hold its volts (NO_COMMAND, echo HELD), then 0 V (the default
 *             --watchdog 2: NO_COMMAND | WATCHDOG), and after 3 misses the plant stops waiting
 *   contract  beamsim --latch-periods 1 - L (the other contract), 30 periods, lockstep, --cmd-timeout
 *             0.05 --retries 1 --gone-after 3: every command answering data is refused and
 *             counted ("another contract"), said once on stderr; the answers to the start request
 *             (answers -1) pass: periods 0 .. L hold them, then held, then the watchdog's 0 V; the
 *             sensor messages carry the plant's contract
 *   observe   beamsim --duration 0.3 closed loop with the real beamctl: only listens; every period
 *             commanded, and the vibration after 0.1 s below the open-loop one (replayed)
 * Writes READY_FILE once subscribed. Prints "N passed, M failed"; exits non-zero on any failure.
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <time.h>

#include "plant_dist.h"
#include "plant_model.h"
#include "plant_sim.h"
#include "sb_transport.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_plant_truth_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"

#define KMAX 400
static int passed, failed;
#define CHECK(cond, ...)            \
  do {                              \
    if (cond) {                     \
      passed++;                     \
    } else {                        \
      failed++;                     \
      printf("FAIL: " __VA_ARGS__); \
      printf("\n");                 \
    }                               \
  } while (0)

static plant_model_t *md;
static sb_tp_t *tp;
static const char *scenario;
static int N, p, m;
static int64_t tau_ns, dt_ns;
static uint64_t source = 1; /* this controller's id in its commands (random: main) */

typedef struct rec_batch {
  int copies;
  int64_t first_arrival_ns;
  double y[PLANT_MAX_N * PLANT_MAX_P];
  uint64_t have_mask[(PLANT_MAX_N + 63) / 64]; /* per-sample */
  int have;
  bool answered;
  int64_t utime;           /* publish time of the first copy (first sample) [us] */
  int64_t last_utime;      /* per-sample: publish time of the period's last sample [us] */
  int64_t arrival_utime;   /* CLOCK_REALTIME at the first reception of the batch (last sample) [us] */
  bool echo_got;
  int echo_bad;            /* samples of the period whose echo differs from the first's */
  int64_t echo_period;
  int32_t echo_flags;
  int echo_n;
  double echo_u[PLANT_MAX_M];
} rec_batch_t;
typedef struct rec_truth {
  bool got;
  int32_t flags;
  double t, tip_w, tip_v, force, u[PLANT_MAX_M];
  int nstates;
  double x[2 * PLANT_MAX_MODES];
  int64_t arrival_ns, utime, applied_period;
  int32_t margin_ns;
} rec_truth_t;
static rec_batch_t B[KMAX];
static int64_t sent_utime[KMAX]; /* CLOCK_REALTIME just before the first command for period k was sent */
static rec_truth_t T[KMAX];
static int start_requests, header_errors, bad_truths;

static bool same_u(const double *a, const double *b) {
  for (int i = 0; i < m; ++i)
    if (a[i] != b[i]) return false;
  return true;
}

/* the echo of one sensor message into the record of its period (every copy and sample alike) */
static void record_echo(rec_batch_t *r, int64_t ap, int32_t af, int n, const double *u) {
  if (n < 0 || n > PLANT_MAX_M) n = PLANT_MAX_M + 1;
  if (!r->echo_got) {
    r->echo_got = true;
    r->echo_period = ap;
    r->echo_flags = af;
    r->echo_n = n;
    if (n <= PLANT_MAX_M) memcpy(r->echo_u, u, sizeof(double) * (size_t)n);
    return;
  }
  if (ap != r->echo_period || af != r->echo_flags || n != r->echo_n ||
      (n <= PLANT_MAX_M && memcmp(u, r->echo_u, sizeof(double) * (size_t)n)))
    r->echo_bad++;
}

static int64_t now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}
static int64_t now_utime(void) { /* the plant's utime clock */
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

/* the timing contracts: the table's (this controller's) and the plant's */
static int LP, PL;

static bool is(const char *name) { return !strcmp(scenario, name); }
static bool lockstep_like(void) { return is("lockstep") || is("delay"); }
static bool realtime_like(void) { return is("realtime") || is("realtime_sample") || is("realtime_early"); }
static bool per_sample(void) { return is("sample") || is("realtime_sample"); }
/* the period whose command is sent late on purpose (after its latch), -1 none */
static int64_t late_period(void) { return lockstep_like() ? 46 : realtime_like() ? 150 : is("sample") ? 20 : -1; }
/* realtime: the last batch answered (the controller falls silent after it); lockstep: the batch
 * never answered, the SHUTDOWN's period; gone: the last batch answered */
enum { RT_LAST_ANSWERED = 259, WATCHDOG = 2, NEVER_ANSWERED = 40, SHUTDOWN_PERIOD = 70, GONE_LAST = 9 };
/* batch k is answered with the command for period k + lead, lead = 1 + L (main) */
static int lead = 1;
static int periods_of(void);

/* the voltages the script sends for period k */
static void volts_for(int64_t k, double *u) {
  u[0] = 50.0 * sin(0.3 * (double)k);
  if (m > 1) u[1] = 50.0 * cos(0.3 * (double)k);
  for (int i = 2; i < m; ++i) u[i] = 0;
  if (lockstep_like() && k == 30) {
    u[0] = 500.0;
    if (m > 1) u[1] = -500.0;
  }
}

static void send_cmd(int64_t period, int64_t answers, int32_t flags, const double *u) {
  smartbeam_actuator_cmd_t c = {.schema = SMARTBEAM_ACTUATOR_CMD_T_SCHEMA, .utime = 0, .source = (int64_t)source,
                                .period = period, .answers = answers, .flags = flags, .nchannels = (int16_t)m, .volts = (double *)u};
  unsigned char buf[1024];
  const int n = smartbeam_actuator_cmd_t_encode(buf, 0, sizeof buf, &c);
  if (period >= 0 && period < KMAX && !sent_utime[period]) sent_utime[period] = now_utime();
  if (n > 0) sb_tp_publish(tp, "BEAM_CMD", buf, (size_t)n);
}

/* What the script does once period k's samples are in (copy = 1 for the first reception). */

static void answer(int64_t k, int copy) {
  double u[PLANT_MAX_M];
  if (is("openloop") || is("observe")) return;
  const int64_t L = late_period();
  if (realtime_like()) {
    if (k == L - 1) { /* a slow step: the command for L goes out tau/2 - Delta after batch L - 1 */
      const struct timespec slow = {.tv_sec = 0, .tv_nsec = (long)(tau_ns / 2 - dt_ns)};
      nanosleep(&slow, NULL);
      volts_for(L, u);
      send_cmd(L, L - lead, 0, u);
    }
    if (k + lead == L) return; /* the command for L in time: never sent */
  } else if (L >= 0) {
    if (k + lead == L) return; /* withheld: sent after batch L, once the plant has given up on it */
    /* L = 1: the answer to batch L - 1 (for L + 1) goes out after the late one, so that the plant,
       which waits for it after batch L, takes the late one first */
    if (k + lead == L + 1 && k < L) return;
    if (k == L && copy == 1) {
      volts_for(L, u);
      send_cmd(L, L - lead, 0, u);
      if (lead > 1) {
        volts_for(L + 1, u);
        send_cmd(L + 1, L + 1 - lead, 0, u);
      }
    }
  }
  if (lockstep_like()) {
    if (k == 20 && copy == 1) return;            /* lost: the plant must ask again */
    if (k == NEVER_ANSWERED) return;             /* never answered */
    if (k + lead > SHUTDOWN_PERIOD) return;      /* the controller has shut down */
    if (k == 50) {                               /* noise first: a stale and a misnumbered command */
      const double junk[PLANT_MAX_M] = {99, 99, 99, 99};
      send_cmd(10, 10 - lead, 0, junk);
      send_cmd(60, 60 - lead, 0, junk);
    }
    if (k + lead == SHUTDOWN_PERIOD) {
      const double safe[PLANT_MAX_M] = {3, -3};
      send_cmd(SHUTDOWN_PERIOD, k, SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN | SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE, safe);
      return;
    }
  }
  if (is("sample") && lead > 1) { /* the answers to the last two periods but one in reverse order */
    const int K = periods_of();
    if (k == K - 3) return;
    if (k == K - 2) {
      volts_for(k + lead, u);
      send_cmd(k + lead, k, 0, u);
      volts_for(k - 1 + lead, u);
      send_cmd(k - 1 + lead, k - 1, 0, u);
      return;
    }
  }
  if (is("gone") && k > GONE_LAST) return;
  if (realtime_like() && k > RT_LAST_ANSWERED) return;
  volts_for(k + lead, u);
  send_cmd(k + lead, k, 0, u);
}

static void batch(const smartbeam_sensor_batch_t *b) {
  if (b->latch_periods != PL && header_errors++ < 3)
    printf("  sensor batch of period %lld says latch_periods %d, the plant's is %d\n", (long long)b->period,
           b->latch_periods, PL);
  if (b->period == -1) {
    if (b->nsamples != 0 || b->nchannels != 0 || b->nvalues != 0 || b->nactuators != 0) header_errors++;
    start_requests++;
    if (!strcmp(scenario, "observe")) return;
    double u[PLANT_MAX_M];
    for (int j = 0; j <= LP; ++j) { /* u(0), and u(1) when latched one period later */
      volts_for(j, u);
      send_cmd(j, -1, 0, u);
    }
    return;
  }
  const int64_t k = b->period;
  if (k < 0 || k >= KMAX) {
    header_errors++;
    return;
  }
  if (b->schema != SMARTBEAM_SENSOR_BATCH_T_SCHEMA || b->first_sample != k * N || b->t0_ns != k * tau_ns ||
      b->dt_ns != dt_ns || b->nsamples != N || b->nchannels != p || b->nvalues != N * p) {
    if (header_errors++ < 3)
      printf("  bad batch header: period %lld first %lld t0 %lld dt %d ns %d nc %d nv %d\n", (long long)k,
             (long long)b->first_sample, (long long)b->t0_ns, b->dt_ns, b->nsamples, b->nchannels, b->nvalues);
    return;
  }
  rec_batch_t *r = &B[k];
  record_echo(r, b->applied_period, b->applied_flags, b->nactuators, b->applied_volts);
  if (r->copies++ == 0) {
    r->first_arrival_ns = now_ns();
    r->arrival_utime = now_utime();
    r->utime = b->utime;
    memcpy(r->y, b->volts, sizeof(double) * (size_t)(N * p));
  } else if (memcmp(r->y, b->volts, sizeof(double) * (size_t)(N * p))) {
    header_errors++; /* a repeat must be the same batch */
  }
  answer(k, r->copies);
}

static void sample(const smartbeam_sensor_sample_t *s) {
  const int64_t k = s->sample / N;
  const int j = (int)(s->sample % N);
  if (s->sample < 0 || k >= KMAX || s->nchannels != p || s->t_ns != k * tau_ns + j * dt_ns ||
      s->latch_periods != PL) {
    header_errors++;
    return;
  }
  rec_batch_t *r = &B[k];
  record_echo(r, s->applied_period, s->applied_flags, s->nactuators, s->applied_volts);
  if (j == 0 && !r->utime) r->utime = s->utime;
  if (j == N - 1 && !r->last_utime) r->last_utime = s->utime;
  const uint64_t bit = 1ull << (j % 64);
  if (r->have_mask[j / 64] & bit) return; /* a repeat */
  r->have_mask[j / 64] |= bit;
  memcpy(r->y + (size_t)j * p, s->volts, sizeof(double) * (size_t)p);
  if (++r->have == N) {
    r->copies = 1;
    r->first_arrival_ns = now_ns();
    r->arrival_utime = now_utime();
    answer(k, 1);
  }
}

static void truth(const smartbeam_plant_truth_t *t) {
  if (t->period < 0 || t->period >= KMAX || t->m != m || t->nstates > 2 * PLANT_MAX_MODES) {
    bad_truths++;
    return;
  }
  rec_truth_t *r = &T[t->period];
  r->got = true;
  r->flags = t->flags;
  r->t = t->t;
  r->tip_w = t->tip_w;
  r->tip_v = t->tip_v;
  r->force = t->force;
  r->nstates = t->nstates;
  r->arrival_ns = now_ns();
  r->utime = t->utime;
  r->applied_period = t->applied_period;
  r->margin_ns = t->cmd_margin_ns;
  memcpy(r->u, t->applied_volts, sizeof(double) * (size_t)m);
  memcpy(r->x, t->state, sizeof(double) * (size_t)t->nstates);
}

/* transport handlers: decode with the generated types, then record */
#define HANDLER(name, type, fn)                                                    \
  static void name(const char *ch, const void *data, size_t len, void *user) {    \
    (void)ch; (void)user;                                                          \
    type msg;                                                                      \
    if (type##_decode(data, 0, (int)len, &msg) < 0) {                              \
      header_errors++;                                                             \
      return;                                                                      \
    }                                                                              \
    fn(&msg);                                                                      \
    type##_decode_cleanup(&msg);                                                   \
  }
HANDLER(on_batch, smartbeam_sensor_batch_t, batch)
HANDLER(on_sample, smartbeam_sensor_sample_t, sample)
HANDLER(on_truth, smartbeam_plant_truth_t, truth)


/* Replays periods 0..K-1 with the truth's applied voltages (the previous period's over the first
 * delay_subs sub-intervals: --cmd-delay); compares samples and states, which must match to 1e-12
 * when `match`. Returns the largest state difference over the peak. */
static double replay(int K, bool match, int delay_subs) {
  char err[512];
  plant_sim_config_t c;
  plant_sim_config_default(&c);
  c.integrator = PLANT_ZOH;
  plant_sim_t *s = plant_sim_create(md, &c, err, sizeof err);
  plant_dist_config_t dc;
  plant_dist_config_default(&dc);
  plant_dist_t d;
  plant_dist_init(&d, &dc, md->delta_s, err, sizeof err);
  double ey = 0, ymax = 0, ex = 0, xmax = 0, y[PLANT_MAX_P];
  const double zero[PLANT_MAX_M] = {0};
  for (int k = 0; k < K; ++k) {
    for (int jj = 0; jj < N; ++jj) {
      const double *u = jj < delay_subs ? (k > 0 ? T[k - 1].u : zero) : T[k].u;
      plant_sim_step(s, u, plant_dist_force(&d, (int64_t)k * N + jj), y);
      for (int i = 0; i < p; ++i) {
        ey = fmax(ey, fabs(y[i] - B[k].y[jj * p + i]));
        ymax = fmax(ymax, fabs(y[i]));
      }
    }
    const double *x = plant_sim_state(s);
    for (int i = 0; i < T[k].nstates; ++i) {
      ex = fmax(ex, fabs(x[i] - T[k].x[i]));
      xmax = fmax(xmax, fabs(x[i]));
    }
  }
  printf("  replay of %d periods, switching %d sub-intervals after k tau: samples differ by %.2e of their peak, "
         "states by %.2e%s\n", K, delay_subs, ymax > 0 ? ey / ymax : ey, xmax > 0 ? ex / xmax : ex,
         match ? " (tolerance 1e-12)" : "");
  if (match) {
    CHECK(ey <= 1e-12 * ymax, "published samples differ from the replay (%.3e)", ey / ymax);
    CHECK(ex <= 1e-12 * xmax, "truth states differ from the replay (%.3e)", ex / xmax);
  }
  plant_sim_destroy(s);
  return xmax > 0 ? ex / xmax : ex;
}

/* What the plant must hold after latching the command for period P: the script's volts, clamped
 * to the plant's limit (the model's, 200 V: period 30 of lockstep), or 0 V for the SHUTDOWN of
 * period SHUTDOWN_PERIOD (it carries 3 / -3 V). */
static void held_for(int64_t P, double *u) {
  volts_for(P, u);
  for (int i = 0; i < m; ++i) u[i] = fmax(-md->voltage_limit_v, fmin(md->voltage_limit_v, u[i]));
  if (lockstep_like() && P == SHUTDOWN_PERIOD)
    for (int i = 0; i < m; ++i) u[i] = 0;
}

/* The echo against the truth, in every scenario: the same period held, the same volts bit for
 * bit, consistent flags; the volts held are those of the command named (0 V when none); and no
 * period ever holds the command sent late on purpose. */
static void echo_checks(int K) {
  int bad_n = 0, bad_u = 0, bad_p = 0, bad_f = 0, bad_samples = 0, bad_cmd = 0, late_used = 0, bad_margin = 0;
  const int64_t L = late_period();
  for (int k = 0; k < K; ++k) {
    const rec_batch_t *b = &B[k];
    const rec_truth_t *t = &T[k];
    if (!b->echo_got || !t->got) continue; /* counted by common_checks */
    bad_samples += b->echo_bad;
    bad_n += b->echo_n != m;
    if (b->echo_n != m) continue;
    if (memcmp(b->echo_u, t->u, sizeof(double) * (size_t)m)) {
      if (bad_u++ < 3) printf("  period %d: echo %.17g %.17g, truth %.17g %.17g\n", k, b->echo_u[0], b->echo_u[m > 1],
                              t->u[0], t->u[m > 1]);
    }
    bad_p += b->echo_period != t->applied_period;
    const bool no_cmd = t->flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND, wd = t->flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_WATCHDOG;
    const bool held = b->echo_flags & SMARTBEAM_SENSOR_BATCH_T_APPLIED_HELD;
    const bool ewd = b->echo_flags & SMARTBEAM_SENSOR_BATCH_T_APPLIED_WATCHDOG;
    const bool ecl = b->echo_flags & SMARTBEAM_SENSOR_BATCH_T_APPLIED_CLAMPED;
    const bool cl = t->flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_CLAMPED;
    if (held != (no_cmd && !wd) || ewd != wd || ecl != cl || (b->echo_flags & ~7)) {
      if (bad_f++ < 3) printf("  period %d: echo flags %d, truth flags %d\n", k, b->echo_flags, t->flags);
    }
    double want[PLANT_MAX_M] = {0};
    if (t->applied_period >= 0) held_for(t->applied_period, want);
    /* observe: beamctl's volts are unknown here, only 0 V for none */
    const bool check_u = !is("observe") || t->applied_period < 0;
    if (t->applied_period > k || (check_u && !same_u(t->u, want))) {
      if (bad_cmd++ < 3) printf("  period %d holds command %lld: %g %g, expected %g %g\n", k, (long long)t->applied_period,
                                t->u[0], t->u[m > 1], want[0], want[m > 1]);
    }
    late_used += L >= 0 && t->applied_period == L;
    /* latched in time: arrived before the latch (realtime: within the period before it; lockstep:
     * the wait between arrival and use); 0 when none was latched */
    if (!no_cmd && t->applied_period == k) {
      /* the commands of periods 0 .. L answer a start request sent 20 and 10 ms before period 0 */
      const int64_t most = k <= LP ? 25000000 + k * tau_ns : lead * tau_ns;
      if (realtime_like() ? t->margin_ns <= 0 || t->margin_ns > most : t->margin_ns < 0 || t->margin_ns > 1000000000)
        if (bad_margin++ < 3) printf("  period %d: latched with margin %d ns\n", k, t->margin_ns);
    } else if (t->margin_ns != 0) {
      if (bad_margin++ < 3) printf("  period %d: nothing latched, margin %d ns\n", k, t->margin_ns);
    }
  }
  CHECK(bad_n == 0, "%d sensor messages with nactuators != %d", bad_n, m);
  CHECK(bad_samples == 0, "%d sensor messages whose echo differs from another of the same period", bad_samples);
  CHECK(bad_u == 0, "%d periods whose echoed volts differ from the truth's (bit for bit)", bad_u);
  CHECK(bad_p == 0, "%d periods whose echoed applied_period differs from the truth's", bad_p);
  CHECK(bad_f == 0, "%d periods whose echo flags disagree with the truth flags", bad_f);
  CHECK(bad_cmd == 0, "%d periods whose held volts are not those of the command they name", bad_cmd);
  if (L >= 0) CHECK(late_used == 0, "the late command for period %lld was applied in %d periods", (long long)L, late_used);
  CHECK(bad_margin == 0, "%d periods with a wrong command margin", bad_margin);
}

/* The hold as the truth tells it, against the plant's rules: a period without NO_COMMAND holds its
 * own command (or, unflagged, what the previous one held: open loop, period 0 without a start
 * request, after a SHUTDOWN); with NO_COMMAND it holds the previous period's command for up to
 * --watchdog misses in a row, then the watchdog's 0 V (applied_period -1, FLAG_WATCHDOG). */
static void hold_checks(int K) {
  int bad = 0, wd_periods = 0, held_periods = 0;
  int64_t prev = -1, misses = 0;
  for (int k = 0; k < K; ++k) {
    const rec_truth_t *t = &T[k];
    if (!t->got) continue;
    const bool nc = t->flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND, wd = t->flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_WATCHDOG;
    int64_t want;
    bool want_wd = false;
    if (nc) {
      misses++;
      want_wd = misses > WATCHDOG;
      want = want_wd ? -1 : prev;
      wd_periods += want_wd;
      held_periods += !want_wd;
    } else {
      misses = 0;
      want = t->applied_period == k ? k : prev;
    }
    if (wd != want_wd || t->applied_period != want) {
      if (bad++ < 3) printf("  period %d: flags %d, holds %lld; expected %s, holding %lld\n", k, t->flags,
                            (long long)t->applied_period, want_wd ? "WATCHDOG" : "no WATCHDOG", (long long)want);
    }
    prev = t->applied_period;
  }
  printf("  hold: %d periods held after a miss, %d at the watchdog's 0 V\n", held_periods, wd_periods);
  CHECK(bad == 0, "%d periods whose hold or watchdog state breaks the rules (--watchdog %d)", bad, WATCHDOG);
}

static int64_t median64(int64_t *v, int n) {
  for (int i = 1; i < n; ++i) /* insertion sort: n <= KMAX */
    for (int j = i; j > 0 && v[j] < v[j - 1]; --j) {
      const int64_t x = v[j];
      v[j] = v[j - 1];
      v[j - 1] = x;
    }
  return n ? v[n / 2] : 0;
}

/* The command for period L, sent after its latch: never applied; period L holds what L - 1 held
 * (the watchdog's 0 V instead, should L be the watchdog's miss), flagged NO_COMMAND | LATE, echo
 * HELD (or WATCHDOG). */
static void late_checks(void) {
  const int64_t L = late_period();
  const rec_truth_t *t = &T[L];
  const int32_t NC = SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND, LATE = SMARTBEAM_PLANT_TRUTH_T_FLAG_LATE,
                WD = SMARTBEAM_PLANT_TRUTH_T_FLAG_WATCHDOG, CL = SMARTBEAM_PLANT_TRUTH_T_FLAG_CLAMPED;
  const bool wd = t->flags & WD;
  const int64_t held = wd ? -1 : T[L - 1].applied_period;
  const int32_t echo = wd ? SMARTBEAM_SENSOR_BATCH_T_APPLIED_WATCHDOG : SMARTBEAM_SENSOR_BATCH_T_APPLIED_HELD;
  printf("  late command for period %lld: truth flags %d, holds command %lld (%g %g); echo flags %d, period %lld\n",
         (long long)L, t->flags, (long long)t->applied_period, t->u[0], t->u[m > 1], B[L].echo_flags,
         (long long)B[L].echo_period);
  /* realtime: FLAG_LATE marks a command that came before the period's truth went out (at the latch
   * of L + 1). The late command is sent before the one for L + 1 (same channel, in order): when
   * that one was latched in time, the late one arrived inside period L, and LATE is due. */
  const bool late_due = !realtime_like() || T[L + 1].applied_period == L + 1;
  if (!late_due) printf("  (the command for period %lld missed its latch too: LATE on period %lld not required)\n",
                        (long long)L + 1, (long long)L);
  CHECK((t->flags & NC) && (!late_due || (t->flags & LATE)) && (t->flags & ~(NC | LATE | WD | CL)) == 0,
        "period %lld: truth flags %d, expected NO_COMMAND | LATE", (long long)L, t->flags);
  CHECK(t->applied_period == held && (wd || same_u(t->u, T[L - 1].u)),
        "period %lld does not hold period %lld's command (%lld against %lld)", (long long)L, (long long)L - 1,
        (long long)t->applied_period, (long long)held);
  CHECK((B[L].echo_flags & ~SMARTBEAM_SENSOR_BATCH_T_APPLIED_CLAMPED) == echo && B[L].echo_period == held,
        "batch %lld's echo: flags %d period %lld, expected APPLIED_%s and %lld", (long long)L, B[L].echo_flags,
        (long long)B[L].echo_period, wd ? "WATCHDOG" : "HELD", (long long)held);
}

static void common_checks(int K) {
  int missing_b = 0, missing_t = 0, bad_t = 0, bad_force = 0;
  char err[256];
  plant_dist_config_t dc;
  plant_dist_config_default(&dc); /* beamsim's default disturbance: the 10 N, 60 ms pulse */
  plant_dist_t d;
  plant_dist_init(&d, &dc, md->delta_s, err, sizeof err);
  for (int k = 0; k < K; ++k) {
    missing_b += B[k].copies == 0;
    missing_t += !T[k].got;
    bad_t += T[k].got && fabs(T[k].t - (k + 1) * md->tau_s) > 1e-12;
    bad_force += T[k].got && fabs(T[k].force - plant_dist_mean(&d, (int64_t)k * N, N)) > 1e-12;
  }
  CHECK(missing_b == 0, "%d of %d periods' samples never arrived", missing_b, K);
  CHECK(missing_t == 0, "%d of %d truth messages never arrived", missing_t, K);
  CHECK(bad_t == 0, "%d truth messages with t != (k+1) tau", bad_t);
  CHECK(bad_force == 0, "%d truth messages with the wrong period force", bad_force);
  CHECK(header_errors == 0, "%d malformed sensor messages", header_errors);
  CHECK(bad_truths == 0, "%d malformed truth messages", bad_truths);
  CHECK(T[0].nstates == 2 * md->r, "truth carries %d states, expected %d", T[0].nstates, 2 * md->r);
}

/* Period k's truth and echo: flags, the command held and its volts. */
static int expect_period(int k, int32_t flags, int64_t held, const char *what) {
  double u[PLANT_MAX_M] = {0};
  if (held >= 0) held_for(held, u);
  const int32_t eflags = (flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_WATCHDOG) ? SMARTBEAM_SENSOR_BATCH_T_APPLIED_WATCHDOG
                         : (flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND) ? SMARTBEAM_SENSOR_BATCH_T_APPLIED_HELD
                                                                              : 0;
  const int32_t ecl = (flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_CLAMPED) ? SMARTBEAM_SENSOR_BATCH_T_APPLIED_CLAMPED : 0;
  if (T[k].flags == flags && T[k].applied_period == held && same_u(T[k].u, u) && B[k].echo_flags == (eflags | ecl) &&
      B[k].echo_period == held)
    return 0;
  printf("  period %d (%s): truth flags %d, holds %lld (%g %g), echo flags %d period %lld; expected flags %d, "
         "holding %lld (%g %g), echo flags %d\n", k, what, T[k].flags, (long long)T[k].applied_period, T[k].u[0],
         T[k].u[m > 1], B[k].echo_flags, (long long)B[k].echo_period, flags, (long long)held, u[0], u[m > 1],
         eflags | ecl);
  return 1;
}

static void lockstep_checks(int K) {
  const int32_t NC = SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND;
  const int held_na = NEVER_ANSWERED + lead; /* the period of the command never sent */
  const int64_t L = late_period();
  CHECK(start_requests >= 1, "no start request");
  int bad = 0;
  for (int k = 0; k < SHUTDOWN_PERIOD; ++k) {
    if (k == 30) bad += expect_period(k, 500 > md->voltage_limit_v ? SMARTBEAM_PLANT_TRUTH_T_FLAG_CLAMPED : 0, 30, "500 V");
    else if (k == held_na) bad += expect_period(k, NC, k - 1, "batch 40 unanswered: the previous held");
    else if (k == L) bad += expect_period(k, NC | SMARTBEAM_PLANT_TRUTH_T_FLAG_LATE, L - 1, "late: the previous held");
    else bad += expect_period(k, 0, k, "its own command");
  }
  CHECK(bad == 0, "%d periods of 0..%d with wrong flags, held command or echo", bad, SHUTDOWN_PERIOD - 1);
  CHECK(B[20].copies >= 2, "batch 20 was not re-published after its answer was lost (%d copies)", B[20].copies);
  /* the waits that timed out: for the command never sent and for the one withheld; each
     re-published the batch before it (with L = 1 the one before that too) 1 + --retries 2 times */
  for (int i = 0; i < 2; ++i) {
    const int want = i == 0 ? held_na : (int)L;
    for (int b = want - lead; b < want; ++b)
      CHECK(B[b].copies == 3, "batch %d arrived %d times, expected 3 (1 + --retries 2: the wait for period %d's "
            "command)", b, B[b].copies, want);
  }
  int after_err = 0, repeats = 0;
  for (int k = SHUTDOWN_PERIOD; k < K; ++k) { /* SHUTDOWN: 0 V, the watchdog armed: held twice, then its 0 V */
    const int32_t WD = SMARTBEAM_PLANT_TRUTH_T_FLAG_WATCHDOG;
    after_err += (k == SHUTDOWN_PERIOD              ? expect_period(k, 0, k, "SHUTDOWN: 0 V")
                  : k <= SHUTDOWN_PERIOD + WATCHDOG ? expect_period(k, NC, SHUTDOWN_PERIOD, "after SHUTDOWN: held")
                                                    : expect_period(k, NC | WD, -1, "after SHUTDOWN: watchdog")) != 0;
    repeats += B[k].copies > 1;
  }
  CHECK(after_err == 0, "%d periods after SHUTDOWN did not apply 0 V (then the watchdog's)", after_err);
  CHECK(repeats == 0, "%d periods after SHUTDOWN were re-published (the plant kept waiting)", repeats);
  const double after_s = (T[K - 1].arrival_ns - T[SHUTDOWN_PERIOD].arrival_ns) * 1e-9;
  printf("  lockstep: start requests %d, batch 20 copies %d, batch 40 copies %d, periods %d..%d took %.3f s\n",
         start_requests, B[20].copies, B[NEVER_ANSWERED].copies, SHUTDOWN_PERIOD, K - 1, after_s);
  CHECK(after_s < 1.0, "after SHUTDOWN the plant took %.2f s for %d periods: it waited", after_s,
        K - SHUTDOWN_PERIOD - 1);
}

static void realtime_checks(int K) {
  const int last_cmd = RT_LAST_ANSWERED + lead, L = (int)late_period();
  const double span = (B[K - 1].first_arrival_ns - B[0].first_arrival_ns) * 1e-9 / (K - 1);
  int flagged = 0, on_time = 0, clamped = 0, n = 0, nd = 0;
  int64_t dev[KMAX], lag[KMAX], spread[KMAX], lat[KMAX], origin[KMAX];
  int after_latch = 0;
  for (int k = lead; k < last_cmd; ++k) {
    if (k == L) continue;
    flagged += (T[k].flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND) != 0;
    on_time += T[k].applied_period == k;
  }
  /* the latch, seen from here: period k's latch (t0 + k tau) is Delta after the last sample of
   * period k - 1 (published at or after it) and before the truth of k - 1 goes out; a command
   * applied over period k must have been sent before then (1 us: utime resolution) */
  for (int k = 1; k < K; ++k) {
    if (T[k].applied_period != k || !sent_utime[k]) continue;
    int64_t latch = (per_sample() ? B[k - 1].last_utime : B[k - 1].utime) + dt_ns / 1000;
    if (T[k - 1].got && T[k - 1].utime < latch) latch = T[k - 1].utime;
    if (sent_utime[k] > latch + 1) {
      if (after_latch++ < 3)
        printf("  period %d: applied a command sent at %lld us, after its latch (at the latest %lld us)\n", k,
               (long long)sent_utime[k], (long long)latch);
    }
  }
  for (int k = 0; k < K; ++k) {
    clamped += (T[k].flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_CLAMPED) != 0;
    if (!B[k].utime || !T[k].got) continue;
    const int64_t last = per_sample() ? B[k].last_utime : B[k].utime;
    origin[n] = B[k].utime - (int64_t)k * tau_ns / 1000;
    lag[n] = T[k].utime - last;                /* the truth of k: Delta after the period's last sample */
    lat[n++] = B[k].arrival_utime - last;      /* one way, plant -> this process */
    if (per_sample() && B[k].last_utime) spread[nd++] = B[k].last_utime - B[k].utime;
  }
  /* batch k (or sample 0 of period k) on the grid t0' + k tau, t0' the median origin */
  int64_t tmp[KMAX];
  memcpy(tmp, origin, sizeof(int64_t) * (size_t)n);
  const int64_t t0 = median64(tmp, n);
  for (int i = 0; i < n; ++i) dev[i] = llabs(origin[i] - t0);
  const int periods = last_cmd - lead - 1; /* lead..last_cmd - 1 without L */
  const int64_t dev_med = median64(dev, n), lag_med = median64(lag, n), lat_med = median64(lat, n),
                lat_p90 = n ? lat[n * 9 / 10] : 0; /* sorted by median64 */
  printf("  realtime: mean batch interval %.4f ms (tau %.4f ms); publish time against k tau: median deviation %lld us; "
         "truth of k after the period's last sample: median %lld us (Delta %lld us); periods %d..%d: %d of %d "
         "latched on their own command, %d NO_COMMAND (each answered with the command for k + %d)\n", span * 1e3,
         md->tau_s * 1e3, (long long)dev_med, (long long)lag_med, (long long)(dt_ns / 1000), lead, last_cmd - 1,
         on_time, periods, flagged, lead);
  printf("  one way, plant -> controller (the batch's utime to its reception): median %lld us, p90 %lld us\n",
         (long long)lat_med, (long long)lat_p90);
  CHECK(fabs(span - md->tau_s) < 0.1 * md->tau_s, "batches are not paced at tau: %.4f ms", span * 1e3);
  CHECK(dev_med <= 100, "batches are published %lld us (median) away from their k tau grid", (long long)dev_med);
  CHECK(lag_med >= dt_ns / 2000 && lag_med <= 2 * dt_ns / 1000 + 100,
        "the truth of period k follows its last sample by %lld us (median), expected Delta = %lld us (the batch goes out "
        "with its last sample, the truth at the latch of k + 1)", (long long)lag_med, (long long)(dt_ns / 1000));
  if (per_sample()) {
    const int64_t sp = median64(spread, nd), want = (N - 1) * dt_ns / 1000;
    printf("  per-sample: sample %d of a period published %lld us after sample 0 (median; (N-1) Delta = %lld us)\n",
           N - 1, (long long)sp, (long long)want);
    CHECK(llabs(sp - want) <= 100, "samples are not published as they are taken: last - first %lld us, expected %lld",
          (long long)sp, (long long)want);
  }
  /* a command sent a period ahead has ~tau of slack: nearly always in time; the prompt answer has
   * Delta, which the round trip meets or not depending on the transport and the machine's load
   * (SPEC.md section 8): reported only; the contract itself (never applied before its boundary,
   * nor when sent after it) is the replay's, the send times' and the hold rules' to check */
  if (lead > 1)
    CHECK(on_time >= periods / 2, "only %d of %d periods latched their own command sent a period ahead", on_time,
          periods);
  CHECK(after_latch == 0, "%d periods applied a command sent after their latch", after_latch);
  CHECK(clamped == 0, "%d periods clamped", clamped);
  if (per_sample()) { /* no start request with per-sample output: periods 0 .. L at 0 V, unflagged */
    CHECK(start_requests == 0, "%d start requests with per-sample output", start_requests);
    for (int k = 0; k <= LP; ++k)
      CHECK(expect_period(k, 0, -1, "no command can exist") == 0, "period %d is not an unflagged 0 V", k);
  } else { /* the plant's start requests before period 0 are answered with u(0) (and u(1)), latched at
              t0 (and t0 + tau) */
    CHECK(start_requests >= 1, "no start request before period 0");
    for (int k = 0; k <= LP; ++k)
      CHECK(expect_period(k, 0, k, "the answer to the start request") == 0, "period %d does not hold u(%d), unflagged",
            k, k);
  }
  /* the controller falls silent after batch RT_LAST_ANSWERED: held, then the watchdog's 0 V */
  int wd_bad = 0;
  for (int k = last_cmd + WATCHDOG + 1; k < K; ++k)
    wd_bad += expect_period(k, SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND | SMARTBEAM_PLANT_TRUTH_T_FLAG_WATCHDOG, -1,
                            "silent: watchdog") != 0;
  CHECK(wd_bad == 0, "%d of periods %d..%d not at the watchdog's 0 V", wd_bad, last_cmd + WATCHDOG + 1, K - 1);
  if (T[last_cmd].applied_period == last_cmd) {
    int held_bad = 0;
    for (int k = last_cmd + 1; k <= last_cmd + WATCHDOG; ++k)
      held_bad += expect_period(k, SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND, last_cmd, "silent: held") != 0;
    CHECK(held_bad == 0, "periods %d..%d do not hold period %d's command", last_cmd + 1, last_cmd + WATCHDOG, last_cmd);
  } else {
    printf("  (period %d's command was not latched in time: the held periods before the watchdog are checked by the "
           "hold rules only)\n", last_cmd);
  }
}

/* The scenario's periods; observe: beamsim's 0.3 s. */
static int periods_of(void) {
  return is("sample") || is("contract") ? 30
         : realtime_like()               ? 300
         : is("gone")                    ? 50
         : is("observe")                 ? (int)ceil(0.3 / md->tau_s - 1e-9)
                                         : 100;
}

/* The beamsim options of the scenario (fake_ctl MODEL.json - SCENARIO --args), one per line: the
 * durations in whole periods of this model, --cmd-delay 3 Delta. */
static void print_args(void) {
  const double D = periods_of() * md->tau_s;
  printf("--integrator\nzoh\n--duration\n%.17g\n", D);
  if (lockstep_like()) printf("--cmd-timeout\n0.1\n--retries\n2\n--gone-after\n0\n");
  if (is("delay")) printf("--cmd-delay\n%.17g\n", 3 * md->delta_s);
  if (per_sample()) printf("--output\nsample\n");
  if (is("sample")) printf("--cmd-timeout\n0.2\n");
  if (is("openloop")) printf("--open-loop\n");
  if (realtime_like()) printf("--clock\nrealtime\n");
  if (is("gone") || is("contract")) printf("--cmd-timeout\n0.05\n--retries\n1\n--gone-after\n3\n");
  if (is("contract")) printf("--latch-periods\n%d\n", PL);
}

/* What beamsim's stderr must show (fake_ctl MODEL.json - SCENARIO --report): "R ERE", an extended
 * regular expression its final report ("beamsim: commands ...") must match; "W ERE", one that
 * exactly one of its lines must match. The counts of what the script does on purpose. */
static void print_report(void) {
  const int K = periods_of();
  int no_command = -1, late = 0;
  if (lockstep_like()) no_command = 2 + (K - 1 - SHUTDOWN_PERIOD); /* 41 + L, 46, and 71..K-1 after the SHUTDOWN */
  if (is("sample")) no_command = 1, late = 1;
  if (lockstep_like()) late = 1;
  if (is("openloop")) no_command = 0;
  if (is("gone")) no_command = K - 1 - (GONE_LAST + lead);
  if (is("contract")) no_command = K - 1 - LP;
  if (realtime_like()) printf("R no-command periods [1-9][0-9]*,\nR late [1-9][0-9]*,\n");
  else printf("R no-command periods %d,\nR late %d,\n", no_command, late);
  if (is("contract")) {
    printf("R another contract [1-9][0-9]*,\n");
    printf("W beamsim: warning: BEAM_CMD: refusing commands that answer the data of %d period\\(s\\) before the "
           "period they name, from a controller whose table was made for latch_periods = %d; this plant latches with "
           "latch_periods = %d \\(--latch-periods\\)\n", lead, LP, PL);
  } else {
    printf("R another contract 0,\n");
  }
}

int main(int argc, char **argv) {
  if (argc != 5) {
    fprintf(stderr, "usage: fake_ctl MODEL.json URL lockstep|delay|sample|openloop|realtime|realtime_sample|realtime_early|"
                    "gone|contract|observe READY_FILE|--args|--report\n");
    return 2;
  }
  scenario = argv[3];
  if (getrandom(&source, sizeof source, 0) != (ssize_t)sizeof source || source == 0) source = 1;
  if (!(lockstep_like() || realtime_like() || is("sample") || is("openloop") || is("gone") || is("contract") ||
        is("observe"))) {
    fprintf(stderr, "fake_ctl: unknown scenario %s\n", scenario);
    return 2;
  }
  char err[1024];
  if (plant_model_load_file(argv[1], NULL, &md, err, sizeof err)) {
    fprintf(stderr, "fake_ctl: %s\n", err);
    return 2;
  }
  N = md->N;
  p = md->p;
  m = md->m;
  LP = md->latch_periods;             /* this controller's table: the model's */
  PL = is("contract") ? 1 - LP : LP;  /* the plant's: the model's, or the other (--latch-periods) */
  lead = 1 + LP;
  if (is("realtime_early") && LP != 1) {
    fprintf(stderr, "fake_ctl: realtime_early: a command sent a period ahead of its latch is the latch_periods 1 "
                    "contract; %s was made with latch_periods %d\n", argv[1], LP);
    return 2;
  }
  tau_ns = llround(md->tau_s * 1e9);
  dt_ns = llround(md->delta_s * 1e9);
  const int K = periods_of();
  if (!strcmp(argv[4], "--args") || !strcmp(argv[4], "--report")) {
    if (!strcmp(argv[4], "--args")) print_args();
    else print_report();
    plant_model_free(md);
    return 0;
  }
  if (K > KMAX) {
    fprintf(stderr, "fake_ctl: %d periods of %g s: at most %d\n", K, md->tau_s, KMAX);
    return 2;
  }
  tp = sb_tp_create(argv[2], err, sizeof err);
  if (!tp) {
    fprintf(stderr, "fake_ctl: %s\n", err);
    return 2;
  }
  if (per_sample()) sb_tp_subscribe(tp, "BEAM_SAMPLES", on_sample, NULL);
  else sb_tp_subscribe(tp, "BEAM_SENSORS", on_batch, NULL);
  sb_tp_subscribe(tp, "BEAM_TRUTH", on_truth, NULL);
  FILE *rf = fopen(argv[4], "w");
  if (rf) fclose(rf);
  const int64_t t_end = now_ns() + 30 * 1000000000LL;
  while (!T[K - 1].got && now_ns() < t_end) sb_tp_handle(tp, 100);
  /* stragglers (repeats) */
  const int64_t t_grace = now_ns() + 200000000LL;
  while (now_ns() < t_grace) sb_tp_handle(tp, 50);
  CHECK(T[K - 1].got, "the last truth message (period %d) never arrived", K - 1);
  common_checks(K);
  echo_checks(K);
  hold_checks(K);
  if (late_period() >= 0) late_checks();

  if (lockstep_like()) {
    lockstep_checks(K);
    if (is("delay")) {
      replay(K, true, 3);
      const double e0 = replay(K, false, 0);
      CHECK(e0 > 1e-6, "the run with --cmd-delay matches a replay that switches at k tau (%.2e): no delay seen", e0);
    } else {
      replay(K, true, 0);
    }
  } else if (is("sample")) {
    int bad = 0;
    for (int k = 0; k < K; ++k) {
      if (k <= LP) bad += expect_period(k, 0, -1, "no start request, no command yet: 0 V");
      else if (k == late_period())
        bad += expect_period(k, SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND | SMARTBEAM_PLANT_TRUTH_T_FLAG_LATE, k - 1,
                             "late: previous held");
      else bad += expect_period(k, 0, k, "its own command");
    }
    CHECK(bad == 0, "%d periods with wrong flags, held command or echo", bad);
    replay(K, true, 0);
  } else if (is("openloop")) {
    int bad = 0, rep = 0;
    for (int k = 0; k < K; ++k) {
      bad += expect_period(k, 0, -1, "open loop");
      rep += B[k].copies != 1;
    }
    CHECK(bad == 0, "%d open-loop periods not at 0 V unflagged", bad);
    CHECK(rep == 0 && start_requests == 0, "open loop sent %d repeats and %d start requests", rep, start_requests);
    replay(K, true, 0);
  } else if (realtime_like()) {
    realtime_checks(K);
    replay(K, true, 0); /* exact: every command took effect at its period's boundary */
  } else if (is("gone")) {
    const int last = GONE_LAST + lead; /* the last command sent */
    int bad = 0, rep_late = 0, copies_bad = 0;
    for (int k = 0; k < K; ++k) {
      if (k <= last) bad += expect_period(k, 0, k, "its own command");
      else if (k <= last + WATCHDOG) bad += expect_period(k, SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND, last, "held");
      else bad += expect_period(k, SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND | SMARTBEAM_PLANT_TRUTH_T_FLAG_WATCHDOG, -1,
                                "watchdog");
      /* the 3 waits that timed out (--gone-after 3), for the commands of last + 1 .. last + 3, each
         re-published the batch before its period (with L = 1 the one before that too) once */
      int want = 1;
      for (int c = last + 1; c <= last + 3; ++c) want += k >= c - lead && k < c;
      if (B[k].copies != want && copies_bad++ < 3)
        printf("  batch %d arrived %d times, expected %d (1 + --retries 1 per wait that re-published it)\n", k,
               B[k].copies, want);
      if (k >= last + 3) rep_late += B[k].copies != 1;
    }
    CHECK(bad == 0, "%d periods with wrong voltages, flags or echo", bad);
    CHECK(copies_bad == 0, "%d batches re-published a wrong number of times", copies_bad);
    CHECK(rep_late == 0, "%d periods after the controller was declared gone were re-published", rep_late);
    const double tail = (T[K - 1].arrival_ns - T[last + 3].arrival_ns) * 1e-9;
    printf("  gone: periods %d..%d without waiting in %.3f s\n", last + 3, K - 1, tail);
    CHECK(tail < 0.5, "the plant kept waiting after the controller was gone (%.2f s)", tail);
    replay(K, true, 0);
  } else if (is("contract")) {
    /* every command on data refused: the start's answers held (periods 0 .. L), then the watchdog */
    int bad = 0, on_data = 0;
    for (int k = 0; k < K; ++k) {
      if (k <= LP) bad += expect_period(k, 0, k, "the answer to the start request");
      else if (k <= LP + WATCHDOG) bad += expect_period(k, SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND, LP, "held");
      else bad += expect_period(k, SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND | SMARTBEAM_PLANT_TRUTH_T_FLAG_WATCHDOG, -1,
                                "watchdog");
      on_data += T[k].applied_period > LP;
    }
    CHECK(start_requests >= 1, "no start request");
    CHECK(bad == 0, "%d periods with wrong voltages, flags or echo", bad);
    CHECK(on_data == 0, "%d periods hold a command made for the other contract", on_data);
    replay(K, true, 0);
  } else {
    /* observe: open loop, in process, for comparison: the default pulse, 0 V */
    plant_sim_t *s = plant_sim_create(md, NULL, err, sizeof err);
    plant_dist_config_t dc;
    plant_dist_config_default(&dc);
    plant_dist_t d;
    plant_dist_init(&d, &dc, md->delta_s, err, sizeof err);
    double open = 0, closed = 0, umax = 0;
    int flagged = 0, clamped = 0;
    const int after = (int)ceil(0.1 / md->tau_s - 1e-9); /* from 0.1 s: after the pulse */
    for (int k = 0; k < K; ++k) {
      for (int jj = 0; jj < N; ++jj) plant_sim_step(s, NULL, plant_dist_force(&d, (int64_t)k * N + jj), NULL);
      double w;
      plant_sim_tip(s, &w, NULL);
      if (k >= after) {
        open = fmax(open, fabs(w));
        closed = fmax(closed, fabs(T[k].tip_w));
      }
      flagged += (T[k].flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND) != 0;
      clamped += (T[k].flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_CLAMPED) != 0;
      for (int i = 0; i < m; ++i) umax = fmax(umax, fabs(T[k].u[i]));
    }
    plant_sim_destroy(s);
    printf("  closed loop with beamctl: max |tip w| over 0.1..0.3 s %.3e m (open loop %.3e m, ratio %.3f); largest "
           "applied |u| %.1f V; %d periods without a command, %d clamped by the plant\n", closed, open, closed / open,
           umax, flagged, clamped);
    CHECK(flagged == 0, "%d periods without a command", flagged);
    CHECK(closed < open, "closed loop %.3e is not below open loop %.3e", closed, open);
    CHECK(umax > 0, "the controller never applied a voltage");
  }
  sb_tp_destroy(tp);
  plant_model_free(md);
  printf("%s: %d passed, %d failed\n", scenario, passed, failed);
  return failed ? 1 : 0;
}
