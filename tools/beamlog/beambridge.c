/*
 * beambridge - mirrors chosen channels of a shm:// segment to an LCM URL, outside the control
 * path, so that lcm-logger records a shm run and lcm-spy shows it:
 *
 *   beambridge --from shm://NAME --to 'udpm://239.255.76.67:7667?ttl=0' [--channel CH ...]
 *
 * It is one more reader of the segment (tap.h): no writer ever waits for it, so it cannot block
 * or hold up the loop; one that falls more than a ring behind loses the oldest messages, counted
 * per channel as dropped, as are messages LCM refused to publish. It never writes into a segment
 * (--to shm:// is refused). Stops on SIGINT/SIGTERM/SIGHUP, after --duration, or when the
 * segment is removed, replaced, truncated or overwritten (exit 3, the cause on stderr).
 * Exit status: 0 stopped, 1 transport error, 2 bad command line, 3 the segment lost mid-run.
 */
#define _GNU_SOURCE
#include <stdio.h>
#include <string.h>

#include "tap.h"

static int forward(const char *channel, const void *data, size_t len, void *user) {
  return sb_tp_publish(user, channel, data, len);
}

static void usage(FILE *f) {
  fprintf(f, "Usage: beambridge --from shm://NAME --to URL [--channel CH ...] [--duration S] [--idle]\n"
             "                  [--quiet]\n"
             "Copies channels of a shm:// segment to an LCM URL, so that lcm-logger records a shm run and\n"
             "lcm-spy shows it. One more reader of the segment: no writer waits for it (it cannot block\n"
             "the loop); a ring behind, it loses the oldest messages, counted as dropped.\n"
             "  --from shm://NAME  the segment (created if absent, as every participant does: start the\n"
             "                   bridge before the loop, it sees only what is published after it starts)\n"
             "  --to URL         an LCM URL: udpm://GROUP:PORT?ttl=0 (lcm-logger, lcm-spy), tcpq://, file://\n"
             TAP_OPTIONS_HELP
             "Stops on SIGINT/SIGTERM/SIGHUP, after --duration, or when the segment is removed, replaced,\n"
             "truncated or overwritten. Counts per channel on stderr at exit (forwarded, dropped: lost on\n"
             "the segment or not published).\n"
             "Exit status: 0 stopped, 1 transport error, 2 bad command line, 3 the segment lost mid-run.\n");
}

int main(int argc, char **argv) {
  const char *from = NULL, *to = NULL;
  tap_t tap;
  beamlog_tap_init(&tap, "beambridge");
  const tap_arg_t own[2] = {{"from", 'f', &from}, {"to", 't', &to}};
  const int st = beamlog_tap_parse(&tap, argc, argv, own, usage);
  if (st >= 0) return st;
  char err[320];
  const char *bad = !sb_tp_valid_url(from, err, sizeof err) ? "--from" : !sb_tp_valid_url(to, err, sizeof err) ? "--to" : NULL;
  if (bad) {
    fprintf(stderr, "beambridge: %s: %s\n", bad, err);
    return 2;
  }
  if (strncmp(from, "shm://", 6)) {
    fprintf(stderr, "beambridge: --from %s: expected shm://NAME (an LCM URL is reached by lcm-logger and lcm-spy "
                    "themselves)\n", from);
    return 2;
  }
  if (!strncmp(to, "shm://", 6) || !strncmp(to, "memq://", 7)) {
    fprintf(stderr, "beambridge: --to %s: expected an LCM URL that other processes reach (udpm://, tcpq://, file://): "
                    "the mirror never writes into a segment, where a loop may take it for its own data\n", to);
    return 2;
  }
  if (!tap.quiet) sb_tp_warn_udpm("beambridge", "--to", to, "the mirrored channels leave this host");
  sb_tp_t *dst = sb_tp_create(to, err, sizeof err);
  if (!dst) {
    fprintf(stderr, "beambridge: --to: %s\n", err);
    return 1;
  }
  const int rc = beamlog_tap_run(&tap, from, forward, dst);
  sb_tp_destroy(dst);
  char route[600];
  snprintf(route, sizeof route, "from %s to %s", from, to);
  if (!tap.quiet && tap.started) beamlog_tap_report(&tap, stderr, "forwarded", route);
  return rc;
}
