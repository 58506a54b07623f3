/*
 * Harness: the controller's sensor_batch_t decoder and its checks (ctl_decode_batch, run by
 * beamctl's I/O thread and by its direct shm:// path on every batch).
 * Input: byte 0 gives N - 1 (1..256 samples per period), byte 1 the low 4 bits of p - 1
 * (1..16 channels) and in its high 4 bits m - 1 modulo MROF_MAX_M (the actuators the echo must
 * carry), then the message as received. Shapes beyond N * p = MROF_MAX_NP exercise
 * the size guard.
 */
#include <math.h>
#include <string.h>

#include "ctl_decode.h"
#include "ctl_seq.h"
#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  if (size < 2) return 0;
  const int N = data[0] + 1, p = (data[1] & 15) + 1, m = (data[1] >> 4) % MROF_MAX_M + 1;
  static ctl_in_t in;
  memset(&in, 0, sizeof in);
  in.nvalues = -7;
  const int rc = ctl_decode_batch(data + 2, (int)(size - 2), N, p, m, 0.5, &in);
  FUZZ_CHECK(rc == 0 || rc == -1);
  fuzz_verdict = rc == 0;
  if (rc == 0) {
    if (in.period == -1) {
      FUZZ_CHECK(in.nvalues == 0); /* start request */
    } else {
      FUZZ_CHECK(in.period >= 0 && in.period <= CTL_MAX_INDEX); /* no arithmetic on it overflows */
      FUZZ_CHECK(in.nvalues == N * p && in.nvalues <= MROF_MAX_NP);
      FUZZ_CHECK(in.nactuators == m);
    }
    FUZZ_CHECK(in.nactuators == 0 || in.nactuators == m);
    FUZZ_CHECK(in.applied_period >= -1);
    for (int i = 0; i < in.nactuators; ++i) FUZZ_CHECK(isfinite(in.applied[i]));
    double sum = 0;
    for (int i = 0; i < in.nvalues; ++i) sum += in.y[i];
    (void)sum;
  }
  return 0;
}
