/*
 * sb_json - reading the project's JSON files (model.json, gains.json) with jansson: typed,
 * range-checked members whose errors name the file, the field (its dotted path) and the value.
 *
 * Every reader returns 0, or -1 with the message in the context's buffer as "NAME: LABEL: what
 * was wrong" (NAME the file or buffer label, LABEL the dotted path given by the caller). Numbers
 * must be finite. Used once per load, before any loop runs (it allocates nothing itself).
 */
#ifndef SMARTBEAM_SB_JSON_H
#define SMARTBEAM_SB_JSON_H

#include <jansson.h>
#include <stdbool.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct sb_json_ctx {
  const char *name; /* file or buffer label, first word of every message */
  char *err;        /* message buffer (may be NULL) */
  size_t errlen;
} sb_json_ctx_t;

/* Parses len bytes of JSON text (duplicate keys refused): the root, or NULL with "NAME: invalid
 * JSON: what (line L, column C)". The caller json_decref's the root. */
json_t *sb_json_parse(const sb_json_ctx_t *c, const char *text, size_t len);
/* Reads the file c->name whole (a regular file of at most max bytes, sb_file.h; maxname names
 * the limit in the message) and parses it. */
json_t *sb_json_read_file(const sb_json_ctx_t *c, size_t max, const char *maxname);

/* Writes "NAME: " and the formatted message into the context's buffer; returns -1. */
int sb_json_fail(const sb_json_ctx_t *c, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
/* "an object", "an array", "a string", "an integer", "a real", "true", "false", "null". */
const char *sb_json_type_name(const json_t *v);

/* The member `key` of obj, or NULL with "missing field \"LABEL\"". */
json_t *sb_json_field(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label);
/* The same, which must be an object. */
json_t *sb_json_object(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label);
/* An integer member in lo..hi ("LABEL = V: expected LO..HI"). */
int sb_json_int(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, int lo, int hi,
                int *out);
/* A finite number: the value v itself (`what` names it), or the member key. */
int sb_json_number_value(const sb_json_ctx_t *c, const json_t *v, const char *what, double *out);
int sb_json_number(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, double *out);
int sb_json_bool(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, bool *out);
/* A rows x cols array of arrays of finite numbers into dst (row i at dst + i * stride). */
int sb_json_matrix(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, int rows,
                   int cols, double *dst, size_t stride);
/* An array of len finite numbers into dst. */
int sb_json_vector(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, int len,
                   double *dst);
/* An array of len non-empty strings of fewer than name_max bytes, into dst (name_max bytes each). */
int sb_json_names(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, int len,
                  char *dst, size_t name_max);
/* A string of 64 hex digits (a SHA-256) into dst[65]. */
int sb_json_sha256(const sb_json_ctx_t *c, const json_t *obj, const char *key, const char *label, char dst[65]);

/* Two hex strings equal, case-insensitively. */
bool sb_hex_equal(const char *a, const char *b);

#ifdef __cplusplus
}
#endif

#endif
