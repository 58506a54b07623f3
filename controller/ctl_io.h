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
 * Start request: a sensor_batch_t with period = -1 and no samples asks for u(0) (lockstep).
 *
 * Direct path (shm:// with batched input): the control thread itself waits on the shared-memory
 * ring (ctl_io_wait_input, with its timeout), decodes without allocating, and publishes each
 * command from ctl_io_push_output (lock-free); only the status goes through this thread. It
 * saves two thread hand-offs per period. LCM URLs and per-sample input always use this thread.
 */
#ifndef SMARTBEAM_CTL_IO_H
#define SMARTBEAM_CTL_IO_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mrof_gains.h"

typedef struct ctl_in {
  int64_t period;      /* k of the samples ([k tau, (k+1) tau)); -1 = start request */
  int64_t arrival_ns;  /* CLOCK_MONOTONIC when the period became complete */
  int32_t nvalues;     /* N * p (0 for a start request) */
  double y[MROF_MAX_NP]; /* conditioned sensor volts, sample-major, scaled by in_scale */
} ctl_in_t;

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
  int64_t periods, rejected, missed, saturated, faults;
  int32_t wake_latency_ns, compute_ns;
  bool cmd_published;  /* set by ctl_io_push_output when the command already went out directly */
} ctl_out_t;

typedef struct ctl_io_config {
  const char *url;             /* LCM provider URL */
  const char *sensor_channel;  /* batch or per-sample channel */
  const char *cmd_channel;
  const char *status_channel;  /* NULL or "" = no status messages */
  bool per_sample;             /* sensor_sample_t (one per Delta) instead of sensor_batch_t */
  int N, p;                    /* expected samples per period and channels */
  double in_scale;             /* conditioned volts per received volt */
} ctl_io_config_t;

typedef struct ctl_io_counters {
  int64_t rejected_msgs;       /* undecodable, wrong schema, wrong sizes */
  int64_t dropped_samples;     /* per-sample: samples missing from a period that was abandoned */
  int64_t duplicate_samples;   /* per-sample: samples received twice */
  int64_t stale_samples;       /* per-sample: samples of a period already closed */
  int64_t input_overflow;      /* periods dropped because the loop did not keep up */
  int64_t output_overflow;     /* commands or status dropped because this thread did not keep up */
  int64_t lost_messages;       /* transport: lost before decoding (shm ring overrun, dead writer) */
} ctl_io_counters_t;

typedef struct ctl_io ctl_io_t;

/* Creates the LCM instance, subscribes and starts the thread. NULL on failure (reason in err). */
ctl_io_t *ctl_io_create(const ctl_io_config_t *cfg, char *err, size_t errlen);
/* Publishes every queued output, stops the thread, frees everything. NULL is a no-op. */
void ctl_io_destroy(ctl_io_t *io);
/* Sleeps until an input period is queued or timeout_ns passes. 1 input ready, 0 timeout,
 * -1 interrupted by a signal. */
int ctl_io_wait_input(ctl_io_t *io, int64_t timeout_ns);
/* Non-blocking: copies the oldest queued input period out. */
bool ctl_io_pop_input(ctl_io_t *io, ctl_in_t *in);
/* Non-blocking: queues a command (and its status) for publication; false if the ring is full. */
bool ctl_io_push_output(ctl_io_t *io, const ctl_out_t *out);
void ctl_io_get_counters(ctl_io_t *io, ctl_io_counters_t *c);

#endif /* SMARTBEAM_CTL_IO_H */
