/*
 * ctl_io.h - the controller's I/O thread: LCM in and out, off the real-time path.
 *
 * The real-time loop never calls LCM (which decodes into heap memory and may block in the
 * kernel). This thread receives sensor messages, validates and decodes them, groups per-sample
 * messages into periods, and hands complete periods to the loop through a lock-free ring
 * (ctl_io_pop_input, with ctl_io_wait_input to sleep until one arrives, always with a timeout).
 * The loop hands commands and status back through a second ring (ctl_io_push_output, which
 * never blocks); this thread encodes and publishes them in order.
 *
 * Start request: a sensor_batch_t with period = -1 and no samples asks for u(0) (lockstep). It is
 * handed over only when no run is in progress: no data since the start or the last start request
 * taken, or none for start_silence_ns (the source went away: a restarted plant). Otherwise it is
 * ignored and counted (start_ignored): mid-run it would reset the law.
 *
 * Which periods (ctl_seq.h): a batch's period, a sample's index must continue the sequence; an
 * index off it (a jump ahead, a lower count) is held, unused, until the next message confirms it
 * (then a new count, handed over with seq = CTL_SEQ_RESTART), or taken at once after silence_ns
 * without data. Held and stale indices are counted (stale_periods, stale_samples). The newest
 * batch again is a repeat (CTL_SEQ_REPEAT), and with latch_periods 1 so is the one before it (a
 * plant asking again for the command for the period after the newest's data): handed over at
 * once with seq = CTL_SEQ_BEHIND, beside the backlog rule below (it supersedes nothing).
 *
 * Backlog: everything the transport has queued is read before anything is handed over, and only
 * the newest complete period of it goes to the loop (the older ones are counted in
 * backlog_dropped); on the realtime clock a period whose data is older than 2 tau by its arrival
 * (ctl_age_old: the backlog of a stopped beamctl, a queue that keeps the oldest) is dropped too.
 * A command is never computed from data its period has left behind. In lockstep latched one
 * period later (latch_periods 1) the period before the newest, when it was queued with it, is
 * handed over too, before it: its answer is for the period after the newest's, the one the source
 * latches next (a lockstep source publishes k right after k - 1 when it holds the command for k).
 *
 * Duplicated samples (per-sample input): a copy identical to the sample received (values, echo,
 * time) is harmless, counted in duplicate_samples; a copy that differs makes the period unusable
 * (never handed over, counted in conflict_rejected).
 *
 * The echo: every sensor message carries what the actuators held over its period
 * (applied_period, applied_flags, nactuators = m, applied_volts). A batch with nactuators != m
 * (0 is allowed in a start request) or a non-finite applied volt is rejected like a bad sample;
 * per-sample input takes the echo of a period from its samples, which must all carry the same
 * one (a period whose samples disagree is dropped, counted in echo_rejected).
 *
 * Slack: the publisher of a command (this thread, or the control thread on the direct path)
 * takes the time right after publishing it and reports deadline_ns minus that time.
 *
 * Direct path (shm:// with batched input): the control thread itself waits on the shared-memory
 * ring (ctl_io_wait_input, with its timeout), decodes without allocating, and publishes each
 * command from ctl_io_push_output (lock-free); only the status goes through this thread. It
 * saves two thread hand-offs per period. LCM URLs and per-sample input are received by this
 * thread; their commands still go out directly from ctl_io_push_output, through a publish-only
 * instance of the control thread's own (udpm:// and shm:// only: for tcpq://, memq:// and file://
 * a second instance is another connection, queue or writer, and this thread publishes).
 *
 * Waking near the data: a thread that sleeps for milliseconds is woken 30-60 us late (hundreds
 * at p90) on a virtual machine whose idle CPUs halt, ~10 us late after sleeps below ~0.2 ms.
 * So the receiving thread (the control thread on the direct path, else this thread and the
 * control thread's wait for it) waits in steps of at most SB_RT_POLL_STEP_NS from
 * SB_RT_POLL_LEAD_NS before the next period's data is expected (the last arrival + tau) to tau/2
 * after it (sb_rt_wait_step); otherwise as long as the caller's timeout (50 ms for this thread).
 */
#ifndef SMARTBEAM_CTL_IO_H
#define SMARTBEAM_CTL_IO_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "mrof_gains.h"

typedef struct ctl_in {
  int64_t period;      /* k of the samples ([k tau, (k+1) tau)); -1 = start request */
  int64_t arrival_ns;  /* CLOCK_MONOTONIC when the period became complete */
  int64_t deadline_ns; /* (k+1) tau on the source's clock: t0_ns + N dt_ns of a batch, the last
                          sample's t_ns + Delta of per-sample input (0 in a start request) */
  int32_t nvalues;     /* N * p (0 for a start request) */
  bool warmup;         /* a start request with t0_ns > 0: a realtime plant's, before its period 0
                          at t0_ns; the first data then starts the law from the reconstructed state */
  /* the echo (SPEC.md section 8): what the actuators held over period k */
  int64_t applied_period; /* command period held, -1 none */
  int32_t applied_flags;  /* sensor_batch_t APPLIED_* */
  int16_t nactuators;     /* m (0 allowed only in a start request) */
  double applied[MROF_MAX_M]; /* command-channel units, as received (not scaled) */
  int8_t seq;             /* ctl_seq_verdict_t: NEXT or REPEAT in sequence, RESTART a new count */
  int8_t latch_periods;   /* the source's timing contract (sensor_batch_t.latch_periods) */
  double y[MROF_MAX_NP];  /* conditioned sensor volts, sample-major, scaled by in_scale; last, so
                             that a copy takes only the nvalues used (ctl_in_copy) */
} ctl_in_t;

/* The bytes of an input that hold something: everything before y, and its nvalues. */
static inline size_t ctl_in_bytes(const ctl_in_t *in) {
  const size_t n = in->nvalues > 0 && in->nvalues <= MROF_MAX_NP ? (size_t)in->nvalues : 0;
  return offsetof(ctl_in_t, y) + n * sizeof(double);
}
/* Copies an input (the ring's slots and the stash move a few hundred bytes, not 4 KiB). */
static inline void ctl_in_copy(ctl_in_t *dst, const ctl_in_t *src) {
  if (dst != src) memcpy(dst, src, ctl_in_bytes(src));
}

typedef struct ctl_out {
  int64_t period;      /* command applies over period `period` */
  int64_t answers;     /* sensor period it was computed from, -1 for u(0) or none */
  int32_t flags;       /* smartbeam_actuator_cmd_t FLAG_* */
  int8_t state;        /* smartbeam_controller_status_t STATE_* */
  int16_t m;
  double out_volts[MROF_MAX_M];  /* published on the command channel (u times out_gain) */
  double u[MROF_MAX_M];          /* actuator volts */
  double demanded[MROF_MAX_M];
  double S[MROF_MAX_M], Sd[MROF_MAX_M], band[MROF_MAX_M];
  int32_t n_star[MROF_MAX_M];
  int64_t periods, rejected, missed, saturated, faults, echo_mismatch;
  int64_t stale, backlog_dropped; /* the loop's own (the I/O thread adds its counts) */
  int32_t wake_latency_ns, compute_ns;
  int64_t deadline_ns; /* CLOCK_MONOTONIC of this host by which the command is due, 0 = none (safe
                          outputs for missing periods, the shutdown command): the publisher
                          reports deadline - publish time as slack_ns and counts negatives late */
  int32_t slack_ns;    /* set by the publisher */
  int64_t arrival_ns;  /* the arrival of the data it answers (0: none, or a start request's u(0),
                          due at the source's period 0): on the realtime clock a command published
                          more than 2 tau after it is not sent (computed before a stall) */
  bool cmd_published;  /* set by ctl_io_push_output when the command already went out directly */
} ctl_out_t;

typedef struct ctl_io_config {
  const char *url;             /* LCM provider URL */
  const char *sensor_channel;  /* batch or per-sample channel */
  const char *cmd_channel;
  const char *status_channel;  /* NULL or "" = no status messages */
  bool per_sample;             /* sensor_sample_t (one per Delta) instead of sensor_batch_t */
  int N, p, m;                 /* expected samples per period, channels and actuators (echo) */
  int64_t delta_ns;            /* Delta, for the deadline of per-sample input */
  double in_scale;             /* conditioned volts per received volt */
  atomic_int *stop_flag;       /* set to 1 when the transport is lost (may be NULL); the direct path
                                  ends a wait when it is set (a stop signal) */
  bool realtime;               /* the source runs on a period clock: data older than 2 tau is dropped */
  int64_t silence_ns;          /* no data this long: the next index may start a new count */
  int64_t start_silence_ns;    /* no data this long: a start request is taken (a restarted source) */
  int64_t spin_ns;             /* the direct path (shm:// batches): the control thread polls this
                                  long for data before it sleeps (sb_tp_set_spin_ns; 0: never) */
  int latch_periods;           /* the gain table's timing contract: a message whose source latches by
                                  another is refused (counted in contract_rejected, said once) */
} ctl_io_config_t;

typedef struct ctl_io_counters {
  int64_t rejected_msgs;       /* undecodable, wrong schema, wrong sizes */
  int64_t dropped_samples;     /* per-sample: samples missing from a period that was abandoned */
  int64_t duplicate_samples;   /* per-sample: samples received twice */
  int64_t stale_samples;       /* per-sample: samples of a period already closed, or off the sequence */
  int64_t input_overflow;      /* periods dropped because the loop did not keep up */
  int64_t output_overflow;     /* commands or status dropped because this thread did not keep up */
  int64_t lost_messages;       /* transport: lost before decoding (shm ring overrun, dead writer) */
  int64_t echo_rejected;       /* per-sample: periods dropped because their samples' echoes differ */
  int64_t late;                /* commands published after their deadline (slack < 0) */
  int64_t slack_count;         /* commands with a deadline */
  int32_t slack_min_ns;        /* smallest slack of those */
  int64_t stale_periods;       /* batches off the sequence (stale, or a jump / new count not confirmed) */
  int64_t start_ignored;       /* start requests while a run was in progress */
  int64_t backlog_dropped;     /* periods superseded by newer queued data, or older than 2 tau */
  int64_t conflict_rejected;   /* per-sample: periods dropped because a sample came twice, differing */
  int64_t contract_rejected;   /* messages of a source with another timing contract (latch_periods) */
} ctl_io_counters_t;

typedef struct ctl_io ctl_io_t;

/* Creates the LCM instance, subscribes and starts the thread. NULL on failure (reason in err). */
ctl_io_t *ctl_io_create(const ctl_io_config_t *cfg, char *err, size_t errlen);
/* Publishes every queued output and stops the thread (idempotent); counters and the slack
 * histogram stay readable until ctl_io_destroy. */
void ctl_io_stop(ctl_io_t *io);
/* Stops (ctl_io_stop) and frees everything. NULL is a no-op. */
void ctl_io_destroy(ctl_io_t *io);
/* Sleeps until an input period is queued or timeout_ns passes. 1 input ready, 0 timeout,
 * -1 interrupted by a signal. */
int ctl_io_wait_input(ctl_io_t *io, int64_t timeout_ns);
/* The same up to the absolute CLOCK_MONOTONIC time deadline_ns. */
int ctl_io_wait_input_until(ctl_io_t *io, int64_t deadline_ns);
/* Non-blocking: copies the oldest queued input period out. */
bool ctl_io_pop_input(ctl_io_t *io, ctl_in_t *in);
/* Non-blocking: queues a command (and its status) for publication; false on the realtime clock
 * when the command comes more than 2 tau after its data (not sent). With the ring full, the
 * newest output is kept and goes in when there is room (the next push, the waits for input,
 * ctl_io_stop); one kept before it is dropped and counted (output_overflow). */
bool ctl_io_push_output(ctl_io_t *io, const ctl_out_t *out);
void ctl_io_get_counters(ctl_io_t *io, ctl_io_counters_t *c);
/* Slack quantile q (0..1) over the commands with a deadline [us], 1 us bins, clipped to
 * +-CTL_SLACK_RANGE_US; NAN when there are none. Read after the loop stopped. */
#define CTL_SLACK_RANGE_US 10000
double ctl_io_slack_percentile_us(ctl_io_t *io, double q);
/* Whether the transport was lost (shm://: the segment truncated, removed, replaced, overwritten
 * or faulted; found by the I/O thread every 20 ms, or now), with the reason in why. Then the
 * stop flag was set and the loop ends: call after it, before the last word. */
bool ctl_io_lost(ctl_io_t *io, char *why, size_t n);
/* Whether a command published now still reaches the plant (sb_tp_can_publish); else why not. */
bool ctl_io_cmd_usable(ctl_io_t *io, char *why, size_t n);

#endif /* SMARTBEAM_CTL_IO_H */
