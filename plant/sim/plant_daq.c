#include "plant_daq.h"

#include <math.h>
#include <stdio.h>

#include "plant_dist.h"

int plant_daq_check(const plant_daq_config_t *c, char *err, size_t errlen) {
  if (!(c->noise_v >= 0) || !isfinite(c->noise_v)) {
    if (err && errlen) (void)snprintf(err, errlen, "--sensor-noise %g: expected a finite standard deviation >= 0 V", c->noise_v);
    return -1;
  }
  if (c->adc_bits < 0 || c->adc_bits > PLANT_ADC_MAX_BITS) {
    if (err && errlen) (void)snprintf(err, errlen, "--adc-bits %d: expected 0 (off) or 1..%d", c->adc_bits, PLANT_ADC_MAX_BITS);
    return -1;
  }
  if (!(c->adc_range_v > 0) || !isfinite(c->adc_range_v)) {
    if (err && errlen) (void)snprintf(err, errlen, "--adc-range %g: expected a finite full scale > 0 V", c->adc_range_v);
    return -1;
  }
  return 0;
}

double plant_adc_quantise(int bits, double range, double v, bool *clipped) {
  const double half = ldexp(1.0, bits - 1), q = range / half;
  double code = floor(v / q + 0.5);
  bool clip = false;
  if (code > half - 1) {
    code = half - 1;
    clip = true;
  } else if (code < -half) {
    code = -half;
    clip = true;
  }
  if (clipped) *clipped = clip;
  return code * q;
}

int plant_daq_sample(const plant_daq_config_t *c, int64_t sample, double *y, int p) {
  int clipped = 0;
  for (int i = 0; i < p; ++i) {
    double v = y[i];
    if (c->noise_v > 0) v += c->noise_v * plant_rng_gauss(c->seed, PLANT_RNG_STREAM_SENSOR, (uint64_t)sample * (uint64_t)p + (uint64_t)i);
    if (c->adc_bits > 0) {
      bool clip;
      v = plant_adc_quantise(c->adc_bits, c->adc_range_v, v, &clip);
      clipped += clip;
    }
    y[i] = v;
  }
  return clipped;
}

int plant_clamp_volts(const double *in, double *out, int m, double limit) {
  int n = 0;
  for (int i = 0; i < m; ++i) {
    double v = in[i];
    if (v > limit) {
      v = limit;
      ++n;
    } else if (v < -limit) {
      v = -limit;
      ++n;
    }
    out[i] = v;
  }
  return n;
}
