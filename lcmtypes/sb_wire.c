#include "sb_wire.h"

#include <lcm/lcm_coretypes.h>

#include "sb_rt.h"

#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"

/* The fields in the order of the .lcm definition, with LCM's own primitives (lcm_coretypes.h),
 * which is what the generated decoders run, minus their mallocs. */
#define GET(type, ptr, count)                                                                    \
  do {                                                                                           \
    const int n_ = __##type##_decode_array(buf, pos, (int)len - pos, (ptr), (count));            \
    if (n_ < 0) return -1;                                                                       \
    pos += n_;                                                                                   \
  } while (0)
#define ARRAY(ptr, count, max)                                \
  do {                                                        \
    if ((count) < 0 || (count) > (max)) return -1;            \
    GET(double, ptr, count);                                  \
  } while (0)

/* The echo and the contract that end both sensor messages (same fields, same order). */
#define ECHO_TAIL(h)                                   \
  do {                                                 \
    GET(int64_t, &(h)->applied_period, 1);             \
    GET(int32_t, &(h)->applied_flags, 1);              \
    GET(int16_t, &(h)->nactuators, 1);                 \
    ARRAY(applied, (h)->nactuators, max_applied);      \
    GET(int8_t, &(h)->latch_periods, 1);               \
  } while (0)

static int begin(const void *buf, size_t len, int64_t hash, int *pos_out) {
  if (len > 1 << 24) return -1;
  int pos = 0;
  int64_t h;
  GET(int64_t, &h, 1);
  if (h != hash) return -1;
  *pos_out = pos;
  return 0;
}

int sb_wire_decode_batch(const void *buf, size_t len, sb_wire_batch_t *h, double *volts, int max_volts,
                         double *applied, int max_applied) {
  int pos;
  if (begin(buf, len, __smartbeam_sensor_batch_t_get_hash(), &pos)) return -1;
  GET(int16_t, &h->schema, 1);
  GET(int64_t, &h->utime, 1);
  GET(int64_t, &h->period, 1);
  GET(int64_t, &h->first_sample, 1);
  GET(int64_t, &h->t0_ns, 1);
  GET(int32_t, &h->dt_ns, 1);
  GET(int16_t, &h->nsamples, 1);
  GET(int16_t, &h->nchannels, 1);
  GET(int32_t, &h->nvalues, 1);
  ARRAY(volts, h->nvalues, max_volts);
  ECHO_TAIL(h);
  return pos == (int)len ? 0 : -1;
}

int sb_wire_decode_sample(const void *buf, size_t len, sb_wire_sample_t *h, double *volts, int max_volts,
                          double *applied, int max_applied) {
  int pos;
  if (begin(buf, len, __smartbeam_sensor_sample_t_get_hash(), &pos)) return -1;
  GET(int16_t, &h->schema, 1);
  GET(int64_t, &h->utime, 1);
  GET(int64_t, &h->sample, 1);
  GET(int64_t, &h->t_ns, 1);
  GET(int16_t, &h->nchannels, 1);
  ARRAY(volts, h->nchannels, max_volts);
  ECHO_TAIL(h);
  return pos == (int)len ? 0 : -1;
}

int sb_wire_decode_cmd(const void *buf, size_t len, sb_wire_cmd_t *h, double *volts, int max_volts) {
  int pos;
  if (begin(buf, len, __smartbeam_actuator_cmd_t_get_hash(), &pos)) return -1;
  GET(int16_t, &h->schema, 1);
  GET(int64_t, &h->utime, 1);
  GET(int64_t, &h->source, 1);
  GET(int64_t, &h->period, 1);
  GET(int64_t, &h->answers, 1);
  GET(int32_t, &h->flags, 1);
  GET(int16_t, &h->nchannels, 1);
  ARRAY(volts, h->nchannels, max_volts);
  return pos == (int)len ? 0 : -1;
}

int sb_wire_encode_cmd(void *buf, size_t cap, int64_t source, int64_t period, int64_t answers, int32_t flags,
                       int nchannels, const double *volts) {
  const smartbeam_actuator_cmd_t cmd = {.schema = SMARTBEAM_ACTUATOR_CMD_T_SCHEMA, .utime = sb_rt_utime(),
                                        .source = source, .period = period, .answers = answers, .flags = flags,
                                        .nchannels = (int16_t)nchannels, .volts = (double *)volts};
  return smartbeam_actuator_cmd_t_encode(buf, 0, cap > 1 << 24 ? 1 << 24 : (int)cap, &cmd);
}
