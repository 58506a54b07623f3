/*
 * plant_model.h - loads and validates the beam model written by tools/beamgen (model.json).
 *
 * Not real-time: it reads a file, allocates, and checks. Call it once before the simulation.
 *
 * Units (SI): displacements m, rotations rad, velocities m/s and rad/s, forces N, actuator
 * inputs u in V, sensor outputs y in V (after signal conditioning), times s.
 *
 * What is loaded (row-major arrays, owned by the model, freed by plant_model_free):
 *   reduced model  x = [a; da/dt] (n = 2 r states, a the mass-normalised modal coordinates):
 *                  dx/dt = A x + B u + E r, y = C x (D must be zero), and its exact zero-order
 *                  hold over Delta (Phi, Gamma, GammaE) computed by the generator;
 *   full model     (when beamgen wrote it) M d'' + (alpha M + beta K) d' + K d = g u + f r,
 *                  y = b d', state [d; d'] (2 ndof), and its exact zero-order hold when present;
 *   mode shapes T  (ndof x r, mass-normalised): d = T a, tip displacement = T[tip_dof] . a;
 *   sampling       tau, N, Delta = tau / N;
 *   voltage limit  the gain table's "controller.voltage_limit_v" (null = no limit = INFINITY).
 *
 * What is checked, in this order (the first problem is reported): (a file) a regular file or a
 * symbolic link to one, at most PLANT_MODEL_MAX_BYTES (a FIFO, device or directory is refused by
 * kind, unread: sb_file.h); JSON syntax (duplicate keys,
 * NaN / Infinity literals and overflowing numbers refused), "format" == PLANT_MODEL_FORMAT,
 * "version" == PLANT_MODEL_VERSION, "model_sha256" is 64 hex digits (and equals the expected hash
 * when one is given); every dimension is an integer within the PLANT_MAX_* limits, every matrix
 * has exactly the declared shape and only finite numbers; then consistency:
 *   - model_sha256 equals the SHA-256 of A, B, C, E printed as beamgen prints them (so an edited
 *     reduced model is refused), and controller.model_sha256 equals it;
 *   - sampling: PLANT_MIN_TAU_S <= tau <= PLANT_MAX_TAU_S, 1 <= N, delta = tau / N >=
 *     PLANT_MIN_DELTA_S, zoh.delta_s = delta, controller tau and N equal;
 *   - A = [0 I; -diag(w^2) -diag(c)] with w^2 > 0 and c = alpha + beta w^2 (Rayleigh),
 *     B = [0; Bq], E = [0; Eq], C = [0 Cv], D = 0;
 *   - reduced ZOH: Phi equals the closed-form exponential of each modal 2x2 block, and
 *     A Gamma = (Phi - I) B, A GammaE = (Phi - I) E (which, A being invertible, fixes Gamma);
 *   - full model (if written): M and K symmetric positive definite, tip_dof in range,
 *     T' M T = I, T' K T = diag(w^2), Bq = T' g, Eq = T' f, Cv = b T;
 *   - full ZOH (if present): it commutes with the full A, A Gamma = (Phi - I) B (same for E), and
 *     its restriction to the retained modes equals the reduced Phi.
 *   - full modes (if present, "full.modes", ndof x ndof): Phi' M Phi = I, Phi' K Phi diagonal and
 *     positive (its diagonal is omega2_full), the first r columns equal mode_shapes.
 * Relative tolerances are PLANT_MODEL_RTOL (structure, symmetry) and PLANT_MODEL_ZOH_RTOL.
 *
 * Messages are one line: the file name, the field, the problem, e.g.
 *   "model.json: state_space.B: expected 6x2 matrix, row 3 has 1 entries"
 *   "model.json: full.mode_shapes: T' M T differs from I by 3.2e-02 at (1, 1) (tolerance 1e-08)"
 */
#ifndef SMARTBEAM_PLANT_MODEL_H
#define SMARTBEAM_PLANT_MODEL_H

#include <stdbool.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PLANT_MODEL_FORMAT "smartbeam-model"
#define PLANT_MODEL_VERSION 1
#define PLANT_MAX_M 16        /* actuators */
#define PLANT_MAX_P 16        /* sensors */
#define PLANT_MAX_N 1024      /* samples per control period */
#define PLANT_MAX_MODES 500   /* retained modes r */
#define PLANT_MAX_NDOF 2000   /* full-model degrees of freedom */
#define PLANT_NAME_MAX 32
#define PLANT_MIN_TAU_S 1e-6  /* control period tau: 1 us .. 1 s (as the gain table, mrof_gains.h) */
#define PLANT_MAX_TAU_S 1.0
#define PLANT_MIN_DELTA_S 1e-7 /* Delta = tau / N >= 100 ns (timestamps in whole ns) */
/* The largest model.json read: beamgen's default (full matrices up to 400 DOF, with their ZOH)
 * writes about 20 MB; the full ZOH at PLANT_MAX_NDOF would be far more than memory allows. */
#define PLANT_MODEL_MAX_BYTES (512u << 20)
#define PLANT_MODEL_RTOL 1e-8     /* structure and cross-model consistency */
#define PLANT_MODEL_ZOH_RTOL 1e-8 /* exponential identities of the ZOH matrices */

typedef struct plant_model {
  char name[256];       /* the file (or buffer label) it came from */
  char model_sha256[65];
  /* reduced modal model */
  int r, n, m, p;       /* n = 2 r */
  double *A, *B, *C, *E; /* n x n, n x m, p x n, n x 1 */
  double *Phi, *Gamma, *GammaE; /* exact ZOH over delta_s: n x n, n x m, n x 1 */
  double *T;            /* mode shapes, ndof x r */
  char inputs[PLANT_MAX_M][PLANT_NAME_MAX];  /* actuator names */
  char outputs[PLANT_MAX_P][PLANT_NAME_MAX]; /* sensor names */
  /* sampling */
  double tau_s, delta_s;
  int N;
  /* full model */
  int ndof, tip_dof;
  double alpha, beta;   /* Rayleigh: C = alpha M + beta K [1/s, s] */
  bool full_written;    /* M, K, g, b, f present */
  bool full_zoh;        /* Phi_full, Gamma_full, GammaE_full present */
  char full_reason[160];/* why the full matrices are absent (from the file) */
  double *M, *K, *g, *b, *f;                  /* ndof x ndof, ndof x ndof, ndof x m, p x ndof, ndof */
  double *Phi_full, *Gamma_full, *GammaE_full; /* 2 ndof x 2 ndof, 2 ndof x m, 2 ndof x 1 */
  bool full_modes;      /* modes_full, omega2_full present */
  double *modes_full;   /* ndof x ndof: all M-orthonormal modes (columns; the first r are T) */
  double *omega2_full;  /* ndof: their squared circular frequencies, diag(modes' K modes) [rad^2/s^2] */
  /* actuator limit of the gain table [V]; INFINITY = none */
  double voltage_limit_v;
  int latch_periods;         /* the gain table's timing contract (controller.latch_periods, 0 or 1) */
  /* largest relative residual met by each check group (for reports) */
  double resid_structure, resid_zoh, resid_full, resid_full_zoh, resid_full_modes;
} plant_model_t;

/*
 * Loads and validates the model in the file at path. expected_sha256: hex digest the file's
 * model_sha256 must equal (case-insensitive), or NULL. On success *out owns a new model (free it
 * with plant_model_free) and 0 is returned; on failure *out is NULL, -1 is returned and err holds
 * the message (always NUL-terminated when errlen > 0).
 */
int plant_model_load_file(const char *path, const char *expected_sha256, plant_model_t **out, char *err,
                          size_t errlen);
/* The same from len bytes of JSON text; name labels it in messages (NULL: "<buffer>"). */
int plant_model_load_buffer(const char *text, size_t len, const char *name, const char *expected_sha256,
                            plant_model_t **out, char *err, size_t errlen);
/* Frees everything the model owns. NULL is a no-op. */
void plant_model_free(plant_model_t *model);

/*
 * SHA-256 (lower-case hex, 64 digits + NUL into hex[65]) of the reduced A, B, C, E in beamgen's
 * canonical text ("A:6x6:" then each entry "%.17g," row by row, then ";", for A, B, C, E).
 * Returns 0, or -1 if the digest could not be computed.
 */
int plant_model_hash_abce(const double *A, const double *B, const double *C, const double *E, int n, int m,
                          int p, char hex[65]);

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_PLANT_MODEL_H */
