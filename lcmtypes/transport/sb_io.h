/*
 * sb_io.h - the skeleton of both processes' I/O threads (beamctl's controller/service/ctl_io.c, beamsim's
 * plant/beamsim/beamsim_io.c): what they share, whatever their messages are.
 *
 * A loop (the control thread, the simulation loop) never calls the transport on the slow path; its
 * I/O thread does. Between the two:
 * - the inbox: a lock-free ring (sb_ring.h) of decoded inputs from the I/O thread to the loop,
 *   with a count of tokens (a semaphore) the loop sleeps on, always with a deadline. On the direct
 *   path the loop reads its own transport instance (sb_tp_io_set_direct): the inbox is then filled
 *   inside the loop's own wait, and there are no tokens;
 * - the outbox: a second ring from the loop to the I/O thread, which publishes what it holds (each
 *   side its own slots and its own publisher);
 * - the I/O thread itself: started with the stop signals blocked (they must reach the loop, whose
 *   waits they end), with a timer slack of 1 us, stopped by a flag and a wake-up of its transport;
 * - the transports' health: every instance looked at every SB_TP_IO_CHECK_NS by the I/O thread
 *   (sb_tp_check_set); one lost sets the loop's stop flag and wakes its wait, and the reason stays
 *   readable (sb_tp_io_lost).
 *
 * Threads: sb_tp_io_inbox_claim / commit are the I/O thread's (or the loop's own, on the direct
 * path); sb_tp_io_wait_until, sb_tp_io_inbox_peek / release are the loop's. Nothing here allocates
 * after sb_tp_io_init.
 */
#ifndef SMARTBEAM_SB_IO_H
#define SMARTBEAM_SB_IO_H

#include <pthread.h>
#include <semaphore.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "sb_ring.h"
#include "sb_transport.h"

#ifdef __cplusplus
extern "C" {
#endif

#define SB_TP_IO_CHECK_NS 20000000 /* the transports' health every 20 ms */
/* A wait with a stop flag sleeps at most this long at a time. A stop signal interrupts the wait's
 * system call only if it comes while the thread is inside it (EINTR); one that comes between two
 * steps of the wait (near the next data the steps are short: the thread is often between them),
 * or just before the wait, leaves the next step asleep. So the wait looks at the flag before
 * every step: a SIGTERM ends a wait of seconds within 20 ms, not at its deadline. */
#define SB_TP_IO_STOP_POLL_NS 20000000
#define SB_TP_IO_MAX_TP 3 /* transport instances: the I/O thread's, and up to two of the loop's */

typedef struct sb_io {
  const char *prog;             /* for the warnings on stderr (I/O thread only) */
  atomic_int *stop_flag;        /* the loop's: set when a transport is lost (by the I/O thread, or by
                                   a signal handler: a lock-free atomic); ends its waits (may be NULL) */
  sb_tp_t *tp[SB_TP_IO_MAX_TP];    /* tp[0]: the I/O thread's; the others the loop's (NULL: none) */
  sb_tp_t *direct;              /* the loop's receiving instance (one of tp[]), or NULL */
  sb_ring_t inq, outq;
  sem_t ready;                  /* one token per queued input (not on the direct path) */
  bool sem_ok;
  pthread_t thread;
  bool started;
  atomic_int stop;
  _Atomic int lost;             /* 0 healthy, 1 the reason being written, 2 lost (why set) */
  char why[320];
  int64_t next_check_ns;        /* I/O thread only */
  void *(*run)(void *);         /* the thread's body and its argument */
  void *arg;
} sb_tp_io_t;

/* Zeroes *io, then sets up the rings over the caller's slots (capacities powers of two; out_slots
 * may be NULL when set later with sb_ring_init on io->outq) and the semaphore. 0, or -1 with the
 * reason in err (then sb_tp_io_fini is still safe). */
int sb_tp_io_init(sb_tp_io_t *io, const char *prog, atomic_int *stop_flag, void *in_slots, size_t in_cap,
               size_t in_size, void *out_slots, size_t out_cap, size_t out_size, char *err, size_t errlen);
/* Stops the thread (sb_tp_io_stop), destroys the transport instances and the semaphore. Idempotent. */
void sb_tp_io_fini(sb_tp_io_t *io);
/* Registers transport instance i (0: the I/O thread's). */
void sb_tp_io_set_tp(sb_tp_io_t *io, int i, sb_tp_t *tp);
/* The loop reads tp itself inside sb_tp_io_wait_until (the inbox gets no tokens). */
void sb_tp_io_set_direct(sb_tp_io_t *io, sb_tp_t *tp);

/* Starts fn(arg) on a thread of its own, with SIGINT, SIGTERM and SIGHUP blocked in it (not the
 * faults: the shm transport catches SIGBUS) and a timer slack of 1 us (the default 50 us would
 * stretch every short wait). 0, or -1 (err; also when it is already running). */
int sb_tp_io_start(sb_tp_io_t *io, void *(*fn)(void *), void *arg, char *err, size_t errlen);
/* Whether the thread was asked to stop (its loop condition). */
static inline bool sb_tp_io_stopping(sb_tp_io_t *io) { return atomic_load(&io->stop) != 0; }
/* Asks the thread to stop, wakes it (sb_tp_wake on tp[0]) and joins it. Idempotent; true if a
 * running thread was stopped. */
bool sb_tp_io_stop(sb_tp_io_t *io);

/* The inbox, producer side: a slot to fill, then commit (which gives the loop its token). */
static inline void *sb_tp_io_inbox_claim(sb_tp_io_t *io) { return sb_ring_claim(&io->inq); }
void sb_tp_io_inbox_commit(sb_tp_io_t *io);
/* The inbox, loop side: the oldest input in place, then release (which takes its token). */
static inline const void *sb_tp_io_inbox_peek(sb_tp_io_t *io) { return sb_ring_peek(&io->inq); }
void sb_tp_io_inbox_release(sb_tp_io_t *io);
static inline bool sb_tp_io_inbox_empty(sb_tp_io_t *io) { return sb_ring_empty(&io->inq); }

/* A wait's hooks: `step` is called before every sleep with the time and what is left of the wait
 * and returns how long to sleep (at most `left`; NULL: all of it); `after` after every read of
 * the direct instance (NULL: nothing). */
typedef int64_t (*sb_tp_io_step_fn)(void *user, int64_t now, int64_t left);
typedef void (*sb_tp_io_after_fn)(void *user);
/* The loop sleeps until an input is queued or CLOCK_MONOTONIC reaches deadline_ns: 1 an input is
 * ready, 0 the deadline passed, -1 the stop flag is set or a signal interrupted the sleep (the
 * caller looks at its flags and may call again). With a stop flag each sleep is at most
 * SB_TP_IO_STOP_POLL_NS. */
int sb_tp_io_wait_until(sb_tp_io_t *io, int64_t deadline_ns, sb_tp_io_step_fn step, sb_tp_io_after_fn after, void *user);
/* Wakes the loop's wait (the token wait returns, the direct wait sees its flags at its next step). */
void sb_tp_io_wake_loop(sb_tp_io_t *io);

/* The I/O thread: looks at every instance's health when SB_TP_IO_CHECK_NS has passed since the last
 * look (force: now). Inconsistent words skipped are said on stderr. A lost instance sets the stop
 * flag and wakes the loop; true then (once). */
bool sb_tp_io_check(sb_tp_io_t *io, int64_t now, bool force);
/* Whether a transport was lost, with the reason in why. Any thread, but not inside a period: when
 * not yet lost it looks now (sb_tp_check_set, which may print a warning on stderr), and it waits
 * (sleeping) while the I/O thread writes the reason. */
bool sb_tp_io_lost(sb_tp_io_t *io, char *why, size_t n);
/* The transport statistics of every instance, summed. */
void sb_tp_io_stats(sb_tp_io_t *io, sb_tp_stats_t *sum);

/* The outbox: the loop waits for the I/O thread to have published everything queued, up to
 * timeout_ns. true if it did. */
bool sb_tp_io_outbox_flush(sb_tp_io_t *io, int64_t timeout_ns);

/* Copies a NUL-terminated string into dst[n] (NULL as ""), truncating. */
void sb_tp_io_copy_str(char *dst, size_t n, const char *src);

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_SB_IO_H */
