/* tap.c - see tap.h. */
#define _GNU_SOURCE
#include "tap.h"

#include <errno.h>
#include <getopt.h>
#include <sched.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sb_rt.h"
#include "smartbeam_version.h"

#define CHECK_NS 20000000LL /* the source's health every 20 ms, as the loop's I/O threads check it */

static volatile sig_atomic_t g_stop;
static void on_signal(int s) { g_stop = s; }

void beamlog_tap_init(tap_t *t, const char *prog) {
  memset(t, 0, sizeof *t);
  t->prog = prog;
}

static int parse_duration(const char *prog, const char *arg, double *out) {
  char *end;
  errno = 0;
  const double v = strtod(arg, &end);
  if (errno || end == arg || *end || !(v >= 0 && v <= 1e6)) {
    fprintf(stderr, "%s: --duration %s: expected 0..1e6 seconds (0: until a signal)\n", prog, arg);
    return -1;
  }
  *out = v;
  return 1;
}

static int add_channel(tap_t *t, const char *name) {
  if (t->nch == TAP_MAX_CH) {
    fprintf(stderr, "%s: --channel: at most %d channels\n", t->prog, TAP_MAX_CH);
    return -1;
  }
  if (!sb_tp_valid_channel(name)) {
    fprintf(stderr, "%s: --channel '%s': not a valid channel name (1..63 characters of [A-Za-z0-9_.-/])\n", t->prog,
            name);
    return -1;
  }
  for (int i = 0; i < t->nch; ++i)
    if (!strcmp(t->ch[i].name, name)) {
      fprintf(stderr, "%s: --channel %s given twice\n", t->prog, name);
      return -1;
    }
  t->ch[t->nch++] = (tap_chan_t){.name = name, .tap = t};
  return 1;
}

/* One getopt_long result that is not the program's own: -1 to go on, else the exit status. */
static int tap_option(tap_t *t, int code, const char *arg, void (*usage)(FILE *)) {
  switch (code) {
    case 'c': return add_channel(t, arg) > 0 ? -1 : 2;
    case 'd': return parse_duration(t->prog, arg, &t->duration_s) > 0 ? -1 : 2;
    case 'i': t->idle = 1; return -1;
    case 'q': t->quiet = 1; return -1;
    case 'h': usage(stdout); return 0;
    case 'V': printf("%s (smartbeam) %s\n%s\n", t->prog, SMARTBEAM_VERSION, SMARTBEAM_VERSION_COMMIT_LINE); return 0;
    default: usage(stderr); return 2;
  }
}

int beamlog_tap_parse(tap_t *t, int argc, char **argv, const tap_arg_t own[2], void (*usage)(FILE *)) {
  const struct option lo[] = {{own[0].name, required_argument, 0, own[0].letter},
                              {own[1].name, required_argument, 0, own[1].letter},
                              {"channel", required_argument, 0, 'c'},
                              {"duration", required_argument, 0, 'd'},
                              {"idle", no_argument, 0, 'i'},
                              {"quiet", no_argument, 0, 'q'},
                              {"help", no_argument, 0, 'h'},
                              {"version", no_argument, 0, 'V'},
                              {0, 0, 0, 0}};
  char shortopts[32];
  snprintf(shortopts, sizeof shortopts, "%c:%c:c:d:iqh", own[0].letter, own[1].letter);
  int c;
  while ((c = getopt_long(argc, argv, shortopts, lo, NULL)) != -1) {
    if (c == own[0].letter) *own[0].value = optarg;
    else if (c == own[1].letter) *own[1].value = optarg;
    else {
      const int st = tap_option(t, c, optarg, usage);
      if (st >= 0) return st;
    }
  }
  if (optind < argc) {
    fprintf(stderr, "%s: unexpected argument \"%s\" (see --help)\n", t->prog, argv[optind]);
    return 2;
  }
  if (!*own[0].value || !*own[1].value) {
    fprintf(stderr, "%s: --%s and --%s are required (see --help)\n", t->prog, own[0].name, own[1].name);
    return 2;
  }
  return -1;
}

static void on_message(const char *channel, const void *data, size_t len, void *user) {
  tap_chan_t *c = user;
  if (c->tap->sink(channel, data, len, c->tap->sink_user) != 0) {
    c->failed++;
    return;
  }
  c->messages++;
  c->bytes += (int64_t)len;
}

int beamlog_tap_run(tap_t *t, const char *url, tap_sink_t sink, void *user) {
  static const char *def[] = {"BEAM_SENSORS", "BEAM_SAMPLES", "BEAM_CMD", "BEAM_CTRL_STATUS", "BEAM_TRUTH"};
  if (t->nch == 0)
    for (size_t i = 0; i < sizeof def / sizeof def[0]; ++i) add_channel(t, def[i]);
  t->sink = sink;
  t->sink_user = user;
  const struct sched_param idle = {.sched_priority = 0};
  if (t->idle && sched_setscheduler(0, SCHED_IDLE, &idle) != 0)
    fprintf(stderr, "%s: warning: --idle: sched_setscheduler(SCHED_IDLE): %s\n", t->prog, strerror(errno));
  char err[320];
  sb_tp_t *tp = sb_tp_create(url, err, sizeof err);
  if (!tp) {
    fprintf(stderr, "%s: %s\n", t->prog, err);
    return 1;
  }
  for (int i = 0; i < t->nch; ++i)
    if (sb_tp_subscribe(tp, t->ch[i].name, on_message, &t->ch[i]) != 0) {
      fprintf(stderr, "%s: %s: cannot subscribe to %s (the segment's channel table is full?)\n", t->prog, url,
              t->ch[i].name);
      sb_tp_destroy(tp);
      return 1;
    }
  t->started = 1;
  g_stop = 0;
  struct sigaction sa = {.sa_handler = on_signal}; /* no SA_RESTART: a wait ends at the signal */
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, NULL);
  sigaction(SIGTERM, &sa, NULL);
  sigaction(SIGHUP, &sa, NULL);
  signal(SIGPIPE, SIG_IGN); /* stderr on a pipe whose reader is gone: the write fails instead */
  if (!t->quiet) {
    fprintf(stderr, "%s: reading %d channel%s of %s (", t->prog, t->nch, t->nch == 1 ? "" : "s", url);
    for (int i = 0; i < t->nch; ++i) fprintf(stderr, "%s%s", i ? ", " : "", t->ch[i].name);
    fprintf(stderr, ")%s\n", t->idle ? ", SCHED_IDLE" : "");
  }
  const int64_t t0 = sb_rt_now_ns();
  const int64_t end = t->duration_s > 0 ? t0 + (int64_t)(t->duration_s * 1e9) : INT64_MAX;
  int64_t next_check = t0 + CHECK_NS;
  int rc = 0;
  while (!g_stop) {
    const int64_t now = sb_rt_now_ns();
    if (now >= end) break;
    if (now >= next_check) {
      next_check = now + CHECK_NS;
      const int h = sb_tp_check(tp, err, sizeof err);
      if (h > 0) fprintf(stderr, "%s: warning: %s\n", t->prog, err);
      if (h < 0) {
        fprintf(stderr, "%s: source lost: %s: stopped\n", t->prog, err);
        rc = 3;
        break;
      }
    }
    const int64_t until = next_check < end ? next_check : end;
    if (sb_tp_handle_ns(tp, until - now) < 0) {
      fprintf(stderr, "%s: %s: receive failed\n", t->prog, url);
      rc = 1;
      break;
    }
  }
  if (rc == 0) sb_tp_handle(tp, 0); /* what was published before the stop */
  for (int i = 0; i < t->nch; ++i) t->ch[i].lost = sb_tp_channel_lost(tp, t->ch[i].name);
  sb_tp_get_stats(tp, &t->stats);
  sb_tp_destroy(tp);
  return rc;
}

void beamlog_tap_report(const tap_t *t, FILE *f, const char *verb, const char *route) {
  int64_t n = 0, bytes = 0, failed = 0, lost = 0;
  for (int i = 0; i < t->nch; ++i) {
    const tap_chan_t *c = &t->ch[i];
    fprintf(f, "%s: %s: %lld %s, %lld dropped (%lld lost on the source, %lld not %s), %lld bytes\n", t->prog, c->name,
            (long long)c->messages, verb, (long long)(c->lost + c->failed), (long long)c->lost, (long long)c->failed,
            verb, (long long)c->bytes);
    n += c->messages;
    bytes += c->bytes;
    failed += c->failed;
    lost += c->lost;
  }
  fprintf(f, "%s: total: %lld %s, %lld dropped (%lld lost on the source: %lld a ring behind, %lld abandoned by a "
             "writer that died; %lld not %s), %lld bytes, %s",
          t->prog, (long long)n, verb, (long long)(lost + failed), (long long)lost, (long long)t->stats.overruns,
          (long long)t->stats.abandoned, (long long)failed, verb, (long long)bytes, route);
  if (t->stats.corrupt) fprintf(f, "; %lld inconsistent ring words skipped", (long long)t->stats.corrupt);
  fputc('\n', f);
}
