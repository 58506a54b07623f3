/*
 * Harness: the controller's per-sample input path, the handler beamctl runs for every
 * sensor_sample_t: ctl_decode_sample (decode and checks) then the assembly of samples into
 * periods (the index sequence, duplicates identical or not, stale samples, abandoned periods),
 * each message followed by the hand-over the I/O thread makes after reading the transport: a
 * detached I/O instance (ctl_decode.h: the same code, no transport, no thread), fresh per input.
 * Input: byte 0 gives N - 1 (mod 64: 1..64 samples per period), byte 1 p - 1 (mod 8: 1..8
 * channels) and, in (byte 1 / 8) mod 8, m - 1 (the actuators of the echo), then messages, each
 * a 2-byte big-endian length and that many bytes.
 * Verdict: accepted when there is at least one message and none was rejected.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ctl_decode.h"
#include "ctl_seq.h"
#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  if (size < 2) return 0;
  const int N = data[0] % MROF_MAX_SAMPLES + 1, p = data[1] % MROF_MAX_P + 1,
            m = data[1] / MROF_MAX_P % MROF_MAX_M + 1;
  const ctl_io_config_t cfg = {.per_sample = true, .N = N, .p = p, .m = m, .delta_ns = 100000, .in_scale = 1.0,
                               .silence_ns = 1000000000, .sensor_channel = "SENSORS"};
  char err[256];
  ctl_io_t *io = ctl_io_create_detached(&cfg, err, sizeof err);
  if (!io) abort();
  size_t pos = 2;
  int messages = 0;
  int64_t last_period = -1;
  static ctl_in_t out;
  while (pos + 2 <= size) {
    const size_t len = (size_t)data[pos] << 8 | data[pos + 1];
    pos += 2;
    if (len > size - pos) break;
    /* a copy of exactly len bytes, so that any over-read is caught */
    uint8_t *msg = malloc(len ? len : 1);
    if (!msg) abort();
    memcpy(msg, data + pos, len);
    ctl_io_feed(io, msg, len);
    free(msg);
    pos += len;
    messages++;
    while (ctl_io_pop_input(io, &out)) {
      FUZZ_CHECK(out.nvalues == N * p);
      FUZZ_CHECK(out.nactuators == m);
      for (int i = 0; i < m; ++i) FUZZ_CHECK(isfinite(out.applied[i]));
      /* periods are delivered once, in order, or begin a new count */
      FUZZ_CHECK(out.period > last_period || out.seq == CTL_SEQ_RESTART);
      FUZZ_CHECK(out.period >= 0 && out.period <= CTL_MAX_INDEX);
      last_period = out.period;
    }
  }
  ctl_io_counters_t c;
  ctl_io_get_counters(io, &c);
  FUZZ_CHECK(c.input_overflow == 0);
  fuzz_verdict = messages > 0 && c.rejected_msgs == 0;
  ctl_io_destroy(io);
  return 0;
}
