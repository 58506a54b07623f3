/*
 * plant_dist.h - the tip-force disturbance r(t) [N] as a pure function of the sub-interval index,
 * and the counter-based random numbers it (and the sensor noise) uses.
 *
 * The plant holds r constant over each sub-interval [j Delta, (j + 1) Delta), so that the exact
 * zero-order hold is exact for it too and CVODE sees a discontinuity only on the Delta grid:
 *   pulse    amplitude for j in [round(start / Delta), round((start + duration) / Delta)):
 *            the edges are rounded to the nearest Delta grid line (the paper's 10 N for 60 ms
 *            from t = 0 is exactly 600 sub-intervals of 0.1 ms);
 *   step     amplitude from j = round(start / Delta) on (for `duration`, default forever);
 *   impulse  amplitude over the single sub-interval j = round(start / Delta): an impulse of
 *            amplitude * Delta [N s] (a Dirac on the Delta grid);
 *   sine     amplitude sin(2 pi frequency (t_mid - start)) with t_mid = (j + 1/2) Delta, the
 *            sub-interval's midpoint, inside the window [start, start + duration);
 *   noise    band-limited Gaussian noise of RMS ~ amplitude and flat spectrum up to `bandwidth`:
 *            white Gaussian knots every h = 1 / (2 bandwidth) interpolated with a Hann-windowed
 *            sinc of +-PLANT_NOISE_TAPS knots, evaluated at t_mid inside the window;
 *   none     0.
 * Because every value is a function of (configuration, seed, j) only, any two runs with the same
 * options see the same disturbance, whatever the integrator, model or clock.
 */
#ifndef SMARTBEAM_PLANT_DIST_H
#define SMARTBEAM_PLANT_DIST_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
  PLANT_DIST_NONE = 0,
  PLANT_DIST_PULSE,
  PLANT_DIST_STEP,
  PLANT_DIST_IMPULSE,
  PLANT_DIST_SINE,
  PLANT_DIST_NOISE
} plant_dist_kind_t;

#define PLANT_NOISE_TAPS 16

/* The paper's disturbance: 10 N at the tip for the first 60 ms. */
#define PLANT_DIST_DEFAULT_AMPLITUDE_N 10.0
#define PLANT_DIST_DEFAULT_PULSE_S 0.060
#define PLANT_DIST_DEFAULT_FREQUENCY_HZ 110.0  /* near the first mode */
#define PLANT_DIST_DEFAULT_BANDWIDTH_HZ 1000.0

typedef struct plant_dist_config {
  plant_dist_kind_t kind;
  double amplitude_n;  /* N (noise: RMS) */
  double start_s;      /* >= 0 */
  double duration_s;   /* > 0 or INFINITY; pulse default PLANT_DIST_DEFAULT_PULSE_S */
  double frequency_hz; /* sine */
  double bandwidth_hz; /* noise, 0 < bandwidth <= 1 / (2 Delta) */
  uint64_t seed;
} plant_dist_config_t;

typedef struct plant_dist {
  plant_dist_config_t cfg;
  double delta_s;
  int64_t j_on, j_off; /* active sub-intervals [j_on, j_off); j_off = INT64_MAX: forever */
  double h_s;          /* noise knot spacing */
  double norm;         /* noise kernel normalisation (RMS = amplitude) */
} plant_dist_t;

/* The paper's pulse. */
void plant_dist_config_default(plant_dist_config_t *cfg);
/* Validates cfg for sub-intervals of delta_s and fills d. 0, or -1 with the message in err. */
int plant_dist_init(plant_dist_t *d, const plant_dist_config_t *cfg, double delta_s, char *err, size_t errlen);
/* Tip force held over sub-interval j (>= 0) [N]. */
double plant_dist_force(const plant_dist_t *d, int64_t j);
/* Mean tip force over sub-intervals [j0, j0 + n) [N]. */
double plant_dist_mean(const plant_dist_t *d, int64_t j0, int n);
const char *plant_dist_kind_name(plant_dist_kind_t k);
/* "pulse", "step", ... -> kind; -1 if unknown. */
int plant_dist_kind_parse(const char *s);

/* Counter-based random numbers (splitmix64 finaliser): the same (seed, stream, index) always
 * gives the same value, in any order. */
uint64_t plant_rng_u64(uint64_t seed, uint64_t stream, uint64_t index);
/* Uniform in (0, 1). */
double plant_rng_uniform(uint64_t seed, uint64_t stream, uint64_t index);
/* Standard normal (Box-Muller on two uniforms of the same index). */
double plant_rng_gauss(uint64_t seed, uint64_t stream, uint64_t index);

#define PLANT_RNG_STREAM_DISTURBANCE 1u
#define PLANT_RNG_STREAM_SENSOR 2u

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_PLANT_DIST_H */
