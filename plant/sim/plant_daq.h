/*
 * plant_daq.h - what the data-acquisition hardware does to the signals: sensor noise and ADC
 * quantisation on the way in, the actuator voltage limit on the way out. Pure functions, no I/O.
 *
 * Sensor noise is white Gaussian, standard deviation noise_v [V], independent per sample and
 * channel, drawn from the counter-based generator of plant_dist.h with (seed, sample, channel): a
 * run is reproducible from its seed. The ADC is a mid-tread quantiser of `bits` bits over
 * [-range, +range) V: step q = 2 range / 2^bits, code = round(y / q) clipped to
 * [-2^(bits-1), 2^(bits-1) - 1], y = code q. Noise is added before quantisation.
 */
#ifndef SMARTBEAM_PLANT_DAQ_H
#define SMARTBEAM_PLANT_DAQ_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PLANT_ADC_MAX_BITS 32
#define PLANT_ADC_DEFAULT_RANGE_V 10.0

typedef struct plant_daq_config {
  double noise_v;     /* sensor noise standard deviation [V], 0 = none */
  int adc_bits;       /* 0 = no quantisation, else 1..PLANT_ADC_MAX_BITS */
  double adc_range_v; /* full scale +-range [V] */
  uint64_t seed;
} plant_daq_config_t;

/* 0, or -1 with the message in err (names the option). */
int plant_daq_check(const plant_daq_config_t *c, char *err, size_t errlen);
/* Adds noise to and quantises the p channels of global sample `sample` in place. Returns how
 * many channels hit the ADC's full scale. */
int plant_daq_sample(const plant_daq_config_t *c, int64_t sample, double *y, int p);
/* One ADC conversion; *clipped (may be NULL) is set when v was outside the range. */
double plant_adc_quantise(int bits, double range_v, double v, bool *clipped);
/* out[i] = in[i] clamped to [-limit, limit] (limit = INFINITY: none). Returns how many were
 * clamped. in and out may alias. in must be finite. */
int plant_clamp_volts(const double *in, double *out, int m, double limit_v);

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_PLANT_DAQ_H */
