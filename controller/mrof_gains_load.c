#include "mrof_gains_load.h"

#include <jansson.h>
#include <math.h>
#include <openssl/evp.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sb_file.h"

typedef struct ctx {
  const char *name; /* file or buffer label, first word of every message */
  char *err;
  size_t errlen;
} ctx_t;

static int fail(const ctx_t *c, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static int fail(const ctx_t *c, const char *fmt, ...) {
  if (!c->err || c->errlen == 0) return -1;
  const int head = snprintf(c->err, c->errlen, "%s: ", c->name);
  if (head < 0 || (size_t)head >= c->errlen) return -1; /* the name alone filled the buffer */
  va_list ap;
  va_start(ap, fmt);
  (void)vsnprintf(c->err + head, c->errlen - (size_t)head, fmt, ap); /* truncation is fine */
  va_end(ap);
  return -1;
}

static const char *type_name(const json_t *v) {
  switch (json_typeof(v)) {
    case JSON_OBJECT: return "an object";
    case JSON_ARRAY: return "an array";
    case JSON_STRING: return "a string";
    case JSON_INTEGER: return "an integer";
    case JSON_REAL: return "a real";
    case JSON_TRUE: return "true";
    case JSON_FALSE: return "false";
    case JSON_NULL: return "null";
  }
  return "an unknown value";
}

/* `label` is the dotted path used in messages ("dims.n"), `key` the member looked up. */
static json_t *field(const ctx_t *c, const json_t *obj, const char *key, const char *label) {
  json_t *v = json_object_get(obj, key);
  if (!v) fail(c, "missing field \"%s\"", label);
  return v;
}

static int read_int(const ctx_t *c, const json_t *obj, const char *key, const char *label, int *out) {
  const json_t *v = field(c, obj, key, label);
  if (!v) return -1;
  if (!json_is_integer(v)) return fail(c, "%s: expected an integer, got %s", label, type_name(v));
  const json_int_t x = json_integer_value(v);
  /* Range-check before narrowing: a wrapped value could pass the dimension checks. */
  if (x < -1000000000 || x > 1000000000) return fail(c, "%s: %lld is out of range", label, (long long)x);
  *out = (int)x;
  return 0;
}

static int number(const ctx_t *c, const json_t *v, const char *what, double *out) {
  if (!json_is_number(v)) return fail(c, "%s: expected a number, got %s", what, type_name(v));
  const double x = json_number_value(v);
  /* jansson refuses NaN, Infinity and overflowing literals; this guards other producers. */
  if (!isfinite(x)) return fail(c, "%s: not finite", what);
  *out = x;
  return 0;
}

static int read_number(const ctx_t *c, const json_t *obj, const char *key, double *out) {
  const json_t *v = field(c, obj, key, key);
  return v ? number(c, v, key, out) : -1;
}

static int read_matrix(const ctx_t *c, const json_t *root, const char *key, int rows, int cols,
                       double *dst, size_t stride) {
  const json_t *v = field(c, root, key, key);
  if (!v) return -1;
  if (!json_is_array(v)) return fail(c, "%s: expected %dx%d matrix, got %s", key, rows, cols, type_name(v));
  if (json_array_size(v) != (size_t)rows)
    return fail(c, "%s: expected %dx%d matrix, got %zu rows", key, rows, cols, json_array_size(v));
  for (size_t i = 0; i < (size_t)rows; ++i) {
    const json_t *row = json_array_get(v, i);
    if (!json_is_array(row))
      return fail(c, "%s: expected %dx%d matrix, row %zu is %s", key, rows, cols, i, type_name(row));
    if (json_array_size(row) != (size_t)cols)
      return fail(c, "%s: expected %dx%d matrix, row %zu has %zu entries", key, rows, cols, i,
                  json_array_size(row));
    for (size_t j = 0; j < (size_t)cols; ++j) {
      char what[96];
      (void)snprintf(what, sizeof what, "%s: row %zu, column %zu", key, i, j);
      if (number(c, json_array_get(row, j), what, dst + i * stride + j) != 0) return -1;
    }
  }
  return 0;
}
#define READ_MATRIX(key, rows, cols) \
  read_matrix(&c, root, #key, (rows), (cols), &t->key[0][0], sizeof t->key[0] / sizeof(double))

static int read_vector(const ctx_t *c, const json_t *root, const char *key, int len, double *dst) {
  const json_t *v = field(c, root, key, key);
  if (!v) return -1;
  if (!json_is_array(v)) return fail(c, "%s: expected %d entries, got %s", key, len, type_name(v));
  if (json_array_size(v) != (size_t)len)
    return fail(c, "%s: expected %d entries, got %zu", key, len, json_array_size(v));
  for (size_t i = 0; i < (size_t)len; ++i) {
    char what[64];
    (void)snprintf(what, sizeof what, "%s: entry %zu", key, i);
    if (number(c, json_array_get(v, i), what, dst + i) != 0) return -1;
  }
  return 0;
}
#define READ_VECTOR(key, len) read_vector(&c, root, #key, (len), t->key)

static int read_names(const ctx_t *c, const json_t *root, const char *key, int len,
                      char (*dst)[MROF_NAME_MAX]) {
  const json_t *v = field(c, root, key, key);
  if (!v) return -1;
  if (!json_is_array(v)) return fail(c, "%s: expected %d names, got %s", key, len, type_name(v));
  if (json_array_size(v) != (size_t)len)
    return fail(c, "%s: expected %d names (dims), got %zu", key, len, json_array_size(v));
  for (size_t i = 0; i < (size_t)len; ++i) {
    const json_t *s = json_array_get(v, i);
    if (!json_is_string(s)) return fail(c, "%s: entry %zu: expected a string, got %s", key, i, type_name(s));
    const size_t l = json_string_length(s);
    if (l >= MROF_NAME_MAX)
      return fail(c, "%s: entry %zu: name of %zu characters, at most %d allowed", key, i, l, MROF_NAME_MAX - 1);
    memcpy(dst[i], json_string_value(s), l + 1);
  }
  return 0;
}

static bool is_hex64(const char *s) {
  size_t i = 0;
  for (; s[i]; ++i) {
    const char ch = s[i];
    if (!((ch >= '0' && ch <= '9') || (ch >= 'a' && ch <= 'f') || (ch >= 'A' && ch <= 'F'))) return false;
  }
  return i == MROF_SHA256_HEX;
}

static bool same_hex(const char *a, const char *b) {
  for (; *a && *b; ++a, ++b) {
    const char x = (char)(*a >= 'A' && *a <= 'F' ? *a - 'A' + 'a' : *a);
    const char y = (char)(*b >= 'A' && *b <= 'F' ? *b - 'A' + 'a' : *b);
    if (x != y) return false;
  }
  return *a == *b;
}

static int read_hash(const ctx_t *c, const json_t *root, const char *key, char *dst) {
  const json_t *v = field(c, root, key, key);
  if (!v) return -1;
  if (!json_is_string(v)) return fail(c, "%s: expected 64 hex digits, got %s", key, type_name(v));
  if (!is_hex64(json_string_value(v)))
    return fail(c, "%s: expected 64 hex digits, got \"%.80s\"", key, json_string_value(v));
  memcpy(dst, json_string_value(v), MROF_SHA256_HEX + 1);
  return 0;
}

static int check_dim(const ctx_t *c, int v, int max, const char *label, const char *maxname) {
  if (v < 1) return fail(c, "%s = %d: must be >= 1", label, v);
  if (v > max) return fail(c, "%s = %d exceeds the maximum %d (%s)", label, v, max, maxname);
  return 0;
}

static int read_bool(const ctx_t *c, const json_t *obj, const char *key, const char *label, bool *out) {
  const json_t *v = field(c, obj, key, label);
  if (!v) return -1;
  if (!json_is_boolean(v)) return fail(c, "%s: expected true or false, got %s", label, type_name(v));
  *out = json_is_true(v);
  return 0;
}

/* A radius: a finite number >= 0, or null (the generator writes a non-finite radius as null:
 * an unstable or undefined loop), stored as INFINITY. */
static int read_radius(const ctx_t *c, const json_t *obj, const char *key, const char *label, double *out) {
  const json_t *v = field(c, obj, key, label);
  if (!v) return -1;
  if (json_is_null(v)) {
    *out = INFINITY;
    return 0;
  }
  if (number(c, v, label, out) != 0) return -1;
  if (*out < 0) return fail(c, "%s: a spectral radius must be >= 0, got %g", label, *out);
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
  if (!json_is_object(v)) return fail(c, "verification: expected an object, got %s", type_name(v));
  ver->present = true;
  if (read_bool(c, v, "verified", "verification.verified", &ver->verified)) return -1;
  if (!ver->verified) return 0;
  if (read_bool(c, v, "passed", "verification.passed", &ver->passed) ||
      read_bool(c, v, "deployable", "verification.deployable", &ver->deployable) ||
      read_radius(c, v, "max_radius", "verification.max_radius", &ver->max_radius) ||
      read_radius(c, v, "worst_radius", "verification.worst_radius", &ver->worst_radius))
    return -1;
  if (!(ver->max_radius > 0 && isfinite(ver->max_radius)))
    return fail(c, "verification.max_radius: expected a finite limit > 0, got %g", ver->max_radius);
  const json_t *w = field(c, v, "worst_case", "verification.worst_case");
  if (!w) return -1;
  if (!json_is_string(w)) return fail(c, "verification.worst_case: expected a string, got %s", type_name(w));
  snprintf(ver->worst_case, sizeof ver->worst_case, "%s", json_string_value(w)); /* truncated to fit */
  const json_t *cases = field(c, v, "cases", "verification.cases");
  if (!cases) return -1;
  if (!json_is_array(cases)) return fail(c, "verification.cases: expected an array, got %s", type_name(cases));
  if (json_array_size(cases) > 10000)
    return fail(c, "verification.cases: %zu entries, at most 10000", json_array_size(cases));
  for (size_t i = 0; i < json_array_size(cases); ++i) {
    const json_t *k = json_array_get(cases, i);
    char label[64];
    (void)snprintf(label, sizeof label, "verification.cases[%zu]", i);
    if (!json_is_object(k)) return fail(c, "%s: expected an object, got %s", label, type_name(k));
    char sub[80];
    (void)snprintf(sub, sizeof sub, "%s.name", label);
    const json_t *name = field(c, k, "name", sub);
    if (!name) return -1;
    if (!json_is_string(name)) return fail(c, "%s: expected a string, got %s", sub, type_name(name));
    double r;
    (void)snprintf(sub, sizeof sub, "%s.radius", label);
    if (read_radius(c, k, "radius", sub, &r)) return -1;
  }
  ver->ncases = (int)json_array_size(cases);
  if ((ver->passed || ver->deployable) && !(ver->worst_radius <= ver->max_radius))
    return fail(c, "verification: %s is true, but worst_radius %g (case \"%s\") exceeds max_radius %g",
                ver->passed ? "passed" : "deployable", ver->worst_radius, ver->worst_case, ver->max_radius);
  return 0;
}

/* The canonical text of the table (mrof_gains_load.h): "%.17g" numbers, as beamgen prints them. */
typedef struct text {
  char *s;
  size_t len, cap;
  bool oom;
} text_t;

static void add(text_t *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void add(text_t *b, const char *fmt, ...) {
  char piece[128];
  va_list ap;
  va_start(ap, fmt);
  const int l = vsnprintf(piece, sizeof piece, fmt, ap);
  va_end(ap);
  if (b->oom || l < 0 || (size_t)l >= sizeof piece) {
    b->oom = true;
    return;
  }
  if (b->len + (size_t)l + 1 > b->cap) {
    size_t cap = b->cap ? b->cap : 65536;
    while (b->len + (size_t)l + 1 > cap) cap *= 2;
    char *ns = realloc(b->s, cap);
    if (!ns) {
      b->oom = true;
      return;
    }
    b->s = ns;
    b->cap = cap;
  }
  memcpy(b->s + b->len, piece, (size_t)l + 1);
  b->len += (size_t)l;
}

static void add_matrix(text_t *b, const char *name, const double *a, int rows, int cols, size_t stride) {
  add(b, "%s:%dx%d:", name, rows, cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) add(b, "%.17g,", a[(size_t)i * stride + (size_t)j]);
  add(b, ";");
}
#define ADD_MATRIX(key, rows, cols) add_matrix(&b, #key, &t->key[0][0], (rows), (cols), sizeof t->key[0] / sizeof(double))
#define ADD_VECTOR(key, len) add_matrix(&b, #key, t->key, (len), 1, 1)

int mrof_gains_hash(const mrof_gains_t *t, char hex[MROF_SHA256_HEX + 1]) {
  text_t b = {0};
  char model[MROF_SHA256_HEX + 1];
  for (int i = 0; i <= MROF_SHA256_HEX; ++i) {
    const char ch = t->model_sha256[i];
    model[i] = (char)(ch >= 'A' && ch <= 'F' ? ch - 'A' + 'a' : ch);
  }
  add(&b, "model_sha256:%.64s;structure:%s;dims:%d,%d,%d,%d;", model,
      t->structure == MROF_STRUCTURE_SISO ? "siso" : "mimo", t->n, t->m, t->p, t->N);
  add(&b, "tau_s:%.17g;delta_s:%.17g;observability_index:%d;n_star:%d;rearm:%d;voltage_limit_v:%.17g;", t->tau_s,
      t->delta_s, t->observability_index, t->n_star, t->rearm ? 1 : 0, t->voltage_limit_v);
  const int n = t->n, m = t->m, Np = t->Np;
  ADD_MATRIX(Phi_tau, n, n);
  ADD_MATRIX(Gamma_tau, n, m);
  ADD_MATRIX(C0, Np, n);
  ADD_MATRIX(D0, Np, m);
  ADD_MATRIX(Ly, n, Np);
  ADD_MATRIX(Lu, n, m);
  ADD_MATRIX(P, m, n);
  ADD_MATRIX(PGamma_inv, m, m);
  ADD_MATRIX(F_y, m, Np);
  ADD_MATRIX(F_u, m, m);
  ADD_MATRIX(F_x, m, n);
  ADD_MATRIX(S_y, m, Np);
  ADD_MATRIX(S_u, m, m);
  ADD_VECTOR(f0, m);
  ADD_VECTOR(f0_first, m);
  ADD_VECTOR(zeta0, m);
  ADD_VECTOR(o0, m);
  ADD_VECTOR(delta_zeta, m);
  ADD_VECTOR(delta_o, m);
  int rc = -1;
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (!b.oom && EVP_Digest(b.s, b.len, md, &len, EVP_sha256(), NULL) == 1 && len == 32) {
    for (unsigned i = 0; i < len; ++i) (void)snprintf(hex + 2 * i, 3, "%02x", md[i]);
    rc = 0;
  }
  free(b.s);
  return rc;
}

/* Fills t from root; t was zeroed by the caller. */
static int parse(const ctx_t c_in, const json_t *root, const char *expected_model_sha256, mrof_gains_t *t) {
  const ctx_t c = c_in;
  if (!json_is_object(root)) return fail(&c, "expected a JSON object at the top level, got %s", type_name(root));

  const json_t *v = field(&c, root, "format", "format");
  if (!v) return -1;
  if (!json_is_string(v)) return fail(&c, "format: expected \"%s\", got %s", MROF_GAINS_FORMAT, type_name(v));
  if (strcmp(json_string_value(v), MROF_GAINS_FORMAT) != 0)
    return fail(&c, "format: expected \"%s\", got \"%.80s\"", MROF_GAINS_FORMAT, json_string_value(v));
  v = field(&c, root, "version", "version");
  if (!v) return -1;
  if (!json_is_integer(v)) return fail(&c, "version: expected %d, got %s", MROF_GAINS_VERSION, type_name(v));
  if (json_integer_value(v) != MROF_GAINS_VERSION)
    return fail(&c, "version: expected %d, got %lld", MROF_GAINS_VERSION, (long long)json_integer_value(v));

  char stored_gains[MROF_SHA256_HEX + 1];
  if (read_hash(&c, root, "model_sha256", t->model_sha256) || read_hash(&c, root, "config_sha256", t->config_sha256) ||
      read_hash(&c, root, "gains_sha256", stored_gains))
    return -1;
  if (expected_model_sha256 && !same_hex(expected_model_sha256, t->model_sha256))
    return fail(&c, "model_sha256: expected %.80s, got %s (the table was made for a different model)",
                expected_model_sha256, t->model_sha256);

  v = field(&c, root, "structure", "structure");
  if (!v) return -1;
  if (json_is_string(v) && strcmp(json_string_value(v), "mimo") == 0)
    t->structure = MROF_STRUCTURE_MIMO;
  else if (json_is_string(v) && strcmp(json_string_value(v), "siso") == 0)
    t->structure = MROF_STRUCTURE_SISO;
  else if (json_is_string(v))
    return fail(&c, "structure: expected \"mimo\" or \"siso\", got \"%.80s\"", json_string_value(v));
  else
    return fail(&c, "structure: expected \"mimo\" or \"siso\", got %s", type_name(v));

  const json_t *dims = field(&c, root, "dims", "dims");
  if (!dims) return -1;
  if (!json_is_object(dims)) return fail(&c, "dims: expected an object, got %s", type_name(dims));
  if (read_int(&c, dims, "n", "dims.n", &t->n) || read_int(&c, dims, "m", "dims.m", &t->m) ||
      read_int(&c, dims, "p", "dims.p", &t->p) || read_int(&c, dims, "N", "dims.N", &t->N) ||
      read_int(&c, dims, "Np", "dims.Np", &t->Np))
    return -1;
  /* The dimensions size every array read below: they must be trusted before anything else. */
  if (check_dim(&c, t->n, MROF_MAX_N, "dims.n", "MROF_MAX_N") || check_dim(&c, t->m, MROF_MAX_M, "dims.m", "MROF_MAX_M") ||
      check_dim(&c, t->p, MROF_MAX_P, "dims.p", "MROF_MAX_P") ||
      check_dim(&c, t->N, MROF_MAX_SAMPLES, "dims.N", "MROF_MAX_SAMPLES"))
    return -1;
  if (t->Np != t->N * t->p)
    return fail(&c, "dims.Np: expected N*p = %d*%d = %d, got %d", t->N, t->p, t->N * t->p, t->Np);
  int N_top = 0;
  if (read_int(&c, root, "N", "N", &N_top)) return -1;
  if (N_top != t->N) return fail(&c, "N: expected dims.N = %d, got %d", t->N, N_top);
  const int n = t->n, m = t->m, Np = t->Np;

  if (read_names(&c, root, "actuators", m, t->actuators) || read_names(&c, root, "sensors", t->p, t->sensors))
    return -1;
  if (read_number(&c, root, "tau_s", &t->tau_s) || read_number(&c, root, "delta_s", &t->delta_s) ||
      read_int(&c, root, "observability_index", "observability_index", &t->observability_index))
    return -1;

  if (READ_MATRIX(Phi_tau, n, n) || READ_MATRIX(Gamma_tau, n, m) || READ_MATRIX(C0, Np, n) ||
      READ_MATRIX(D0, Np, m) || READ_MATRIX(Ly, n, Np) || READ_MATRIX(Lu, n, m) || READ_MATRIX(P, m, n) ||
      READ_MATRIX(PGamma_inv, m, m) || READ_MATRIX(F_y, m, Np) || READ_MATRIX(F_u, m, m) ||
      READ_MATRIX(F_x, m, n) || READ_MATRIX(S_y, m, Np) || READ_MATRIX(S_u, m, m))
    return -1;
  if (READ_VECTOR(f0, m) || READ_VECTOR(f0_first, m) || READ_VECTOR(zeta0, m) || READ_VECTOR(o0, m) ||
      READ_VECTOR(delta_zeta, m) || READ_VECTOR(delta_o, m))
    return -1;

  if (read_int(&c, root, "n_star", "n_star", &t->n_star)) return -1;
  v = field(&c, root, "rearm", "rearm");
  if (!v) return -1;
  if (!json_is_boolean(v)) return fail(&c, "rearm: expected true or false, got %s", type_name(v));
  t->rearm = json_is_true(v);
  v = field(&c, root, "voltage_limit_v", "voltage_limit_v");
  if (!v) return -1;
  if (json_is_null(v))
    t->voltage_limit_v = INFINITY;
  else if (number(&c, v, "voltage_limit_v", &t->voltage_limit_v) != 0)
    return fail(&c, "voltage_limit_v: expected a number of volts or null (no limit), got %s", type_name(v));

  char why[256];
  if (mrof_gains_check(t, why, sizeof why) != 0) return fail(&c, "%s", why);
  if (read_verification(&c, root, &t->verification)) return -1;
  /* Last: every value the hash covers has been read and checked. A table edited after beamgen
     wrote it (an F_y entry of 1e308 passes every check above) no longer matches its own hash. */
  if (mrof_gains_hash(t, t->gains_sha256) != 0) return fail(&c, "gains_sha256: could not compute SHA-256");
  if (!same_hex(stored_gains, t->gains_sha256))
    return fail(&c, "gains_sha256: the file says %s, but its tables hash to %s: the table was edited or corrupted "
                    "after beamgen wrote it; regenerate it", stored_gains, t->gains_sha256);
  return 0;
}

static int finish_load(const ctx_t *c, json_t *root, const json_error_t *jerr,
                       const char *expected_model_sha256, mrof_gains_t *out) {
  if (c->err && c->errlen > 0) c->err[0] = '\0';
  if (!root) {
    if (jerr->line > 0)
      return fail(c, "invalid JSON: %s (line %d, column %d)", jerr->text, jerr->line, jerr->column);
    return fail(c, "%s", jerr->text);
  }
  int rc = -1;
  /* Parse into scratch so that *out changes only when the whole table is good. */
  mrof_gains_t *t = calloc(1, sizeof *t);
  if (!t) {
    fail(c, "out of memory (%zu bytes for the table)", sizeof *t);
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
  if (!path || !out) return fail(&c, "mrof_gains_load_file: %s is NULL", !path ? "path" : "out");
  char *text, why[256];
  size_t len;
  if (sb_read_regular_file(path, MROF_GAINS_MAX_BYTES, "MROF_GAINS_MAX_BYTES", &text, &len, why, sizeof why) != 0)
    return fail(&c, "%s", why);
  const int rc = mrof_gains_load_buffer(text, len, path, expected_model_sha256, out, err, errlen);
  free(text);
  return rc;
}

int mrof_gains_load_buffer(const char *text, size_t len, const char *name,
                           const char *expected_model_sha256, mrof_gains_t *out, char *err,
                           size_t errlen) {
  const ctx_t c = {name ? name : "<buffer>", err, errlen};
  if (!text || !out) return fail(&c, "mrof_gains_load_buffer: %s is NULL", !text ? "text" : "out");
  json_error_t jerr;
  json_t *root = json_loadb(text, len, JSON_REJECT_DUPLICATES, &jerr);
  return finish_load(&c, root, &jerr, expected_model_sha256, out);
}
