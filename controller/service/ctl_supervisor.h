/*
 * ctl_supervisor.h - beamctl's supervisor: the state machine around the law (waiting, running,
 * fault, restart; the lockstep and the realtime clock's decisions) as a plain struct with explicit
 * inputs (a period's data, a timeout, the time) and outputs (the command and status to publish).
 * It does no I/O, prints nothing, allocates nothing and takes no locks: beamctl.c takes the data
 * from the I/O thread (ctl_io.h), calls these functions and pushes what they produce; the tests
 * drive them directly (tests/controller/service/test_controller_supervisor.c).
 *
 * States (controller_status_t STATE_*): WAITING before any data (timeouts publish nothing),
 * RUNNING, FAULT after opt.fault_after missing or rejected periods in a row (flag FAULT on every
 * command until good data returns), SHUTDOWN for the last word.
 *
 * The timing contract (the table's latch_periods L, SPEC.md 8 and 8.1): the command answering the
 * data of period j is for period j + 1 + L. With L = 1 the command for period j + 1 was computed
 * one period earlier and is already on its way: the law predicts the state to the latch with it
 * (the command as sent, or the safe output sent instead; when none was sent for it, the voltages the
 * plant holds), and a start request is answered with u(0) and u(1) (the second from
 * ctl_sup_pending).
 *
 * Inputs (ctl_sup_on_input), in the order the I/O thread hands them over:
 *   - a start request (period -1; the I/O thread hands one over only between runs): u(0) from
 *     the beam at rest, RUNNING, period 0 expected; after a realtime plant's warm-up request
 *     (in->warmup) WAITING again, so that its first data starts the law afresh;
 *   - the period expected, RUNNING: the law's step with u(k-1) = the echo / out_gain
 *     (mrof_law_step_ahead: with L = 1 the command sent for the period after it ahead);
 *   - the period answered last again, and with L = 1 the one before it (its command, for the
 *     period after the last one's data, may be the one lost), RUNNING, not a new count and
 *     answered since the last gap or restart: lockstep, the same command again (UDP may drop
 *     one), with the counters of now; realtime, nothing (the source latches on its own clock);
 *   - a period below those, not a new count: stale, dropped (counted);
 *   - anything else (a period after a gap, data after WAITING or FAULT, a new count: in->seq ==
 *     CTL_SEQ_RESTART): a fresh start from the state the period's samples reconstruct with the
 *     echoed voltages (mrof_law_restart_ahead: with L = 1 predicted over the period after it), a
 *     fresh reaching phase; the periods of the gap are counted missed, less those a timeout
 *     counted already (a new count adds none).
 *   A period the law rejects is answered with the safe output (flags REJECTED and SAFE) and counts
 *   toward FAULT. Before computing, the echo is compared with the command sent for that period
 *   (command-channel volts and period) and a difference counted in echo_mismatch.
 *   What was sent for a period is what the echo check and the step ahead take; a start request
 *   and a lower new count (a restarted source, whose periods reuse the numbers of the count
 *   before) begin a new count (ctl_sup_t.count): nothing sent before is for its periods.
 * Timeouts (ctl_sup_on_timeout): lockstep, the caller's wait for data timed out (beamctl
 * --timeout): the safe output for the period awaited (expect + 1 + L), one missed period. Realtime,
 * the deadline (ctl_sup_t.deadline_ns) passed: the awaited periods are answered with the safe
 * output, one per tau, numbered expect + 1 + L, expect + 2 + L, ...; a timeout two periods or more late skips the
 * deadlines already past (counted missed and in skipped) and numbers its safe output for the
 * period now due; the next deadline is one tau on. The realtime deadline follows the data: one
 * tau after ctl_sup_rt_begin, the start request's arrival + CTL_SUP_START_LEAD_NS, each answered
 * period's arrival + the realtime timeout.
 * Each command carries its deadline (deadline_ns, for the slack): the source's period boundary
 * (in->deadline_ns) with opt.source_monotonic when it is within 1 s of the arrival, else the
 * arrival + Delta (counted in clock_implausible with source_monotonic), L tau later; none (0) for a
 * safe output for missing data and for the last word. Each output's compute_ns is its own law
 * call's (u(0) and u(1) of a start request each theirs).
 *
 * Ownership and threads: ctl_sup_t is a plain struct owned by the caller, with no pointers but
 * the optional clock; it can be static (about 155 kB, the law inside). One thread at a time.
 * Its fields are read-only outside ctl_supervisor.c (the exit report and the tests read them).
 */
#ifndef SMARTBEAM_CTL_SUPERVISOR_H
#define SMARTBEAM_CTL_SUPERVISOR_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "ctl_io.h"
#include "mrof_gains.h"
#include "mrof_law.h"

#define CTL_SUP_SENT_RING 16             /* commands remembered for the echo check (a power of 2) */
#define CTL_SUP_START_LEAD_NS 50000000   /* realtime: after a start request, the data may take this long */

typedef struct ctl_sup_opts {
  bool realtime;             /* the realtime clock; else lockstep (each period triggered by its data) */
  bool source_monotonic;     /* in->deadline_ns is on this host's CLOCK_MONOTONIC (--source-clock) */
  int fault_after;           /* missing or rejected periods in a row before FAULT, >= 1 */
  double out_gain;           /* command-channel volts per actuator volt, finite, != 0 */
  int64_t rt_timeout_ns;     /* realtime: the awaited period is missing this long after the previous
                                period's data [ns]; 0: 1.5 tau */
  int64_t (*clock_ns)(void); /* read before and after the law's call, for compute_ns only (NULL:
                                compute_ns 0) */
} ctl_sup_opts_t;

/* What ctl_sup_on_input did with an input. */
typedef enum ctl_sup_verdict {
  CTL_SUP_STALE,     /* below the periods answered last: dropped, counted in stale; nothing in out */
  CTL_SUP_DUPLICATE, /* realtime: a period answered already; nothing in out */
  CTL_SUP_START,     /* a start request: u(0) in out (L = 1: u(1) from ctl_sup_pending) */
  CTL_SUP_COMMAND,   /* a period's data: its command in out (the law's, or the safe output) */
  CTL_SUP_REPEAT     /* lockstep: a period answered already (the last one, or with L = 1 the one
                        before): the same command in out */
} ctl_sup_verdict_t;

typedef struct ctl_sup {
  mrof_law_t law;
  ctl_sup_opts_t opt;
  int m;
  int64_t delta_ns, tau_ns, rt_after_ns; /* Delta, tau and the realtime timeout [ns] */
  double safe_u[MROF_MAX_M];             /* the safe output [actuator V] (the law's safe_u_v) */
  double band[MROF_MAX_M];               /* delta_zeta + delta_o, reported with every command */
  int8_t state;                          /* controller_status_t STATE_* */
  int64_t expect;                        /* next sensor period expected */
  int64_t misses_in_row, missed, faults, periods;
  int64_t stale;             /* periods received after a later one was answered (reordered, duplicated) */
  int64_t timed_out;         /* periods counted missed by a timeout since the last data (not again as a gap) */
  int64_t backlog;           /* periods queued with a newer one behind them (ctl_sup_queue_add) */
  int64_t echo_mismatch;     /* periods whose echo differs from the command sent for them */
  int64_t clock_implausible; /* source_monotonic, but a deadline over 1 s from the arrival */
  int64_t deadline_ns;       /* realtime: the wait for data ends here (CLOCK_MONOTONIC) */
  int64_t gap;               /* realtime: periods timed out since the last data */
  int64_t skipped;           /* realtime: deadlines skipped after a stall */
  int latch;                 /* the table's latch_periods L */
  ctl_out_t last[2];         /* the commands answering the last two periods (last[0] the newest):
                                the answers to a repeated period */
  int have_last;             /* how many of them hold one */
  ctl_out_t pending;         /* a second output of the last input (u(1) of a start with L = 1) */
  bool have_pending;
  uint32_t count;            /* the count the data are numbered by: a new one at each start request and
                                each lower new count, whose periods reuse the numbers of the one before */
  struct ctl_sup_sent {
    int64_t period;
    uint32_t count;       /* the count it was sent in (ctl_sup_t.count) */
    double v[MROF_MAX_M]; /* command-channel volts, as published (the echo check) */
    double u[MROF_MAX_M]; /* actuator volts (L = 1: the command sent ahead, which the next step predicts with) */
  } sent[CTL_SUP_SENT_RING];
} ctl_sup_t;

/*
 * Initialises sup: the law from gains and law_opt (mrof_law_init; its safe_u_v is the safe
 * output), the options, state WAITING, period 0 expected, counters zero. gains is not kept.
 * Returns 0, or -1 with the reason in err (the law's message, or the option named).
 */
int ctl_sup_init(ctl_sup_t *sup, const mrof_gains_t *gains, const mrof_law_options_t *law_opt,
                 const ctl_sup_opts_t *opt, char *err, size_t errlen);

/*
 * One input period handed over by the I/O thread, at now_ns (CLOCK_MONOTONIC: the command's
 * wake_latency_ns is now_ns - in->arrival_ns). Fills *out when the verdict is CTL_SUP_START,
 * CTL_SUP_COMMAND or CTL_SUP_REPEAT (the caller publishes it), leaves it alone otherwise.
 */
ctl_sup_verdict_t ctl_sup_on_input(ctl_sup_t *sup, const ctl_in_t *in, int64_t now_ns, ctl_out_t *out);

/*
 * The wait for data timed out at now_ns: lockstep, its timeout passed (now_ns unused); realtime,
 * deadline_ns passed (the command's wake_latency_ns is how late: now_ns - deadline_ns). Returns
 * true with the safe output in *out (to publish), false while WAITING (nothing published; the
 * realtime deadline still moves on).
 */
bool ctl_sup_on_timeout(ctl_sup_t *sup, int64_t now_ns, ctl_out_t *out);

/* A further output the last call produced (u(1) after a start request, with L = 1): true once, with
 * it in *out (publish it after the first), then false. */
bool ctl_sup_pending(ctl_sup_t *sup, ctl_out_t *out);

/* Realtime: the first deadline, one tau after now_ns (before any data). */
void ctl_sup_rt_begin(ctl_sup_t *sup, int64_t now_ns);

/* The last word: state SHUTDOWN, the safe output flagged SHUTDOWN for period expect + 1 + L, the first
 * period for which no command was sent (with L = 1 the command already sent for expect + 1 holds
 * over that period: one more period of the law, no gap). */
void ctl_sup_shutdown(ctl_sup_t *sup, ctl_out_t *out);

/*
 * Sorting what the I/O thread has queued (the backlog): of the inputs added in order, the last
 * start request (handed over only between runs) and the newest period after it are kept; an older
 * period with a newer one behind it, or one before a start request, would answer the past or the
 * run before: dropped, counted in sup->backlog (a period queued twice counts once). Latched one
 * period later the period before the newest is answered too, before it (prev: its answer is for the
 * period after the newest's, the one the source latches next): a repeat of it (in->seq ==
 * CTL_SEQ_BEHIND, the newest of them), and in lockstep its data queued with the newest's; a start
 * request drops it too.
 */
typedef struct ctl_sup_queue {
  bool start, have, have_prev; /* req holds a start request; data a period; prev the one before it */
  ctl_in_t req, data, prev;
} ctl_sup_queue_t;
static inline void ctl_sup_queue_clear(ctl_sup_queue_t *q) { q->start = q->have = q->have_prev = false; }
void ctl_sup_queue_add(ctl_sup_t *sup, ctl_sup_queue_t *q, const ctl_in_t *in);

#endif /* SMARTBEAM_CTL_SUPERVISOR_H */
