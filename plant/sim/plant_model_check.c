/* The invariants of a loaded model.json (plant_model_check.h): the reduced model's structure and
 * its exact ZOH, the full model (symmetry, definiteness, mode shapes, its ZOH and its modes)
 * against the reduced one, each to PLANT_MODEL_RTOL. */
#include "plant_model_check.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sb_linalg.h"

typedef sb_json_ctx_t ctx_t;

/* A deviation against the check's tolerance tol: the largest kept in worst; above tol, the
 * message (FAIL_OVER: then to the clean-up at done; REFUSE_OVER: returned at once). */
#define FAIL_OVER(dev, ...)         \
  do {                              \
    worst = fmax(worst, (dev));     \
    if ((dev) > tol) {              \
      sb_json_fail(c, __VA_ARGS__); \
      goto done;                    \
    }                               \
  } while (0)
#define REFUSE_OVER(dev, ...)                             \
  do {                                                    \
    worst = fmax(worst, (dev));                           \
    if ((dev) > tol) return sb_json_fail(c, __VA_ARGS__); \
  } while (0)

/* ---- small dense helpers (row-major) ---- */

static double max_abs(const double *x, size_t n) {
  double m = 0;
  for (size_t i = 0; i < n; ++i) m = fmax(m, fabs(x[i]));
  return m;
}

/* C = A B with A r x k, B k x c. */
static void matmul(const double *A, const double *B, double *C, int r, int k, int c) {
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) {
      double s = 0;
      for (int l = 0; l < k; ++l) s += A[(size_t)i * k + l] * B[(size_t)l * c + j];
      C[(size_t)i * c + j] = s;
    }
}

/* C = A' B with A k x r, B k x c. */
static void matmul_tn(const double *A, const double *B, double *C, int k, int r, int c) {
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) {
      double s = 0;
      for (int l = 0; l < k; ++l) s += A[(size_t)l * r + i] * B[(size_t)l * c + j];
      C[(size_t)i * c + j] = s;
    }
}

/* Infinity norm (max row sum). */
static double norm_inf(const double *A, int r, int c) {
  double m = 0;
  for (int i = 0; i < r; ++i) {
    double s = 0;
    for (int j = 0; j < c; ++j) s += fabs(A[(size_t)i * c + j]);
    m = fmax(m, s);
  }
  return m;
}

/* exp([0 1; -w2 -c] dt) in closed form, entries e[0..3] row-major. */
static void modal_expm(double w2, double c, double dt, double e[4]) {
  const double sigma = 0.5 * c, disc = sigma * sigma - w2;
  double C, S; /* C = cos(wd dt) or cosh, S = sin(wd dt)/wd or sinh/wh, both times exp(-sigma dt) */
  if (disc < 0) {
    const double wd = sqrt(-disc), x = wd * dt, ex = exp(-sigma * dt);
    C = ex * cos(x);
    S = x < 1e-4 ? ex * dt * (1 - x * x / 6) : ex * sin(x) / wd;
  } else {
    const double wh = sqrt(disc), x = wh * dt;
    /* exp(-sigma dt) cosh(wh dt) etc. without overflow */
    const double ep = exp((wh - sigma) * dt), em = exp(-(wh + sigma) * dt);
    C = 0.5 * (ep + em);
    S = x < 1e-4 ? exp(-sigma * dt) * dt * (1 + x * x / 6) : 0.5 * (ep - em) / wh;
  }
  e[0] = C + sigma * S;
  e[1] = S;
  e[2] = -w2 * S;
  e[3] = C - sigma * S;
}

/* Checks the reduced model's structure: A = [0 I; -W -Cd], B = [0; Bq], E = [0; Eq], C = [0 Cv]. */
static int check_structure(const ctx_t *c, plant_model_t *md, const double *D) {
  const int n = md->n, r = md->r, m = md->m, p = md->p;
  const double *A = md->A;
  const double tol = PLANT_MODEL_RTOL;
  double wmax = 0;
  for (int i = 0; i < r; ++i) wmax = fmax(wmax, fabs(A[(size_t)(r + i) * n + i]));
  const double anorm = fmax(wmax, 1.0);
  double worst = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double a = A[(size_t)i * n + j];
      double expect;
      bool free_entry = false;
      if (i < r) expect = (j == i + r) ? 1.0 : 0.0;
      else if (j == i - r || j == i) { expect = a; free_entry = true; }  /* -w^2 and -c */
      else expect = 0.0;
      if (free_entry) continue;
      const double dev = fabs(a - expect) / (i < r ? 1.0 : anorm);
      REFUSE_OVER(dev,
                  "state_space.A: entry (%d, %d) = %.17g, expected %g: A must be [0 I; -diag(w^2) -diag(c)] "
                  "(modal form, x = [a; da/dt])",
                  i, j, a, expect);
    }
  for (int i = 0; i < r; ++i) {
    const double w2 = -A[(size_t)(r + i) * n + i], cd = -A[(size_t)(r + i) * n + r + i];
    if (!(w2 > 0)) return sb_json_fail(c, "state_space.A: mode %d has stiffness w^2 = %.17g, expected > 0", i + 1, w2);
    if (cd < 0) return sb_json_fail(c, "state_space.A: mode %d has negative damping %.17g", i + 1, cd);
    const double want = md->alpha + md->beta * w2;
    const double dev = fabs(cd - want) / fmax(want, 1e-300);
    REFUSE_OVER(dev,
                "state_space.A: mode %d damping %.17g differs from rayleigh_alpha + rayleigh_beta w^2 = %.17g "
                "(relative %.2e, tolerance %.0e)",
                i + 1, cd, want, dev, tol);
  }
  const double bnorm = fmax(max_abs(md->B, (size_t)n * m), 1e-300), enorm = fmax(max_abs(md->E, (size_t)n), 1e-300),
               cnorm = fmax(max_abs(md->C, (size_t)p * n), 1e-300);
  for (int i = 0; i < r; ++i) {
    for (int j = 0; j < m; ++j)
      if (fabs(md->B[(size_t)i * m + j]) > tol * bnorm)
        return sb_json_fail(c,
                            "state_space.B: entry (%d, %d) = %.17g, expected 0: inputs act on the modal accelerations",
                            i, j, md->B[(size_t)i * m + j]);
    if (fabs(md->E[i]) > tol * enorm)
      return sb_json_fail(
          c, "state_space.E: entry (%d, 0) = %.17g, expected 0: the tip force acts on the modal accelerations", i,
          md->E[i]);
  }
  for (int i = 0; i < p; ++i)
    for (int j = 0; j < r; ++j)
      if (fabs(md->C[(size_t)i * n + j]) > tol * cnorm)
        return sb_json_fail(c,
                            "state_space.C: entry (%d, %d) = %.17g, expected 0: the sensors see modal velocities only",
                            i, j, md->C[(size_t)i * n + j]);
  for (int i = 0; i < p * m; ++i)
    if (D[i] != 0.0)
      return sb_json_fail(c, "state_space.D: entry (%d, %d) = %.17g, expected 0: the sensors have no feedthrough",
                          i / m, i % m, D[i]);
  md->resid_structure = worst;
  return 0;
}

/* The reduced ZOH: closed-form Phi per mode, Gamma and GammaE by A Gamma = (Phi - I) B. */
static int check_reduced_zoh(const ctx_t *c, plant_model_t *md) {
  const int n = md->n, r = md->r, m = md->m;
  const double *A = md->A, *Phi = md->Phi, dt = md->delta_s;
  const double tol = PLANT_MODEL_ZOH_RTOL;
  double worst = 0;
  /* scaled states (w a, da/dt) make every block O(1) */
  for (int i = 0; i < r; ++i) {
    const double w2 = -A[(size_t)(r + i) * n + i], cd = -A[(size_t)(r + i) * n + r + i], w = sqrt(w2);
    double e[4];
    modal_expm(w2, cd, dt, e);
    const double scl[4] = {1, w, 1 / w, 1};
    const int idx[4][2] = {{i, i}, {i, r + i}, {r + i, i}, {r + i, r + i}};
    for (int k = 0; k < 4; ++k) {
      const double got = Phi[(size_t)idx[k][0] * n + idx[k][1]];
      const double dev = fabs(got - e[k]) * scl[k];
      REFUSE_OVER(dev,
                  "state_space.zoh.Phi: entry (%d, %d) = %.17g, the exponential of mode %d over delta_s = %g s is "
                  "%.17g (scaled difference %.2e, tolerance %.0e)",
                  idx[k][0], idx[k][1], got, i + 1, dt, e[k], dev, tol);
    }
    for (int j = 0; j < n; ++j) {
      if (j == i || j == r + i) continue;
      const double a = Phi[(size_t)i * n + j], b = Phi[(size_t)(r + i) * n + j];
      if (fabs(a) * w > tol || fabs(b) > tol) {
        return sb_json_fail(c, "state_space.zoh.Phi: row %d or %d couples mode %d to state %d: the modes are uncoupled",
                            i, r + i, i + 1, j);
      }
    }
  }
  /* A X = (Phi - I) Y, for (X, Y) = (Gamma, B) and (GammaE, E), relative to the terms' magnitude */
  const double *Xs[2] = {md->Gamma, md->GammaE}, *Ys[2] = {md->B, md->E};
  const char *names[2] = {"Gamma", "GammaE"};
  const int cols[2] = {m, 1};
  for (int s = 0; s < 2; ++s) {
    const int k = cols[s];
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < k; ++j) {
        double lhs = 0, rhs = 0, mag = 0;
        for (int l = 0; l < n; ++l) {
          const double t1 = A[(size_t)i * n + l] * Xs[s][(size_t)l * k + j];
          const double t2 = (Phi[(size_t)i * n + l] - (i == l)) * Ys[s][(size_t)l * k + j];
          lhs += t1;
          rhs += t2;
          mag += fabs(t1) + fabs(t2);
        }
        const double ref = mag + 1e-300;
        const double dev = fabs(lhs - rhs) / ref;
        worst = fmax(worst, dev);
        if (dev > tol && fabs(lhs - rhs) > 0)
          return sb_json_fail(
              c,
              "state_space.zoh.%s: column %d does not satisfy A %s = (Phi - I) %s at row %d (relative %.2e, "
              "tolerance %.0e): not the zero-order hold of this A",
              names[s], j, names[s], s ? "E" : "B", i, dev, tol);
      }
    }
  }
  md->resid_zoh = worst;
  return 0;
}

/* Full model against the reduced one, through the mode shapes. */
static int check_full(const ctx_t *c, plant_model_t *md) {
  const int nd = md->ndof, r = md->r, n = md->n, m = md->m, p = md->p;
  const double tol = PLANT_MODEL_RTOL;
  double worst = 0;
  int rc = -1;
  double *L = NULL, *X = NULL, *Y = NULL;
  const double *mats[2] = {md->M, md->K};
  const char *mnames[2] = {"full.M", "full.K"};
  L = malloc(sizeof(double) * (size_t)nd * nd);
  X = malloc(sizeof(double) * (size_t)nd * (size_t)(r > m ? (r > p ? r : p) : (m > p ? m : p)) + 8);
  Y = malloc(sizeof(double) * (size_t)(r + p) * (size_t)(r + m + 1) + 8);
  if (!L || !X || !Y) {
    sb_json_fail(c, "full: out of memory");
    goto done;
  }
  for (int s = 0; s < 2; ++s) {
    const double *S = mats[s];
    const double mx = max_abs(S, (size_t)nd * nd);
    for (int i = 0; i < nd; ++i)
      for (int j = 0; j < i; ++j)
        if (fabs(S[(size_t)i * nd + j] - S[(size_t)j * nd + i]) > tol * mx) {
          sb_json_fail(c, "%s: not symmetric: (%d, %d) = %.17g but (%d, %d) = %.17g", mnames[s], i, j,
                       S[(size_t)i * nd + j], j, i, S[(size_t)j * nd + i]);
          goto done;
        }
    memcpy(L, S, sizeof(double) * (size_t)nd * nd);
    const int piv = sb_cholesky(L, nd);
    if (piv) {
      sb_json_fail(c, "%s: not positive definite (Cholesky fails at pivot %d)", mnames[s], piv);
      goto done;
    }
  }
  /* T' M T = I */
  matmul(md->M, md->T, X, nd, nd, r);
  matmul_tn(md->T, X, Y, nd, r, r);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < r; ++j) {
      const double dev = fabs(Y[(size_t)i * r + j] - (i == j));
      FAIL_OVER(dev,
                "mode_shapes: T' M T differs from I by %.2e at (%d, %d) (tolerance %.0e): not mass-normalised modes of "
                "full.M",
                dev, i, j, tol);
    }
  /* T' K T = diag(w^2) */
  matmul(md->K, md->T, X, nd, nd, r);
  matmul_tn(md->T, X, Y, nd, r, r);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < r; ++j) {
      const double wi2 = -md->A[(size_t)(r + i) * n + i], wj2 = -md->A[(size_t)(r + j) * n + j];
      const double want = i == j ? wi2 : 0.0;
      const double dev = fabs(Y[(size_t)i * r + j] - want) / sqrt(wi2 * wj2);
      FAIL_OVER(dev,
                "mode_shapes: T' K T at (%d, %d) = %.17g, state_space.A gives %.17g (relative %.2e, tolerance %.0e): "
                "the reduced model does not come from full.K",
                i, j, Y[(size_t)i * r + j], want, dev, tol);
    }
  /* lower B = T' g, lower E = T' f, right C = b T */
  matmul_tn(md->T, md->g, Y, nd, r, m);
  const double gmag = fmax(max_abs(Y, (size_t)r * m), 1e-300);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < m; ++j) {
      const double dev = fabs(Y[(size_t)i * m + j] - md->B[(size_t)(r + i) * m + j]) / gmag;
      FAIL_OVER(dev, "state_space.B: row %d, column %d = %.17g but T' g gives %.17g (relative %.2e, tolerance %.0e)",
                r + i, j, md->B[(size_t)(r + i) * m + j], Y[(size_t)i * m + j], dev, tol);
    }
  matmul_tn(md->T, md->f, Y, nd, r, 1);
  const double fmag = fmax(max_abs(Y, (size_t)r), 1e-300);
  for (int i = 0; i < r; ++i) {
    const double dev = fabs(Y[i] - md->E[r + i]) / fmag;
    FAIL_OVER(dev, "state_space.E: row %d = %.17g but T' f gives %.17g (relative %.2e, tolerance %.0e)", r + i,
              md->E[r + i], Y[i], dev, tol);
  }
  matmul(md->b, md->T, Y, p, nd, r);
  const double bmag = fmax(max_abs(Y, (size_t)p * r), 1e-300);
  for (int i = 0; i < p; ++i)
    for (int j = 0; j < r; ++j) {
      const double dev = fabs(Y[(size_t)i * r + j] - md->C[(size_t)i * n + r + j]) / bmag;
      FAIL_OVER(dev, "state_space.C: row %d, column %d = %.17g but b T gives %.17g (relative %.2e, tolerance %.0e)", i,
                r + j, md->C[(size_t)i * n + r + j], Y[(size_t)i * r + j], dev, tol);
    }
  md->resid_full = worst;
  rc = 0;
done:
  free(L);
  free(X);
  free(Y);
  return rc;
}

/* Full modes: Phi' M Phi = I, Phi' K Phi diagonal with a positive diagonal (omega2_full), and the
 * first r columns equal mode_shapes (same modes, same signs). */
static int check_full_modes(const ctx_t *c, plant_model_t *md) {
  const int nd = md->ndof, r = md->r;
  const double tol = PLANT_MODEL_RTOL;
  const double *P = md->modes_full;
  double worst = 0;
  int rc = -1;
  double *X = malloc(sizeof(double) * (size_t)nd * nd), *Y = malloc(sizeof(double) * (size_t)nd * nd);
  md->omega2_full = malloc(sizeof(double) * (size_t)nd);
  if (!X || !Y || !md->omega2_full) {
    sb_json_fail(c, "full.modes: out of memory");
    goto done;
  }
  matmul(md->M, P, X, nd, nd, nd);
  matmul_tn(P, X, Y, nd, nd, nd);
  for (int i = 0; i < nd; ++i)
    for (int j = 0; j < nd; ++j) {
      const double dev = fabs(Y[(size_t)i * nd + j] - (i == j));
      FAIL_OVER(dev,
                "full.modes: Phi' M Phi differs from I by %.2e at (%d, %d) (tolerance %.0e): not mass-normalised modes "
                "of full.M",
                dev, i, j, tol);
    }
  matmul(md->K, P, X, nd, nd, nd);
  matmul_tn(P, X, Y, nd, nd, nd);
  for (int i = 0; i < nd; ++i) {
    md->omega2_full[i] = Y[(size_t)i * nd + i];
    if (!(md->omega2_full[i] > 0)) {
      sb_json_fail(c, "full.modes: column %d has Phi' K Phi = %.17g: expected > 0", i, md->omega2_full[i]);
      goto done;
    }
  }
  for (int i = 0; i < nd; ++i)
    for (int j = 0; j < nd; ++j) {
      if (i == j) continue;
      const double dev = fabs(Y[(size_t)i * nd + j]) / sqrt(md->omega2_full[i] * md->omega2_full[j]);
      FAIL_OVER(dev,
                "full.modes: Phi' K Phi is not diagonal: (%d, %d) = %.17g (relative %.2e, tolerance %.0e): not modes "
                "of (full.K, full.M)",
                i, j, Y[(size_t)i * nd + j], dev, tol);
    }
  for (int j = 0; j < r; ++j) {
    double mx = 0;
    for (int i = 0; i < nd; ++i) mx = fmax(mx, fabs(md->T[(size_t)i * r + j]));
    for (int i = 0; i < nd; ++i) {
      const double dev = fabs(P[(size_t)i * nd + j] - md->T[(size_t)i * r + j]) / fmax(mx, 1e-300);
      FAIL_OVER(dev,
                "full.modes: column %d differs from mode_shapes at row %d (relative %.2e, tolerance %.0e): the first "
                "retained_modes columns must be the retained modes",
                j, i, dev, tol);
    }
  }
  md->resid_full_modes = worst;
  rc = 0;
done:
  free(X);
  free(Y);
  return rc;
}

/* Full ZOH: commutes with A_full, A Gamma = (Phi - I) B, retained-mode projection equals Phi. */
static int check_full_zoh(const ctx_t *c, plant_model_t *md) {
  const int nd = md->ndof, nx = 2 * nd, m = md->m, r = md->r, n = md->n;
  const double tol = PLANT_MODEL_ZOH_RTOL;
  int rc = -1;
  double worst = 0;
  double *Af = calloc((size_t)nx * nx, sizeof(double)), *Bf = calloc((size_t)nx * (m + 1), sizeof(double));
  double *L = malloc(sizeof(double) * (size_t)nd * nd), *P1 = malloc(sizeof(double) * (size_t)nx * nx),
         *P2 = malloc(sizeof(double) * (size_t)nx * nx);
  double *TtM = malloc(sizeof(double) * (size_t)r * nd + 8), *tmp = malloc(sizeof(double) * (size_t)nd * 2 * r + 8);
  if (!Af || !Bf || !L || !P1 || !P2 || !TtM || !tmp) {
    sb_json_fail(c, "full.zoh: out of memory");
    goto done;
  }
  /* A_full = [0 I; -M^-1 K  -M^-1 C], B_full = [0; M^-1 [g f]] by Cholesky of M */
  memcpy(L, md->M, sizeof(double) * (size_t)nd * nd);
  if (sb_cholesky(L, nd)) {
    sb_json_fail(c, "full.M: not positive definite");
    goto done;
  }
  for (int col = 0; col < nd + m + 1; ++col) {
    double *v = tmp; /* rhs column */
    for (int i = 0; i < nd; ++i)
      v[i] = col < nd ? md->K[(size_t)i * nd + col] : col < nd + m ? md->g[(size_t)i * m + (col - nd)] : md->f[i];
    sb_chol_solve(L, nd, v);
    for (int i = 0; i < nd; ++i) {
      if (col < nd) {
        Af[(size_t)(nd + i) * nx + col] = -v[i];                                  /* -M^-1 K */
        Af[(size_t)(nd + i) * nx + nd + col] = -md->beta * v[i] - (i == col ? md->alpha : 0.0); /* -M^-1 C */
      } else {
        Bf[(size_t)(nd + i) * (m + 1) + (col - nd)] = v[i];
      }
    }
  }
  for (int i = 0; i < nd; ++i) Af[(size_t)i * nx + nd + i] = 1.0;
  const double *Phi = md->Phi_full;
  matmul(Af, Phi, P1, nx, nx, nx);
  matmul(Phi, Af, P2, nx, nx, nx);
  const double ref = norm_inf(Af, nx, nx) * norm_inf(Phi, nx, nx);
  for (size_t i = 0; i < (size_t)nx * nx; ++i) {
    const double dev = fabs(P1[i] - P2[i]) / ref;
    FAIL_OVER(dev,
              "full.zoh.Phi: does not commute with the full A at (%zu, %zu) (relative %.2e, tolerance %.0e): not the "
              "exponential of this model",
              i / nx, i % nx, dev, tol);
  }
  /* A [Gamma GammaE] = (Phi - I) [Bg Bf] column by column */
  for (int j = 0; j < m + 1; ++j) {
    const double *G = j < m ? md->Gamma_full : md->GammaE_full;
    const int gk = j < m ? m : 1, gj = j < m ? j : 0;
    double lmax = 0, dmax = 0;
    for (int i = 0; i < nx; ++i) {
      double lhs = 0, rhs = 0;
      for (int l = 0; l < nx; ++l) {
        lhs += Af[(size_t)i * nx + l] * G[(size_t)l * gk + gj];
        rhs += (Phi[(size_t)i * nx + l] - (i == l)) * Bf[(size_t)l * (m + 1) + j];
      }
      dmax = fmax(dmax, fabs(lhs - rhs));
      lmax = fmax(lmax, fmax(fabs(lhs), fabs(rhs)));
    }
    const double dev = dmax / fmax(lmax, 1e-300);
    FAIL_OVER(dev, "full.zoh.%s: column %d does not satisfy A Gamma = (Phi - I) B (relative %.2e, tolerance %.0e)",
              j < m ? "Gamma" : "GammaE", gj, dev, tol);
  }
  /* blkdiag(T' M) Phi_full blkdiag(T) = Phi (the retained modes) */
  matmul_tn(md->T, md->M, TtM, nd, r, nd);
  for (int bi = 0; bi < 2; ++bi)
    for (int bj = 0; bj < 2; ++bj) {
      /* block (bi, bj) of Phi_full is nd x nd at rows bi*nd, cols bj*nd */
      for (int i = 0; i < nd; ++i)
        for (int j = 0; j < r; ++j) {
          double s = 0;
          for (int l = 0; l < nd; ++l) s += Phi[(size_t)(bi * nd + i) * nx + bj * nd + l] * md->T[(size_t)l * r + j];
          tmp[(size_t)i * r + j] = s;
        }
      for (int i = 0; i < r; ++i)
        for (int j = 0; j < r; ++j) {
          double s = 0;
          for (int l = 0; l < nd; ++l) s += TtM[(size_t)i * nd + l] * tmp[(size_t)l * r + j];
          const double want = md->Phi[(size_t)(bi * r + i) * n + bj * r + j];
          const double wi = sqrt(-md->A[(size_t)(r + i) * n + i]), wj = sqrt(-md->A[(size_t)(r + j) * n + j]);
          const double scl = (bi == 0 ? wi : 1.0) / (bj == 0 ? wj : 1.0);
          const double dev = fabs(s - want) * scl;
          FAIL_OVER(dev,
                    "full.zoh.Phi: its restriction to retained mode %d differs from state_space.zoh.Phi at (%d, %d): "
                    "%.17g vs %.17g (scaled difference %.2e, tolerance %.0e)",
                    i + 1, bi * r + i, bj * r + j, s, want, dev, tol);
        }
    }
  md->resid_full_zoh = worst;
  rc = 0;
done:
  free(Af);
  free(Bf);
  free(L);
  free(P1);
  free(P2);
  free(TtM);
  free(tmp);
  return rc;
}

int plant_model_check(const sb_json_ctx_t *c, plant_model_t *md, const double *D) {
  if (check_structure(c, md, D) || check_reduced_zoh(c, md)) return -1;
  if (md->full_written && check_full(c, md)) return -1;
  if (md->full_zoh && check_full_zoh(c, md)) return -1;
  if (md->full_modes && check_full_modes(c, md)) return -1;
  return 0;
}
