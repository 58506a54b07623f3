/*
 * beamctl's supervisor (controller/service/ctl_supervisor.h) driven in-process on the tiny table of
 * ctl_test_util.h (tau 1 ms, N 2, p 1, m 1), with a fake clock: every transition of the README's
 * failure table that the supervisor decides, for both timing contracts (latch_periods L = 0 and 1:
 * each test runs twice, its state the contract). Outputs are checked field by field (period,
 * answers, flags, state, deadline, latency, compute time) and their volts bit for bit against a
 * second law fed the same inputs directly (mrof_law_start, mrof_law_start_next,
 * mrof_law_step_ahead, mrof_law_restart_ahead: with L = 0 the last two are mrof_law_step_applied
 * and mrof_law_restart_from), and the counters after every step. With L = 1 the law predicts with
 * the command sent for the period ahead of its output; the test keeps its own record of what was
 * sent (note) and says in each case which command that is.
 *
 *   WAITING: timeouts publish nothing (lockstep and realtime, whose deadline still moves on)
 *   start request -> u(0) (L = 1: and u(1), from ctl_sup_pending), RUNNING; a realtime plant's
 *     warm-up request -> u(0) (and u(1)), WAITING, its first data restarts the law from the
 *     outputs; a start request handed over mid-run resets the law (whether one is handed over is
 *     the I/O thread's decision, ctl_io.h)
 *   data in sequence -> the law's step on the echo / out_gain, for period j + 1 + L (L = 1: with
 *     the command sent for j + 1)
 *   the period answered last again (L = 1: or the one before) -> lockstep: the same command;
 *     realtime: nothing
 *   a period below them, or one answered before a gap -> stale, dropped, counted
 *   a period after a gap -> a restart from the outputs, the gap counted missed; a new count
 *     (CTL_SEQ_RESTART, lower or ahead) -> a restart, nothing counted missed; a lower count reuses
 *     the old numbering: nothing the old count was sent is taken for the new one's (echo, ahead)
 *   lockstep timeout -> the safe output for the period awaited (expect + 1 + L), missed once,
 *     then the next data -> a restart, the period not counted again
 *   --fault-after timeouts (or rejected periods) in a row -> FAULT (flag on every command, counted
 *     once); data again -> a restart from the outputs, RUNNING
 *   a period the law rejects -> the safe output flagged REJECTED (L = 1: the next step predicts
 *     with it, the command sent instead)
 *   echo differing from the command sent for its period -> echo_mismatch
 *   deadline: the source's period boundary, or the arrival + Delta (counted implausible); L tau
 *     later
 *   backlog: only the last start request and the newest period after it, the others counted; a
 *     repeat of an answered period kept apart
 *   realtime: the deadline after the start lead and after each period's data, one safe output per
 *     tau numbered for the period awaited, FAULT, a stall's skipped deadlines, recovery
 *   shutdown: the safe output flagged SHUTDOWN for the first period no command was sent for
 */
#include "ctl_test_util.h"
#include "ctl_seq.h"
#include "ctl_supervisor.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_controller_status_t.h"

#define TAU_NS 1000000    /* the tiny table: tau 1 ms */
#define DELTA_NS 500000   /* N = 2 */
#define COMPUTE_NS 7      /* the fake clock advances this much per read */
#define SAFE SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE
#define SATURATED SMARTBEAM_ACTUATOR_CMD_T_FLAG_SATURATED
#define FAULT SMARTBEAM_ACTUATOR_CMD_T_FLAG_FAULT
#define REACHING SMARTBEAM_ACTUATOR_CMD_T_FLAG_REACHING
#define SHUTDOWN SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN
#define REJECTED SMARTBEAM_ACTUATOR_CMD_T_FLAG_REJECTED
#define ST_WAITING SMARTBEAM_CONTROLLER_STATUS_T_STATE_WAITING
#define ST_RUNNING SMARTBEAM_CONTROLLER_STATUS_T_STATE_RUNNING
#define ST_FAULT SMARTBEAM_CONTROLLER_STATUS_T_STATE_FAULT
#define ST_SHUTDOWN SMARTBEAM_CONTROLLER_STATUS_T_STATE_SHUTDOWN

static mrof_gains_t g;
static ctl_sup_t sup;
static mrof_law_t ref; /* the law called directly, fed what the supervisor's law is fed */
static ctl_in_t in;
static ctl_out_t out;
static double gain, safe_v;
static bool src_monotonic = true; /* --source-clock monotonic */
static int L;                     /* the table's latch_periods: the test's state */

static int64_t fake_ns;
static int64_t fake_clock(void) { return fake_ns += COMPUTE_NS; }

/* Bit for bit (a NaN equals itself), with both values shown. */
#define ASSERT_SAME(a, b)                                                                    \
  do {                                                                                       \
    const double a_ = (a), b_ = (b);                                                         \
    if (memcmp(&a_, &b_, sizeof a_)) fail_msg("%s = %.17g, expected %s = %.17g", #a, a_, #b, b_); \
  } while (0)

/* What the supervisor sent for each period, as the plant received it: the commands the test was
 * handed (note), by period; forget() when a new run or a lower count starts (what was sent
 * before is not for its periods). */
#define SENT_N 64
static struct sent_rec {
  int64_t period;
  double v, u; /* command-channel and actuator volts */
} sent_rec[SENT_N];
static void forget(void) {
  for (int i = 0; i < SENT_N; ++i) sent_rec[i].period = INT64_MIN;
}
static void note(const ctl_out_t *o) {
  struct sent_rec *r = &sent_rec[(uint64_t)o->period % SENT_N];
  *r = (struct sent_rec){.period = o->period, .v = o->out_volts[0], .u = o->u[0]};
}
static const struct sent_rec *sent_for(int64_t period) {
  const struct sent_rec *r = &sent_rec[(uint64_t)period % SENT_N];
  return r->period == period ? r : NULL;
}
/* The voltages over period k + 1, ahead of the command answering period k (L = 1): the command sent
 * for it, or what was held over k (held, actuator volts) when none was. */
static double ahead_of(int64_t k, double held) {
  const struct sent_rec *r = sent_for(k + 1);
  return r ? r->u : held;
}

/* The supervisor's calls, each output it produces noted as sent. */
static ctl_sup_verdict_t feed(const ctl_in_t *b, int64_t now) {
  const ctl_sup_verdict_t v = ctl_sup_on_input(&sup, b, now, &out);
  if (v == CTL_SUP_START || v == CTL_SUP_COMMAND || v == CTL_SUP_REPEAT) note(&out);
  return v;
}
static bool timeout_at(int64_t now) {
  const bool produced = ctl_sup_on_timeout(&sup, now, &out);
  if (produced) note(&out);
  return produced;
}
static bool pending(void) {
  const bool produced = ctl_sup_pending(&sup, &out);
  if (produced) note(&out);
  return produced;
}

/* The tiny table for contract L: with L = 1 a gain on the command sent ahead, a Gamma_tau through
 * which it moves the predicted state, and an offset for u(1) (round numbers, so that a wrong
 * command ahead shows in every output, a step's or a restart's). */
static void setup_sup(bool realtime, int fault_after, double out_gain, double safe, int64_t rt_timeout_ns) {
  tiny_table(&g);
  g.voltage_limit_v = 1.0; /* some commands saturate */
  g.latch_periods = L;
  if (L) { /* the state predicted over a period ahead depends on the command sent for it */
    g.Gamma_tau[1][0] = 0.5;
    g.F_ahead[0][0] = -0.25; /* F_x Gamma_tau */
    g.f0_second[0] = 0.3;
  }
  mrof_law_options_t lo;
  mrof_law_options_default(&lo);
  lo.safe_u_v[0] = safe;
  const ctl_sup_opts_t o = {.realtime = realtime, .source_monotonic = src_monotonic, .fault_after = fault_after,
                            .out_gain = out_gain, .rt_timeout_ns = rt_timeout_ns, .clock_ns = fake_clock};
  char err[256];
  if (ctl_sup_init(&sup, &g, &lo, &o, err, sizeof err) != 0) fail_msg("ctl_sup_init: %s", err);
  if (mrof_law_init(&ref, &g, &lo, err, sizeof err) != 0) fail_msg("mrof_law_init: %s", err);
  assert_int_equal(sup.latch, L);
  gain = out_gain;
  safe_v = safe;
  forget();
}

static ctl_in_t *start_request(int64_t arrival, bool warmup) {
  memset(&in, 0, sizeof in);
  in.period = -1;
  in.arrival_ns = arrival;
  in.warmup = warmup;
  return &in;
}

/* Period k's samples (deterministic values of either sign, some large enough to saturate),
 * arriving at `arrival` with the source's boundary 0.2 ms later, and the echo given. */
static ctl_in_t *batch(int64_t k, int64_t arrival, int64_t applied_period, double applied, int8_t seq) {
  memset(&in, 0, sizeof in);
  in.period = k;
  in.arrival_ns = arrival;
  in.deadline_ns = arrival + 200000;
  in.nvalues = 2;
  in.applied_period = applied_period;
  in.nactuators = 1;
  in.applied[0] = applied;
  in.seq = seq;
  in.y[0] = 0.75 * sin(0.7 * (double)k + 0.3);
  in.y[1] = 0.5 * cos(1.3 * (double)k);
  return &in;
}
/* The same with the echo of the command sent for period k (what a plant that latched it holds). */
static ctl_in_t *latched(int64_t k, int64_t arrival) {
  const struct sent_rec *r = sent_for(k);
  if (!r) fail_msg("no command was sent for period %lld", (long long)k);
  return batch(k, arrival, k, r->v, CTL_SEQ_NEXT);
}

/* The reference law's answer to b: its step (or, fresh, its restart from the outputs) on the echo
 * in actuator volts and, with L = 1, the voltages ahead (ahead_of). */
static int ref_answer(const ctl_in_t *b, bool fresh, mrof_status_t *st) {
  const double uh = b->applied[0] / gain, ua = ahead_of(b->period, uh);
  return fresh ? mrof_law_restart_ahead(&ref, b->y, 2, &uh, &ua, 1, st)
               : mrof_law_step_ahead(&ref, b->y, 2, &uh, &ua, 1, st);
}

/* The flags a command of the law's status st carries. */
static int32_t flags_of(const mrof_status_t *st, bool fault) {
  int32_t f = fault ? FAULT : 0;
  if (st->flags & MROF_ST_SATURATED) f |= SATURATED;
  if (st->flags & MROF_ST_REACHING) f |= REACHING;
  if (st->flags & MROF_ST_REJECTED) f |= REJECTED | SAFE;
  return f;
}

/* out against the law's status st: the command for `period` answering `answers`. */
static void check_law_out(const mrof_status_t *st, int64_t period, int64_t answers, bool fault) {
  assert_int_equal(out.period, period);
  assert_int_equal(out.answers, answers);
  assert_int_equal(out.m, 1);
  assert_int_equal(out.flags, flags_of(st, fault));
  assert_int_equal(out.state, fault ? ST_FAULT : ST_RUNNING);
  ASSERT_SAME(out.u[0], (st->flags & MROF_ST_REJECTED) ? safe_v : st->u[0]);
  ASSERT_SAME(out.out_volts[0], gain * out.u[0]);
  ASSERT_SAME(out.demanded[0], st->u_demand[0]);
  ASSERT_SAME(out.S[0], st->S[0]);
  ASSERT_SAME(out.Sd[0], st->Sd_next[0]);
  ASSERT_SAME(out.band[0], 0.125);
  assert_int_equal(out.n_star[0], st->n_star[0]);
  assert_int_equal(out.compute_ns, COMPUTE_NS);
  assert_int_equal(out.rejected, (int64_t)st->rejected_count);
  assert_int_equal(out.saturated, (int64_t)st->saturated_count);
}
/* b fed at now: a command, the reference law's answer (fresh: its restart), for b's period + 1 + L. */
static int answer(const ctl_in_t *b, int64_t now, bool fresh, bool fault) {
  mrof_status_t st;
  const ctl_in_t copy = *b;
  assert_int_equal(feed(&copy, now), CTL_SUP_COMMAND);
  const int rc = ref_answer(&copy, fresh, &st);
  check_law_out(&st, copy.period + 1 + L, copy.period, fault);
  return rc;
}

/* out is the safe output for `period`, with the extra flags, no deadline. */
static void check_safe_out(int64_t period, int32_t flags, int8_t state, int32_t latency) {
  assert_int_equal(out.period, period);
  assert_int_equal(out.answers, -1);
  assert_int_equal(out.flags, SAFE | flags);
  assert_int_equal(out.state, state);
  ASSERT_SAME(out.u[0], safe_v);
  ASSERT_SAME(out.demanded[0], safe_v);
  ASSERT_SAME(out.out_volts[0], gain * safe_v);
  ASSERT_SAME(out.S[0], 0.0);
  assert_int_equal(out.deadline_ns, 0);
  assert_int_equal(out.arrival_ns, 0);
  assert_int_equal(out.wake_latency_ns, latency);
  assert_int_equal(out.compute_ns, 0);
}

/* The counters the supervisor reports in every output, and its own. */
static void check_counts(int64_t periods, int64_t missed, int64_t faults, int64_t stale) {
  assert_int_equal(sup.periods, periods);
  assert_int_equal(sup.missed, missed);
  assert_int_equal(sup.faults, faults);
  assert_int_equal(sup.stale, stale);
  assert_int_equal(out.periods, periods);
  assert_int_equal(out.missed, missed);
  assert_int_equal(out.faults, faults);
  assert_int_equal(out.stale, stale);
}

/* A start request at t, arriving at now: u(0) from the beam at rest, and with L = 1 u(1) from
 * ctl_sup_pending (latched at period 1: its deadline one tau later), each its own compute time;
 * then nothing pending. Checked against the law called directly; out is the last of them. */
static void start_at(int64_t t, int64_t now, bool warmup) {
  mrof_status_t st;
  forget();
  assert_int_equal(feed(start_request(t, warmup), now), CTL_SUP_START);
  assert_int_equal(mrof_law_start(&ref, NULL, 0, &st), 0);
  check_law_out(&st, 0, -1, false);
  assert_int_equal(out.deadline_ns, t + DELTA_NS); /* no samples, no source time: the estimate */
  assert_int_equal(out.arrival_ns, 0);
  assert_int_equal(out.wake_latency_ns, now - t);
  if (L) {
    assert_true(pending());
    assert_int_equal(mrof_law_start_next(&ref, &st), 0);
    check_law_out(&st, 1, -1, false);
    assert_int_equal(out.deadline_ns, t + DELTA_NS + TAU_NS);
    assert_int_equal(out.arrival_ns, 0);
    assert_int_equal(out.wake_latency_ns, now - t);
  }
  assert_false(pending());
}

/* Start request at t and periods 0..last in sequence, each with the echo of the command sent for
 * it, checked against the law called directly. Returns the time of the last arrival; *before (if
 * not NULL) receives the command that answered the period before the last. */
static int64_t run_to2(int64_t last, int64_t t, ctl_out_t *before) {
  start_at(t, t + 1000, false);
  for (int64_t k = 0; k <= last; ++k) {
    if (before) *before = out;
    t += TAU_NS;
    const ctl_in_t *b = latched(k, t);
    answer(b, t + 2000, false, false);
    assert_int_equal(out.deadline_ns, b->deadline_ns + L * TAU_NS);
    assert_int_equal(out.arrival_ns, t);
    assert_int_equal(out.wake_latency_ns, 2000);
    assert_false(pending());
  }
  return t;
}
static int64_t run_to(int64_t last, int64_t t) { return run_to2(last, t, NULL); }

static void test_init_refusals(void **state) {
  (void)state;
  tiny_table(&g);
  char err[256];
  ctl_sup_opts_t o = {.fault_after = 0, .out_gain = 1};
  assert_int_equal(ctl_sup_init(&sup, &g, NULL, &o, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "fault_after = 0");
  o.fault_after = 3;
  o.out_gain = 0;
  assert_int_equal(ctl_sup_init(&sup, &g, NULL, &o, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "out_gain = 0");
  o.out_gain = NAN;
  assert_int_equal(ctl_sup_init(&sup, &g, NULL, &o, err, sizeof err), -1);
  o.out_gain = 1;
  o.rt_timeout_ns = -1;
  assert_int_equal(ctl_sup_init(&sup, &g, NULL, &o, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "rt_timeout_ns = -1");
  o.rt_timeout_ns = 0;
  g.n_star = 0; /* the law's own refusal, its message */
  assert_int_equal(ctl_sup_init(&sup, &g, NULL, &o, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "n_star = 0");
  g.n_star = 4;
  g.latch_periods = 2; /* a contract the supervisor does not know: the law's refusal */
  assert_int_equal(ctl_sup_init(&sup, &g, NULL, &o, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "latch_periods = 2");
  g.latch_periods = 0;
  assert_int_equal(ctl_sup_init(&sup, &g, NULL, &o, err, sizeof err), 0);
  assert_int_equal(sup.state, ST_WAITING);
  assert_int_equal(sup.rt_after_ns, TAU_NS + TAU_NS / 2);
  assert_int_equal(sup.delta_ns, DELTA_NS);
  assert_int_equal(sup.latch, 0);
}

/* Before any data: a timeout publishes nothing and counts nothing; on the realtime clock the
 * deadline moves on by tau. */
static void test_waiting_publishes_nothing(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  for (int i = 0; i < 5; ++i) assert_false(timeout_at(0));
  assert_int_equal(sup.missed, 0);
  assert_int_equal(sup.periods, 0);
  assert_int_equal(sup.state, ST_WAITING);
  setup_sup(true, 3, 1.0, 0.0, 0);
  ctl_sup_rt_begin(&sup, 5000);
  assert_int_equal(sup.deadline_ns, 5000 + TAU_NS);
  assert_false(timeout_at(5000 + TAU_NS + 30));
  assert_int_equal(sup.deadline_ns, 5000 + 2 * TAU_NS);
  assert_false(timeout_at(5000 + 10 * TAU_NS)); /* late 8 tau: 7 skipped */
  assert_int_equal(sup.deadline_ns, 5000 + 10 * TAU_NS);
  assert_int_equal(sup.skipped, 7);
  assert_int_equal(sup.missed, 0);
  assert_int_equal(sup.periods, 0);
  assert_false(pending());
}

/* A start request: u(0) from the beam at rest, RUNNING, period 0 expected; the deadline is the
 * arrival + Delta (no source time); with L = 1 u(1) too, predicted from x0 and u(0), due one tau
 * later; a pending u(1) not taken is gone with the next input. A warm-up request (realtime plant)
 * leaves the supervisor WAITING, and its first data restarts the law from the outputs (L = 1: with
 * u(1), sent for period 1, ahead). */
static void test_start_request(void **state) {
  (void)state;
  setup_sup(false, 3, 0.5, 0.0, 0);
  start_at(100000, 103000, false);
  const struct sent_rec *u0 = sent_for(0);
  assert_non_null(u0);
  ASSERT_SAME(u0->u, 0.2); /* f0_first, the beam at rest */
  if (L) ASSERT_NEAR(out.u[0], 0.3 - 0.25 * 0.2, 1e-15); /* f0_second + F_x Gamma_tau u(0) */
  assert_int_equal(sup.state, ST_RUNNING);
  assert_int_equal(sup.expect, 0);
  check_counts(1, 0, 0, 0);
  assert_int_equal(sup.clock_implausible, 0);
  /* period 0 then steps (no restart): for period 1 + L, with L = 1 from u(1) ahead */
  answer(latched(0, 200000), 201000, false, false);
  assert_false(pending());

  setup_sup(true, 3, 1.0, 0.0, 0);
  forget();
  assert_int_equal(feed(start_request(100000, true), 100500), CTL_SUP_START);
  assert_int_equal(out.state, ST_RUNNING); /* u(0) itself is a running command */
  assert_int_equal(sup.state, ST_WAITING);
  assert_int_equal(sup.deadline_ns, 100000 + CTL_SUP_START_LEAD_NS);
  if (L) { /* u(1) was computed; not taken, it is gone with the next input */
    mrof_status_t st;
    mrof_law_start(&ref, NULL, 0, &st);
    mrof_law_start_next(&ref, &st);
    ctl_out_t u1;
    assert_true(ctl_sup_pending(&sup, &u1));
    note(&u1); /* sent */
    assert_int_equal(u1.period, 1);
    assert_int_equal(u1.state, ST_RUNNING);
    ASSERT_SAME(u1.u[0], st.u[0]);
    assert_false(ctl_sup_pending(&sup, &u1));
  }
  /* the plant's first data: its beam may move, the law starts from what the samples say */
  answer(batch(0, 20000000, 0, 0.2, CTL_SEQ_NEXT), 20001000, true, false);
  assert_int_equal(sup.state, ST_RUNNING);
  assert_int_equal(sup.deadline_ns, 20000000 + TAU_NS + TAU_NS / 2);
  check_counts(2, 0, 0, 0);

  if (L) { /* u(1) not taken: the next input drops it */
    setup_sup(false, 3, 1.0, 0.0, 0);
    assert_int_equal(feed(start_request(0, false), 10), CTL_SUP_START);
    assert_int_equal(feed(batch(0, TAU_NS, 0, out.out_volts[0], CTL_SEQ_NEXT), TAU_NS), CTL_SUP_COMMAND);
    assert_false(pending());
  }
}

/* Data in sequence: each period's command is the law's step on the echo in actuator volts
 * (command-channel volts / out_gain), for the period 1 + L after it (L = 1: predicted with the
 * command sent for the period after it); nothing missed, no mismatch. */
static void test_data_in_sequence(void **state) {
  (void)state;
  setup_sup(false, 3, 0.5, 0.0, 0);
  run_to(40, 0);
  check_counts(42, 0, 0, 0);
  assert_int_equal(sup.echo_mismatch, 0);
  assert_int_equal(sup.expect, 41);
  assert_true(sup.law.saturated_count > 0); /* the limit was reached on the way */
  if (L) { /* the command ahead is in the output: the law fed the echo there instead differs */
    const ctl_in_t *b = latched(41, 42 * TAU_NS);
    mrof_law_t other = ref;
    mrof_status_t st;
    const double uh = b->applied[0] / gain;
    mrof_law_step_ahead(&other, b->y, 2, &uh, &uh, 1, &st);
    answer(b, 42 * TAU_NS, false, false);
    assert_true(st.u_demand[0] != out.demanded[0]);
  }
}

/* The period answered last, again: lockstep answers it with the same command (UDP may drop
 * one), the law not stepped; with L = 1 the period before it too (its command, for the period
 * after the last one's data, may be the one lost), but not an older one (stale); the repeated
 * command's status carries the counters as they are now; realtime publishes nothing. */
static void test_repeated_period(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  ctl_out_t before;
  int64_t t = run_to2(5, 0, &before);
  const ctl_out_t first = out;
  /* older than the periods answered last: stale */
  assert_int_equal(feed(batch(4 - L, t, 4 - L, 0, CTL_SEQ_BEHIND), t), CTL_SUP_STALE);
  assert_int_equal(sup.stale, 1);
  for (int back = 0; back <= L; ++back) {
    const ctl_out_t *want = back ? &before : &first;
    const ctl_in_t again = *batch(5 - back, t + 300000, 5 - back, sent_for(5 - back)->v,
                                  back ? CTL_SEQ_BEHIND : CTL_SEQ_REPEAT);
    assert_int_equal(feed(&again, t + 301000), CTL_SUP_REPEAT);
    assert_int_equal(out.period, 6 + L - back);
    assert_int_equal(out.answers, 5 - back);
    assert_int_equal(out.flags, want->flags);
    assert_int_equal(out.state, want->state);
    ASSERT_SAME(out.u[0], want->u[0]);
    ASSERT_SAME(out.out_volts[0], want->out_volts[0]);
    ASSERT_SAME(out.S[0], want->S[0]);
    assert_int_equal(out.wake_latency_ns, want->wake_latency_ns);
    assert_int_equal(out.compute_ns, want->compute_ns);
    assert_int_equal(out.deadline_ns, again.deadline_ns + L * TAU_NS); /* the repeat's own */
    assert_int_equal(out.arrival_ns, again.arrival_ns);
    check_counts(7, 0, 0, 1);
  }
  /* the law was not stepped: period 6 is the law's next step */
  t += TAU_NS;
  answer(latched(6, t), t, false, false);

  setup_sup(true, 3, 1.0, 0.0, 0);
  t = run_to(5, 0);
  const int64_t deadline = sup.deadline_ns;
  out.period = 12345; /* untouched */
  for (int back = 0; back <= L; ++back)
    assert_int_equal(feed(batch(5 - back, t + 10, 5 - back, 0, back ? CTL_SEQ_BEHIND : CTL_SEQ_REPEAT), t + 20),
                     CTL_SUP_DUPLICATE);
  assert_int_equal(out.period, 12345);
  assert_int_equal(sup.deadline_ns, deadline);
  assert_int_equal(sup.periods, 7);
  assert_int_equal(sup.stale, 0);
}

/* A period below the ones answered last (reordered, duplicated): dropped and counted, nothing
 * published, the run goes on. After a gap the answers before it are no repeat: the periods of
 * the gap and the one answered before it are stale. */
static void test_stale_period(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  int64_t t = run_to(8, 0);
  ctl_out_t before = out;
  assert_int_equal(feed(batch(7 - L, t, 7 - L, 0, CTL_SEQ_BEHIND), t), CTL_SUP_STALE);
  assert_int_equal(feed(batch(0, t, 0, 0, CTL_SEQ_NEXT), t), CTL_SUP_STALE);
  assert_memory_equal(&out, &before, sizeof out);
  assert_int_equal(sup.stale, 2);
  assert_int_equal(sup.periods, 10);
  t += TAU_NS;
  answer(latched(9, t), t, false, false);
  check_counts(11, 0, 0, 2);
  /* a gap: 10 .. 12 never came, 13 restarts; 9 (answered before the gap) and 12 again are stale */
  t += 4 * TAU_NS;
  answer(batch(13, t, -1, 0.0, CTL_SEQ_NEXT), t, true, false);
  before = out;
  for (int64_t k = 12; k >= 8; k -= 3) {
    assert_int_equal(feed(batch(k, t, k, 0, CTL_SEQ_BEHIND), t), CTL_SUP_STALE);
    assert_memory_equal(&out, &before, sizeof out);
  }
  assert_int_equal(sup.stale, 4);
}

/* A period after a gap (RUNNING, no timeout in between): a restart from the outputs, the periods
 * of the gap counted missed (L = 1: nothing was sent for the period after it: the voltages held
 * over it ahead). A new count (the I/O thread's CTL_SEQ_RESTART: a restarted source, a confirmed
 * jump), lower or ahead, even at the index answered last: a restart, nothing missed; a lower one
 * reuses the old count's numbers: the command the old count was sent for the period after it (here
 * u(1)) is not the new count's, which holds what it held. In sequence after it: the steps, with
 * the new count's commands ahead. */
static void test_gap_and_new_count(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  int64_t t = run_to(5, 0);
  assert_null(sent_for(10));
  t += TAU_NS;
  answer(batch(9, t, -1, 0.0, CTL_SEQ_NEXT), t, true, false); /* 6, 7, 8 never came */
  check_counts(8, 3, 0, 0);
  const int64_t counts[] = {0, 1000, 1000}; /* lower, ahead, then the same index again */
  for (int i = 0; i < 3; ++i) {
    if (i != 1) forget(); /* a lower count: nothing sent so far is for its periods */
    if (L && i == 0) assert_int_equal(sup.sent[1].period, 1); /* the old count's u(1) */
    t += TAU_NS;
    answer(batch(counts[i], t, out.period, out.out_volts[0], CTL_SEQ_RESTART), t, true, false);
    check_counts(9 + i, 3, 0, 0);
    assert_int_equal(sup.expect, counts[i] + 1);
  }
  for (int64_t k = 1001; k <= 1003; ++k) { /* the new count in sequence: what it was sent ahead */
    t += TAU_NS;
    const ctl_in_t *b = sent_for(k) ? latched(k, t) : batch(k, t, -1, 0.0, CTL_SEQ_NEXT);
    answer(b, t, false, false);
  }
  check_counts(14, 3, 0, 0);
}

/* Lockstep: no data within the timeout: the safe output for the period awaited (expect + 1 + L:
 * with L = 1 the command for expect + 1 was sent already), counted missed; when the next period
 * comes, the law restarts from the outputs (L = 1: with the safe output sent ahead) and the period
 * lost is not counted again (missed once). */
static void test_timeout_missed_once(void **state) {
  (void)state;
  setup_sup(false, 3, 0.5, 0.25, 0);
  int64_t t = run_to(4, 0);
  assert_true(timeout_at(t + 200000000));
  check_safe_out(6 + L, 0, ST_RUNNING, 0);
  check_counts(6, 1, 0, 0);
  assert_int_equal(sup.timed_out, 1);
  assert_int_equal(sup.misses_in_row, 1);
  /* period 5's data was lost; the plant held over period 6 what was sent for it (L = 0: the safe
     output; L = 1: the law's answer to 4) and says so */
  t += 2 * TAU_NS;
  answer(latched(6, t), t, true, false);
  if (L) ASSERT_SAME(sent_for(7)->u, 0.25); /* the safe output was sent ahead */
  check_counts(7, 1, 0, 0);
  assert_int_equal(sup.echo_mismatch, 0);
  assert_int_equal(sup.timed_out, 0);
  assert_int_equal(sup.misses_in_row, 0);
  /* one timeout, then data three periods on: the timeout's period and the two after it, once */
  assert_true(timeout_at(0));
  check_safe_out(8 + L, 0, ST_RUNNING, 0);
  check_counts(7, 2, 0, 0);
  t += 4 * TAU_NS;
  answer(batch(10, t, -1, 0.0, CTL_SEQ_NEXT), t, true, false);
  check_counts(8, 4, 0, 0);
}

/* --fault-after timeouts in a row: FAULT (counted once, flag FAULT on every command); data again:
 * a restart from the outputs (the plant's watchdog held 0 V), RUNNING, no FAULT flag. */
static void test_fault_and_recovery(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  int64_t t = run_to(9, 0);
  for (int i = 1; i <= 6; ++i) {
    assert_true(timeout_at(0));
    const bool fault = i >= 3;
    check_safe_out(11 + L, fault ? FAULT : 0, fault ? ST_FAULT : ST_RUNNING, 0);
    check_counts(11, i, fault ? 1 : 0, 0);
  }
  assert_int_equal(sup.state, ST_FAULT);
  /* the plant returns 20 periods on, with its watchdog's 0 V */
  t += 21 * TAU_NS;
  answer(batch(30, t, -1, 0.0, CTL_SEQ_RESTART), t, true, false);
  assert_int_equal(sup.state, ST_RUNNING);
  check_counts(12, 6, 1, 0);
  /* in sequence again: the law's step (L = 1: nothing was sent for 31, the watchdog's 0 V held) */
  t += TAU_NS;
  answer(L ? batch(31, t, -1, 0.0, CTL_SEQ_NEXT) : latched(31, t), t, false, false);
  /* a second fault is counted again */
  for (int i = 0; i < 3; ++i) assert_true(timeout_at(0));
  check_safe_out(33 + L, FAULT, ST_FAULT, 0);
  check_counts(13, 9, 2, 0);
  /* data in FAULT, even the period expected, restarts (L = 1: with the law's answer to 31 ahead);
     a gap in FAULT is not counted missed */
  t += TAU_NS;
  answer(batch(32, t, 33, out.out_volts[0], CTL_SEQ_NEXT), t, true, false);
  check_counts(14, 9, 2, 0);
}

/* A period the law rejects (|y| above max_abs_y_v): the safe output flagged REJECTED and SAFE,
 * counted toward FAULT like a missing one; then a good period in sequence is the law's step
 * (RUNNING; L = 1: with the safe output sent instead ahead), or a restart after FAULT. */
static void test_rejected_period(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.5, 0);
  int64_t t = run_to(3, 0);
  for (int i = 1; i <= 3; ++i) {
    ctl_in_t *b = latched(3 + i, t += TAU_NS);
    b->y[1] = 2e4;
    assert_int_equal(answer(b, t, false, i >= 3), -1);
    assert_int_equal(out.flags & (REJECTED | SAFE), REJECTED | SAFE);
    check_counts(5 + i, i, i >= 3 ? 1 : 0, 0);
  }
  /* FAULT: the next good period restarts the law from the outputs */
  t += TAU_NS;
  answer(latched(7, t), t, true, false);
  /* one rejection while RUNNING, then the step goes on from the safe output the plant held */
  ctl_in_t *b = latched(8, t += TAU_NS);
  b->y[0] = NAN;
  assert_int_equal(answer(b, t, false, false), -1);
  if (L) ASSERT_SAME(sent_for(10)->u, 0.5); /* the step on 9 predicts with the safe output sent instead */
  t += TAU_NS;
  assert_int_equal(answer(latched(9, t), t, false, false), 0);
  check_counts(11, 4, 1, 0);
}

/* The echo against the command sent for its period (command-channel volts and period): a plant
 * that held the previous command, or clamped, or held another period's, is counted; one whose
 * period's command was never sent (a restart, a lower count that reuses the numbers) is not. The
 * law uses the echo either way. */
static void test_echo_mismatch(void **state) {
  (void)state;
  setup_sup(false, 3, 0.5, 0.0, 0);
  int64_t t = run_to(3, 0); /* the command for period 4 went out */
  const double sent4 = sent_for(4)->v;
  t += TAU_NS;
  answer(batch(4, t, 4, sent4 + 0.125, CTL_SEQ_NEXT), t, false, false); /* clamped, say */
  assert_int_equal(sup.echo_mismatch, 1);
  t += TAU_NS;
  answer(batch(5, t, 4, sent4 + 0.125, CTL_SEQ_NEXT), t, false, false); /* 5's came late: 4's held */
  assert_int_equal(sup.echo_mismatch, 2);
  t += TAU_NS;
  answer(latched(6, t), t, false, false);
  assert_int_equal(sup.echo_mismatch, 2);
  /* nothing was sent for period 500 (its slot of the ring holds period 4's command) */
  t += TAU_NS;
  assert_int_equal(feed(batch(500, t, 500, 1.0, CTL_SEQ_RESTART), t), CTL_SUP_COMMAND);
  assert_int_equal(sup.echo_mismatch, 2);
  assert_int_equal(out.echo_mismatch, 2);
  /* a lower count: its period 0 was never sent a command (the ring's slot holds the old u(0)) */
  assert_int_equal(sup.sent[0].period, 0);
  t += TAU_NS;
  assert_int_equal(feed(batch(0, t, 0, 5.0, CTL_SEQ_RESTART), t), CTL_SUP_COMMAND);
  assert_int_equal(sup.echo_mismatch, 2);
  /* its own commands are checked again */
  forget();
  note(&out);
  for (int64_t k = 1; k <= 1 + L; ++k) {
    t += TAU_NS;
    const ctl_in_t *b = sent_for(k) ? latched(k, t) : batch(k, t, -1, 0.0, CTL_SEQ_NEXT);
    assert_int_equal(feed(b, t), CTL_SUP_COMMAND);
  }
  assert_int_equal(sup.echo_mismatch, 2);
  t += TAU_NS;
  assert_int_equal(feed(batch(2 + L, t, 2 + L, 4.0, CTL_SEQ_NEXT), t), CTL_SUP_COMMAND);
  assert_int_equal(sup.echo_mismatch, 3);
}

/* The command's deadline: the source's period boundary when its clock is this host's
 * (source_monotonic) and within 1 s of the arrival; else the arrival + Delta, counted implausible
 * with source_monotonic (not without); latched one period later (L = 1), one tau later. */
static void test_deadline(void **state) {
  (void)state;
  const int64_t lead = L * TAU_NS;
  setup_sup(false, 3, 1.0, 0.0, 0);
  int64_t t = run_to(0, 10000000000LL);
  ctl_in_t *b = latched(1, t += TAU_NS);
  b->deadline_ns = t + 999999999;
  assert_int_equal(feed(b, t), CTL_SUP_COMMAND);
  assert_int_equal(out.deadline_ns, t + 999999999 + lead);
  const int64_t bad[] = {0, 1000000000, -1000000000, INT64_MAX};
  for (int i = 0; i < 4; ++i) {
    b = latched(2 + i, t += TAU_NS);
    b->deadline_ns = bad[i] == 0 || bad[i] == INT64_MAX ? bad[i] : t + bad[i];
    assert_int_equal(feed(b, t), CTL_SUP_COMMAND);
    assert_int_equal(out.deadline_ns, t + DELTA_NS + lead);
    assert_int_equal(sup.clock_implausible, i + 1);
  }
  b = latched(6, 500000000); /* no source time, an arrival within 1 s of 0 */
  b->deadline_ns = 0;
  assert_int_equal(feed(b, 500000000), CTL_SUP_COMMAND);
  assert_int_equal(out.deadline_ns, 500000000 + DELTA_NS + lead);
  assert_int_equal(sup.clock_implausible, 5);
  src_monotonic = false; /* --source-clock unknown */
  setup_sup(false, 3, 1.0, 0.0, 0);
  src_monotonic = true;
  t = run_to(-1, t); /* the start request only */
  for (int i = 0; i < 2; ++i) {
    b = latched(i, t += TAU_NS);
    if (i == 1) b->deadline_ns = 0;
    assert_int_equal(feed(b, t), CTL_SUP_COMMAND);
    assert_int_equal(out.deadline_ns, t + DELTA_NS + lead);
  }
  assert_int_equal(sup.clock_implausible, 0);
}

/* A start request handed over mid-run (the I/O thread hands one over only between runs, or after
 * a silence: a restarted plant) starts the law again: u(0) (and u(1)), period 0 expected. */
static void test_start_mid_run(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  int64_t t = run_to(12, 0);
  assert_true(timeout_at(0));
  t = run_to(3, t + 5 * TAU_NS); /* checks u(0), u(1) and the steps after them against the law */
  check_counts(19, 1, 0, 0);
  assert_int_equal(sup.timed_out, 0);
  assert_int_equal(sup.misses_in_row, 0);
}

/* The backlog: of what was queued, the last start request and the newest period after it; an
 * older period, or one before a start request, is dropped and counted (a period queued twice
 * once). A repeat of a period answered already (the I/O thread's CTL_SEQ_BEHIND: latched one
 * period later, the period before the newest again) supersedes nothing and is kept apart, the
 * newest of them, to be answered before the data; a start request drops it too. Latched one
 * period later, in lockstep, the period before the newest queued with it is kept there too (its
 * answer is for the period after the newest's); not after a gap, a new count, or realtime. */
static void test_backlog(void **state) {
  (void)state;
  L = 0;
  setup_sup(false, 3, 1.0, 0.0, 0);
  static ctl_sup_queue_t q;
  ctl_sup_queue_clear(&q);
  for (int k = 3; k <= 5; ++k) ctl_sup_queue_add(&sup, &q, batch(k, 100 * k, k, 0, CTL_SEQ_NEXT));
  assert_true(q.have);
  assert_false(q.start);
  assert_false(q.have_prev);
  assert_int_equal(q.data.period, 5);
  assert_int_equal(q.data.arrival_ns, 500);
  ASSERT_SAME(q.data.y[1], batch(5, 0, 0, 0, 0)->y[1]);
  assert_int_equal(sup.backlog, 2);
  ctl_sup_queue_add(&sup, &q, batch(5, 600, 5, 0, CTL_SEQ_REPEAT));
  assert_int_equal(sup.backlog, 2);
  ctl_sup_queue_add(&sup, &q, batch(3, 610, 3, 0, CTL_SEQ_BEHIND));
  ctl_sup_queue_add(&sup, &q, batch(4, 620, 4, 0, CTL_SEQ_BEHIND));
  ctl_sup_queue_add(&sup, &q, batch(4, 630, 4, 0, CTL_SEQ_BEHIND));
  assert_true(q.have_prev && q.have);
  assert_int_equal(q.prev.period, 4);
  assert_int_equal(q.prev.arrival_ns, 630);
  assert_int_equal(q.data.period, 5);
  assert_int_equal(sup.backlog, 3);
  ctl_sup_queue_add(&sup, &q, start_request(700, false));
  assert_true(q.start);
  assert_false(q.have || q.have_prev);
  assert_int_equal(sup.backlog, 5);
  ctl_sup_queue_add(&sup, &q, start_request(800, true));
  ctl_sup_queue_add(&sup, &q, batch(0, 900, -1, 0, CTL_SEQ_NEXT));
  assert_true(q.start && q.have);
  assert_int_equal(q.req.arrival_ns, 800);
  assert_true(q.req.warmup);
  assert_int_equal(q.data.period, 0);
  assert_int_equal(sup.backlog, 5);
  /* the count goes out with the next command */
  assert_int_equal(feed(&q.req, 1000), CTL_SUP_START);
  assert_int_equal(out.backlog_dropped, 5);
  ctl_sup_queue_clear(&q);
  assert_false(q.start || q.have || q.have_prev);

  L = 1;
  for (int realtime = 0; realtime <= 1; ++realtime) {
    setup_sup(realtime, 3, 1.0, 0.0, 0);
    ctl_sup_queue_clear(&q);
    for (int k = 3; k <= 5; ++k) ctl_sup_queue_add(&sup, &q, batch(k, 100 * k, k, 0, CTL_SEQ_NEXT));
    assert_int_equal(q.data.period, 5);
    if (realtime) { /* the newest only */
      assert_false(q.have_prev);
      assert_int_equal(sup.backlog, 2);
      continue;
    }
    assert_true(q.have_prev); /* the one before it; 3 superseded */
    assert_int_equal(q.prev.period, 4);
    assert_int_equal(q.prev.arrival_ns, 400);
    assert_int_equal(sup.backlog, 1);
    ctl_sup_queue_add(&sup, &q, batch(7, 700, 7, 0, CTL_SEQ_NEXT)); /* after a gap: 4 and 5 superseded */
    assert_false(q.have_prev);
    assert_int_equal(sup.backlog, 3);
    ctl_sup_queue_add(&sup, &q, batch(8, 800, 8, 0, CTL_SEQ_RESTART)); /* a new count: 7 superseded */
    assert_false(q.have_prev);
    assert_int_equal(q.data.period, 8);
    assert_int_equal(sup.backlog, 4);
  }
}

/* Realtime: the deadline follows the data (start lead, then each period's arrival + the realtime
 * timeout); each passed deadline answers the awaited period with the safe output, one per tau,
 * numbered expect + 1 + L, expect + 2 + L, ... with the lateness as the wake-up latency; FAULT
 * after --fault-after; a timeout two periods or more late skips the deadlines passed (missed,
 * skipped) and numbers its safe output for the period now due; data again restarts the law (L =
 * 1: with the safe output sent for the period after it ahead). */
static void test_realtime(void **state) {
  (void)state;
  const int64_t after = 1200000;
  setup_sup(true, 3, 1.0, 0.0, after);
  ctl_sup_rt_begin(&sup, 0);
  assert_int_equal(sup.deadline_ns, TAU_NS);
  int64_t t = run_to(9, 0); /* start at 0, period k's data at (k + 1) tau */
  assert_int_equal(sup.deadline_ns, t + after);
  assert_int_equal(sup.expect, 10);
  int64_t missed = 0, periods = 11;
  for (int i = 1; i <= 3; ++i) { /* the data stops */
    const int64_t deadline = sup.deadline_ns, late = 1000 * i;
    assert_true(timeout_at(deadline + late));
    check_safe_out(10 + i + L, i >= 3 ? FAULT : 0, i >= 3 ? ST_FAULT : ST_RUNNING, (int32_t)late);
    check_counts(++periods, ++missed, i >= 3 ? 1 : 0, 0);
    assert_int_equal(sup.deadline_ns, deadline + TAU_NS);
    assert_int_equal(sup.gap, i);
  }
  /* a stall: 5.5 tau late, 4 deadlines skipped, the safe output for the period now due */
  const int64_t deadline = sup.deadline_ns;
  assert_true(timeout_at(deadline + 5 * TAU_NS + TAU_NS / 2));
  check_safe_out(10 + 3 + 4 + 1 + L, FAULT, ST_FAULT, 5 * TAU_NS + TAU_NS / 2);
  missed += 5;
  check_counts(++periods, missed, 1, 0);
  assert_int_equal(sup.skipped, 4);
  assert_int_equal(sup.gap, 8);
  assert_int_equal(sup.timed_out, 8);
  assert_int_equal(sup.deadline_ns, deadline + 5 * TAU_NS);
  /* just under 2 tau late: no skip */
  const int64_t d2 = sup.deadline_ns;
  assert_true(timeout_at(d2 + 2 * TAU_NS - 1));
  check_safe_out(19 + L, FAULT, ST_FAULT, 2 * TAU_NS - 1);
  assert_int_equal(sup.skipped, 4);
  assert_int_equal(sup.deadline_ns, d2 + TAU_NS);
  check_counts(++periods, ++missed, 1, 0);
  /* the source is back (a new count after the silence, as ctl_seq decides) */
  const int64_t back = d2 + 3 * TAU_NS;
  answer(batch(19, back, -1, 0.0, CTL_SEQ_RESTART), back + 500, true, false);
  check_counts(++periods, missed, 1, 0);
  assert_int_equal(sup.gap, 0);
  assert_int_equal(sup.deadline_ns, back + after);
  /* a stale period does not move the deadline */
  assert_int_equal(feed(batch(3, back + 900, 3, 0, CTL_SEQ_BEHIND), back + 900), CTL_SUP_STALE);
  assert_int_equal(sup.deadline_ns, back + after);
}

/* The last word: SHUTDOWN, the safe output flagged SAFE and SHUTDOWN for the first period no
 * command was sent for: the period after the one expected, L periods later (also from FAULT: no
 * FAULT flag, the state is SHUTDOWN; after a start request alone; before any data). */
static void test_shutdown(void **state) {
  (void)state;
  setup_sup(false, 3, 2.0, -0.75, 0);
  run_to(6, 0);
  ctl_sup_shutdown(&sup, &out);
  check_safe_out(8 + L, SHUTDOWN, ST_SHUTDOWN, 0);
  assert_int_equal(sup.state, ST_SHUTDOWN);
  setup_sup(false, 1, 1.0, 0.0, 0);
  run_to(2, 0);
  assert_true(timeout_at(0));
  assert_int_equal(sup.state, ST_FAULT);
  ctl_sup_shutdown(&sup, &out);
  check_safe_out(4 + L, SHUTDOWN, ST_SHUTDOWN, 0);
  setup_sup(false, 3, 1.0, 0.0, 0); /* after the start request: u(0) (and u(1)) went out */
  run_to(-1, 0);
  ctl_sup_shutdown(&sup, &out);
  check_safe_out(1 + L, SHUTDOWN, ST_SHUTDOWN, 0);
  setup_sup(false, 3, 1.0, 0.0, 0); /* before any data: for period 1 + L */
  ctl_sup_shutdown(&sup, &out);
  check_safe_out(1 + L, SHUTDOWN, ST_SHUTDOWN, 0);
}

/* Each test under both contracts, named for its latch_periods. */
#define LATCHES(f)                                                                   \
  static void f##_latch0(void **state) { L = 0; f(state); }                          \
  static void f##_latch1(void **state) { L = 1; f(state); }
LATCHES(test_waiting_publishes_nothing)
LATCHES(test_start_request)
LATCHES(test_data_in_sequence)
LATCHES(test_repeated_period)
LATCHES(test_stale_period)
LATCHES(test_gap_and_new_count)
LATCHES(test_timeout_missed_once)
LATCHES(test_fault_and_recovery)
LATCHES(test_rejected_period)
LATCHES(test_echo_mismatch)
LATCHES(test_deadline)
LATCHES(test_start_mid_run)
LATCHES(test_realtime)
LATCHES(test_shutdown)
#define BOTH(f) cmocka_unit_test(f##_latch0), cmocka_unit_test(f##_latch1)

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_init_refusals),
      BOTH(test_waiting_publishes_nothing),
      BOTH(test_start_request),
      BOTH(test_data_in_sequence),
      BOTH(test_repeated_period),
      BOTH(test_stale_period),
      BOTH(test_gap_and_new_count),
      BOTH(test_timeout_missed_once),
      BOTH(test_fault_and_recovery),
      BOTH(test_rejected_period),
      BOTH(test_echo_mismatch),
      BOTH(test_deadline),
      BOTH(test_start_mid_run),
      cmocka_unit_test(test_backlog),
      BOTH(test_realtime),
      BOTH(test_shutdown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
