#define _GNU_SOURCE
#include "ctl_io.h"
#include "ctl_decode.h"
#include "ctl_seq.h"

#include <math.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <time.h>
#include <unistd.h>

#include "sb_rt.h"
#include "sb_transport.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_controller_status_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"
#include "sb_io.h"
#include "sb_ring.h"
#include "sb_wire.h"

#define IN_CAP 64
#define OUT_CAP 256

struct ctl_io {
  sb_tp_io_t base;               /* the thread, the rings, the transports and their health (sb_io.h) */
  ctl_io_config_t cfg;
  char url[256], sensor_ch[64], cmd_ch[64], status_ch[64];
  sb_tp_t *tp;                /* this thread's transport instance (base.tp[0]; NULL when detached) */
  ctl_in_t in_slots[IN_CAP];
  ctl_out_t out_slots[OUT_CAP];
  ctl_out_t pending;          /* control thread: the newest output, kept while the ring is full */
  bool has_pending;
  ctl_in_t assembling;        /* per-sample: the period being filled */
  uint64_t have_mask;         /* per-sample: samples of `assembling` received (N <= 64) */
  int have_count;
  int64_t next_period;        /* per-sample: lowest period still open */
  bool echo_differs;          /* per-sample: a sample of `assembling` carried another echo */
  bool conflict;              /* per-sample: a sample of `assembling` came twice, differing */
  bool restarting;            /* per-sample: `assembling` begins a new count */
  ctl_seq_t seq;              /* the index sequence (of the one thread that receives input) */
  ctl_age_t age;              /* realtime: the age of each period's data */
  ctl_in_t stash;             /* the newest complete period of what the transport had queued */
  bool stashed;
  ctl_in_t stash_prev;        /* lockstep, latched one period later: the period before it, queued with it */
  bool stashed_prev;
  _Atomic int64_t rejected_msgs, dropped_samples, duplicate_samples, stale_samples, input_overflow,
      output_overflow, echo_rejected, late, slack_count, stale_periods, start_ignored, backlog_dropped,
      conflict_rejected, cmd_expired, contract_rejected;
  _Atomic int source_latch;   /* the contract of the last message refused for it (once contract_rejected > 0) */
  bool contract_said;         /* this thread said so on stderr (once) */
  _Atomic int32_t slack_min;
  uint32_t slack_hist[2 * CTL_SLACK_RANGE_US + 1]; /* 1 us bins from -RANGE: written by the one
                                                      publisher of commands, read after it stopped */
  uint8_t enc[65536];         /* encode buffer for publishing (this thread only) */
  sb_tp_t *rt_tp;             /* the direct path (shm:// + batches: the control thread reads and publishes
                                 itself): its own transport instance (base.tp[1]); NULL otherwise */
  sb_tp_t *pub_tp;            /* a publish-only instance of the control thread (udpm://, or
                                 shm:// with per-sample input): its commands go out directly
                                 (base.tp[2]) */
  sb_tp_t *cmd_tp;            /* rt_tp, pub_tp or NULL (commands through this thread) */
  ctl_in_t rt_in;             /* its decode buffer */
  uint8_t rt_enc[4096];       /* its encode buffer */
  int64_t tau_ns;             /* N Delta */
  _Atomic int64_t next_expected_ns; /* the last input's arrival + tau (0: none yet) */
  uint64_t source;            /* this process's id in every command (the plant takes one source) */
  int64_t last_wake_ns;       /* control thread: when it last woke this thread for its outputs */
  int64_t active_until_ns;    /* this thread: it published lately; its waits are STATUS_BATCH_NS */
};

/* Telemetry in batches: where the command goes out from the control thread, the I/O thread is
 * woken for the statuses at most once per STATUS_BATCH_NS (or when a quarter of the ring is
 * queued), and while it has something to publish it looks again every STATUS_BATCH_NS: a status
 * is published at most about 2 STATUS_BATCH_NS after its command, and a period costs no wake-up
 * of a third thread (nor the doorbell its publish rings). */
#define STATUS_BATCH_NS 1000000 /* 1 ms */
#define STATUS_BATCH_COUNT 16

/* A random id, never 0, drawn once per process: the plant locks its command channel onto the
 * first source it hears. Uniqueness, not secrecy: without the kernel's entropy (getrandom
 * failing), the time and the process id. */
static uint64_t draw_source(void) {
  uint64_t id = 0;
  if (getrandom(&id, sizeof id, GRND_NONBLOCK) != (ssize_t)sizeof id) {
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    id = ((uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec) * 0x9e3779b97f4a7c15u ^ (uint64_t)getpid();
  }
  return id ? id : 1;
}

/* The next wait of a receiving thread, at most `limit` ns, near the next period's data (one tau
 * after the last arrival): sb_rt_wait_step. */
static int64_t wait_step(const ctl_io_t *io, int64_t now, int64_t limit) {
  return sb_rt_wait_step(now, atomic_load_explicit(&io->next_expected_ns, memory_order_relaxed), io->tau_ns, limit);
}

static void expect_next(ctl_io_t *io, int64_t arrival_ns) {
  atomic_store_explicit(&io->next_expected_ns, arrival_ns + io->tau_ns, memory_order_relaxed);
}

/* Adds n >= 0 to a counter written by one thread only (the one receiving input), saturating. */
static void count(_Atomic int64_t *c, int64_t n) {
  atomic_store_explicit(c, ctl_sat_add(atomic_load_explicit(c, memory_order_relaxed), n), memory_order_relaxed);
}

/* The echo of what was held: m finite values (0 allowed where allow_none), applied_period >= -1. */
static bool echo_ok(int64_t applied_period, int nact, const double *v, int m, bool allow_none) {
  if (applied_period < -1) return false;
  if (nact != m && !(allow_none && nact == 0)) return false;
  for (int i = 0; i < nact; ++i)
    if (!isfinite(v[i])) return false;
  return true;
}

/* Decodes a sensor_batch_t straight into a ctl_in_t, allocating nothing (sb_wire), and checks it.
 * Returns 0 for a valid batch or start request of the expected shape, -1 otherwise. */
int ctl_decode_batch(const void *buf, int len, int N, int p, int m, double in_scale, ctl_in_t *in) {
  sb_wire_batch_t h;
  if (len < 0 || sb_wire_decode_batch(buf, (size_t)len, &h, in->y, MROF_MAX_NP, in->applied, MROF_MAX_M) != 0)
    return -1;
  if (h.schema != SMARTBEAM_SENSOR_BATCH_T_SCHEMA) return -1;
  const bool start = h.period == -1 && h.nsamples == 0 && h.nvalues == 0;
  if (!start && !(h.period >= 0 && h.period <= CTL_MAX_INDEX && h.nsamples == N && h.nchannels == p &&
                  h.nvalues == N * p))
    return -1;
  if (!echo_ok(h.applied_period, h.nactuators, in->applied, m, start)) return -1;
  if (h.latch_periods < 0 || h.latch_periods > MROF_MAX_LATCH) return -1;
  for (int i = 0; i < h.nvalues; ++i) in->y[i] *= in_scale;
  in->latch_periods = h.latch_periods;
  in->period = h.period;
  in->nvalues = h.nvalues;
  in->applied_period = h.applied_period;
  in->applied_flags = h.applied_flags;
  in->nactuators = h.nactuators;
  /* (k+1) tau on the source's clock; wraps harmlessly on nonsense (only compared, never slept on) */
  in->deadline_ns = start ? 0 : (int64_t)((uint64_t)h.t0_ns + (uint64_t)N * (uint64_t)(int64_t)h.dt_ns);
  in->warmup = start && h.t0_ns > 0;
  return 0;
}

static void deliver(ctl_io_t *io, const ctl_in_t *in) {
  void *slot = sb_tp_io_inbox_claim(&io->base);
  if (!slot) {
    atomic_fetch_add(&io->input_overflow, 1);
    return;
  }
  ctl_in_copy(slot, in);
  sb_tp_io_inbox_commit(&io->base);
}

/* Lockstep, latched one period later: the answer to the period before the newest is for the period
 * after the newest's, the one the source latches next (a lockstep source publishes k right after
 * k - 1 when it holds the command for k already): that period is kept with the newest. */
static bool keeps_prev(const ctl_io_t *io) { return io->cfg.latch_periods > 0 && !io->cfg.realtime; }

/* Drops what the stash holds, counted (a newer period that does not continue it, a start request). */
static void drop_stash(ctl_io_t *io) {
  if (io->stashed) count(&io->backlog_dropped, 1);
  if (io->stashed_prev) count(&io->backlog_dropped, 1);
  io->stashed = io->stashed_prev = false;
}

/* A complete period: kept until the transport has nothing more queued (flush), so that only the
 * newest of a backlog is handed over (keeps_prev: and the one before it); what it supersedes is
 * counted. */
static void stash(ctl_io_t *io, const ctl_in_t *in) {
  if (io->stashed && io->stash.period != in->period) {
    if (keeps_prev(io) && in->period == io->stash.period + 1 && in->seq != CTL_SEQ_RESTART) {
      if (io->stashed_prev) count(&io->backlog_dropped, 1);
      ctl_in_copy(&io->stash_prev, &io->stash);
      io->stashed_prev = true;
    } else {
      drop_stash(io);
    }
  }
  ctl_in_copy(&io->stash, in);
  io->stashed = true;
}

/* After each read of the transport: hands the stashed period over, unless (realtime) its data is
 * older than 2 tau by its arrival. */
static void flush(ctl_io_t *io) {
  if (io->stashed_prev) { /* lockstep only: no age */
    io->stashed_prev = false;
    deliver(io, &io->stash_prev);
  }
  if (!io->stashed) return;
  io->stashed = false;
  if (io->cfg.realtime && ctl_age_old(&io->age, io->stash.period, io->stash.arrival_ns)) {
    count(&io->backlog_dropped, 1);
    return;
  }
  deliver(io, &io->stash);
}

/* A decoded batch or start request (arrival_ns set): what the loop gets of it. */
static void offer_batch(ctl_io_t *io, ctl_in_t *in) {
  const int64_t now = in->arrival_ns;
  if (in->period == -1) { /* a start request: only when no run is in progress */
    if (!ctl_seq_idle(&io->seq, now, io->cfg.start_silence_ns)) {
      count(&io->start_ignored, 1);
      return;
    }
    ctl_seq_reset(&io->seq);
    ctl_age_reset(&io->age);
    drop_stash(io); /* data of the run before it */
    in->seq = CTL_SEQ_RESTART;
    deliver(io, in);
    return;
  }
  const int64_t was_next = io->seq.next;
  const ctl_seq_verdict_t v = ctl_seq_check(&io->seq, in->period, now);
  if (v == CTL_SEQ_HELD) {
    count(&io->stale_periods, 1);
    return;
  }
  if (v == CTL_SEQ_BEHIND) {
    /* latched one period later, the period before the newest again: a plant that lacks the command
       for the period after the newest's data asks for it (beamsim re-publishes both). It asks for
       an answer already computed and supersedes nothing: handed over at once, beside the stash (the
       supervisor answers it from what it sent, or counts it stale) */
    in->seq = (int8_t)v;
    deliver(io, in);
    return;
  }
  /* a lower count has another time base; a jump ahead keeps it (the periods between were lost:
     data behind a gap in a backlog is as old as the backlog) */
  if (v == CTL_SEQ_RESTART && in->period < was_next) ctl_age_reset(&io->age);
  in->seq = (int8_t)v;
  expect_next(io, now);
  stash(io, in);
}

/* A message of a source that latches by another timing contract than the table's (SPEC.md 8.1):
 * its commands would be applied a period early or late, which the verification never covered.
 * Refused, counted; the I/O thread says so once. */
static bool other_contract(ctl_io_t *io, int latch) {
  if (latch == io->cfg.latch_periods) return false;
  /* the contract first: the count releases it to the I/O thread, which reads it once it sees the
     count (on the direct path this runs in the control thread) */
  atomic_store_explicit(&io->source_latch, latch, memory_order_relaxed);
  atomic_fetch_add(&io->rejected_msgs, 1);
  atomic_fetch_add_explicit(&io->contract_rejected, 1, memory_order_release);
  return true;
}

static void on_batch(const char *channel, const void *data, size_t len, void *user) {
  (void)channel;
  ctl_io_t *io = user;
  ctl_in_t in; /* the stash keeps what is handed over */
  if (ctl_decode_batch(data, (int)len, io->cfg.N, io->cfg.p, io->cfg.m, io->cfg.in_scale, &in) != 0) {
    atomic_fetch_add(&io->rejected_msgs, 1);
    return;
  }
  if (other_contract(io, in.latch_periods)) return;
  in.arrival_ns = sb_rt_now_ns();
  offer_batch(io, &in);
}

/* Direct path: runs in the control thread, inside its sb_tp_handle; no semaphore needed. */
static void on_batch_direct(const char *channel, const void *data, size_t len, void *user) {
  (void)channel;
  ctl_io_t *io = user;
  if (ctl_decode_batch(data, (int)len, io->cfg.N, io->cfg.p, io->cfg.m, io->cfg.in_scale, &io->rt_in) != 0) {
    atomic_fetch_add(&io->rejected_msgs, 1);
    return;
  }
  if (other_contract(io, io->rt_in.latch_periods)) return;
  io->rt_in.arrival_ns = sb_rt_now_ns();
  offer_batch(io, &io->rt_in);
}

int ctl_decode_sample(const void *buf, int len, int p, int m, ctl_sample_t *msg) {
  if (len < 0 || sb_wire_decode_sample(buf, (size_t)len, &msg->h, msg->volts, MROF_MAX_P, msg->applied_volts,
                                       MROF_MAX_M) != 0)
    return -1;
  const sb_wire_sample_t *h = &msg->h;
  if (h->schema != SMARTBEAM_SENSOR_SAMPLE_T_SCHEMA || h->nchannels != p || h->sample < 0 ||
      h->sample > CTL_MAX_INDEX || !echo_ok(h->applied_period, h->nactuators, msg->applied_volts, m, false) ||
      h->latch_periods < 0 || h->latch_periods > MROF_MAX_LATCH)
    return -1;
  return 0;
}

/* Per-sample: begins assembling period `per`; the open one, if it has samples, can never complete
 * (its missing samples are counted). */
static void open_period(ctl_io_t *io, int64_t per) {
  if (io->have_count > 0) count(&io->dropped_samples, io->cfg.N - io->have_count);
  io->assembling.period = per;
  io->have_mask = 0;
  io->have_count = 0;
  io->echo_differs = false;
  io->conflict = false;
  io->next_period = per;
}

/* A second copy of sample j of the open period: the same as the first (its values, the period's
 * echo, and for the last sample the time), bit for bit? */
static bool same_sample(const ctl_io_t *io, const ctl_sample_t *msg, int j) {
  const ctl_in_t *a = &io->assembling;
  const int p = io->cfg.p;
  for (int c = 0; c < p; ++c) {
    const double y = io->cfg.in_scale * msg->volts[c];
    if (memcmp(&y, &a->y[j * p + c], sizeof y) != 0) return false;
  }
  if (j == io->cfg.N - 1 && a->deadline_ns != (int64_t)((uint64_t)msg->h.t_ns + (uint64_t)io->cfg.delta_ns))
    return false;
  return a->applied_period == msg->h.applied_period && a->applied_flags == msg->h.applied_flags &&
         memcmp(a->applied, msg->applied_volts, sizeof(double) * (size_t)msg->h.nactuators) == 0;
}

static void on_sample(const char *channel, const void *data, size_t len, void *user) {
  (void)channel;
  ctl_io_t *io = user;
  ctl_sample_t msg;
  if (ctl_decode_sample(data, (int)len, io->cfg.p, io->cfg.m, &msg) != 0) {
    atomic_fetch_add(&io->rejected_msgs, 1);
    return;
  }
  if (other_contract(io, msg.h.latch_periods)) return;
  const int N = io->cfg.N, p = io->cfg.p;
  const int64_t now = sb_rt_now_ns(), per = msg.h.sample / N;
  const int j = (int)(msg.h.sample % N);
  const int64_t was_next = io->seq.next;
  const ctl_seq_verdict_t v = ctl_seq_check(&io->seq, msg.h.sample, now);
  if (v == CTL_SEQ_HELD) { /* off the sequence, unconfirmed: not used */
    count(&io->stale_samples, 1);
    return;
  }
  if (v == CTL_SEQ_RESTART && per != io->next_period) {
    /* a new count, or a jump beyond the open period: its first complete period restarts the law
       (a jump within the open period is a lost sample: the period is incomplete, nothing more) */
    open_period(io, per);
    io->restarting = true;
    if (msg.h.sample < was_next) ctl_age_reset(&io->age); /* a lower count: another time base */
  }
  if (per < io->next_period) {
    count(per == io->next_period - 1 && io->have_count == 0 ? &io->duplicate_samples : &io->stale_samples, 1);
  } else {
    if (per > io->next_period) {
      /* a later period started (in sequence: at most a period ahead): the open one can never
         complete, and a period between without any sample was lost whole */
      const int64_t skipped = io->have_count == 0 && io->next_period > 0 ? per - io->next_period : 0;
      open_period(io, per);
      count(&io->dropped_samples, skipped > CTL_MAX_INDEX / MROF_MAX_SAMPLES ? CTL_MAX_INDEX : skipped * N);
    }
    ctl_in_t *a = &io->assembling;
    if (io->have_mask & (1ull << j)) {
      /* identical: harmless (UDP may duplicate, a source may send again); differing: which copy is
         the sample is unknown, so the period is never used */
      count(&io->duplicate_samples, 1);
      if (!same_sample(io, &msg, j)) io->conflict = true;
    } else {
      if (io->have_count == 0) {  /* the period's echo, from its first sample */
        a->applied_period = msg.h.applied_period;
        a->applied_flags = msg.h.applied_flags;
        a->nactuators = msg.h.nactuators;
        for (int i = 0; i < msg.h.nactuators; ++i) a->applied[i] = msg.applied_volts[i];
      } else if (a->applied_period != msg.h.applied_period || a->applied_flags != msg.h.applied_flags ||
                 memcmp(a->applied, msg.applied_volts, sizeof(double) * (size_t)msg.h.nactuators) != 0) {
        io->echo_differs = true;  /* nactuators is m in both (ctl_decode_sample) */
      }
      io->have_mask |= 1ull << j;
      io->have_count++;
      for (int c = 0; c < p; ++c) a->y[j * p + c] = io->cfg.in_scale * msg.volts[c];
      if (j == N - 1) a->deadline_ns = (int64_t)((uint64_t)msg.h.t_ns + (uint64_t)io->cfg.delta_ns);
      if (io->have_count == N) {
        a->nvalues = N * p;
        a->arrival_ns = now;
        expect_next(io, now);
        if (io->echo_differs) count(&io->echo_rejected, 1);  /* never used */
        else if (io->conflict) count(&io->conflict_rejected, 1);
        else {
          a->seq = io->restarting ? CTL_SEQ_RESTART : CTL_SEQ_NEXT;
          io->restarting = false;
          stash(io, a);
        }
        io->next_period = per + 1;
        io->have_mask = 0;
        io->have_count = 0;
        io->echo_differs = false;
        io->conflict = false;
        a->period = per + 1;
      }
    }
  }
}

/* Messages the transports lost before decoding, over every instance (a detached instance has
 * none). */
static int64_t lost_of(const sb_tp_stats_t *st) { return st->overruns + st->abandoned; }
static int64_t lost(ctl_io_t *io) {
  sb_tp_stats_t st;
  sb_tp_io_stats(&io->base, &st);
  return lost_of(&st);
}

/* The slack of a command just published (deadline 0: none, reported as 0). */
static int32_t note_slack(ctl_io_t *io, int64_t deadline_ns, int64_t published_ns) {
  if (deadline_ns == 0) return 0;
  int64_t s = deadline_ns - published_ns;
  if (s < INT32_MIN) s = INT32_MIN;
  if (s > INT32_MAX) s = INT32_MAX;
  if (s < 0) atomic_fetch_add(&io->late, 1);
  if (atomic_fetch_add(&io->slack_count, 1) == 0 || (int32_t)s < atomic_load(&io->slack_min))
    atomic_store(&io->slack_min, (int32_t)s);
  int64_t b = s / 1000;  /* floor to 1 us (C divides toward zero): a late command is never in bin 0 */
  if (s < 0 && s % 1000) b--;
  b += CTL_SLACK_RANGE_US;
  if (b < 0) b = 0;
  if (b > 2 * CTL_SLACK_RANGE_US) b = 2 * CTL_SLACK_RANGE_US;
  io->slack_hist[b]++;
  return (int32_t)s;
}

/* Realtime: a command published more than 2 tau after its data arrived was computed before a
 * stall (beamctl stopped or starved between the data and the publish): its period is over, and it
 * is not sent (counted with the backlog). Measured on this host's clock, whatever the source's.
 * The safe outputs and u(0) answer no data and always go out. */
static bool expired(ctl_io_t *io, const ctl_out_t *o, int64_t now) {
  if (!io->cfg.realtime || o->arrival_ns == 0 || now - o->arrival_ns <= 2 * io->tau_ns) return false;
  atomic_fetch_add(&io->cmd_expired, 1);
  return true;
}

static void publish(ctl_io_t *io, const ctl_out_t *o) {
  const int64_t utime = sb_rt_utime();
  int len;
  int32_t slack = o->slack_ns;
  if (!o->cmd_published) {
    if (expired(io, o, sb_rt_now_ns())) return;
    len = sb_wire_encode_cmd(io->enc, sizeof io->enc, (int64_t)io->source, o->period, o->answers, o->flags, o->m,
                             o->out_volts);
    if (len > 0) sb_tp_publish(io->tp, io->cmd_ch, io->enc, (size_t)len);
    slack = note_slack(io, o->deadline_ns, sb_rt_now_ns());
  }
  if (!io->status_ch[0]) return;
  sb_tp_stats_t tps; /* lost messages, and words of the segment no transport wrote */
  sb_tp_io_stats(&io->base, &tps);
  smartbeam_controller_status_t st = {
      .schema = SMARTBEAM_CONTROLLER_STATUS_T_SCHEMA, .utime = utime, .period = o->period,
      .state = o->state, .flags = o->flags, .m = o->m, .sliding = (double *)o->S, .sd = (double *)o->Sd,
      .band = (double *)o->band, .n_star = (int32_t *)o->n_star, .demanded_volts = (double *)o->demanded,
      .periods = o->periods,
      .rejected = o->rejected + atomic_load(&io->rejected_msgs) + atomic_load(&io->echo_rejected) +
                  atomic_load(&io->conflict_rejected),
      .missed = o->missed,
      .saturated = o->saturated, .faults = o->faults, .dropped_samples = atomic_load(&io->dropped_samples),
      .duplicate_samples = atomic_load(&io->duplicate_samples), .lost_messages = lost_of(&tps),
      .wake_latency_ns = o->wake_latency_ns,
      .compute_ns = o->compute_ns, .slack_ns = slack, .late = atomic_load(&io->late),
      .echo_mismatch = o->echo_mismatch, .shm_corrupt = tps.corrupt,
      .stale = o->stale + atomic_load(&io->stale_periods) + atomic_load(&io->stale_samples),
      .start_ignored = atomic_load(&io->start_ignored),
      .backlog_dropped = o->backlog_dropped + atomic_load(&io->backlog_dropped) + atomic_load(&io->cmd_expired)};
  len = smartbeam_controller_status_t_encode(io->enc, 0, sizeof io->enc, &st);
  if (len > 0) sb_tp_publish(io->tp, io->status_ch, io->enc, (size_t)len);
}

static void drain_outputs(ctl_io_t *io) {
  ctl_out_t o;
  bool any = false;
  while (sb_ring_pop(&io->base.outq, &o)) {
    publish(io, &o);
    any = true;
  }
  if (any) io->active_until_ns = sb_rt_now_ns() + 10 * STATUS_BATCH_NS;
}

/* The I/O thread's next wait: at most `limit`, and STATUS_BATCH_NS while it is publishing (the
 * outputs queued without a wake-up). */
static int64_t io_wait(const ctl_io_t *io, int64_t now, int64_t limit) {
  return now < io->active_until_ns && limit > STATUS_BATCH_NS ? STATUS_BATCH_NS : limit;
}

/* Reads the transport, hands the newest complete period over, publishes the outputs and watches
 * the transports' health (sb_tp_io_check: a lost one ends the run; this thread prints, never the loop). */
static void *io_thread(void *arg) {
  ctl_io_t *io = arg;
  while (!sb_tp_io_stopping(&io->base)) {
    /* returns on messages, sb_tp_wake or timeout: 50 ms, or short steps near the next data; then
       reads whatever else is queued (a backlog) before handing the newest period over */
    const int64_t now = sb_rt_now_ns();
    int n = sb_tp_handle_ns(io->tp, io_wait(io, now, io->rt_tp ? 50000000 : wait_step(io, now, 50000000)));
    /* sb_tp_handle_ns reads at most 64 at a time; a backlog of up to 1024 messages is read at
       once, a flood does not keep the outputs waiting longer than that */
    for (int more = 0; n >= 64 && more < 16; ++more) n = sb_tp_handle_ns(io->tp, 0);
    if (n < 0) break;
    if (!io->rt_tp) flush(io); /* on the direct path the control thread receives (and flushes) */
    drain_outputs(io);
    (void)sb_tp_io_check(&io->base, sb_rt_now_ns(), false);
    if (!io->contract_said && atomic_load_explicit(&io->contract_rejected, memory_order_acquire) > 0) {
      io->contract_said = true;
      const int theirs = atomic_load_explicit(&io->source_latch, memory_order_relaxed);
      fprintf(stderr,
              "beamctl: refusing the sensor data on %s: its source latches each command %d period(s) after the "
              "boundary that follows the samples it answers (latch_periods = %d), but the gain table was made for "
              "latch_periods = %d; regenerate the table with control.latch_periods = %d or configure the source for "
              "%d (safe outputs until then)\n",
              io->sensor_ch, theirs, theirs, io->cfg.latch_periods, theirs, io->cfg.latch_periods);
    }
  }
  drain_outputs(io);
  return NULL;
}

/* The input state of a fresh run: nothing taken, nothing assembled. */
static void init_input(ctl_io_t *io) {
  /* batches: only the next period is in sequence, the last again is a repeat, and latched one
     period later (latch_periods 1) so is the one before it; samples: the next one, and the two
     periods before it are the run's own (late or duplicated copies) */
  const int64_t behind = io->cfg.per_sample ? 2 * (int64_t)io->cfg.N : io->cfg.latch_periods;
  ctl_seq_init(&io->seq, 0, behind, io->cfg.silence_ns > 0 ? io->cfg.silence_ns : INT64_MAX);
  ctl_age_init(&io->age, io->tau_ns, 2 * io->tau_ns);
  io->stashed = io->stashed_prev = false;
  io->restarting = false;
  io->conflict = false;
}

/* What every instance starts from: the configuration, its rings and semaphore, the input state. */
static ctl_io_t *create_common(const ctl_io_config_t *cfg, char *err, size_t errlen) {
  ctl_io_t *io = calloc(1, sizeof *io);
  if (!io) {
    snprintf(err, errlen, "out of memory");
    return NULL;
  }
  io->cfg = *cfg;
  io->source = draw_source();
  sb_tp_io_copy_str(io->url, sizeof io->url, cfg->url);
  sb_tp_io_copy_str(io->sensor_ch, sizeof io->sensor_ch, cfg->sensor_channel);
  sb_tp_io_copy_str(io->cmd_ch, sizeof io->cmd_ch, cfg->cmd_channel);
  sb_tp_io_copy_str(io->status_ch, sizeof io->status_ch, cfg->status_channel);
  if (sb_tp_io_init(&io->base, "beamctl", cfg->stop_flag, io->in_slots, IN_CAP, sizeof(ctl_in_t), io->out_slots, OUT_CAP,
                 sizeof(ctl_out_t), err, errlen) != 0) {
    free(io);
    return NULL;
  }
  (void)__smartbeam_sensor_batch_t_get_hash();  /* computed once here, not in a handler */
  (void)__smartbeam_sensor_sample_t_get_hash();
  io->tau_ns = (int64_t)cfg->N * cfg->delta_ns;
  init_input(io);
  return io;
}

ctl_io_t *ctl_io_create_detached(const ctl_io_config_t *cfg, char *err, size_t errlen) {
  return create_common(cfg, err, errlen);
}

void ctl_io_feed(ctl_io_t *io, const void *data, size_t len) {
  if (io->cfg.per_sample) on_sample(io->sensor_ch, data, len, io);
  else on_batch(io->sensor_ch, data, len, io);
  flush(io);
}

ctl_io_t *ctl_io_create(const ctl_io_config_t *cfg, char *err, size_t errlen) {
  ctl_io_t *io = create_common(cfg, err, errlen);
  if (!io) return NULL;
  io->tp = sb_tp_create(io->url, err, errlen);
  if (!io->tp) goto fail;
  sb_tp_io_set_tp(&io->base, 0, io->tp);
  const bool direct = !strncmp(io->url, "shm://", 6) && !cfg->per_sample;
  if (direct) {
    io->rt_tp = sb_tp_create(io->url, err, errlen);
    if (!io->rt_tp) goto fail;
    sb_tp_io_set_tp(&io->base, 1, io->rt_tp);
    sb_tp_io_set_direct(&io->base, io->rt_tp);
    if (sb_tp_subscribe(io->rt_tp, io->sensor_ch, on_batch_direct, io) != 0) {
      snprintf(err, errlen, "subscribe to \"%s\" failed", io->sensor_ch);
      goto fail;
    }
    io->cmd_tp = io->rt_tp;
    sb_tp_set_spin_ns(io->rt_tp, cfg->spin_ns);
  } else if (!strncmp(io->url, "shm://", 6) || !strncmp(io->url, "udpm://", 7)) {
    /* a second instance publishes on the same bus (not for tcpq://, memq:// or file://, where a
       second instance is another connection, another queue or a second writer of the file) */
    io->pub_tp = sb_tp_create(io->url, err, errlen);
    if (!io->pub_tp) goto fail;
    sb_tp_io_set_tp(&io->base, 2, io->pub_tp);
    io->cmd_tp = io->pub_tp;
  }
  if (!direct && sb_tp_subscribe(io->tp, io->sensor_ch, cfg->per_sample ? on_sample : on_batch, io) != 0) {
    snprintf(err, errlen, "subscribe to \"%s\" failed", io->sensor_ch);
    goto fail;
  }
  if (sb_tp_io_start(&io->base, io_thread, io, err, errlen) != 0) goto fail;
  return io;
fail:
  sb_tp_io_fini(&io->base);
  free(io);
  return NULL;
}

void ctl_io_stop(ctl_io_t *io) {
  if (!io || !sb_tp_io_stop(&io->base)) return;
  if (io->has_pending) { /* the thread is gone: its encoder and instance are this thread's now */
    publish(io, &io->pending);
    io->has_pending = false;
  }
}

void ctl_io_destroy(ctl_io_t *io) {
  if (!io) return;
  ctl_io_stop(io);
  sb_tp_io_fini(&io->base);
  free(io);
}

/* The output kept while the ring was full goes in behind the others as soon as there is room
 * (control thread): false while it still waits. */
static bool retry_pending(ctl_io_t *io) {
  if (!io->has_pending) return true;
  if (!sb_ring_push(&io->base.outq, &io->pending)) {
    sb_tp_wake(io->tp);
    return false;
  }
  io->has_pending = false;
  io->last_wake_ns = sb_rt_now_ns();
  sb_tp_wake(io->tp);
  return true;
}

/* A wait's step while an output is kept: the I/O thread is looked at again within 1 ms. */
#define PENDING_STEP_NS 1000000

/* Before every sleep of a wait for input: the kept output is offered again, and the sleep is near
 * the next data (wait_step), at most PENDING_STEP_NS while an output is kept (sb_tp_io_wait_until
 * adds the stop flag's limit). */
static int64_t wait_hook(void *user, int64_t now, int64_t left) {
  ctl_io_t *io = user;
  (void)retry_pending(io);
  return wait_step(io, now, io->has_pending && left > PENDING_STEP_NS ? PENDING_STEP_NS : left);
}
/* After every read of the direct path's instance: the newest complete period is handed over. */
static void after_read(void *user) { flush(user); }

int ctl_io_wait_input_until(ctl_io_t *io, int64_t deadline) {
  return sb_tp_io_wait_until(&io->base, deadline, wait_hook, after_read, io);
}

int ctl_io_wait_input(ctl_io_t *io, int64_t timeout_ns) {
  return ctl_io_wait_input_until(io, sb_rt_now_ns() + timeout_ns);
}

/* The oldest queued input, copied out (its used bytes only); on the direct path what the transport
 * holds is read first when nothing is queued. */
bool ctl_io_pop_input(ctl_io_t *io, ctl_in_t *in) {
  if (io->rt_tp && sb_tp_io_inbox_empty(&io->base)) {
    sb_tp_handle(io->rt_tp, 0);
    flush(io);
  }
  const void *slot = sb_tp_io_inbox_peek(&io->base);
  if (!slot) return false;
  ctl_in_copy(in, slot);
  sb_tp_io_inbox_release(&io->base);
  return true;
}

bool ctl_io_push_output(ctl_io_t *io, const ctl_out_t *out) {
  ctl_out_t copy = *out;
  copy.cmd_published = false;
  if (io->cmd_tp && expired(io, out, sb_rt_now_ns())) return false;
  if (io->cmd_tp) {  /* the command goes out now, from this thread; the status follows via the ring */
    const int len = sb_wire_encode_cmd(io->rt_enc, sizeof io->rt_enc, (int64_t)io->source, out->period, out->answers,
                                       out->flags, out->m, out->out_volts);
    if (len > 0) sb_tp_publish(io->cmd_tp, io->cmd_ch, io->rt_enc, (size_t)len);
    copy.slack_ns = note_slack(io, out->deadline_ns, sb_rt_now_ns());
    copy.cmd_published = true;
  }
  /* The ring full (the I/O thread starved): the newest output is kept, the one kept before it is
     dropped and counted; it goes in when there is room (the next output, the waits for input,
     ctl_io_stop). The last status before a silence is never lost. */
  if (!retry_pending(io) || !sb_ring_push(&io->base.outq, &copy)) {
    if (io->has_pending) atomic_fetch_add(&io->output_overflow, 1);
    io->pending = copy;
    io->has_pending = true;
    sb_tp_wake(io->tp);
    return true;
  }
  /* the command through the I/O thread: at once; else the status in a batch */
  const int64_t now = sb_rt_now_ns();
  const size_t queued = atomic_load_explicit(&io->base.outq.head, memory_order_relaxed) -
                        atomic_load_explicit(&io->base.outq.tail, memory_order_acquire);
  if (!copy.cmd_published || queued >= STATUS_BATCH_COUNT || now - io->last_wake_ns >= STATUS_BATCH_NS) {
    io->last_wake_ns = now;
    sb_tp_wake(io->tp);
  }
  return true;
}

void ctl_io_get_counters(ctl_io_t *io, ctl_io_counters_t *c) {
  c->rejected_msgs = atomic_load(&io->rejected_msgs);
  c->dropped_samples = atomic_load(&io->dropped_samples);
  c->duplicate_samples = atomic_load(&io->duplicate_samples);
  c->stale_samples = atomic_load(&io->stale_samples);
  c->input_overflow = atomic_load(&io->input_overflow);
  c->output_overflow = atomic_load(&io->output_overflow);
  c->lost_messages = lost(io);
  c->echo_rejected = atomic_load(&io->echo_rejected);
  c->late = atomic_load(&io->late);
  c->slack_count = atomic_load(&io->slack_count);
  c->slack_min_ns = atomic_load(&io->slack_min);
  c->stale_periods = atomic_load(&io->stale_periods);
  c->start_ignored = atomic_load(&io->start_ignored);
  c->backlog_dropped = atomic_load(&io->backlog_dropped) + atomic_load(&io->cmd_expired);
  c->conflict_rejected = atomic_load(&io->conflict_rejected);
  c->contract_rejected = atomic_load(&io->contract_rejected);
}

bool ctl_io_lost(ctl_io_t *io, char *why, size_t n) { return sb_tp_io_lost(&io->base, why, n); }

bool ctl_io_cmd_usable(ctl_io_t *io, char *why, size_t n) {
  return sb_tp_can_publish(io->cmd_tp ? io->cmd_tp : io->tp, io->cmd_ch, why, n) == 1;
}

double ctl_io_slack_percentile_us(ctl_io_t *io, double q) {
  const int64_t total = atomic_load(&io->slack_count);
  if (total <= 0) return NAN;
  int64_t want = (int64_t)ceil(q * (double)total), acc = 0;
  if (want < 1) want = 1;
  for (int b = 0; b <= 2 * CTL_SLACK_RANGE_US; ++b) {
    acc += io->slack_hist[b];
    if (acc >= want) return (double)(b - CTL_SLACK_RANGE_US) + 0.5;
  }
  return NAN;
}
