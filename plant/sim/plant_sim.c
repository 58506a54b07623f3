#include "plant_sim.h"

#include <cvode/cvode.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "sb_linalg.h"

struct plant_sim {
  plant_sim_config_t cfg;
  const plant_model_t *md;
  int nq, nx, m, p, r;
  double delta;
  /* second-order form: v' = Abot x + G u + F r, with Abot = [-Kq -Cq] (nq x nx) */
  double *Abot, *G, *F, *Cy, *tip, *Me, *Ke, *Pm, *Lk;
  /* ZOH (borrowed from the model) */
  const double *Phi, *Gam, *GamE;
  /* state and inputs */
  double *x, *xtmp, *w, *forcing, *u;
  double r_force;
  int64_t j;
  bool need_reinit;
  int64_t tstop_j; /* CVODE's stop time, as a sub-interval index (the next period boundary); -1 none */
  /* CVODE in modal coordinates (the reduced model; the full model when the file carries
   * full.modes): per mode i, a'' = fm - w2 a - cd a'. z holds [a; a'] per mode, or for a split
   * mode (split[i]) its eigen-coordinates (p, q) with a = p + q, a' = ls p + lf q, p' = ls p -
   * fm / (lf - ls), q' = lf q + fm / (lf - ls). The state x is [a; a'] (reduced) or
   * [Pf a; Pf a'] (full), refreshed after every sub-interval. */
  bool modal;
  int nm;
  double *z, *w2, *cd, *Gm, *Fm, *fm, *PtM, *atolv, *ls, *lf, *idl, *ewf;
  unsigned char *split;
  const double *Pf; /* full.modes (nd x nm), borrowed; NULL for the reduced model */
  /* CVODE */
  SUNContext ctx;
  N_Vector yv;
  SUNMatrix J;
  SUNLinearSolver LS;
  void *cvode;
  plant_sim_stats_t done_stats; /* counters of integrations before the last CVodeReInit */
  long reinits;
  int64_t intervals; /* sub-intervals advanced since create */
  char cv_msg[256];
  char err[512];
};

const char *plant_kind_name(plant_kind_t k) { return k == PLANT_FULL ? "full" : "reduced"; }
const char *plant_integrator_name(plant_integrator_t i) { return i == PLANT_ZOH ? "zoh" : "cvode"; }

void plant_sim_config_default(plant_sim_config_t *c) {
  *c = (plant_sim_config_t){.kind = PLANT_REDUCED, .integrator = PLANT_CVODE, .rtol = PLANT_DEFAULT_RTOL,
                            .atol = PLANT_DEFAULT_ATOL, .max_steps = 10000,
                            .hmax_div = PLANT_DEFAULT_HMAX_DIV, .cvode_nodal = false};
}

/* ---- SUNDIALS glue: every return code goes through ck() ---- */

static void on_cvode_error(int code, const char *module, const char *function, char *msg, void *user) {
  plant_sim_t *s = user;
  if (code < 0) (void)snprintf(s->cv_msg, sizeof s->cv_msg, "%s %s: %s", module, function, msg);
}

typedef enum { FLAG_CV, FLAG_LS, FLAG_INT } flag_kind_t;

/* Names the failed call and its flag in s->err. Returns 0 when flag is a success code. */
static int ck(plant_sim_t *s, int flag, const char *call, flag_kind_t kind) {
  if (kind == FLAG_INT ? flag == 0 : flag >= 0) return 0;
  char *name = kind == FLAG_CV ? CVodeGetReturnFlagName(flag) : kind == FLAG_LS ? CVodeGetLinReturnFlagName(flag) : NULL;
  (void)snprintf(s->err, sizeof s->err, "%s failed: %s (%d)%s%s", call, name ? name : "error", flag,
                 s->cv_msg[0] ? ": " : "", s->cv_msg);
  free(name); /* CVODE allocates flag names with malloc */
  return -1;
}

static int ckp(plant_sim_t *s, const void *ptr, const char *call) {
  if (ptr) return 0;
  (void)snprintf(s->err, sizeof s->err, "%s failed (returned NULL)", call);
  return -1;
}

static int rhs(realtype t, N_Vector y, N_Vector ydot, void *user) {
  (void)t;
  const plant_sim_t *s = user;
  const double *x = N_VGetArrayPointer(y);
  double *xd = N_VGetArrayPointer(ydot);
  const int nq = s->nq, nx = s->nx;
  for (int i = 0; i < nq; ++i) xd[i] = x[nq + i];
  for (int i = 0; i < nq; ++i) {
    const double *a = s->Abot + (size_t)i * nx;
    double acc = s->forcing[i];
    for (int k = 0; k < nx; ++k) acc += a[k] * x[k];
    xd[nq + i] = acc;
  }
  return 0;
}

/* The Jacobian is the constant system matrix [0 I; Abot]. */
static int jac(realtype t, N_Vector y, N_Vector fy, SUNMatrix J, void *user, N_Vector t1, N_Vector t2, N_Vector t3) {
  (void)t; (void)y; (void)fy; (void)t1; (void)t2; (void)t3;
  const plant_sim_t *s = user;
  const int nq = s->nq, nx = s->nx;
  for (int c = 0; c < nx; ++c) {
    realtype *col = SM_COLUMN_D(J, c);
    for (int i = 0; i < nq; ++i) col[i] = (c == nq + i) ? 1.0 : 0.0;
    for (int i = 0; i < nq; ++i) col[nq + i] = s->Abot[(size_t)i * nx + c];
  }
  return 0;
}

/* ---- serial vector operations compiled with this project's flags ----
 * CVODE spends most of a step in N_Vector operations on short vectors (12 to 40 entries). The
 * serial implementations inside Debian's libsundials are built without optimisation (every
 * variable through the stack: about 20 instructions per entry for a linear sum), so the vectors
 * made here carry these equivalents of the hot operations instead; the content is the serial
 * one (NV_DATA_S, NV_LENGTH_S) and every other operation stays SUNDIALS' own. */

/* Two lanes at a time (SSE2 on x86-64; GCC and Clang vector extensions), loads and stores
 * through memcpy (no alignment assumed). Element-wise results round as the scalar loop; the
 * weighted norm sums in two interleaved partial sums. */
typedef double v2d __attribute__((vector_size(16)));
static inline v2d ld2(const double *p) {
  v2d v;
  memcpy(&v, p, sizeof v);
  return v;
}
static inline void st2(double *p, v2d v) { memcpy(p, &v, sizeof v); }

static void vo_linearsum(realtype a, N_Vector x, realtype b, N_Vector y, N_Vector z) {
  const sunindextype n = NV_LENGTH_S(x);
  const realtype *xd = NV_DATA_S(x), *yd = NV_DATA_S(y);
  realtype *zd = NV_DATA_S(z);
  sunindextype i = 0;
  if (a == 1.0 && b == 1.0) { /* the Nordsieck predictor, q (q + 1) / 2 of them a step */
    for (; i + 2 <= n; i += 2) st2(zd + i, ld2(xd + i) + ld2(yd + i));
    for (; i < n; ++i) zd[i] = xd[i] + yd[i];
    return;
  }
  const v2d a2 = {a, a}, b2 = {b, b};
  for (; i + 2 <= n; i += 2) st2(zd + i, a2 * ld2(xd + i) + b2 * ld2(yd + i));
  for (; i < n; ++i) zd[i] = a * xd[i] + b * yd[i];
}
static void vo_const(realtype c, N_Vector z) {
  const sunindextype n = NV_LENGTH_S(z);
  realtype *zd = NV_DATA_S(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = c;
}
static void vo_scale(realtype c, N_Vector x, N_Vector z) {
  const sunindextype n = NV_LENGTH_S(x);
  const realtype *xd = NV_DATA_S(x);
  realtype *zd = NV_DATA_S(z);
  const v2d c2 = {c, c};
  sunindextype i = 0;
  for (; i + 2 <= n; i += 2) st2(zd + i, c2 * ld2(xd + i));
  for (; i < n; ++i) zd[i] = c * xd[i];
}
static void vo_prod(N_Vector x, N_Vector y, N_Vector z) {
  const sunindextype n = NV_LENGTH_S(x);
  const realtype *xd = NV_DATA_S(x), *yd = NV_DATA_S(y);
  realtype *zd = NV_DATA_S(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = xd[i] * yd[i];
}
static void vo_abs(N_Vector x, N_Vector z) {
  const sunindextype n = NV_LENGTH_S(x);
  const realtype *xd = NV_DATA_S(x);
  realtype *zd = NV_DATA_S(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = fabs(xd[i]);
}
static void vo_inv(N_Vector x, N_Vector z) {
  const sunindextype n = NV_LENGTH_S(x);
  const realtype *xd = NV_DATA_S(x);
  realtype *zd = NV_DATA_S(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = 1.0 / xd[i];
}
static void vo_addconst(N_Vector x, realtype b, N_Vector z) {
  const sunindextype n = NV_LENGTH_S(x);
  const realtype *xd = NV_DATA_S(x);
  realtype *zd = NV_DATA_S(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = xd[i] + b;
}
static realtype vo_wsqrsumlocal(N_Vector x, N_Vector w) {
  const sunindextype n = NV_LENGTH_S(x);
  const realtype *xd = NV_DATA_S(x), *wd = NV_DATA_S(w);
  v2d acc = {0, 0};
  sunindextype i = 0;
  for (; i + 2 <= n; i += 2) {
    const v2d p = ld2(xd + i) * ld2(wd + i);
    acc += p * p;
  }
  realtype sum = acc[0] + acc[1];
  for (; i < n; ++i) {
    const realtype p = xd[i] * wd[i];
    sum += p * p;
  }
  return sum;
}
static realtype vo_wrmsnorm(N_Vector x, N_Vector w) {
  return sqrt(vo_wsqrsumlocal(x, w) / (realtype)NV_LENGTH_S(x));
}
static realtype vo_maxnorm(N_Vector x) {
  const sunindextype n = NV_LENGTH_S(x);
  const realtype *xd = NV_DATA_S(x);
  realtype m = 0;
  for (sunindextype i = 0; i < n; ++i) m = fmax(m, fabs(xd[i]));
  return m;
}
static realtype vo_min(N_Vector x) {
  const sunindextype n = NV_LENGTH_S(x);
  const realtype *xd = NV_DATA_S(x);
  realtype m = xd[0];
  for (sunindextype i = 1; i < n; ++i) m = fmin(m, xd[i]);
  return m;
}
static int vo_linearcombination(int nv, realtype *c, N_Vector *X, N_Vector z) {
  const sunindextype n = NV_LENGTH_S(z);
  realtype *zd = NV_DATA_S(z);
  for (sunindextype i = 0; i < n; ++i) {
    realtype acc = c[0] * NV_DATA_S(X[0])[i];
    for (int k = 1; k < nv; ++k) acc += c[k] * NV_DATA_S(X[k])[i];
    zd[i] = acc;
  }
  return 0;
}
static int vo_scaleaddmulti(int nv, realtype *a, N_Vector x, N_Vector *Y, N_Vector *Z) {
  const sunindextype n = NV_LENGTH_S(x);
  const realtype *xd = NV_DATA_S(x);
  for (int k = 0; k < nv; ++k) /* element by element: x may be one of the Z */
    if (NV_DATA_S(Z[k]) == xd) {
      for (sunindextype i = 0; i < n; ++i) {
        const realtype xi = xd[i];
        for (int l = 0; l < nv; ++l) NV_DATA_S(Z[l])[i] = a[l] * xi + NV_DATA_S(Y[l])[i];
      }
      return 0;
    }
  for (int k = 0; k < nv; ++k) {
    const realtype *yd = NV_DATA_S(Y[k]);
    realtype *zd = NV_DATA_S(Z[k]);
    const v2d a2 = {a[k], a[k]};
    sunindextype i = 0;
    for (; i + 2 <= n; i += 2) st2(zd + i, a2 * ld2(xd + i) + ld2(yd + i));
    for (; i < n; ++i) zd[i] = a[k] * xd[i] + yd[i];
  }
  return 0;
}

/* The serial vector of n entries over data (not owned), with the operations above. */
static N_Vector make_vector(sunindextype n, double *data, SUNContext ctx) {
  N_Vector v = N_VMake_Serial(n, data, ctx);
  if (!v) return NULL;
  if (N_VEnableFusedOps_Serial(v, SUNTRUE) != 0) {
    N_VDestroy(v);
    return NULL;
  }
  N_Vector_Ops o = v->ops;
  o->nvlinearsum = vo_linearsum;
  o->nvconst = vo_const;
  o->nvscale = vo_scale;
  o->nvprod = vo_prod;
  o->nvabs = vo_abs;
  o->nvinv = vo_inv;
  o->nvaddconst = vo_addconst;
  o->nvwrmsnorm = vo_wrmsnorm;
  o->nvwsqrsumlocal = vo_wsqrsumlocal;
  o->nvmaxnorm = vo_maxnorm;
  o->nvmaxnormlocal = vo_maxnorm;
  o->nvmin = vo_min;
  o->nvminlocal = vo_min;
  o->nvlinearcombination = vo_linearcombination;
  o->nvscaleaddmulti = vo_scaleaddmulti;
  return v;
}

/* Modal right-hand side: one damped oscillator per mode. */
static int rhs_modal(realtype t, N_Vector y, N_Vector ydot, void *user) {
  (void)t;
  const plant_sim_t *s = user;
  const double *z = N_VGetArrayPointer(y);
  double *zd = N_VGetArrayPointer(ydot);
  const int nm = s->nm;
  for (int i = 0; i < nm; ++i) {
    if (s->split[i]) {
      zd[i] = s->ls[i] * z[i] - s->fm[i] * s->idl[i];
      zd[nm + i] = s->lf[i] * z[nm + i] + s->fm[i] * s->idl[i];
    } else {
      zd[i] = z[nm + i];
      zd[nm + i] = s->fm[i] - s->w2[i] * z[i] - s->cd[i] * z[nm + i];
    }
  }
  return 0;
}

/* A matrix-embedded SUNLinearSolver for the modal Jacobian J = [0 I; -diag(w2) -diag(cd)]:
 * (I - gamma J) is one 2x2 block per mode, [1 -g; g w2  1 + g cd], solved in closed form with
 * the current gamma (no matrix, no factorisation). */
static SUNLinearSolver_Type modal_ls_type(SUNLinearSolver S) {
  (void)S;
  return SUNLINEARSOLVER_MATRIX_EMBEDDED;
}
static int modal_ls_solve(SUNLinearSolver S, SUNMatrix A, N_Vector x, N_Vector b, realtype tol) {
  (void)A; (void)tol;
  const plant_sim_t *s = S->content;
  realtype g = 0;
  if (CVodeGetCurrentGamma(s->cvode, &g) != CV_SUCCESS) return SUNLS_MEM_FAIL;
  const double *bb = N_VGetArrayPointer(b);
  double *xx = N_VGetArrayPointer(x);
  const int nm = s->nm;
  for (int i = 0; i < nm; ++i) {
    if (s->split[i]) {
      xx[i] = bb[i] / (1.0 - g * s->ls[i]);
      xx[nm + i] = bb[nm + i] / (1.0 - g * s->lf[i]);
      continue;
    }
    const double b1 = bb[i], b2 = bb[nm + i], d22 = 1.0 + g * s->cd[i], gw = g * s->w2[i];
    const double inv = 1.0 / (d22 + g * gw);
    xx[i] = (d22 * b1 + g * b2) * inv;
    xx[nm + i] = (b2 - gw * b1) * inv;
  }
  return SUNLS_SUCCESS;
}
static int modal_ls_free(SUNLinearSolver S) {
  if (!S) return SUNLS_SUCCESS;
  S->content = NULL;
  SUNLinSolFreeEmpty(S);
  return SUNLS_SUCCESS;
}

/* CVODE's error weights, 1 / (rtol |z_i| + atol) as with scalar tolerances, except the fast
 * coordinate of a split mode, weighted PLANT_FAST_WEIGHT times less (plant_sim.h). */
static int ewt_modal(N_Vector y, N_Vector ewt, void *user) {
  const plant_sim_t *s = user;
  const double *z = N_VGetArrayPointer(y);
  double *e = N_VGetArrayPointer(ewt);
  const int n = 2 * s->nm;
  const double rt = s->cfg.rtol;
  for (int i = 0; i < n; ++i) e[i] = s->ewf[i] / (rt * fabs(z[i]) + s->atolv[i]);
  return 0;
}

static int cvode_setup(plant_sim_t *s) {
  /* fixed order: context, vector, CVodeCreate, Init, tolerances, matrix, linear solver, Jacobian */
  if (ck(s, SUNContext_Create(NULL, &s->ctx), "SUNContext_Create", FLAG_INT)) return -1;
  s->yv = make_vector(s->nx, s->modal ? s->z : s->x, s->ctx);
  if (ckp(s, s->yv, "N_VMake_Serial")) return -1;
  s->cvode = CVodeCreate(CV_BDF, s->ctx);
  if (ckp(s, s->cvode, "CVodeCreate")) return -1;
  if (ck(s, CVodeSetErrHandlerFn(s->cvode, on_cvode_error, s), "CVodeSetErrHandlerFn", FLAG_CV)) return -1;
  if (ck(s, CVodeInit(s->cvode, s->modal ? rhs_modal : rhs, 0.0, s->yv), "CVodeInit", FLAG_CV)) return -1;
  if (s->modal) {
    if (ck(s, CVodeWFtolerances(s->cvode, ewt_modal), "CVodeWFtolerances", FLAG_CV)) return -1;
  } else if (ck(s, CVodeSStolerances(s->cvode, s->cfg.rtol, s->cfg.atol), "CVodeSStolerances", FLAG_CV)) {
    return -1;
  }
  if (s->modal) {
    s->LS = SUNLinSolNewEmpty(s->ctx);
    if (ckp(s, s->LS, "SUNLinSolNewEmpty")) return -1;
    s->LS->content = s;
    s->LS->ops->gettype = modal_ls_type;
    s->LS->ops->solve = modal_ls_solve;
    s->LS->ops->free = modal_ls_free;
    if (ck(s, CVodeSetLinearSolver(s->cvode, s->LS, NULL), "CVodeSetLinearSolver", FLAG_LS)) return -1;
    /* The ODE is linear and the solve exact at the current gamma, so the first Newton iterate
     * solves the BDF system: solve every right-hand side (no "small residual, skip" shortcut) and
     * accept the first iterate (the convergence test would only cost a second iteration). */
    if (ck(s, CVodeSetEpsLin(s->cvode, 1e-300), "CVodeSetEpsLin", FLAG_LS)) return -1;
    if (ck(s, CVodeSetNonlinConvCoef(s->cvode, 1e6), "CVodeSetNonlinConvCoef", FLAG_CV)) return -1;
  } else {
    s->J = SUNDenseMatrix(s->nx, s->nx, s->ctx);
    if (ckp(s, s->J, "SUNDenseMatrix")) return -1;
    s->LS = SUNLinSol_Dense(s->yv, s->J, s->ctx);
    if (ckp(s, s->LS, "SUNLinSol_Dense")) return -1;
    if (ck(s, CVodeSetLinearSolver(s->cvode, s->LS, s->J), "CVodeSetLinearSolver", FLAG_LS)) return -1;
    if (ck(s, CVodeSetJacFn(s->cvode, jac), "CVodeSetJacFn", FLAG_LS)) return -1;
  }
  if (ck(s, CVodeSetUserData(s->cvode, s), "CVodeSetUserData", FLAG_CV)) return -1;
  if (ck(s, CVodeSetMaxNumSteps(s->cvode, s->cfg.max_steps), "CVodeSetMaxNumSteps", FLAG_CV)) return -1;
  if (ck(s, CVodeSetMaxStep(s->cvode, s->delta / s->cfg.hmax_div), "CVodeSetMaxStep", FLAG_CV)) return -1;
  return 0;
}

/* ---- create / destroy: everything is freed in plant_sim_destroy ---- */

void plant_sim_destroy(plant_sim_t *s) {
  if (!s) return;
  if (s->cvode) CVodeFree(&s->cvode);
  if (s->LS) SUNLinSolFree(s->LS);
  if (s->J) SUNMatDestroy(s->J);
  if (s->yv) N_VDestroy(s->yv); /* made with N_VMake_Serial: does not free s->x */
  if (s->ctx) SUNContext_Free(&s->ctx);
  double *arrays[] = {s->Abot, s->G, s->F, s->Cy, s->tip, s->Me, s->Ke, s->Pm, s->Lk,
                      s->x, s->xtmp, s->w, s->forcing, s->u, s->w2, s->cd, s->Gm, s->Fm, s->fm,
                      s->PtM, s->atolv, s->ls, s->lf, s->idl, s->ewf, s->z};
  for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; ++i) free(arrays[i]);
  free(s->split);
  free(s);
}

static double *alloc0(size_t n) { return calloc(n ? n : 1, sizeof(double)); }

/* The modal form for CVODE (plant_sim.h): the reduced model is modal already; the full model is
 * projected on all its modes when the file carries them (full.modes), else (or when asked, with
 * cvode_nodal) CVODE runs on the nodal state with SUNDIALS' dense LU. */
static int modal_setup(plant_sim_t *s) {
  const plant_model_t *md = s->md;
  const int m = s->m;
  if (s->cfg.kind == PLANT_FULL && (!md->full_modes || s->cfg.cvode_nodal)) return 0;
  s->modal = true;
  const int nm = s->nq;
  s->nm = nm;
  s->w2 = alloc0((size_t)nm);
  s->cd = alloc0((size_t)nm);
  s->Gm = alloc0((size_t)nm * m);
  s->Fm = alloc0((size_t)nm);
  s->fm = alloc0((size_t)nm);
  s->atolv = alloc0((size_t)2 * nm);
  s->ls = alloc0((size_t)nm);
  s->lf = alloc0((size_t)nm);
  s->idl = alloc0((size_t)nm);
  s->ewf = alloc0((size_t)2 * nm);
  s->split = calloc((size_t)nm + 1, 1);
  s->z = alloc0((size_t)2 * nm);
  if (!s->w2 || !s->cd || !s->Gm || !s->Fm || !s->fm || !s->atolv || !s->ls || !s->lf || !s->idl || !s->ewf ||
      !s->split || !s->z)
    return -1;
  if (s->cfg.kind == PLANT_REDUCED) {
    for (int i = 0; i < nm; ++i) {
      s->w2[i] = -s->Abot[(size_t)i * s->nx + i];
      s->cd[i] = -s->Abot[(size_t)i * s->nx + nm + i];
      for (int k = 0; k < m; ++k) s->Gm[(size_t)i * m + k] = s->G[(size_t)i * m + k];
      s->Fm[i] = s->F[i];
    }
  } else {
    const int nd = md->ndof;
    s->Pf = md->modes_full;
    s->PtM = alloc0((size_t)nm * nd);
    if (!s->PtM) return -1;
    for (int i = 0; i < nm; ++i) {
      s->w2[i] = md->omega2_full[i];
      s->cd[i] = md->alpha + md->beta * md->omega2_full[i];
      for (int k = 0; k < nd; ++k) {
        double acc = 0;
        for (int l = 0; l < nd; ++l) acc += s->Pf[(size_t)l * nm + i] * md->M[(size_t)l * nd + k];
        s->PtM[(size_t)i * nd + k] = acc;
      }
      for (int k = 0; k < m; ++k) {
        double acc = 0;
        for (int l = 0; l < nd; ++l) acc += s->Pf[(size_t)l * nm + i] * md->g[(size_t)l * m + k];
        s->Gm[(size_t)i * m + k] = acc;
      }
      double acc = 0;
      for (int l = 0; l < nd; ++l) acc += s->Pf[(size_t)l * nm + i] * md->f[l];
      s->Fm[i] = acc;
    }
  }
  /* The overdamped modes whose fast root decays by e^-PLANT_SPLIT_DECAY or more within one Delta
   * go to their eigen-coordinates, the fast one weighted PLANT_FAST_WEIGHT in the error test. */
  for (int i = 0; i < nm; ++i) {
    s->ewf[i] = s->ewf[nm + i] = 1.0;
    s->atolv[i] = s->atolv[nm + i] = s->cfg.atol;
    const double disc = s->cd[i] * s->cd[i] - 4 * s->w2[i];
    if (!(disc > 0)) continue;
    const double lf = -0.5 * (s->cd[i] + sqrt(disc)), ls = s->w2[i] / lf; /* roots of l^2 + cd l + w2 */
    if (-lf * s->delta < PLANT_SPLIT_DECAY) continue;
    s->split[i] = 1;
    s->ls[i] = ls;
    s->lf[i] = lf;
    s->idl[i] = 1.0 / (lf - ls);
    s->ewf[nm + i] = PLANT_FAST_WEIGHT;
  }
  return 0;
}

/* z -> [a; da/dt] (into s->xtmp) -> the state x: x = [a; da/dt] (reduced), x = [Pf a; Pf da/dt]
 * (full). */
static void modal_to_x(plant_sim_t *s) {
  if (!s->modal) return;
  const int nm = s->nm;
  double *av = s->Pf ? s->xtmp : s->x;
  for (int i = 0; i < nm; ++i) {
    const double p = s->z[i], q = s->z[nm + i];
    av[i] = s->split[i] ? p + q : p;
    av[nm + i] = s->split[i] ? s->ls[i] * p + s->lf[i] * q : q;
  }
  if (!s->Pf) return;
  const int nd = s->nq;
  for (int i = 0; i < nd; ++i) {
    const double *row = s->Pf + (size_t)i * nm;
    double a = 0, b = 0;
    for (int k = 0; k < nm; ++k) {
      a += row[k] * av[k];
      b += row[k] * av[nm + k];
    }
    s->x[i] = a;
    s->x[nd + i] = b;
  }
}
static void x_to_modal(plant_sim_t *s) {
  if (!s->modal) return;
  const int nm = s->nm;
  for (int i = 0; i < nm; ++i) {
    double a = s->x[i], b = s->x[nm + i];
    if (s->Pf) {
      const int nd = s->nq;
      const double *row = s->PtM + (size_t)i * nd;
      a = b = 0;
      for (int k = 0; k < nd; ++k) {
        a += row[k] * s->x[k];
        b += row[k] * s->x[nd + k];
      }
    }
    if (s->split[i]) {
      s->z[i] = (s->lf[i] * a - b) * s->idl[i];
      s->z[nm + i] = (b - s->ls[i] * a) * s->idl[i];
    } else {
      s->z[i] = a;
      s->z[nm + i] = b;
    }
  }
}

plant_sim_t *plant_sim_create(const plant_model_t *md, const plant_sim_config_t *cfg_in, char *err, size_t errlen) {
  plant_sim_config_t cfg;
  if (cfg_in) cfg = *cfg_in;
  else plant_sim_config_default(&cfg);
  if (err && errlen) err[0] = '\0';
#define FAIL(...)                                        \
  do {                                                   \
    if (err && errlen) (void)snprintf(err, errlen, __VA_ARGS__); \
    goto fail;                                           \
  } while (0)
  plant_sim_t *s = NULL;
  double *ML = NULL;
  if (!md) FAIL("plant_sim_create: model is NULL");
  if (cfg.kind == PLANT_FULL && !md->full_written)
    FAIL("%s: the full model is not in the file (%s): use the reduced model", md->name, md->full_reason);
  if (cfg.kind == PLANT_FULL && cfg.integrator == PLANT_ZOH && !md->full_zoh)
    FAIL("%s: the full model has no exact zero-order hold (full.zoh; beamgen writes it only when it computed all "
         "frequencies): use the CVODE integrator", md->name);
  if (cfg.integrator == PLANT_CVODE) {
    if (!(cfg.rtol > 0 && cfg.rtol < 1)) FAIL("rtol = %g: expected 0 < rtol < 1", cfg.rtol);
    if (!(cfg.atol > 0 && isfinite(cfg.atol))) FAIL("atol = %g: expected a finite atol > 0", cfg.atol);
    if (cfg.rtol < 1e-15) FAIL("rtol = %g: below 1e-15 CVODE cannot meet it in double precision", cfg.rtol);
    if (cfg.max_steps < 1) FAIL("max_steps = %ld: expected >= 1", cfg.max_steps);
    if (cfg.hmax_div < 1 || cfg.hmax_div > 1000) FAIL("hmax_div = %d: expected 1..1000", cfg.hmax_div);
  }
  s = calloc(1, sizeof *s);
  if (!s) FAIL("out of memory");
  s->cfg = cfg;
  s->md = md;
  s->tstop_j = -1;
  const int r = md->r, m = md->m, p = md->p, nd = md->ndof;
  const int nq = cfg.kind == PLANT_FULL ? nd : r, nx = 2 * nq;
  s->r = r;
  s->nq = nq;
  s->nx = nx;
  s->m = m;
  s->p = p;
  s->delta = md->delta_s;
  s->Abot = alloc0((size_t)nq * nx);
  s->G = alloc0((size_t)nq * m);
  s->F = alloc0((size_t)nq);
  s->Cy = alloc0((size_t)p * nq);
  s->tip = alloc0((size_t)nq);
  s->Me = alloc0((size_t)nq * nq);
  s->Ke = alloc0((size_t)nq * nq);
  s->Pm = alloc0((size_t)r * nq);
  s->Lk = alloc0((size_t)nq * nq);
  s->x = alloc0((size_t)nx);
  s->xtmp = alloc0((size_t)nx);
  s->w = alloc0((size_t)nx);
  s->forcing = alloc0((size_t)nq);
  s->u = alloc0((size_t)m);
  if (!s->Abot || !s->G || !s->F || !s->Cy || !s->tip || !s->Me || !s->Ke || !s->Pm || !s->Lk || !s->x || !s->xtmp ||
      !s->w || !s->forcing || !s->u)
    FAIL("out of memory");
  const int n = md->n;
  if (cfg.kind == PLANT_REDUCED) {
    for (int i = 0; i < r; ++i) {
      for (int k = 0; k < n; ++k) s->Abot[(size_t)i * nx + k] = md->A[(size_t)(r + i) * n + k];
      for (int k = 0; k < m; ++k) s->G[(size_t)i * m + k] = md->B[(size_t)(r + i) * m + k];
      s->F[i] = md->E[r + i];
      s->tip[i] = md->T[(size_t)md->tip_dof * r + i];
      s->Me[(size_t)i * nq + i] = 1.0;
      s->Ke[(size_t)i * nq + i] = -md->A[(size_t)(r + i) * n + i];
      s->Lk[(size_t)i * nq + i] = sqrt(s->Ke[(size_t)i * nq + i]);
      s->Pm[(size_t)i * nq + i] = 1.0;
    }
    for (int i = 0; i < p; ++i)
      for (int k = 0; k < r; ++k) s->Cy[(size_t)i * nq + k] = md->C[(size_t)i * n + r + k];
    s->Phi = md->Phi;
    s->Gam = md->Gamma;
    s->GamE = md->GammaE;
  } else {
    /* M^-1 K, M^-1 g, M^-1 f by Cholesky of M; M^-1 C = alpha I + beta M^-1 K */
    ML = alloc0((size_t)nd * nd);
    double *col = alloc0((size_t)nd);
    if (!ML || !col) {
      free(col);
      FAIL("out of memory");
    }
    memcpy(ML, md->M, sizeof(double) * (size_t)nd * nd);
    if (sb_cholesky(ML, nd)) {
      free(col);
      FAIL("%s: full.M is not positive definite", md->name);
    }
    for (int c = 0; c < nd + m + 1; ++c) {
      for (int i = 0; i < nd; ++i)
        col[i] = c < nd ? md->K[(size_t)i * nd + c] : c < nd + m ? md->g[(size_t)i * m + (c - nd)] : md->f[i];
      sb_chol_solve(ML, nd, col);
      for (int i = 0; i < nd; ++i) {
        if (c < nd) {
          s->Abot[(size_t)i * nx + c] = -col[i];
          s->Abot[(size_t)i * nx + nd + c] = -md->beta * col[i] - (i == c ? md->alpha : 0.0);
        } else if (c < nd + m) {
          s->G[(size_t)i * m + (c - nd)] = col[i];
        } else {
          s->F[i] = col[i];
        }
      }
    }
    free(col);
    memcpy(s->Cy, md->b, sizeof(double) * (size_t)p * nd);
    s->tip[md->tip_dof] = 1.0;
    memcpy(s->Me, md->M, sizeof(double) * (size_t)nd * nd);
    memcpy(s->Ke, md->K, sizeof(double) * (size_t)nd * nd);
    memcpy(s->Lk, md->K, sizeof(double) * (size_t)nd * nd);
    if (sb_cholesky(s->Lk, nd)) FAIL("%s: full.K is not positive definite", md->name);
    for (int i = 0; i < r; ++i) /* T' M */
      for (int k = 0; k < nd; ++k) {
        double acc = 0;
        for (int l = 0; l < nd; ++l) acc += md->T[(size_t)l * r + i] * md->M[(size_t)l * nd + k];
        s->Pm[(size_t)i * nq + k] = acc;
      }
    s->Phi = md->Phi_full;
    s->Gam = md->Gamma_full;
    s->GamE = md->GammaE_full;
  }
  free(ML);
  ML = NULL;
  if (cfg.integrator == PLANT_CVODE && modal_setup(s)) FAIL("out of memory");
  if (cfg.integrator == PLANT_CVODE && cvode_setup(s)) {
    if (err && errlen) (void)snprintf(err, errlen, "%s", s->err);
    goto fail;
  }
  if (plant_sim_reset(s, NULL, 0)) goto fail;
  return s;
fail:
  free(ML);
  plant_sim_destroy(s);
  return NULL;
#undef FAIL
}

/* ---- stepping ---- */

static void add_cvode_counters(plant_sim_t *s, plant_sim_stats_t *st) {
  long v = 0;
  if (!s->cvode) return;
  if (CVodeGetNumSteps(s->cvode, &v) == CV_SUCCESS) st->steps += v;
  if (CVodeGetNumRhsEvals(s->cvode, &v) == CV_SUCCESS) st->rhs_evals += v;
  if (CVodeGetNumLinSolvSetups(s->cvode, &v) == CV_SUCCESS) st->lin_setups += v;
  if (CVodeGetNumJacEvals(s->cvode, &v) == CVLS_SUCCESS) st->jac_evals += v;
}

int plant_sim_reset(plant_sim_t *s, const double *x0, size_t len) {
  if (x0 && len != (size_t)s->nx) {
    (void)snprintf(s->err, sizeof s->err, "plant_sim_reset: state has %zu entries, expected %d", len, s->nx);
    return -1;
  }
  for (int i = 0; i < s->nx; ++i) {
    const double v = x0 ? x0[i] : 0.0;
    if (!isfinite(v)) {
      (void)snprintf(s->err, sizeof s->err, "plant_sim_reset: state entry %d is not finite", i);
      return -1;
    }
    s->x[i] = v;
  }
  for (int i = 0; i < s->m; ++i) s->u[i] = 0;
  s->r_force = 0;
  for (int i = 0; i < s->nq; ++i) s->forcing[i] = 0;
  for (int i = 0; i < s->nx; ++i) s->w[i] = 0;
  for (int i = 0; i < s->nm; ++i) s->fm[i] = 0;
  x_to_modal(s);
  s->j = 0;
  s->need_reinit = true;
  return 0;
}

void plant_sim_mark_discontinuity(plant_sim_t *s) { s->need_reinit = true; }

void plant_sim_output(const plant_sim_t *s, double *y) {
  const double *v = s->x + s->nq;
  for (int i = 0; i < s->p; ++i) {
    double acc = 0;
    for (int k = 0; k < s->nq; ++k) acc += s->Cy[(size_t)i * s->nq + k] * v[k];
    y[i] = acc;
  }
}

int plant_sim_step(plant_sim_t *s, const double *u, double r, double *y) {
  if (y) plant_sim_output(s, y);
  bool change = s->need_reinit;
  if (!isfinite(r)) {
    (void)snprintf(s->err, sizeof s->err, "plant_sim_step: tip force is not finite");
    return -1;
  }
  for (int i = 0; i < s->m; ++i) {
    const double ui = u ? u[i] : 0.0;
    if (!isfinite(ui)) {
      (void)snprintf(s->err, sizeof s->err, "plant_sim_step: voltage %d is not finite", i);
      return -1;
    }
    if (ui != s->u[i]) change = true;
    s->u[i] = ui;
  }
  if (r != s->r_force) change = true;
  s->r_force = r;
  const int nq = s->nq, nx = s->nx, m = s->m;
  if (s->cfg.integrator == PLANT_ZOH) {
    if (change) {
      for (int i = 0; i < nx; ++i) {
        double acc = s->GamE[i] * r;
        for (int k = 0; k < m; ++k) acc += s->Gam[(size_t)i * m + k] * s->u[k];
        s->w[i] = acc;
      }
      s->need_reinit = false;
    }
    for (int i = 0; i < nx; ++i) {
      const double *ph = s->Phi + (size_t)i * nx;
      double acc = s->w[i];
      for (int k = 0; k < nx; ++k) acc += ph[k] * s->x[k];
      s->xtmp[i] = acc;
    }
    memcpy(s->x, s->xtmp, sizeof(double) * (size_t)nx);
  } else {
    const realtype t0 = (realtype)s->j * s->delta, t1 = (realtype)(s->j + 1) * s->delta;
    if (change) {
      for (int i = 0; i < nq; ++i) {
        double acc = s->F[i] * r;
        for (int k = 0; k < m; ++k) acc += s->G[(size_t)i * m + k] * s->u[k];
        s->forcing[i] = acc;
      }
      for (int i = 0; i < s->nm; ++i) {
        double acc = s->Fm[i] * r;
        for (int k = 0; k < m; ++k) acc += s->Gm[(size_t)i * m + k] * s->u[k];
        s->fm[i] = acc;
      }
      /* yv holds the state at t0: CVode returned it there (at the stop time, or interpolated) */
      add_cvode_counters(s, &s->done_stats); /* CVodeReInit zeroes CVODE's own counters */
      if (ck(s, CVodeReInit(s->cvode, t0, s->yv), "CVodeReInit", FLAG_CV)) return -1;
      s->reinits++;
      s->need_reinit = false;
      s->tstop_j = -1;
    }
    if (s->tstop_j <= s->j) {
      /* CVODE stops only at the next period boundary, where a new command may start; the samples
       * in between come from its interpolant (CV_NORMAL returns y(t1) without stopping there).
       * An input change inside a period re-initialises from that interpolated state. */
      const int64_t N = s->md->N;
      s->tstop_j = (s->j / N + 1) * N;
      if (ck(s, CVodeSetStopTime(s->cvode, (realtype)s->tstop_j * s->delta), "CVodeSetStopTime", FLAG_CV)) return -1;
    }
    realtype tret = t0;
    if (ck(s, CVode(s->cvode, t1, s->yv, &tret, CV_NORMAL), "CVode", FLAG_CV)) return -1;
    modal_to_x(s);
  }
  s->j++;
  s->intervals++;
  return 0;
}

/* ---- queries ---- */

void plant_sim_tip(const plant_sim_t *s, double *w, double *v) {
  double a = 0, b = 0;
  for (int i = 0; i < s->nq; ++i) {
    a += s->tip[i] * s->x[i];
    b += s->tip[i] * s->x[s->nq + i];
  }
  if (w) *w = a;
  if (v) *v = b;
}

double plant_sim_energy(const plant_sim_t *s) {
  const int nq = s->nq;
  const double *q = s->x, *v = s->x + nq;
  double ek = 0, ep = 0;
  for (int i = 0; i < nq; ++i) {
    double mv = 0, kq = 0;
    for (int k = 0; k < nq; ++k) {
      mv += s->Me[(size_t)i * nq + k] * v[k];
      kq += s->Ke[(size_t)i * nq + k] * q[k];
    }
    ek += v[i] * mv;
    ep += q[i] * kq;
  }
  return 0.5 * (ek + ep);
}

void plant_sim_modal(const plant_sim_t *s, double *xm) {
  const int nq = s->nq, r = s->r;
  for (int i = 0; i < r; ++i) {
    double a = 0, b = 0;
    for (int k = 0; k < nq; ++k) {
      a += s->Pm[(size_t)i * nq + k] * s->x[k];
      b += s->Pm[(size_t)i * nq + k] * s->x[nq + k];
    }
    xm[i] = a;
    xm[r + i] = b;
  }
}

int plant_sim_static_state(const plant_sim_t *s, double r, double *x, size_t len) {
  if (len != (size_t)s->nx || !isfinite(r)) return -1;
  const int nq = s->nq;
  /* K q = f r: the physical stiffness (full) or diag(w^2) (reduced), factored at create */
  if (s->cfg.kind == PLANT_FULL) {
    for (int i = 0; i < nq; ++i) x[i] = s->md->f[i] * r;
  } else {
    for (int i = 0; i < nq; ++i) x[i] = s->F[i] * r; /* Eq = T' f: M_r = I */
  }
  sb_chol_solve(s->Lk, nq, x);
  for (int i = 0; i < nq; ++i) x[nq + i] = 0;
  return 0;
}

size_t plant_sim_nstates(const plant_sim_t *s) { return (size_t)s->nx; }
const double *plant_sim_state(const plant_sim_t *s) { return s->x; }
int64_t plant_sim_index(const plant_sim_t *s) { return s->j; }
double plant_sim_time(const plant_sim_t *s) { return (double)s->j * s->delta; }
double plant_sim_delta(const plant_sim_t *s) { return s->delta; }
int plant_sim_m(const plant_sim_t *s) { return s->m; }
int plant_sim_p(const plant_sim_t *s) { return s->p; }
const char *plant_sim_error(const plant_sim_t *s) { return s->err; }

void plant_sim_get_stats(const plant_sim_t *s, plant_sim_stats_t *st) {
  *st = s->done_stats;
  add_cvode_counters((plant_sim_t *)s, st);
  st->reinits = s->reinits;
  st->intervals = s->intervals;
}
