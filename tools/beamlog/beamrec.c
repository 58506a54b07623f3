/*
 * beamrec - records the smartbeam channels of any transport URL, shm:// included, into an LCM log
 * file (the format lcm-logger writes and lcm-logplayer and beamlog read), with no network between
 * (beambridge + lcm-logger does the same through a udpm group, where lcm-spy can watch too).
 *
 * usage: beamrec --url URL --out FILE [--channel CH ...] [--duration S] [--idle] [--quiet]
 * Stops on SIGINT/SIGTERM/SIGHUP, after --duration seconds of wall time, or when the shm segment is
 * lost; prints the counts per channel on stderr (tap.h).
 * Exit status: 0 recorded, 1 transport or file error, 2 bad command line, 3 the source lost mid-run.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <lcm/eventlog.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "sb_rt.h"
#include "tap.h"

typedef struct rec {
  lcm_eventlog_t *log;
  int64_t eventnum;
} rec_t;

static int write_event(const char *channel, const void *data, size_t len, void *user) {
  rec_t *r = user;
  lcm_eventlog_event_t ev = {.eventnum = r->eventnum, .timestamp = sb_rt_utime(), .channellen = (int32_t)strlen(channel),
                             .datalen = (int32_t)len, .channel = (char *)channel, .data = (void *)data};
  if (lcm_eventlog_write_event(r->log, &ev) != 0) return -1;
  r->eventnum++;
  return 0;
}

static void usage(FILE *f) {
  fprintf(f, "Usage: beamrec --url URL --out FILE [--channel CH ...] [--duration S] [--idle] [--quiet]\n"
             "Records channels of any transport URL, shm:// included, into an LCM log file (lcm-logger's\n"
             "format: lcm-logplayer and beamlog read it). Over shm:// it is one more reader of the segment,\n"
             "which no writer waits for; it stops when the segment is removed, replaced or truncated.\n"
             "  --url URL        the source: shm://NAME or an LCM URL\n"
             "  --out FILE       the log file (overwritten)\n"
             TAP_OPTIONS_HELP
             "Counts per channel on stderr at exit (recorded, dropped: lost on the source or not written).\n"
             "Exit status: 0 recorded, 1 transport or file error, 2 bad command line, 3 the source lost\n"
             "mid-run.\n");
}

int main(int argc, char **argv) {
  const char *url = NULL, *out = NULL;
  tap_t tap;
  beamlog_tap_init(&tap, "beamrec");
  const tap_arg_t own[2] = {{"url", 'u', &url}, {"out", 'o', &out}};
  const int st = beamlog_tap_parse(&tap, argc, argv, own, usage);
  if (st >= 0) return st;
  char err[256];
  if (!sb_tp_valid_url(url, err, sizeof err)) {
    fprintf(stderr, "beamrec: %s\n", err);
    return 2;
  }
  rec_t r = {0};
  r.log = lcm_eventlog_create(out, "w");
  if (!r.log) {
    fprintf(stderr, "beamrec: cannot write %s: %s\n", out, strerror(errno));
    return 1;
  }
  int rc = beamlog_tap_run(&tap, url, write_event, &r);
  lcm_eventlog_destroy(r.log);
  int64_t failed = 0;
  for (int i = 0; i < tap.nch; ++i) failed += tap.ch[i].failed;
  if (failed) {
    fprintf(stderr, "beamrec: %s: %lld events could not be written\n", out, (long long)failed);
    if (rc == 0) rc = 1;
  }
  char route[600];
  snprintf(route, sizeof route, "from %s into %s", url, out);
  if (!tap.quiet && tap.started) beamlog_tap_report(&tap, stderr, "recorded", route);
  return rc;
}
