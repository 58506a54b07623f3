/*
 * The gain-table loader: it accepts what beamgen writes and refuses every kind of damage with a
 * message naming the file, the field and expected vs got, leaving the destination untouched.
 * argv[1]: directory of generated tables (fixture controller_tables); argv[2]: scratch directory.
 * Damaged tables are made from the generated paper one (tables/paper), edited with jansson.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <jansson.h>
#include <sys/stat.h>
#include <limits.h>
#include <stdlib.h>
#include <unistd.h>

#include "ctl_test_util.h"
#include "mrof_gains_load.h"

static const char *g_dir, *g_scratch;
static char g_default_path[4096];
static char *base_text;
static size_t base_len;
static json_t *base;
static mrof_gains_t out, sentinel, other;

static int setup(void **state) {
  (void)state;
  /* the paper's design: a fixed shape (n 6, m 2, p 2, N 10) that the messages below name */
  snprintf(g_default_path, sizeof g_default_path, "%s/paper/gains.json", g_dir);
  base_text = read_text_file(g_default_path, &base_len);
  if (!base_text) fail_msg("cannot read %s", g_default_path);
  json_error_t je;
  base = json_loadb(base_text, base_len, 0, &je);
  if (!base) fail_msg("%s: %s", g_default_path, je.text);
  if (mkdir(g_scratch, 0755) != 0 && errno != EEXIST) fail_msg("mkdir %s: %s", g_scratch, strerror(errno));
  return 0;
}

static int teardown(void **state) {
  (void)state;
  json_decref(base);
  free(base_text);
  return 0;
}

/* Refusal of `text`: rc -1, message "gains.json: ...needle...", destination untouched. */
static void expect_reject_text(const char *text, size_t len, const char *needle) {
  memset(&out, 0xa5, sizeof out);
  memcpy(&sentinel, &out, sizeof out);
  char err[512];
  const int rc = mrof_gains_load_buffer(text, len, "gains.json", NULL, &out, err, sizeof err);
  if (rc != -1) fail_msg("accepted a table that should fail with \"%s\"", needle);
  if (strncmp(err, "gains.json: ", 12) != 0) fail_msg("message \"%s\" does not start with the file name", err);
  ASSERT_CONTAINS(err, needle);
  assert_memory_equal(&out, &sentinel, sizeof out);
}

static void expect_reject(json_t *j, const char *needle) {
  char *text = json_dumps(j, JSON_COMPACT | JSON_REAL_PRECISION(17));
  assert_non_null(text);
  expect_reject_text(text, strlen(text), needle);
  free(text);
  json_decref(j);
}

/* A copy of the default table with one member replaced (path "a" or "a.b"; NULL value deletes). */
static json_t *edited(const char *path, json_t *value) {
  json_t *j = json_deep_copy(base);
  assert_non_null(j);
  json_t *obj = j;
  char key[128];
  snprintf(key, sizeof key, "%s", path);
  char *dot = strchr(key, '.');
  if (dot) {
    *dot = '\0';
    obj = json_object_get(j, key);
    assert_non_null(obj);
    memmove(key, dot + 1, strlen(dot + 1) + 1);
  }
  if (value)
    assert_int_equal(json_object_set_new(obj, key, value), 0);
  else
    assert_int_equal(json_object_del(obj, key), 0);
  return j;
}

/* The table with entry [i][j] of matrix `key` replaced by value. */
static json_t *edited_entry(const char *key, size_t i, size_t j, json_t *value) {
  json_t *t = json_deep_copy(base);
  json_t *row = json_array_get(json_object_get(t, key), i);
  assert_non_null(row);
  assert_int_equal(json_array_set_new(row, j, value), 0);
  return t;
}

/* Dumps j with the string "@@TOKEN@@" replaced by a raw token (for what JSON cannot hold). */
static void expect_reject_token(json_t *j, const char *token, const char *needle) {
  char *text = json_dumps(j, JSON_COMPACT | JSON_REAL_PRECISION(17));
  json_decref(j);
  assert_non_null(text);
  char *at = strstr(text, "\"@@TOKEN@@\"");
  assert_non_null(at);
  const size_t head = (size_t)(at - text), tail_at = head + strlen("\"@@TOKEN@@\"");
  const size_t len = head + strlen(token) + strlen(text + tail_at);
  char *buf = malloc(len + 1);
  assert_non_null(buf);
  memcpy(buf, text, head);
  memcpy(buf + head, token, strlen(token));
  strcpy(buf + head + strlen(token), text + tail_at);
  expect_reject_text(buf, len, needle);
  free(buf);
  free(text);
}

/* ---- accepted tables ------------------------------------------------------------------------ */

static void test_loads_generated_tables(void **state) {
  (void)state;
  char err[512], path[4096];
  assert_int_equal(mrof_gains_load_file(g_default_path, NULL, &out, err, sizeof err), 0);
  assert_string_equal(err, "");
  assert_int_equal(out.structure, MROF_STRUCTURE_MIMO);
  assert_int_equal(out.n, 6);
  assert_int_equal(out.m, 2);
  assert_int_equal(out.p, 2);
  assert_int_equal(out.N, 10);
  assert_int_equal(out.Np, 20);
  assert_string_equal(out.actuators[0], "A1");
  assert_string_equal(out.actuators[1], "A2");
  assert_string_equal(out.sensors[0], "S1");
  assert_string_equal(out.sensors[1], "S2");
  assert_int_equal(out.n_star, (int)json_integer_value(json_object_get(base, "n_star")));
  assert_false(out.rearm);
  ASSERT_NEAR(out.voltage_limit_v, json_number_value(json_object_get(base, "voltage_limit_v")), 0.0);
  ASSERT_NEAR(out.tau_s, json_number_value(json_object_get(base, "tau_s")), 0.0);
  /* Values arrive bit for bit (the generator prints round-trip precision). */
  const json_t *fy = json_object_get(base, "F_y");
  for (size_t i = 0; i < 2; ++i)
    for (size_t j = 0; j < 20; ++j)
      ASSERT_NEAR(out.F_y[i][j], json_number_value(json_array_get(json_array_get(fy, i), j)), 0.0);
  const json_t *dz = json_object_get(base, "delta_zeta");
  ASSERT_NEAR(out.delta_zeta[1], json_number_value(json_array_get(dz, 1)), 0.0);
  assert_string_equal(out.model_sha256, json_string_value(json_object_get(base, "model_sha256")));

  /* The buffer and the file give the same table. */
  assert_int_equal(mrof_gains_load_buffer(base_text, base_len, "gains.json", NULL, &other, err, sizeof err), 0);
  assert_memory_equal(&out, &other, sizeof out);

  /* The expected hash (from the model file written alongside), in either case. */
  char hash[MROF_SHA256_HEX + 1];
  memcpy(hash, out.model_sha256, sizeof hash);
  assert_int_equal(mrof_gains_load_file(g_default_path, hash, &other, err, sizeof err), 0);
  for (char *c = hash; *c; ++c)
    if (*c >= 'a' && *c <= 'f') *c = (char)(*c - 'a' + 'A');
  assert_int_equal(mrof_gains_load_file(g_default_path, hash, &other, err, sizeof err), 0);

  snprintf(path, sizeof path, "%s/siso/gains.json", g_dir);
  assert_int_equal(mrof_gains_load_file(path, NULL, &other, err, sizeof err), 0);
  assert_int_equal(other.structure, MROF_STRUCTURE_SISO);
  assert_int_equal(other.m, 1);
  assert_int_equal(other.p, 1);
  assert_int_equal(other.Np, other.N);
  snprintf(path, sizeof path, "%s/nolimit/gains.json", g_dir);
  assert_int_equal(mrof_gains_load_file(path, NULL, &other, err, sizeof err), 0);
  assert_true(isinf(other.voltage_limit_v) && other.voltage_limit_v > 0); /* JSON null */
}

/* ---- refusals -------------------------------------------------------------------------------- */

static void test_rejects_bad_files(void **state) {
  (void)state;
  char path[4096], err[512];
  /* Truncated: the first half of a good file, as after an interrupted copy. */
  snprintf(path, sizeof path, "%s/truncated.json", g_scratch);
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  assert_int_equal(fwrite(base_text, 1, base_len / 2, f), base_len / 2);
  assert_int_equal(fclose(f), 0);
  memset(&out, 0x5a, sizeof out);
  memcpy(&sentinel, &out, sizeof out);
  assert_int_equal(mrof_gains_load_file(path, NULL, &out, err, sizeof err), -1);
  ASSERT_CONTAINS(err, path);
  ASSERT_CONTAINS(err, "invalid JSON");
  assert_memory_equal(&out, &sentinel, sizeof out);
  /* Empty file. */
  f = fopen(path, "wb");
  assert_non_null(f);
  assert_int_equal(fclose(f), 0);
  assert_int_equal(mrof_gains_load_file(path, NULL, &out, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "invalid JSON");
  /* Missing file. */
  snprintf(path, sizeof path, "%s/does-not-exist.json", g_scratch);
  assert_int_equal(mrof_gains_load_file(path, NULL, &out, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "does-not-exist.json");
  ASSERT_CONTAINS(err, "unable to open");
  assert_memory_equal(&out, &sentinel, sizeof out);
  /* Truncated buffers at several lengths, all refused. */
  for (size_t cut = 0; cut < base_len; cut += base_len / 7 + 1) expect_reject_text(base_text, cut, "invalid JSON");
  expect_reject_text("[1, 2]", 6, "expected a JSON object at the top level, got an array");
  expect_reject_text("{\"format\": \"smartbeam-mrof-gains\", \"format\": \"x\"}", 48, "duplicate object key");
}

static void test_rejects_format_and_version(void **state) {
  (void)state;
  expect_reject(edited("format", json_string("smartbeam-model")),
                "format: expected \"smartbeam-mrof-gains\", got \"smartbeam-model\"");
  expect_reject(edited("format", json_integer(1)), "format: expected \"smartbeam-mrof-gains\", got an integer");
  expect_reject(edited("version", json_integer(1)), "version: expected 2, got 1"); /* made before latch_periods */
  expect_reject(edited("version", json_integer(0)), "version: expected 2, got 0");
  expect_reject(edited("version", json_string("2")), "version: expected 2, got a string");
}

/* The timing contract: 0 or 1, and a latch-0 table sends nothing ahead (base is the paper's, latch 0). */
static void test_rejects_bad_latch(void **state) {
  (void)state;
  expect_reject(edited("latch_periods", json_integer(2)), "latch_periods = 2: expected 0");
  expect_reject(edited("latch_periods", json_integer(-1)), "latch_periods = -1: expected 0");
  expect_reject(edited("latch_periods", json_real(1.0)), "latch_periods");
  json_t *j = json_deep_copy(base);
  assert_int_equal(json_array_set_new(json_array_get(json_object_get(j, "F_ahead"), 1), 0, json_real(0.5)), 0);
  expect_reject(j, "F_ahead[1][0] = 0.5: must be 0 with latch_periods = 0");
  j = json_deep_copy(base);
  assert_int_equal(json_array_set_new(json_object_get(j, "f0_second"), 0, json_real(-1.0)), 0);
  expect_reject(j, "f0_second[0] = -1: must be 0 with latch_periods = 0");
}

static void test_rejects_missing_fields(void **state) {
  (void)state;
  static const char *required[] = {
      "format", "version", "model_sha256", "config_sha256", "structure", "dims", "dims.n", "dims.m",
      "dims.p", "dims.N", "dims.Np", "N", "actuators", "sensors", "tau_s", "delta_s",
      "observability_index", "Phi_tau", "Gamma_tau", "C0", "D0", "Ly", "Lu", "P", "PGamma_inv",
      "F_y", "F_u", "F_ahead", "F_x", "S_y", "S_u", "f0", "f0_first", "f0_second", "zeta0", "o0", "delta_zeta",
      "delta_o", "n_star", "latch_periods", "rearm", "voltage_limit_v", "gains_sha256"};
  for (size_t i = 0; i < sizeof required / sizeof required[0]; ++i) {
    char needle[128];
    snprintf(needle, sizeof needle, "missing field \"%s\"", required[i]);
    expect_reject(edited(required[i], NULL), needle);
  }
  /* Exactly the message of the header's example. */
  json_t *j = edited("S_u", NULL);
  char *text = json_dumps(j, JSON_COMPACT | JSON_REAL_PRECISION(17));
  char err[512];
  assert_int_equal(mrof_gains_load_buffer(text, strlen(text), "gains.json", NULL, &out, err, sizeof err), -1);
  assert_string_equal(err, "gains.json: missing field \"S_u\"");
  free(text);
  json_decref(j);
}

static void test_rejects_wrong_dimensions(void **state) {
  (void)state;
  /* A row one entry short: the exact message. */
  json_t *j = json_deep_copy(base);
  assert_int_equal(json_array_remove(json_array_get(json_object_get(j, "F_y"), 1), 19), 0);
  char *text = json_dumps(j, JSON_COMPACT | JSON_REAL_PRECISION(17));
  char err[512];
  assert_int_equal(mrof_gains_load_buffer(text, strlen(text), "gains.json", NULL, &out, err, sizeof err), -1);
  assert_string_equal(err, "gains.json: F_y: expected 2x20 matrix, row 1 has 19 entries");
  free(text);
  json_decref(j);
  /* A row too long, a row too many, a row that is not an array, a matrix that is not an array. */
  j = json_deep_copy(base);
  assert_int_equal(json_array_append_new(json_array_get(json_object_get(j, "Phi_tau"), 0), json_real(0)), 0);
  expect_reject(j, "Phi_tau: expected 6x6 matrix, row 0 has 7 entries");
  j = json_deep_copy(base);
  assert_int_equal(json_array_append(json_object_get(j, "P"), json_array_get(json_object_get(j, "P"), 0)), 0);
  expect_reject(j, "P: expected 2x6 matrix, got 3 rows");
  j = json_deep_copy(base);
  assert_int_equal(json_array_remove(json_array_get(json_object_get(j, "C0"), 3), 0), 0);
  expect_reject(j, "C0: expected 20x6 matrix, row 3 has 5 entries");
  j = json_deep_copy(base);
  assert_int_equal(json_array_set_new(json_object_get(j, "Ly"), 2, json_real(1.0)), 0);
  expect_reject(j, "Ly: expected 6x20 matrix, row 2 is a real");
  expect_reject(edited("S_y", json_real(1.0)), "S_y: expected 2x20 matrix, got a real");
  /* Vectors. */
  j = json_deep_copy(base);
  assert_int_equal(json_array_append_new(json_object_get(j, "f0"), json_real(0)), 0);
  expect_reject(j, "f0: expected 2 entries, got 3");
  expect_reject(edited("delta_o", json_array()), "delta_o: expected 2 entries, got 0");
  /* Declared dims that disagree with the data, or with each other. */
  expect_reject(edited("dims.n", json_integer(5)), "Phi_tau: expected 5x5 matrix, got 6 rows");
  expect_reject(edited("dims.m", json_integer(1)), "actuators: expected 1 names, got 2");
  expect_reject(edited("dims.Np", json_integer(21)), "dims.Np: expected N*p = 10*2 = 20, got 21");
  expect_reject(edited("N", json_integer(9)), "N: expected dims.N = 10, got 9");
  expect_reject(edited("dims.n", json_real(6.0)), "dims.n: expected an integer, got a real");
  expect_reject(edited("dims", json_array()), "dims: expected an object, got an array");
  j = json_deep_copy(base);
  assert_int_equal(json_array_append_new(json_object_get(j, "sensors"), json_string("S3")), 0);
  expect_reject(j, "sensors: expected 2 names, got 3");
  j = json_deep_copy(base);
  assert_int_equal(json_array_set_new(json_object_get(j, "actuators"), 0, json_integer(1)), 0);
  expect_reject(j, "actuators: entry 0: expected a string, got an integer");
  j = json_deep_copy(base);
  assert_int_equal(json_array_set_new(json_object_get(j, "actuators"), 1,
                                      json_string("a-name-that-is-far-too-long-for-the-table")), 0);
  expect_reject(j, "actuators: entry 1: name of 41 characters, expected 1..31");
}

static void test_rejects_dims_above_maxima(void **state) {
  (void)state;
  expect_reject(edited("dims.n", json_integer(MROF_MAX_N + 1)), "dims.n = 21 exceeds the maximum 20 (MROF_MAX_N)");
  expect_reject(edited("dims.m", json_integer(MROF_MAX_M + 1)), "dims.m = 9 exceeds the maximum 8 (MROF_MAX_M)");
  expect_reject(edited("dims.p", json_integer(MROF_MAX_P + 1)), "dims.p = 9 exceeds the maximum 8 (MROF_MAX_P)");
  expect_reject(edited("dims.N", json_integer(MROF_MAX_SAMPLES + 1)),
                "dims.N = 65 exceeds the maximum 64 (MROF_MAX_SAMPLES)");
  expect_reject(edited("dims.n", json_integer(0)), "dims.n = 0: must be >= 1");
  expect_reject(edited("dims.m", json_integer(-2)), "dims.m = -2: must be >= 1");
  expect_reject(edited("dims.N", json_integer(4294967306LL)), "dims.N = 4294967306: expected -1000000000..1000000000"); /* wraps to 10 as int */
  /* A whole table consistently sized above a maximum is refused too, before any matrix is read. */
  json_t *j = edited("dims.N", json_integer(100));
  assert_int_equal(json_object_set_new(json_object_get(j, "dims"), "Np", json_integer(200)), 0);
  assert_int_equal(json_object_set_new(j, "N", json_integer(100)), 0);
  expect_reject(j, "dims.N = 100 exceeds the maximum 64");
}

static void test_rejects_non_numbers(void **state) {
  (void)state;
  /* Literals JSON has no place for: jansson refuses them at parse time. */
  expect_reject_token(edited_entry("F_y", 0, 3, json_string("@@TOKEN@@")), "NaN", "invalid JSON");
  expect_reject_token(edited_entry("F_y", 0, 3, json_string("@@TOKEN@@")), "Infinity", "invalid JSON");
  expect_reject_token(edited_entry("F_u", 1, 1, json_string("@@TOKEN@@")), "-Infinity", "invalid JSON");
  /* A huge exponent overflows a double (it would be inf): refused, naming the token. */
  expect_reject_token(edited_entry("F_y", 0, 3, json_string("@@TOKEN@@")), "1e999", "real number overflow");
  expect_reject_token(edited_entry("Ly", 5, 19, json_string("@@TOKEN@@")), "-1e999", "real number overflow");
  expect_reject_token(edited("tau_s", json_string("@@TOKEN@@")), "1e999", "real number overflow");
  /* Wrong JSON types where numbers belong. */
  expect_reject(edited_entry("F_y", 0, 3, json_string("0.5")), "F_y: row 0, column 3: expected a number, got a string");
  expect_reject(edited_entry("S_u", 1, 0, json_null()), "S_u: row 1, column 0: expected a number, got null");
  expect_reject(edited_entry("PGamma_inv", 0, 1, json_true()), "PGamma_inv: row 0, column 1: expected a number, got true");
  expect_reject(edited("tau_s", json_string("1 ms")), "tau_s: expected a number, got a string");
  json_t *j = json_deep_copy(base);
  assert_int_equal(json_array_set_new(json_object_get(j, "delta_zeta"), 1, json_string("x")), 0);
  expect_reject(j, "delta_zeta: entry 1: expected a number, got a string");
  /* Integer fields given as reals or strings. */
  expect_reject(edited("n_star", json_real(2.5)), "n_star: expected an integer, got a real");
  expect_reject(edited("observability_index", json_string("3")), "observability_index: expected an integer, got a string");
}

static void test_rejects_bad_values(void **state) {
  (void)state;
  expect_reject(edited("n_star", json_integer(0)), "n_star = 0: must be >= 1");
  expect_reject(edited("n_star", json_integer(-4)), "n_star = -4: must be >= 1");
  json_t *j = json_deep_copy(base);
  assert_int_equal(json_array_set_new(json_object_get(j, "delta_zeta"), 1, json_real(-1e-3)), 0);
  expect_reject(j, "delta_zeta[1] = -0.001: must be >= 0");
  j = json_deep_copy(base);
  assert_int_equal(json_array_set_new(json_object_get(j, "delta_o"), 0, json_real(-1e-12)), 0);
  expect_reject(j, "delta_o[0]");
  /* PGamma_inv no longer the inverse of P Gamma_tau (relative change 1e-6 >> 1e-8). */
  j = json_deep_copy(base);
  json_t *row = json_array_get(json_object_get(j, "PGamma_inv"), 0);
  const double x = json_number_value(json_array_get(row, 0));
  assert_int_equal(json_array_set_new(row, 0, json_real(x * (1 + 1e-6))), 0);
  expect_reject(j, "PGamma_inv: P*Gamma_tau*PGamma_inv differs from the identity by");
  /* ... or P edited without regenerating the table. */
  j = json_deep_copy(base);
  row = json_array_get(json_object_get(j, "P"), 1);
  assert_int_equal(json_array_set_new(row, 5, json_real(json_number_value(json_array_get(row, 5)) * 1.01)), 0);
  expect_reject(j, "PGamma_inv: P*Gamma_tau*PGamma_inv differs from the identity by");
  expect_reject(edited("voltage_limit_v", json_real(-200.0)), "voltage_limit_v = -200: must be > 0");
  expect_reject(edited("voltage_limit_v", json_integer(0)), "voltage_limit_v = 0: must be > 0");
  expect_reject(edited("voltage_limit_v", json_string("inf")),
                "voltage_limit_v: expected a number of volts or null (no limit), got a string");
  expect_reject(edited("rearm", json_integer(1)), "rearm: expected true or false, got an integer");
  expect_reject(edited("structure", json_string("both")), "structure: expected \"mimo\" or \"siso\", got \"both\"");
  expect_reject(edited("structure", json_string("siso")), "structure: \"siso\" needs m = p = 1, got m = 2, p = 2");
  expect_reject(edited("observability_index", json_integer(11)), "observability_index = 11: must be in 1..N = 10");
  expect_reject(edited("delta_s", json_real(2e-4)), "delta_s = 0.00020000000000000001: expected tau_s/N");
  expect_reject(edited("tau_s", json_real(0.0)), "tau_s = 0: expected 1e-06 to 1 s (MROF_MIN_TAU_S..MROF_MAX_TAU_S)");
  /* tau out of 1 us .. 1 s with Delta consistent: 1e-10 s once rounded Delta to 0 ns (SIGFPE in
     beamctl), 1e6 s put its first wake-up 23 days away */
  const double taus[] = {1e-10, 1e6};
  const char *msgs[] = {"tau_s = 1e-10: expected 1e-06 to 1 s", "tau_s = 1e+06: expected 1e-06 to 1 s"};
  for (int i = 0; i < 2; ++i) {
    j = edited("tau_s", json_real(taus[i]));
    assert_int_equal(json_object_set_new(j, "delta_s", json_real(taus[i] / 10)), 0);
    expect_reject(j, msgs[i]);
  }
}

/* gains_sha256: the loader recomputes it; a table edited after beamgen is refused even when every
   value passes the other checks (--expect-model pins only the model's A, B, C, E). */
static void test_gains_hash(void **state) {
  (void)state;
  char err[512], hex[MROF_SHA256_HEX + 1];
  const char *stored = json_string_value(json_object_get(base, "gains_sha256"));
  assert_non_null(stored);
  assert_int_equal(mrof_gains_load_file(g_default_path, NULL, &out, err, sizeof err), 0);
  assert_string_equal(out.gains_sha256, stored);
  assert_int_equal(mrof_gains_hash(&out, hex), 0);
  assert_string_equal(hex, stored);
  /* F_y[0][0] = 1e308: finite, the model hash right */
  json_t *j = edited_entry("F_y", 0, 0, json_real(1e308));
  char *text = json_dumps(j, JSON_COMPACT | JSON_REAL_PRECISION(17));
  json_decref(j);
  memset(&other, 0x11, sizeof other);
  memcpy(&sentinel, &other, sizeof other);
  assert_int_equal(mrof_gains_load_buffer(text, strlen(text), "gains.json", out.model_sha256, &other, err, sizeof err), -1);
  free(text);
  char needle[256];
  snprintf(needle, sizeof needle, "gains.json: gains_sha256: the file says %s, but its tables hash to ", stored);
  ASSERT_CONTAINS(err, needle);
  assert_memory_equal(&other, &sentinel, sizeof other);
  /* every field the hash covers counts: a changed n_star, voltage limit or delta bound */
  expect_reject(edited("n_star", json_integer(json_integer_value(json_object_get(base, "n_star")) + 1)), "gains_sha256: the file says");
  expect_reject(edited("voltage_limit_v", json_real(150.0)), "gains_sha256: the file says");
  j = json_deep_copy(base);
  assert_int_equal(json_array_set_new(json_object_get(j, "delta_o"), 0, json_real(1.0)), 0);
  expect_reject(j, "gains_sha256: the file says");
  /* malformed */
  expect_reject(edited("gains_sha256", json_string("abc")), "gains_sha256: expected 64 hex digits, got \"abc\"");
  /* upper case is the same hash */
  char upper[MROF_SHA256_HEX + 1];
  for (int i = 0; i <= MROF_SHA256_HEX; ++i) upper[i] = (char)(stored[i] >= 'a' && stored[i] <= 'f' ? stored[i] - 32 : stored[i]);
  j = edited("gains_sha256", json_string(upper));
  text = json_dumps(j, JSON_COMPACT | JSON_REAL_PRECISION(17));
  json_decref(j);
  assert_int_equal(mrof_gains_load_buffer(text, strlen(text), "gains.json", NULL, &other, err, sizeof err), 0);
  free(text);
}

/* Not a regular file: refused by kind without reading (a FIFO hung beamctl at start; a directory
   or /dev/zero gave "expected near end of file"); above MROF_GAINS_MAX_BYTES by size; a symbolic
   link to a table is followed. */
static void expect_file_reject(const char *path, const char *needle) {
  char err[512];
  memset(&out, 0x77, sizeof out);
  memcpy(&sentinel, &out, sizeof out);
  assert_int_equal(mrof_gains_load_file(path, NULL, &out, err, sizeof err), -1);
  if (strncmp(err, path, strlen(path)) != 0) fail_msg("message \"%s\" does not start with the file name", err);
  ASSERT_CONTAINS(err, needle);
  assert_memory_equal(&out, &sentinel, sizeof out);
}

static void test_rejects_non_regular_files(void **state) {
  (void)state;
  char path[4096], err[512];
  snprintf(path, sizeof path, "%s/fifo.json", g_scratch);
  unlink(path);
  assert_int_equal(mkfifo(path, 0600), 0);
  expect_file_reject(path, "not a regular file (a FIFO): refusing to read it");
  unlink(path);
  expect_file_reject(g_scratch, "not a regular file (a directory)");
  expect_file_reject("/dev/zero", "not a regular file (a character device)");
  snprintf(path, sizeof path, "%s/huge.json", g_scratch);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fclose(f);
  assert_int_equal(truncate(path, (off_t)MROF_GAINS_MAX_BYTES + 1), 0); /* sparse */
  char needle[160];
  snprintf(needle, sizeof needle, "file of %lld bytes exceeds the maximum %u (MROF_GAINS_MAX_BYTES)",
           (long long)MROF_GAINS_MAX_BYTES + 1, MROF_GAINS_MAX_BYTES);
  expect_file_reject(path, needle);
  unlink(path);
  char target[PATH_MAX];
  assert_non_null(realpath(g_default_path, target));
  snprintf(path, sizeof path, "%s/link.json", g_scratch);
  unlink(path);
  assert_int_equal(symlink(target, path), 0);
  assert_int_equal(mrof_gains_load_file(path, NULL, &out, err, sizeof err), 0);
  unlink(path);
}

static void test_rejects_hash(void **state) {
  (void)state;
  char err[512];
  const char *want = "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";
  memset(&out, 0x33, sizeof out);
  memcpy(&sentinel, &out, sizeof out);
  assert_int_equal(mrof_gains_load_file(g_default_path, want, &out, err, sizeof err), -1);
  char needle[256];
  snprintf(needle, sizeof needle, "model_sha256: expected %s, got %s (the table was made for a different model)",
           want, json_string_value(json_object_get(base, "model_sha256")));
  ASSERT_CONTAINS(err, g_default_path);
  ASSERT_CONTAINS(err, needle);
  assert_memory_equal(&out, &sentinel, sizeof out);
  /* A prefix of the right hash is not the right hash. */
  char prefix[17];
  memcpy(prefix, json_string_value(json_object_get(base, "model_sha256")), 16);
  prefix[16] = '\0';
  assert_int_equal(mrof_gains_load_file(g_default_path, prefix, &out, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "model_sha256: expected");
  /* Malformed hashes in the file. */
  expect_reject(edited("model_sha256", json_string("abc")), "model_sha256: expected 64 hex digits, got \"abc\"");
  expect_reject(edited("model_sha256", json_integer(5)), "model_sha256: expected 64 hex digits, got an integer");
  expect_reject(edited("config_sha256",
                       json_string("g123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef")),
                "config_sha256: expected 64 hex digits");
}

/* ---- the "verification" object (read, not judged: beamctl's policy decides) --------------- */

/* The default table with "verification" replaced by v (NULL: removed). */
static json_t *with_verification(json_t *v) {
  json_t *j = json_deep_copy(base);
  assert_non_null(j);
  if (v) assert_int_equal(json_object_set_new(j, "verification", v), 0);
  else json_object_del(j, "verification");
  return j;
}

/* A verification object as beamgen writes it, with the given verdict and worst case. */
static json_t *verification(int passed, const char *worst, json_t *worst_radius) {
  json_t *cases = json_pack("[{s:s, s:s, s:i, s:f, s:f}, {s:s, s:s, s:i, s:f, s:O}]", "name", "design", "plant",
                            "design model (3 modes)", "states", 10, "command_delay_s", 0.0, "radius", 0.708, "name",
                            worst, "plant", "full order (20 DOF)", "states", 44, "command_delay_s", 0.0, "radius",
                            worst_radius);
  assert_non_null(cases);
  json_t *v = json_pack("{s:b, s:b, s:b, s:f, s:o, s:s, s:s, s:[f,f], s:o}", "verified", 1, "passed", passed,
                        "deployable", passed, "max_radius", 0.98, "worst_radius", worst_radius, "worst_case", worst,
                        "check", "spectral radius", "command_delay_s", 0.0, 0.0, "cases", cases);
  assert_non_null(v);
  return v;
}

static mrof_verification_t load_verification(json_t *j) {
  char *text = json_dumps(j, JSON_COMPACT | JSON_REAL_PRECISION(17));
  json_decref(j);
  assert_non_null(text);
  char err[512];
  const int rc = mrof_gains_load_buffer(text, strlen(text), "gains.json", NULL, &out, err, sizeof err);
  free(text);
  if (rc != 0) fail_msg("refused: %s", err);
  return out.verification;
}

static void test_reads_verification(void **state) {
  (void)state;
  /* What beamgen writes today: present and verified, whatever the verdict. */
  const json_t *bv = json_object_get(base, "verification");
  assert_non_null(bv);
  char err[512];
  assert_int_equal(mrof_gains_load_file(g_default_path, NULL, &out, err, sizeof err), 0);
  assert_true(out.verification.present);
  assert_true(out.verification.verified);
  assert_int_equal(out.verification.passed, json_is_true(json_object_get(bv, "passed")));
  assert_int_equal(out.verification.deployable, json_is_true(json_object_get(bv, "deployable")));
  assert_string_equal(out.verification.worst_case, json_string_value(json_object_get(bv, "worst_case")));
  ASSERT_NEAR(out.verification.max_radius, json_number_value(json_object_get(bv, "max_radius")), 0.0);
  ASSERT_NEAR(out.verification.worst_radius, json_number_value(json_object_get(bv, "worst_radius")), 0.0);
  assert_int_equal(out.verification.ncases, (int)json_array_size(json_object_get(bv, "cases")));
  assert_true(out.verification.ncases >= 6); /* design, full, stiffness x2, finer mesh, damping */
  assert_false(out.verification.passed); /* the paper's design fails on the full-order beam */
  /* The shipped configuration's table passes: beamctl runs it without --allow-unverified. */
  char path[4096];
  snprintf(path, sizeof path, "%s/default/gains.json", g_dir);
  assert_int_equal(mrof_gains_load_file(path, NULL, &other, err, sizeof err), 0);
  assert_true(other.verification.present && other.verification.verified);
  assert_true(other.verification.passed && other.verification.deployable);
  assert_true(other.verification.worst_radius <= other.verification.max_radius);

  /* A failed verification loads (beamctl refuses it unless --allow-unverified), with the facts
     the refusal names: the worst case and its radius. */
  mrof_verification_t v = load_verification(with_verification(verification(0, "beta_x0.5", json_real(6.02))));
  assert_true(v.present && v.verified);
  assert_false(v.passed);
  assert_false(v.deployable);
  assert_string_equal(v.worst_case, "beta_x0.5");
  ASSERT_NEAR(v.worst_radius, 6.02, 0.0);
  ASSERT_NEAR(v.max_radius, 0.98, 0.0);
  assert_int_equal(v.ncases, 2);
  /* A passing one. */
  v = load_verification(with_verification(verification(1, "full", json_real(0.95))));
  assert_true(v.present && v.verified && v.passed && v.deployable);
  ASSERT_NEAR(v.worst_radius, 0.95, 0.0);
  /* A radius written as null (beamgen's non-finite): infinite. */
  v = load_verification(with_verification(verification(0, "full", json_null())));
  assert_false(v.passed);
  assert_true(isinf(v.worst_radius));
  /* A table of an older beamgen: no verification object; loads, marked absent. */
  v = load_verification(with_verification(NULL));
  assert_false(v.present);
  assert_false(v.verified || v.passed || v.deployable);
  /* The generator says it did not verify. */
  v = load_verification(with_verification(json_pack("{s:b}", "verified", 0)));
  assert_true(v.present);
  assert_false(v.verified || v.passed || v.deployable);
  /* A worst-case name longer than the buffer is truncated, not refused. */
  v = load_verification(with_verification(
      verification(0, "a-case-name-of-more-than-sixty-four-characters-which-is-longer-than-the-buffer", json_real(2.0))));
  assert_int_equal(strlen(v.worst_case), MROF_CASE_NAME_MAX - 1);
}

static void test_rejects_bad_verification(void **state) {
  (void)state;
  expect_reject(with_verification(json_true()), "verification: expected an object, got true");
  expect_reject(with_verification(json_object()), "missing field \"verification.verified\"");
  expect_reject(with_verification(json_pack("{s:s}", "verified", "yes")),
                "verification.verified: expected true or false, got a string");
  json_t *v = verification(0, "full", json_real(1.19));
  json_object_del(v, "passed");
  expect_reject(with_verification(v), "missing field \"verification.passed\"");
  v = verification(0, "full", json_real(1.19));
  json_object_set_new(v, "deployable", json_integer(0));
  expect_reject(with_verification(v), "verification.deployable: expected true or false, got an integer");
  v = verification(0, "full", json_real(1.19));
  json_object_set_new(v, "max_radius", json_string("0.98"));
  expect_reject(with_verification(v), "verification.max_radius: expected a number, got a string");
  v = verification(0, "full", json_real(1.19));
  json_object_set_new(v, "max_radius", json_real(0.0));
  expect_reject(with_verification(v), "verification.max_radius: expected a finite limit > 0, got 0");
  expect_reject(with_verification(verification(0, "full", json_real(-0.5))),
                "verification.worst_radius: a spectral radius must be >= 0, got -0.5");
  v = verification(0, "full", json_real(1.19));
  json_object_set_new(v, "worst_case", json_null());
  expect_reject(with_verification(v), "verification.worst_case: expected a string, got null");
  v = verification(0, "full", json_real(1.19));
  json_object_set_new(v, "cases", json_object());
  expect_reject(with_verification(v), "verification.cases: expected an array, got an object");
  v = verification(0, "full", json_real(1.19));
  json_object_del(json_array_get(json_object_get(v, "cases"), 1), "name");
  expect_reject(with_verification(v), "missing field \"verification.cases[1].name\"");
  v = verification(0, "full", json_real(1.19));
  json_object_set_new(json_array_get(json_object_get(v, "cases"), 0), "radius", json_string("big"));
  expect_reject(with_verification(v), "verification.cases[0].radius: expected a number, got a string");
  v = verification(0, "full", json_real(1.19));
  json_array_set_new(json_object_get(v, "cases"), 0, json_integer(3));
  expect_reject(with_verification(v), "verification.cases[0]: expected an object, got an integer");
  /* Passed (or deployable) with the worst radius above the limit: a contradiction, refused. */
  expect_reject(with_verification(verification(1, "mesh_x4", json_real(1.58))),
                "verification: passed is true, but worst_radius 1.58 (case \"mesh_x4\") exceeds max_radius 0.98");
  expect_reject(with_verification(verification(1, "mesh_x4", json_null())),
                "verification: passed is true, but worst_radius inf");
  v = verification(0, "full", json_real(1.19));
  json_object_set_new(v, "deployable", json_true());
  expect_reject(with_verification(v), "verification: deployable is true, but worst_radius 1.19");
}

static void test_error_buffer_handling(void **state) {
  (void)state;
  /* A short buffer is truncated and terminated; no buffer at all still refuses. */
  char small[12];
  memset(small, 'x', sizeof small);
  assert_int_equal(mrof_gains_load_buffer("[]", 2, "gains.json", NULL, &out, small, sizeof small), -1);
  assert_int_equal(small[sizeof small - 1], '\0');
  assert_string_equal(small, "gains.json:");
  assert_int_equal(mrof_gains_load_buffer("[]", 2, "gains.json", NULL, &out, NULL, 0), -1);
  char err[256];
  assert_int_equal(mrof_gains_load_buffer("[]", 2, NULL, NULL, &out, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "<buffer>: ");
  assert_int_equal(mrof_gains_load_buffer(NULL, 0, "x", NULL, &out, err, sizeof err), -1);
  assert_int_equal(mrof_gains_load_buffer(base_text, base_len, "x", NULL, NULL, err, sizeof err), -1);
  assert_int_equal(mrof_gains_load_file(NULL, NULL, &out, err, sizeof err), -1);
  assert_int_equal(mrof_gains_load_file(g_default_path, NULL, NULL, err, sizeof err), -1);
}

int main(int argc, char **argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: %s TABLES_DIR SCRATCH_DIR\n", argv[0]);
    return 2;
  }
  g_dir = argv[1];
  g_scratch = argv[2];
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_loads_generated_tables),
      cmocka_unit_test(test_rejects_bad_files),
      cmocka_unit_test(test_rejects_format_and_version),
      cmocka_unit_test(test_rejects_bad_latch),
      cmocka_unit_test(test_rejects_missing_fields),
      cmocka_unit_test(test_rejects_wrong_dimensions),
      cmocka_unit_test(test_rejects_dims_above_maxima),
      cmocka_unit_test(test_rejects_non_numbers),
      cmocka_unit_test(test_rejects_bad_values),
      cmocka_unit_test(test_rejects_hash),
      cmocka_unit_test(test_gains_hash),
      cmocka_unit_test(test_rejects_non_regular_files),
      cmocka_unit_test(test_error_buffer_handling),
      cmocka_unit_test(test_reads_verification),
      cmocka_unit_test(test_rejects_bad_verification),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
