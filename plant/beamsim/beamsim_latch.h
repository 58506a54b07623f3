/*
 * beamsim_latch.h - the plant's command channel as a state machine with explicit inputs and
 * outputs (as beamctl's ctl_supervisor.h): which controller owns the channel, which command is
 * latched at each period boundary, what is held when none is there, the watchdog's 0 V, SHUTDOWN,
 * and how a command that cannot be applied is counted. It does no I/O, prints nothing, allocates
 * nothing and takes no locks: beamsim's lockstep and realtime loops feed it the commands their I/O
 * thread decoded and ask it, at each boundary, what the actuators hold; the tests drive it
 * directly (tests/plant/beamsim/test_plant_latch.c).
 *
 * Inputs, in order: beamsim_latch_offer for every command taken off the queue, with `next` the
 * period whose latch comes next and `latch_ns` its time (realtime: t0 + next tau; lockstep: none,
 * INT64_MAX); beamsim_latch_at at the latch of period k. Outputs: the verdict of each offer, the echo
 * of each period (what was held, its flags, the truth's flags, the latch margin), the counters.
 *
 * Rules (docs/reliability.md, "What happens when something fails"):
 *   - One controller per command channel: the first source heard owns it; another's commands are
 *     refused (FOREIGN). The channel is free again when its owner's SHUTDOWN is latched (or comes
 *     for a period already past), or when the owner falls silent: nothing from it for more than
 *     cfg.watchdog latches and at least cfg.owner_silence_ns.
 *   - The timing contract (cfg.latch_periods L, SPEC.md 8.1): a command for period k must answer
 *     the data of period k - 1 - L (or none: answers -1, u(0), u(1), safe outputs). One made for
 *     another contract (its data another contract's lead before it) is refused (CONTRACT); one whose
 *     data are not yet published, or older, is refused (AGED).
 *   - A command is latched only at the boundary of the period it names, only when it arrived by
 *     then (else LATE: never applied inside a period); for a period already latched it is late (the
 *     one just past), outdated (older, newer than any latched) or stale (older than one latched).
 *     The newest command for a period wins; one more than BEAMSIM_LATCH_SLOTS - 1 periods ahead is
 *     stale.
 *   - No command at a latch that expected one: the previous voltages are held (HELD, NO_COMMAND),
 *     and after cfg.watchdog such latches in a row the watchdog's 0 V (WATCHDOG).
 *   - SHUTDOWN is latched as 0 V at the period it names, whatever volts it carries, and frees the
 *     channel; the watchdog stays armed. With cfg.early_shutdown (lockstep) a SHUTDOWN of the owner
 *     for a later period is latched at once when the period has no command of its own (a plant that
 *     waits for a controller that left would stall).
 *   - Every latched command is clamped to cfg.limit_v (CLAMPED).
 *
 * Ownership and threads: beamsim_latch_t is a plain struct owned by the caller, with no pointers;
 * one thread feeds it. Its counters are atomics so that another thread (beamsim's progress line)
 * may read them while it runs; only the feeding thread writes them.
 */
#ifndef SMARTBEAM_BEAMSIM_LATCH_H
#define SMARTBEAM_BEAMSIM_LATCH_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>

#include "beamsim_io.h"

#define BEAMSIM_LATCH_SLOTS 4 /* commands kept for periods next .. next + 3 */

/* What the actuators held over one period: the sensor messages' echo and the truth's fields. */
typedef struct beamsim_echo {
  int64_t applied_period; /* the command held (-1: none: before the first, or the watchdog's 0 V) */
  int32_t applied_flags;  /* sensor_batch_t APPLIED_* */
  int32_t truth_flags;    /* plant_truth_t FLAG_* (LATE and FOREIGN are added until the truth is published) */
  int32_t margin_ns;      /* latch time minus the arrival of the command latched (0: none latched) */
  double u[PLANT_MAX_M];  /* held, after the plant's clamp */
} beamsim_echo_t;

typedef struct beamsim_latch_cfg {
  int m;                    /* actuators */
  double limit_v;           /* the plant's clamp [V] (INFINITY: none) */
  int watchdog;             /* latches in a row without a command before the watchdog's 0 V, >= 1 */
  int latch_periods;        /* the timing contract L, 0 or 1 */
  int64_t owner_silence_ns; /* an owner this long silent (and cfg.watchdog latches) frees the channel */
  bool early_shutdown;      /* lockstep: the owner's SHUTDOWN for a later period is latched at once */
} beamsim_latch_cfg_t;

typedef struct beamsim_latch_counts {
  _Atomic int64_t commands;   /* latched */
  _Atomic int64_t no_command; /* latches that expected a command and had none */
  _Atomic int64_t stale, late, outdated, foreign, contract, clamped;
  _Atomic int64_t owners;     /* owners in turn (one taking the channel back after a pause: not again) */
  _Atomic uint64_t owner;     /* the current owner (0: none) */
  _Atomic uint64_t foreign_source, foreign_owner; /* the last foreign source refused, and the owner then */
  _Atomic int contract_lead;  /* period - answers of the last command refused for its contract */
} beamsim_latch_counts_t;

typedef enum beamsim_latch_verdict {
  BEAMSIM_CMD_KEPT,     /* filed for its period, to be latched at its boundary */
  BEAMSIM_CMD_FOREIGN,  /* another source's while the channel has an owner: refused */
  BEAMSIM_CMD_CONTRACT, /* made for another timing contract: refused */
  BEAMSIM_CMD_AGED,     /* its data not yet published, or older than the contract allows: refused */
  BEAMSIM_CMD_LATE,     /* for the period just latched, or for `next` after latch_ns: never applied */
  BEAMSIM_CMD_OUTDATED, /* for a period long past that was never latched */
  BEAMSIM_CMD_STALE     /* older than a latched one, superseded, or too far ahead */
} beamsim_latch_verdict_t;

typedef struct beamsim_latch {
  beamsim_latch_cfg_t cfg;
  /* the hold */
  double u[PLANT_MAX_M];
  int64_t period;       /* the command held, -1 none */
  int64_t last_latched; /* the newest command period ever latched (-1 none) */
  int64_t misses;       /* latches in a row without a command */
  bool clamped;
  /* the owner */
  uint64_t owner, last_owner; /* 0: none */
  bool owner_heard;           /* a command from the owner came since the last latch */
  int64_t owner_quiet;        /* latches in a row without one */
  int64_t owner_heard_ns;     /* the arrival of its last command */
  int64_t heard;              /* commands that passed the owner and contract checks, SHUTDOWNs left out */
  bool late_next;             /* a command for the next latch came after its time: LATE on that period */
  bool shutdown_latched;      /* the last latch took a SHUTDOWN (output of beamsim_latch_at) */
  /* commands waiting for their latch */
  bool used[BEAMSIM_LATCH_SLOTS];
  beamsim_cmd_t pend[BEAMSIM_LATCH_SLOTS];
  beamsim_latch_counts_t n;
} beamsim_latch_t;

/* An empty channel: no owner, nothing held (0 V), nothing pending, counters zero. */
void beamsim_latch_init(beamsim_latch_t *L, const beamsim_latch_cfg_t *cfg);

/* One command taken off the queue (arrival_ns set), before the latch of `next` at latch_ns.
 * truth_flags: the flags of the period whose truth is still to be published (next - 1), where a
 * refused foreign command and a late one are marked; may be NULL. */
beamsim_latch_verdict_t beamsim_latch_offer(beamsim_latch_t *L, const beamsim_cmd_t *c, int64_t next, int64_t latch_ns,
                                            int32_t *truth_flags);

/* Whether the latch of period k has something to take (lockstep's wait may end): a command for k,
 * or with cfg.early_shutdown the owner's SHUTDOWN for a later period. */
bool beamsim_latch_ready(const beamsim_latch_t *L, int64_t k);

/* The latch of period k at latch_ns (the commands offered before): fills E for period k. expect:
 * a command was due (false: open loop, periods before the first the controller can answer). */
void beamsim_latch_at(beamsim_latch_t *L, int64_t k, int64_t latch_ns, bool expect, beamsim_echo_t *E);

/* The owner's source id, 0 when none (the channel is free). */
static inline uint64_t beamsim_latch_owner(const beamsim_latch_t *L) { return L->owner; }

#endif /* SMARTBEAM_BEAMSIM_LATCH_H */
