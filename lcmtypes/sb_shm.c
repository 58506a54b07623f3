/*
 * sb_shm.c - shared-memory transport: LCM-encoded messages through POSIX shared memory.
 *
 * Segment /dev/shm/smartbeam.NAME, created 0600 by whichever process comes first:
 *   header: magic, version, the layout constants and total size (checked by every attacher),
 *           a futex doorbell, and a table of SB_SHM_CHANNELS channels (name, state, head);
 *   then per channel a ring of SB_SHM_SLOTS slots, each a sequence word, a length and
 *   SB_SHM_SLOT_BYTES of data.
 * Publish (lock-free, any number of writers): pos = head++ (atomic); the slot pos % SLOTS gets
 * seq = 2 pos + 1 (being written), the data, then seq = 2 pos + 2 (complete, release order);
 * then the doorbell is incremented and FUTEX_WAKE wakes every waiter.
 * Receive: each subscriber keeps its own cursor per channel, starting at the head when it
 * subscribes (no history). A slot is taken when its seq is 2 cursor + 2, copied, and accepted
 * if seq is unchanged after the copy (seqlock); a larger seq means this reader fell a ring
 * behind (overrun: it jumps forward and counts); a slot left odd by a writer that died is
 * skipped once the next slot is complete (abandoned, counted). Waiting is FUTEX_WAIT on the
 * doorbell with a timeout, after re-checking the rings, so no wake-up is lost. A handle with no
 * subscription (a publishing thread's, or one that only waits for sb_shm_wake) waits on a word of
 * its own instead: its sb_shm_wake then wakes only it, not every reader of the segment (each
 * doorbell ring wakes them all, which on 2 CPUs delays the ones the message is for).
 * No locks anywhere: a process that dies at any point cannot block the others, and the
 * segment left behind is simply attached again. An attacher refuses a segment of another
 * owner, with group/other permissions, of another layout or size, naming the file; a segment
 * whose creator died before finishing initialisation is recreated.
 */
#define _GNU_SOURCE
#include "sb_shm.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/futex.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

typedef struct sub {
  int chan;
  uint64_t cursor;
  sb_tp_handler_t handler;
  void *user;
  char name[sizeof(((shm_chan_t *)0)->name)]; /* handed to the handler: the segment's copy is
                                                 shared memory, not sure to be NUL-terminated */
} sub_t;

struct sb_shm {
  char path[128];
  shm_header_t *h;
  sub_t subs[16];
  int nsubs;
  _Atomic int64_t published, received, overruns, abandoned, too_large, stuck_claims;
  _Atomic uint32_t stuck_mask; /* table entries this handle found stuck in CLAIMING */
  _Atomic uint32_t woken; /* a sb_shm_wake not yet seen by sb_shm_handle (kept like an eventfd);
                             the futex word of a handle without subscriptions */
  uint8_t copy[SB_SHM_SLOT_BYTES];
};

static long futex(_Atomic uint32_t *addr, int op, uint32_t val, const struct timespec *ts) {
  return syscall(SYS_futex, (uint32_t *)addr, op, val, ts, NULL, 0);
}

static int check_layout(const shm_header_t *h, const char *path, char *err, size_t errlen) {
  if (h->magic != SB_SHM_MAGIC || h->version != SB_SHM_VERSION || h->header_bytes != HEADER_BYTES ||
      h->channels != SB_SHM_CHANNELS || h->slots != SB_SHM_SLOTS || h->slot_bytes != SB_SHM_SLOT_BYTES ||
      h->total_bytes != TOTAL_BYTES) {
    snprintf(err, errlen,
             "%s: another layout (magic %016llx version %u, %u channels x %u slots x %u bytes); "
             "expected version %d, %d x %d x %d: remove it if no process uses it",
             path, (unsigned long long)h->magic, h->version, h->channels, h->slots, h->slot_bytes, SB_SHM_VERSION,
             SB_SHM_CHANNELS, SB_SHM_SLOTS, SB_SHM_SLOT_BYTES);
    return -1;
  }
  return 0;
}

sb_shm_t *sb_shm_open(const char *name, char *err, size_t errlen) {
  sb_shm_t *s = calloc(1, sizeof *s);
  if (!s) {
    snprintf(err, errlen, "out of memory");
    return NULL;
  }
  char shmname[96];
  snprintf(shmname, sizeof shmname, "/smartbeam.%s", name);
  snprintf(s->path, sizeof s->path, "/dev/shm%s", shmname);
  for (int attempt = 0; attempt < 3; ++attempt) {
    bool created = true;
    int fd = shm_open(shmname, O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (fd < 0 && errno == EEXIST) {
      created = false;
      fd = shm_open(shmname, O_RDWR | O_CLOEXEC, 0);
    }
    if (fd < 0) {
      snprintf(err, errlen, "%s: %s", s->path, strerror(errno));
      free(s);
      return NULL;
    }
    if (created) {
      if (ftruncate(fd, (off_t)TOTAL_BYTES) != 0) {
        snprintf(err, errlen, "%s: ftruncate: %s", s->path, strerror(errno));
        close(fd);
        shm_unlink(shmname);
        free(s);
        return NULL;
      }
    } else {
      struct stat st;
      if (fstat(fd, &st) != 0) {
        snprintf(err, errlen, "%s: fstat: %s", s->path, strerror(errno));
        close(fd);
        free(s);
        return NULL;
      }
      if (st.st_uid != geteuid()) {
        snprintf(err, errlen, "%s: owned by uid %u, not by this user (uid %u): refused", s->path, (unsigned)st.st_uid,
                 (unsigned)geteuid());
        close(fd);
        free(s);
        return NULL;
      }
      if (st.st_mode & 077) {
        snprintf(err, errlen, "%s: mode %03o gives access to other users: refused", s->path, (unsigned)(st.st_mode & 0777));
        close(fd);
        free(s);
        return NULL;
      }
      if ((size_t)st.st_size != TOTAL_BYTES) {
        if (st.st_size == 0) {  /* a creator died between shm_open and ftruncate */
          close(fd);
          shm_unlink(shmname);
          continue;
        }
        snprintf(err, errlen, "%s: size %lld bytes, expected %zu (another layout): remove it if no process uses it",
                 s->path, (long long)st.st_size, TOTAL_BYTES);
        close(fd);
        free(s);
        return NULL;
      }
    }
    /* MAP_POPULATE: every page of the segment mapped now, not at its first touch inside a control
       period (a fresh ring slot was a page fault per message until the ring wrapped: a restarted
       controller's first ~8 commands missed the Delta deadline) */
    void *p = mmap(NULL, TOTAL_BYTES, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_POPULATE, fd, 0);
    close(fd);
    if (p == MAP_FAILED) {
      snprintf(err, errlen, "%s: mmap: %s", s->path, strerror(errno));
      free(s);
      return NULL;
    }
    s->h = p;
    if (created) {
      /* the file is zero-filled by ftruncate; the header is written, then published */
      s->h->magic = SB_SHM_MAGIC;
      s->h->version = SB_SHM_VERSION;
      s->h->header_bytes = HEADER_BYTES;
      s->h->channels = SB_SHM_CHANNELS;
      s->h->slots = SB_SHM_SLOTS;
      s->h->slot_bytes = SB_SHM_SLOT_BYTES;
      s->h->total_bytes = TOTAL_BYTES;
      atomic_store_explicit(&s->h->init_done, 1, memory_order_release);
      return s;
    }
    for (int i = 0; i < 1000 && !atomic_load_explicit(&s->h->init_done, memory_order_acquire); ++i) usleep(1000);
    if (!atomic_load_explicit(&s->h->init_done, memory_order_acquire)) {
      /* its creator died before finishing: recreate */
      munmap(p, TOTAL_BYTES);
      s->h = NULL;
      shm_unlink(shmname);
      continue;
    }
    if (check_layout(s->h, s->path, err, errlen) != 0) {
      munmap(p, TOTAL_BYTES);
      free(s);
      return NULL;
    }
    return s;
  }
  snprintf(err, errlen, "%s: could not create or attach (repeated races)", s->path);
  free(s);
  return NULL;
}

void sb_shm_close(sb_shm_t *s) {
  if (!s) return;
  if (s->h) munmap(s->h, TOTAL_BYTES);
  free(s);
}

/* The entry's state, waiting out a claim in progress: a claim is a few instructions between
 * the CAS and READY, but its process can be preempted in between for a whole time slice (a
 * loaded machine, or a SCHED_FIFO waiter on its CPU), so after a short spin the wait sleeps in
 * 100 us steps, up to CLAIM_WAIT_NS. An entry still CLAIMING then belongs to a process killed
 * inside its claim: it is passed over (it never becomes READY), remembered by this handle (no
 * second wait) and counted. Only lookups of a name not yet READY below get here: a process's
 * first use of a channel, never a publish on an established one. */
#ifdef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
#define CLAIM_SPIN 64 /* libFuzzer build: the instrumented spin and the sleeps would dominate */
#define CLAIM_WAIT_NS 0
#else
#define CLAIM_SPIN 1000
#define CLAIM_WAIT_NS 50000000 /* 50 ms */
#endif
static int64_t mono_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}
static uint32_t settled_state(sb_shm_t *s, int i) {
  _Atomic uint32_t *state = &s->h->chan[i].state;
  uint32_t st = atomic_load_explicit(state, memory_order_acquire);
  if (st != CH_CLAIMING || atomic_load_explicit(&s->stuck_mask, memory_order_relaxed) & (1u << i)) return st;
  for (int spin = 0; st == CH_CLAIMING && spin < CLAIM_SPIN; ++spin) st = atomic_load_explicit(state, memory_order_acquire);
  if (st == CH_CLAIMING && CLAIM_WAIT_NS > 0) {
    const int64_t until = mono_ns() + CLAIM_WAIT_NS;
    const struct timespec step = {0, 100000};
    while (st == CH_CLAIMING && mono_ns() < until) {
      nanosleep(&step, NULL);
      st = atomic_load_explicit(state, memory_order_acquire);
    }
  }
  if (st == CH_CLAIMING) {
    atomic_fetch_or(&s->stuck_mask, 1u << i);
    atomic_fetch_add(&s->stuck_claims, 1);
  }
  return st;
}

/* The lowest READY entry of that name, waiting out claims in progress; -1 if none. */
static int lookup_settled(sb_shm_t *s, const char *name) {
  shm_header_t *h = s->h;
  for (int i = 0; i < SB_SHM_CHANNELS; ++i)
    if (settled_state(s, i) == CH_READY && !strncmp(h->chan[i].name, name, sizeof h->chan[i].name)) return i;
  return -1;
}

/* The same without waiting: -1 if none, -2 if an entry below the answer is being claimed (it
 * could become a lower entry of the same name) and is not one this handle knows to be stuck. */
static int lookup_fast(sb_shm_t *s, const char *name) {
  shm_header_t *h = s->h;
  const uint32_t stuck = atomic_load_explicit(&s->stuck_mask, memory_order_relaxed);
  for (int i = 0; i < SB_SHM_CHANNELS; ++i) {
    const uint32_t st = atomic_load_explicit(&h->chan[i].state, memory_order_acquire);
    if (st == CH_READY && !strncmp(h->chan[i].name, name, sizeof h->chan[i].name)) return i;
    if (st == CH_CLAIMING && !(stuck & (1u << i))) return -2;
  }
  return -1;
}

/* Finds the channel, claiming a free entry for it if needed. -1 when the table is full.
 * Entries are never freed and a READY entry never changes. Everyone uses the lowest READY entry
 * of a name: two processes that claim the same new name at once each get an entry, and all
 * then settle on the lower one (lookups wait out claims in progress below their answer), so a
 * duplicate is never used. An existing channel is found without waiting (the publish path):
 * an entry left CLAIMING by a dead process costs each handle one wait, then is passed over. */
static int find_channel(sb_shm_t *s, const char *name) {
  int i = lookup_fast(s, name);
  if (i >= 0) return i;
  shm_header_t *h = s->h;
  if (lookup_settled(s, name) < 0) {
    for (i = 0; i < SB_SHM_CHANNELS; ++i) {
      uint32_t expect = CH_FREE;
      if (atomic_compare_exchange_strong(&h->chan[i].state, &expect, CH_CLAIMING)) {
        snprintf(h->chan[i].name, sizeof h->chan[i].name, "%s", name);
        atomic_store_explicit(&h->chan[i].state, CH_READY, memory_order_release);
        break;
      }
    }
  }
  return lookup_settled(s, name);
}

int sb_shm_subscribe(sb_shm_t *s, const char *channel, sb_tp_handler_t h, void *user, char *err, size_t errlen) {
  if (s->nsubs == (int)(sizeof s->subs / sizeof s->subs[0])) {
    snprintf(err, errlen, "%s: too many subscriptions", s->path);
    return -1;
  }
  const int c = find_channel(s, channel);
  if (c < 0) {
    snprintf(err, errlen, "%s: channel table full (%d channels)", s->path, SB_SHM_CHANNELS);
    return -1;
  }
  sub_t *sub = &s->subs[s->nsubs++];
  *sub = (sub_t){.chan = c, .cursor = atomic_load(&s->h->chan[c].head), .handler = h, .user = user};
  snprintf(sub->name, sizeof sub->name, "%s", channel);
  return 0;
}

int sb_shm_publish(sb_shm_t *s, const char *channel, const void *data, size_t len) {
  if (len > SB_SHM_SLOT_BYTES) {
    atomic_fetch_add(&s->too_large, 1);
    return -1;
  }
  const int c = find_channel(s, channel);
  if (c < 0) return -1;
  const uint64_t pos = atomic_fetch_add_explicit(&s->h->chan[c].head, 1, memory_order_acq_rel);
  shm_slot_t *sl = sb_shm_slot_at(s->h, c, pos);
  atomic_store_explicit(&sl->seq, 2 * pos + 1, memory_order_relaxed);
  atomic_thread_fence(memory_order_release);
  memcpy(sl->data, data, len);
  sl->len = (uint32_t)len;
  atomic_store_explicit(&sl->seq, 2 * pos + 2, memory_order_release);
  atomic_fetch_add(&s->published, 1);
  atomic_fetch_add_explicit(&s->h->doorbell, 1, memory_order_acq_rel);
  futex(&s->h->doorbell, FUTEX_WAKE, INT32_MAX, NULL);
  return 0;
}

/* Runs the handlers of everything complete on the subscribed rings. */
static int poll_rings(sb_shm_t *s) {
  int handled = 0;
  for (int i = 0; i < s->nsubs; ++i) {
    sub_t *sub = &s->subs[i];
    for (int guard = 0; guard < 4 * SB_SHM_SLOTS; ++guard) {
      shm_slot_t *sl = sb_shm_slot_at(s->h, sub->chan, sub->cursor);
      const uint64_t want = 2 * sub->cursor + 2;
      const uint64_t seq = atomic_load_explicit(&sl->seq, memory_order_acquire);
      if (seq == want) {
        const uint32_t len = sl->len;
        if (len > SB_SHM_SLOT_BYTES) break;
        memcpy(s->copy, sl->data, len);
        atomic_thread_fence(memory_order_acquire);
        if (atomic_load_explicit(&sl->seq, memory_order_relaxed) != want) {  /* overwritten meanwhile */
          atomic_fetch_add(&s->overruns, 1);
          sub->cursor = atomic_load(&s->h->chan[sub->chan].head) - 1;
          continue;
        }
        sub->cursor++;
        atomic_fetch_add(&s->received, 1);
        sub->handler(sub->name, s->copy, len, sub->user);
        handled++;
      } else if (seq > want && (seq & 1) == 0) {  /* a ring behind: jump to the oldest still there */
        const uint64_t head = atomic_load(&s->h->chan[sub->chan].head);
        const uint64_t oldest = head > SB_SHM_SLOTS ? head - SB_SHM_SLOTS + 1 : 0;
        atomic_fetch_add(&s->overruns, (int64_t)(oldest - sub->cursor));
        sub->cursor = oldest;
      } else {
        /* not written yet, or being written: skip it only if its writer is gone, i.e. the next
           slot is already complete while this one is still not */
        const uint64_t head = atomic_load(&s->h->chan[sub->chan].head);
        if (head > sub->cursor + 1) {
          shm_slot_t *nx = sb_shm_slot_at(s->h, sub->chan, sub->cursor + 1);
          if (atomic_load_explicit(&nx->seq, memory_order_acquire) == 2 * (sub->cursor + 1) + 2 &&
              atomic_load_explicit(&sl->seq, memory_order_acquire) != want) {
            atomic_fetch_add(&s->abandoned, 1);
            sub->cursor++;
            continue;
          }
        }
        break;
      }
    }
  }
  return handled;
}

int sb_shm_handle(sb_shm_t *s, int timeout_ms) { return sb_shm_handle_ns(s, (int64_t)timeout_ms * 1000000); }

int sb_shm_handle_ns(sb_shm_t *s, int64_t timeout_ns) {
  /* doorbell first, then the pending flag: a wake after this load changes the doorbell and
     makes FUTEX_WAIT return at once; a wake before it is seen in the flag */
  const uint32_t bell = atomic_load_explicit(&s->h->doorbell, memory_order_acquire);
  const uint32_t woken = atomic_exchange(&s->woken, 0);
  int n = poll_rings(s);
  if (n > 0 || timeout_ns <= 0 || woken) return n;
  struct timespec ts = {.tv_sec = timeout_ns / 1000000000, .tv_nsec = (long)(timeout_ns % 1000000000)};
  /* no subscription: nothing on the segment is for this handle; only sb_shm_wake (woken 0 -> 1
     after the exchange above makes FUTEX_WAIT return at once) */
  const long rc = s->nsubs == 0 ? futex(&s->woken, FUTEX_WAIT_PRIVATE, 0, &ts)
                                : futex(&s->h->doorbell, FUTEX_WAIT, bell, &ts);
  if (rc != 0 && errno != EAGAIN && errno != ETIMEDOUT && errno != EINTR) return -1;
  return poll_rings(s);
}

void sb_shm_wake(sb_shm_t *s) {
  atomic_store(&s->woken, 1);
  if (s->nsubs == 0) { /* its waiter sleeps on s->woken (subscriptions are made before any wait) */
    futex(&s->woken, FUTEX_WAKE_PRIVATE, INT32_MAX, NULL);
    return;
  }
  atomic_fetch_add_explicit(&s->h->doorbell, 1, memory_order_acq_rel);
  futex(&s->h->doorbell, FUTEX_WAKE, INT32_MAX, NULL);
}

void sb_shm_stats(const sb_shm_t *s, sb_tp_stats_t *st) {
  st->published = atomic_load(&s->published);
  st->received = atomic_load(&s->received);
  st->overruns = atomic_load(&s->overruns);
  st->abandoned = atomic_load(&s->abandoned);
  st->too_large = atomic_load(&s->too_large);
  st->stuck_claims = atomic_load(&s->stuck_claims);
}
