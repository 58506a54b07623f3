/*
 * sb_wire - the project's messages on the wire, without allocation: decoders that read a message
 * into caller-provided arrays (the generated lcm-gen decoders malloc every array, and leave it
 * allocated when a message is cut short), and the one encoder of the command both of beamctl's
 * threads publish. The controller's and the plant's I/O threads and the fuzz harnesses use these,
 * through this header.
 *
 * A decoder returns 0 and fills *h and the arrays, or -1: another type (fingerprint), a message
 * cut short, a count below 0 or above the array given, or bytes left over after the message (a
 * valid message of this type is exactly its encoding). Nothing is validated beyond the encoding:
 * schema, ranges and finiteness are the caller's rules. On -1 the outputs may be partly written.
 */
#ifndef SMARTBEAM_SB_WIRE_H
#define SMARTBEAM_SB_WIRE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* smartbeam_sensor_batch_t without its two arrays (volts: nvalues; applied_volts: nactuators). */
typedef struct sb_wire_batch {
  int16_t schema;
  int64_t utime, period, first_sample, t0_ns;
  int32_t dt_ns;
  int16_t nsamples, nchannels;
  int32_t nvalues;
  int64_t applied_period;
  int32_t applied_flags;
  int16_t nactuators;
  int8_t latch_periods;
} sb_wire_batch_t;

/* smartbeam_sensor_sample_t without its two arrays (volts: nchannels; applied_volts: nactuators). */
typedef struct sb_wire_sample {
  int16_t schema;
  int64_t utime, sample, t_ns;
  int16_t nchannels;
  int64_t applied_period;
  int32_t applied_flags;
  int16_t nactuators;
  int8_t latch_periods;
} sb_wire_sample_t;

/* smartbeam_actuator_cmd_t without its array (volts: nchannels). */
typedef struct sb_wire_cmd {
  int16_t schema;
  int64_t utime, source, period, answers;
  int32_t flags;
  int16_t nchannels;
} sb_wire_cmd_t;

int sb_wire_decode_batch(const void *buf, size_t len, sb_wire_batch_t *h, double *volts, int max_volts,
                         double *applied, int max_applied);
int sb_wire_decode_sample(const void *buf, size_t len, sb_wire_sample_t *h, double *volts, int max_volts,
                          double *applied, int max_applied);
int sb_wire_decode_cmd(const void *buf, size_t len, sb_wire_cmd_t *h, double *volts, int max_volts);

/* Encodes an actuator_cmd_t (schema SCHEMA, utime now) into buf: its length, or -1 if cap is too
 * small. */
int sb_wire_encode_cmd(void *buf, size_t cap, int64_t source, int64_t period, int64_t answers, int32_t flags,
                       int nchannels, const double *volts);

#ifdef __cplusplus
}
#endif

#endif
