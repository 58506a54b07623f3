/*
 * Harness: the gain-table loader (mrof_gains_load_buffer: the code mrof_gains_load_file runs
 * after reading the file). Input: the gains.json text.
 * An accepted table must pass mrof_gains_check, carry its own gains_sha256 (mrof_gains_hash),
 * load again when its own model hash is expected (in upper case: the comparison ignores case)
 * and be refused when another hash is expected.
 */
#include <ctype.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_common.h"
#include "mrof_gains_load.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  static mrof_gains_t t, again;
  char err[512];
  const int rc = mrof_gains_load_buffer((const char *)data, size, "gains.json", NULL, &t, err, sizeof err);
  FUZZ_CHECK(rc == 0 || rc == -1);
  FUZZ_CHECK(memchr(err, '\0', sizeof err) != NULL);
  if (rc != 0) FUZZ_CHECK(err[0] != '\0'); /* every refusal says why */
  fuzz_verdict = rc == 0;
  if (rc == 0) {
    FUZZ_CHECK(mrof_gains_check(&t, err, sizeof err) == 0);
    char hash[MROF_SHA256_HEX + 1];
    FUZZ_CHECK(mrof_gains_hash(&t, hash) == 0 && strcmp(hash, t.gains_sha256) == 0);
    for (int i = 0; i <= MROF_SHA256_HEX; ++i) hash[i] = (char)toupper((unsigned char)t.model_sha256[i]);
    FUZZ_CHECK(mrof_gains_load_buffer((const char *)data, size, NULL, hash, &again, err, sizeof err) == 0);
    hash[0] = hash[0] == '0' ? '1' : '0';
    FUZZ_CHECK(mrof_gains_load_buffer((const char *)data, size, NULL, hash, &again, err, sizeof err) == -1);
  }
  return 0;
}
