/*
 * ctl_decode.h - the controller's decoders of sensor messages, with their validation. They are
 * what the I/O thread (ctl_io.c) runs on every message received; exposed so that tests and the
 * fuzz harnesses (tests/fuzz) exercise exactly that code.
 */
#ifndef SMARTBEAM_CTL_DECODE_H
#define SMARTBEAM_CTL_DECODE_H

#include "ctl_io.h"
#include "sb_wire.h"

/* One sensor_sample_t as decoded (sb_wire, no allocation). */
typedef struct ctl_sample {
  sb_wire_sample_t h;
  double volts[MROF_MAX_P];         /* h.nchannels used */
  double applied_volts[MROF_MAX_M]; /* h.nactuators used */
} ctl_sample_t;

/* Decodes a sensor_batch_t straight into *in (period, nvalues, y scaled by in_scale, the echo,
 * deadline_ns = t0_ns + N dt_ns), allocating nothing. Accepts a batch of exactly N samples of p
 * channels for a period >= 0 with an echo of m finite volts and applied_period >= -1, or a start
 * request (period -1, no samples, an echo of 0 or m values), with the expected schema and no
 * trailing bytes. Returns 0 for an accepted message, -1 otherwise (then *in may be partly
 * written). */
int ctl_decode_batch(const void *buf, int len, int N, int p, int m, double in_scale, ctl_in_t *in);

/* Decodes a sensor_sample_t into *msg, allocating nothing, and checks the schema, the channel
 * count (p), 0 <= sample <= CTL_MAX_INDEX, and the echo: nactuators = m, finite applied volts,
 * applied_period >= -1. Returns 0 for an accepted message, -1 otherwise. */
int ctl_decode_sample(const void *buf, int len, int p, int m, ctl_sample_t *msg);

/* An instance without transport or thread (ctl_io_create_detached): each message is handed to
 * ctl_io_feed, which runs the I/O thread's handler for the configured input (batches or samples)
 * and its hand-over, as after a read of the transport; the periods come out of
 * ctl_io_pop_input and the counts out of ctl_io_get_counters. For tests and the fuzz harnesses:
 * the same code as a running beamctl's, on input they choose. */
ctl_io_t *ctl_io_create_detached(const ctl_io_config_t *cfg, char *err, size_t errlen);
void ctl_io_feed(ctl_io_t *io, const void *data, size_t len);

#endif /* SMARTBEAM_CTL_DECODE_H */
