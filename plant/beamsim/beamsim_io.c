#define _GNU_SOURCE
#include "beamsim_io.h"

#include "sb_rt.h"
#include "sb_io.h"
#include "sb_wire.h"

#include <math.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sb_ring.h"
#include "sb_transport.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"

#define CMD_SLOTS 64

typedef struct out_head {
  int32_t channel;
  uint32_t len;
} out_head_t;

struct beamsim_io {
  sb_tp_io_t base;            /* the thread, the rings, the transports (tp[0] this thread's) and their health */
  beamsim_io_config_t cfg;
  char url[256], cmd_ch[64];
  char channels[BEAMSIM_IO_MAX_CHANNELS][64];
  int nchannels;
  sb_tp_t *pub_tp;         /* direct_publish: the publishing thread's own instance (base.tp[1]) */
  sb_tp_t *rx_tp;          /* direct_receive: the loop's own receiving instance (base.tp[2]) */
  beamsim_cmd_t cmd_slots[CMD_SLOTS];
  unsigned char *out_slots;
  size_t out_slot_size;
  int64_t last_publish_ns; /* I/O thread only */
  _Atomic int64_t next_cmd_ns; /* the last command's arrival + period (0: none): written where the commands
                                  are received (this thread, or the loop on the direct path) */
  _Atomic int64_t received, rejected, in_overflow, out_overflow, published, publish_errors;
};

int beamsim_io_decode_cmd(const void *data, size_t len, int m, beamsim_cmd_t *cmd) {
  if (m < 0 || m > PLANT_MAX_M || len > 65536) return -1;
  sb_wire_cmd_t h;
  double volts[PLANT_MAX_M];
  if (sb_wire_decode_cmd(data, len, &h, volts, PLANT_MAX_M) != 0) return -1; /* no allocation */
  bool ok = h.schema == SMARTBEAM_ACTUATOR_CMD_T_SCHEMA && h.source != 0 && h.nchannels == m && h.period >= 0 &&
            h.answers >= -1;
  for (int i = 0; ok && i < h.nchannels; ++i) ok = isfinite(volts[i]);
  if (!ok) return -1;
  *cmd = (beamsim_cmd_t){.source = (uint64_t)h.source, .period = h.period, .answers = h.answers, .flags = h.flags,
                       .n = h.nchannels};
  for (int i = 0; i < h.nchannels; ++i) cmd->volts[i] = volts[i];
  return 0;
}

static void on_cmd(const char *channel, const void *data, size_t len, void *user) {
  (void)channel;
  beamsim_io_t *io = user;
  const int64_t arrival = sb_rt_now_ns();
  beamsim_cmd_t c;
  if (beamsim_io_decode_cmd(data, len, io->cfg.m, &c) != 0) {
    atomic_fetch_add(&io->rejected, 1);
    return;
  }
  c.arrival_ns = arrival;
  if (io->cfg.period_ns > 0) atomic_store_explicit(&io->next_cmd_ns, arrival + io->cfg.period_ns, memory_order_relaxed);
  void *slot = sb_tp_io_inbox_claim(&io->base);
  if (!slot) {
    atomic_fetch_add(&io->in_overflow, 1);
    return;
  }
  memcpy(slot, &c, sizeof c);
  sb_tp_io_inbox_commit(&io->base);
  atomic_fetch_add(&io->received, 1);
}

static void drain_outputs(beamsim_io_t *io) {
  const void *s;
  while ((s = sb_ring_peek(&io->base.outq)) != NULL) {
    const out_head_t *h = s;
    if (io->cfg.min_gap_ns > 0) sb_rt_sleep_until(io->last_publish_ns + io->cfg.min_gap_ns, NULL);
    io->last_publish_ns = sb_rt_now_ns();
    if (h->channel >= 0 && h->channel < io->nchannels &&
        sb_tp_publish(io->base.tp[0], io->channels[h->channel], (const unsigned char *)s + sizeof *h, h->len) == 0) {
      atomic_fetch_add(&io->published, 1);
    } else {
      atomic_fetch_add(&io->publish_errors, 1);
    }
    sb_ring_release(&io->base.outq);
    /* a plant that does not wait (lockstep, the controller gone or shut down) keeps this ring
       full for as long as it runs: take the commands that came meanwhile (never waiting), or a
       controller that comes back would not be heard before the end of the run */
    (void)sb_tp_handle_ns(io->base.tp[0], 0);
  }
}

bool beamsim_io_lost(beamsim_io_t *io, char *why, size_t n) { return io && sb_tp_io_lost(&io->base, why, n); }

/* Publishes what the loop queued, takes the commands, watches the transports (sb_tp_io_check: a lost
 * one ends the run; this thread prints, never the loop) and calls `tick` about once a second. */
static void *io_thread(void *arg) {
  beamsim_io_t *io = arg;
  int64_t next_tick = sb_rt_now_ns() + 1000000000;
  while (!sb_tp_io_stopping(&io->base)) {
    (void)sb_tp_io_check(&io->base, sb_rt_now_ns(), false);
    drain_outputs(io);
    /* returns on a message, on sb_tp_wake (something to publish) or after 50 ms; near the next
       command after a short step */
    const int64_t next_cmd = atomic_load_explicit(&io->next_cmd_ns, memory_order_relaxed);
    const int64_t wait = sb_rt_wait_step(sb_rt_now_ns(), next_cmd, io->cfg.period_ns, 50000000);
    if (sb_tp_handle_ns(io->base.tp[0], wait) < 0) {
      const struct timespec nap = {.tv_sec = 0, .tv_nsec = 1000000}; /* provider error: do not spin */
      nanosleep(&nap, NULL);
    }
    const int64_t now = sb_rt_now_ns();
    if (io->cfg.tick && now >= next_tick) {
      io->cfg.tick(io->cfg.tick_user);
      next_tick = now + 1000000000;
    }
  }
  drain_outputs(io);
  return NULL;
}

beamsim_io_t *beamsim_io_create(const beamsim_io_config_t *cfg, char *err, size_t errlen) {
  beamsim_io_t *io = calloc(1, sizeof *io);
  if (!io) {
    (void)snprintf(err, errlen, "out of memory");
    return NULL;
  }
  io->cfg = *cfg;
  sb_tp_io_copy_str(io->url, sizeof io->url, cfg->url);
  sb_tp_io_copy_str(io->cmd_ch, sizeof io->cmd_ch, cfg->cmd_channel);
  size_t cap = 16;
  while (cap < cfg->out_slots) cap *= 2;
  io->out_slot_size = (sizeof(out_head_t) + cfg->max_msg_bytes + 7) & ~(size_t)7;
  io->out_slots = calloc(cap, io->out_slot_size);
  if (!io->out_slots) {
    (void)snprintf(err, errlen, "out of memory (%zu x %zu bytes for the output ring)", cap, io->out_slot_size);
    free(io);
    return NULL;
  }
  if (sb_tp_io_init(&io->base, "beamsim", cfg->stop_flag, io->cmd_slots, CMD_SLOTS, sizeof(beamsim_cmd_t), io->out_slots,
                 cap, io->out_slot_size, err, errlen) != 0)
    goto fail;
  char why[256];
  sb_tp_t *tp = sb_tp_create(io->url, why, sizeof why);
  if (!tp) {
    (void)snprintf(err, errlen, "transport %s: %s", io->url, why);
    goto fail;
  }
  sb_tp_io_set_tp(&io->base, 0, tp);
  if (cfg->direct_publish) {
    io->pub_tp = sb_tp_create(io->url, why, sizeof why);
    if (!io->pub_tp) {
      (void)snprintf(err, errlen, "transport %s (publishing instance): %s", io->url, why);
      goto fail;
    }
    sb_tp_io_set_tp(&io->base, 1, io->pub_tp);
  }
  if (cfg->direct_receive && io->cmd_ch[0]) {
    io->rx_tp = sb_tp_create(io->url, why, sizeof why);
    if (!io->rx_tp) {
      (void)snprintf(err, errlen, "transport %s (receiving instance): %s", io->url, why);
      goto fail;
    }
    sb_tp_io_set_tp(&io->base, 2, io->rx_tp);
    sb_tp_io_set_direct(&io->base, io->rx_tp);
    sb_tp_set_spin_ns(io->rx_tp, cfg->spin_ns);
  }
  if (io->cmd_ch[0] && sb_tp_subscribe(io->rx_tp ? io->rx_tp : tp, io->cmd_ch, on_cmd, io) != 0) {
    (void)snprintf(err, errlen, "subscribing to \"%s\" on %s failed", io->cmd_ch, io->url);
    goto fail;
  }
  if (sb_tp_io_start(&io->base, io_thread, io, err, errlen) != 0) goto fail;
  return io;
fail:
  beamsim_io_destroy(io);
  return NULL;
}

void beamsim_io_destroy(beamsim_io_t *io) {
  if (!io) return;
  sb_tp_io_fini(&io->base); /* the thread publishes what is queued before it ends */
  free(io->out_slots);
  free(io);
}

int beamsim_io_add_channel(beamsim_io_t *io, const char *name) {
  if (io->nchannels >= BEAMSIM_IO_MAX_CHANNELS || !name || !name[0] || strlen(name) >= sizeof io->channels[0]) return -1;
  sb_tp_io_copy_str(io->channels[io->nchannels], sizeof io->channels[0], name);
  return io->nchannels++;
}

bool beamsim_io_publish(beamsim_io_t *io, int channel, const void *data, size_t len, int64_t wait_ns) {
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
  void *slot = sb_ring_claim(&io->base.outq);
  if (!slot && wait_ns > 0) {
    const int64_t deadline = sb_rt_now_ns() + wait_ns;
    const struct timespec nap = {.tv_sec = 0, .tv_nsec = 20000};
    while (!slot && sb_rt_now_ns() < deadline) {
      nanosleep(&nap, NULL);
      slot = sb_ring_claim(&io->base.outq);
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
  sb_ring_commit(&io->base.outq);
  sb_tp_wake(io->base.tp[0]);
  return true;
}

int beamsim_io_wait_cmd(beamsim_io_t *io, int64_t timeout_ns) {
  if (timeout_ns < 0) timeout_ns = 0;
  return sb_tp_io_wait_until(&io->base, sb_rt_now_ns() + timeout_ns, NULL, NULL, NULL);
}

bool beamsim_io_pop_cmd(beamsim_io_t *io, beamsim_cmd_t *cmd) {
  if (io->rx_tp && sb_tp_io_inbox_empty(&io->base)) (void)sb_tp_handle_ns(io->rx_tp, 0);
  const void *slot = sb_tp_io_inbox_peek(&io->base);
  if (!slot) return false;
  memcpy(cmd, slot, sizeof *cmd);
  sb_tp_io_inbox_release(&io->base);
  return true;
}

bool beamsim_io_flush(beamsim_io_t *io, int64_t timeout_ns) { return sb_tp_io_outbox_flush(&io->base, timeout_ns); }

void beamsim_io_get_counters(beamsim_io_t *io, beamsim_io_counters_t *c) {
  c->received = atomic_load(&io->received);
  c->rejected = atomic_load(&io->rejected);
  c->in_overflow = atomic_load(&io->in_overflow);
  c->out_overflow = atomic_load(&io->out_overflow);
  c->published = atomic_load(&io->published);
  c->publish_errors = atomic_load(&io->publish_errors);
}
