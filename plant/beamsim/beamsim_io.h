/*
 * beamsim_io.h - beamsim's I/O thread, off the simulation loop, over the project's transport
 * interface (lcmtypes/transport/sb_transport.h: any LCM URL, or shm://NAME).
 *
 * The loop never calls the transport. This thread receives actuator commands, decodes and validates
 * them (schema, source id, channel count, finite volts), stamps their arrival on CLOCK_MONOTONIC
 * and hands them to the loop through a lock-free ring (beamsim_io_pop_cmd, beamsim_io_wait_cmd to
 * sleep until one arrives, always with a timeout). The loop hands pre-encoded messages (sensor batches or
 * samples, truth) back through a second ring (beamsim_io_publish, which never blocks longer than
 * its wait argument); this thread publishes them in order, taking the commands that came between
 * two messages (a lockstep plant that does not wait keeps that ring full). It also calls an
 * optional `tick` callback about once a second (progress reports and the warnings about the
 * command channel's sources are printed from here, not from the loop).
 *
 * Direct publishing (`direct_publish`, the realtime loop): beamsim_io_publish hands the message to
 * the transport at once, from the calling thread, through a transport instance of its own that
 * nothing else uses (shm: lock-free, allocation-free; LCM: a publish-only instance, one sendmsg,
 * no lock shared with the receiving instance). That saves the hand-off to this thread (a futex
 * or eventfd wake-up, measured 40-120 us median on a 2-CPU VM) between the sample and the bus.
 * Only one thread may publish then; there is no pacing (min_gap_ns) and no outgoing ring.
 *
 * Direct receiving (`direct_receive`, the lockstep loop over shm:// without pacing): the loop's
 * own transport instance takes the commands, inside beamsim_io_wait_cmd and beamsim_io_pop_cmd, with
 * the same decoding, validation and arrival stamp; the wait polls the segment for up to spin_ns
 * before it sleeps on the doorbell. That saves the hand-off from this thread (a wake-up of each)
 * on every period; this thread then only watches the transport's health and calls `tick`.
 *
 * Ownership: beamsim_io_create copies the configuration strings; everything is freed by
 * beamsim_io_destroy, which first publishes whatever is still queued.
 */
#ifndef SMARTBEAM_PLANT_IO_H
#define SMARTBEAM_PLANT_IO_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "plant_model.h"

#ifdef __cplusplus
extern "C" {
#endif

#define BEAMSIM_IO_MAX_CHANNELS 4

typedef struct beamsim_cmd {
  uint64_t source;    /* the publisher's id (never 0): one controller per command channel */
  int64_t period;     /* k: to be held over [k tau, (k+1) tau) */
  int64_t answers;    /* the sensor period it was computed from (-1: none) */
  int64_t arrival_ns; /* CLOCK_MONOTONIC when this thread decoded it */
  int32_t flags;      /* smartbeam_actuator_cmd_t FLAG_* */
  int16_t n;          /* = m */
  double volts[PLANT_MAX_M];
} beamsim_cmd_t;

typedef struct beamsim_io_config {
  const char *url;         /* transport URL: udpm://, tcpq://, memq://, file:// (LCM) or shm://NAME */
  const char *cmd_channel; /* actuator commands in; NULL or "" = none (open loop) */
  int m;                   /* expected volts per command */
  size_t max_msg_bytes;    /* largest message the loop will publish */
  size_t out_slots;        /* outgoing ring capacity (rounded up to a power of two, >= 16) */
  int64_t min_gap_ns;      /* at least this long between two published messages (0 = none): a
                              burst faster than the receivers' LCM loops is lost in their UDP buffers */
  bool direct_publish;     /* beamsim_io_publish publishes from the caller's thread (one thread only) */
  bool direct_receive;     /* the loop receives the commands itself (beamsim_io_wait_cmd / pop_cmd) */
  int64_t spin_ns;         /* direct_receive over shm://: a wait polls this long before it sleeps */
  int64_t period_ns;       /* > 0: commands come once per period; this thread then waits near the
                              next (the last arrival + period: sb_rt_wait_step) so that it is awake
                              to take it */
  void (*tick)(void *user);/* called by the I/O thread about once a second; may be NULL */
  void *tick_user;
  atomic_int *stop_flag;   /* set to 1 when the transport is lost (may be NULL) */
} beamsim_io_config_t;

typedef struct beamsim_io_counters {
  int64_t received;       /* valid commands received */
  int64_t rejected;       /* undecodable, wrong schema, no source id, wrong channel count, non-finite volts */
  int64_t in_overflow;    /* commands dropped because the loop did not keep up */
  int64_t out_overflow;   /* messages dropped because the ring stayed full */
  int64_t published;      /* messages published */
  int64_t publish_errors; /* sb_tp_publish failures */
} beamsim_io_counters_t;

typedef struct beamsim_io beamsim_io_t;

/* Creates the transport, subscribes, starts the thread. NULL on failure (reason in err). */
beamsim_io_t *beamsim_io_create(const beamsim_io_config_t *cfg, char *err, size_t errlen);
/* Publishes everything queued, stops the thread, frees everything. NULL is a no-op. */
void beamsim_io_destroy(beamsim_io_t *io);
/* Registers an outgoing channel name (set-up only, before the loop). Returns its id or -1. */
int beamsim_io_add_channel(beamsim_io_t *io, const char *name);
/* Queues len bytes for channel id. Waits up to wait_ns (0: never) for room when the ring is
 * full; returns false (message dropped and counted) if there is still none. */
bool beamsim_io_publish(beamsim_io_t *io, int channel, const void *data, size_t len, int64_t wait_ns);
/* Sleeps until a command is queued or timeout_ns passes: 1 ready, 0 timeout, -1 interrupted
 * by a signal (the caller checks its stop flag and calls again). */
int beamsim_io_wait_cmd(beamsim_io_t *io, int64_t timeout_ns);
/* Non-blocking: copies the oldest queued command out. */
bool beamsim_io_pop_cmd(beamsim_io_t *io, beamsim_cmd_t *cmd);
/* Waits up to timeout_ns for the I/O thread to publish everything queued. true if it did. */
bool beamsim_io_flush(beamsim_io_t *io, int64_t timeout_ns);
void beamsim_io_get_counters(beamsim_io_t *io, beamsim_io_counters_t *c);
/* Whether the transport was lost (shm://: the segment truncated, removed, replaced, overwritten or
 * faulted; found by the I/O thread every 20 ms, or now), with the reason in why. Then the stop
 * flag was set: the loop ends as after SIGTERM, and the caller exits naming the cause. */
bool beamsim_io_lost(beamsim_io_t *io, char *why, size_t n);

/* Decodes and validates one actuator_cmd_t as the I/O thread does for every message received:
 * at most 64 KiB, the schema, a source id (!= 0), exactly m channels (0 <= m <= PLANT_MAX_M),
 * period >= 0, answers >= -1, finite volts. (Which source and which periods are applied is the
 * simulation loop's decision: beamsim.c.) 0 with *cmd filled (all but arrival_ns), or -1 (rejected, *cmd untouched). */
int beamsim_io_decode_cmd(const void *data, size_t len, int m, beamsim_cmd_t *cmd);

/* Clocks and sleeps (sb_rt_now_ns, sb_rt_utime, sb_rt_sleep_until, sb_rt_sleep_until_precise) and the real-time
 * set-up (SCHED_FIFO, mlockall, thread stacks): sb_rt.h, shared with beamctl. */

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_PLANT_IO_H */
