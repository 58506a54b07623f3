#include "plant_model.h"

#include <jansson.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sb_canon.h"
#include "sb_schema.h"
#include "sb_json.h"
#include "plant_model_check.h"

typedef sb_json_ctx_t ctx_t;

/* A rows x cols matrix (or a vector: cols 1) into a new row-major array (*dst, caller frees). */
static int read_array(const ctx_t *c, const json_t *obj, const char *key, const char *label, int rows, int cols,
                      bool vector, double **dst) {
  double *a = malloc(sizeof(double) * (size_t)rows * (size_t)cols + 1);
  if (!a) return sb_json_fail(c, "%s: out of memory", label);
  const int rc = vector ? sb_json_vector(c, obj, key, label, rows, a)
                        : sb_json_matrix(c, obj, key, label, rows, cols, a, (size_t)cols);
  if (rc != 0) {
    free(a);
    return -1;
  }
  *dst = a;
  return 0;
}
#define read_matrix(c, obj, key, label, rows, cols, dst) read_array(c, obj, key, label, rows, cols, false, dst)
#define read_vector(c, obj, key, label, len, dst) read_array(c, obj, key, label, len, 1, true, dst)

/* ---- hash of the reduced model, as beamgen computes it (tools/beamgen/output.cpp) ---- */

int plant_model_hash_abce(const double *A, const double *B, const double *C, const double *E, int n, int m,
                          int p, char hex[65]) {
  sb_canon_t b = {0};
#define X_HASH(name, rows, cols) sb_canon_matrix(&b, #name, name, rows, cols, (size_t)(cols), 1);
  SB_MODEL_MATRICES(X_HASH) /* row-major, as read */
#undef X_HASH
  return sb_canon_sha256(&b, hex);
}

/* ---- the parse ---- */

void plant_model_free(plant_model_t *md) {
  if (!md) return;
  double *arrays[] = {md->A, md->B, md->C, md->E, md->Phi, md->Gamma, md->GammaE, md->T, md->M, md->K,
                      md->g, md->b, md->f, md->Phi_full, md->Gamma_full, md->GammaE_full,
                      md->modes_full, md->omega2_full};
  for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; ++i) free(arrays[i]);
  free(md);
}

static int parse(const ctx_t *c, const json_t *root, const char *expected, plant_model_t *md) {
  if (!json_is_object(root))
    return sb_json_fail(c, "expected a JSON object at the top level, got %s", sb_json_type_name(root));
  const json_t *v = sb_json_field(c, root, "format", "format");
  if (!v) return -1;
  if (!json_is_string(v))
    return sb_json_fail(c, "format: expected \"%s\", got %s", PLANT_MODEL_FORMAT, sb_json_type_name(v));
  if (strcmp(json_string_value(v), PLANT_MODEL_FORMAT) != 0)
    return sb_json_fail(
        c, "format: expected \"%s\", got \"%.80s\"%s", PLANT_MODEL_FORMAT, json_string_value(v),
        strcmp(json_string_value(v), "smartbeam-mrof-gains") == 0 ? " (this is a gain table: give model.json)" : "");
  v = sb_json_field(c, root, "version", "version");
  if (!v) return -1;
  if (!json_is_integer(v))
    return sb_json_fail(c, "version: expected %d, got %s", PLANT_MODEL_VERSION, sb_json_type_name(v));
  if (json_integer_value(v) != PLANT_MODEL_VERSION)
    return sb_json_fail(c, "version: expected %d, got %lld", PLANT_MODEL_VERSION, (long long)json_integer_value(v));
  if (sb_json_sha256(c, root, "model_sha256", "model_sha256", md->model_sha256)) return -1;
  if (expected && !sb_hex_equal(expected, md->model_sha256))
    return sb_json_fail(c, "model_sha256: expected %.80s, got %s (a different model)", expected, md->model_sha256);

  /* dimensions first: they size everything read below */
  const json_t *ss = sb_json_object(c, root, "state_space", "state_space");
  const json_t *full = ss ? sb_json_object(c, root, "full", "full") : NULL;
  const json_t *smp = full ? sb_json_object(c, root, "sampling", "sampling") : NULL;
  const json_t *ctl = smp ? sb_json_object(c, root, "controller", "controller") : NULL;
  if (!ctl) return -1;
  if (sb_json_int(c, ss, "n", "state_space.n", 2, 2 * PLANT_MAX_MODES, &md->n) ||
      sb_json_int(c, ss, "m", "state_space.m", 1, PLANT_MAX_M, &md->m) ||
      sb_json_int(c, ss, "p", "state_space.p", 1, PLANT_MAX_P, &md->p))
    return -1;
  if (md->n % 2) return sb_json_fail(c, "state_space.n = %d: expected an even number (x = [a; da/dt])", md->n);
  md->r = md->n / 2;
  int rm = 0;
  if (sb_json_int(c, root, "retained_modes", "retained_modes", 1, PLANT_MAX_MODES, &rm)) return -1;
  if (rm != md->r) return sb_json_fail(c, "retained_modes = %d, but state_space.n = %d gives %d", rm, md->n, md->r);
  if (sb_json_int(c, full, "ndof", "full.ndof", 1, PLANT_MAX_NDOF, &md->ndof) ||
      sb_json_int(c, full, "tip_dof", "full.tip_dof", 0, PLANT_MAX_NDOF, &md->tip_dof))
    return -1;
  if (md->tip_dof >= md->ndof)
    return sb_json_fail(c, "full.tip_dof = %d: expected 0..%d (full.ndof - 1)", md->tip_dof, md->ndof - 1);
  if (md->r > md->ndof) return sb_json_fail(c, "retained_modes = %d exceeds full.ndof = %d", md->r, md->ndof);
  if (sb_json_number(c, full, "rayleigh_alpha", "full.rayleigh_alpha", &md->alpha) ||
      sb_json_number(c, full, "rayleigh_beta", "full.rayleigh_beta", &md->beta))
    return -1;
  if (md->alpha < 0 || md->beta < 0)
    return sb_json_fail(c, "full.rayleigh_alpha = %g, rayleigh_beta = %g: expected >= 0", md->alpha, md->beta);
  if (sb_json_names(c, ss, "inputs", "state_space.inputs", md->m, md->inputs[0], PLANT_NAME_MAX) ||
      sb_json_names(c, ss, "outputs", "state_space.outputs", md->p, md->outputs[0], PLANT_NAME_MAX))
    return -1;

  const int n = md->n, m = md->m, p = md->p, r = md->r, nd = md->ndof;
  double *D = NULL;
#define X_READ(name, rows, cols) read_matrix(c, ss, #name, "state_space." #name, rows, cols, &md->name) ||
  if (SB_MODEL_MATRICES(X_READ) read_matrix(c, ss, "D", "state_space.D", p, m, &D) ||
      read_matrix(c, root, "mode_shapes", "mode_shapes", nd, r, &md->T))
    goto fail;
#undef X_READ

  /* the hash covers the reduced model: an edited A, B, C or E is refused here */
  char hex[65];
  if (plant_model_hash_abce(md->A, md->B, md->C, md->E, n, m, p, hex) != 0) {
    sb_json_fail(c, "model_sha256: could not compute SHA-256");
    goto fail;
  }
  if (!sb_hex_equal(hex, md->model_sha256)) {
    sb_json_fail(c,
                 "model_sha256: %s does not match the SHA-256 of state_space A, B, C, E (%s): the file was edited or "
                 "corrupted; regenerate it with beamgen",
                 md->model_sha256, hex);
    goto fail;
  }

  /* sampling */
  if (sb_json_number(c, smp, "tau_s", "sampling.tau_s", &md->tau_s) ||
      sb_json_int(c, smp, "N", "sampling.N", 1, PLANT_MAX_N, &md->N) ||
      sb_json_number(c, smp, "delta_s", "sampling.delta_s", &md->delta_s))
    goto fail;
  /* bounded as the gain table's: tau and Delta in whole ns stay above 0 (a tau of 1e-10 s once
     rounded Delta to 0 ns) and the period count and k tau stay far inside int64 */
  if (!(md->tau_s >= PLANT_MIN_TAU_S && md->tau_s <= PLANT_MAX_TAU_S)) {
    sb_json_fail(c, "sampling.tau_s = %g: expected %g to %g s (PLANT_MIN_TAU_S..PLANT_MAX_TAU_S)", md->tau_s,
                 PLANT_MIN_TAU_S, PLANT_MAX_TAU_S);
    goto fail;
  }
  if (fabs(md->delta_s - md->tau_s / md->N) > SB_TIMING_RTOL * md->tau_s) {
    sb_json_fail(c, "sampling.delta_s = %.17g: expected tau_s / N = %.17g", md->delta_s, md->tau_s / md->N);
    goto fail;
  }
  if (!(md->delta_s >= PLANT_MIN_DELTA_S)) {
    sb_json_fail(c, "sampling.delta_s = %g (tau_s %g / N %d): expected >= %g s (PLANT_MIN_DELTA_S)", md->delta_s,
                 md->tau_s, md->N, PLANT_MIN_DELTA_S);
    goto fail;
  }
  const json_t *zoh = sb_json_object(c, ss, "zoh", "state_space.zoh");
  if (!zoh) goto fail;
  double zd;
  if (sb_json_number(c, zoh, "delta_s", "state_space.zoh.delta_s", &zd)) goto fail;
  if (fabs(zd - md->delta_s) > SB_TIMING_RTOL * md->delta_s) {
    sb_json_fail(c, "state_space.zoh.delta_s = %.17g: expected sampling.delta_s = %.17g", zd, md->delta_s);
    goto fail;
  }
  if (read_matrix(c, zoh, "Phi", "state_space.zoh.Phi", n, n, &md->Phi) ||
      read_matrix(c, zoh, "Gamma", "state_space.zoh.Gamma", n, m, &md->Gamma) ||
      read_matrix(c, zoh, "GammaE", "state_space.zoh.GammaE", n, 1, &md->GammaE))
    goto fail;

  /* the gain table's limit and identity */
  char chash[65];
  double ctau;
  int cN;
  if (sb_json_sha256(c, ctl, "model_sha256", "controller.model_sha256", chash)) goto fail;
  if (!sb_hex_equal(chash, md->model_sha256)) {
    sb_json_fail(c, "controller.model_sha256 = %s differs from model_sha256 = %s: the gains belong to another model",
                 chash, md->model_sha256);
    goto fail;
  }
  if (sb_json_number(c, ctl, "tau_s", "controller.tau_s", &ctau) ||
      sb_json_int(c, ctl, "N", "controller.N", 1, PLANT_MAX_N, &cN))
    goto fail;
  if (fabs(ctau - md->tau_s) > SB_TIMING_RTOL * md->tau_s || cN != md->N) {
    sb_json_fail(c, "controller: tau_s = %g, N = %d differ from sampling tau_s = %g, N = %d", ctau, cN, md->tau_s,
                 md->N);
    goto fail;
  }
  if (sb_json_int(c, ctl, "latch_periods", "controller.latch_periods", 0, 1, &md->latch_periods)) goto fail;
  v = sb_json_field(c, ctl, "voltage_limit_v", "controller.voltage_limit_v");
  if (!v) goto fail;
  if (json_is_null(v)) {
    md->voltage_limit_v = INFINITY;
  } else if (!json_is_number(v)) {
    sb_json_fail(c, "controller.voltage_limit_v: expected a number of volts or null (no limit), got %s",
                 sb_json_type_name(v));
    goto fail;
  } else {
    md->voltage_limit_v = json_number_value(v);
    if (!(md->voltage_limit_v > 0)) {
      sb_json_fail(c, "controller.voltage_limit_v = %g: expected > 0 (or null for no limit)", md->voltage_limit_v);
      goto fail;
    }
  }

  /* full model */
  if (sb_json_bool(c, full, "written", "full.written", &md->full_written)) goto fail;
  if (md->full_written) {
    if (read_matrix(c, full, "M", "full.M", nd, nd, &md->M) || read_matrix(c, full, "K", "full.K", nd, nd, &md->K) ||
        read_matrix(c, full, "g", "full.g", nd, m, &md->g) || read_matrix(c, full, "b", "full.b", p, nd, &md->b) ||
        read_vector(c, full, "f", "full.f", nd, &md->f))
      goto fail;
    const json_t *fz = json_object_get(full, "zoh");
    if (fz) {
      if (!json_is_object(fz)) {
        sb_json_fail(c, "full.zoh: expected an object, got %s", sb_json_type_name(fz));
        goto fail;
      }
      if (sb_json_number(c, fz, "delta_s", "full.zoh.delta_s", &zd)) goto fail;
      if (fabs(zd - md->delta_s) > SB_TIMING_RTOL * md->delta_s) {
        sb_json_fail(c, "full.zoh.delta_s = %.17g: expected sampling.delta_s = %.17g", zd, md->delta_s);
        goto fail;
      }
      if (read_matrix(c, fz, "Phi", "full.zoh.Phi", 2 * nd, 2 * nd, &md->Phi_full) ||
          read_matrix(c, fz, "Gamma", "full.zoh.Gamma", 2 * nd, m, &md->Gamma_full) ||
          read_matrix(c, fz, "GammaE", "full.zoh.GammaE", 2 * nd, 1, &md->GammaE_full))
        goto fail;
      md->full_zoh = true;
    }
    const json_t *fm = json_object_get(full, "modes");
    if (fm) {
      if (read_matrix(c, full, "modes", "full.modes", nd, nd, &md->modes_full)) goto fail;
      md->full_modes = true;
    }
  } else {
    const json_t *why = json_object_get(full, "reason");
    (void)snprintf(md->full_reason, sizeof md->full_reason, "%s",
                   json_is_string(why) ? json_string_value(why) : "beamgen did not write the full matrices");
  }

  if (plant_model_check(c, md, D)) goto fail;
  free(D);
  return 0;
fail:
  free(D);
  return -1;
}

/* The parsed root (NULL: the message is in c) into a new model. */
static int finish(const ctx_t *c, json_t *root, const char *expected, plant_model_t **out) {
  if (!root) return -1;
  plant_model_t *md = calloc(1, sizeof *md);
  if (!md) {
    json_decref(root);
    return sb_json_fail(c, "out of memory");
  }
  (void)snprintf(md->name, sizeof md->name, "%s", c->name);
  const int rc = parse(c, root, expected, md);
  json_decref(root);
  if (rc != 0) {
    plant_model_free(md);
    return -1;
  }
  *out = md;
  return 0;
}

int plant_model_load_file(const char *path, const char *expected_sha256, plant_model_t **out, char *err,
                          size_t errlen) {
  const ctx_t c = {path ? path : "<null path>", err, errlen};
  if (err && errlen) err[0] = '\0';
  if (!out) return sb_json_fail(&c, "plant_model_load_file: out is NULL");
  *out = NULL;
  if (!path) return sb_json_fail(&c, "plant_model_load_file: path is NULL");
  return finish(&c, sb_json_read_file(&c, PLANT_MODEL_MAX_BYTES, "PLANT_MODEL_MAX_BYTES"), expected_sha256, out);
}

int plant_model_load_buffer(const char *text, size_t len, const char *name, const char *expected_sha256,
                            plant_model_t **out, char *err, size_t errlen) {
  const ctx_t c = {name ? name : "<buffer>", err, errlen};
  if (err && errlen) err[0] = '\0';
  if (!out) return sb_json_fail(&c, "plant_model_load_buffer: out is NULL");
  *out = NULL;
  if (!text) return sb_json_fail(&c, "plant_model_load_buffer: text is NULL");
  return finish(&c, sb_json_parse(&c, text, len), expected_sha256, out);
}
