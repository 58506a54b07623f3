/*
 * mrof_law.h - multirate output feedback discrete sliding-mode control law (MROF-DSMC) as a pure
 * step over fixed-size structs (SPEC.md section 5).
 *
 * Per control period the law takes the N*p output samples of the previous period and returns the m
 * actuator voltages of a period to come. Which one is the table's timing contract, latch_periods L
 * (SPEC.md 8 and 8.1): the command computed from the samples of period k-1 (y_k) is latched at
 * (k + L) tau. The law's outputs are numbered from its start, u(0), u(1), ...:
 *
 *   u(0) = F_x x0 + f0_first + PGamma_inv Sd(1)                      (mrof_law_start, eq. 19)
 *   L = 0: u(k) = F_y y_k + F_u u(k-1) + f0 + PGamma_inv Sd(k+1),  k >= 1   (mrof_law_step)
 *   L = 1: u(1) = F_x (Phi_tau x0 + Gamma_tau u(0)) + f0_second + PGamma_inv Sd(2)
 *                                                                      (mrof_law_start_next)
 *          u(k+1) = F_y y_k + F_u u(k-1) + F_ahead u(k) + f0 + PGamma_inv Sd(k+2),  k >= 1
 *          (mrof_law_step: u(k-1) what was held over period k-1, u(k) the command already sent for
 *          period k; F_ahead = F_x Gamma_tau, so this is F_x applied to the state predicted to the
 *          latch, x^(k+1) = Phi_tau (L_y y_k + L_u u(k-1)) + Gamma_tau u(k))
 *   S(k) = S_y y_k + S_u u(k-1)                                        (reported sliding value)
 *   x0 = L_y y_k + L_u u(k-1) (L = 1: then Phi_tau x0 + Gamma_tau u(k)), u(0) from it
 *                                                                      (mrof_law_restart_from/_ahead)
 *
 * The output index (mrof_status_t.k) counts the law's outputs since its start; the period it is
 * latched at is the caller's business (L = 1: the output computed from the samples of period j is
 * for period j + 2).
 *
 * Reaching phase (Bartoszewicz), per component i with delta_i = delta_zeta_i + delta_o_i: when
 * |S_i(k0)| > 2 delta_i at the start of a phase k0, Sd_i(k) = ((n*_i - (k - k0)) / n*_i) S_i(k0)
 * for k0 <= k <= k0 + n*_i and 0 afterwards; otherwise Sd_i = 0. n*_i is the table's n_star
 * clamped to the largest integer below |S_i(k0)| / (2 delta_i) (at least 1; unclamped when
 * delta_i == 0). A phase starts at k0 = 0 from S(0) = P x0 (x0 = 0, the beam at rest, gives
 * S(0) = 0 and no phase). With re-arming enabled, a phase restarts at k0 = k (k >= 2) from the
 * reconstructed S_i(k) whenever |S_i(k) - Sd_i(k)| > 2 delta_i (L = 1: the output u(k+1) re-arms at
 * k0 = k + 1 from the sliding value predicted to its latch, S^_i(k+1) = P x^(k+1): the command
 * u(k), already sent, followed the old plan, so a plan from the measured S_i(k) would be missed by
 * S(k+1) and re-arm again): outside a phase Sd_i(k) = 0 and
 * this is |S_i(k)| > 2 delta_i, a new large disturbance; inside a phase it is a departure from
 * the planned linear decrease (a kick while reaching), so a phase in progress is not restarted
 * merely because its own planned values exceed 2 delta_i. The new plan follows the k = 0 rule:
 * a phase from S_i(k) when |S_i(k)| > 2 delta_i, none (Sd_i = 0) when a kick against the plan
 * left S_i(k) inside the band.
 *
 * Saturation: each u_i is clamped to +-voltage_limit_v (none when the limit is INFINITY), and
 * the clamped value is the u(k-1) fed back by mrof_law_step, since it is what the plant received.
 * mrof_law_step_applied takes u(k-1) from the caller instead: the plant's echo of what it held
 * (a plant that missed a command held the previous one; the law must not assume its own).
 *
 * Input scrubbing: a period whose samples are the wrong count, non-finite, or larger in magnitude
 * than max_abs_y_v is rejected: the state is not touched except that the safe output becomes
 * u(k-1) (the plant receives it) and the period counter advances, the safe output is returned,
 * and the rejection is counted and flagged in the status. A computed voltage that is not finite
 * (gains pathological for the input) is treated the same way.
 *
 * Real-time properties: mrof_law_step, mrof_law_start, mrof_law_restart_from and mrof_law_reset
 * allocate nothing, print nothing, take no locks and make no system calls; their cost is
 * O(m * N * p) (the restart O(n * N * p)). mrof_law_init also allocates nothing (it copies the
 * gains into the struct and may format a message).
 *
 * Ownership and threads: mrof_law_t is a plain struct owned by the caller, with no pointers;
 * it can be static. Its fields are private (read them only through mrof_status_t). One instance
 * must not be used from two threads at once; distinct instances are independent. To swap gain
 * tables, mrof_law_init a second instance and switch to it between periods: the swap is whole or
 * not at all, since init leaves the target untouched on failure.
 */
#ifndef SMARTBEAM_MROF_LAW_H
#define SMARTBEAM_MROF_LAW_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mrof_gains.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Default |y| above which a period is rejected [V]: far beyond any conditioned sensor signal. */
#define MROF_DEFAULT_MAX_ABS_Y_V 1e4

/* Re-arming selection in mrof_law_options_t.rearm. */
typedef enum mrof_rearm {
  MROF_REARM_TABLE = 0, /* use the table's "rearm" flag (default) */
  MROF_REARM_OFF = 1,
  MROF_REARM_ON = 2
} mrof_rearm_t;

typedef struct mrof_law_options {
  double safe_u_v[MROF_MAX_M]; /* output on a rejected period [V], first m used; default 0;
                                  must be finite and within +-voltage_limit_v */
  double max_abs_y_v;          /* reject a period when any |y| exceeds this [V], > 0 (may be
                                  INFINITY: then only non-finite samples are rejected);
                                  default MROF_DEFAULT_MAX_ABS_Y_V */
  mrof_rearm_t rearm;          /* default MROF_REARM_TABLE */
} mrof_law_options_t;

/* Status bits (mrof_status_t.flags). */
enum {
  MROF_ST_REJECT_SIZE = 1u << 0,      /* y NULL or the count is not N*p (x0 count not n) */
  MROF_ST_REJECT_NONFINITE = 1u << 1, /* a sample (or x0 entry) is NaN or infinite */
  MROF_ST_REJECT_RANGE = 1u << 2,     /* a sample exceeds max_abs_y_v in magnitude */
  MROF_ST_REJECT_OUTPUT = 1u << 3,    /* the computed voltage was not finite */
  MROF_ST_NOT_STARTED = 1u << 4,      /* mrof_law_step before mrof_law_start */
  MROF_ST_NOT_INITIALISED = 1u << 5,  /* the law struct was never successfully initialised */
  MROF_ST_SATURATED = 1u << 6,        /* at least one u_i was clamped this period */
  MROF_ST_REACHING = 1u << 7,         /* some Sd_i(k+1) != 0: a reaching phase is in progress */
  MROF_ST_REARMED = 1u << 8,          /* a reaching plan was (re)started this period */
  MROF_ST_REJECT_APPLIED = 1u << 9,   /* mrof_law_step_applied: u_applied NULL, not m values, or
                                         not finite (mrof_law_step_ahead: u_ahead too) */
  MROF_ST_NO_LEAD = 1u << 10          /* mrof_law_start_next outside the lead: latch_periods 0, or not
                                         right after mrof_law_start, or that start was rejected */
};
#define MROF_ST_REJECTED                                                                   \
  (MROF_ST_REJECT_SIZE | MROF_ST_REJECT_NONFINITE | MROF_ST_REJECT_RANGE |                 \
   MROF_ST_REJECT_OUTPUT | MROF_ST_NOT_STARTED | MROF_ST_NOT_INITIALISED | MROF_ST_REJECT_APPLIED |  \
   MROF_ST_NO_LEAD)

/* What one call returns. Only the first m entries of each array are meaningful. */
typedef struct mrof_status {
  uint64_t k;                   /* period index of this output u(k) */
  int m;                        /* number of valid entries below (0 if not initialised) */
  unsigned flags;               /* MROF_ST_* bits */
  double u[MROF_MAX_M];         /* voltage to apply over period k [V] (clamped, or safe) */
  double u_demand[MROF_MAX_M];  /* voltage the law asked for before clamping [V] */
  double S[MROF_MAX_M];         /* S(k) from outputs (P x0 at k = 0); 0 when rejected */
  double Sd_next[MROF_MAX_M];   /* Sd(k+1) used in u(k); 0 when rejected */
  int n_star[MROF_MAX_M];       /* n*_i of the current or latest reaching phase, 0 = none */
  uint32_t saturated_mask;      /* bit i: u_i was clamped */
  uint32_t reaching_mask;       /* bit i: Sd_i(k+1) != 0 */
  uint32_t rearmed_mask;        /* bit i: component i's plan was (re)started from S_i(k) this
                                   period (n_star[i] = 0 if that left no reaching phase) */
  uint64_t plan_origin[MROF_MAX_M]; /* k0 of the current or latest plan (output index) */
  double plan_S0[MROF_MAX_M];   /* the sliding value it started from, S_i(k0) */
  uint64_t rejected_count;      /* rejected calls since init / reset */
  uint64_t saturated_count;     /* periods with any clamping since init / reset */
} mrof_status_t;

/* Law state. Private: sized by the maxima so it can be static (about 150 kB). */
typedef struct mrof_law {
  uint32_t magic; /* set by a successful init */
  int n, m, Np;
  /* gains, packed row-major with the actual dimensions */
  double F_y[MROF_MAX_M * MROF_MAX_NP];
  double S_y[MROF_MAX_M * MROF_MAX_NP];
  double F_u[MROF_MAX_M * MROF_MAX_M];
  double S_u[MROF_MAX_M * MROF_MAX_M];
  double F_x[MROF_MAX_M * MROF_MAX_N];
  double P[MROF_MAX_M * MROF_MAX_N];
  double PGinv[MROF_MAX_M * MROF_MAX_M];
  double f0[MROF_MAX_M], f0_first[MROF_MAX_M];
  double two_delta[MROF_MAX_M];
  int n_star_table;
  bool rearm;
  double u_limit;
  double max_abs_y;
  double safe_u[MROF_MAX_M];
  /* dynamic state */
  bool started;
  uint64_t k;                  /* index of the next output */
  double u_prev[MROF_MAX_M];   /* the last output (L = 0: u(k-1), what the plant received; L = 1: the
                                  command sent for the period before the next output's) */
  struct mrof_phase {
    uint64_t origin; /* k0 of the current or latest reaching phase */
    int n;           /* its n*, 0 = none since reset */
    double S0;       /* its S_i(k0) */
  } phase[MROF_MAX_M];
  uint64_t rejected_count, saturated_count;
  /* the state reconstruction x = L_y y + L_u u(k-1) (mrof_law_restart_from), packed like the
     gains above; last, so that the step's fields stay where they were */
  double Ly[MROF_MAX_N * MROF_MAX_NP];
  double Lu[MROF_MAX_N * MROF_MAX_M];
  /* the timing contract latch_periods and what latching one period later needs: F_ahead, the
     prediction x^(1) = Phi_tau x0 + Gamma_tau u(0) of mrof_law_start_next and restart_ahead */
  int latch;
  double F_ahead[MROF_MAX_M * MROF_MAX_M];
  double f0_second[MROF_MAX_M];
  double Phi_tau[MROF_MAX_N * MROF_MAX_N];
  double Gamma_tau[MROF_MAX_N * MROF_MAX_M];
  double u_prev2[MROF_MAX_M];  /* L = 1: the output before the last (mrof_law_step's u(k-1)) */
  double x_start[MROF_MAX_N];  /* the x0 of the last start (mrof_law_start_next) */
  bool x_start_ok;             /* it was accepted, and the next output is u(1) */
} mrof_law_t;

/* Fills *opt with the defaults listed in mrof_law_options_t. */
void mrof_law_options_default(mrof_law_options_t *opt);

/*
 * Initialises law from gains (copied; gains may be freed afterwards) and options (NULL =
 * defaults), validating both (mrof_gains_check plus the option constraints). On success the
 * law is reset (k = 0, not started). On failure *law is left untouched.
 * err/errlen: caller buffer for the reason (may be NULL when errlen is 0), NUL-terminated.
 * Returns 0 on success, -1 on failure.
 */
int mrof_law_init(mrof_law_t *law, const mrof_gains_t *gains, const mrof_law_options_t *opt,
                  char *err, size_t errlen);

/* Returns an initialised law to the state right after init: k = 0, not started, u(k-1) = 0,
 * no reaching phase, counters zeroed. No effect on an uninitialised struct. */
void mrof_law_reset(mrof_law_t *law);

/*
 * Period k = 0 (eq. 19): u(0) = F_x x0 + f0_first + PGamma_inv Sd(1), S(0) = P x0, and a
 * reaching phase starts for each component with |S_i(0)| > 2 delta_i.
 * x0: initial reduced state (n values, [modal displacement; modal velocity]) or NULL with
 * n_x0 == 0 for the beam at rest (x0 = 0). Borrowed for the call only.
 * Restarts the run: the dynamic state is reset first (counters are kept). Afterwards k = 1.
 * out: receives the status (required).
 * Returns 0 when u(0) came from the law, -1 when x0 was rejected (wrong count, non-finite) or
 * the law is not initialised: out->u then holds the safe output, which becomes u(k-1).
 */
int mrof_law_start(mrof_law_t *law, const double *x0, size_t n_x0, mrof_status_t *out);

/*
 * Period k >= 1: y holds the n_y = N*p samples of period k-1 [V], oldest first, sample-major
 * (y[j*p + s] = sensor s at (k-1) tau + j delta). Borrowed for the call only. With L = 1 the output
 * is u(k+1), with the law's own last two outputs as u(k-1) and u(k) (mrof_law_step_ahead takes
 * them from the caller).
 * out: receives u(k) (L = 1: u(k+1)), S(k), Sd of the period after the output's, n*, masks and
 * counters (required).
 * Returns 0 when u(k) came from the law (possibly clamped: see MROF_ST_SATURATED), -1 when the
 * period was rejected (flags say why; out->u holds the safe output, which becomes u(k-1)).
 * Calling it before mrof_law_start is rejected with MROF_ST_NOT_STARTED and does not advance k.
 */
int mrof_law_step(mrof_law_t *law, const double *y, size_t n_y, mrof_status_t *out);

/*
 * Period k >= 1 with u(k-1) given: the voltages the actuators really held over period k-1 (the
 * plant's or DAQ's echo, SPEC.md section 8, in actuator volts), n_u = m values. They replace the
 * law's own u(k-1) (its last output) for this step and become u(k-1) of the reconstruction
 * x(k) = L_y y_k + L_u u(k-1); with u_applied equal to the law's last output the result is
 * bit-identical to mrof_law_step. Values beyond the voltage limit are used as they are (they are
 * what was held); NULL, a count other than m or a non-finite value rejects the period
 * (MROF_ST_REJECT_APPLIED, safe output, as mrof_law_step's rejections). Otherwise as mrof_law_step.
 */
int mrof_law_step_applied(mrof_law_t *law, const double *y, size_t n_y, const double *u_applied, size_t n_u,
                          mrof_status_t *out);

/*
 * Latch one period later (L = 1): the step with both past commands given by the caller:
 * u_applied = u(k-1), what was held over period k-1 (the echo), and u_ahead = u(k), the command
 * for period k as it was sent (the command it computed one period earlier, or the safe output it
 * sent instead: SPEC.md 8.1, "a command for a period whose predecessor was not applied as planned
 * is computed from what was applied"). Returns u(k+1). n_u = m values each; NULL, another count
 * or a non-finite value rejects the period (MROF_ST_REJECT_APPLIED). With L = 0, u_ahead is not
 * used (may be NULL) and this is mrof_law_step_applied.
 */
int mrof_law_step_ahead(mrof_law_t *law, const double *y, size_t n_y, const double *u_applied,
                        const double *u_ahead, size_t n_u, mrof_status_t *out);

/*
 * L = 1, right after mrof_law_start (or a restart): u(1) before any data, from the state predicted
 * to its latch, x^(1) = Phi_tau x0 + Gamma_tau u(0): u(1) = F_x x^(1) + f0_second + PGamma_inv Sd(2),
 * S(1) = P x^(1) reported. Afterwards k = 2. Returns 0, or -1 with the safe output when the law
 * has no lead to give (MROF_ST_NO_LEAD: L = 0, not right after a start, or that start was
 * rejected) or the output is not finite; the safe output then becomes the last output.
 */
int mrof_law_start_next(mrof_law_t *law, mrof_status_t *out);

/*
 * A fresh start (as mrof_law_start) from the state reconstructed from one period of measured
 * outputs and what the actuators held over it: x0 = L_y y + L_u u_held (the table's Ly, Lu; each
 * row summed over y first, then over u_held), then u(0) = F_x x0 + f0_first + PGamma_inv Sd(1)
 * with a reaching phase from S(0) = P x0 where |S_i(0)| > 2 delta_i. This is how a controller
 * recovers after a gap or a fault, or follows a source that started counting again.
 * y: the n_y = N*p samples of the period, as for mrof_law_step; u_held: n_u = m actuator volts
 * (the echo). Both borrowed for the call only. The samples are held to max_abs_y_v as in
 * mrof_law_step (a restart after a fault trusts the data no more than a step would).
 * out: receives the status (required). Afterwards k = 1; counters are kept.
 * Returns 0 when u(0) came from the law; -1 when y is NULL or not N*p values
 * (MROF_ST_REJECT_SIZE), u_held is NULL or not m values (MROF_ST_REJECT_APPLIED), a sample is
 * not finite (MROF_ST_REJECT_NONFINITE) or above max_abs_y_v (MROF_ST_REJECT_RANGE), x0 is not
 * finite (MROF_ST_REJECT_NONFINITE: a non-finite echo) or the law is not initialised:
 * out->u then holds the safe output, which becomes u(k-1), as mrof_law_start's rejections.
 */
int mrof_law_restart_from(mrof_law_t *law, const double *y, size_t n_y, const double *u_held, size_t n_u,
                          mrof_status_t *out);

/*
 * The restart of a law latched one period later (L = 1): x^(k) = L_y y + L_u u_held as in
 * mrof_law_restart_from, then the state predicted to the latch of the output, x0 = Phi_tau x^(k) +
 * Gamma_tau u_ahead (u_ahead: what the plant holds over period k, the command sent for it or, when
 * none was, the held u_held), and u(0) from x0 as mrof_law_start. With L = 0, u_ahead is not used
 * (may be NULL) and this is mrof_law_restart_from. u_ahead NULL, not m values or not finite with
 * L = 1 rejects (MROF_ST_REJECT_APPLIED).
 */
int mrof_law_restart_ahead(mrof_law_t *law, const double *y, size_t n_y, const double *u_held,
                           const double *u_ahead, size_t n_u, mrof_status_t *out);

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_MROF_LAW_H */
