/*
 * Harness: the shm:// transport's attach checks and its read path, on a real segment
 * (/dev/shm/smartbeam.fuzz-PID, created once) whose contents the input writes directly, as a
 * corrupted segment or a misbehaving process would: the layout words, the channel table
 * (names, states, heads) and any slot (sequence word, length, data), before and between the
 * reader's polls. The reader is a fresh sb_tp_shm_open (attach: size, owner, mode, layout) with
 * subscriptions to channels S0..S3 and sb_tp_shm_handle(reader, 0) polls (never waiting).
 * init_done is always left set: a segment whose creator never finished is waited for 1 s then
 * recreated, which is covered by the transport tests, not here.
 *
 * Input: byte 0 flags (bit 0: the next 40 bytes replace the layout words magic, version,
 * header_bytes, channels, slots, slot_bytes, pad, total_bytes, little-endian), byte 1 the
 * number of subscriptions - 1 (mod 4), then operations until the end:
 *   0 CHANNEL idx state head(8) namelen name[namelen <= 64]   write a channel-table entry
 *   1 SLOT chan slot seq(8) len(4) dlen(2) data[dlen]         write a slot
 *   2 PUBLISH ch(0..3) dlen(2) data[dlen]                     sb_tp_shm_publish on S<ch>
 *   3 POLL                                                    sb_tp_shm_handle(reader, 0), then
 *                                                             sb_tp_shm_check(reader) (0, 1 or -1
 *                                                             with a reason)
 * Operations before the first POLL apply before the reader attaches and subscribes; a final
 * POLL follows the last operation. Verdict: accepted when the reader attached and at least one
 * message reached its handler.
 */
#define _GNU_SOURCE
#include <fcntl.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "fuzz_common.h"
#include "sb_shm.h"

static char name[64];
static char path[128];
static uint8_t *seg;       /* the whole segment, mapped by the harness */
static sb_tp_shm_t *writer;   /* a well-behaved publisher on the same segment */
static int handled;
static const char *const channels[4] = {"S0", "S1", "S2", "S3"};

static void cleanup(void) {
  sb_tp_shm_close(writer);
  if (seg) munmap(seg, TOTAL_BYTES);
  char shmname[96];
  snprintf(shmname, sizeof shmname, "/smartbeam.%s", name);
  shm_unlink(shmname);
}

static void setup(void) {
  char err[256];
  snprintf(name, sizeof name, "fuzz-%d", (int)getpid());
  snprintf(path, sizeof path, "/dev/shm/smartbeam.%s", name);
  char shmname[96];
  snprintf(shmname, sizeof shmname, "/smartbeam.%s", name);
  shm_unlink(shmname); /* left over by a previous process of this pid */
  writer = sb_tp_shm_open(name, err, sizeof err);
  if (!writer) {
    fprintf(stderr, "fuzz_shm: %s\n", err);
    abort();
  }
  const int fd = open(path, O_RDWR | O_CLOEXEC);
  if (fd < 0) abort();
  void *p = mmap(NULL, TOTAL_BYTES, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  if (p == MAP_FAILED) abort();
  seg = p;
  atexit(cleanup);
}

static shm_header_t *header(void) { return (shm_header_t *)seg; }
static shm_slot_t *slot(int c, int k) { return sb_tp_shm_slot_at(seg, c, (uint64_t)k); }

/* The segment as its creator leaves it: valid layout, empty table, empty rings. Not
 * coverage-instrumented: its loop over the 1,024 slots is the harness's own bookkeeping. */
#ifdef __clang__
__attribute__((no_sanitize("coverage")))
#endif
static void reset(void) {
  shm_header_t *h = header();
  sb_tp_shm_header_layout(h);
  h->pad = 0;
  atomic_store(&h->init_done, 1);
  memset((void *)h->chan, 0, sizeof h->chan);
  for (int c = 0; c < SB_SHM_CHANNELS; ++c)
    for (int k = 0; k < SB_SHM_SLOTS; ++k) {
      shm_slot_t *s = slot(c, k);
      if (atomic_load_explicit(&s->seq, memory_order_relaxed) || s->len || s->pad) memset((void *)s, 0, sizeof *s);
    }
}

static void on_message(const char *channel, const void *data, size_t len, void *user) {
  (void)user;
  FUZZ_CHECK(len <= SB_SHM_SLOT_BYTES);
  FUZZ_CHECK(memchr(channel, '\0', sizeof header()->chan[0].name) != NULL); /* a C string */
  static volatile uint8_t sum;
  for (size_t i = 0; i < len; ++i) sum = (uint8_t)(sum + ((const uint8_t *)data)[i]); /* all readable */
  handled++;
}

static uint64_t le(const uint8_t *p, int bytes) {
  uint64_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = v << 8 | p[i];
  return v;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  if (!seg) setup();
  reset();
  handled = 0;
  if (size < 2) return 0;
  const uint8_t flags = data[0];
  const int nsubs = data[1] % 4 + 1;
  size_t pos = 2;
  if (flags & 1) {
    if (size - pos < 40) return 0;
    shm_header_t *h = header();
    h->magic = le(data + pos, 8);
    h->version = (uint32_t)le(data + pos + 8, 4);
    h->header_bytes = (uint32_t)le(data + pos + 12, 4);
    h->channels = (uint32_t)le(data + pos + 16, 4);
    h->slots = (uint32_t)le(data + pos + 20, 4);
    h->slot_bytes = (uint32_t)le(data + pos + 24, 4);
    h->pad = (uint32_t)le(data + pos + 28, 4);
    h->total_bytes = le(data + pos + 32, 8);
    pos += 40;
  }
  sb_tp_shm_t *reader = NULL;
  bool attached = false, refused = false;
  for (;;) {
    const bool end = pos >= size;
    const int op = end ? 3 : data[pos++] % 4;
    if (op == 3 && !attached && !refused) {
      char err[512];
      reader = sb_tp_shm_open(name, err, sizeof err);
      if (!reader) {
        FUZZ_CHECK(err[0] != '\0');
        refused = true;
      } else {
        attached = true;
        for (int i = 0; i < nsubs; ++i)
          (void)sb_tp_shm_subscribe(reader, channels[i], on_message, NULL, err, sizeof err);
      }
    }
    if (op == 3) {
      if (attached) {
        const int n = sb_tp_shm_handle(reader, 0);
        FUZZ_CHECK(n >= 0);
        char why[512] = "";
        const int c = sb_tp_shm_check(reader, why, sizeof why);
        FUZZ_CHECK(c >= -1 && c <= 1);
        FUZZ_CHECK(c == 0 || why[0] != '\0');
      }
      if (end) break;
    } else if (op == 0) {
      if (size - pos < 11) break;
      shm_chan_t *c = &header()->chan[data[pos] % SB_SHM_CHANNELS];
      atomic_store(&c->state, data[pos + 1]);
      atomic_store(&c->head, le(data + pos + 2, 8));
      const size_t nl = data[pos + 10] > sizeof c->name ? sizeof c->name : data[pos + 10];
      pos += 11;
      if (size - pos < nl) break;
      memset(c->name, 0, sizeof c->name);
      memcpy(c->name, data + pos, nl);
      pos += nl;
    } else if (op == 1) {
      if (size - pos < 16) break;
      shm_slot_t *s = slot(data[pos] % SB_SHM_CHANNELS, data[pos + 1] % SB_SHM_SLOTS);
      atomic_store(&s->seq, le(data + pos + 2, 8));
      s->len = (uint32_t)le(data + pos + 10, 4);
      const size_t dl = le(data + pos + 14, 2);
      pos += 16;
      if (dl > SB_SHM_SLOT_BYTES || size - pos < dl) break;
      memcpy(s->data, data + pos, dl);
      pos += dl;
    } else {
      if (size - pos < 3) break;
      const char *ch = channels[data[pos] % 4];
      const size_t dl = le(data + pos + 1, 2);
      pos += 3;
      if (size - pos < dl) break;
      const int rc = sb_tp_shm_publish(writer, ch, data + pos, dl);
      FUZZ_CHECK(rc == 0 || rc == -1);
      FUZZ_CHECK(dl <= SB_SHM_SLOT_BYTES || rc == -1); /* too large: refused */
      pos += dl;
    }
  }
  sb_tp_shm_close(reader);
  fuzz_verdict = attached && handled > 0;
  return 0;
}
