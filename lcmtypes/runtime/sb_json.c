#include "sb_json.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sb_file.h"

int sb_json_fail(const sb_json_ctx_t *c, const char *fmt, ...) {
  if (!c->err || c->errlen == 0) return -1;
  const int head = snprintf(c->err, c->errlen, "%s: ", c->name);
  if (head < 0 || (size_t)head >= c->errlen) return -1; /* the name alone filled the buffer */
  va_list ap;
  va_start(ap, fmt);
  (void)vsnprintf(c->err + head, c->errlen - (size_t)head, fmt, ap); /* truncation is fine */
  va_end(ap);
  return -1;
}

const char *sb_json_type_name(const json_t *v) {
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

json_t *sb_json_field(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label) {
  json_t *v = json_object_get(obj, key);
  if (!v) sb_json_fail(c, "missing field \"%s\"", label);
  return v;
}

json_t *sb_json_object(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label) {
  json_t *v = sb_json_field(c, obj, key, label);
  if (v && !json_is_object(v)) {
    sb_json_fail(c, "%s: expected an object, got %s", label, sb_json_type_name(v));
    return NULL;
  }
  return v;
}

int sb_json_int(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, int lo, int hi,
                int *out) {
  const json_t *v = sb_json_field(c, obj, key, label);
  if (!v) return -1;
  if (!json_is_integer(v)) return sb_json_fail(c, "%s: expected an integer, got %s", label, sb_json_type_name(v));
  const json_int_t x = json_integer_value(v);
  /* range-checked before narrowing: a wrapped value could pass later checks */
  if (x < lo || x > hi) return sb_json_fail(c, "%s = %lld: expected %d..%d", label, (long long)x, lo, hi);
  *out = (int)x;
  return 0;
}

int sb_json_number_value(const sb_json_ctx_t *c, const json_t *v, const char *what, double *out) {
  if (!json_is_number(v)) return sb_json_fail(c, "%s: expected a number, got %s", what, sb_json_type_name(v));
  const double x = json_number_value(v);
  /* jansson refuses NaN, Infinity and overflowing literals; this guards other producers */
  if (!isfinite(x)) return sb_json_fail(c, "%s: not finite", what);
  *out = x;
  return 0;
}

int sb_json_number(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, double *out) {
  const json_t *v = sb_json_field(c, obj, key, label);
  return v ? sb_json_number_value(c, v, label, out) : -1;
}

int sb_json_bool(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, bool *out) {
  const json_t *v = sb_json_field(c, obj, key, label);
  if (!v) return -1;
  if (!json_is_boolean(v)) return sb_json_fail(c, "%s: expected true or false, got %s", label, sb_json_type_name(v));
  *out = json_is_true(v);
  return 0;
}

int sb_json_matrix(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, int rows,
                   int cols, double *dst, size_t stride) {
  const json_t *v = sb_json_field(c, obj, key, label);
  if (!v) return -1;
  if (!json_is_array(v))
    return sb_json_fail(c, "%s: expected %dx%d matrix, got %s", label, rows, cols, sb_json_type_name(v));
  if (json_array_size(v) != (size_t)rows)
    return sb_json_fail(c, "%s: expected %dx%d matrix, got %zu rows", label, rows, cols, json_array_size(v));
  for (size_t i = 0; i < (size_t)rows; ++i) {
    const json_t *row = json_array_get(v, i);
    if (!json_is_array(row))
      return sb_json_fail(c, "%s: expected %dx%d matrix, row %zu is %s", label, rows, cols, i, sb_json_type_name(row));
    if (json_array_size(row) != (size_t)cols)
      return sb_json_fail(c, "%s: expected %dx%d matrix, row %zu has %zu entries", label, rows, cols, i,
                          json_array_size(row));
    for (size_t j = 0; j < (size_t)cols; ++j) {
      char what[160];
      (void)snprintf(what, sizeof what, "%s: row %zu, column %zu", label, i, j);
      if (sb_json_number_value(c, json_array_get(row, j), what, dst + i * stride + j) != 0) return -1;
    }
  }
  return 0;
}

int sb_json_vector(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, int len,
                   double *dst) {
  const json_t *v = sb_json_field(c, obj, key, label);
  if (!v) return -1;
  if (!json_is_array(v)) return sb_json_fail(c, "%s: expected %d entries, got %s", label, len, sb_json_type_name(v));
  if (json_array_size(v) != (size_t)len)
    return sb_json_fail(c, "%s: expected %d entries, got %zu", label, len, json_array_size(v));
  for (size_t i = 0; i < (size_t)len; ++i) {
    char what[160];
    (void)snprintf(what, sizeof what, "%s: entry %zu", label, i);
    if (sb_json_number_value(c, json_array_get(v, i), what, dst + i) != 0) return -1;
  }
  return 0;
}

int sb_json_names(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, int len,
                  char *dst, size_t name_max) {
  const json_t *v = sb_json_field(c, obj, key, label);
  if (!v) return -1;
  if (!json_is_array(v)) return sb_json_fail(c, "%s: expected %d names, got %s", label, len, sb_json_type_name(v));
  if (json_array_size(v) != (size_t)len)
    return sb_json_fail(c, "%s: expected %d names, got %zu", label, len, json_array_size(v));
  for (size_t i = 0; i < (size_t)len; ++i) {
    const json_t *s = json_array_get(v, i);
    if (!json_is_string(s))
      return sb_json_fail(c, "%s: entry %zu: expected a string, got %s", label, i, sb_json_type_name(s));
    const size_t l = json_string_length(s);
    if (l == 0 || l >= name_max)
      return sb_json_fail(c, "%s: entry %zu: name of %zu characters, expected 1..%zu", label, i, l, name_max - 1);
    memcpy(dst + i * name_max, json_string_value(s), l + 1);
  }
  return 0;
}

static bool is_hex64(const char *s) {
  size_t i = 0;
  for (; s[i]; ++i) {
    const char ch = s[i];
    if (!((ch >= '0' && ch <= '9') || (ch >= 'a' && ch <= 'f') || (ch >= 'A' && ch <= 'F'))) return false;
  }
  return i == 64;
}

int sb_json_sha256(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, char dst[65]) {
  const json_t *v = sb_json_field(c, obj, key, label);
  if (!v) return -1;
  if (!json_is_string(v)) return sb_json_fail(c, "%s: expected 64 hex digits, got %s", label, sb_json_type_name(v));
  if (!is_hex64(json_string_value(v)))
    return sb_json_fail(c, "%s: expected 64 hex digits, got \"%.80s\"", label, json_string_value(v));
  memcpy(dst, json_string_value(v), 65);
  return 0;
}

bool sb_hex_equal(const char *a, const char *b) {
  for (; *a && *b; ++a, ++b) {
    const char x = (char)(*a >= 'A' && *a <= 'F' ? *a - 'A' + 'a' : *a);
    const char y = (char)(*b >= 'A' && *b <= 'F' ? *b - 'A' + 'a' : *b);
    if (x != y) return false;
  }
  return *a == *b;
}

json_t *sb_json_parse(const sb_json_ctx_t *c, const char *text, size_t len) {
  json_error_t jerr;
  json_t *root = json_loadb(text, len, JSON_REJECT_DUPLICATES, &jerr);
  if (!root) {
    if (jerr.line > 0) sb_json_fail(c, "invalid JSON: %s (line %d, column %d)", jerr.text, jerr.line, jerr.column);
    else sb_json_fail(c, "%s", jerr.text);
  }
  return root;
}

json_t *sb_json_read_file(const sb_json_ctx_t *c, size_t max, const char *maxname) {
  char *text, why[256];
  size_t len;
  if (sb_read_regular_file(c->name, max, maxname, &text, &len, why, sizeof why) != 0) {
    sb_json_fail(c, "%s", why);
    return NULL;
  }
  json_t *root = sb_json_parse(c, text, len);
  free(text);
  return root;
}
