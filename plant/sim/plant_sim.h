/*
 * plant_sim.h - the simulated beam: advances one sub-interval Delta = tau / N at a time with the
 * actuator voltages u and the tip force r held constant over it (zero-order hold), and returns the
 * sensor outputs sampled at the start of the sub-interval. No I/O, no printing, no allocation
 * after plant_sim_create (CVODE included: it works in the memory allocated at create).
 *
 * Models (both in second-order form, state x = [q; v] with v = dq/dt):
 *   PLANT_REDUCED  q = a, the r retained mass-normalised modal coordinates (x has 2 r entries),
 *                  v' = -diag(w^2) a - diag(c) v + Bq u + Eq r, y = Cv v   (A, B, C, E of model.json)
 *   PLANT_FULL     q = d, the ndof nodal displacements and rotations (x has 2 ndof entries),
 *                  M d'' + (alpha M + beta K) d' + K d = g u + f r, y = b d'. M^-1 K, M^-1 g and
 *                  M^-1 f are formed once at create (Cholesky of M).
 * Integrators:
 *   PLANT_CVODE    SUNDIALS CVODE, BDF. CVodeReInit is called whenever u or r differ from the
 *                  previous sub-interval (an input discontinuity) or plant_sim_mark_discontinuity
 *                  was called; CVODE's stop time is the next period boundary (tau = N Delta, where
 *                  a new command may start), and the samples inside a period come from its
 *                  interpolant (CV_NORMAL). Steps are capped at Delta / hmax_div.
 *                  Modal form (the reduced model; the full model when model.json carries all its
 *                  M-orthonormal modes, full.modes, and cvode_nodal is false): CVODE integrates
 *                  the modal coordinates, where Rayleigh damping makes every mode a scalar
 *                  oscillator a'' + (alpha + beta w^2) a' + w^2 a = phi' (g u + f r), exactly (all
 *                  ndof modes, no truncation; x = [Phi a; Phi a'] after every sub-interval). Its
 *                  linear solver is matrix-embedded: (I - gamma J) is one 2x2 block per mode, solved
 *                  in closed form at CVODE's current gamma (no matrix, no LU), so the first Newton
 *                  iterate solves the BDF system (the ODE is linear) and is accepted. An overdamped
 *                  mode whose fast root lf decays by e^-PLANT_SPLIT_DECAY or more within one Delta
 *                  is integrated in its eigen-coordinates (a = p + q, p' = ls p + .., q' = lf q + ..):
 *                  the fast coordinate q is weighted PLANT_FAST_WEIGHT in the error test, so CVODE
 *                  does not resolve its transient after every command (microseconds long; BDF damps
 *                  it, and it is below e^-30 of its size at the next sample), while the slow one p
 *                  keeps the full tolerance. Error weights otherwise 1 / (rtol |z_i| + atol).
 *                  Nodal form (the full model otherwise): CVODE on [d; d'] with SUNDIALS' dense
 *                  LU and the constant exact Jacobian.
 *                  The serial vectors carry optimised equivalents of SUNDIALS' hot vector
 *                  operations (Debian's libsundials is built without optimisation).
 *   PLANT_ZOH      x <- Phi x + Gamma u + GammaE r with the exact zero-order-hold matrices that
 *                  beamgen computed (matrix exponential, once); exact for inputs held over Delta.
 * Times are kept as an integer sub-interval count j (t = j Delta), so nothing drifts.
 *
 * Return codes: 0 success, -1 failure (plant_sim_error gives the message, which names the
 * SUNDIALS call and its flag). Units: see plant_model.h.
 */
#ifndef SMARTBEAM_PLANT_SIM_H
#define SMARTBEAM_PLANT_SIM_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "plant_model.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum { PLANT_REDUCED = 0, PLANT_FULL = 1 } plant_kind_t;
typedef enum { PLANT_CVODE = 0, PLANT_ZOH = 1 } plant_integrator_t;

/* Default CVODE tolerances. The state mixes m and m/s (rad, rad/s): with the default pulse the
 * displacements are ~1e-5 and the velocities ~1e-2, so atol sits far below both and rtol governs
 * (measured over 1 s of the default pulse: CVODE within 1e-7..4e-7 of the exact ZOH relative to
 * each signal's peak; tests/plant/sim/test_plant_sim.c). */
#define PLANT_DEFAULT_RTOL 1e-9
#define PLANT_DEFAULT_ATOL 1e-14
/* CVODE's step is capped at Delta / PLANT_DEFAULT_HMAX_DIV (a safeguard: with the stop time at
 * period boundaries only, the default runs take steps well below Delta / 2, and no cap measured
 * the same step counts). */
#define PLANT_DEFAULT_HMAX_DIV 2
/* Modal form: an overdamped mode is split when its fast root lf has -lf Delta >= this (its
 * transient is below e^-30 ~ 1e-13 of its size one Delta after a command), and the fast
 * coordinate's error weight is this fraction of the others' (CVODE wants weights > 0). */
#define PLANT_SPLIT_DECAY 30.0
#define PLANT_FAST_WEIGHT 1e-6

typedef struct plant_sim_config {
  plant_kind_t kind;
  plant_integrator_t integrator;
  double rtol, atol; /* CVODE relative and absolute tolerance (scalar, all states) */
  long max_steps;    /* CVODE internal steps allowed per sub-interval */
  int hmax_div;      /* CVODE steps are at most Delta / hmax_div (1..1000) */
  bool cvode_nodal;  /* full model: CVODE on the nodal state with the dense LU even when the file
                        has full.modes (the earlier method, for comparison); default false */
} plant_sim_config_t;

/* Counters since plant_sim_create. */
typedef struct plant_sim_stats {
  long steps;        /* CVODE internal steps (0 for ZOH) */
  long rhs_evals;    /* right-hand side evaluations */
  long jac_evals;    /* Jacobian evaluations */
  long lin_setups;   /* linear-solver setups (LU factorisations; 0 in the modal form) */
  long reinits;      /* CVodeReInit calls (input discontinuities) */
  int64_t intervals; /* sub-intervals advanced since create */
} plant_sim_stats_t;

typedef struct plant_sim plant_sim_t;

/* reduced model, CVODE, default tolerances and step cap, 10000 steps per sub-interval */
void plant_sim_config_default(plant_sim_config_t *cfg);

/*
 * Creates a simulator of `model` (borrowed: it must outlive the simulator) at rest at t = 0.
 * Fails (NULL, message in err) when the requested model or integrator is not in the file (full
 * matrices not written, or no full ZOH), for bad tolerances, or when SUNDIALS set-up fails.
 */
plant_sim_t *plant_sim_create(const plant_model_t *model, const plant_sim_config_t *cfg, char *err, size_t errlen);
/* Frees everything (SUNDIALS objects and context included). NULL is a no-op. */
void plant_sim_destroy(plant_sim_t *sim);

/* Back to t = 0 with state x0 (plant_sim_nstates entries; NULL = at rest). */
int plant_sim_reset(plant_sim_t *sim, const double *x0, size_t len);
/*
 * Samples y (p volts) at the current time t = j Delta, then advances to (j + 1) Delta with the
 * m actuator volts u (NULL = 0 V) and the tip force r [N] held. y may be NULL.
 */
int plant_sim_step(plant_sim_t *sim, const double *u, double r, double *y);
/* Forces a CVodeReInit before the next sub-interval (e.g. at a period boundary). ZOH: no-op. */
void plant_sim_mark_discontinuity(plant_sim_t *sim);

/* y = C x at the current time (p volts). */
void plant_sim_output(const plant_sim_t *sim, double *y);
/* Tip displacement [m] and velocity [m/s] now (reduced: T[tip_dof] . a and . da/dt). */
void plant_sim_tip(const plant_sim_t *sim, double *w, double *v);
/* Mechanical energy now [J]: 0.5 v' M v + 0.5 q' K q (reduced: M = I, K = diag(w^2)). */
double plant_sim_energy(const plant_sim_t *sim);
/* The state projected on the r retained modes, [a; da/dt] (2 r): reduced = the state itself,
 * full = [T' M d; T' M d']. */
void plant_sim_modal(const plant_sim_t *sim, double *x_modal);
/* The static state under a constant tip force r [N] (no voltage): K q = f r, v = 0. */
int plant_sim_static_state(const plant_sim_t *sim, double r, double *x, size_t len);

size_t plant_sim_nstates(const plant_sim_t *sim);   /* 2 r or 2 ndof */
const double *plant_sim_state(const plant_sim_t *sim); /* borrowed, valid until the next call */
int64_t plant_sim_index(const plant_sim_t *sim);    /* j: sub-intervals since reset */
double plant_sim_time(const plant_sim_t *sim);      /* j Delta [s] */
double plant_sim_delta(const plant_sim_t *sim);     /* Delta [s] */
int plant_sim_m(const plant_sim_t *sim);
int plant_sim_p(const plant_sim_t *sim);
void plant_sim_get_stats(const plant_sim_t *sim, plant_sim_stats_t *st);
const char *plant_sim_error(const plant_sim_t *sim);
const char *plant_kind_name(plant_kind_t k);
const char *plant_integrator_name(plant_integrator_t i);

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_PLANT_SIM_H */
