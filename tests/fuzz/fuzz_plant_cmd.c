/*
 * Harness: the plant's actuator_cmd_t decoder and its checks (beamsim_io_decode_cmd, run by
 * beamsim's I/O thread on every command).
 * Input: byte 0 gives m - 1 (mod PLANT_MAX_M: 1..16 actuators), then the message as received.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_common.h"
#include "beamsim_io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  if (size < 1) return 0;
  const int m = data[0] % PLANT_MAX_M + 1;
  const size_t len = size - 1;
  uint8_t *msg = malloc(len ? len : 1); /* exactly the message: any over-read is caught */
  if (!msg) abort();
  memcpy(msg, data + 1, len);
  beamsim_cmd_t cmd;
  memset(&cmd, 0x5a, sizeof cmd);
  const int rc = beamsim_io_decode_cmd(msg, len, m, &cmd);
  free(msg);
  FUZZ_CHECK(rc == 0 || rc == -1);
  fuzz_verdict = rc == 0;
  if (rc == 0) {
    FUZZ_CHECK(cmd.n == m && cmd.period >= 0 && cmd.answers >= -1 && cmd.source != 0);
    for (int i = 0; i < m; ++i) FUZZ_CHECK(isfinite(cmd.volts[i]));
  }
  return 0;
}
