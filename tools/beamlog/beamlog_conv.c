/*
 * beamlog_conv - the conversion behind beamlog (beamlog_conv.h): the framing check, the channels and
 * their CSV files, one event at a time.
 */
#define _GNU_SOURCE
#include "beamlog_conv.h"

#include <errno.h>
#include <inttypes.h>
#include <lcm/eventlog.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_controller_status_t.h"
#include "smartbeam/lcmtypes/smartbeam_plant_truth_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"

/* A big-endian 32-bit word (LCM's byte order, in the log framing and in messages). */
uint32_t beamlog_be32(const uint8_t *p) { return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3]; }

/* Walks the event framing of an LCM log the way LCM's reader does (resync on the magic word,
 * then event number, timestamp, channel length, data length, channel, data) without trusting
 * it: LCM 1.3's reader allocates a declared length + 1 in an int, so a crafted length crashes
 * it. Returns how many events are whole; *bad_at is the byte offset of the first one that is not
 * (-1: none), described in why. */
int64_t beamlog_check_framing(const char *path, int64_t *bad_at, char *why, size_t whylen) {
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
    const int32_t clen = (int32_t)beamlog_be32(h + 16), dlen = (int32_t)beamlog_be32(h + 20);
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
  FILE *tip_csv; /* truth: the tip at every sample instant (CHANNEL_tip.csv), opened at the first
                    message that carries it */
  int64_t tip_rows, tip_dt_ns;
} chan_t;
static chan_t chans[MAX_CH];
static int nchans;
static const char *outdir;

void beamlog_set_outdir(const char *dir) { outdir = dir; }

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

static FILE *open_csv(chan_t *c, const char *suffix) {
  char path[4096], safe[128];
  snprintf(safe, sizeof safe, "%s", c->name);
  for (char *p = safe; *p; ++p)
    if (!((*p >= 'A' && *p <= 'Z') || (*p >= 'a' && *p <= 'z') || (*p >= '0' && *p <= '9') || *p == '_' || *p == '-'))
      *p = '_';
  snprintf(path, sizeof path, "%s/%s%s.csv", outdir, safe, suffix);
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

/* The fine-grid tip of a truth message (SCHEMA 3: the tip at k tau + j tip_dt_ns, j < ntip), one row
 * per instant into CHANNEL_tip.csv: log_utime, period, tip_sample (k ntip + j: the index on the
 * fine grid), t_s (tip_sample tip_dt_ns), tip_w_m, tip_v_m_s. The plant's closing message (FLAG_STOPPED,
 * not a period) and one without the fine tip add none. */
static void write_tip(chan_t *c, int64_t ts, const smartbeam_plant_truth_t *m) {
  if (m->ntip <= 0 || m->tip_dt_ns <= 0 || (m->flags & SMARTBEAM_PLANT_TRUTH_T_FLAG_STOPPED)) return;
  if (!c->tip_csv) {
    c->tip_csv = open_csv(c, "_tip");
    fprintf(c->tip_csv, "log_utime,period,tip_sample,t_s,tip_w_m,tip_v_m_s\n");
    c->tip_dt_ns = m->tip_dt_ns;
  }
  for (int j = 0; j < m->ntip; ++j) {
    const int64_t i = (int64_t)((uint64_t)m->period * (uint64_t)m->ntip + (uint64_t)j);
    fprintf(c->tip_csv, "%" PRId64 ",%" PRId64 ",%" PRId64 ",%.9f,%.17g,%.17g\n", ts, m->period, i,
            (double)i * (double)m->tip_dt_ns * 1e-9, m->tip_w_fine[j], m->tip_v_fine[j]);
  }
  c->tip_rows += m->ntip;
}

/* 1 if the sensor_batch_t in data can hold the nvalues it announces. The generated decoder
 * allocates nvalues doubles, then LCM's coretypes compare 8 * nvalues with the bytes left in an
 * int: a large nvalues wraps past that check and the copy runs off the end of the message. */
static int batch_fits(const void *data, int len) {
  enum { AT = 8 + 2 + 8 + 8 + 8 + 8 + 4 + 2 + 2 }; /* fingerprint, schema .. nchannels */
  if (len < AT + 4) return 0;
  const int32_t n = (int32_t)beamlog_be32((const uint8_t *)data + AT);
  return n >= 0 && (int64_t)n * 8 <= len - (AT + 4);
}

/* A failed decode may leave arrays allocated (the generated decoders allocate each array before
 * reading it): every message starts zeroed and is cleaned up either way. */
void beamlog_handle(const lcm_eventlog_event_t *ev) {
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
        c->csv = open_csv(c, "");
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
        c->csv = open_csv(c, "");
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
        c->csv = open_csv(c, "");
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
        c->csv = open_csv(c, "");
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
        c->csv = open_csv(c, "");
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
      write_tip(c, ts, &m);
      smartbeam_plant_truth_t_decode_cleanup(&m);
      break;
    }
    default:
      break;
  }
}

int beamlog_nchannels(void) { return nchans; }

void beamlog_channel(int i, beamlog_channel_t *out) {
  const chan_t *ch = &chans[i];
  *out = (beamlog_channel_t){.name = ch->name, .type = kind_name[ch->kind], .messages = ch->messages,
                             .undecodable = ch->undecodable, .gaps = ch->gaps, .repeats = ch->repeats,
                             .has_csv = ch->csv != NULL, .tip_rows = ch->tip_rows, .tip_dt_ns = ch->tip_dt_ns};
}

int beamlog_close(void) {
  int rc = 0;
  for (int i = 0; i < nchans; ++i) {
    if (chans[i].csv) {
      if (fclose(chans[i].csv) != 0) rc = -1;
      chans[i].csv = NULL;
    }
    if (chans[i].tip_csv) {
      if (fclose(chans[i].tip_csv) != 0) rc = -1;
      chans[i].tip_csv = NULL;
    }
  }
  return rc;
}

void beamlog_reset(void) {
  (void)beamlog_close();
  memset(chans, 0, sizeof chans);
  nchans = 0;
}
