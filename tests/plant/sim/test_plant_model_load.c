/*
 * test_plant_model_load - every refusal of the model loader, on corrupted copies of a model.json
 * written by beamgen, each with the message it must give (it starts with the file name, names
 * the field and says what was expected). Corruptions of the reduced model that keep the file
 * self-consistent re-compute model_sha256, so that the check behind the hash is reached.
 * usage: test_plant_model_load MODEL_DIR (containing model/ and model_nofull/)
 */
#define _GNU_SOURCE
#include <jansson.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <limits.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmocka.h>

#include "plant_model.h"

static const char *g_dir;
static char *g_text;  /* model/model.json */
static size_t g_len;

static char *slurp(const char *path, size_t *len) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  const long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  char *s = malloc((size_t)n + 1);
  if (s && fread(s, 1, (size_t)n, f) != (size_t)n) {
    free(s);
    s = NULL;
  }
  fclose(f);
  if (s) s[n] = '\0';
  if (len) *len = (size_t)n;
  return s;
}

/* "a.b.3.1": object keys and array indices */
static json_t *at(json_t *root, const char *path, json_t **parent, char *last, size_t lastlen) {
  char buf[256];
  snprintf(buf, sizeof buf, "%s", path);
  json_t *cur = root, *par = NULL;
  char *save = NULL;
  for (char *tok = strtok_r(buf, ".", &save); tok; tok = strtok_r(NULL, ".", &save)) {
    par = cur;
    snprintf(last, lastlen, "%s", tok);
    if (json_is_array(cur)) cur = json_array_get(cur, (size_t)atoi(tok));
    else cur = json_object_get(cur, tok);
    if (!cur) break;
  }
  if (parent) *parent = par;
  return cur;
}

static void put(json_t *root, const char *path, json_t *value) {
  json_t *parent;
  char last[64];
  at(root, path, &parent, last, sizeof last);
  assert_non_null(parent);
  if (json_is_array(parent)) assert_int_equal(json_array_set_new(parent, (size_t)atoi(last), value), 0);
  else assert_int_equal(json_object_set_new(parent, last, value), 0);
}

static void del(json_t *root, const char *path) {
  json_t *parent;
  char last[64];
  at(root, path, &parent, last, sizeof last);
  assert_non_null(parent);
  assert_int_equal(json_object_del(parent, last), 0);
}

static double num(json_t *root, const char *path) {
  char last[64];
  json_t *v = at(root, path, NULL, last, sizeof last);
  assert_non_null(v);
  return json_number_value(v);
}

static void scale(json_t *root, const char *path, double f) { put(root, path, json_real(num(root, path) * f)); }

static void scale_matrix(json_t *root, const char *path, double f) {
  char last[64];
  json_t *a = at(root, path, NULL, last, sizeof last);
  assert_true(json_is_array(a));
  for (size_t i = 0; i < json_array_size(a); ++i) {
    json_t *row = json_array_get(a, i);
    if (json_is_array(row)) {
      for (size_t j = 0; j < json_array_size(row); ++j)
        json_array_set_new(row, j, json_real(json_number_value(json_array_get(row, j)) * f));
    } else {
      json_array_set_new(a, i, json_real(json_number_value(row) * f));
    }
  }
}

static double *matrix(json_t *root, const char *path, int rows, int cols) {
  double *x = calloc((size_t)rows * cols, sizeof(double));
  char last[64];
  json_t *a = at(root, path, NULL, last, sizeof last);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) x[i * cols + j] = json_number_value(json_array_get(json_array_get(a, (size_t)i), (size_t)j));
  return x;
}

/* Column c of the matrix at path times f. */
static void scale_column(json_t *root, const char *path, size_t c, double f) {
  char last[64];
  json_t *a = at(root, path, NULL, last, sizeof last);
  assert_true(json_is_array(a));
  for (size_t i = 0; i < json_array_size(a); ++i) {
    json_t *row = json_array_get(a, i);
    json_array_set_new(row, c, json_real(json_number_value(json_array_get(row, c)) * f));
  }
}
/* Columns j, k of the matrix at path rotated by angle t in their plane: M-orthonormal columns
 * stay M-orthonormal, modes of (K, M) stop being modes. */
static void rotate_columns(json_t *root, const char *path, size_t j, size_t k, double t) {
  char last[64];
  json_t *a = at(root, path, NULL, last, sizeof last);
  assert_true(json_is_array(a));
  for (size_t i = 0; i < json_array_size(a); ++i) {
    json_t *row = json_array_get(a, i);
    const double x = json_number_value(json_array_get(row, j)), y = json_number_value(json_array_get(row, k));
    json_array_set_new(row, j, json_real(cos(t) * x - sin(t) * y));
    json_array_set_new(row, k, json_real(sin(t) * x + cos(t) * y));
  }
}

/* Keeps the file self-consistent after an edit of A, B, C or E: new model_sha256 everywhere. */
static void fix_hash(json_t *root) {
  const int n = (int)num(root, "state_space.n"), m = (int)num(root, "state_space.m"), p = (int)num(root, "state_space.p");
  double *A = matrix(root, "state_space.A", n, n), *B = matrix(root, "state_space.B", n, m),
         *C = matrix(root, "state_space.C", p, n), *E = matrix(root, "state_space.E", n, 1);
  char hex[65];
  assert_int_equal(plant_model_hash_abce(A, B, C, E, n, m, p, hex), 0);
  put(root, "model_sha256", json_string(hex));
  put(root, "controller.model_sha256", json_string(hex));
  free(A);
  free(B);
  free(C);
  free(E);
}

typedef void (*mutate_fn)(json_t *root);

/* Loads the mutated model; expects a refusal whose message contains `expect`. */
static void expect_refusal(mutate_fn mutate, const char *expect) {
  json_error_t jerr;
  json_t *root = json_loadb(g_text, g_len, 0, &jerr);
  assert_non_null(root);
  mutate(root);
  char *text = json_dumps(root, JSON_REAL_PRECISION(17) | JSON_COMPACT);
  json_decref(root);
  assert_non_null(text);
  char err[1024];
  plant_model_t *md = (plant_model_t *)1;
  const int rc = plant_model_load_buffer(text, strlen(text), "model.json", NULL, &md, err, sizeof err);
  free(text);
  printf("  %-60.60s -> %s\n", expect, err);
  assert_int_equal(rc, -1);
  assert_null(md);
  assert_true(strncmp(err, "model.json: ", 12) == 0);
  if (!strstr(err, expect)) fail_msg("message \"%s\" lacks \"%s\"", err, expect);
}

static void expect_raw(const char *text, const char *expect) {
  char err[1024];
  plant_model_t *md = NULL;
  const int rc = plant_model_load_buffer(text, strlen(text), "model.json", NULL, &md, err, sizeof err);
  printf("  %-60.60s -> %s\n", expect, err);
  assert_int_equal(rc, -1);
  assert_null(md);
  if (!strstr(err, expect)) fail_msg("message \"%s\" lacks \"%s\"", err, expect);
}

#define CASE(name, body)                  \
  static void mut_##name(json_t *root) { \
    body;                                 \
  }
CASE(format, put(root, "format", json_string("beam")))
CASE(gains, put(root, "format", json_string("smartbeam-mrof-gains")))
CASE(version, put(root, "version", json_integer(2)))
CASE(version_real, put(root, "version", json_real(1.0)))
CASE(no_hash, del(root, "model_sha256"))
CASE(bad_hash, put(root, "model_sha256", json_string("xyz")))
CASE(odd_n, put(root, "state_space.n", json_integer(7)))
CASE(zero_m, put(root, "state_space.m", json_integer(0)))
CASE(big_p, put(root, "state_space.p", json_integer(99)))
CASE(modes, put(root, "retained_modes", json_integer(4)))
CASE(short_row, json_array_remove(json_array_get(json_object_get(json_object_get(root, "state_space"), "A"), 2), 0))
CASE(string_entry, put(root, "state_space.A.0.0", json_string("x")))
CASE(no_ss, del(root, "state_space"))
CASE(edited_A, scale(root, "state_space.A.3.0", 1.001))
CASE(coupled_A, put(root, "state_space.A.0.1", json_real(0.5)); fix_hash(root))
CASE(damping_A, scale(root, "state_space.A.3.3", 1.5); fix_hash(root))
CASE(unstable_A, put(root, "state_space.A.3.0", json_real(1.0)); fix_hash(root))
CASE(B_top, put(root, "state_space.B.0.0", json_real(1e-3)); fix_hash(root))
CASE(E_top, put(root, "state_space.E.1.0", json_real(1.0)); fix_hash(root))
CASE(C_left, put(root, "state_space.C.0.0", json_real(1.0)); fix_hash(root))
CASE(D_nonzero, put(root, "state_space.D.1.1", json_real(1.0)))
CASE(phi_entry, scale(root, "state_space.zoh.Phi.0.0", 1.0001))
CASE(phi_coupled, put(root, "state_space.zoh.Phi.0.1", json_real(1e-3)))
CASE(gamma_entry, scale(root, "state_space.zoh.Gamma.3.0", 1.01))
CASE(gammaE_entry, scale(root, "state_space.zoh.GammaE.4.0", 1.01))
CASE(zoh_delta, scale(root, "state_space.zoh.delta_s", 2.0))
CASE(no_zoh, del(root, "state_space.zoh"))
CASE(delta, put(root, "sampling.delta_s", json_real(2e-4)))
CASE(zero_N, put(root, "sampling.N", json_integer(0)))
CASE(neg_tau, put(root, "sampling.tau_s", json_real(-1e-3)))
/* tau out of 1 us .. 1 s with every other time consistent: 1e-10 once rounded Delta to 0 ns */
static void set_sampling(json_t *root, double tau, int N) {
  put(root, "sampling.tau_s", json_real(tau));
  put(root, "sampling.N", json_integer(N));
  put(root, "sampling.delta_s", json_real(tau / N));
  put(root, "state_space.zoh.delta_s", json_real(tau / N));
  put(root, "controller.tau_s", json_real(tau));
  put(root, "controller.N", json_integer(N));
}
CASE(tiny_tau, set_sampling(root, 1e-10, 10))
CASE(huge_tau, set_sampling(root, 1e6, 10))
CASE(tiny_delta, set_sampling(root, 1e-5, 1000))
CASE(no_controller, del(root, "controller"))
CASE(ctl_hash, put(root, "controller.model_sha256", json_string("0000000000000000000000000000000000000000000000000000000000000000")))
CASE(ctl_N, put(root, "controller.N", json_integer(5)))
CASE(neg_limit, put(root, "controller.voltage_limit_v", json_real(-5)))
CASE(str_limit, put(root, "controller.voltage_limit_v", json_string("big")))
CASE(ctl_latch, put(root, "controller.latch_periods", json_integer(2)))
CASE(no_latch, del(root, "controller.latch_periods"))
CASE(tip_dof, put(root, "full.tip_dof", json_integer(99)))
CASE(neg_alpha, put(root, "full.rayleigh_alpha", json_real(-1)))
CASE(asym_M, scale(root, "full.M.0.1", 1.1))
CASE(neg_K, scale_matrix(root, "full.K", -1.0))
CASE(shapes, scale_matrix(root, "mode_shapes", 1.1))
CASE(shape_K, scale_matrix(root, "full.K", 1.01))
CASE(g_entry, scale(root, "full.g.0.0", 2.0))
CASE(b_entry, scale(root, "full.b.0.8", 2.0))
CASE(f_entry, put(root, "full.f.18", json_real(2.0)))
CASE(full_phi, scale(root, "full.zoh.Phi.0.0", 1.001))
CASE(full_gamma, scale_matrix(root, "full.zoh.Gamma", 1.01))
CASE(full_gammaE, scale_matrix(root, "full.zoh.GammaE", 1.01))
CASE(full_phi_size, json_array_remove(json_object_get(json_object_get(json_object_get(root, "full"), "zoh"), "Phi"), 0))
CASE(written, put(root, "full.written", json_string("yes")))
CASE(no_M, del(root, "full.M"))
CASE(modes_M, scale(root, "full.modes.5.4", 1.01))
CASE(modes_sign, scale_column(root, "full.modes", 0, -1.0))
CASE(modes_size, json_array_remove(json_object_get(json_object_get(root, "full"), "modes"), 0))
CASE(modes_K, rotate_columns(root, "full.modes", 10, 11, 0.01))
CASE(ndof, put(root, "full.ndof", json_integer(21)))

static void test_syntax(void **st) {
  (void)st;
  expect_raw("{", "invalid JSON");
  expect_raw("", "invalid JSON");
  expect_raw("[1, 2]", "expected a JSON object at the top level, got an array");
  expect_raw("{\"format\": \"smartbeam-model\", \"format\": \"x\"}", "duplicate");
  expect_raw("{\"format\": \"smartbeam-model\", \"version\": NaN}", "invalid JSON");
  expect_raw("{\"format\": \"smartbeam-model\", \"version\": 1e999}", "invalid JSON");
  /* a truncated file */
  char *half = malloc(g_len / 2 + 1);
  memcpy(half, g_text, g_len / 2);
  half[g_len / 2] = '\0';
  expect_raw(half, "invalid JSON");
  free(half);
  char err[512];
  plant_model_t *md = NULL;
  assert_int_equal(plant_model_load_file("/nonexistent/model.json", NULL, &md, err, sizeof err), -1);
  printf("  missing file -> %s\n", err);
  assert_non_null(strstr(err, "/nonexistent/model.json: "));
}

/* What is not a regular file is refused by kind, unread (a FIFO once blocked the loader for
 * ever, /dev/zero or a directory gave "expected near end of file"); a file above
 * PLANT_MODEL_MAX_BYTES by its size; a symbolic link to the model is followed. */
static void expect_file_refusal(const char *path, const char *expect) {
  char err[1024];
  plant_model_t *md = (plant_model_t *)1;
  assert_int_equal(plant_model_load_file(path, NULL, &md, err, sizeof err), -1);
  printf("  %-60.60s -> %s\n", expect, err);
  assert_null(md);
  assert_true(strncmp(err, path, strlen(path)) == 0);
  if (!strstr(err, expect)) fail_msg("message \"%s\" lacks \"%s\"", err, expect);
}

static void test_file_kinds(void **st) {
  (void)st;
  char dir[] = "/tmp/plant_model_load.XXXXXX", path[1024], model[PATH_MAX];
  assert_non_null(mkdtemp(dir));
  snprintf(path, sizeof path, "%s/fifo.json", dir);
  assert_int_equal(mkfifo(path, 0600), 0);
  expect_file_refusal(path, "not a regular file (a FIFO): refusing to read it");
  unlink(path);
  expect_file_refusal(dir, "not a regular file (a directory)");
  expect_file_refusal("/dev/zero", "not a regular file (a character device)");
  snprintf(path, sizeof path, "%s/huge.json", dir);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fclose(f);
  assert_int_equal(truncate(path, (off_t)PLANT_MODEL_MAX_BYTES + 1), 0); /* sparse: no space used */
  char want[160];
  snprintf(want, sizeof want, "file of %lld bytes exceeds the maximum %u (PLANT_MODEL_MAX_BYTES)",
           (long long)PLANT_MODEL_MAX_BYTES + 1, PLANT_MODEL_MAX_BYTES);
  expect_file_refusal(path, want);
  unlink(path);
  snprintf(path, sizeof path, "%s/model/model.json", g_dir);
  assert_non_null(realpath(path, model)); /* the link's target, wherever the test runs from */
  snprintf(path, sizeof path, "%s/link.json", dir);
  assert_int_equal(symlink(model, path), 0);
  char err[1024];
  plant_model_t *md = NULL;
  assert_int_equal(plant_model_load_file(path, NULL, &md, err, sizeof err), 0);
  plant_model_free(md);
  unlink(path);
  rmdir(dir);
}

static void test_identity(void **st) {
  (void)st;
  expect_refusal(mut_format, "format: expected \"smartbeam-model\", got \"beam\"");
  expect_refusal(mut_gains, "this is a gain table: give model.json");
  expect_refusal(mut_version, "version: expected 1, got 2");
  expect_refusal(mut_version_real, "version: expected 1, got a real");
  expect_refusal(mut_no_hash, "missing field \"model_sha256\"");
  expect_refusal(mut_bad_hash, "model_sha256: expected 64 hex digits, got \"xyz\"");
  char err[512];
  plant_model_t *md = NULL;
  assert_int_equal(plant_model_load_buffer(g_text, g_len, "model.json", "00", &md, err, sizeof err), -1);
  printf("  expected hash -> %s\n", err);
  assert_non_null(strstr(err, "(a different model)"));
}

static void test_dimensions_and_shapes(void **st) {
  (void)st;
  expect_refusal(mut_odd_n, "state_space.n = 7: expected an even number");
  expect_refusal(mut_zero_m, "state_space.m = 0: expected 1..16");
  expect_refusal(mut_big_p, "state_space.p = 99: expected 1..16");
  expect_refusal(mut_modes, "retained_modes = 4, but state_space.n = 6 gives 3");
  expect_refusal(mut_short_row, "state_space.A: expected 6x6 matrix, row 2 has 5 entries");
  expect_refusal(mut_string_entry, "state_space.A: row 0, column 0: expected a number, got a string");
  expect_refusal(mut_no_ss, "missing field \"state_space\"");
  expect_refusal(mut_ndof, "mode_shapes: expected 21x3 matrix, got 20 rows");
  expect_refusal(mut_full_phi_size, "full.zoh.Phi: expected 40x40 matrix, got 39 rows");
}

static void test_reduced_consistency(void **st) {
  (void)st;
  expect_refusal(mut_edited_A, "does not match the SHA-256 of state_space A, B, C, E");
  expect_refusal(mut_coupled_A, "state_space.A: entry (0, 1) = 0.5, expected 0");
  expect_refusal(mut_damping_A, "damping");
  expect_refusal(mut_damping_A, "differs from rayleigh_alpha + rayleigh_beta w^2");
  expect_refusal(mut_unstable_A, "state_space.A: mode 1 has stiffness w^2 = -1, expected > 0");
  expect_refusal(mut_B_top, "state_space.B: entry (0, 0)");
  expect_refusal(mut_E_top, "state_space.E: entry (1, 0)");
  expect_refusal(mut_C_left, "the sensors see modal velocities only");
  expect_refusal(mut_D_nonzero, "state_space.D: entry (1, 1) = 1, expected 0");
  expect_refusal(mut_phi_entry, "state_space.zoh.Phi: entry (0, 0)");
  expect_refusal(mut_phi_coupled, "the modes are uncoupled");
  expect_refusal(mut_gamma_entry, "state_space.zoh.Gamma: column 0 does not satisfy A Gamma = (Phi - I) B");
  expect_refusal(mut_gammaE_entry, "state_space.zoh.GammaE: column 0 does not satisfy A GammaE = (Phi - I) E");
  expect_refusal(mut_zoh_delta, "state_space.zoh.delta_s");
  expect_refusal(mut_no_zoh, "missing field \"state_space.zoh\"");
}

static void test_sampling_and_controller(void **st) {
  (void)st;
  expect_refusal(mut_delta, "sampling.delta_s = 0.00020000000000000001: expected tau_s / N");
  expect_refusal(mut_zero_N, "sampling.N = 0: expected 1..1024");
  expect_refusal(mut_neg_tau, "sampling.tau_s = -0.001: expected 1e-06 to 1 s (PLANT_MIN_TAU_S..PLANT_MAX_TAU_S)");
  expect_refusal(mut_tiny_tau, "sampling.tau_s = 1e-10: expected 1e-06 to 1 s");
  expect_refusal(mut_huge_tau, "sampling.tau_s = 1e+06: expected 1e-06 to 1 s");
  expect_refusal(mut_tiny_delta, "sampling.delta_s = 1e-08 (tau_s 1e-05 / N 1000): expected >= 1e-07 s (PLANT_MIN_DELTA_S)");
  expect_refusal(mut_no_controller, "missing field \"controller\"");
  expect_refusal(mut_ctl_hash, "the gains belong to another model");
  expect_refusal(mut_ctl_N, "controller: tau_s = 0.001, N = 5 differ from sampling");
  expect_refusal(mut_neg_limit, "controller.voltage_limit_v = -5: expected > 0");
  expect_refusal(mut_str_limit, "controller.voltage_limit_v: expected a number of volts or null (no limit), got a string");
  expect_refusal(mut_ctl_latch, "controller.latch_periods = 2: expected 0..1");
  expect_refusal(mut_no_latch, "missing field \"controller.latch_periods\"");
}

static void test_full_consistency(void **st) {
  (void)st;
  expect_refusal(mut_tip_dof, "full.tip_dof = 99: expected 0..19");
  expect_refusal(mut_neg_alpha, "full.rayleigh_alpha = -1");
  expect_refusal(mut_asym_M, "full.M: not symmetric");
  expect_refusal(mut_neg_K, "full.K: not positive definite");
  expect_refusal(mut_shapes, "mode_shapes: T' M T differs from I");
  expect_refusal(mut_shape_K, "the reduced model does not come from full.K");
  expect_refusal(mut_g_entry, "but T' g gives");
  expect_refusal(mut_b_entry, "but b T gives");
  expect_refusal(mut_f_entry, "but T' f gives");
  expect_refusal(mut_full_phi, "full.zoh.Phi");
  expect_refusal(mut_full_gamma, "full.zoh.Gamma: column 0 does not satisfy A Gamma = (Phi - I) B");
  expect_refusal(mut_full_gammaE, "full.zoh.GammaE: column 0 does not satisfy");
  expect_refusal(mut_written, "full.written: expected true or false, got a string");
  expect_refusal(mut_no_M, "missing field \"full.M\"");
  expect_refusal(mut_modes_M, "full.modes: Phi' M Phi differs from I");
  expect_refusal(mut_modes_K, "full.modes: Phi' K Phi is not diagonal");
  expect_refusal(mut_modes_sign, "full.modes: column 0 differs from mode_shapes");
  expect_refusal(mut_modes_size, "full.modes: expected 20x20 matrix, got 19 rows");
}

static void test_good_files(void **st) {
  (void)st;
  char err[1024], path[1024];
  plant_model_t *md = NULL;
  assert_int_equal(plant_model_load_buffer(g_text, g_len, "model.json", NULL, &md, err, sizeof err), 0);
  assert_int_equal(md->r, 3);
  assert_int_equal(md->n, 6);
  assert_int_equal(md->m, 2);
  assert_int_equal(md->p, 2);
  assert_int_equal(md->N, 10);
  assert_int_equal(md->ndof, 20);
  assert_int_equal(md->tip_dof, 18);
  assert_true(md->full_written && md->full_zoh && md->full_modes);
  assert_true(md->voltage_limit_v == 200.0);
  assert_int_equal(md->latch_periods, 0); /* the paper's table: latched at the boundary after its data */
  assert_string_equal(md->inputs[0], "A1");
  assert_string_equal(md->outputs[1], "S2");
  printf("  default model: largest residuals of the checks: structure %.1e, reduced ZOH %.1e, full vs reduced %.1e, "
         "full ZOH %.1e, full modes %.1e (tolerances %.0e, %.0e)\n", md->resid_structure, md->resid_zoh, md->resid_full,
         md->resid_full_zoh, md->resid_full_modes, PLANT_MODEL_RTOL, PLANT_MODEL_ZOH_RTOL);
  /* its own hash, case-insensitively */
  char upper[65];
  for (int i = 0; i < 65; ++i) upper[i] = (char)(md->model_sha256[i] >= 'a' && md->model_sha256[i] <= 'f' ? md->model_sha256[i] - 32 : md->model_sha256[i]);
  plant_model_t *again = NULL;
  assert_int_equal(plant_model_load_buffer(g_text, g_len, "model.json", upper, &again, err, sizeof err), 0);
  plant_model_free(again);
  plant_model_free(md);
  /* a null limit means none */
  json_error_t jerr;
  json_t *root = json_loadb(g_text, g_len, 0, &jerr);
  put(root, "controller.voltage_limit_v", json_null());
  char *text = json_dumps(root, JSON_REAL_PRECISION(17) | JSON_COMPACT);
  json_decref(root);
  assert_int_equal(plant_model_load_buffer(text, strlen(text), "model.json", NULL, &md, err, sizeof err), 0);
  free(text);
  assert_true(isinf(md->voltage_limit_v));
  plant_model_free(md);
  /* without the full matrices: the reduced model only, and why */
  snprintf(path, sizeof path, "%s/model_nofull/model.json", g_dir);
  assert_int_equal(plant_model_load_file(path, NULL, &md, err, sizeof err), 0);
  assert_false(md->full_written);
  assert_false(md->full_zoh);
  assert_null(md->M);
  printf("  model_nofull: full.written false: \"%s\"\n", md->full_reason);
  assert_non_null(strstr(md->full_reason, "full_matrices_max_dof"));
  plant_model_free(md);
}

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: test_plant_model_load MODEL_DIR\n");
    return 2;
  }
  g_dir = argv[1];
  char path[1024];
  snprintf(path, sizeof path, "%s/model/model.json", g_dir);
  g_text = slurp(path, &g_len);
  if (!g_text) {
    fprintf(stderr, "cannot read %s\n", path);
    return 1;
  }
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_syntax),
      cmocka_unit_test(test_file_kinds),
      cmocka_unit_test(test_identity),
      cmocka_unit_test(test_dimensions_and_shapes),
      cmocka_unit_test(test_reduced_consistency),
      cmocka_unit_test(test_sampling_and_controller),
      cmocka_unit_test(test_full_consistency),
      cmocka_unit_test(test_good_files),
  };
  const int rc = cmocka_run_group_tests(tests, NULL, NULL);
  free(g_text);
  return rc;
}
