#include "ctl_supervisor.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ctl_seq.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_controller_status_t.h"

#define WAITING SMARTBEAM_CONTROLLER_STATUS_T_STATE_WAITING
#define RUNNING SMARTBEAM_CONTROLLER_STATUS_T_STATE_RUNNING
#define FAULT SMARTBEAM_CONTROLLER_STATUS_T_STATE_FAULT
#define SHUTDOWN SMARTBEAM_CONTROLLER_STATUS_T_STATE_SHUTDOWN

static int32_t clamp32(int64_t v) { return (int32_t)(v > INT32_MAX ? INT32_MAX : v < INT32_MIN ? INT32_MIN : v); }
static int64_t clock_read(const ctl_sup_t *sup) { return sup->opt.clock_ns ? sup->opt.clock_ns() : 0; }

int ctl_sup_init(ctl_sup_t *sup, const mrof_gains_t *g, const mrof_law_options_t *law_opt, const ctl_sup_opts_t *opt,
                 char *err, size_t errlen) {
  char why[96] = "";
  if (!sup || !g || !opt) snprintf(why, sizeof why, "ctl_sup_init: NULL argument");
  else if (opt->fault_after < 1) snprintf(why, sizeof why, "fault_after = %d: must be >= 1", opt->fault_after);
  else if (!(isfinite(opt->out_gain) && opt->out_gain != 0))
    snprintf(why, sizeof why, "out_gain = %g: must be finite and not 0", opt->out_gain);
  else if (opt->rt_timeout_ns < 0)
    snprintf(why, sizeof why, "rt_timeout_ns = %lld: must be >= 0", (long long)opt->rt_timeout_ns);
  if (err && errlen > 0) snprintf(err, errlen, "%s", why);
  if (why[0]) return -1;
  memset(sup, 0, sizeof *sup);
  if (mrof_law_init(&sup->law, g, law_opt, err, errlen) != 0) return -1;
  mrof_law_options_t lo;
  if (law_opt) lo = *law_opt;
  else mrof_law_options_default(&lo);
  sup->opt = *opt;
  sup->m = g->m;
  sup->delta_ns = (int64_t)llround(g->delta_s * 1e9);
  sup->tau_ns = (int64_t)llround(g->tau_s * 1e9);
  sup->rt_after_ns = opt->rt_timeout_ns > 0 ? opt->rt_timeout_ns : sup->tau_ns + sup->tau_ns / 2;
  for (int i = 0; i < g->m; ++i) {
    sup->safe_u[i] = lo.safe_u_v[i];
    sup->band[i] = g->delta_zeta[i] + g->delta_o[i];
  }
  sup->latch = g->latch_periods;
  sup->state = WAITING;
  for (int i = 0; i < CTL_SUP_SENT_RING; ++i) sup->sent[i].period = INT64_MIN;
  return 0;
}

/* The counters every output reports, as they are now. */
static void fill_counts(const ctl_sup_t *sup, ctl_out_t *o) {
  o->periods = sup->periods;
  o->rejected = (int64_t)sup->law.rejected_count;
  o->missed = sup->missed;
  o->saturated = (int64_t)sup->law.saturated_count;
  o->faults = sup->faults;
  o->echo_mismatch = sup->echo_mismatch;
  o->stale = sup->stale;
  o->backlog_dropped = sup->backlog;
}

static void fill_out(const ctl_sup_t *sup, ctl_out_t *o, const mrof_status_t *st, int64_t period, int64_t answers,
                     int32_t extra_flags, int32_t latency, int32_t compute) {
  const int m = sup->m;
  o->period = period;
  o->answers = answers;
  o->state = sup->state;
  o->m = (int16_t)m;
  int32_t f = extra_flags;
  if (st) {
    if (st->flags & MROF_ST_SATURATED) f |= SMARTBEAM_ACTUATOR_CMD_T_FLAG_SATURATED;
    if (st->flags & MROF_ST_REACHING) f |= SMARTBEAM_ACTUATOR_CMD_T_FLAG_REACHING;
    if (st->flags & MROF_ST_REJECTED) f |= SMARTBEAM_ACTUATOR_CMD_T_FLAG_REJECTED | SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE;
  }
  if (sup->state == FAULT) f |= SMARTBEAM_ACTUATOR_CMD_T_FLAG_FAULT;
  o->flags = f;
  for (int i = 0; i < m; ++i) {
    const bool law = st && !(f & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE);
    o->u[i] = law ? st->u[i] : sup->safe_u[i];
    o->demanded[i] = st ? st->u_demand[i] : sup->safe_u[i];
    o->S[i] = st ? st->S[i] : 0;
    o->Sd[i] = st ? st->Sd_next[i] : 0;
    o->band[i] = sup->band[i];
    o->n_star[i] = st ? st->n_star[i] : 0;
    o->out_volts[i] = sup->opt.out_gain * o->u[i];
  }
  fill_counts(sup, o);
  o->wake_latency_ns = latency;
  o->compute_ns = compute;
  o->deadline_ns = 0;
  o->slack_ns = 0;
  o->arrival_ns = 0;
}

/* A command produced: what its echo must say, what a step latched one period later predicts with,
 * and (one answering data) the answer to a repeat of its data's period. */
static void record(ctl_sup_t *sup, const ctl_out_t *o) {
  struct ctl_sup_sent *e = &sup->sent[(uint64_t)o->period & (CTL_SUP_SENT_RING - 1)];
  e->period = o->period;
  e->count = sup->count;
  memcpy(e->v, o->out_volts, sizeof e->v);
  memcpy(e->u, o->u, sizeof e->u);
  if (o->answers < 0) return;
  sup->last[1] = sup->last[0];
  sup->last[0] = *o;
  if (sup->have_last < 2) sup->have_last++;
}

/* The command produced for data period j, when j is one of the periods a repeat may ask for again:
 * the one answered last (expect - 1) and, latched one period later, the one before it (expect - 2),
 * each only if it was answered (not an answer from before a gap or a restart). */
static const ctl_out_t *answer_of(const ctl_sup_t *sup, int64_t j) {
  if (j < sup->expect - 1 - sup->latch) return NULL;
  for (int i = 0; i < sup->have_last && i <= sup->latch; ++i)
    if (sup->last[i].answers == j) return &sup->last[i];
  return NULL;
}

/* What was sent for period j of the count the data are numbered by, NULL when nothing was (a ring
 * slot holds another period, or the same number of a count before). */
static const struct ctl_sup_sent *sent_for(const ctl_sup_t *sup, int64_t j) {
  const struct ctl_sup_sent *e = &sup->sent[(uint64_t)j & (CTL_SUP_SENT_RING - 1)];
  return e->period == j && e->count == sup->count ? e : NULL;
}

/* L = 1: the voltages over period j + 1, ahead of the command computed from period j's data: the
 * command sent for it (actuator volts) or, when none was, what the plant held over j (it holds
 * when nothing comes). */
static const double *sent_ahead(const ctl_sup_t *sup, int64_t j, const double *u_held) {
  const struct ctl_sup_sent *e = sent_for(sup, j + 1);
  return e ? e->u : u_held;
}

/* A safe output without a deadline: for a period whose data never came (it is due at a period
 * boundary already passed or about to pass; the plant holds what it had) or the last word. */
static void safe_output(ctl_sup_t *sup, ctl_out_t *o, int64_t period, int32_t extra_flags, int32_t latency) {
  fill_out(sup, o, NULL, period, -1, SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE | extra_flags, latency, 0);
  record(sup, o);
}

/* The echo of period j (held over it) against the command sent for period j, if any. Compared
 * in command-channel units, as sent and as echoed. */
static void check_echo(ctl_sup_t *sup, const ctl_in_t *in) {
  const struct ctl_sup_sent *e = sent_for(sup, in->period);
  if (!e) return; /* nothing sent for it (start, restart, a long gap, a lower count) */
  bool same = in->applied_period == in->period;
  for (int i = 0; i < sup->m; ++i) same = same && in->applied[i] == e->v[i];
  if (!same) sup->echo_mismatch++;
}

/* The CLOCK_MONOTONIC time by which the command answering `in` is due: the source's (k+1) tau
 * when its clock is this host's CLOCK_MONOTONIC (source_monotonic) and plausible (within 1 s of
 * the arrival: a source on a simulated or foreign clock is not), else the estimate arrival +
 * Delta (the slack the contract leaves after the last sample). */
static int64_t deadline_of(ctl_sup_t *sup, const ctl_in_t *in) {
  const int64_t lead = sup->latch * sup->tau_ns; /* L = 1: latched one period later */
  if (sup->opt.source_monotonic) {
    const int64_t d = (int64_t)((uint64_t)in->deadline_ns - (uint64_t)in->arrival_ns);
    if (in->deadline_ns != 0 && d > -1000000000 && d < 1000000000) return in->deadline_ns + lead;
    sup->clock_implausible++;
  }
  return in->arrival_ns + sup->delta_ns + lead;
}

static void note_missing(ctl_sup_t *sup) {
  sup->missed = ctl_sat_add(sup->missed, 1);
  if (++sup->misses_in_row >= sup->opt.fault_after && sup->state != FAULT) {
    sup->state = FAULT;
    sup->faults++;
  }
}

ctl_sup_verdict_t ctl_sup_on_input(ctl_sup_t *sup, const ctl_in_t *in, int64_t now_ns, ctl_out_t *o) {
  mrof_status_t st;
  const int64_t t0 = clock_read(sup);
  const int32_t latency = clamp32(now_ns - in->arrival_ns);
  sup->have_pending = false;
  if (in->period == -1) { /* start request (taken by the I/O thread only between runs): u(0), beam at rest */
    mrof_law_start(&sup->law, NULL, 0, &st);
    sup->count++; /* a new run: what was sent before is for none of its periods */
    sup->state = RUNNING;
    sup->misses_in_row = 0;
    sup->timed_out = 0;
    sup->expect = 0;
    sup->periods++;
    sup->have_last = 0;
    const int64_t t1 = clock_read(sup);
    fill_out(sup, o, &st, 0, -1, 0, latency, (int32_t)(t1 - t0));
    o->deadline_ns = in->arrival_ns + sup->delta_ns; /* no samples, no source time: the estimate */
    record(sup, o);
    if (sup->latch) { /* u(1), latched at the source's period 1: predicted from x0 and u(0); its own
                         computation's time */
      mrof_law_start_next(&sup->law, &st);
      fill_out(sup, &sup->pending, &st, 1, -1, 0, latency, (int32_t)(clock_read(sup) - t1));
      sup->pending.deadline_ns = in->arrival_ns + sup->delta_ns + sup->tau_ns;
      record(sup, &sup->pending);
      sup->have_pending = true;
    }
    /* a realtime plant's warm-up request: its beam may be moving at period 0, so the first data
       starts the law afresh from the state it reconstructs (a reaching phase when needed) */
    if (in->warmup) sup->state = WAITING;
    /* realtime: no period is awaited before the data, the deadline moves past the start lead */
    if (sup->opt.realtime) sup->deadline_ns = in->arrival_ns + CTL_SUP_START_LEAD_NS;
    return CTL_SUP_START;
  }
  const bool restart = in->seq == CTL_SEQ_RESTART; /* a new count (ctl_seq.h) */
  const ctl_out_t *prev = !restart && sup->state == RUNNING && in->period < sup->expect ? answer_of(sup, in->period) : NULL;
  if (prev) {
    if (sup->opt.realtime) return CTL_SUP_DUPLICATE; /* the source latches on its own clock: nothing new */
    *o = *prev; /* the same period asked again: same answer, with the counters of now (its status
                   follows the ones published since) */
    fill_counts(sup, o);
    o->deadline_ns = deadline_of(sup, in);
    o->arrival_ns = in->arrival_ns;
    return CTL_SUP_REPEAT;
  }
  /* Stale (reordered or repeated): already answered. A new count (a restarted plant or DAQ, a jump
   * confirmed by the next message, any index after a silence: the I/O thread decides) starts
   * afresh. */
  if (in->period < sup->expect - 1 && !restart) {
    sup->stale++;
    return CTL_SUP_STALE;
  }
  /* a lower new count (a restarted source) numbers its periods as the old count did: nothing sent
     for the old count's periods is for the new count's */
  if (restart && in->period < sup->expect) sup->count++;
  check_echo(sup, in);
  /* u(k-1) is what the plant says it held over the samples' period (the echo; checked for count
   * and finiteness by the decoder), in actuator volts */
  const int m = sup->m;
  double u_held[MROF_MAX_M];
  for (int i = 0; i < m; ++i) u_held[i] = in->applied[i] / sup->opt.out_gain;
  int rc;
  const bool fresh = sup->state != RUNNING || in->period != sup->expect || restart;
  /* L = 1: what period period + 1 holds, ahead of this command (not used with L = 0) */
  const double *u_ahead = sent_ahead(sup, in->period, u_held);
  if (fresh) {
    /* periods lost in between, less those a timeout already counted (a new count has none) */
    if (sup->state == RUNNING && !restart && in->period - sup->expect > sup->timed_out)
      sup->missed = ctl_sat_add(sup->missed, in->period - sup->expect - sup->timed_out);
    /* from the state reconstructed from y and what the plant held: x = Ly y + Lu u_held (L = 1:
       predicted over period + 1 with u_ahead) */
    rc = mrof_law_restart_ahead(&sup->law, in->y, (size_t)in->nvalues, u_held, u_ahead, (size_t)m, &st);
  } else {
    rc = mrof_law_step_ahead(&sup->law, in->y, (size_t)in->nvalues, u_held, u_ahead, (size_t)in->nactuators, &st);
  }
  const int32_t compute = (int32_t)(clock_read(sup) - t0);
  sup->periods++;
  sup->expect = in->period + 1;
  sup->timed_out = 0;
  if (rc == 0) {
    sup->misses_in_row = 0;
    sup->state = RUNNING;
  } else {
    note_missing(sup);
  }
  fill_out(sup, o, &st, in->period + 1 + sup->latch, in->period, 0, latency, compute);
  o->deadline_ns = deadline_of(sup, in);
  o->arrival_ns = in->arrival_ns;
  record(sup, o);
  if (sup->opt.realtime) { /* the next period is expected one tau after this one's data */
    sup->gap = 0;
    sup->deadline_ns = in->arrival_ns + sup->rt_after_ns;
  }
  return CTL_SUP_COMMAND;
}

bool ctl_sup_on_timeout(ctl_sup_t *sup, int64_t now_ns, ctl_out_t *o) {
  if (!sup->opt.realtime) { /* the safe output for the period awaited */
    if (sup->state == WAITING) return false;
    note_missing(sup);
    sup->timed_out++;
    safe_output(sup, o, sup->expect + 1 + sup->latch, 0, 0);
    return true;
  }
  /* a stall of two periods or more (beamctl stopped, a long preemption): the deadlines already
     past are skipped rather than run back to back (as cyclictest does); the periods they stood
     for are missed, and the safe output is numbered for the period now due, not for one the
     source has left behind */
  const int64_t tau = sup->tau_ns, late = now_ns - sup->deadline_ns;
  const int64_t skip = late >= 2 * tau ? late / tau - 1 : 0;
  bool produced = false;
  if (sup->state != WAITING) {
    note_missing(sup); /* the awaited period's data did not arrive in time */
    sup->missed = ctl_sat_add(sup->missed, skip);
    sup->timed_out = ctl_sat_add(sup->timed_out, 1 + skip);
    sup->periods++;
    sup->gap = ctl_sat_add(sup->gap, skip);
    safe_output(sup, o, sup->expect + sup->latch + ++sup->gap, 0, clamp32(late));
    produced = true;
  }
  sup->deadline_ns += (1 + skip) * tau;
  sup->skipped += skip;
  return produced;
}

void ctl_sup_rt_begin(ctl_sup_t *sup, int64_t now_ns) { sup->deadline_ns = now_ns + sup->tau_ns; }

void ctl_sup_shutdown(ctl_sup_t *sup, ctl_out_t *o) {
  sup->state = SHUTDOWN;
  safe_output(sup, o, sup->expect + 1 + sup->latch, SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN, 0);
}

bool ctl_sup_pending(ctl_sup_t *sup, ctl_out_t *o) {
  if (!sup->have_pending) return false;
  *o = sup->pending;
  sup->have_pending = false;
  return true;
}

/* in becomes the period before the newest (what was kept there, another period, is superseded: counted). */
static void queue_prev(ctl_sup_t *sup, ctl_sup_queue_t *q, const ctl_in_t *in) {
  if (q->have_prev && q->prev.period != in->period) sup->backlog = ctl_sat_add(sup->backlog, 1);
  ctl_in_copy(&q->prev, in);
  q->have_prev = true;
}

void ctl_sup_queue_add(ctl_sup_t *sup, ctl_sup_queue_t *q, const ctl_in_t *in) {
  if (in->period == -1) {
    if (q->have) sup->backlog = ctl_sat_add(sup->backlog, 1);
    if (q->have_prev) sup->backlog = ctl_sat_add(sup->backlog, 1);
    ctl_in_copy(&q->req, in);
    q->start = true;
    q->have = q->have_prev = false;
  } else if (in->seq == CTL_SEQ_BEHIND) { /* a repeat of the period before the newest */
    queue_prev(sup, q, in);
  } else {
    if (q->have && q->data.period != in->period) {
      /* lockstep, latched one period later: the period before is answered too */
      if (sup->latch && !sup->opt.realtime && in->period == q->data.period + 1 && in->seq != CTL_SEQ_RESTART) {
        queue_prev(sup, q, &q->data);
      } else { /* superseded, and what was before it */
        sup->backlog = ctl_sat_add(sup->backlog, 1 + q->have_prev);
        q->have_prev = false;
      }
    }
    ctl_in_copy(&q->data, in);
    q->have = true;
  }
}
