/*
 * ctl_decode.h - the controller's decoders of sensor messages, with their validation. They are
 * what the I/O thread (ctl_io.c) runs on every message received; exposed so that tests and the
 * fuzz harnesses (tests/fuzz) exercise exactly that code.
 */
#ifndef SMARTBEAM_CTL_DECODE_H
#define SMARTBEAM_CTL_DECODE_H

#include "ctl_io.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"

/* Decodes a sensor_batch_t straight into *in (period, nvalues, y scaled by in_scale, the echo,
 * deadline_ns = t0_ns + N dt_ns), allocating nothing. Accepts a batch of exactly N samples of p
 * channels for a period >= 0 with an echo of m finite volts and applied_period >= -1, or a start
 * request (period -1, no samples, an echo of 0 or m values), with the expected schema and no
 * trailing bytes. Returns 0 for an accepted message, -1 otherwise (then *in may be partly
 * written). */
int ctl_decode_batch(const void *buf, int len, int N, int p, int m, double in_scale, ctl_in_t *in);

/* Decodes a sensor_sample_t with the generated decoder (which allocates msg->volts and
 * msg->applied_volts) and checks the schema, the channel count (p), sample >= 0, and the echo:
 * nactuators = m, finite applied volts, applied_period >= -1. Returns 0 for an accepted message
 * (the caller then owns msg and frees it with smartbeam_sensor_sample_t_decode_cleanup), -1
 * otherwise (nothing to free). */
int ctl_decode_sample(const void *buf, int len, int p, int m, smartbeam_sensor_sample_t *msg);

#endif /* SMARTBEAM_CTL_DECODE_H */
