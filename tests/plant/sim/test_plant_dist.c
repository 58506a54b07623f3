/*
 * test_plant_dist - disturbances, counter-based random numbers and the DAQ effects (sensor
 * noise, ADC quantisation, actuator clamp), against hand-computed values and statistics with
 * stated tolerances. Needs no model: Delta = 0.1 ms as in the default configuration.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "plant_daq.h"
#include "plant_dist.h"

#define DELTA 1e-4

static plant_dist_t make(plant_dist_kind_t kind, double amp, double start, double dur) {
  plant_dist_config_t c;
  plant_dist_config_default(&c);
  c.kind = kind;
  c.amplitude_n = amp;
  c.start_s = start;
  c.duration_s = dur;
  plant_dist_t d;
  char err[256];
  if (plant_dist_init(&d, &c, DELTA, err, sizeof err)) fail_msg("%s", err);
  return d;
}

static void test_default_is_the_papers_pulse(void **st) {
  (void)st;
  plant_dist_config_t c;
  plant_dist_config_default(&c);
  plant_dist_t d;
  char err[256];
  assert_int_equal(plant_dist_init(&d, &c, DELTA, err, sizeof err), 0);
  assert_int_equal(c.kind, PLANT_DIST_PULSE);
  double impulse = 0;
  for (int64_t j = 0; j < 2000; ++j) {
    const double r = plant_dist_force(&d, j);
    assert_true(r == (j < 600 ? 10.0 : 0.0)); /* 60 ms = 600 sub-intervals of 0.1 ms, exactly */
    impulse += r * DELTA;
  }
  assert_true(fabs(impulse - 0.6) < 1e-12); /* 10 N x 60 ms */
  assert_true(plant_dist_mean(&d, 590, 10) == 10.0);
  assert_true(plant_dist_mean(&d, 595, 10) == 5.0);
}

static void test_edges_round_to_grid(void **st) {
  (void)st;
  /* 0.12 ms rounds to 1 Delta, 0.16 ms to 2 (round half away: 0.25 ms -> 3) */
  plant_dist_t d = make(PLANT_DIST_PULSE, 2.0, 0.00012, 0.0004); /* edges at 1.2 and 5.2 Delta -> [1, 5) */
  assert_int_equal(d.j_on, 1);
  assert_int_equal(d.j_off, 5);
  assert_true(plant_dist_force(&d, 0) == 0 && plant_dist_force(&d, 1) == 2 && plant_dist_force(&d, 4) == 2 &&
              plant_dist_force(&d, 5) == 0);
  d = make(PLANT_DIST_STEP, -3.0, 0.5, INFINITY);
  assert_true(plant_dist_force(&d, 4999) == 0 && plant_dist_force(&d, 5000) == -3 && plant_dist_force(&d, 100000000) == -3);
  d = make(PLANT_DIST_STEP, 1.0, 0.0, 0.01); /* a step may also end */
  assert_true(plant_dist_force(&d, 99) == 1 && plant_dist_force(&d, 100) == 0);
  d = make(PLANT_DIST_IMPULSE, 50.0, 0.01, INFINITY); /* one sub-interval, whatever the duration */
  double impulse = 0;
  for (int64_t j = 0; j < 1000; ++j) impulse += plant_dist_force(&d, j) * DELTA;
  assert_true(plant_dist_force(&d, 100) == 50.0 && plant_dist_force(&d, 101) == 0);
  assert_true(fabs(impulse - 50.0 * DELTA) < 1e-15);
  d = make(PLANT_DIST_NONE, 10, 0, INFINITY);
  assert_true(plant_dist_force(&d, 0) == 0);
}

static void test_sine(void **st) {
  (void)st;
  plant_dist_config_t c;
  plant_dist_config_default(&c);
  c.kind = PLANT_DIST_SINE;
  c.amplitude_n = 4.0;
  c.frequency_hz = 100.0;
  c.start_s = 0.001;
  c.duration_s = INFINITY;
  plant_dist_t d;
  char err[256];
  assert_int_equal(plant_dist_init(&d, &c, DELTA, err, sizeof err), 0);
  assert_true(plant_dist_force(&d, 9) == 0.0);
  for (int64_t j = 10; j < 200; ++j) /* the value at the sub-interval's midpoint */
    assert_true(fabs(plant_dist_force(&d, j) - 4.0 * sin(2 * M_PI * 100.0 * ((j + 0.5) * DELTA - 0.001))) < 1e-12);
  assert_true(fabs(plant_dist_mean(&d, 10, 1000)) < 1e-12); /* ten whole cycles */
}

static void test_noise(void **st) {
  (void)st;
  plant_dist_config_t c;
  plant_dist_config_default(&c);
  c.kind = PLANT_DIST_NOISE;
  c.amplitude_n = 2.0;
  c.bandwidth_hz = 500.0;
  c.duration_s = INFINITY;
  c.seed = 42;
  plant_dist_t d, d2;
  char err[256];
  assert_int_equal(plant_dist_init(&d, &c, DELTA, err, sizeof err), 0);
  const int64_t n = 100000; /* 10 s */
  double s = 0, s2 = 0, ds2 = 0, prev = 0;
  for (int64_t j = 0; j < n; ++j) {
    const double r = plant_dist_force(&d, j);
    s += r;
    s2 += r * r;
    if (j) ds2 += (r - prev) * (r - prev);
    prev = r;
  }
  const double mean = s / n, rms = sqrt(s2 / n - mean * mean);
  /* flat spectrum up to B: var(dr) / var(r) = (2 pi B Delta)^2 / 3 for small B Delta */
  const double ratio = ds2 / (n - 1) / (rms * rms), flat = pow(2 * M_PI * 500.0 * DELTA, 2) / 3;
  printf("  noise: RMS %.4f N (amplitude 2, tolerance 5%%), mean %.4f N, derivative variance ratio %.4f vs %.4f for a "
         "flat band to 500 Hz (tolerance 10%%)\n", rms, mean, ratio, flat);
  assert_true(fabs(rms - 2.0) < 0.1);
  assert_true(fabs(mean) < 0.1);
  assert_true(fabs(ratio / flat - 1) < 0.1);
  /* little power above the band: Goertzel at 1.5..3 B against 0.2..0.8 B */
  double in_band = 0, out_band = 0;
  const int64_t L = 20000;
  for (int k = 0; k < 8; ++k) {
    for (int side = 0; side < 2; ++side) {
      const double f = side ? 750.0 + 100.0 * k : 100.0 + 50.0 * k, w = 2 * M_PI * f * DELTA;
      double s1 = 0, s0 = 0;
      for (int64_t j = 0; j < L; ++j) {
        const double sn = plant_dist_force(&d, j) + 2 * cos(w) * s1 - s0;
        s0 = s1;
        s1 = sn;
      }
      const double pw = s1 * s1 + s0 * s0 - 2 * cos(w) * s1 * s0;
      if (side) out_band += pw;
      else in_band += pw;
    }
  }
  printf("  noise: power at 750..1450 Hz / power at 100..450 Hz = %.2e (allowed 1e-3)\n", out_band / in_band);
  assert_true(out_band / in_band < 1e-3);
  /* reproducible: the same seed gives the same values in any order, another seed others */
  assert_int_equal(plant_dist_init(&d2, &c, DELTA, err, sizeof err), 0);
  for (int64_t j = 5000; j >= 0; j -= 7) assert_true(plant_dist_force(&d, j) == plant_dist_force(&d2, j));
  c.seed = 43;
  assert_int_equal(plant_dist_init(&d2, &c, DELTA, err, sizeof err), 0);
  int same = 0;
  for (int64_t j = 0; j < 1000; ++j) same += plant_dist_force(&d, j) == plant_dist_force(&d2, j);
  assert_true(same < 5);
}

static void test_refusals(void **st) {
  (void)st;
  plant_dist_config_t c;
  plant_dist_t d;
  char err[256];
  plant_dist_config_default(&c);
  c.duration_s = 0.00004; /* < Delta / 2: vanishes on the grid */
  assert_int_equal(plant_dist_init(&d, &c, DELTA, err, sizeof err), -1);
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "shorter than half a sub-interval"));
  plant_dist_config_default(&c);
  c.kind = PLANT_DIST_SINE;
  c.frequency_hz = 6000; /* above 1 / (2 Delta) = 5 kHz */
  assert_int_equal(plant_dist_init(&d, &c, DELTA, err, sizeof err), -1);
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "--dist-frequency 6000: expected 0 < f <= 5000 Hz"));
  plant_dist_config_default(&c);
  c.kind = PLANT_DIST_NOISE;
  c.bandwidth_hz = 0;
  assert_int_equal(plant_dist_init(&d, &c, DELTA, err, sizeof err), -1);
  assert_non_null(strstr(err, "--dist-bandwidth 0"));
  plant_dist_config_default(&c);
  c.start_s = -1;
  assert_int_equal(plant_dist_init(&d, &c, DELTA, err, sizeof err), -1);
  assert_non_null(strstr(err, "--dist-start -1"));
  plant_dist_config_default(&c);
  c.amplitude_n = NAN;
  assert_int_equal(plant_dist_init(&d, &c, DELTA, err, sizeof err), -1);
  assert_non_null(strstr(err, "--dist-amplitude"));
  plant_dist_config_default(&c);
  c.duration_s = -2;
  assert_int_equal(plant_dist_init(&d, &c, DELTA, err, sizeof err), -1);
  assert_non_null(strstr(err, "--dist-duration -2"));
  assert_int_equal(plant_dist_kind_parse("sine"), PLANT_DIST_SINE);
  assert_int_equal(plant_dist_kind_parse("Sine"), -1);
}

static void test_rng(void **st) {
  (void)st;
  const int n = 200000;
  double s = 0, s2 = 0, g = 0, g2 = 0, g4 = 0;
  for (int i = 0; i < n; ++i) {
    const double u = plant_rng_uniform(7, 1, (uint64_t)i);
    assert_true(u > 0 && u < 1);
    s += u;
    s2 += u * u;
    const double z = plant_rng_gauss(7, 2, (uint64_t)i);
    g += z;
    g2 += z * z;
    g4 += z * z * z * z;
  }
  printf("  uniform mean %.4f var %.5f; gauss mean %.4f var %.4f kurtosis %.3f\n", s / n, s2 / n - (s / n) * (s / n),
         g / n, g2 / n, g4 / n / ((g2 / n) * (g2 / n)));
  assert_true(fabs(s / n - 0.5) < 0.005);
  assert_true(fabs(s2 / n - (s / n) * (s / n) - 1.0 / 12) < 0.002);
  assert_true(fabs(g / n) < 0.01 && fabs(g2 / n - 1) < 0.02 && fabs(g4 / n / ((g2 / n) * (g2 / n)) - 3) < 0.1);
  assert_true(plant_rng_u64(1, 2, 3) == plant_rng_u64(1, 2, 3));
  assert_true(plant_rng_u64(1, 2, 3) != plant_rng_u64(1, 3, 3));
  assert_true(plant_rng_u64(1, 2, 3) != plant_rng_u64(2, 2, 3));
}

static void test_adc(void **st) {
  (void)st;
  const double q = 20.0 / 65536; /* 16 bits over +-10 V */
  bool clip;
  assert_true(plant_adc_quantise(16, 10.0, 0.0, &clip) == 0.0 && !clip);
  assert_true(plant_adc_quantise(16, 10.0, 0.4 * q, &clip) == 0.0);
  assert_true(plant_adc_quantise(16, 10.0, 0.6 * q, &clip) == q);
  assert_true(plant_adc_quantise(16, 10.0, -1.6 * q, &clip) == -2 * q);
  assert_true(plant_adc_quantise(16, 10.0, 12.0, &clip) == 10.0 - q && clip);
  assert_true(plant_adc_quantise(16, 10.0, -12.0, &clip) == -10.0 && clip);
  /* the quantisation error is uniform in +-q/2 */
  double emax = 0;
  for (int i = 0; i < 10000; ++i) {
    const double v = -9.9 + 19.8 * i / 9999.0;
    emax = fmax(emax, fabs(plant_adc_quantise(16, 10.0, v, NULL) - v));
  }
  assert_true(emax <= q / 2 * (1 + 1e-12));
  plant_daq_config_t c = {.noise_v = 0, .adc_bits = 12, .adc_range_v = 1.0, .seed = 3};
  double y[2] = {0.3, 5.0};
  assert_int_equal(plant_daq_sample(&c, 0, y, 2), 1); /* the second channel is at full scale */
  assert_true(fabs(y[0] - 0.3) <= 1.0 / 4096);
  char err[128];
  c.adc_bits = 40;
  assert_int_equal(plant_daq_check(&c, err, sizeof err), -1);
  assert_non_null(strstr(err, "--adc-bits 40"));
  c.adc_bits = 12;
  c.adc_range_v = 0;
  assert_int_equal(plant_daq_check(&c, err, sizeof err), -1);
  assert_non_null(strstr(err, "--adc-range 0"));
  c.adc_range_v = 1;
  c.noise_v = -1;
  assert_int_equal(plant_daq_check(&c, err, sizeof err), -1);
  assert_non_null(strstr(err, "--sensor-noise -1"));
}

static void test_sensor_noise(void **st) {
  (void)st;
  const plant_daq_config_t c = {.noise_v = 0.01, .adc_bits = 0, .adc_range_v = 10, .seed = 5};
  const int n = 50000;
  double s[2] = {0}, s2[2] = {0}, cross = 0;
  for (int j = 0; j < n; ++j) {
    double y[2] = {1.0, -1.0};
    plant_daq_sample(&c, j, y, 2);
    for (int i = 0; i < 2; ++i) {
      s[i] += y[i];
      s2[i] += y[i] * y[i];
    }
    cross += (y[0] - 1.0) * (y[1] + 1.0);
  }
  for (int i = 0; i < 2; ++i) {
    const double m = s[i] / n, sd = sqrt(s2[i] / n - m * m);
    printf("  sensor noise channel %d: mean %.5f, standard deviation %.5f V (0.01 V, tolerance 3%%)\n", i, m, sd);
    assert_true(fabs(sd - 0.01) < 3e-4);
  }
  assert_true(fabs(cross / n) < 1e-5 * 3); /* channels independent */
  double a[2] = {1, 1}, b[2] = {1, 1};
  plant_daq_sample(&c, 123, a, 2);
  plant_daq_sample(&c, 123, b, 2);
  assert_true(a[0] == b[0] && a[1] == b[1]); /* a pure function of (seed, sample, channel) */
}

static void test_clamp(void **st) {
  (void)st;
  const double in[4] = {-250, -200, 199.5, 1e9};
  double out[4];
  assert_int_equal(plant_clamp_volts(in, out, 4, 200.0), 2);
  assert_true(out[0] == -200 && out[1] == -200 && out[2] == 199.5 && out[3] == 200);
  assert_int_equal(plant_clamp_volts(in, out, 4, INFINITY), 0);
  assert_true(out[3] == 1e9);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_default_is_the_papers_pulse), cmocka_unit_test(test_edges_round_to_grid),
      cmocka_unit_test(test_sine),    cmocka_unit_test(test_noise),        cmocka_unit_test(test_refusals),
      cmocka_unit_test(test_rng),     cmocka_unit_test(test_adc),          cmocka_unit_test(test_sensor_noise),
      cmocka_unit_test(test_clamp),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
