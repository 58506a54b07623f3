/* sb_shm.h - internal: the shared-memory backend of sb_transport (see sb_shm.c). */
#ifndef SMARTBEAM_SB_SHM_H
#define SMARTBEAM_SB_SHM_H

#include <stdatomic.h>
#include <stdint.h>

#include "sb_transport.h"

typedef struct sb_shm sb_tp_shm_t;
sb_tp_shm_t *sb_tp_shm_open(const char *name, char *err, size_t errlen);
void sb_tp_shm_close(sb_tp_shm_t *s);
int sb_tp_shm_subscribe(sb_tp_shm_t *s, const char *channel, sb_tp_handler_t h, void *user, char *err, size_t errlen);
int sb_tp_shm_publish(sb_tp_shm_t *s, const char *channel, const void *data, size_t len);
int sb_tp_shm_handle(sb_tp_shm_t *s, int timeout_ms);
int sb_tp_shm_handle_ns(sb_tp_shm_t *s, int64_t timeout_ns);
void sb_tp_shm_wake(sb_tp_shm_t *s);
void sb_tp_shm_set_spin_ns(sb_tp_shm_t *s, int64_t spin_ns); /* sb_tp_set_spin_ns */
void sb_tp_shm_stats(const sb_tp_shm_t *s, sb_tp_stats_t *st);
int64_t sb_tp_shm_channel_lost(const sb_tp_shm_t *s, const char *channel); /* sb_tp_channel_lost */
/* The segment's health (sb_tp_check): 0 healthy, 1 healthy but inconsistent ring words were
 * skipped since the last call (warning in err), -1 lost (reason in err). */
int sb_tp_shm_check(sb_tp_shm_t *s, char *err, size_t errlen);
/* 1 when a publish on channel still reaches the other processes of the segment, else 0 (why). */
int sb_tp_shm_can_publish(sb_tp_shm_t *s, const char *channel, char *why, size_t n);
/* The segment's path (/dev/shm/smartbeam.NAME). */
const char *sb_tp_shm_path(const sb_tp_shm_t *s);

/* Layout constants (checked on attach). */
#define SB_SHM_MAGIC 0x534253484d303031ull /* "SBSHM001" */
#define SB_SHM_VERSION 1
#define SB_SHM_CHANNELS 16
#define SB_SHM_SLOTS 64
#define SB_SHM_SLOT_BYTES 8192
/* A head more than this many positions past a reader's cursor (or behind it) was not moved by
 * publishing (2^32 messages between two polls): the reader resynchronises at the head. */
#define SB_SHM_MAX_JUMP (1ull << 32)

/* Segment layout (shared by every process; checked on attach). Exposed for the tests, which
 * play a writer that dies mid-write. */
enum { CH_FREE = 0, CH_CLAIMING = 1, CH_READY = 2 };

typedef struct shm_chan {
  char name[64];
  _Atomic uint32_t state;
  uint32_t pad;
  _Atomic uint64_t head; /* next position to reserve */
} shm_chan_t;

typedef struct shm_header {
  uint64_t magic;
  uint32_t version, header_bytes;
  uint32_t channels, slots, slot_bytes, pad;
  uint64_t total_bytes;
  _Atomic uint32_t init_done;
  _Atomic uint32_t doorbell; /* futex word */
  shm_chan_t chan[SB_SHM_CHANNELS];
} shm_header_t;

typedef struct shm_slot {
  _Atomic uint64_t seq;
  uint32_t len, pad;
  uint8_t data[SB_SHM_SLOT_BYTES];
} shm_slot_t;

#define HEADER_BYTES ((sizeof(shm_header_t) + 63) / 64 * 64)
#define TOTAL_BYTES (HEADER_BYTES + (size_t)SB_SHM_CHANNELS * SB_SHM_SLOTS * sizeof(shm_slot_t))

/* The header's layout words of this build (init_done apart: the creator publishes it last). */
static inline void sb_tp_shm_header_layout(shm_header_t *h) {
  h->magic = SB_SHM_MAGIC;
  h->version = SB_SHM_VERSION;
  h->header_bytes = HEADER_BYTES;
  h->channels = SB_SHM_CHANNELS;
  h->slots = SB_SHM_SLOTS;
  h->slot_bytes = SB_SHM_SLOT_BYTES;
  h->total_bytes = TOTAL_BYTES;
}

/* The slot of ring position pos on channel chan, in a segment mapped at base. */
static inline shm_slot_t *sb_tp_shm_slot_at(void *base, int chan, uint64_t pos) {
  return (shm_slot_t *)((uint8_t *)base + HEADER_BYTES +
                        ((size_t)chan * SB_SHM_SLOTS + (size_t)(pos % SB_SHM_SLOTS)) * sizeof(shm_slot_t));
}

#endif
