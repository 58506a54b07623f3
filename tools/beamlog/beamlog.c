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
 * cmd_margin_ns, x0..: the plant's state at the period's end).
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

#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam_version.h"
#include "smartbeam/lcmtypes/smartbeam_controller_status_t.h"
#include "smartbeam/lcmtypes/smartbeam_plant_truth_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"

/* A big-endian 32-bit word (LCM's byte order, in the log framing and in messages). */
static uint32_t be32(const uint8_t *p) { return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3]; }

/* Walks the event framing of an LCM log the way LCM's reader does (resync on the magic word,
 * then event number, timestamp, channel length, data length, channel, data) without trusting
 * it: LCM 1.3's reader allocates a declared length + 1 in an int, so a crafted length crashes
 * it. Returns how many events are whole; *bad_at is the byte offset of the first one that is not
 * (-1: none), described in why. */
static int64_t check_framing(const char *path, int64_t *bad_at, char *why, size_t whylen) {
  *bad_at = -1;
  FILE *f = fopen(path, "rb");
  if (!f) return -1;
  struct stat st;
  if (fstat(fileno(f), &st) != 0) { fclose(f); return -1; }
  const int64_t size = st.st_size;
  int64_t events = 0;
  uint32_t magic = 0;
  int ch;
  while ((ch = fgetc(f)) != EOF) {
    magic = magic << 8 | (uint32_t)ch;
    if (magic != 0xEDA1DA01u) continue;
    const int64_t at = ftell(f) - 4;
    uint8_t h[24];
    if (fread(h, 1, sizeof h, f) != sizeof h) {
      *bad_at = at;
      snprintf(why, whylen, "event header cut off by the end of the file");
      break;
    }
    const int32_t clen = (int32_t)be32(h + 16), dlen = (int32_t)be32(h + 20);
    const int64_t left = size - (at + 28);
    if (clen <= 0 || clen >= 1000) {
      *bad_at = at;
      snprintf(why, whylen, "channel length %" PRId32 " (expected 1..999)", clen);
      break;
    }
    if (dlen < 0 || (int64_t)clen + dlen > left) {
      *bad_at = at;
      snprintf(why, whylen, "data length %" PRId32 " with %" PRId64 " bytes left in the file", dlen, left - clen);
      break;
    }
    if (fseek(f, clen + (long)dlen, SEEK_CUR) != 0) break;
    events++;
    magic = 0;
  }
  fclose(f);
  return events;
}

enum kind { K_UNKNOWN, K_BATCH, K_SAMPLE, K_CMD, K_STATUS, K_TRUTH };
static const char *kind_name[] = {"unknown", "sensor_batch_t", "sensor_sample_t", "actuator_cmd_t",
                                  "controller_status_t", "plant_truth_t"};

#define MAX_CH 64
typedef struct chan {
  char name[128];
  enum kind kind;
  FILE *csv;
  int64_t messages, undecodable, gaps, repeats;
  int64_t last_period;
  int have_period;
  int nstates; /* truth: the state columns of the header */
} chan_t;
static chan_t chans[MAX_CH];
static int nchans;
static const char *outdir;

static enum kind kind_of(const void *data, int len) {
  if (len < 8) return K_UNKNOWN;
  const uint8_t *b = data;
  int64_t h = 0;
  for (int i = 0; i < 8; ++i) h = (int64_t)(((uint64_t)h << 8) | b[i]);
  if (h == __smartbeam_sensor_batch_t_get_hash()) return K_BATCH;
  if (h == __smartbeam_sensor_sample_t_get_hash()) return K_SAMPLE;
  if (h == __smartbeam_actuator_cmd_t_get_hash()) return K_CMD;
  if (h == __smartbeam_controller_status_t_get_hash()) return K_STATUS;
  if (h == __smartbeam_plant_truth_t_get_hash()) return K_TRUTH;
  return K_UNKNOWN;
}

static chan_t *channel(const char *name) {
  for (int i = 0; i < nchans; ++i)
    if (!strcmp(chans[i].name, name)) return &chans[i];
  if (nchans == MAX_CH) return NULL;
  chan_t *c = &chans[nchans++];
  snprintf(c->name, sizeof c->name, "%s", name);
  return c;
}

static FILE *open_csv(chan_t *c) {
  char path[4096], safe[128];
  snprintf(safe, sizeof safe, "%s", c->name);
  for (char *p = safe; *p; ++p)
    if (!((*p >= 'A' && *p <= 'Z') || (*p >= 'a' && *p <= 'z') || (*p >= '0' && *p <= '9') || *p == '_' || *p == '-'))
      *p = '_';
  snprintf(path, sizeof path, "%s/%s.csv", outdir, safe);
  FILE *f = fopen(path, "w");
  if (!f) {
    fprintf(stderr, "beamlog: %s: %s\n", path, strerror(errno));
    exit(1);
  }
  return f;
}

static void cols(FILE *f, const char *prefix, int n) {
  for (int i = 0; i < n; ++i) fprintf(f, ",%s%d", prefix, i);
}
static void vals(FILE *f, const double *v, int n) {
  for (int i = 0; i < n; ++i) fprintf(f, ",%.17g", v[i]);
}

/* The echo of a sensor message: what the actuators held over its period. */
static void echo_cols(FILE *f, int n) {
  fprintf(f, ",applied_period,applied_flags");
  cols(f, "applied_u", n);
}
static void echo_vals(FILE *f, int64_t period, int32_t flags, const double *u, int n) {
  fprintf(f, ",%" PRId64 ",%d", period, flags);
  vals(f, u, n);
}

static void track_period(chan_t *c, int64_t period) {
  if (c->have_period) {
    if (period == c->last_period) c->repeats++;
    else if (period != c->last_period + 1) c->gaps++;
  }
  c->last_period = period;
  c->have_period = 1;
}

/* 1 if the sensor_batch_t in data can hold the nvalues it announces. The generated decoder
 * allocates nvalues doubles, then LCM's coretypes compare 8 * nvalues with the bytes left in an
 * int: a large nvalues wraps past that check and the copy runs off the end of the message. */
static int batch_fits(const void *data, int len) {
  enum { AT = 8 + 2 + 8 + 8 + 8 + 8 + 4 + 2 + 2 }; /* fingerprint, schema .. nchannels */
  if (len < AT + 4) return 0;
  const int32_t n = (int32_t)be32((const uint8_t *)data + AT);
  return n >= 0 && (int64_t)n * 8 <= len - (AT + 4);
}

/* A failed decode may leave arrays allocated (the generated decoders allocate each array before
 * reading it): every message starts zeroed and is cleaned up either way. */
static void handle(const lcm_eventlog_event_t *ev) {
  chan_t *c = channel(ev->channel);
  if (!c) return;
  c->messages++;
  const enum kind k = kind_of(ev->data, ev->datalen);
  if (k == K_UNKNOWN || (c->kind != K_UNKNOWN && c->kind != k)) {
    c->undecodable++;
    return;
  }
  const int64_t ts = ev->timestamp;
  switch (k) {
    case K_BATCH: {
      smartbeam_sensor_batch_t m = {0};
      if (!batch_fits(ev->data, ev->datalen) || smartbeam_sensor_batch_t_decode(ev->data, 0, ev->datalen, &m) < 0) {
        smartbeam_sensor_batch_t_decode_cleanup(&m);
        c->undecodable++;
        return;
      }
      if (m.nsamples == 0 || m.nchannels == 0) {  /* a start request carries no samples */
        smartbeam_sensor_batch_t_decode_cleanup(&m);
        break;
      }
      if (!c->csv) {
        c->kind = k;
        c->csv = open_csv(c);
        fprintf(c->csv, "log_utime,period,sample,t_s");
        cols(c->csv, "y", m.nchannels);
        echo_cols(c->csv, m.nactuators);
        fprintf(c->csv, "\n");
      }
      if (m.period >= 0) track_period(c, m.period);
      for (int j = 0; j < m.nsamples && m.nchannels > 0 && (j + 1) * m.nchannels <= m.nvalues; ++j) {
        fprintf(c->csv, "%" PRId64 ",%" PRId64 ",%" PRId64 ",%.9f", ts, m.period, (int64_t)((uint64_t)m.first_sample + (uint64_t)j),
                ((double)m.t0_ns + (double)j * m.dt_ns) * 1e-9);
        vals(c->csv, m.volts + j * m.nchannels, m.nchannels);
        echo_vals(c->csv, m.applied_period, m.applied_flags, m.applied_volts, m.nactuators);
        fprintf(c->csv, "\n");
      }
      smartbeam_sensor_batch_t_decode_cleanup(&m);
      break;
    }
    case K_SAMPLE: {
      smartbeam_sensor_sample_t m = {0};
      if (smartbeam_sensor_sample_t_decode(ev->data, 0, ev->datalen, &m) < 0) {
        smartbeam_sensor_sample_t_decode_cleanup(&m);
        c->undecodable++;
        return;
      }
      if (!c->csv) {
        c->kind = k;
        c->csv = open_csv(c);
        fprintf(c->csv, "log_utime,sample,t_s");
        cols(c->csv, "y", m.nchannels);
        echo_cols(c->csv, m.nactuators);
        fprintf(c->csv, "\n");
      }
      fprintf(c->csv, "%" PRId64 ",%" PRId64 ",%.9f", ts, m.sample, m.t_ns * 1e-9);
      vals(c->csv, m.volts, m.nchannels);
      echo_vals(c->csv, m.applied_period, m.applied_flags, m.applied_volts, m.nactuators);
      fprintf(c->csv, "\n");
      smartbeam_sensor_sample_t_decode_cleanup(&m);
      break;
    }
    case K_CMD: {
      smartbeam_actuator_cmd_t m = {0};
      if (smartbeam_actuator_cmd_t_decode(ev->data, 0, ev->datalen, &m) < 0) {
        smartbeam_actuator_cmd_t_decode_cleanup(&m);
        c->undecodable++;
        return;
      }
      if (!c->csv) {
        c->kind = k;
        c->csv = open_csv(c);
        fprintf(c->csv, "log_utime,utime,period,answers,flags,source");
        cols(c->csv, "u", m.nchannels);
        fprintf(c->csv, "\n");
      }
      track_period(c, m.period);
      fprintf(c->csv, "%" PRId64 ",%" PRId64 ",%" PRId64 ",%" PRId64 ",%d,%" PRIu64, ts, m.utime, m.period, m.answers,
              m.flags, (uint64_t)m.source);
      vals(c->csv, m.volts, m.nchannels);
      fprintf(c->csv, "\n");
      smartbeam_actuator_cmd_t_decode_cleanup(&m);
      break;
    }
    case K_STATUS: {
      smartbeam_controller_status_t m = {0};
      if (smartbeam_controller_status_t_decode(ev->data, 0, ev->datalen, &m) < 0) {
        smartbeam_controller_status_t_decode_cleanup(&m);
        c->undecodable++;
        return;
      }
      if (!c->csv) {
        c->kind = k;
        c->csv = open_csv(c);
        fprintf(c->csv, "log_utime,period,state,flags");
        cols(c->csv, "S", m.m);
        cols(c->csv, "Sd", m.m);
        cols(c->csv, "band", m.m);
        cols(c->csv, "demanded", m.m);
        fprintf(c->csv, ",periods,rejected,missed,saturated,faults,dropped_samples,duplicate_samples,"
                        "lost_messages,wake_latency_ns,compute_ns,slack_ns,late,echo_mismatch\n");
      }
      track_period(c, m.period);
      fprintf(c->csv, "%" PRId64 ",%" PRId64 ",%d,%d", ts, m.period, m.state, m.flags);
      vals(c->csv, m.sliding, m.m);
      vals(c->csv, m.sd, m.m);
      vals(c->csv, m.band, m.m);
      vals(c->csv, m.demanded_volts, m.m);
      fprintf(c->csv, ",%" PRId64 ",%" PRId64 ",%" PRId64 ",%" PRId64 ",%" PRId64 ",%" PRId64 ",%" PRId64 ",%" PRId64
                      ",%d,%d,%d,%" PRId64 ",%" PRId64 "\n",
              m.periods, m.rejected, m.missed, m.saturated, m.faults, m.dropped_samples, m.duplicate_samples,
              m.lost_messages, m.wake_latency_ns, m.compute_ns, m.slack_ns, m.late, m.echo_mismatch);
      smartbeam_controller_status_t_decode_cleanup(&m);
      break;
    }
    case K_TRUTH: {
      smartbeam_plant_truth_t m = {0};
      if (smartbeam_plant_truth_t_decode(ev->data, 0, ev->datalen, &m) < 0) {
        smartbeam_plant_truth_t_decode_cleanup(&m);
        c->undecodable++;
        return;
      }
      if (!c->csv) {
        c->kind = k;
        c->csv = open_csv(c);
        fprintf(c->csv, "log_utime,period,t_s,tip_w_m,tip_v_m_s,force_n,flags");
        cols(c->csv, "u", m.m);
        fprintf(c->csv, ",applied_period,cmd_margin_ns");
        cols(c->csv, "x", m.nstates);
        fputc('\n', c->csv);
        c->nstates = m.nstates;
      }
      track_period(c, m.period);
      fprintf(c->csv, "%" PRId64 ",%" PRId64 ",%.9f,%.17g,%.17g,%.17g,%d", ts, m.period, m.t, m.tip_w, m.tip_v, m.force,
              m.flags);
      vals(c->csv, m.applied_volts, m.m);
      fprintf(c->csv, ",%" PRId64 ",%d", m.applied_period, m.cmd_margin_ns);
      /* the plant's state at the period's end, as many columns as the header has (a message with
       * another count is a different plant: its extra values dropped, missing ones empty) */
      for (int i = 0; i < c->nstates; ++i)
        if (i < m.nstates) fprintf(c->csv, ",%.17g", m.state[i]);
        else fputc(',', c->csv);
      fputc('\n', c->csv);
      smartbeam_plant_truth_t_decode_cleanup(&m);
      break;
    }
    default:
      break;
  }
}

int main(int argc, char **argv) {
  static const struct option lo[] = {
      {"out", required_argument, 0, 'o'}, {"help", no_argument, 0, 'h'}, {"version", no_argument, 0, 'V'}, {0, 0, 0, 0}};
  int c;
  while ((c = getopt_long(argc, argv, "o:h", lo, NULL)) != -1) {
    if (c == 'o') outdir = optarg;
    else if (c == 'h') {
      printf("Usage: beamlog LOGFILE --out DIR\n"
             "Writes DIR/<channel>.csv for every channel of a smartbeam LCM log (types recognised by\n"
             "fingerprint) and DIR/summary.json (messages, undecodable, period gaps and repeats).\n\n"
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
  const int64_t whole = check_framing(path, &bad_at, why, sizeof why);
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
  if (mkdir(outdir, 0755) != 0 && errno != EEXIST) {
    fprintf(stderr, "beamlog: %s: %s\n", outdir, strerror(errno));
    return 1;
  }
  int64_t events = 0;
  lcm_eventlog_event_t *ev;
  while (events < whole && (ev = lcm_eventlog_read_next_event(log))) {
    handle(ev);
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
  for (int i = 0; i < nchans; ++i) {
    chan_t *ch = &chans[i];
    if (ch->csv) fclose(ch->csv);
    fprintf(s, "%s\n    \"%s\": {\"type\": \"%s\", \"messages\": %" PRId64 ", \"undecodable\": %" PRId64
               ", \"period_gaps\": %" PRId64 ", \"period_repeats\": %" PRId64 "}",
            i ? "," : "", ch->name, kind_name[ch->kind], ch->messages, ch->undecodable, ch->gaps, ch->repeats);
  }
  fprintf(s, "\n  }\n}\n");
  fclose(s);
  printf("beamlog: %" PRId64 " events, %d channels -> %s\n", events, nchans, outdir);
  return bad_at >= 0 ? 1 : 0;
}
