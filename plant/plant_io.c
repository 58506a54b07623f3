#define _GNU_SOURCE
#include "plant_io.h"

#include "rt_util.h"
#include "sb_wire.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <semaphore.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <time.h>

#include "sb_ring.h"
#include "sb_transport.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"

#define CMD_SLOTS 64

typedef struct out_head {
  int32_t channel;
  uint32_t len;
} out_head_t;

struct plant_io {
  plant_io_config_t cfg;
  char url[256], cmd_ch[64];
  char channels[PLANT_IO_MAX_CHANNELS][64];
  int nchannels;
  sb_tp_t *tp;
  sb_tp_t *pub_tp;         /* direct_publish: the publishing thread's own instance */
  sb_tp_t *rx_tp;          /* direct_receive: the loop's own receiving instance */
  pthread_t thread;
  bool thread_started, sem_ok;
  atomic_int stop;
  sem_t cmd_ready;
  sb_ring_t cmdq, outq;
  plant_cmd_t cmd_slots[CMD_SLOTS];
  unsigned char *out_slots;
  size_t out_slot_size;
  int64_t last_publish_ns; /* I/O thread only */
  int64_t next_cmd_ns;     /* I/O thread only: the last command's arrival + period_ns (0: none) */
  _Atomic int64_t received, rejected, in_overflow, out_overflow, published, publish_errors;
  _Atomic int lost;        /* the transport's health: 0 healthy, 1 the reason being written, 2 lost */
  char lost_why[320];
};

#define CHECK_NS 20000000 /* the transport's health every 20 ms */

int plant_io_decode_cmd(const void *data, size_t len, int m, plant_cmd_t *cmd) {
  if (m < 0 || m > PLANT_MAX_M || len > 65536) return -1;
  sb_wire_cmd_t h;
  double volts[PLANT_MAX_M];
  if (sb_wire_decode_cmd(data, len, &h, volts, PLANT_MAX_M) != 0) return -1; /* no allocation */
  bool ok = h.schema == SMARTBEAM_ACTUATOR_CMD_T_SCHEMA && h.source != 0 && h.nchannels == m && h.period >= 0 &&
            h.answers >= -1;
  for (int i = 0; ok && i < h.nchannels; ++i) ok = isfinite(volts[i]);
  if (!ok) return -1;
  *cmd = (plant_cmd_t){.source = (uint64_t)h.source, .period = h.period, .answers = h.answers, .flags = h.flags,
                       .n = h.nchannels};
  for (int i = 0; i < h.nchannels; ++i) cmd->volts[i] = volts[i];
  return 0;
}

static void on_cmd(const char *channel, const void *data, size_t len, void *user) {
  (void)channel;
  plant_io_t *io = user;
  const int64_t arrival = rt_now_ns();
  plant_cmd_t c;
  if (plant_io_decode_cmd(data, len, io->cfg.m, &c) != 0) {
    atomic_fetch_add(&io->rejected, 1);
    return;
  }
  c.arrival_ns = arrival;
  if (io->cfg.period_ns > 0) io->next_cmd_ns = arrival + io->cfg.period_ns;
  if (sb_ring_push(&io->cmdq, &c)) {
    atomic_fetch_add(&io->received, 1);
    if (!io->rx_tp) sem_post(&io->cmd_ready); /* direct: the reader is the loop itself */
  } else {
    atomic_fetch_add(&io->in_overflow, 1);
  }
}

static void drain_outputs(plant_io_t *io) {
  const void *s;
  while ((s = sb_ring_peek(&io->outq)) != NULL) {
    const out_head_t *h = s;
    if (io->cfg.min_gap_ns > 0) rt_sleep_until(io->last_publish_ns + io->cfg.min_gap_ns, NULL);
    io->last_publish_ns = rt_now_ns();
    if (h->channel >= 0 && h->channel < io->nchannels &&
        sb_tp_publish(io->tp, io->channels[h->channel], (const unsigned char *)s + sizeof *h, h->len) == 0) {
      atomic_fetch_add(&io->published, 1);
    }
    else
      atomic_fetch_add(&io->publish_errors, 1);
    sb_ring_release(&io->outq);
    /* a plant that does not wait (lockstep, the controller gone or shut down) keeps this ring
       full for as long as it runs: take the commands that came meanwhile (never waiting), or a
       controller that comes back would not be heard before the end of the run */
    (void)sb_tp_handle_ns(io->tp, 0);
  }
}

/* Both instances' health: a lost one ends the run (the loop's stop flag; a waiting loop is
 * woken); inconsistent words skipped are said on stderr (this thread prints, never the loop). */
static void check_transport(plant_io_t *io) {
  sb_tp_t *const tps[3] = {io->tp, io->pub_tp, io->rx_tp};
  if (sb_tp_check_set(tps, 3, "beamsim", &io->lost, io->lost_why, sizeof io->lost_why)) {
    if (io->cfg.stop_flag) *io->cfg.stop_flag = 1;
    sem_post(&io->cmd_ready);
  }
}

bool plant_io_lost(plant_io_t *io, char *why, size_t n) {
  if (!io) return false;
  if (atomic_load(&io->lost) == 0) check_transport(io); /* what happened since the thread's last look */
  while (atomic_load(&io->lost) == 1) sched_yield(); /* the other thread is writing the reason */
  if (atomic_load(&io->lost) != 2) return false;
  (void)snprintf(why, n, "%s", io->lost_why);
  return true;
}

static void *io_thread(void *arg) {
  plant_io_t *io = arg;
  /* the default 50 us timer slack would stretch every publish gap; nothing to do if refused */
  (void)prctl(PR_SET_TIMERSLACK, 1000UL, 0UL, 0UL, 0UL);
  int64_t next_tick = rt_now_ns() + 1000000000, next_check = 0;
  while (!atomic_load(&io->stop)) {
    if (rt_now_ns() >= next_check) {
      check_transport(io);
      next_check = rt_now_ns() + CHECK_NS;
    }
    drain_outputs(io);
    /* returns on a message, on sb_tp_wake (something to publish) or after 50 ms; near the next
       command after a short step */
    const int64_t wait = rt_wait_step(rt_now_ns(), io->next_cmd_ns, io->cfg.period_ns, 50000000);
    if (sb_tp_handle_ns(io->tp, wait) < 0) {
      const struct timespec nap = {.tv_sec = 0, .tv_nsec = 1000000}; /* provider error: do not spin */
      nanosleep(&nap, NULL);
    }
    const int64_t now = rt_now_ns();
    if (io->cfg.tick && now >= next_tick) {
      io->cfg.tick(io->cfg.tick_user);
      next_tick = now + 1000000000;
    }
  }
  drain_outputs(io);
  return NULL;
}

static void copy_str(char *dst, size_t n, const char *src) { (void)snprintf(dst, n, "%s", src ? src : ""); }

plant_io_t *plant_io_create(const plant_io_config_t *cfg, char *err, size_t errlen) {
  plant_io_t *io = calloc(1, sizeof *io);
  if (!io) {
    (void)snprintf(err, errlen, "out of memory");
    return NULL;
  }
  io->cfg = *cfg;
  copy_str(io->url, sizeof io->url, cfg->url);
  copy_str(io->cmd_ch, sizeof io->cmd_ch, cfg->cmd_channel);
  size_t cap = 16;
  while (cap < cfg->out_slots) cap *= 2;
  io->out_slot_size = (sizeof(out_head_t) + cfg->max_msg_bytes + 7) & ~(size_t)7;
  io->out_slots = calloc(cap, io->out_slot_size);
  if (!io->out_slots) {
    (void)snprintf(err, errlen, "out of memory (%zu x %zu bytes for the output ring)", cap, io->out_slot_size);
    free(io);
    return NULL;
  }
  sb_ring_init(&io->outq, io->out_slots, cap, io->out_slot_size);
  sb_ring_init(&io->cmdq, io->cmd_slots, CMD_SLOTS, sizeof(plant_cmd_t));
  if (sem_init(&io->cmd_ready, 0, 0) != 0) {
    (void)snprintf(err, errlen, "sem_init: %s", strerror(errno));
    goto fail;
  }
  io->sem_ok = true;
  char why[256];
  io->tp = sb_tp_create(io->url, why, sizeof why);
  if (!io->tp) {
    (void)snprintf(err, errlen, "transport %s: %s", io->url, why);
    goto fail;
  }
  if (cfg->direct_publish) {
    io->pub_tp = sb_tp_create(io->url, why, sizeof why);
    if (!io->pub_tp) {
      (void)snprintf(err, errlen, "transport %s (publishing instance): %s", io->url, why);
      goto fail;
    }
  }
  if (cfg->direct_receive && io->cmd_ch[0]) {
    io->rx_tp = sb_tp_create(io->url, why, sizeof why);
    if (!io->rx_tp) {
      (void)snprintf(err, errlen, "transport %s (receiving instance): %s", io->url, why);
      goto fail;
    }
    sb_tp_set_spin_ns(io->rx_tp, cfg->spin_ns);
  }
  if (io->cmd_ch[0] && sb_tp_subscribe(io->rx_tp ? io->rx_tp : io->tp, io->cmd_ch, on_cmd, io) != 0) {
    (void)snprintf(err, errlen, "subscribing to \"%s\" on %s failed", io->cmd_ch, io->url);
    goto fail;
  }
  /* SIGINT and SIGTERM go to the simulation loop, whose waits they interrupt, not to this thread */
  sigset_t block, old;
  sigemptyset(&block);
  sigaddset(&block, SIGINT);
  sigaddset(&block, SIGTERM);
  int rc = pthread_sigmask(SIG_BLOCK, &block, &old);
  if (rc != 0) {
    (void)snprintf(err, errlen, "pthread_sigmask: %s", strerror(rc));
    goto fail;
  }
  rc = pthread_create(&io->thread, NULL, io_thread, io);
  const int rc2 = pthread_sigmask(SIG_SETMASK, &old, NULL);
  if (rc == 0 && rc2 != 0) { /* the thread runs, but this one would miss the signals */
    io->thread_started = true;
    (void)snprintf(err, errlen, "pthread_sigmask: %s", strerror(rc2));
    goto fail;
  }
  if (rc != 0) {
    (void)snprintf(err, errlen, "pthread_create: %s", strerror(rc));
    goto fail;
  }
  io->thread_started = true;
  return io;
fail:
  plant_io_destroy(io);
  return NULL;
}

void plant_io_destroy(plant_io_t *io) {
  if (!io) return;
  if (io->thread_started) {
    atomic_store(&io->stop, 1);
    sb_tp_wake(io->tp);
    pthread_join(io->thread, NULL);
  }
  if (io->tp) sb_tp_destroy(io->tp);
  if (io->pub_tp) sb_tp_destroy(io->pub_tp);
  if (io->rx_tp) sb_tp_destroy(io->rx_tp);
  if (io->sem_ok) sem_destroy(&io->cmd_ready);
  free(io->out_slots);
  free(io);
}

int plant_io_add_channel(plant_io_t *io, const char *name) {
  if (io->nchannels >= PLANT_IO_MAX_CHANNELS || !name || !name[0] || strlen(name) >= sizeof io->channels[0]) return -1;
  copy_str(io->channels[io->nchannels], sizeof io->channels[0], name);
  return io->nchannels++;
}

bool plant_io_publish(plant_io_t *io, int channel, const void *data, size_t len, int64_t wait_ns) {
  if (len > io->cfg.max_msg_bytes) {
    atomic_fetch_add(&io->out_overflow, 1);
    return false;
  }
  if (io->pub_tp) { /* direct: no ring, no wake-up of the I/O thread */
    if (channel >= 0 && channel < io->nchannels && sb_tp_publish(io->pub_tp, io->channels[channel], data, len) == 0) {
      atomic_fetch_add(&io->published, 1);
      return true;
    }
    atomic_fetch_add(&io->publish_errors, 1);
    return false;
  }
  void *slot = sb_ring_claim(&io->outq);
  if (!slot && wait_ns > 0) {
    const int64_t deadline = rt_now_ns() + wait_ns;
    const struct timespec nap = {.tv_sec = 0, .tv_nsec = 20000};
    while (!slot && rt_now_ns() < deadline) {
      nanosleep(&nap, NULL);
      slot = sb_ring_claim(&io->outq);
    }
  }
  if (!slot) {
    atomic_fetch_add(&io->out_overflow, 1);
    return false;
  }
  out_head_t *h = slot;
  h->channel = channel;
  h->len = (uint32_t)len;
  memcpy((unsigned char *)slot + sizeof *h, data, len);
  sb_ring_commit(&io->outq);
  sb_tp_wake(io->tp);
  return true;
}

int plant_io_wait_cmd(plant_io_t *io, int64_t timeout_ns) {
  if (timeout_ns < 0) timeout_ns = 0;
  if (io->rx_tp) { /* direct: until a command is queued, the timeout passes or a stop is asked */
    const int64_t deadline = rt_now_ns() + timeout_ns;
    for (;;) {
      if (!sb_ring_empty(&io->cmdq)) return 1;
      if (io->cfg.stop_flag && *io->cfg.stop_flag) return -1;
      const int64_t left = deadline - rt_now_ns();
      if (left <= 0) return 0;
      if (sb_tp_handle_ns(io->rx_tp, left) < 0) return -1;
    }
  }
  const struct timespec ts = rt_ts(rt_now_ns() + timeout_ns);
  if (sem_clockwait(&io->cmd_ready, CLOCK_MONOTONIC, &ts) == 0) {
    sem_post(&io->cmd_ready); /* the count stays equal to the queued commands; pop consumes */
    return 1;
  }
  return errno == ETIMEDOUT ? 0 : -1;
}

bool plant_io_pop_cmd(plant_io_t *io, plant_cmd_t *cmd) {
  if (io->rx_tp) {
    if (sb_ring_empty(&io->cmdq)) (void)sb_tp_handle_ns(io->rx_tp, 0);
    return sb_ring_pop(&io->cmdq, cmd);
  }
  if (!sb_ring_pop(&io->cmdq, cmd)) return false;
  while (sem_trywait(&io->cmd_ready) != 0 && errno == EINTR) {
  }
  return true;
}

bool plant_io_flush(plant_io_t *io, int64_t timeout_ns) {
  const int64_t deadline = rt_now_ns() + timeout_ns;
  const struct timespec nap = {.tv_sec = 0, .tv_nsec = 200000};
  for (;;) {
    const size_t h = atomic_load_explicit(&io->outq.head, memory_order_acquire);
    const size_t t = atomic_load_explicit(&io->outq.tail, memory_order_acquire);
    if (h == t) return true;
    if (rt_now_ns() >= deadline) return false;
    nanosleep(&nap, NULL);
  }
}

void plant_io_get_counters(plant_io_t *io, plant_io_counters_t *c) {
  c->received = atomic_load(&io->received);
  c->rejected = atomic_load(&io->rejected);
  c->in_overflow = atomic_load(&io->in_overflow);
  c->out_overflow = atomic_load(&io->out_overflow);
  c->published = atomic_load(&io->published);
  c->publish_errors = atomic_load(&io->publish_errors);
}
