#define _GNU_SOURCE
#include "ctl_io.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <semaphore.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "rt_util.h"
#include "sb_transport.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_controller_status_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"
#include "spsc.h"

#define IN_CAP 64
#define OUT_CAP 64

struct ctl_io {
  ctl_io_config_t cfg;
  char url[256], sensor_ch[64], cmd_ch[64], status_ch[64];
  sb_tp_t *tp;
  pthread_t thread;
  bool thread_started;
  atomic_int stop;
  sem_t in_ready;
  spsc_t inq, outq;
  ctl_in_t in_slots[IN_CAP];
  ctl_out_t out_slots[OUT_CAP];
  ctl_in_t assembling;        /* per-sample: the period being filled */
  uint64_t have_mask;         /* per-sample: samples of `assembling` received (N <= 64) */
  int have_count;
  int64_t next_period;        /* per-sample: lowest period still open */
  _Atomic int64_t rejected_msgs, dropped_samples, duplicate_samples, stale_samples, input_overflow,
      output_overflow;
  uint8_t enc[65536];         /* encode buffer for publishing (this thread only) */
};

static void deliver(ctl_io_t *io, const ctl_in_t *in) {
  if (!spsc_push(&io->inq, in)) {
    atomic_fetch_add(&io->input_overflow, 1);
    return;
  }
  sem_post(&io->in_ready);
}

static void on_batch(const char *channel, const void *data, size_t len, void *user) {
  (void)channel;
  ctl_io_t *io = user;
  smartbeam_sensor_batch_t msg;
  if (smartbeam_sensor_batch_t_decode(data, 0, (int)len, &msg) < 0) {
    atomic_fetch_add(&io->rejected_msgs, 1);
    return;
  }
  const int Np = io->cfg.N * io->cfg.p;
  const bool start = msg.period == -1 && msg.nsamples == 0 && msg.nvalues == 0;
  const bool ok = msg.schema == SMARTBEAM_SENSOR_BATCH_T_SCHEMA &&
                  (start || (msg.period >= 0 && msg.nsamples == io->cfg.N && msg.nchannels == io->cfg.p &&
                             msg.nvalues == Np));
  if (!ok) {
    atomic_fetch_add(&io->rejected_msgs, 1);
  } else {
    ctl_in_t *in = &io->assembling; /* batch mode does not use the assembler: reuse its storage */
    in->period = msg.period;
    in->nvalues = start ? 0 : Np;
    for (int i = 0; i < in->nvalues; ++i) in->y[i] = io->cfg.in_scale * msg.volts[i];
    in->arrival_ns = rt_now_ns();
    deliver(io, in);
  }
  smartbeam_sensor_batch_t_decode_cleanup(&msg);
}

static void on_sample(const char *channel, const void *data, size_t len, void *user) {
  (void)channel;
  ctl_io_t *io = user;
  smartbeam_sensor_sample_t msg;
  if (smartbeam_sensor_sample_t_decode(data, 0, (int)len, &msg) < 0) {
    atomic_fetch_add(&io->rejected_msgs, 1);
    return;
  }
  const int N = io->cfg.N, p = io->cfg.p;
  if (msg.schema != SMARTBEAM_SENSOR_SAMPLE_T_SCHEMA || msg.nchannels != p || msg.sample < 0) {
    atomic_fetch_add(&io->rejected_msgs, 1);
    smartbeam_sensor_sample_t_decode_cleanup(&msg);
    return;
  }
  const int64_t per = msg.sample / N;
  const int j = (int)(msg.sample % N);
  if (per < io->next_period) {
    atomic_fetch_add(per == io->next_period - 1 && io->have_count == 0 ? &io->duplicate_samples : &io->stale_samples, 1);
  } else {
    if (per > io->next_period || io->assembling.period != per) {
      /* a later period started: the open one can never complete */
      if (io->have_count > 0) atomic_fetch_add(&io->dropped_samples, N - io->have_count);
      if (per > io->next_period && io->have_count == 0 && io->next_period > 0)
        atomic_fetch_add(&io->dropped_samples, (per - io->next_period) * N);
      io->assembling.period = per;
      io->have_mask = 0;
      io->have_count = 0;
      io->next_period = per;
    }
    if (io->have_mask & (1ull << j)) {
      atomic_fetch_add(&io->duplicate_samples, 1);
    } else {
      io->have_mask |= 1ull << j;
      io->have_count++;
      for (int c = 0; c < p; ++c) io->assembling.y[j * p + c] = io->cfg.in_scale * msg.volts[c];
      if (io->have_count == N) {
        io->assembling.nvalues = N * p;
        io->assembling.arrival_ns = rt_now_ns();
        deliver(io, &io->assembling);
        io->next_period = per + 1;
        io->have_mask = 0;
        io->have_count = 0;
        io->assembling.period = per + 1;
      }
    }
  }
  smartbeam_sensor_sample_t_decode_cleanup(&msg);
}

static int64_t lost(ctl_io_t *io) {
  sb_tp_stats_t st;
  sb_tp_get_stats(io->tp, &st);
  return st.overruns + st.abandoned;
}

static void publish(ctl_io_t *io, const ctl_out_t *o) {
  smartbeam_actuator_cmd_t cmd = {
      .schema = SMARTBEAM_ACTUATOR_CMD_T_SCHEMA, .utime = rt_utime(), .period = o->period,
      .answers = o->answers, .flags = o->flags, .nchannels = o->m, .volts = (double *)o->out_volts};
  int len = smartbeam_actuator_cmd_t_encode(io->enc, 0, sizeof io->enc, &cmd);
  if (len > 0) sb_tp_publish(io->tp, io->cmd_ch, io->enc, (size_t)len);
  if (!io->status_ch[0]) return;
  smartbeam_controller_status_t st = {
      .schema = SMARTBEAM_CONTROLLER_STATUS_T_SCHEMA, .utime = cmd.utime, .period = o->period,
      .state = o->state, .flags = o->flags, .m = o->m, .sliding = (double *)o->S, .sd = (double *)o->Sd,
      .band = (double *)o->band, .n_star = (int32_t *)o->n_star, .demanded_volts = (double *)o->demanded,
      .periods = o->periods, .rejected = o->rejected + atomic_load(&io->rejected_msgs), .missed = o->missed,
      .saturated = o->saturated, .faults = o->faults, .dropped_samples = atomic_load(&io->dropped_samples),
      .duplicate_samples = atomic_load(&io->duplicate_samples), .lost_messages = lost(io),
      .wake_latency_ns = o->wake_latency_ns,
      .compute_ns = o->compute_ns};
  len = smartbeam_controller_status_t_encode(io->enc, 0, sizeof io->enc, &st);
  if (len > 0) sb_tp_publish(io->tp, io->status_ch, io->enc, (size_t)len);
}

static void drain_outputs(ctl_io_t *io) {
  ctl_out_t o;
  while (spsc_pop(&io->outq, &o)) publish(io, &o);
}

static void *io_thread(void *arg) {
  ctl_io_t *io = arg;
  while (!atomic_load(&io->stop)) {
    if (sb_tp_handle(io->tp, 50) < 0) break;  /* returns on messages, sb_tp_wake or timeout */
    drain_outputs(io);
  }
  drain_outputs(io);
  return NULL;
}

static void copy_str(char *dst, size_t n, const char *src) { snprintf(dst, n, "%s", src ? src : ""); }

ctl_io_t *ctl_io_create(const ctl_io_config_t *cfg, char *err, size_t errlen) {
  ctl_io_t *io = calloc(1, sizeof *io);
  if (!io) {
    snprintf(err, errlen, "out of memory");
    return NULL;
  }
  io->cfg = *cfg;
  copy_str(io->url, sizeof io->url, cfg->url);
  copy_str(io->sensor_ch, sizeof io->sensor_ch, cfg->sensor_channel);
  copy_str(io->cmd_ch, sizeof io->cmd_ch, cfg->cmd_channel);
  copy_str(io->status_ch, sizeof io->status_ch, cfg->status_channel);
  spsc_init(&io->inq, io->in_slots, IN_CAP, sizeof(ctl_in_t));
  spsc_init(&io->outq, io->out_slots, OUT_CAP, sizeof(ctl_out_t));
  if (sem_init(&io->in_ready, 0, 0) != 0) {
    snprintf(err, errlen, "sem_init: %s", strerror(errno));
    free(io);
    return NULL;
  }
  io->tp = sb_tp_create(io->url, err, errlen);
  if (!io->tp) goto fail;
  if (sb_tp_subscribe(io->tp, io->sensor_ch, cfg->per_sample ? on_sample : on_batch, io) != 0) {
    snprintf(err, errlen, "subscribe to \"%s\" failed", io->sensor_ch);
    goto fail;
  }
  const int rc = pthread_create(&io->thread, NULL, io_thread, io);
  if (rc != 0) {
    snprintf(err, errlen, "pthread_create: %s", strerror(rc));
    goto fail;
  }
  io->thread_started = true;
  return io;
fail:
  sb_tp_destroy(io->tp);
  sem_destroy(&io->in_ready);
  free(io);
  return NULL;
}

void ctl_io_destroy(ctl_io_t *io) {
  if (!io) return;
  if (io->thread_started) {
    atomic_store(&io->stop, 1);
    sb_tp_wake(io->tp);
    pthread_join(io->thread, NULL);
  }
  sb_tp_destroy(io->tp);
  sem_destroy(&io->in_ready);
  free(io);
}

int ctl_io_wait_input(ctl_io_t *io, int64_t timeout_ns) {
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);  /* sem_timedwait takes CLOCK_REALTIME */
  const int64_t t = (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec + timeout_ns;
  ts = rt_ts(t);
  if (sem_timedwait(&io->in_ready, &ts) == 0) {
    sem_post(&io->in_ready);  /* the count stays equal to the queued inputs; pop consumes */
    return 1;
  }
  return errno == ETIMEDOUT ? 0 : -1;
}

bool ctl_io_pop_input(ctl_io_t *io, ctl_in_t *in) {
  if (!spsc_pop(&io->inq, in)) return false;
  while (sem_trywait(&io->in_ready) != 0 && errno == EINTR) {
  }
  return true;
}

bool ctl_io_push_output(ctl_io_t *io, const ctl_out_t *out) {
  if (!spsc_push(&io->outq, out)) {
    atomic_fetch_add(&io->output_overflow, 1);
    return false;
  }
  sb_tp_wake(io->tp);
  return true;
}

void ctl_io_get_counters(ctl_io_t *io, ctl_io_counters_t *c) {
  c->rejected_msgs = atomic_load(&io->rejected_msgs);
  c->dropped_samples = atomic_load(&io->dropped_samples);
  c->duplicate_samples = atomic_load(&io->duplicate_samples);
  c->stale_samples = atomic_load(&io->stale_samples);
  c->input_overflow = atomic_load(&io->input_overflow);
  c->output_overflow = atomic_load(&io->output_overflow);
  c->lost_messages = lost(io);
}
