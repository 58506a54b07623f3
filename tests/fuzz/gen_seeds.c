/*
 * gen_seeds - writes the binary seeds of the fuzz corpus (tests/fuzz/corpus/<harness>/) with the
 * generated LCM encoders: valid messages ("ok-*", must be accepted) and known-bad variants
 * ("bad-*", must be rejected) for ctl_batch, ctl_sample, plant_cmd, beamlog and shm.
 * usage: gen_seeds CORPUS_DIR   (tests/fuzz/make_corpus.sh runs it; the text seeds come from
 * beamgen there)
 */
#define _GNU_SOURCE
#include <errno.h>
#include <lcm/eventlog.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "sb_shm.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_controller_status_t.h"
#include "smartbeam/lcmtypes/smartbeam_plant_truth_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"

static const char *root;
static uint8_t buf[65536];

static void put(const char *harness, const char *file, const void *data, size_t len) {
  char path[4096];
  snprintf(path, sizeof path, "%s/%s", root, harness);
  if (mkdir(path, 0755) != 0 && errno != EEXIST) {
    perror(path);
    exit(1);
  }
  snprintf(path, sizeof path, "%s/%s/%s", root, harness, file);
  FILE *f = fopen(path, "wb");
  if (!f || fwrite(data, 1, len, f) != len || fclose(f) != 0) {
    perror(path);
    exit(1);
  }
}

/* prefix bytes, then the message */
static void put_msg(const char *harness, const char *file, const uint8_t *prefix, size_t np, const void *msg,
                    int len) {
  static uint8_t out[70000];
  if (len < 0) {
    fprintf(stderr, "gen_seeds: %s: encoding failed\n", file);
    exit(1);
  }
  memcpy(out, prefix, np);
  memcpy(out + np, msg, (size_t)len);
  put(harness, file, out, np + (size_t)len);
}

static double volts[4096];

/* The echo the sensor messages carry (what the actuators held): its actuator count (the
 * harness's m; 0 in a start request) and volts, from echo_v. */
static int echo_m = 2;
static double echo_v[8] = {1.5, -2.5, 0.25, 0, 0, 0, 0, 0};

static int seed_latch = 0; /* the timing contract the seeds' sources declare (0..1 valid) */

static int batch(int64_t period, int N, int p, int16_t schema) {
  const int start = period == -1 && N == 0;
  smartbeam_sensor_batch_t b = {.schema = schema, .utime = 1700000000000000, .period = period,
                                .first_sample = period * N, .t0_ns = period * 1000000, .dt_ns = 1000000 / (N ? N : 1),
                                .nsamples = (int16_t)N, .nchannels = (int16_t)p, .nvalues = N * p, .volts = volts,
                                .applied_period = start ? -1 : period, .applied_flags = 0,
                                .nactuators = (int16_t)(start ? 0 : echo_m), .applied_volts = echo_v,
                                .latch_periods = (int8_t)seed_latch};
  return smartbeam_sensor_batch_t_encode(buf, 0, sizeof buf, &b);
}

static int sample(int64_t k, int p, int16_t schema) {
  smartbeam_sensor_sample_t s = {.schema = schema, .utime = 1700000000000000 + k, .sample = k, .t_ns = k * 100000,
                                 .nchannels = (int16_t)p, .volts = volts, .applied_period = k / 4,
                                 .applied_flags = 0, .nactuators = (int16_t)echo_m, .applied_volts = echo_v};
  return smartbeam_sensor_sample_t_encode(buf, 0, sizeof buf, &s);
}

#define CS SMARTBEAM_ACTUATOR_CMD_T_SCHEMA
static int64_t cmd_source = 0x5eed5eed5eed5eedLL; /* the publisher's id (0: none, refused) */
static int cmd(int64_t period, int m, int16_t schema) {
  smartbeam_actuator_cmd_t c = {.schema = schema, .utime = 1700000000000000, .source = cmd_source, .period = period,
                                .answers = period - 1, .flags = 0, .nchannels = (int16_t)m, .volts = volts};
  return smartbeam_actuator_cmd_t_encode(buf, 0, sizeof buf, &c);
}

static int status(int m) {
  int32_t nstar[8] = {10, 10, 10, 10, 10, 10, 10, 10};
  smartbeam_controller_status_t s = {.schema = 1, .utime = 1700000000000000, .period = 3, .state = 1, .flags = 8,
                                     .m = (int16_t)m, .sliding = volts, .sd = volts, .band = volts, .n_star = nstar,
                                     .demanded_volts = volts, .periods = 4, .wake_latency_ns = 1000, .compute_ns = 900};
  return smartbeam_controller_status_t_encode(buf, 0, sizeof buf, &s);
}

static int truth(int m, int nstates) {
  smartbeam_plant_truth_t t = {.schema = 1, .utime = 1700000000000000, .period = 3, .t = 0.004, .tip_w = 1e-4,
                               .tip_v = -2e-3, .force = 0.5, .flags = 0, .m = (int16_t)m, .applied_volts = volts,
                               .nstates = (int16_t)nstates, .state = volts};
  return smartbeam_plant_truth_t_encode(buf, 0, sizeof buf, &t);
}

/* ---- ctl_batch: [N - 1][(m - 1) << 4 | (p - 1)] message ---- */
static void ctl_batch(void) {
  const char *h = "ctl_batch";
  const int S = SMARTBEAM_SENSOR_BATCH_T_SCHEMA;
  const uint8_t p10x2[2] = {9, 0x11}; /* N 10, p 2, m 2 */
  echo_m = 2;
  put_msg(h, "ok-batch-N10-p2", p10x2, 2, buf, batch(5, 10, 2, S));
  put_msg(h, "ok-start-request", p10x2, 2, buf, batch(-1, 0, 0, S));
  echo_m = 1;
  put_msg(h, "ok-batch-N1-p1", (const uint8_t[]){0, 0}, 2, buf, batch(0, 1, 1, S));
  echo_m = 8;
  put_msg(h, "ok-batch-N64-p8", (const uint8_t[]){63, 0x77}, 2, buf, batch(123456789, 64, 8, S));
  echo_m = 2;
  put_msg(h, "bad-wrong-N", p10x2, 2, buf, batch(5, 9, 2, S));
  put_msg(h, "bad-wrong-p", p10x2, 2, buf, batch(5, 10, 3, S));
  put_msg(h, "bad-schema", p10x2, 2, buf, batch(5, 10, 2, 1));
  put_msg(h, "bad-negative-period", p10x2, 2, buf, batch(-2, 10, 2, S));
  put_msg(h, "bad-start-with-samples", p10x2, 2, buf, batch(-1, 10, 2, S));
  int len = batch(5, 10, 2, S);
  put_msg(h, "bad-truncated", p10x2, 2, buf, len - 1);
  buf[len] = 0;
  put_msg(h, "bad-trailing-byte", p10x2, 2, buf, len + 1);
  put_msg(h, "bad-over-MROF_MAX_NP", (const uint8_t[]){64, 0x17}, 2, buf, batch(1, 65, 8, S));
  put_msg(h, "bad-sample-message", p10x2, 2, buf, sample(3, 2, SMARTBEAM_SENSOR_SAMPLE_T_SCHEMA));
  /* the echo: m values, finite, applied_period >= -1 */
  echo_m = 1;
  put_msg(h, "bad-echo-count", p10x2, 2, buf, batch(5, 10, 2, S));
  echo_m = 0;
  put_msg(h, "bad-echo-missing", p10x2, 2, buf, batch(5, 10, 2, S));
  echo_m = 2;
  echo_v[1] = NAN;
  put_msg(h, "bad-echo-nan", p10x2, 2, buf, batch(5, 10, 2, S));
  echo_v[1] = -2.5;
  seed_latch = 1; /* a source latching one period later: decoded (the I/O thread compares it with the table) */
  put_msg(h, "ok-batch-latch-1", p10x2, 2, buf, batch(5, 10, 2, S));
  seed_latch = 2; /* no such contract */
  put_msg(h, "bad-latch-periods", p10x2, 2, buf, batch(5, 10, 2, S));
  seed_latch = 0;
  smartbeam_sensor_batch_t b = {.schema = (int16_t)S, .period = 5, .first_sample = 50, .dt_ns = 100000,
                                .nsamples = 10, .nchannels = 2, .nvalues = 20, .volts = volts,
                                .applied_period = -2, .nactuators = 2, .applied_volts = echo_v};
  put_msg(h, "bad-applied-period", p10x2, 2, buf, smartbeam_sensor_batch_t_encode(buf, 0, sizeof buf, &b));
}

/* ---- ctl_sample: [N - 1][(m - 1) * 8 + (p - 1)] then (u16 length, message)... ---- */
static uint8_t stream[65536];
static size_t slen;
static void s_begin(int N, int p) {
  stream[0] = (uint8_t)(N - 1);
  stream[1] = (uint8_t)((echo_m - 1) * 8 + (p - 1));
  slen = 2;
}
static void s_add(int len) {
  stream[slen++] = (uint8_t)(len >> 8);
  stream[slen++] = (uint8_t)len;
  memcpy(stream + slen, buf, (size_t)len);
  slen += (size_t)len;
}
static void ctl_sample(void) {
  const char *h = "ctl_sample";
  const int S = SMARTBEAM_SENSOR_SAMPLE_T_SCHEMA;
  echo_m = 2;
  s_begin(4, 2);
  for (int k = 0; k < 8; ++k) s_add(sample(k, 2, S));
  put(h, "ok-two-periods", stream, slen);
  s_begin(4, 2); /* duplicate, a missing sample, a stale one, a period skipped */
  const int64_t ks[] = {0, 1, 1, 2, 3, 4, 6, 7, 5, 12, 13, 14, 15};
  for (size_t i = 0; i < sizeof ks / sizeof ks[0]; ++i) s_add(sample(ks[i], 2, S));
  put(h, "ok-duplicate-gap-stale", stream, slen);
  s_begin(4, 2); /* a period whose samples carry two echoes (dropped, not a bad message), then a good one */
  for (int k = 0; k < 8; ++k) {
    echo_v[0] = k == 2 ? 9.0 : 1.5;
    s_add(sample(k, 2, S));
  }
  echo_v[0] = 1.5;
  put(h, "ok-period-of-two-echoes", stream, slen);
  echo_m = 1;
  s_begin(1, 8);
  for (int k = 0; k < 3; ++k) s_add(sample(k, 8, S));
  put(h, "ok-N1-p8", stream, slen);
  echo_m = 8;
  s_begin(64, 1);
  for (int k = 60; k < 70; ++k) s_add(sample(k, 1, S));
  put(h, "ok-N64-p1", stream, slen);
  echo_m = 2;
  s_begin(4, 2);
  s_add(sample(0, 2, 1));
  put(h, "bad-schema", stream, slen);
  s_begin(4, 2);
  s_add(sample(0, 3, S));
  put(h, "bad-channels", stream, slen);
  s_begin(4, 2);
  s_add(sample(-1, 2, S));
  put(h, "bad-negative-sample", stream, slen);
  s_begin(4, 2);
  s_add(sample(0, 2, S) - 1);
  put(h, "bad-truncated", stream, slen);
  s_begin(4, 2);
  s_add(batch(0, 4, 2, SMARTBEAM_SENSOR_BATCH_T_SCHEMA));
  put(h, "bad-batch-message", stream, slen);
  s_begin(4, 2); /* the harness expects an echo of 2 volts: one is a bad message */
  echo_m = 1;
  s_add(sample(0, 2, S));
  put(h, "bad-echo-count", stream, slen);
  echo_m = 2;
  s_begin(4, 2);
  echo_v[0] = INFINITY;
  s_add(sample(0, 2, S));
  echo_v[0] = 1.5;
  put(h, "bad-echo-inf", stream, slen);
}

/* ---- plant_cmd: [m - 1] message ---- */
static void plant_cmd(void) {
  const char *h = "plant_cmd";
  put_msg(h, "ok-m2", (const uint8_t[]){1}, 1, buf, cmd(7, 2, CS));
  put_msg(h, "ok-m1-period0", (const uint8_t[]){0}, 1, buf, cmd(0, 1, CS));
  put_msg(h, "ok-m16", (const uint8_t[]){15}, 1, buf, cmd(99, 16, CS));
  put_msg(h, "bad-wrong-m", (const uint8_t[]){1}, 1, buf, cmd(7, 3, CS));
  put_msg(h, "bad-schema", (const uint8_t[]){1}, 1, buf, cmd(7, 2, 1)); /* 1: before the source id */
  cmd_source = 0;
  put_msg(h, "bad-no-source", (const uint8_t[]){1}, 1, buf, cmd(7, 2, CS));
  cmd_source = 0x5eed5eed5eed5eedLL;
  put_msg(h, "bad-negative-period", (const uint8_t[]){1}, 1, buf, cmd(-1, 2, CS));
  const double keep = volts[1];
  volts[1] = NAN;
  put_msg(h, "bad-nan", (const uint8_t[]){1}, 1, buf, cmd(7, 2, CS));
  volts[1] = -INFINITY;
  put_msg(h, "bad-inf", (const uint8_t[]){1}, 1, buf, cmd(7, 2, CS));
  volts[1] = keep;
  put_msg(h, "bad-truncated", (const uint8_t[]){1}, 1, buf, cmd(7, 2, CS) - 1);
  put_msg(h, "bad-batch-message", (const uint8_t[]){1}, 1, buf, batch(7, 1, 2, 1));
}

/* ---- beamlog: LCM log files ---- */
static void le32be(uint8_t *p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = (uint8_t)(v >> (24 - 8 * i));
}
static lcm_eventlog_t *log_open(const char *file) {
  char path[4096];
  snprintf(path, sizeof path, "%s/beamlog", root);
  if (mkdir(path, 0755) != 0 && errno != EEXIST) exit(1);
  snprintf(path, sizeof path, "%s/beamlog/%s", root, file);
  lcm_eventlog_t *l = lcm_eventlog_create(path, "w");
  if (!l) {
    perror(path);
    exit(1);
  }
  return l;
}
static void log_add(lcm_eventlog_t *l, const char *channel, int64_t ts, int len) {
  lcm_eventlog_event_t ev = {.timestamp = ts, .channellen = (int32_t)strlen(channel), .datalen = len,
                             .channel = (char *)channel, .data = buf};
  if (len < 0 || lcm_eventlog_write_event(l, &ev) != 0) {
    fprintf(stderr, "gen_seeds: log write failed\n");
    exit(1);
  }
}
static void beamlog(void) {
  lcm_eventlog_t *l = log_open("ok-every-type");
  log_add(l, "SENSORS", 1000, batch(-1, 0, 0, 1));
  log_add(l, "SENSORS", 2000, batch(0, 4, 2, 1));
  log_add(l, "SAMPLES", 2100, sample(0, 2, 1));
  log_add(l, "ACTUATORS", 2200, cmd(1, 2, CS));
  log_add(l, "STATUS", 2300, status(2));
  log_add(l, "TRUTH", 2400, truth(2, 6));
  log_add(l, "SENSORS", 3000, batch(1, 4, 2, 1));
  log_add(l, "SENSORS", 4000, batch(3, 4, 2, 1)); /* a gap */
  log_add(l, "ACTUATORS", 4200, cmd(1, 2, CS));    /* a repeat */
  lcm_eventlog_destroy(l);
  l = log_open("ok-renamed-channels");
  log_add(l, "daq/ai0", 1, sample(0, 1, 1));
  log_add(l, "daq/ai0", 2, sample(1, 1, 1));
  log_add(l, "../x y", 3, cmd(0, 1, CS));
  lcm_eventlog_destroy(l);
  l = log_open("bad-unknown-type");
  memset(buf, 0x42, 64);
  log_add(l, "OTHER", 1, 64);
  lcm_eventlog_destroy(l);
  l = log_open("bad-truncated-message");
  log_add(l, "ACTUATORS", 1, cmd(1, 2, CS) - 3);
  lcm_eventlog_destroy(l);
  l = log_open("bad-batch-nvalues-wraps"); /* 8 * nvalues wraps to 8 in LCM's int size check */
  int len = batch(0, 1, 1, 1);
  le32be(buf + 50, 0x20000001);
  log_add(l, "SENSORS", 1, len);
  lcm_eventlog_destroy(l);
  l = log_open("bad-type-change");
  log_add(l, "X", 1, cmd(1, 2, CS));
  log_add(l, "X", 2, truth(2, 6));
  lcm_eventlog_destroy(l);
}

/* ---- shm: see fuzz_shm.c for the format ---- */
static uint8_t in[16384];
static size_t n;
static void le(uint8_t *p, uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) p[i] = (uint8_t)(v >> (8 * i));
}
static void op_begin(int nsubs) {
  n = 0;
  in[n++] = 0;
  in[n++] = (uint8_t)(nsubs - 1);
}
static void op_chan(int idx, int state, uint64_t head, const char *name) {
  in[n++] = 0;
  in[n++] = (uint8_t)idx;
  in[n++] = (uint8_t)state;
  le(in + n, head, 8);
  n += 8;
  in[n++] = (uint8_t)strlen(name);
  memcpy(in + n, name, strlen(name));
  n += strlen(name);
}
static void op_slot(int c, int k, uint64_t seq, uint32_t len, const void *data, size_t dl) {
  in[n++] = 1;
  in[n++] = (uint8_t)c;
  in[n++] = (uint8_t)k;
  le(in + n, seq, 8);
  le(in + n + 8, len, 4);
  le(in + n + 12, dl, 2);
  n += 14;
  memcpy(in + n, data, dl);
  n += dl;
}
static void op_pub(int ch, const void *data, size_t dl) {
  in[n++] = 2;
  in[n++] = (uint8_t)ch;
  le(in + n, dl, 2);
  n += 2;
  memcpy(in + n, data, dl);
  n += dl;
}
static void op_poll(void) { in[n++] = 3; }

static void shm(void) {
  const char *h = "shm";
  const int len = batch(2, 4, 2, 1);
  /* attach, subscribe to S0, publish twice, poll */
  op_begin(1);
  op_poll();
  op_pub(0, buf, (size_t)len);
  op_pub(0, buf, (size_t)len);
  op_poll();
  put(h, "ok-publish-poll", in, n);
  /* a channel entry left by another process (S1, head 5), then its slot 5 written by hand and
     the head moved past it (a reader never takes a slot at or beyond the head) */
  op_begin(2);
  op_chan(1, CH_READY, 5, "S1");
  op_poll();
  op_slot(1, 5, 2 * 5 + 2, (uint32_t)len, buf, (size_t)len);
  op_chan(1, CH_READY, 6, "S1");
  op_poll();
  put(h, "ok-prefilled-slot", in, n);
  /* the writer of position 2 died mid-write (odd seq) while position 3 completed: 2 is
     skipped (abandoned), 3 is read */
  op_begin(1);
  op_chan(0, CH_READY, 2, "S0");
  op_poll(); /* the reader's cursor starts at head 2 */
  op_chan(0, CH_READY, 4, "S0");
  uint8_t d[16];
  memset(d, 2, sizeof d);
  op_slot(0, 2, 2 * 2 + 1, 16, d, sizeof d);
  memset(d, 3, sizeof d);
  op_slot(0, 3, 2 * 3 + 2, 16, d, sizeof d);
  op_poll();
  put(h, "ok-abandoned-slot", in, n);
  /* a reader more than a ring behind: 70 publishes between two polls */
  op_begin(1);
  op_poll();
  for (int k = 0; k < 70; ++k) {
    memset(d, k, 8);
    op_pub(0, d, 8);
  }
  op_poll();
  put(h, "ok-overrun", in, n);
  /* the name of a subscribed channel overwritten with 64 bytes and no NUL: the handler still
     gets a C string (the name subscribed to) */
  op_begin(1);
  op_poll();
  op_chan(0, CH_READY, 1, "0123456789012345678901234567890123456789012345678901234567890123");
  op_slot(0, 0, 2, 4, "abcd", 4);
  op_poll();
  put(h, "ok-channel-name-overwritten", in, n);
  /* layouts an attacher must refuse */
  const char *bad[] = {"bad-magic", "bad-version", "bad-slots", "bad-total-bytes"};
  for (int b = 0; b < 4; ++b) {
    n = 0;
    in[n++] = 1;
    in[n++] = 0;
    uint8_t *w = in + n;
    le(w, SB_SHM_MAGIC, 8);
    le(w + 8, SB_SHM_VERSION, 4);
    le(w + 12, HEADER_BYTES, 4);
    le(w + 16, SB_SHM_CHANNELS, 4);
    le(w + 20, SB_SHM_SLOTS, 4);
    le(w + 24, SB_SHM_SLOT_BYTES, 4);
    le(w + 28, 0, 4);
    le(w + 32, TOTAL_BYTES, 8);
    if (b == 0) w[0] ^= 1;
    if (b == 1) le(w + 8, SB_SHM_VERSION + 1, 4);
    if (b == 2) le(w + 20, SB_SHM_SLOTS * 2, 4);
    if (b == 3) le(w + 32, TOTAL_BYTES - 1, 8);
    n += 40;
    op_poll();
    op_pub(0, "abcd", 4); /* that nobody may read */
    op_poll();
    put(h, bad[b], in, n);
  }
}

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: gen_seeds CORPUS_DIR\n");
    return 2;
  }
  root = argv[1];
  if (mkdir(root, 0755) != 0 && errno != EEXIST) {
    perror(root);
    return 1;
  }
  for (int i = 0; i < 4096; ++i) volts[i] = 0.001 * (i % 97) - 0.03 * (i % 7);
  ctl_batch();
  ctl_sample();
  plant_cmd();
  beamlog();
  shm();
  return 0;
}
