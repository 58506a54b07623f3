/*
 * fake_ctl - a scripted controller on the bus that checks beamsim's side of the protocol. It
 * answers sensor periods with known voltages (dropping, withholding, misnumbering or flagging
 * some on purpose), records every batch / sample and truth message, and at the end replays the
 * run in process (plant_sim with the exact ZOH, the same model and disturbance, the voltages the
 * truth says were applied) to check the published samples and states to 1e-12.
 *
 * usage: fake_ctl MODEL.json URL SCENARIO READY_FILE   (URL: any LCM URL or shm://NAME)
 *   lockstep  beamsim --integrator zoh --duration 0.1 --cmd-timeout 0.1 --retries 2 --gone-after 0
 *             start request answered; batch 20's first copy unanswered (the plant must re-publish);
 *             batch 40 never answered (3 copies, then period 41 at 0 V flagged NO_COMMAND); 500 V
 *             for period 30 (clamped to the 200 V limit, FLAG_CLAMPED); stale and misnumbered
 *             commands before period 51's; SHUTDOWN with 3 / -3 V for period 70 (held to the end,
 *             no more waiting)
 *   sample    beamsim --output sample --integrator zoh --duration 0.03: per-sample messages
 *             assembled into periods; period 0 at 0 V, then every command applied
 *   openloop  beamsim --open-loop --integrator zoh --duration 0.1: listen only; 0 V, no flags
 *   realtime  beamsim --clock realtime --integrator zoh --duration 0.3: batches paced at tau,
 *             commands applied as they arrive
 *   gone      beamsim --integrator zoh --duration 0.05 --cmd-timeout 0.05 --retries 1 --gone-after 3:
 *             answers periods 1..10 only; then 0 V flagged NO_COMMAND, and after 3 misses the plant
 *             stops waiting
 *   observe   beamsim --duration 0.3 closed loop with the real beamctl: only listens; every period
 *             commanded, and the vibration after the pulse below the open-loop one (replayed)
 * Writes READY_FILE once subscribed. Prints "N passed, M failed"; exits non-zero on any failure.
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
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

typedef struct rec_batch {
  int copies;
  int64_t first_arrival_ns;
  double y[PLANT_MAX_N * PLANT_MAX_P];
  uint64_t have_mask[(PLANT_MAX_N + 63) / 64]; /* per-sample */
  int have;
  bool answered;
} rec_batch_t;
typedef struct rec_truth {
  bool got;
  int32_t flags;
  double t, tip_w, tip_v, force, u[PLANT_MAX_M];
  int nstates;
  double x[2 * PLANT_MAX_MODES];
  int64_t arrival_ns;
} rec_truth_t;
static rec_batch_t B[KMAX];
static rec_truth_t T[KMAX];
static int start_requests, header_errors, bad_truths;

static int64_t now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

/* the voltages the script sends for period k */
static void volts_for(int64_t k, double *u) {
  u[0] = 50.0 * sin(0.3 * (double)k);
  if (m > 1) u[1] = 50.0 * cos(0.3 * (double)k);
  for (int i = 2; i < m; ++i) u[i] = 0;
  if (!strcmp(scenario, "lockstep") && k == 30) {
    u[0] = 500.0;
    if (m > 1) u[1] = -500.0;
  }
}

static void send_cmd(int64_t period, int64_t answers, int32_t flags, const double *u) {
  smartbeam_actuator_cmd_t c = {.schema = SMARTBEAM_ACTUATOR_CMD_T_SCHEMA, .utime = 0, .period = period,
                                .answers = answers, .flags = flags, .nchannels = (int16_t)m, .volts = (double *)u};
  unsigned char buf[1024];
  const int n = smartbeam_actuator_cmd_t_encode(buf, 0, sizeof buf, &c);
  if (n > 0) sb_tp_publish(tp, "BEAM_CMD", buf, (size_t)n);
}

/* What the script does once period k's samples are in (copy = 1 for the first reception). */
static void answer(int64_t k, int copy) {
  double u[PLANT_MAX_M];
  if (!strcmp(scenario, "openloop") || !strcmp(scenario, "observe")) return;
  if (!strcmp(scenario, "lockstep")) {
    if (k == 20 && copy == 1) return;   /* lost: the plant must ask again */
    if (k == 40) return;                /* never answered */
    if (k >= 70) return;                /* the controller has shut down */
    if (k == 50) {                      /* noise first: a stale and a misnumbered command */
      const double junk[PLANT_MAX_M] = {99, 99, 99, 99};
      send_cmd(10, 9, 0, junk);
      send_cmd(60, 59, 0, junk);
    }
    if (k == 69) {
      const double safe[PLANT_MAX_M] = {3, -3};
      send_cmd(70, 69, SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN | SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE, safe);
      return;
    }
  }
  if (!strcmp(scenario, "gone") && k >= 10) return;
  volts_for(k + 1, u);
  send_cmd(k + 1, k, 0, u);
}

static void batch(const smartbeam_sensor_batch_t *b) {
  if (b->period == -1) {
    if (b->nsamples != 0 || b->nchannels != 0 || b->nvalues != 0) header_errors++;
    start_requests++;
    if (!strcmp(scenario, "observe")) return;
    double u[PLANT_MAX_M];
    volts_for(0, u);
    send_cmd(0, -1, 0, u);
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
  if (r->copies++ == 0) {
    r->first_arrival_ns = now_ns();
    memcpy(r->y, b->volts, sizeof(double) * (size_t)(N * p));
  } else if (memcmp(r->y, b->volts, sizeof(double) * (size_t)(N * p))) {
    header_errors++; /* a repeat must be the same batch */
  }
  answer(k, r->copies);
}

static void sample(const smartbeam_sensor_sample_t *s) {
  const int64_t k = s->sample / N;
  const int j = (int)(s->sample % N);
  if (s->sample < 0 || k >= KMAX || s->nchannels != p || s->t_ns != k * tau_ns + j * dt_ns) {
    header_errors++;
    return;
  }
  rec_batch_t *r = &B[k];
  const uint64_t bit = 1ull << (j % 64);
  if (r->have_mask[j / 64] & bit) return; /* a repeat */
  r->have_mask[j / 64] |= bit;
  memcpy(r->y + (size_t)j * p, s->volts, sizeof(double) * (size_t)p);
  if (++r->have == N) {
    r->copies = 1;
    r->first_arrival_ns = now_ns();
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

static bool same_u(const double *a, const double *b) {
  for (int i = 0; i < m; ++i)
    if (a[i] != b[i]) return false;
  return true;
}

/* Replays periods 0..K-1 with the truth's applied voltages; compares samples and states. */
static void replay(int K, bool check_samples) {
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
  for (int k = 0; k < K; ++k) {
    for (int jj = 0; jj < N; ++jj) {
      plant_sim_step(s, T[k].u, plant_dist_force(&d, (int64_t)k * N + jj), y);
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
  printf("  replay of %d periods: samples differ by %.2e of their peak, states by %.2e (tolerance 1e-12)\n", K,
         ymax > 0 ? ey / ymax : ey, xmax > 0 ? ex / xmax : ex);
  if (check_samples) CHECK(ey <= 1e-12 * ymax, "published samples differ from the replay (%.3e)", ey / ymax);
  CHECK(ex <= 1e-12 * xmax, "truth states differ from the replay (%.3e)", ex / xmax);
  plant_sim_destroy(s);
}

static void common_checks(int K) {
  int missing_b = 0, missing_t = 0, bad_t = 0, bad_force = 0;
  for (int k = 0; k < K; ++k) {
    missing_b += B[k].copies == 0;
    missing_t += !T[k].got;
    bad_t += T[k].got && fabs(T[k].t - (k + 1) * md->tau_s) > 1e-12;
    const double want = k < 60 ? 10.0 : 0.0; /* the default pulse: 60 whole periods */
    bad_force += T[k].got && fabs(T[k].force - want) > 1e-12;
  }
  CHECK(missing_b == 0, "%d of %d periods' samples never arrived", missing_b, K);
  CHECK(missing_t == 0, "%d of %d truth messages never arrived", missing_t, K);
  CHECK(bad_t == 0, "%d truth messages with t != (k+1) tau", bad_t);
  CHECK(bad_force == 0, "%d truth messages with the wrong period force", bad_force);
  CHECK(header_errors == 0, "%d malformed sensor messages", header_errors);
  CHECK(bad_truths == 0, "%d malformed truth messages", bad_truths);
  CHECK(T[0].nstates == 2 * md->r, "truth carries %d states, expected %d", T[0].nstates, 2 * md->r);
}

int main(int argc, char **argv) {
  if (argc != 5) {
    fprintf(stderr, "usage: fake_ctl MODEL.json URL lockstep|sample|openloop|realtime|gone READY_FILE\n");
    return 2;
  }
  scenario = argv[3];
  char err[1024];
  if (plant_model_load_file(argv[1], NULL, &md, err, sizeof err)) {
    fprintf(stderr, "fake_ctl: %s\n", err);
    return 2;
  }
  N = md->N;
  p = md->p;
  m = md->m;
  tau_ns = llround(md->tau_s * 1e9);
  dt_ns = llround(md->delta_s * 1e9);
  const bool observe = !strcmp(scenario, "observe");
  const int K = !strcmp(scenario, "sample") ? 30 : !strcmp(scenario, "realtime") || observe ? 300
              : !strcmp(scenario, "gone") ? 50 : 100;
  tp = sb_tp_create(argv[2], err, sizeof err);
  if (!tp) {
    fprintf(stderr, "fake_ctl: %s\n", err);
    return 2;
  }
  if (!strcmp(scenario, "sample")) sb_tp_subscribe(tp, "BEAM_SAMPLES", on_sample, NULL);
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
  double u[PLANT_MAX_M];
  const double zero[PLANT_MAX_M] = {0};

  if (!strcmp(scenario, "lockstep")) {
    CHECK(start_requests >= 1, "no start request");
    int flag_err = 0, u_err = 0;
    for (int k = 0; k < 70; ++k) {
      volts_for(k, u);
      int32_t want_flags = 0;
      if (k == 41) {
        want_flags = SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND;
        memcpy(u, zero, sizeof u);
      }
      if (k == 30) {
        want_flags = SMARTBEAM_PLANT_TRUTH_T_FLAG_CLAMPED;
        u[0] = 200;
        if (m > 1) u[1] = -200;
      }
      if (T[k].flags != want_flags) {
        if (flag_err++ < 3) printf("  period %d: truth flags %d, expected %d\n", k, T[k].flags, want_flags);
      }
      if (!same_u(T[k].u, u)) {
        if (u_err++ < 3) printf("  period %d: applied %g %g, expected %g %g\n", k, T[k].u[0], T[k].u[m > 1], u[0], u[m > 1]);
      }
    }
    CHECK(flag_err == 0, "%d periods of 0..69 with wrong truth flags", flag_err);
    CHECK(u_err == 0, "%d periods of 0..69 with wrong applied voltages (clamp, stale or no-command handling)", u_err);
    CHECK(B[20].copies >= 2, "batch 20 was not re-published after its answer was lost (%d copies)", B[20].copies);
    CHECK(B[40].copies == 3, "batch 40 arrived %d times, expected 3 (1 + --retries 2)", B[40].copies);
    int after_err = 0, repeats = 0;
    const double safe[PLANT_MAX_M] = {3, -3};
    for (int k = 70; k < K; ++k) {
      after_err += T[k].flags != 0 || !same_u(T[k].u, safe);
      repeats += B[k].copies > 1;
    }
    CHECK(after_err == 0, "%d periods after SHUTDOWN did not hold the safe 3 / -3 V unflagged", after_err);
    CHECK(repeats == 0, "%d periods after SHUTDOWN were re-published (the plant kept waiting)", repeats);
    const double after_s = (T[K - 1].arrival_ns - T[70].arrival_ns) * 1e-9;
    printf("  lockstep: start requests %d, batch 20 copies %d, batch 40 copies %d, periods 70..%d took %.3f s\n",
           start_requests, B[20].copies, B[40].copies, K - 1, after_s);
    CHECK(after_s < 1.0, "after SHUTDOWN the plant took %.2f s for %d periods: it waited", after_s, K - 71);
    replay(K, true);
  } else if (!strcmp(scenario, "sample")) {
    int bad = 0;
    for (int k = 0; k < K; ++k) {
      if (k == 0) memcpy(u, zero, sizeof u);
      else volts_for(k, u);
      bad += T[k].flags != 0 || !same_u(T[k].u, u);
    }
    CHECK(bad == 0, "%d periods with wrong applied voltages or flags", bad);
    replay(K, true);
  } else if (!strcmp(scenario, "openloop")) {
    int bad = 0, rep = 0;
    for (int k = 0; k < K; ++k) {
      bad += T[k].flags != 0 || !same_u(T[k].u, zero);
      rep += B[k].copies != 1;
    }
    CHECK(bad == 0, "%d open-loop periods not at 0 V unflagged", bad);
    CHECK(rep == 0 && start_requests == 0, "open loop sent %d repeats and %d start requests", rep, start_requests);
    replay(K, true);
  } else if (!strcmp(scenario, "realtime")) {
    const double span = (B[K - 1].first_arrival_ns - B[0].first_arrival_ns) * 1e-9 / (K - 1);
    int flagged = 0, on_time = 0, clamped = 0;
    for (int k = 0; k < K; ++k) {
      flagged += (T[k].flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND) != 0;
      volts_for(k, u);
      on_time += same_u(T[k].u, u);
      clamped += (T[k].flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_CLAMPED) != 0;
    }
    printf("  realtime: mean batch interval %.4f ms (tau %.4f ms), %d of %d periods flagged NO_COMMAND, %d ended on "
           "their own command\n", span * 1e3, md->tau_s * 1e3, flagged, K, on_time);
    CHECK(fabs(span - md->tau_s) < 0.1 * md->tau_s, "batches are not paced at tau: %.4f ms", span * 1e3);
    CHECK(flagged <= K / 5, "%d periods without a command (loaded machine?)", flagged);
    CHECK(on_time >= K * 4 / 5, "only %d periods ended on their own command", on_time);
    CHECK(clamped == 0, "%d periods clamped", clamped);
    /* no replay: commands took effect mid-period, at their arrival */
  } else if (!strcmp(scenario, "gone")) {
    int bad = 0, rep_late = 0;
    for (int k = 0; k < K; ++k) {
      if (k <= 10) {
        volts_for(k, u);
        bad += T[k].flags != 0 || !same_u(T[k].u, u);
      } else {
        bad += T[k].flags != SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND || !same_u(T[k].u, zero);
      }
      if (k >= 13) rep_late += B[k].copies != 1;
    }
    CHECK(bad == 0, "%d periods with wrong voltages or flags", bad);
    CHECK(B[10].copies == 2 && B[11].copies == 2 && B[12].copies == 2, "batches 10..12 arrived %d, %d, %d times, "
          "expected 2 each (1 + --retries 1)", B[10].copies, B[11].copies, B[12].copies);
    CHECK(rep_late == 0, "%d periods after the controller was declared gone were re-published", rep_late);
    const double tail = (T[K - 1].arrival_ns - T[13].arrival_ns) * 1e-9;
    printf("  gone: periods 13..%d without waiting in %.3f s\n", K - 1, tail);
    CHECK(tail < 0.5, "the plant kept waiting after the controller was gone (%.2f s)", tail);
    replay(K, true);
  } else if (observe) {
    /* open loop, in process, for comparison: the default pulse, 0 V */
    plant_sim_t *s = plant_sim_create(md, NULL, err, sizeof err);
    plant_dist_config_t dc;
    plant_dist_config_default(&dc);
    plant_dist_t d;
    plant_dist_init(&d, &dc, md->delta_s, err, sizeof err);
    double open = 0, closed = 0, umax = 0;
    int flagged = 0, clamped = 0;
    for (int k = 0; k < K; ++k) {
      for (int jj = 0; jj < N; ++jj) plant_sim_step(s, NULL, plant_dist_force(&d, (int64_t)k * N + jj), NULL);
      double w;
      plant_sim_tip(s, &w, NULL);
      if (k >= 100) {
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
  } else {
    fprintf(stderr, "fake_ctl: unknown scenario %s\n", scenario);
    return 2;
  }
  sb_tp_destroy(tp);
  plant_model_free(md);
  printf("%s: %d passed, %d failed\n", scenario, passed, failed);
  return failed ? 1 : 0;
}
