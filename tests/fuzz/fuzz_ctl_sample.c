/*
 * Harness: the controller's per-sample input path, the handler beamctl runs for every
 * sensor_sample_t: ctl_decode_sample (decode and checks) then the assembly of samples into
 * periods (the index sequence, duplicates identical or not, stale samples, abandoned periods),
 * each message followed by the hand-over the I/O thread makes after reading the transport. The controller's I/O module is
 * compiled into this harness so that its handler runs on a context set up as ctl_io_create
 * does, minus the transport and the thread.
 * Input: byte 0 gives N - 1 (mod 64: 1..64 samples per period), byte 1 p - 1 (mod 8: 1..8
 * channels) and, in (byte 1 / 8) mod 8, m - 1 (the actuators of the echo), then messages, each
 * a 2-byte big-endian length and that many bytes.
 * Verdict: accepted when there is at least one message and none was rejected.
 */
#include "ctl_io.c"

#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  static ctl_io_t *io;
  if (!io) {
    io = calloc(1, sizeof *io);
    if (!io || sem_init(&io->in_ready, 0, 0) != 0) abort();
  }
  if (size < 2) return 0;
  const int N = data[0] % MROF_MAX_SAMPLES + 1, p = data[1] % MROF_MAX_P + 1,
            m = data[1] / MROF_MAX_P % MROF_MAX_M + 1;
  /* the state ctl_io_create leaves (calloc), for this configuration */
  memset(&io->assembling, 0, sizeof io->assembling);
  io->have_mask = 0;
  io->have_count = 0;
  io->echo_differs = false;
  io->next_period = 0;
  atomic_store(&io->rejected_msgs, 0);
  atomic_store(&io->dropped_samples, 0);
  atomic_store(&io->duplicate_samples, 0);
  atomic_store(&io->stale_samples, 0);
  atomic_store(&io->input_overflow, 0);
  atomic_store(&io->echo_rejected, 0);
  io->cfg = (ctl_io_config_t){.per_sample = true, .N = N, .p = p, .m = m, .delta_ns = 100000, .in_scale = 1.0,
                              .silence_ns = 1000000000};
  io->tau_ns = N * io->cfg.delta_ns;
  init_input(io);
  atomic_store(&io->stale_periods, 0);
  atomic_store(&io->conflict_rejected, 0);
  atomic_store(&io->backlog_dropped, 0);
  sb_ring_init(&io->inq, io->in_slots, IN_CAP, sizeof(ctl_in_t));
  while (sem_trywait(&io->in_ready) == 0) {
  }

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
    on_sample("SENSORS", msg, len, io);
    flush(io);
    free(msg);
    pos += len;
    messages++;
    while (sb_ring_pop(&io->inq, &out)) {
      FUZZ_CHECK(sem_trywait(&io->in_ready) == 0);
      FUZZ_CHECK(out.nvalues == N * p);
      FUZZ_CHECK(out.nactuators == m);
      for (int i = 0; i < m; ++i) FUZZ_CHECK(isfinite(out.applied[i]));
      /* periods are delivered once, in order, or begin a new count */
      FUZZ_CHECK(out.period > last_period || out.seq == CTL_SEQ_RESTART);
      FUZZ_CHECK(out.period >= 0 && out.period <= CTL_MAX_INDEX);
      last_period = out.period;
    }
  }
  FUZZ_CHECK(atomic_load(&io->input_overflow) == 0);
  FUZZ_CHECK(io->have_count >= 0 && io->have_count < N);
  fuzz_verdict = messages > 0 && atomic_load(&io->rejected_msgs) == 0;
  return 0;
}
