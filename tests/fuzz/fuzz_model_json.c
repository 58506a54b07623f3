/*
 * Harness: the model loader (plant_model_load_buffer: the code plant_model_load_file runs after
 * reading the file). Input: the model.json text.
 * model_sha256 must be the SHA-256 of the reduced A, B, C, E, which a mutated file almost never
 * is; so when the loader refuses an input for that reason only, the harness puts the right hash
 * (plant_model_hash_abce of the input's own matrices) into model_sha256 and
 * controller.model_sha256 and loads the result too: the checks behind the hash get fuzzed.
 * The verdict is that of the input as given.
 */
#include <jansson.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_common.h"
#include "plant_model.h"
#include "sb_json.h"

/* rows x cols numbers of obj[key] into a new array, or NULL if it is not exactly that (the
 * loaders' own reader, sb_json_matrix, without a message). */
static double *matrix(const json_t *obj, const char *key, int rows, int cols) {
  const sb_json_ctx_t quiet = {"fuzz", NULL, 0};
  double *a = malloc(sizeof(double) * (size_t)rows * (size_t)cols + 1);
  if (a && sb_json_matrix(&quiet, obj, key, key, rows, cols, a, (size_t)cols) != 0) {
    free(a);
    a = NULL;
  }
  return a;
}

static int dim(const json_t *obj, const char *key, int lo, int hi) {
  const json_t *v = json_object_get(obj, key);
  if (!json_is_integer(v) || json_integer_value(v) < lo || json_integer_value(v) > hi) return -1;
  return (int)json_integer_value(v);
}

/* The input with its hashes made right, as text (caller frees), or NULL. */
static char *rehash(const uint8_t *data, size_t size) {
  json_error_t jerr;
  json_t *root = json_loadb((const char *)data, size, JSON_REJECT_DUPLICATES, &jerr);
  char *text = NULL;
  double *A = NULL, *B = NULL, *C = NULL, *E = NULL;
  json_t *ss = json_object_get(root, "state_space");
  const int n = dim(ss, "n", 2, 2 * PLANT_MAX_MODES), m = dim(ss, "m", 1, PLANT_MAX_M), p = dim(ss, "p", 1, PLANT_MAX_P);
  if (!json_is_object(root) || n < 0 || m < 0 || p < 0) goto done;
  A = matrix(ss, "A", n, n);
  B = matrix(ss, "B", n, m);
  C = matrix(ss, "C", p, n);
  E = matrix(ss, "E", n, 1);
  char hex[65];
  if (!A || !B || !C || !E || plant_model_hash_abce(A, B, C, E, n, m, p, hex) != 0) goto done;
  json_object_set_new(root, "model_sha256", json_string(hex));
  json_t *ctl = json_object_get(root, "controller");
  if (json_is_object(ctl)) json_object_set_new(ctl, "model_sha256", json_string(hex));
  text = json_dumps(root, JSON_COMPACT | JSON_REAL_PRECISION(17));
done:
  free(A);
  free(B);
  free(C);
  free(E);
  json_decref(root);
  return text;
}

static int load(const char *text, size_t len, char *err, size_t errlen) {
  static plant_model_t untouched;
  plant_model_t *md = &untouched; /* the loader must overwrite it */
  const int rc = plant_model_load_buffer(text, len, "model.json", NULL, &md, err, errlen);
  FUZZ_CHECK(rc == 0 || rc == -1);
  FUZZ_CHECK(memchr(err, '\0', errlen) != NULL);
  if (rc == 0) {
    FUZZ_CHECK(md != NULL && md != &untouched && md->n == 2 * md->r && md->A && md->Phi && md->T);
    FUZZ_CHECK(!md->full_zoh || md->full_written);
  } else {
    FUZZ_CHECK(md == NULL && err[0] != '\0');
  }
  plant_model_free(md);
  return rc;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  char err[1024];
  const int rc = load((const char *)data, size, err, sizeof err);
  fuzz_verdict = rc == 0;
  if (rc != 0 && strstr(err, "does not match the SHA-256")) {
    char *fixed = rehash(data, size);
    if (fixed) (void)load(fixed, strlen(fixed), err, sizeof err);
    free(fixed);
  }
  return 0;
}
