/*
 * sb_schema - the one list of the hashed arrays of both files beamgen writes:
 * - gains.json's law arrays: beamgen writes them and hashes them (gains_sha256) in this order, the
 *   controller's loader reads them and recomputes the hash from it;
 * - model.json's reduced model (state_space.A, B, C, E): beamgen writes them and hashes them
 *   (model_sha256, also carried by gains.json) in this order, the plant's loader reads them and
 *   recomputes the hash from it.
 * Adding, removing or reordering an entry changes the writer, the reader and the hash together.
 *
 * SB_GAINS_MATRICES(X) and SB_MODEL_MATRICES(X) expand X(name, rows, cols), SB_GAINS_VECTORS(X)
 * X(name, len), the sizes written in terms of n (states), m (actuators), p (sensors) and Np (N
 * samples x p sensors).
 */
#ifndef SMARTBEAM_SB_SCHEMA_H
#define SMARTBEAM_SB_SCHEMA_H

#define SB_GAINS_MATRICES(X)                                                                          \
  X(Phi_tau, n, n) X(Gamma_tau, n, m) X(C0, Np, n) X(D0, Np, m) X(Ly, n, Np) X(Lu, n, m) X(P, m, n) \
  X(PGamma_inv, m, m) X(F_y, m, Np) X(F_u, m, m) X(F_ahead, m, m) X(F_x, m, n) X(S_y, m, Np) X(S_u, m, m)

#define SB_GAINS_VECTORS(X) \
  X(f0, m) X(f0_first, m) X(f0_second, m) X(zeta0, m) X(o0, m) X(delta_zeta, m) X(delta_o, m)

#define SB_MODEL_MATRICES(X) X(A, n, n) X(B, n, m) X(C, p, n) X(E, n, 1)

/* The relative tolerance to which tau = N Delta, and every copy of tau, Delta and the ZOH interval
 * in model.json and gains.json, must agree (beamgen writes them from one double each: they agree
 * to an ulp). */
#define SB_TIMING_RTOL 1e-12

#endif
