#include "mrof_gains_load.h"

#include <jansson.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sb_canon.h"
#include "sb_schema.h"
#include "sb_json.h"

typedef sb_json_ctx_t ctx_t;

#define READ_MATRIX(key, rows, cols) \
  sb_json_matrix(&c, root, #key, #key, (rows), (cols), &t->key[0][0], sizeof t->key[0] / sizeof(double))
#define READ_VECTOR(key, len) sb_json_vector(&c, root, #key, #key, (len), t->key)
/* An integer of the table: range-checked before narrowing to int (|v| <= 10^9), its own range
 * checked after (check_dim, mrof_gains_check), where the message can name the limit. */
static int read_int(const ctx_t *c, const json_t *obj, const char *key, const char *label, int *out) {
  return sb_json_int(c, obj, key, label, -1000000000, 1000000000, out);
}

static int check_dim(const ctx_t *c, int v, int max, const char *label, const char *maxname) {
  if (v < 1) return sb_json_fail(c, "%s = %d: must be >= 1", label, v);
  if (v > max) return sb_json_fail(c, "%s = %d exceeds the maximum %d (%s)", label, v, max, maxname);
  return 0;
}

/* A radius: a finite number >= 0, or null (the generator writes a non-finite radius as null:
 * an unstable or undefined loop), stored as INFINITY. */
static int read_radius(const ctx_t *c, const json_t *obj, const char *key, const char *label, double *out) {
  const json_t *v = sb_json_field(c, obj, key, label);
  if (!v) return -1;
  if (json_is_null(v)) {
    *out = INFINITY;
    return 0;
  }
  if (sb_json_number_value(c, v, label, out) != 0) return -1;
  if (*out < 0) return sb_json_fail(c, "%s: a spectral radius must be >= 0, got %g", label, *out);
  return 0;
}

/* "verification" (optional: tables of older generators have none; the caller decides what that
 * means). When present: an object with the boolean "verified"; when verified, also the booleans
 * "passed" and "deployable", the radii "max_radius" (> 0) and "worst_radius", the string
 * "worst_case" and the array "cases" of objects with a string "name" and a "radius". A table
 * that says passed or deployable while its worst radius exceeds the limit contradicts itself
 * and is refused. Other members (check, command_delay_s, per-case plant, states, ...) are ignored. */
static int read_verification(const ctx_t *c, const json_t *root, mrof_verification_t *ver) {
  *ver = (mrof_verification_t){.max_radius = NAN, .worst_radius = NAN};
  const json_t *v = json_object_get(root, "verification");
  if (!v) return 0;
  if (!json_is_object(v)) return sb_json_fail(c, "verification: expected an object, got %s", sb_json_type_name(v));
  ver->present = true;
  if (sb_json_bool(c, v, "verified", "verification.verified", &ver->verified)) return -1;
  if (!ver->verified) return 0;
  if (sb_json_bool(c, v, "passed", "verification.passed", &ver->passed) ||
      sb_json_bool(c, v, "deployable", "verification.deployable", &ver->deployable) ||
      read_radius(c, v, "max_radius", "verification.max_radius", &ver->max_radius) ||
      read_radius(c, v, "worst_radius", "verification.worst_radius", &ver->worst_radius))
    return -1;
  if (!(ver->max_radius > 0 && isfinite(ver->max_radius)))
    return sb_json_fail(c, "verification.max_radius: expected a finite limit > 0, got %g", ver->max_radius);
  const json_t *w = sb_json_field(c, v, "worst_case", "verification.worst_case");
  if (!w) return -1;
  if (!json_is_string(w))
    return sb_json_fail(c, "verification.worst_case: expected a string, got %s", sb_json_type_name(w));
  snprintf(ver->worst_case, sizeof ver->worst_case, "%s", json_string_value(w)); /* truncated to fit */
  const json_t *cases = sb_json_field(c, v, "cases", "verification.cases");
  if (!cases) return -1;
  if (!json_is_array(cases))
    return sb_json_fail(c, "verification.cases: expected an array, got %s", sb_json_type_name(cases));
  if (json_array_size(cases) > 10000)
    return sb_json_fail(c, "verification.cases: %zu entries, at most 10000", json_array_size(cases));
  for (size_t i = 0; i < json_array_size(cases); ++i) {
    const json_t *k = json_array_get(cases, i);
    char label[64];
    (void)snprintf(label, sizeof label, "verification.cases[%zu]", i);
    if (!json_is_object(k)) return sb_json_fail(c, "%s: expected an object, got %s", label, sb_json_type_name(k));
    char sub[80];
    (void)snprintf(sub, sizeof sub, "%s.name", label);
    const json_t *name = sb_json_field(c, k, "name", sub);
    if (!name) return -1;
    if (!json_is_string(name)) return sb_json_fail(c, "%s: expected a string, got %s", sub, sb_json_type_name(name));
    double r;
    (void)snprintf(sub, sizeof sub, "%s.radius", label);
    if (read_radius(c, k, "radius", sub, &r)) return -1;
  }
  ver->ncases = (int)json_array_size(cases);
  if ((ver->passed || ver->deployable) && !(ver->worst_radius <= ver->max_radius))
    return sb_json_fail(c, "verification: %s is true, but worst_radius %g (case \"%s\") exceeds max_radius %g",
                        ver->passed ? "passed" : "deployable", ver->worst_radius, ver->worst_case, ver->max_radius);
  return 0;
}

/* The canonical text of the table (mrof_gains_load.h): sb_canon, as beamgen prints it. */
#define ADD_MATRIX(key, rows, cols) \
  sb_canon_matrix(&b, #key, &t->key[0][0], (rows), (cols), sizeof t->key[0] / sizeof(double), 1)
#define ADD_VECTOR(key, len) sb_canon_matrix(&b, #key, t->key, (len), 1, 1, 1)

int mrof_gains_hash(const mrof_gains_t *t, char hex[MROF_SHA256_HEX + 1]) {
  sb_canon_t b = {0};
  char model[MROF_SHA256_HEX + 1];
  for (int i = 0; i <= MROF_SHA256_HEX; ++i) {
    const char ch = t->model_sha256[i];
    model[i] = (char)(ch >= 'A' && ch <= 'F' ? ch - 'A' + 'a' : ch);
  }
  sb_canon_add(&b, "model_sha256:%.64s;structure:%s;dims:%d,%d,%d,%d;", model,
               t->structure == MROF_STRUCTURE_SISO ? "siso" : "mimo", t->n, t->m, t->p, t->N);
  sb_canon_add(&b, "tau_s:%.17g;delta_s:%.17g;observability_index:%d;n_star:%d;rearm:%d;voltage_limit_v:%.17g;",
               t->tau_s, t->delta_s, t->observability_index, t->n_star, t->rearm ? 1 : 0, t->voltage_limit_v);
  sb_canon_add(&b, "latch_periods:%d;", t->latch_periods);
  const int n = t->n, m = t->m, Np = t->Np;
#define X_MATRIX(key, rows, cols) ADD_MATRIX(key, rows, cols);
#define X_VECTOR(key, len) ADD_VECTOR(key, len);
  SB_GAINS_MATRICES(X_MATRIX)
  SB_GAINS_VECTORS(X_VECTOR)
#undef X_MATRIX
#undef X_VECTOR
  return sb_canon_sha256(&b, hex);
}

/* Fills t from root; t was zeroed by the caller. */
static int parse(const ctx_t c_in, const json_t *root, const char *expected_model_sha256, mrof_gains_t *t) {
  const ctx_t c = c_in;
  if (!json_is_object(root))
    return sb_json_fail(&c, "expected a JSON object at the top level, got %s", sb_json_type_name(root));

  const json_t *v = sb_json_field(&c, root, "format", "format");
  if (!v) return -1;
  if (!json_is_string(v))
    return sb_json_fail(&c, "format: expected \"%s\", got %s", MROF_GAINS_FORMAT, sb_json_type_name(v));
  if (strcmp(json_string_value(v), MROF_GAINS_FORMAT) != 0)
    return sb_json_fail(&c, "format: expected \"%s\", got \"%.80s\"", MROF_GAINS_FORMAT, json_string_value(v));
  v = sb_json_field(&c, root, "version", "version");
  if (!v) return -1;
  if (!json_is_integer(v))
    return sb_json_fail(&c, "version: expected %d, got %s", MROF_GAINS_VERSION, sb_json_type_name(v));
  if (json_integer_value(v) != MROF_GAINS_VERSION)
    return sb_json_fail(&c, "version: expected %d, got %lld", MROF_GAINS_VERSION, (long long)json_integer_value(v));

  char stored_gains[MROF_SHA256_HEX + 1];
  if (sb_json_sha256(&c, root, "model_sha256", "model_sha256", t->model_sha256) ||
      sb_json_sha256(&c, root, "config_sha256", "config_sha256", t->config_sha256) ||
      sb_json_sha256(&c, root, "gains_sha256", "gains_sha256", stored_gains))
    return -1;
  if (expected_model_sha256 && !sb_hex_equal(expected_model_sha256, t->model_sha256))
    return sb_json_fail(&c, "model_sha256: expected %.80s, got %s (the table was made for a different model)",
                        expected_model_sha256, t->model_sha256);

  v = sb_json_field(&c, root, "structure", "structure");
  if (!v) return -1;
  if (json_is_string(v) && strcmp(json_string_value(v), "mimo") == 0)
    t->structure = MROF_STRUCTURE_MIMO;
  else if (json_is_string(v) && strcmp(json_string_value(v), "siso") == 0)
    t->structure = MROF_STRUCTURE_SISO;
  else if (json_is_string(v))
    return sb_json_fail(&c, "structure: expected \"mimo\" or \"siso\", got \"%.80s\"", json_string_value(v));
  else
    return sb_json_fail(&c, "structure: expected \"mimo\" or \"siso\", got %s", sb_json_type_name(v));

  const json_t *dims = sb_json_object(&c, root, "dims", "dims");
  if (!dims) return -1;
  if (read_int(&c, dims, "n", "dims.n", &t->n) || read_int(&c, dims, "m", "dims.m", &t->m) ||
      read_int(&c, dims, "p", "dims.p", &t->p) || read_int(&c, dims, "N", "dims.N", &t->N) ||
      read_int(&c, dims, "Np", "dims.Np", &t->Np))
    return -1;
  /* The dimensions size every array read below: they must be trusted before anything else. */
  if (check_dim(&c, t->n, MROF_MAX_N, "dims.n", "MROF_MAX_N") ||
      check_dim(&c, t->m, MROF_MAX_M, "dims.m", "MROF_MAX_M") ||
      check_dim(&c, t->p, MROF_MAX_P, "dims.p", "MROF_MAX_P") ||
      check_dim(&c, t->N, MROF_MAX_SAMPLES, "dims.N", "MROF_MAX_SAMPLES"))
    return -1;
  if (t->Np != t->N * t->p)
    return sb_json_fail(&c, "dims.Np: expected N*p = %d*%d = %d, got %d", t->N, t->p, t->N * t->p, t->Np);
  int N_top = 0;
  if (read_int(&c, root, "N", "N", &N_top)) return -1;
  if (N_top != t->N) return sb_json_fail(&c, "N: expected dims.N = %d, got %d", t->N, N_top);
  const int n = t->n, m = t->m, Np = t->Np;

  if (sb_json_names(&c, root, "actuators", "actuators", m, t->actuators[0], MROF_NAME_MAX) ||
      sb_json_names(&c, root, "sensors", "sensors", t->p, t->sensors[0], MROF_NAME_MAX))
    return -1;
  if (sb_json_number(&c, root, "tau_s", "tau_s", &t->tau_s) ||
      sb_json_number(&c, root, "delta_s", "delta_s", &t->delta_s) ||
      read_int(&c, root, "observability_index", "observability_index", &t->observability_index))
    return -1;

#define X_MATRIX(key, rows, cols) || READ_MATRIX(key, rows, cols)
#define X_VECTOR(key, len) || READ_VECTOR(key, len)
  if (0 SB_GAINS_MATRICES(X_MATRIX) SB_GAINS_VECTORS(X_VECTOR)) return -1;
#undef X_MATRIX
#undef X_VECTOR

  if (read_int(&c, root, "n_star", "n_star", &t->n_star)) return -1;
  if (read_int(&c, root, "latch_periods", "latch_periods", &t->latch_periods)) return -1;
  if (sb_json_bool(&c, root, "rearm", "rearm", &t->rearm)) return -1;
  v = sb_json_field(&c, root, "voltage_limit_v", "voltage_limit_v");
  if (!v) return -1;
  if (json_is_null(v))
    t->voltage_limit_v = INFINITY;
  else if (sb_json_number_value(&c, v, "voltage_limit_v", &t->voltage_limit_v) != 0)
    return sb_json_fail(&c, "voltage_limit_v: expected a number of volts or null (no limit), got %s",
                        sb_json_type_name(v));

  char why[256];
  if (mrof_gains_check(t, why, sizeof why) != 0) return sb_json_fail(&c, "%s", why);
  if (read_verification(&c, root, &t->verification)) return -1;
  /* Last: every value the hash covers has been read and checked. A table edited after beamgen
     wrote it (an F_y entry of 1e308 passes every check above) no longer matches its own hash. */
  if (mrof_gains_hash(t, t->gains_sha256) != 0) return sb_json_fail(&c, "gains_sha256: could not compute SHA-256");
  if (!sb_hex_equal(stored_gains, t->gains_sha256))
    return sb_json_fail(&c,
                        "gains_sha256: the file says %s, but its tables hash to %s: the table was edited or corrupted "
                        "after beamgen wrote it; regenerate it",
                        stored_gains, t->gains_sha256);
  return 0;
}

/* The parsed root (NULL: the message is in c) into *out, or nothing changed. */
static int finish_load(const ctx_t *c, json_t *root, const char *expected_model_sha256, mrof_gains_t *out) {
  if (!root) return -1;
  int rc = -1;
  /* Parse into scratch so that *out changes only when the whole table is good. */
  mrof_gains_t *t = calloc(1, sizeof *t);
  if (!t) {
    sb_json_fail(c, "out of memory (%zu bytes for the table)", sizeof *t);
    goto done;
  }
  if (parse(*c, root, expected_model_sha256, t) != 0) goto done;
  memcpy(out, t, sizeof *t);
  rc = 0;
done:
  free(t);
  json_decref(root);
  return rc;
}

int mrof_gains_load_file(const char *path, const char *expected_model_sha256, mrof_gains_t *out,
                         char *err, size_t errlen) {
  const ctx_t c = {path ? path : "<null path>", err, errlen};
  if (err && errlen > 0) err[0] = '\0';
  if (!path || !out) return sb_json_fail(&c, "mrof_gains_load_file: %s is NULL", !path ? "path" : "out");
  return finish_load(&c, sb_json_read_file(&c, MROF_GAINS_MAX_BYTES, "MROF_GAINS_MAX_BYTES"), expected_model_sha256,
                     out);
}

int mrof_gains_load_buffer(const char *text, size_t len, const char *name,
                           const char *expected_model_sha256, mrof_gains_t *out, char *err,
                           size_t errlen) {
  const ctx_t c = {name ? name : "<buffer>", err, errlen};
  if (err && errlen > 0) err[0] = '\0';
  if (!text || !out) return sb_json_fail(&c, "mrof_gains_load_buffer: %s is NULL", !text ? "text" : "out");
  return finish_load(&c, sb_json_parse(&c, text, len), expected_model_sha256, out);
}
