/*
 * beamrec - records the smartbeam channels of any transport URL, shm:// included, into an LCM log
 * file (the format lcm-logger writes and lcm-logplayer and beamlog read). lcm-logger reaches only
 * LCM's own providers; shm:// (the same-host low-latency transport) has no other recorder.
 *
 * usage: beamrec --url URL --out FILE [--channel CH ...] [--duration S] [--quiet]
 * Stops on SIGINT/SIGTERM or after --duration seconds of wall time; prints the counts on stderr.
 * Exit status: 0 recorded, 1 transport or file error, 2 bad command line.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <getopt.h>
#include <lcm/eventlog.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sb_transport.h"
#include "smartbeam_version.h"

enum { MAX_CH = 16 };
static volatile sig_atomic_t g_stop;
static void on_signal(int s) {
  (void)s;
  g_stop = 1;
}

typedef struct rec {
  lcm_eventlog_t *log;
  int64_t eventnum, bytes, write_errors;
} rec_t;

static int64_t now_us(void) {
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

static void on_message(const char *channel, const void *data, size_t len, void *user) {
  rec_t *r = user;
  lcm_eventlog_event_t ev = {.eventnum = r->eventnum, .timestamp = now_us(), .channellen = (int32_t)strlen(channel),
                             .datalen = (int32_t)len, .channel = (char *)channel, .data = (void *)data};
  if (lcm_eventlog_write_event(r->log, &ev) != 0) {
    r->write_errors++;
    return;
  }
  r->eventnum++;
  r->bytes += (int64_t)len;
}

static void usage(FILE *f) {
  fprintf(f, "Usage: beamrec --url URL --out FILE [--channel CH ...] [--duration S] [--quiet]\n"
             "Records the channels (default BEAM_SENSORS, BEAM_SAMPLES, BEAM_CMD, BEAM_CTRL_STATUS,\n"
             "BEAM_TRUTH) of any transport URL, shm:// included, into an LCM log file (lcm-logger's\n"
             "format: lcm-logplayer and beamlog read it). Stops on SIGINT/SIGTERM or after --duration\n"
             "seconds.\n\n"
             "  -u, --url URL        transport: an LCM URL (udpm://, tcpq://, ...) or shm://NAME; required\n"
             "  -o, --out FILE       the LCM log file to write; required\n"
             "  -c, --channel CH     a channel to record instead of the defaults (repeatable, up to 16)\n"
             "  -d, --duration S     stop after S seconds of wall time (default 0: until a signal)\n"
             "  -q, --quiet          no counts on stderr\n"
             "  -h, --help           this text\n"
             "      --version        the version (smartbeam's, with the git commit)\n\n"
             "Exit status: 0 recorded, 1 transport or file error, 2 bad command line.\n");
}

int main(int argc, char **argv) {
  const char *url = NULL, *out = NULL;
  const char *chans[MAX_CH];
  int nch = 0;
  double duration = 0;
  int quiet = 0;
  static const struct option lo[] = {{"url", required_argument, 0, 'u'},     {"out", required_argument, 0, 'o'},
                                     {"channel", required_argument, 0, 'c'}, {"duration", required_argument, 0, 'd'},
                                     {"quiet", no_argument, 0, 'q'},         {"help", no_argument, 0, 'h'},
                                     {"version", no_argument, 0, 'V'},       {0, 0, 0, 0}};
  int c;
  while ((c = getopt_long(argc, argv, "u:o:c:d:qh", lo, NULL)) != -1) {
    switch (c) {
      case 'u': url = optarg; break;
      case 'o': out = optarg; break;
      case 'c':
        if (nch == MAX_CH) {
          fprintf(stderr, "beamrec: --channel: at most %d channels\n", MAX_CH);
          return 2;
        }
        if (!sb_tp_valid_channel(optarg)) {
          fprintf(stderr, "beamrec: --channel '%s': not a valid channel name\n", optarg);
          return 2;
        }
        chans[nch++] = optarg;
        break;
      case 'd': {
        char *end;
        errno = 0;
        duration = strtod(optarg, &end);
        if (errno || *end || !(duration >= 0 && duration <= 1e6)) {
          fprintf(stderr, "beamrec: --duration %s: expected 0..1e6 seconds (0: until a signal)\n", optarg);
          return 2;
        }
        break;
      }
      case 'q': quiet = 1; break;
      case 'h': usage(stdout); return 0;
      case 'V': printf("beamrec (smartbeam) %s\n%s\n", SMARTBEAM_VERSION, SMARTBEAM_VERSION_COMMIT_LINE); return 0;
      default: usage(stderr); return 2;
    }
  }
  if (optind < argc || !url || !out) {
    fprintf(stderr, "beamrec: %s\n", optind < argc ? "unexpected argument" : "--url and --out are required");
    usage(stderr);
    return 2;
  }
  char err[256];
  if (!sb_tp_valid_url(url, err, sizeof err)) {
    fprintf(stderr, "beamrec: %s\n", err);
    return 2;
  }
  if (nch == 0) {
    static const char *def[] = {"BEAM_SENSORS", "BEAM_SAMPLES", "BEAM_CMD", "BEAM_CTRL_STATUS", "BEAM_TRUTH"};
    for (size_t i = 0; i < sizeof def / sizeof def[0]; ++i) chans[nch++] = def[i];
  }
  rec_t r = {0};
  r.log = lcm_eventlog_create(out, "w");
  if (!r.log) {
    fprintf(stderr, "beamrec: cannot write %s: %s\n", out, strerror(errno));
    return 1;
  }
  sb_tp_t *t = sb_tp_create(url, err, sizeof err);
  if (!t) {
    fprintf(stderr, "beamrec: %s: %s\n", url, err);
    lcm_eventlog_destroy(r.log);
    return 1;
  }
  for (int i = 0; i < nch; ++i)
    if (sb_tp_subscribe(t, chans[i], on_message, &r) != 0) {
      fprintf(stderr, "beamrec: %s: cannot subscribe to %s\n", url, chans[i]);
      sb_tp_destroy(t);
      lcm_eventlog_destroy(r.log);
      return 1;
    }
  struct sigaction sa = {.sa_handler = on_signal};
  sigaction(SIGINT, &sa, NULL);
  sigaction(SIGTERM, &sa, NULL);
  const int64_t end_us = duration > 0 ? now_us() + (int64_t)(duration * 1e6) : INT64_MAX;
  int rc = 0;
  while (!g_stop && now_us() < end_us) {
    if (sb_tp_handle(t, 100) < 0) {
      fprintf(stderr, "beamrec: %s: receive failed\n", url);
      rc = 1;
      break;
    }
  }
  sb_tp_stats_t st;
  sb_tp_get_stats(t, &st);
  sb_tp_destroy(t);
  lcm_eventlog_destroy(r.log);
  if (r.write_errors) {
    fprintf(stderr, "beamrec: %s: %lld events could not be written\n", out, (long long)r.write_errors);
    rc = 1;
  }
  if (!quiet)
    fprintf(stderr, "beamrec: %lld events, %lld bytes from %s into %s; lost %lld (fell a ring behind)\n",
            (long long)r.eventnum, (long long)r.bytes, url, out, (long long)st.overruns);
  return rc;
}
