/*
 * beamctl's supervisor (controller/service/ctl_supervisor.h) driven in-process on the tiny table of
 * ctl_test_util.h (tau 1 ms, N 2, p 1, m 1), with a fake clock: every transition of the README's
 * failure table that the supervisor decides. Outputs are checked field by field (period, answers,
 * flags, state, deadline, latency, compute time) and their volts bit for bit against a second law
 * fed the same inputs directly (mrof_law_start, mrof_law_step_applied, mrof_law_restart_from), and
 * the counters after every step.
 *
 *   WAITING: timeouts publish nothing (lockstep and realtime, whose deadline still moves on)
 *   start request -> u(0), RUNNING; a realtime plant's warm-up request -> u(0), WAITING, its first
 *     data restarts the law from the outputs; a start request handed over mid-run resets the law
 *     (whether one is handed over is the I/O thread's decision, ctl_io.h)
 *   data in sequence -> the law's step on the echo / out_gain
 *   the period answered last again -> lockstep: the same command; realtime: nothing
 *   a period below it -> stale, dropped, counted
 *   a period after a gap -> a restart from the outputs, the gap counted missed; a new count
 *     (CTL_SEQ_RESTART, lower or ahead) -> a restart, nothing counted missed
 *   lockstep timeout -> the safe output for the period awaited, missed once, then the next data
 *     -> a restart, the period not counted again
 *   --fault-after timeouts (or rejected periods) in a row -> FAULT (flag on every command, counted
 *     once); data again -> a restart from the outputs, RUNNING
 *   a period the law rejects -> the safe output flagged REJECTED
 *   echo differing from the command sent for its period -> echo_mismatch
 *   deadline: the source's period boundary, or the arrival + Delta (counted implausible)
 *   backlog: only the last start request and the newest period after it, the others counted
 *   realtime: the deadline after the start lead and after each period's data, one safe output per
 *     tau numbered for the period awaited, FAULT, a stall's skipped deadlines, recovery
 *   shutdown: the safe output flagged SHUTDOWN for the period after the last one expected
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

static int64_t fake_ns;
static int64_t fake_clock(void) { return fake_ns += COMPUTE_NS; }

/* Bit for bit (a NaN equals itself), with both values shown. */
#define ASSERT_SAME(a, b)                                                                    \
  do {                                                                                       \
    const double a_ = (a), b_ = (b);                                                         \
    if (memcmp(&a_, &b_, sizeof a_)) fail_msg("%s = %.17g, expected %s = %.17g", #a, a_, #b, b_); \
  } while (0)

static void setup_sup(bool realtime, int fault_after, double out_gain, double safe, int64_t rt_timeout_ns) {
  tiny_table(&g);
  g.voltage_limit_v = 1.0; /* some commands saturate */
  mrof_law_options_t lo;
  mrof_law_options_default(&lo);
  lo.safe_u_v[0] = safe;
  const ctl_sup_opts_t o = {.realtime = realtime, .source_monotonic = src_monotonic, .fault_after = fault_after,
                            .out_gain = out_gain, .rt_timeout_ns = rt_timeout_ns, .clock_ns = fake_clock};
  char err[256];
  if (ctl_sup_init(&sup, &g, &lo, &o, err, sizeof err) != 0) fail_msg("ctl_sup_init: %s", err);
  if (mrof_law_init(&ref, &g, &lo, err, sizeof err) != 0) fail_msg("mrof_law_init: %s", err);
  gain = out_gain;
  safe_v = safe;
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
/* The same with the echo of the command produced last (what a plant that latched it holds). */
static ctl_in_t *latched(int64_t k, int64_t arrival) {
  return batch(k, arrival, out.period, out.out_volts[0], CTL_SEQ_NEXT);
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

/* Start request at t and periods 0..last in sequence, each with the echo of the command before
 * it, checked against the law called directly. Returns the time of the last arrival. */
static int64_t run_to(int64_t last, int64_t t) {
  mrof_status_t st;
  assert_int_equal(ctl_sup_on_input(&sup, start_request(t, false), t + 1000, &out), CTL_SUP_START);
  assert_int_equal(mrof_law_start(&ref, NULL, 0, &st), 0);
  check_law_out(&st, 0, -1, false);
  for (int64_t k = 0; k <= last; ++k) {
    t += TAU_NS;
    const ctl_in_t *b = latched(k, t);
    const double uh = b->applied[0] / gain;
    assert_int_equal(ctl_sup_on_input(&sup, b, t + 2000, &out), CTL_SUP_COMMAND);
    mrof_law_step_applied(&ref, b->y, 2, &uh, 1, &st);
    check_law_out(&st, k + 1, k, false);
    assert_int_equal(out.deadline_ns, b->deadline_ns);
    assert_int_equal(out.arrival_ns, t);
    assert_int_equal(out.wake_latency_ns, 2000);
  }
  return t;
}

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
  assert_int_equal(ctl_sup_init(&sup, &g, NULL, &o, err, sizeof err), 0);
  assert_int_equal(sup.state, ST_WAITING);
  assert_int_equal(sup.rt_after_ns, TAU_NS + TAU_NS / 2);
  assert_int_equal(sup.delta_ns, DELTA_NS);
}

/* Before any data: a timeout publishes nothing and counts nothing; on the realtime clock the
 * deadline moves on by tau. */
static void test_waiting_publishes_nothing(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  for (int i = 0; i < 5; ++i) assert_false(ctl_sup_on_timeout(&sup, 0, &out));
  assert_int_equal(sup.missed, 0);
  assert_int_equal(sup.periods, 0);
  assert_int_equal(sup.state, ST_WAITING);
  setup_sup(true, 3, 1.0, 0.0, 0);
  ctl_sup_rt_begin(&sup, 5000);
  assert_int_equal(sup.deadline_ns, 5000 + TAU_NS);
  assert_false(ctl_sup_on_timeout(&sup, 5000 + TAU_NS + 30, &out));
  assert_int_equal(sup.deadline_ns, 5000 + 2 * TAU_NS);
  assert_false(ctl_sup_on_timeout(&sup, 5000 + 10 * TAU_NS, &out)); /* late 8 tau: 7 skipped */
  assert_int_equal(sup.deadline_ns, 5000 + 10 * TAU_NS);
  assert_int_equal(sup.skipped, 7);
  assert_int_equal(sup.missed, 0);
  assert_int_equal(sup.periods, 0);
}

/* A start request: u(0) from the beam at rest, RUNNING, period 0 expected; the deadline is the
 * arrival + Delta (no source time). A warm-up request (realtime plant) leaves the supervisor
 * WAITING, and its first data restarts the law from the outputs. */
static void test_start_request(void **state) {
  (void)state;
  setup_sup(false, 3, 0.5, 0.0, 0);
  mrof_status_t st;
  assert_int_equal(ctl_sup_on_input(&sup, start_request(100000, false), 103000, &out), CTL_SUP_START);
  assert_int_equal(mrof_law_start(&ref, NULL, 0, &st), 0);
  check_law_out(&st, 0, -1, false);
  ASSERT_SAME(out.u[0], 0.2); /* f0_first, the beam at rest */
  assert_int_equal(out.deadline_ns, 100000 + DELTA_NS);
  assert_int_equal(out.arrival_ns, 0);
  assert_int_equal(out.wake_latency_ns, 3000);
  assert_int_equal(sup.state, ST_RUNNING);
  assert_int_equal(sup.expect, 0);
  check_counts(1, 0, 0, 0);
  assert_int_equal(sup.clock_implausible, 0);
  /* period 0 then steps (no restart) */
  const ctl_in_t *b = latched(0, 200000);
  const double uh = b->applied[0] / gain;
  assert_int_equal(ctl_sup_on_input(&sup, b, 201000, &out), CTL_SUP_COMMAND);
  mrof_law_step_applied(&ref, b->y, 2, &uh, 1, &st);
  check_law_out(&st, 1, 0, false);

  setup_sup(true, 3, 1.0, 0.0, 0);
  start_request(100000, true);
  assert_int_equal(ctl_sup_on_input(&sup, &in, 100500, &out), CTL_SUP_START);
  assert_int_equal(out.state, ST_RUNNING); /* u(0) itself is a running command */
  assert_int_equal(sup.state, ST_WAITING);
  assert_int_equal(sup.deadline_ns, 100000 + CTL_SUP_START_LEAD_NS);
  /* the plant's first data: its beam may move, the law starts from what the samples say */
  b = batch(0, 20000000, 0, 0.2, CTL_SEQ_NEXT);
  assert_int_equal(ctl_sup_on_input(&sup, b, 20001000, &out), CTL_SUP_COMMAND);
  const double held = 0.2;
  mrof_law_restart_from(&ref, b->y, 2, &held, 1, &st);
  check_law_out(&st, 1, 0, false);
  assert_int_equal(sup.state, ST_RUNNING);
  assert_int_equal(sup.deadline_ns, 20000000 + TAU_NS + TAU_NS / 2);
  check_counts(2, 0, 0, 0);
}

/* Data in sequence: each period's command is the law's step on the echo in actuator volts
 * (command-channel volts / out_gain), for the period after it; nothing missed, no mismatch. */
static void test_data_in_sequence(void **state) {
  (void)state;
  setup_sup(false, 3, 0.5, 0.0, 0);
  run_to(40, 0);
  check_counts(42, 0, 0, 0);
  assert_int_equal(sup.echo_mismatch, 0);
  assert_int_equal(sup.expect, 41);
  assert_true(sup.law.saturated_count > 0); /* the limit was reached on the way */
}

/* The period answered last, again: lockstep answers it with the same command (UDP may drop
 * one), the law not stepped; realtime publishes nothing. */
static void test_repeated_period(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  int64_t t = run_to(5, 0);
  const ctl_out_t first = out;
  const ctl_in_t again = *batch(5, t + 300000, 5, first.out_volts[0], CTL_SEQ_REPEAT);
  assert_int_equal(ctl_sup_on_input(&sup, &again, t + 301000, &out), CTL_SUP_REPEAT);
  assert_int_equal(out.period, 6);
  assert_int_equal(out.answers, 5);
  assert_int_equal(out.flags, first.flags);
  ASSERT_SAME(out.u[0], first.u[0]);
  ASSERT_SAME(out.out_volts[0], first.out_volts[0]);
  assert_int_equal(out.wake_latency_ns, first.wake_latency_ns);
  assert_int_equal(out.compute_ns, first.compute_ns);
  assert_int_equal(out.deadline_ns, again.deadline_ns); /* the repeat's own */
  assert_int_equal(out.arrival_ns, again.arrival_ns);
  check_counts(7, 0, 0, 0);
  /* the law was not stepped: period 6 is the law's next step */
  mrof_status_t st;
  t += TAU_NS;
  const ctl_in_t *b = latched(6, t);
  const double uh = b->applied[0];
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  mrof_law_step_applied(&ref, b->y, 2, &uh, 1, &st);
  check_law_out(&st, 7, 6, false);

  setup_sup(true, 3, 1.0, 0.0, 0);
  t = run_to(5, 0);
  const int64_t deadline = sup.deadline_ns;
  out.period = 12345; /* untouched */
  assert_int_equal(ctl_sup_on_input(&sup, batch(5, t + 10, 5, 0, CTL_SEQ_REPEAT), t + 20, &out), CTL_SUP_DUPLICATE);
  assert_int_equal(out.period, 12345);
  assert_int_equal(sup.deadline_ns, deadline);
  assert_int_equal(sup.periods, 7);
}

/* A period below the one answered last (reordered, duplicated): dropped and counted, nothing
 * published, the run goes on. */
static void test_stale_period(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  int64_t t = run_to(8, 0);
  const ctl_out_t before = out;
  assert_int_equal(ctl_sup_on_input(&sup, batch(7, t, 7, 0, CTL_SEQ_BEHIND), t, &out), CTL_SUP_STALE);
  assert_int_equal(ctl_sup_on_input(&sup, batch(0, t, 0, 0, CTL_SEQ_NEXT), t, &out), CTL_SUP_STALE);
  assert_memory_equal(&out, &before, sizeof out);
  assert_int_equal(sup.stale, 2);
  assert_int_equal(sup.periods, 10);
  mrof_status_t st;
  t += TAU_NS;
  const ctl_in_t *b = latched(9, t);
  const double uh = b->applied[0];
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  mrof_law_step_applied(&ref, b->y, 2, &uh, 1, &st);
  check_law_out(&st, 10, 9, false);
  check_counts(11, 0, 0, 2);
}

/* A period after a gap (RUNNING, no timeout in between): a restart from the outputs, the periods
 * of the gap counted missed. A new count (the I/O thread's CTL_SEQ_RESTART: a restarted source,
 * a confirmed jump), lower or ahead, even at the index answered last: a restart, nothing missed. */
static void test_gap_and_new_count(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  int64_t t = run_to(5, 0);
  mrof_status_t st;
  const ctl_in_t *b = batch(9, t += TAU_NS, -1, 0.0, CTL_SEQ_NEXT); /* 6, 7, 8 never came */
  double uh = 0.0;
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  mrof_law_restart_from(&ref, b->y, 2, &uh, 1, &st);
  check_law_out(&st, 10, 9, false);
  check_counts(8, 3, 0, 0);
  const int8_t seqs[] = {CTL_SEQ_RESTART, CTL_SEQ_RESTART, CTL_SEQ_RESTART};
  const int64_t counts[] = {0, 1000, 1000}; /* lower, ahead, then the same index again */
  for (int i = 0; i < 3; ++i) {
    b = batch(counts[i], t += TAU_NS, out.period, out.out_volts[0], seqs[i]);
    uh = b->applied[0];
    assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
    mrof_law_restart_from(&ref, b->y, 2, &uh, 1, &st);
    check_law_out(&st, counts[i] + 1, counts[i], false);
    check_counts(9 + i, 3, 0, 0);
    assert_int_equal(sup.expect, counts[i] + 1);
  }
}

/* Lockstep: no data within the timeout: the safe output for the period awaited (expect + 1),
 * counted missed; when the next period comes, the law restarts from the outputs and the period
 * lost is not counted again (missed once). */
static void test_timeout_missed_once(void **state) {
  (void)state;
  setup_sup(false, 3, 0.5, 0.25, 0);
  int64_t t = run_to(4, 0);
  assert_true(ctl_sup_on_timeout(&sup, t + 200000000, &out));
  check_safe_out(6, 0, ST_RUNNING, 0);
  check_counts(6, 1, 0, 0);
  assert_int_equal(sup.timed_out, 1);
  assert_int_equal(sup.misses_in_row, 1);
  /* period 5's data was lost; the plant held the safe output over period 6 and sends it */
  ctl_in_t *b = batch(6, t += 2 * TAU_NS, 6, out.out_volts[0], CTL_SEQ_NEXT);
  const double uh = b->applied[0] / gain;
  mrof_status_t st;
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  mrof_law_restart_from(&ref, b->y, 2, &uh, 1, &st);
  check_law_out(&st, 7, 6, false);
  check_counts(7, 1, 0, 0);
  assert_int_equal(sup.echo_mismatch, 0); /* the safe output sent for period 6 is what was held */
  assert_int_equal(sup.timed_out, 0);
  assert_int_equal(sup.misses_in_row, 0);
  /* one timeout, then data three periods on: the timeout's period and the two after it, once */
  assert_true(ctl_sup_on_timeout(&sup, 0, &out));
  check_counts(7, 2, 0, 0);
  b = batch(10, t += 4 * TAU_NS, -1, 0.0, CTL_SEQ_NEXT);
  const double zero = 0.0;
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  mrof_law_restart_from(&ref, b->y, 2, &zero, 1, &st);
  check_law_out(&st, 11, 10, false);
  check_counts(8, 4, 0, 0);
}

/* --fault-after timeouts in a row: FAULT (counted once, flag FAULT on every command); data again:
 * a restart from the outputs (the plant's watchdog held 0 V), RUNNING, no FAULT flag. */
static void test_fault_and_recovery(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  int64_t t = run_to(9, 0);
  for (int i = 1; i <= 6; ++i) {
    assert_true(ctl_sup_on_timeout(&sup, 0, &out));
    const bool fault = i >= 3;
    check_safe_out(11, fault ? FAULT : 0, fault ? ST_FAULT : ST_RUNNING, 0);
    check_counts(11, i, fault ? 1 : 0, 0);
  }
  assert_int_equal(sup.state, ST_FAULT);
  /* the plant returns 20 periods on, with its watchdog's 0 V */
  const ctl_in_t *b = batch(30, t += 21 * TAU_NS, -1, 0.0, CTL_SEQ_RESTART);
  const double uh = 0.0;
  mrof_status_t st;
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  mrof_law_restart_from(&ref, b->y, 2, &uh, 1, &st);
  check_law_out(&st, 31, 30, false);
  assert_int_equal(sup.state, ST_RUNNING);
  check_counts(12, 6, 1, 0);
  /* in sequence again: the law's step */
  b = latched(31, t += TAU_NS);
  const double uh2 = b->applied[0];
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  mrof_law_step_applied(&ref, b->y, 2, &uh2, 1, &st);
  check_law_out(&st, 32, 31, false);
  /* a second fault is counted again */
  for (int i = 0; i < 3; ++i) assert_true(ctl_sup_on_timeout(&sup, 0, &out));
  check_counts(13, 9, 2, 0);
  /* data in FAULT, even the period expected, restarts; a gap in FAULT is not counted missed */
  b = batch(32, t += TAU_NS, 33, out.out_volts[0], CTL_SEQ_NEXT);
  const double uh3 = b->applied[0];
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  mrof_law_restart_from(&ref, b->y, 2, &uh3, 1, &st);
  check_law_out(&st, 33, 32, false);
  check_counts(14, 9, 2, 0);
}

/* A period the law rejects (|y| above max_abs_y_v): the safe output flagged REJECTED and SAFE,
 * counted toward FAULT like a missing one; then a good period in sequence is the law's step
 * (RUNNING), or a restart after FAULT. */
static void test_rejected_period(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.5, 0);
  int64_t t = run_to(3, 0);
  mrof_status_t st;
  for (int i = 1; i <= 3; ++i) {
    ctl_in_t *b = latched(3 + i, t += TAU_NS);
    b->y[1] = 2e4;
    const double uh = b->applied[0];
    assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
    assert_int_equal(mrof_law_step_applied(&ref, b->y, 2, &uh, 1, &st), -1);
    check_law_out(&st, 4 + i, 3 + i, i >= 3);
    assert_int_equal(out.flags & (REJECTED | SAFE), REJECTED | SAFE);
    check_counts(5 + i, i, i >= 3 ? 1 : 0, 0);
  }
  /* FAULT: the next good period restarts the law from the outputs */
  ctl_in_t *b = latched(7, t += TAU_NS);
  const double uh = b->applied[0];
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  mrof_law_restart_from(&ref, b->y, 2, &uh, 1, &st);
  check_law_out(&st, 8, 7, false);
  /* one rejection while RUNNING, then the step goes on from the safe output the plant held */
  b = latched(8, t += TAU_NS);
  b->y[0] = NAN;
  const double uh1 = b->applied[0];
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  assert_int_equal(mrof_law_step_applied(&ref, b->y, 2, &uh1, 1, &st), -1);
  check_law_out(&st, 9, 8, false);
  b = latched(9, t += TAU_NS);
  const double uh2 = b->applied[0];
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  assert_int_equal(mrof_law_step_applied(&ref, b->y, 2, &uh2, 1, &st), 0);
  check_law_out(&st, 10, 9, false);
  check_counts(11, 4, 1, 0);
}

/* The echo against the command sent for its period (command-channel volts and period): a plant
 * that held the previous command, or clamped, or held another period's, is counted; one whose
 * period's command was never sent (a restart) is not. The law uses the echo either way. */
static void test_echo_mismatch(void **state) {
  (void)state;
  setup_sup(false, 3, 0.5, 0.0, 0);
  int64_t t = run_to(3, 0); /* the command for period 4 went out */
  const double sent4 = out.out_volts[0];
  mrof_status_t st;
  const ctl_in_t *b = batch(4, t += TAU_NS, 4, sent4 + 0.125, CTL_SEQ_NEXT); /* clamped, say */
  double uh = b->applied[0] / gain;
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  mrof_law_step_applied(&ref, b->y, 2, &uh, 1, &st);
  check_law_out(&st, 5, 4, false);
  assert_int_equal(sup.echo_mismatch, 1);
  const double prev = b->applied[0];
  b = batch(5, t += TAU_NS, 4, prev, CTL_SEQ_NEXT); /* the command for 5 came late: 4's held */
  uh = b->applied[0] / gain;
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  mrof_law_step_applied(&ref, b->y, 2, &uh, 1, &st);
  check_law_out(&st, 6, 5, false);
  assert_int_equal(sup.echo_mismatch, 2);
  b = latched(6, t += TAU_NS);
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  assert_int_equal(sup.echo_mismatch, 2);
  /* nothing was sent for period 500 (its slot of the ring holds period 4's command) */
  b = batch(500, t += TAU_NS, 500, 1.0, CTL_SEQ_RESTART);
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  assert_int_equal(sup.echo_mismatch, 2);
  assert_int_equal(out.echo_mismatch, 2);
}

/* The command's deadline: the source's period boundary when its clock is this host's
 * (source_monotonic) and within 1 s of the arrival; else the arrival + Delta, counted implausible
 * with source_monotonic (not without). */
static void test_deadline(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  int64_t t = run_to(0, 10000000000LL);
  ctl_in_t *b = latched(1, t += TAU_NS);
  b->deadline_ns = t + 999999999;
  assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
  assert_int_equal(out.deadline_ns, t + 999999999);
  const int64_t bad[] = {0, 1000000000, -1000000000, INT64_MAX};
  for (int i = 0; i < 4; ++i) {
    b = latched(2 + i, t += TAU_NS);
    b->deadline_ns = bad[i] == 0 || bad[i] == INT64_MAX ? bad[i] : t + bad[i];
    assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
    assert_int_equal(out.deadline_ns, t + DELTA_NS);
    assert_int_equal(sup.clock_implausible, i + 1);
  }
  b = latched(6, 500000000); /* no source time, an arrival within 1 s of 0 */
  b->deadline_ns = 0;
  assert_int_equal(ctl_sup_on_input(&sup, b, 500000000, &out), CTL_SUP_COMMAND);
  assert_int_equal(out.deadline_ns, 500000000 + DELTA_NS);
  assert_int_equal(sup.clock_implausible, 5);
  src_monotonic = false; /* --source-clock unknown */
  setup_sup(false, 3, 1.0, 0.0, 0);
  src_monotonic = true;
  t = run_to(-1, t); /* the start request only */
  for (int i = 0; i < 2; ++i) {
    b = latched(i, t += TAU_NS);
    if (i == 1) b->deadline_ns = 0;
    assert_int_equal(ctl_sup_on_input(&sup, b, t, &out), CTL_SUP_COMMAND);
    assert_int_equal(out.deadline_ns, t + DELTA_NS);
  }
  assert_int_equal(sup.clock_implausible, 0);
}

/* A start request handed over mid-run (the I/O thread hands one over only between runs, or after
 * a silence: a restarted plant) starts the law again: u(0), period 0 expected. */
static void test_start_mid_run(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  int64_t t = run_to(12, 0);
  assert_true(ctl_sup_on_timeout(&sup, 0, &out));
  t = run_to(3, t + 5 * TAU_NS); /* checks u(0) and the steps after it against the law */
  check_counts(19, 1, 0, 0);
  assert_int_equal(sup.timed_out, 0);
  assert_int_equal(sup.misses_in_row, 0);
}

/* The backlog: of what was queued, the last start request and the newest period after it; an
 * older period, or one before a start request, is dropped and counted (a period queued twice
 * once). */
static void test_backlog(void **state) {
  (void)state;
  setup_sup(false, 3, 1.0, 0.0, 0);
  static ctl_sup_queue_t q;
  ctl_sup_queue_clear(&q);
  for (int k = 3; k <= 5; ++k) ctl_sup_queue_add(&sup, &q, batch(k, 100 * k, k, 0, CTL_SEQ_NEXT));
  assert_true(q.have);
  assert_false(q.start);
  assert_int_equal(q.data.period, 5);
  assert_int_equal(q.data.arrival_ns, 500);
  ASSERT_SAME(q.data.y[1], batch(5, 0, 0, 0, 0)->y[1]);
  assert_int_equal(sup.backlog, 2);
  ctl_sup_queue_add(&sup, &q, batch(5, 600, 5, 0, CTL_SEQ_REPEAT));
  assert_int_equal(sup.backlog, 2);
  ctl_sup_queue_add(&sup, &q, start_request(700, false));
  assert_true(q.start);
  assert_false(q.have);
  assert_int_equal(sup.backlog, 3);
  ctl_sup_queue_add(&sup, &q, start_request(800, true));
  ctl_sup_queue_add(&sup, &q, batch(0, 900, -1, 0, CTL_SEQ_NEXT));
  assert_true(q.start && q.have);
  assert_int_equal(q.req.arrival_ns, 800);
  assert_true(q.req.warmup);
  assert_int_equal(q.data.period, 0);
  assert_int_equal(sup.backlog, 3);
  /* the count goes out with the next command */
  assert_int_equal(ctl_sup_on_input(&sup, &q.req, 1000, &out), CTL_SUP_START);
  assert_int_equal(out.backlog_dropped, 3);
  ctl_sup_queue_clear(&q);
  assert_false(q.start || q.have);
}

/* Realtime: the deadline follows the data (start lead, then each period's arrival + the realtime
 * timeout); each passed deadline answers the awaited period with the safe output, one per tau,
 * numbered expect + 1, expect + 2, ... with the lateness as the wake-up latency; FAULT after
 * --fault-after; a timeout two periods or more late skips the deadlines passed (missed, skipped)
 * and numbers its safe output for the period now due; data again restarts the law. */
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
    assert_true(ctl_sup_on_timeout(&sup, deadline + late, &out));
    check_safe_out(10 + i, i >= 3 ? FAULT : 0, i >= 3 ? ST_FAULT : ST_RUNNING, (int32_t)late);
    check_counts(++periods, ++missed, i >= 3 ? 1 : 0, 0);
    assert_int_equal(sup.deadline_ns, deadline + TAU_NS);
    assert_int_equal(sup.gap, i);
  }
  /* a stall: 5.5 tau late, 4 deadlines skipped, the safe output for the period now due */
  const int64_t deadline = sup.deadline_ns;
  assert_true(ctl_sup_on_timeout(&sup, deadline + 5 * TAU_NS + TAU_NS / 2, &out));
  check_safe_out(10 + 3 + 4 + 1, FAULT, ST_FAULT, 5 * TAU_NS + TAU_NS / 2);
  missed += 5;
  check_counts(++periods, missed, 1, 0);
  assert_int_equal(sup.skipped, 4);
  assert_int_equal(sup.gap, 8);
  assert_int_equal(sup.timed_out, 8);
  assert_int_equal(sup.deadline_ns, deadline + 5 * TAU_NS);
  /* just under 2 tau late: no skip */
  const int64_t d2 = sup.deadline_ns;
  assert_true(ctl_sup_on_timeout(&sup, d2 + 2 * TAU_NS - 1, &out));
  check_safe_out(19, FAULT, ST_FAULT, 2 * TAU_NS - 1);
  assert_int_equal(sup.skipped, 4);
  assert_int_equal(sup.deadline_ns, d2 + TAU_NS);
  check_counts(++periods, ++missed, 1, 0);
  /* the source is back (a new count after the silence, as ctl_seq decides) */
  const int64_t back = d2 + 3 * TAU_NS;
  const ctl_in_t *b = batch(19, back, -1, 0.0, CTL_SEQ_RESTART);
  const double uh = 0.0;
  mrof_status_t st;
  assert_int_equal(ctl_sup_on_input(&sup, b, back + 500, &out), CTL_SUP_COMMAND);
  mrof_law_restart_from(&ref, b->y, 2, &uh, 1, &st);
  check_law_out(&st, 20, 19, false);
  check_counts(++periods, missed, 1, 0);
  assert_int_equal(sup.gap, 0);
  assert_int_equal(sup.deadline_ns, back + after);
  /* a stale period does not move the deadline */
  assert_int_equal(ctl_sup_on_input(&sup, batch(3, back + 900, 3, 0, CTL_SEQ_BEHIND), back + 900, &out),
                   CTL_SUP_STALE);
  assert_int_equal(sup.deadline_ns, back + after);
}

/* The last word: SHUTDOWN, the safe output flagged SAFE and SHUTDOWN for the period after the one
 * expected (also from FAULT: no FAULT flag, the state is SHUTDOWN). */
static void test_shutdown(void **state) {
  (void)state;
  setup_sup(false, 3, 2.0, -0.75, 0);
  run_to(6, 0);
  ctl_sup_shutdown(&sup, &out);
  check_safe_out(8, SHUTDOWN, ST_SHUTDOWN, 0);
  assert_int_equal(sup.state, ST_SHUTDOWN);
  setup_sup(false, 1, 1.0, 0.0, 0);
  run_to(2, 0);
  assert_true(ctl_sup_on_timeout(&sup, 0, &out));
  assert_int_equal(sup.state, ST_FAULT);
  ctl_sup_shutdown(&sup, &out);
  check_safe_out(4, SHUTDOWN, ST_SHUTDOWN, 0);
  setup_sup(false, 3, 1.0, 0.0, 0); /* before any data: for period 1 */
  ctl_sup_shutdown(&sup, &out);
  check_safe_out(1, SHUTDOWN, ST_SHUTDOWN, 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_init_refusals),
      cmocka_unit_test(test_waiting_publishes_nothing),
      cmocka_unit_test(test_start_request),
      cmocka_unit_test(test_data_in_sequence),
      cmocka_unit_test(test_repeated_period),
      cmocka_unit_test(test_stale_period),
      cmocka_unit_test(test_gap_and_new_count),
      cmocka_unit_test(test_timeout_missed_once),
      cmocka_unit_test(test_fault_and_recovery),
      cmocka_unit_test(test_rejected_period),
      cmocka_unit_test(test_echo_mismatch),
      cmocka_unit_test(test_deadline),
      cmocka_unit_test(test_start_mid_run),
      cmocka_unit_test(test_backlog),
      cmocka_unit_test(test_realtime),
      cmocka_unit_test(test_shutdown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
