/*
 * mrof_gains.h - the MROF-DSMC gain table held in memory, and its validation.
 *
 * The table is what tools/beamgen writes to gains.json ("format": "smartbeam-mrof-gains",
 * "version": 1; see tools/beamgen/output.cpp, gains_json). This header holds no I/O: the JSON
 * loader lives in mrof_gains_load.h; this module only defines the fixed-size struct and the
 * checks every table must pass before the control law (mrof_law.h) accepts it.
 *
 * Units (SPEC.md sections 4-5):
 *   u   actuator voltage [V]                      (m values)
 *   y   conditioned sensor voltage [V]            (p values per sample, N samples per period)
 *   x   reduced state [modal displacement; modal velocity] (n values, mass-normalised modes)
 *   S   sliding value S = P x [units of P x]      (m values)
 *   tau_s, delta_s in seconds.
 *
 * Storage: every matrix is a fixed-size two-dimensional array sized by the compile-time maxima
 * below; only the leading rows x cols block given by the dimensions is meaningful, the rest is
 * ignored. The struct needs no heap, holds no pointers and can be copied with memcpy or
 * assignment. It is large (about 270 kB with the default maxima): prefer static storage or the
 * heap over the stack.
 *
 * Output stacking (SPEC.md section 4): y_k stacks the N samples of period k-1, oldest first,
 * each sample p values (sample-major): y_k[j*p + s] is sensor s at time (k-1) tau + j delta.
 */
#ifndef SMARTBEAM_MROF_GAINS_H
#define SMARTBEAM_MROF_GAINS_H

#include <stdbool.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Compile-time maxima. Tables beyond them are refused at load (and by mrof_gains_check). */
#define MROF_MAX_N 20        /* states n */
#define MROF_MAX_M 8         /* actuators m (also the number of sliding components) */
#define MROF_MAX_P 8         /* sensors p */
#define MROF_MAX_SAMPLES 64  /* output samples per control period N */
#define MROF_MAX_NP (MROF_MAX_SAMPLES * MROF_MAX_P) /* stacked outputs per period N*p */
#define MROF_NAME_MAX 32     /* actuator/sensor name buffer, including the terminating NUL */
#define MROF_SHA256_HEX 64   /* characters of a hex SHA-256 digest */

/* The control period and the sampling interval: every time the programs derive from them (Delta
 * and tau in integer nanoseconds, wait deadlines, period counts) stays well inside int64 and
 * above zero: a tau of 1e-10 s once rounded Delta to 0 ns (a division by zero), 1e6 s put the
 * first wake-up 23 days away. */
#define MROF_MIN_TAU_S 1e-6   /* 1 us */
#define MROF_MAX_TAU_S 1.0    /* 1 s */
#define MROF_MIN_DELTA_S 1e-7 /* Delta = tau/N >= 100 ns: timestamps k tau + j Delta in whole ns stay within 0.5 % */

/* The largest gains.json read (a table at every maximum is about 2 MB; a bigger file is not one). */
#define MROF_GAINS_MAX_BYTES (16u << 20)

#define MROF_GAINS_FORMAT "smartbeam-mrof-gains"
#define MROF_GAINS_VERSION 2 /* 2: latch_periods, F_ahead, f0_second (a version 1 table: regenerate it) */

/* The timing contracts a table can be made for (latch_periods, SPEC.md 8 and 8.1). */
#define MROF_MAX_LATCH 1

/* Tolerance of the check max |(P Gamma_tau PGamma_inv) - I| <= tol (absolute, entrywise). */
#define MROF_PGAMMA_TOL 1e-8

typedef enum mrof_structure {
  MROF_STRUCTURE_MIMO = 0, /* all actuator and sensor patches */
  MROF_STRUCTURE_SISO = 1  /* one actuator, one sensor: requires m == 1 and p == 1 */
} mrof_structure_t;

#define MROF_CASE_NAME_MAX 64 /* verification case name buffer, including the NUL (longer: truncated) */

/* What the generator's verification (gains.json "verification", SPEC.md section 8) says about
 * the table: the spectral radius of the sampled closed loop on each truth plant. The loader only
 * reads it; whether a table may run is the caller's policy (beamctl refuses one that is not
 * present && verified && passed && deployable unless --allow-unverified). */
typedef struct mrof_verification {
  bool present;      /* the table has a "verification" object (tables of older generators do not) */
  bool verified;     /* the generator ran the verification */
  bool passed;       /* every case's radius <= max_radius */
  bool deployable;   /* the generator's verdict for deployment */
  double max_radius;   /* the limit the cases were held to; NAN when not given */
  double worst_radius; /* the largest radius; INFINITY when written as null (not finite), NAN when not given */
  char worst_case[MROF_CASE_NAME_MAX]; /* name of the case with the largest radius, "" if none */
  int ncases;        /* entries of "cases" */
} mrof_verification_t;

/*
 * The gain table. Field names follow gains.json. The table is made for one timing contract,
 * latch_periods L: the command computed from the samples of period k-1 (y_k) is latched by the
 * plant or DAQ at (k + L) tau. The control law uses
 *   L = 0: u(k)   = F_y y_k + F_u u(k-1) + f0 + PGamma_inv Sd(k+1)                 for k >= 1,
 *   L = 1: u(k+1) = F_y y_k + F_u u(k-1) + F_ahead u(k) + f0 + PGamma_inv Sd(k+2)   for k >= 1,
 *          with u(k-1) the echo of what was held over period k-1 and u(k) the command already
 *          sent for period k (F_ahead = F_x Gamma_tau; zero for L = 0),
 *   u(0) = F_x x0 + f0_first + PGamma_inv Sd(1)                              (eq. 19),
 *   L = 1: u(1) = F_x (Phi_tau x0 + Gamma_tau u(0)) + f0_second + PGamma_inv Sd(2),
 *   S(k) = S_y y_k + S_u u(k-1)                                              (sliding value from outputs),
 * the remaining matrices are kept so that tests and tools can check consistency and simulate.
 */
typedef struct mrof_gains {
  char model_sha256[MROF_SHA256_HEX + 1];  /* hex digest of the model the table was made for */
  char config_sha256[MROF_SHA256_HEX + 1]; /* hex digest of the generator configuration */
  char gains_sha256[MROF_SHA256_HEX + 1];  /* hex digest of the table itself (mrof_gains_hash), as
                                              recomputed by the loader: equal to the file's */
  mrof_structure_t structure;

  int n;  /* states, 1..MROF_MAX_N */
  int m;  /* actuators, 1..MROF_MAX_M, m <= n */
  int p;  /* sensors, 1..MROF_MAX_P */
  int N;  /* samples per period, 1..MROF_MAX_SAMPLES */
  int Np; /* N * p, must be >= n */

  char actuators[MROF_MAX_M][MROF_NAME_MAX]; /* names, m entries */
  char sensors[MROF_MAX_P][MROF_NAME_MAX];   /* names, p entries */

  double tau_s;            /* control period [s], MROF_MIN_TAU_S..MROF_MAX_TAU_S */
  double delta_s;          /* output sampling interval tau/N [s] */
  int observability_index; /* nu of (Phi, C), 1..N */

  double Phi_tau[MROF_MAX_N][MROF_MAX_N];    /* n x n  state transition over tau */
  double Gamma_tau[MROF_MAX_N][MROF_MAX_M];  /* n x m  input map over tau [state/V] */
  double C0[MROF_MAX_NP][MROF_MAX_N];        /* Np x n output stack from x(k-1) */
  double D0[MROF_MAX_NP][MROF_MAX_M];        /* Np x m output stack from u(k-1) */
  double Ly[MROF_MAX_N][MROF_MAX_NP];        /* n x Np state reconstruction from y_k */
  double Lu[MROF_MAX_N][MROF_MAX_M];         /* n x m  state reconstruction from u(k-1) */
  double P[MROF_MAX_M][MROF_MAX_N];          /* m x n  surface, S = P x */
  double PGamma_inv[MROF_MAX_M][MROF_MAX_M]; /* m x m  (P Gamma_tau)^-1 */
  double F_y[MROF_MAX_M][MROF_MAX_NP];       /* m x Np [V/V] */
  double F_u[MROF_MAX_M][MROF_MAX_M];        /* m x m  [V/V], on the echo u(k-1) */
  double F_ahead[MROF_MAX_M][MROF_MAX_M];    /* m x m  [V/V], on the command sent for period k (L = 1; 0 for L = 0) */
  double F_x[MROF_MAX_M][MROF_MAX_N];        /* m x n  (k = 0 only) */
  double S_y[MROF_MAX_M][MROF_MAX_NP];       /* m x Np */
  double S_u[MROF_MAX_M][MROF_MAX_M];        /* m x m */

  double f0[MROF_MAX_M];         /* offset for k >= 1 [V]: -PGamma_inv (zeta0 + o0) */
  double f0_first[MROF_MAX_M];   /* offset for k = 0 [V]: -PGamma_inv zeta0 */
  double f0_second[MROF_MAX_M];  /* offset for k = 1 of L = 1 [V] (its o term: one period's disturbance); 0 for L = 0 */
  double zeta0[MROF_MAX_M];      /* centre of the disturbance term zeta [units of S] */
  double o0[MROF_MAX_M];         /* centre of the reconstruction-error term o [units of S] */
  double delta_zeta[MROF_MAX_M]; /* half-width of zeta, >= 0 [units of S] */
  double delta_o[MROF_MAX_M];    /* half-width of o, >= 0 [units of S] */

  int n_star;             /* reaching-phase length n* [periods], >= 1 (clamped per component) */
  int latch_periods;      /* the timing contract L, 0..MROF_MAX_LATCH (above) */
  bool rearm;             /* re-arm the reaching phase after a new large disturbance */
  double voltage_limit_v; /* |u_i| limit [V], > 0; INFINITY = no limit (JSON null) */

  mrof_verification_t verification; /* the generator's verdict (read by the loader, not used by the law) */
} mrof_gains_t;

/*
 * Checks a table held in memory: dimensions within the maxima and mutually consistent
 * (Np == N*p, Np >= n, m <= n, SISO implies m == p == 1), every used entry finite,
 * MROF_MIN_TAU_S <= tau_s <= MROF_MAX_TAU_S, delta_s * N == tau_s (relative 1e-9),
 * delta_s >= MROF_MIN_DELTA_S, 1 <= observability_index <= N, n_star >= 1,
 * 0 <= latch_periods <= MROF_MAX_LATCH (F_ahead and f0_second zero when it is 0),
 * delta_zeta, delta_o >= 0, voltage_limit_v > 0 or +INFINITY, and
 * max |P Gamma_tau PGamma_inv - I| <= MROF_PGAMMA_TOL.
 * It does not look at the hash strings (the loader does).
 *
 * g       table to check (borrowed, not modified).
 * err     caller buffer for a one-line message naming the field and the problem, e.g.
 *         "F_y[1][3]: not finite (inf)"; may be NULL when errlen is 0. Always NUL-terminated
 *         when errlen > 0; truncated to errlen - 1 characters.
 * Returns 0 when the table is valid, -1 otherwise (message in err).
 * No allocation, no I/O; safe to call from any thread.
 */
int mrof_gains_check(const mrof_gains_t *g, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_MROF_GAINS_H */
