/*
 * beamlog - turns an LCM log (lcm-logger) into CSV files, one per channel, and a summary.json.
 * Messages are recognised by their LCM type fingerprint, not by channel name, so logs of renamed
 * channels (a DAQ's) decode too. Undecodable messages are counted, never fatal.
 *
 * Columns: sensor batches one row per sample (log_utime, period, sample, t_s, y0..), samples
 * (log_utime, sample, t_s, y0..), both followed by the echo of what the actuators held over the
 * period (applied_period, applied_flags, applied_u0..); commands (log_utime, utime, period,
 * answers, flags, source: the publisher's id, unsigned decimal, u0..); controller status (log_utime, period, state, flags, S, Sd, band,
 * demanded, counters, wake_latency_ns, compute_ns, slack_ns, late, echo_mismatch); plant truth
 * (log_utime, period, t_s, tip_w_m, tip_v_m_s, force_n, flags, u0.., applied_period,
 * cmd_margin_ns, x0..: the plant's state at the period's end), and the truth's tip at every sample
 * instant (SCHEMA 3) into CHANNEL_tip.csv (log_utime, period, tip_sample: the index on that grid,
 * t_s, tip_w_m, tip_v_m_s), listed under "fine_tip" in summary.json.
 *
 * usage: beamlog LOGFILE --out DIR
 * Exit status: 0 converted, 1 unreadable or damaged log (the whole events before the damage are
 * converted, and summary.json gives its byte offset) or output directory, 2 bad command line.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <getopt.h>
#include <inttypes.h>
#include <lcm/eventlog.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "beamlog_conv.h"
#include "smartbeam_version.h"

int main(int argc, char **argv) {
  const char *outdir = NULL;
  static const struct option lo[] = {
      {"out", required_argument, 0, 'o'}, {"help", no_argument, 0, 'h'}, {"version", no_argument, 0, 'V'}, {0, 0, 0, 0}};
  int c;
  while ((c = getopt_long(argc, argv, "o:h", lo, NULL)) != -1) {
    if (c == 'o') outdir = optarg;
    else if (c == 'h') {
      printf("Usage: beamlog LOGFILE --out DIR\n"
             "Writes DIR/<channel>.csv for every channel of a smartbeam LCM log (types recognised by\n"
             "fingerprint), DIR/<channel>_tip.csv for a plant truth channel whose messages carry the\n"
             "tip at every sample instant, and DIR/summary.json (messages, undecodable, period gaps and\n"
             "repeats; the fine-grid tip's rows and spacing).\n\n"
             "  -o, --out DIR     output directory (created if missing); required\n"
             "  -h, --help        this text\n"
             "      --version     the version (smartbeam's, with the git commit)\n\n"
             "Exit status: 0 converted, 1 unreadable or damaged log (the whole events before the damage\n"
             "are converted; summary.json gives its byte offset) or output directory, 2 bad command line.\n");
      return 0;
    } else if (c == 'V') {
      printf("beamlog (smartbeam) %s\n%s\n", SMARTBEAM_VERSION, SMARTBEAM_VERSION_COMMIT_LINE);
      return 0;
    } else return 2;
  }
  if (optind != argc - 1 || !outdir) {
    fprintf(stderr, "usage: beamlog LOGFILE --out DIR (see --help)\n");
    return 2;
  }
  const char *path = argv[optind];
  char why[160];
  int64_t bad_at;
  const int64_t whole = beamlog_check_framing(path, &bad_at, why, sizeof why);
  if (whole < 0) {
    fprintf(stderr, "beamlog: %s: cannot open LCM log: %s\n", path, strerror(errno));
    return 1;
  }
  if (bad_at >= 0)
    fprintf(stderr, "beamlog: %s: event at byte %" PRId64 ": %s: converting the %" PRId64 " whole events before it\n",
            path, bad_at, why, whole);
  lcm_eventlog_t *log = lcm_eventlog_create(path, "r");
  if (!log) {
    fprintf(stderr, "beamlog: %s: cannot open LCM log: %s\n", path, strerror(errno));
    return 1;
  }
  beamlog_set_outdir(outdir);
  if (mkdir(outdir, 0755) != 0 && errno != EEXIST) {
    fprintf(stderr, "beamlog: %s: %s\n", outdir, strerror(errno));
    return 1;
  }
  int64_t events = 0;
  lcm_eventlog_event_t *ev;
  while (events < whole && (ev = lcm_eventlog_read_next_event(log))) {
    beamlog_handle(ev);
    events++;
    lcm_eventlog_free_event(ev);
  }
  lcm_eventlog_destroy(log);
  char spath[4096];
  snprintf(spath, sizeof spath, "%s/summary.json", outdir);
  FILE *s = fopen(spath, "w");
  if (!s) {
    fprintf(stderr, "beamlog: %s: %s\n", spath, strerror(errno));
    return 1;
  }
  fprintf(s, "{\n  \"log\": \"%s\",\n  \"events\": %" PRId64 ",\n  \"damaged_at_byte\": ", path, events);
  if (bad_at >= 0) fprintf(s, "%" PRId64, bad_at);
  else fprintf(s, "null");
  fprintf(s, ",\n  \"channels\": {");
  (void)beamlog_close();
  const int nchans = beamlog_nchannels();
  for (int i = 0; i < nchans; ++i) {
    beamlog_channel_t ch;
    beamlog_channel(i, &ch);
    fprintf(s, "%s\n    \"%s\": {\"type\": \"%s\", \"messages\": %" PRId64 ", \"undecodable\": %" PRId64
               ", \"period_gaps\": %" PRId64 ", \"period_repeats\": %" PRId64 "}",
            i ? "," : "", ch.name, ch.type, ch.messages, ch.undecodable, ch.gaps, ch.repeats);
  }
  fprintf(s, "\n  },\n  \"fine_tip\": {");
  for (int i = 0, n = 0; i < nchans; ++i) {
    beamlog_channel_t ch;
    beamlog_channel(i, &ch);
    if (ch.tip_rows <= 0) continue;
    fprintf(s, "%s\n    \"%s\": {\"rows\": %" PRId64 ", \"dt_ns\": %" PRId64 "}", n++ ? "," : "", ch.name, ch.tip_rows,
            ch.tip_dt_ns);
  }
  fprintf(s, "\n  }\n}\n");
  fclose(s);
  printf("beamlog: %" PRId64 " events, %d channels -> %s\n", events, nchans, outdir);
  return bad_at >= 0 ? 1 : 0;
}
