/*
 * forge_cmd - a hostile (or misconfigured) publisher on the command channel, for the fault tests
 * (test_cmd_source.sh): well-formed actuator_cmd_t with the right fingerprint, beside or instead
 * of a genuine controller.
 *
 * usage: forge_cmd URL MODE [AT [VOLTS]]
 * Every forgery is made for the plant's timing contract, L = the latch_periods its sensor messages
 * carry (0 before SCHEMA 3): a command computed from batch k is for period k + 1 + L.
 *   shutdown  after the sensor batch of period k = AT (default 200), two commands with
 *             FLAG_SHUTDOWN | FLAG_SAFE and VOLTS (default 150) on every channel, for the next two
 *             periods a command can be for (k + 1 + L answering k, and k + 2 + L answering none,
 *             as beamctl's own SHUTDOWN), under a source id of its own; then it exits
 *   spoof     the same under the source id of the last command seen on BEAM_CMD (the owner's: the
 *             id is not a secret, anyone on the bus reads it)
 *   stale     the only controller: answers the start request with u(0) = 0 V (and u(1) with L = 1),
 *             batches before AT (default 50) with a safe 0 V (answers -1), then batch k with a
 *             command for period k + 1 + L computed, it says, from period k - AT
 *             (a controller that answers from a backlog AT periods old but numbers its commands by
 *             the newest), VOLTS (default 77) on every channel, until SIGINT / SIGTERM
 * Channels BEAM_SENSORS and BEAM_CMD. Prints what it sent ("forged: ...") on stdout. Exit status
 * 0, 2 on a bad command line or transport, 3 when the batch of period AT never came (60 s).
 * Builds against the message types before the source id too (SCHEMA 1: no source field), so that
 * the same forgeries run against older binaries.
 */
#define _GNU_SOURCE
#include <inttypes.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <time.h>

#include "sb_transport.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"

enum { MAX_M = 16 };
static volatile sig_atomic_t g_stop;
static void on_signal(int sig) {
  (void)sig;
  g_stop = 1;
}

static sb_tp_t *tp;
static const char *mode;
static int64_t at = -1;
static double volts = 0;
static uint64_t own_source, seen_source;
static int m = 2;    /* actuators: the shipped model's until a batch's echo says (a start request
                        carries none) */
static int sent;     /* shutdown, spoof: commands sent */

static void send_cmd(uint64_t source, int64_t period, int64_t answers, int32_t flags, double v) {
  double u[MAX_M];
  for (int i = 0; i < m; ++i) u[i] = v;
  smartbeam_actuator_cmd_t c = {.schema = SMARTBEAM_ACTUATOR_CMD_T_SCHEMA, .utime = 0, .period = period,
                                .answers = answers, .flags = flags, .nchannels = (int16_t)m, .volts = u};
#if SMARTBEAM_ACTUATOR_CMD_T_SCHEMA >= 2
  c.source = (int64_t)source;
#else
  (void)source;
#endif
  unsigned char buf[1024];
  const int n = smartbeam_actuator_cmd_t_encode(buf, 0, sizeof buf, &c);
  if (n > 0) sb_tp_publish(tp, "BEAM_CMD", buf, (size_t)n);
  printf("forged: period %" PRId64 " answers %" PRId64 " flags %d volts %g source %016" PRIx64 "\n", period, answers,
         flags, v, source);
  fflush(stdout);
}

static void on_batch(const char *ch, const void *data, size_t len, void *user) {
  (void)ch;
  (void)user;
  smartbeam_sensor_batch_t b;
  if (smartbeam_sensor_batch_t_decode(data, 0, (int)len, &b) < 0) return;
  const int64_t k = b.period;
  if (b.nactuators > 0 && b.nactuators <= MAX_M) m = b.nactuators;
#if SMARTBEAM_SENSOR_BATCH_T_SCHEMA >= 3
  const int64_t L = b.latch_periods == 1; /* the plant's contract */
#else
  const int64_t L = 0;
#endif
  smartbeam_sensor_batch_t_decode_cleanup(&b);
  if (!strcmp(mode, "stale")) {
    if (k == -1)
      for (int64_t j = 0; j <= L; ++j) send_cmd(own_source, j, -1, 0, 0.0);
    else if (k < at) send_cmd(own_source, k + 1 + L, -1, SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE, 0.0); /* no backlog yet */
    else send_cmd(own_source, k + 1 + L, k - at, 0, volts);
    return;
  }
  if (sent || k < at) return;
  const bool spoof = !strcmp(mode, "spoof");
  if (spoof && !seen_source) return; /* no owner's command seen yet: wait for the next batch */
  const int32_t f = SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN | SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE;
  const uint64_t src = spoof ? seen_source : own_source;
  send_cmd(src, k + 1 + L, k, f, volts);
  send_cmd(src, k + 2 + L, -1, f, volts);
  sent = 2;
}

static void on_cmd(const char *ch, const void *data, size_t len, void *user) {
  (void)ch;
  (void)user;
  smartbeam_actuator_cmd_t c;
  if (smartbeam_actuator_cmd_t_decode(data, 0, (int)len, &c) < 0) return;
#if SMARTBEAM_ACTUATOR_CMD_T_SCHEMA >= 2
  if ((uint64_t)c.source != own_source) seen_source = (uint64_t)c.source;
#else
  seen_source = 1;
#endif
  smartbeam_actuator_cmd_t_decode_cleanup(&c);
}

static int64_t now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec;
}

int main(int argc, char **argv) {
  if (argc < 3 || argc > 5) {
    fprintf(stderr, "usage: forge_cmd URL shutdown|spoof|stale [AT [VOLTS]]\n");
    return 2;
  }
  mode = argv[2];
  const bool stale = !strcmp(mode, "stale");
  if (!stale && strcmp(mode, "shutdown") && strcmp(mode, "spoof")) {
    fprintf(stderr, "forge_cmd: unknown mode %s\n", mode);
    return 2;
  }
  at = argc > 3 ? atoll(argv[3]) : stale ? 50 : 200;
  volts = argc > 4 ? atof(argv[4]) : stale ? 77 : 150;
  if (getrandom(&own_source, sizeof own_source, 0) != (ssize_t)sizeof own_source || !own_source) own_source = 0xf0f0;
  char err[512];
  tp = sb_tp_create(argv[1], err, sizeof err);
  if (!tp) {
    fprintf(stderr, "forge_cmd: %s\n", err);
    return 2;
  }
  if (sb_tp_subscribe(tp, "BEAM_SENSORS", on_batch, NULL) != 0 || sb_tp_subscribe(tp, "BEAM_CMD", on_cmd, NULL) != 0) {
    fprintf(stderr, "forge_cmd: subscribing on %s failed\n", argv[1]);
    return 2;
  }
  struct sigaction sa = {0};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, NULL);
  sigaction(SIGTERM, &sa, NULL);
  printf("forge_cmd: %s, source %016" PRIx64 "\n", mode, own_source);
  fflush(stdout);
  const int64_t end = now_s() + 60;
  while (!g_stop && now_s() < end && !(sent && !stale)) sb_tp_handle(tp, 50);
  sb_tp_destroy(tp);
  if (!stale && !sent) {
    fprintf(stderr, "forge_cmd: no batch of period %" PRId64 " (or no owner's command to spoof) in 60 s\n", at);
    return 3;
  }
  return 0;
}
