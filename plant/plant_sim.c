#include "plant_sim.h"

#include <cvode/cvode.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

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
                            .hmax_div = PLANT_DEFAULT_HMAX_DIV};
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

static int cvode_setup(plant_sim_t *s) {
  /* fixed order: context, vector, CVodeCreate, Init, tolerances, matrix, linear solver, Jacobian */
  if (ck(s, SUNContext_Create(NULL, &s->ctx), "SUNContext_Create", FLAG_INT)) return -1;
  s->yv = N_VMake_Serial(s->nx, s->x, s->ctx);
  if (ckp(s, s->yv, "N_VMake_Serial")) return -1;
  s->cvode = CVodeCreate(CV_BDF, s->ctx);
  if (ckp(s, s->cvode, "CVodeCreate")) return -1;
  if (ck(s, CVodeSetErrHandlerFn(s->cvode, on_cvode_error, s), "CVodeSetErrHandlerFn", FLAG_CV)) return -1;
  if (ck(s, CVodeInit(s->cvode, rhs, 0.0, s->yv), "CVodeInit", FLAG_CV)) return -1;
  if (ck(s, CVodeSStolerances(s->cvode, s->cfg.rtol, s->cfg.atol), "CVodeSStolerances", FLAG_CV)) return -1;
  s->J = SUNDenseMatrix(s->nx, s->nx, s->ctx);
  if (ckp(s, s->J, "SUNDenseMatrix")) return -1;
  s->LS = SUNLinSol_Dense(s->yv, s->J, s->ctx);
  if (ckp(s, s->LS, "SUNLinSol_Dense")) return -1;
  if (ck(s, CVodeSetLinearSolver(s->cvode, s->LS, s->J), "CVodeSetLinearSolver", FLAG_LS)) return -1;
  if (ck(s, CVodeSetJacFn(s->cvode, jac), "CVodeSetJacFn", FLAG_LS)) return -1;
  if (ck(s, CVodeSetUserData(s->cvode, s), "CVodeSetUserData", FLAG_CV)) return -1;
  if (ck(s, CVodeSetMaxNumSteps(s->cvode, s->cfg.max_steps), "CVodeSetMaxNumSteps", FLAG_CV)) return -1;
  /* Steps that tile the sub-interval: with a stop time every Delta, an unconstrained step is cut
   * at each stop, every cut changes h and gamma, and every gamma change costs an LU. */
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
                      s->x, s->xtmp, s->w, s->forcing, s->u};
  for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; ++i) free(arrays[i]);
  free(s);
}

static int cholesky(double *L, int n) {
  for (int j = 0; j < n; ++j) {
    double d = L[(size_t)j * n + j];
    for (int k = 0; k < j; ++k) d -= L[(size_t)j * n + k] * L[(size_t)j * n + k];
    if (!(d > 0)) return -1;
    d = sqrt(d);
    L[(size_t)j * n + j] = d;
    for (int i = j + 1; i < n; ++i) {
      double v = L[(size_t)i * n + j];
      for (int k = 0; k < j; ++k) v -= L[(size_t)i * n + k] * L[(size_t)j * n + k];
      L[(size_t)i * n + j] = v / d;
    }
    for (int i = 0; i < j; ++i) L[(size_t)i * n + j] = 0.0;
  }
  return 0;
}

/* Solves L L' v = b in place. */
static void chol_solve(const double *L, int n, double *v) {
  for (int i = 0; i < n; ++i) {
    double t = v[i];
    for (int k = 0; k < i; ++k) t -= L[(size_t)i * n + k] * v[k];
    v[i] = t / L[(size_t)i * n + i];
  }
  for (int i = n - 1; i >= 0; --i) {
    double t = v[i];
    for (int k = i + 1; k < n; ++k) t -= L[(size_t)k * n + i] * v[k];
    v[i] = t / L[(size_t)i * n + i];
  }
}

static double *alloc0(size_t n) { return calloc(n ? n : 1, sizeof(double)); }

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
    if (cholesky(ML, nd)) {
      free(col);
      FAIL("%s: full.M is not positive definite", md->name);
    }
    for (int c = 0; c < nd + m + 1; ++c) {
      for (int i = 0; i < nd; ++i)
        col[i] = c < nd ? md->K[(size_t)i * nd + c] : c < nd + m ? md->g[(size_t)i * m + (c - nd)] : md->f[i];
      chol_solve(ML, nd, col);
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
    if (cholesky(s->Lk, nd)) FAIL("%s: full.K is not positive definite", md->name);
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
      add_cvode_counters(s, &s->done_stats); /* CVodeReInit zeroes CVODE's own counters */
      if (ck(s, CVodeReInit(s->cvode, t0, s->yv), "CVodeReInit", FLAG_CV)) return -1;
      s->reinits++;
      s->need_reinit = false;
    }
    if (ck(s, CVodeSetStopTime(s->cvode, t1), "CVodeSetStopTime", FLAG_CV)) return -1;
    realtype tret = t0;
    if (ck(s, CVode(s->cvode, t1, s->yv, &tret, CV_NORMAL), "CVode", FLAG_CV)) return -1;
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
  chol_solve(s->Lk, nq, x);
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
