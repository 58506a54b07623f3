#include "plant_dist.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static const char *const kind_names[] = {"none", "pulse", "step", "impulse", "sine", "noise"};

const char *plant_dist_kind_name(plant_dist_kind_t k) {
  return (unsigned)k < sizeof kind_names / sizeof kind_names[0] ? kind_names[k] : "?";
}

int plant_dist_kind_parse(const char *s) {
  for (size_t i = 0; i < sizeof kind_names / sizeof kind_names[0]; ++i)
    if (!strcmp(s, kind_names[i])) return (int)i;
  return -1;
}

void plant_dist_config_default(plant_dist_config_t *c) {
  *c = (plant_dist_config_t){.kind = PLANT_DIST_PULSE, .amplitude_n = PLANT_DIST_DEFAULT_AMPLITUDE_N, .start_s = 0,
                             .duration_s = PLANT_DIST_DEFAULT_PULSE_S, .frequency_hz = PLANT_DIST_DEFAULT_FREQUENCY_HZ,
                             .bandwidth_hz = PLANT_DIST_DEFAULT_BANDWIDTH_HZ, .seed = 1};
}

/* ---- random numbers ---- */

static uint64_t mix(uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

uint64_t plant_rng_u64(uint64_t seed, uint64_t stream, uint64_t index) {
  uint64_t h = mix(seed);
  h = mix(h ^ (stream * 0xD1B54A32D192ED03ull));
  return mix(h ^ index);
}

double plant_rng_uniform(uint64_t seed, uint64_t stream, uint64_t index) {
  return ((double)(plant_rng_u64(seed, stream, index) >> 11) + 0.5) * 0x1p-53;
}

double plant_rng_gauss(uint64_t seed, uint64_t stream, uint64_t index) {
  const double u1 = plant_rng_uniform(seed, stream, 2 * index), u2 = plant_rng_uniform(seed, stream, 2 * index + 1);
  return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

/* ---- band-limited noise ---- */

/* Hann-windowed sinc, x in knots. */
static double kernel(double x) {
  const double L = PLANT_NOISE_TAPS;
  if (fabs(x) >= L) return 0.0;
  const double w = 0.5 * (1.0 + cos(M_PI * x / L));
  if (fabs(x) < 1e-12) return w;
  return w * sin(M_PI * x) / (M_PI * x);
}

/* Knot n (any sign) of the white sequence. */
static double knot(const plant_dist_t *d, int64_t n) {
  return plant_rng_gauss(d->cfg.seed, PLANT_RNG_STREAM_DISTURBANCE, (uint64_t)n + (1ull << 62));
}

static double noise_at(const plant_dist_t *d, double t) {
  const double u = t / d->h_s;
  const int64_t n0 = (int64_t)floor(u);
  double acc = 0;
  for (int64_t n = n0 - PLANT_NOISE_TAPS + 1; n <= n0 + PLANT_NOISE_TAPS; ++n) acc += knot(d, n) * kernel(u - (double)n);
  return acc * d->norm;
}

int plant_dist_init(plant_dist_t *d, const plant_dist_config_t *c, double delta, char *err, size_t errlen) {
#define BAD(...)                                              \
  do {                                                        \
    if (err && errlen) (void)snprintf(err, errlen, __VA_ARGS__); \
    return -1;                                                \
  } while (0)
  if (!(delta > 0) || !isfinite(delta)) BAD("disturbance: sub-interval %g s: expected > 0", delta);
  if ((unsigned)c->kind > PLANT_DIST_NOISE) BAD("disturbance: unknown kind %d", (int)c->kind);
  if (!isfinite(c->amplitude_n)) BAD("--dist-amplitude %g: expected a finite force [N]", c->amplitude_n);
  if (!(c->start_s >= 0) || !isfinite(c->start_s) || c->start_s > 1e6)
    BAD("--dist-start %g: expected 0 <= start <= 1e6 s", c->start_s);
  if (!(c->duration_s > 0)) BAD("--dist-duration %g: expected > 0 s (or inf)", c->duration_s);
  const double nyq = 0.5 / delta;
  if (c->kind == PLANT_DIST_SINE && !(c->frequency_hz > 0 && c->frequency_hz <= nyq))
    BAD("--dist-frequency %g: expected 0 < f <= %g Hz (half the sub-interval rate 1/Delta: the force is held over "
        "Delta = %g s)", c->frequency_hz, nyq, delta);
  if (c->kind == PLANT_DIST_NOISE && !(c->bandwidth_hz > 0 && c->bandwidth_hz <= nyq))
    BAD("--dist-bandwidth %g: expected 0 < bandwidth <= %g Hz (half the sub-interval rate 1/Delta: the force is held "
        "over Delta = %g s)", c->bandwidth_hz, nyq, delta);
  plant_dist_t o = {.cfg = *c, .delta_s = delta, .h_s = 0, .norm = 1};
  o.j_on = llround(c->start_s / delta);
  if (c->kind == PLANT_DIST_IMPULSE) {
    o.j_off = o.j_on + 1;
  } else if (isinf(c->duration_s)) {
    o.j_off = INT64_MAX;
  } else {
    if (c->start_s + c->duration_s > 1e9) BAD("--dist-duration %g: too long (use inf)", c->duration_s);
    o.j_off = llround((c->start_s + c->duration_s) / delta);
    if (o.j_off <= o.j_on)
      BAD("--dist-duration %g s: shorter than half a sub-interval (Delta = %g s): the %s would vanish on the Delta grid",
          c->duration_s, delta, plant_dist_kind_name(c->kind));
  }
  if (c->kind == PLANT_DIST_NOISE) {
    o.h_s = 0.5 / c->bandwidth_hz;
    /* RMS of the interpolated white sequence, averaged over the position between knots */
    double avg = 0;
    const int K = 64;
    for (int k = 0; k < K; ++k) {
      const double ph = (k + 0.5) / K;
      double s = 0;
      for (int n = -PLANT_NOISE_TAPS; n <= PLANT_NOISE_TAPS; ++n) s += kernel(ph - n) * kernel(ph - n);
      avg += s / K;
    }
    o.norm = 1.0 / sqrt(avg);
  }
  *d = o;
  return 0;
#undef BAD
}

double plant_dist_force(const plant_dist_t *d, int64_t j) {
  if (d->cfg.kind == PLANT_DIST_NONE || j < d->j_on || j >= d->j_off) return 0.0;
  const double A = d->cfg.amplitude_n;
  const double t = ((double)j + 0.5) * d->delta_s - d->cfg.start_s; /* midpoint, from the start */
  switch (d->cfg.kind) {
    case PLANT_DIST_PULSE:
    case PLANT_DIST_STEP:
    case PLANT_DIST_IMPULSE: return A;
    case PLANT_DIST_SINE: return A * sin(2.0 * M_PI * d->cfg.frequency_hz * t);
    case PLANT_DIST_NOISE: return A * noise_at(d, t);
    case PLANT_DIST_NONE: break;
  }
  return 0.0;
}

double plant_dist_mean(const plant_dist_t *d, int64_t j0, int n) {
  if (n <= 0) return 0.0;
  double s = 0;
  for (int i = 0; i < n; ++i) s += plant_dist_force(d, j0 + i);
  return s / n;
}
