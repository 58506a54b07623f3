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
 * then the doorbell is incremented and FUTEX_WAKE_BITSET wakes the waiters subscribed to that
 * channel (each waits with the bits of its channels: a command does not wake the sensors' reader,
 * a status or truth message not the control loop). A handle remembers the
 * table entry of each channel it published on: the table is read once per channel and handle.
 * Receive: each subscriber keeps its own cursor per channel, starting at the head when it
 * subscribes (no history). A slot is taken when its seq is 2 cursor + 2, copied, and accepted
 * if seq is unchanged after the copy (seqlock). A cursor never moves back. A reader more than a
 * ring behind the head jumps to the oldest slot still there (overrun, counted); a slot not
 * complete while a later one is (a writer that died mid-write, or a sequence word that no writer
 * of that slot could have written) is skipped (abandoned or corrupt, counted); a head that moved
 * back or jumped more than SB_SHM_MAX_JUMP, or a length over a slot, is corrupt: the reader
 * resynchronises at the head, or skips the slot (counted). Waiting is FUTEX_WAIT on the
 * doorbell with a timeout, after re-checking the rings, so no wake-up is lost. A handle with no
 * subscription (a publishing thread's, or one that only waits for sb_tp_shm_wake) waits on a word of
 * its own instead: its sb_tp_shm_wake then wakes only it; a handle with subscriptions is woken by
 * sb_tp_shm_wake through a bit of its own in the bitset (on 2 CPUs every needless wake-up delays the
 * ones the message is for).
 * No locks anywhere: a process that dies at any point cannot block the others, and the
 * segment left behind is simply attached again.
 *
 * Creation: an unnamed file (O_TMPFILE in /dev/shm) is allocated in full (posix_fallocate: a
 * sparse segment would fault in pages mid-run and die of SIGBUS when /dev/shm fills up),
 * initialised, and only then linked at the path (linkat, which fails if another creator was
 * first: then that one is attached). So the path never holds a segment being created, and a
 * creator killed at any point leaves nothing. What is at the path is ours to attach only when it
 * is a regular file (lstat, then open O_NOFOLLOW and fstat of the same inode) owned by this user,
 * with no group/other permission, of the segment's size, with our magic, version, layout,
 * init_done and a well-formed channel table. Anything else (a symlink, FIFO, device, directory,
 * socket, an empty or foreign file, another layout) is refused with a message naming the path and
 * what is there, and never removed: the transport deletes nothing.
 *
 * While attached (sb_tp_shm_check, called by an I/O thread every few tens of ms: an fstat and an
 * lstat): a segment truncated below its size, removed (st_nlink 0, or the path gone or another
 * inode), with its header or one of this handle's channel entries overwritten, is lost. An access
 * that faults in between (SIGBUS: truncated) is caught by a SIGBUS handler that maps anonymous
 * zero pages over that segment's mapping and marks it lost, so the access completes harmlessly;
 * a SIGBUS elsewhere goes to the previous handler (the default: the process dies as before).
 */
#define _GNU_SOURCE
#include "sb_shm.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/futex.h>
#include <sched.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <sys/syscall.h>
#include <sys/sysmacros.h>
#include <time.h>
#include <unistd.h>

typedef struct sub {
  int chan;
  uint64_t cursor;
  int64_t lost; /* its share of overruns and abandoned (sb_tp_channel_lost); the handling thread's */
  sb_tp_handler_t handler;
  void *user;
  char name[sizeof(((shm_chan_t *)0)->name)]; /* handed to the handler: the segment's copy is
                                                 shared memory, not sure to be NUL-terminated */
} sub_t;

/* A channel this handle published on: its table entry, looked up once (publish never reads
 * the table again, so an entry overwritten mid-run cannot make it wait or fail). Filled by
 * whichever thread publishes first (claim the entry, write it, then set ready). */
typedef struct pub_entry {
  _Atomic uint32_t ready;
  int chan;
  char name[sizeof(((shm_chan_t *)0)->name)];
} pub_entry_t;
#define PUB_CACHE 16

struct sb_shm {
  char path[128];
  shm_header_t *h;
  int fd;                  /* kept open: fstat tells a truncation or an unlink */
  dev_t dev;
  ino_t ino;
  int map_slot;            /* its entry in g_maps (the SIGBUS handler's registry) */
  sub_t subs[16];
  int nsubs;
  uint32_t sub_bits;       /* the doorbell bits of its subscriptions and its wake_bit (futex_bitset) */
  uint32_t wake_bit;       /* what sb_tp_shm_wake wakes it by */
  int64_t spin_ns;         /* a wait polls this long before it sleeps (sb_tp_set_spin_ns) */
  int spin_fails;          /* spins in a row that found nothing */
  unsigned spin_skip;      /* waits left that sleep at once (the back-off) */
  pub_entry_t pubs[PUB_CACHE];
  _Atomic uint32_t npubs;
  _Atomic int64_t published, received, overruns, abandoned, too_large, stuck_claims, corrupt;
  _Atomic int64_t corrupt_reported; /* the count sb_tp_shm_check last reported */
  _Atomic uint32_t stuck_mask; /* table entries this handle found stuck in CLAIMING */
  _Atomic uint32_t woken; /* a sb_tp_shm_wake not yet seen by sb_tp_shm_handle (kept like an eventfd);
                             the futex word of a handle without subscriptions */
  uint8_t copy[SB_SHM_SLOT_BYTES];
};

static inline void cpu_relax(void) {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  __asm__ __volatile__("yield");
#endif
}

static int64_t mono_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static long futex(_Atomic uint32_t *addr, int op, uint32_t val, const struct timespec *ts) {
  return syscall(SYS_futex, (uint32_t *)addr, op, val, ts, NULL, 0);
}
/* The doorbell is one word for the segment, its waiters told apart by a bitset (FUTEX_WAIT_BITSET:
 * the bits of the channels a handle subscribes to; FUTEX_WAKE_BITSET: the channel published on).
 * A plain FUTEX_WAIT or FUTEX_WAKE (another build, sb_tp_shm_wake) matches every bitset. The value
 * still changes on every publish, so a waiter that read it before any publish cannot miss one. */
static long futex_bitset(_Atomic uint32_t *addr, int op, uint32_t val, const struct timespec *abs, uint32_t bits) {
  return syscall(SYS_futex, (uint32_t *)addr, op, val, abs, NULL, bits);
}
#define SPIN_FAILS 4
static uint32_t chan_bit(int c) { return 1u << (c % 32); }
/* The bit sb_tp_shm_wake wakes a handle's waiter by (bits 16..31, above the channels'), drawn per
 * handle from the process id and a counter. */
static uint32_t draw_wake_bit(void) {
  static _Atomic uint32_t handles;
  const uint32_t k = (uint32_t)getpid() * 2654435761u + atomic_fetch_add(&handles, 1);
  return 1u << (SB_SHM_CHANNELS + (k >> 16) % (32 - SB_SHM_CHANNELS));
}
_Static_assert(SB_SHM_CHANNELS < 32, "a channel's bit in the doorbell's bitset");

/* ---- the SIGBUS safety net ---- */

/* Every segment mapped by this process. The handler reads it: lock-free, base set last. */
#define MAX_MAPS 64
typedef struct seg_map {
  _Atomic uintptr_t base;
  _Atomic int lost;
} seg_map_t;
static seg_map_t g_maps[MAX_MAPS];
static struct sigaction g_prev_bus;

/* Maps zero pages over a segment's mapping (private: nothing reaches the file or the others)
 * and marks it lost. Async-signal-safe (mmap is a plain system call). */
static bool replace_with_zeros(int slot) {
  const uintptr_t b = atomic_load(&g_maps[slot].base);
  if (!b) return false;
  void *p = mmap((void *)b, TOTAL_BYTES, PROT_READ | PROT_WRITE, MAP_FIXED | MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) return false;
  atomic_store(&g_maps[slot].lost, 1);
  return true;
}

static void on_sigbus(int sig, siginfo_t *si, void *ctx) {
  if (si && si->si_code > 0) { /* a fault (not kill -BUS): at si_addr */
    const uintptr_t a = (uintptr_t)si->si_addr;
    for (int i = 0; i < MAX_MAPS; ++i) {
      const uintptr_t b = atomic_load(&g_maps[i].base);
      if (b && a - b < TOTAL_BYTES) {
        if (replace_with_zeros(i)) return; /* the access is restarted and reads zeros */
        break;
      }
    }
  }
  /* not a segment's: what would have happened without us */
  if (g_prev_bus.sa_flags & SA_SIGINFO) {
    if (g_prev_bus.sa_sigaction) g_prev_bus.sa_sigaction(sig, si, ctx);
    return;
  }
  if (g_prev_bus.sa_handler != SIG_DFL && g_prev_bus.sa_handler != SIG_IGN) {
    g_prev_bus.sa_handler(sig);
    return;
  }
  struct sigaction dfl = {0};
  dfl.sa_handler = SIG_DFL;
  sigemptyset(&dfl.sa_mask);
  sigaction(SIGBUS, &dfl, NULL);
  if (!si || si->si_code <= 0) raise(SIGBUS); /* a sent signal is not re-raised by returning */
  /* a fault: the access is restarted and faults again, now with the default action */
}

/* Installs on_sigbus unless it is the handler already (again after a library replaced it). */
static void install_bus_handler(void) {
  struct sigaction cur;
  if (sigaction(SIGBUS, NULL, &cur) != 0) return;
  if ((cur.sa_flags & SA_SIGINFO) && cur.sa_sigaction == on_sigbus) return;
  g_prev_bus = cur;
  struct sigaction sa = {0};
  sa.sa_sigaction = on_sigbus;
  sa.sa_flags = SA_SIGINFO | SA_RESTART;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGBUS, &sa, NULL);
}

static int register_map(void *base) {
  for (int i = 0; i < MAX_MAPS; ++i) {
    uintptr_t expect = 0;
    if (atomic_compare_exchange_strong(&g_maps[i].base, &expect, (uintptr_t)base)) {
      atomic_store(&g_maps[i].lost, 0); /* nothing touched the new mapping yet */
      return i;
    }
  }
  return -1;
}

static bool map_lost(const sb_tp_shm_t *s) { return s->map_slot >= 0 && atomic_load(&g_maps[s->map_slot].lost); }

/* ---- attach checks ---- */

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
  const uint32_t init = atomic_load(&h->init_done);
  if (init != 1) {
    snprintf(err, errlen, "%s: header not initialised (init_done %u; this version links a segment only once it is): "
                          "remove it if no process uses it", path, init);
    return -1;
  }
  for (int i = 0; i < SB_SHM_CHANNELS; ++i) {
    const uint32_t st = atomic_load(&h->chan[i].state);
    const char *nm = h->chan[i].name;
    const bool named = memchr(nm, 0, sizeof h->chan[i].name) && sb_tp_valid_channel(nm);
    if (st > CH_READY || (st == CH_READY && !named)) {
      snprintf(err, errlen, "%s: channel table entry %d corrupted (state %u, name \"%.*s\"): remove it if no process "
                            "uses it", path, i, st, (int)strnlen(nm, 32), named ? nm : "(not a channel name)");
      return -1;
    }
  }
  return 0;
}

/* What lies at the path, for a refusal. */
static const char *file_kind(mode_t m) {
  return S_ISLNK(m) ? "a symbolic link" : S_ISFIFO(m) ? "a FIFO" : S_ISCHR(m) ? "a character device"
       : S_ISBLK(m) ? "a block device" : S_ISDIR(m) ? "a directory" : S_ISSOCK(m) ? "a socket" : "not a regular file";
}

static int refuse_kind(const char *path, const struct stat *st, char *err, size_t errlen) {
  char extra[320] = "";
  if (S_ISLNK(st->st_mode)) {
    char target[256];
    const ssize_t n = readlink(path, target, sizeof target - 1);
    if (n >= 0) {
      target[n] = 0;
      snprintf(extra, sizeof extra, " to %s", target);
    }
  } else if (S_ISCHR(st->st_mode) || S_ISBLK(st->st_mode)) {
    snprintf(extra, sizeof extra, " %u:%u", major(st->st_rdev), minor(st->st_rdev));
  }
  snprintf(err, errlen, "%s is %s%s, not a smartbeam segment: refused (never followed or removed; remove it yourself "
                        "if it is not needed)", path, file_kind(st->st_mode), extra);
  return -1;
}

/* Allocates every block of the file now (posix_fallocate), with SIGXFSZ ignored meanwhile (under
 * RLIMIT_FSIZE it would kill the process instead of failing the call). */
static int allocate(int fd, const char *path, char *err, size_t errlen) {
  struct sigaction ign = {0}, old;
  ign.sa_handler = SIG_IGN;
  sigemptyset(&ign.sa_mask);
  const bool swapped = sigaction(SIGXFSZ, &ign, &old) == 0;
  const int rc = posix_fallocate(fd, 0, (off_t)TOTAL_BYTES);
  if (swapped) sigaction(SIGXFSZ, &old, NULL);
  if (rc == 0) return 0;
  struct statvfs vf;
  char room[96] = "";
  if (fstatvfs(fd, &vf) == 0)
    snprintf(room, sizeof room, " (%llu bytes free there)", (unsigned long long)vf.f_bavail * vf.f_frsize);
  snprintf(err, errlen, "%s: cannot allocate the segment's %zu bytes: %s%s: free space in /dev/shm (Docker: "
                        "--shm-size) or raise the file size limit", path, TOTAL_BYTES, strerror(rc), room);
  return -1;
}

/* Opens what is at the path if it is a regular file of ours (owner, mode, size): fd; -2 when
 * nothing is there; -1 refused (reason in err). */
static int open_existing(sb_tp_shm_t *s, char *err, size_t errlen) {
  struct stat ls, st;
  if (lstat(s->path, &ls) != 0) {
    if (errno == ENOENT) return -2;
    snprintf(err, errlen, "%s: %s", s->path, strerror(errno));
    return -1;
  }
  if (!S_ISREG(ls.st_mode)) return refuse_kind(s->path, &ls, err, errlen);
  const int fd = open(s->path, O_RDWR | O_NOFOLLOW | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) return -2; /* removed meanwhile */
    if (errno == ELOOP) {
      snprintf(err, errlen, "%s became a symbolic link while being opened: refused", s->path);
      return -1;
    }
    snprintf(err, errlen, "%s: %s", s->path, strerror(errno));
    return -1;
  }
  const char *why = NULL;
  char buf[160];
  if (fstat(fd, &st) != 0) {
    snprintf(buf, sizeof buf, "fstat: %s", strerror(errno));
    why = buf;
  } else if (!S_ISREG(st.st_mode) || st.st_ino != ls.st_ino || st.st_dev != ls.st_dev) {
    why = "replaced while being opened: refused";
  } else if (st.st_uid != geteuid()) {
    snprintf(buf, sizeof buf, "owned by uid %u, not by this user (uid %u): refused", (unsigned)st.st_uid,
             (unsigned)geteuid());
    why = buf;
  } else if (st.st_mode & 077) {
    snprintf(buf, sizeof buf, "mode %03o gives access to other users: refused", (unsigned)(st.st_mode & 0777));
    why = buf;
  } else if ((size_t)st.st_size != TOTAL_BYTES) {
    if (st.st_size == 0)
      snprintf(buf, sizeof buf, "an empty regular file, not a smartbeam segment of %zu bytes: refused (never removed): "
                                "remove it if no process uses it", TOTAL_BYTES);
    else
      snprintf(buf, sizeof buf, "size %lld bytes, expected %zu (another layout): remove it if no process uses it",
               (long long)st.st_size, TOTAL_BYTES);
    why = buf;
  }
  if (why) {
    snprintf(err, errlen, "%s: %s", s->path, why);
    close(fd);
    return -1;
  }
  /* a segment of an older, sparse creator: its holes allocated now rather than faulted in later */
  if (allocate(fd, s->path, err, errlen) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

/* Creates the segment unnamed, allocated and initialised, and links it at the path: fd with the
 * mapping in *map; -2 when another creator linked one first (attach that); -1 failed (err). */
static int create_linked(sb_tp_shm_t *s, void **map, char *err, size_t errlen) {
  char tmp[160] = "";
  int fd = open("/dev/shm", O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
  if (fd < 0 && (errno == EOPNOTSUPP || errno == EISDIR || errno == EINVAL)) {
    /* no O_TMPFILE: a private temporary name, removed once linked (a crash leaves it behind) */
    snprintf(tmp, sizeof tmp, "%s.new-%d", s->path, (int)getpid());
    fd = open(tmp, O_RDWR | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
  }
  if (fd < 0) {
    snprintf(err, errlen, "%s: creating the segment in /dev/shm: %s", s->path, strerror(errno));
    return -1;
  }
  void *p = MAP_FAILED;
  if (fchmod(fd, 0600) != 0) {
    snprintf(err, errlen, "%s: fchmod: %s", s->path, strerror(errno));
    goto fail;
  }
  if (allocate(fd, s->path, err, errlen) != 0) goto fail;
  p = mmap(NULL, TOTAL_BYTES, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_POPULATE, fd, 0);
  if (p == MAP_FAILED) {
    snprintf(err, errlen, "%s: mmap: %s", s->path, strerror(errno));
    goto fail;
  }
  shm_header_t *h = p; /* the file is zero-filled; nobody else sees it yet */
  sb_tp_shm_header_layout(h);
  atomic_store_explicit(&h->init_done, 1, memory_order_release);
  int rc;
  if (tmp[0]) {
    rc = link(tmp, s->path);
    unlink(tmp);
  } else {
    char proc[64];
    snprintf(proc, sizeof proc, "/proc/self/fd/%d", fd);
    rc = linkat(AT_FDCWD, proc, AT_FDCWD, s->path, AT_SYMLINK_FOLLOW);
    if (rc != 0 && errno != EEXIST) rc = linkat(fd, "", AT_FDCWD, s->path, AT_EMPTY_PATH); /* no /proc */
  }
  if (rc != 0) {
    const int e = errno;
    munmap(p, TOTAL_BYTES);
    close(fd);
    if (e == EEXIST) return -2;
    snprintf(err, errlen, "%s: linking the new segment: %s", s->path, strerror(e));
    return -1;
  }
  *map = p;
  return fd;
fail:
  if (p != MAP_FAILED) munmap(p, TOTAL_BYTES);
  close(fd);
  if (tmp[0]) unlink(tmp);
  return -1;
}

sb_tp_shm_t *sb_tp_shm_open(const char *name, char *err, size_t errlen) {
  sb_tp_shm_t *s = calloc(1, sizeof *s);
  if (!s) {
    snprintf(err, errlen, "out of memory");
    return NULL;
  }
  s->fd = -1;
  s->map_slot = -1;
  s->wake_bit = draw_wake_bit();
  s->sub_bits = s->wake_bit;
  snprintf(s->path, sizeof s->path, "/dev/shm/smartbeam.%s", name);
  install_bus_handler();
  bool raced = true; /* every attempt lost a race (else err says why) */
  for (int attempt = 0; attempt < 3; ++attempt) {
    void *p = MAP_FAILED;
    int fd = open_existing(s, err, errlen);
    if (fd == -2) {
      fd = create_linked(s, &p, err, errlen);
      if (fd == -2) continue; /* another creator was first: attach its segment */
    }
    raced = false;
    if (fd < 0) break;
    if (p == MAP_FAILED) {
      /* MAP_POPULATE: every page of the segment mapped now, not at its first touch inside a
         control period (a fresh ring slot was a page fault per message until the ring wrapped: a
         restarted controller's first ~8 commands missed the Delta deadline) */
      p = mmap(NULL, TOTAL_BYTES, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_POPULATE, fd, 0);
      if (p == MAP_FAILED) {
        snprintf(err, errlen, "%s: mmap: %s", s->path, strerror(errno));
        close(fd);
        break;
      }
      if (check_layout(p, s->path, err, errlen) != 0) {
        munmap(p, TOTAL_BYTES);
        close(fd);
        break;
      }
    }
    struct stat st;
    if (fstat(fd, &st) != 0 || (s->map_slot = register_map(p)) < 0) {
      snprintf(err, errlen, "%s: %s", s->path, s->map_slot < 0 ? "too many segments mapped" : strerror(errno));
      munmap(p, TOTAL_BYTES);
      close(fd);
      break;
    }
    s->h = p;
    s->fd = fd;
    s->dev = st.st_dev;
    s->ino = st.st_ino;
    return s;
  }
  if (raced) snprintf(err, errlen, "%s: could not create or attach (repeated races)", s->path);
  free(s);
  return NULL;
}

void sb_tp_shm_close(sb_tp_shm_t *s) {
  if (!s) return;
  if (s->h) {
    if (s->map_slot >= 0) atomic_store(&g_maps[s->map_slot].base, 0);
    munmap(s->h, TOTAL_BYTES);
  }
  if (s->fd >= 0) close(s->fd);
  free(s);
}

const char *sb_tp_shm_path(const sb_tp_shm_t *s) { return s->path; }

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
static uint32_t settled_state(sb_tp_shm_t *s, int i) {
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
static int lookup_settled(sb_tp_shm_t *s, const char *name) {
  shm_header_t *h = s->h;
  for (int i = 0; i < SB_SHM_CHANNELS; ++i)
    if (settled_state(s, i) == CH_READY && !strncmp(h->chan[i].name, name, sizeof h->chan[i].name)) return i;
  return -1;
}

/* The same without waiting: -1 if none, -2 if an entry below the answer is being claimed (it
 * could become a lower entry of the same name) and is not one this handle knows to be stuck. */
static int lookup_fast(sb_tp_shm_t *s, const char *name) {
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
static int find_channel(sb_tp_shm_t *s, const char *name) {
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

/* The table entry of a channel this handle publishes on: from its cache, else looked up (and
 * claimed) once and remembered. */
static int pub_channel(sb_tp_shm_t *s, const char *name) {
  const uint32_t n = atomic_load_explicit(&s->npubs, memory_order_acquire);
  for (uint32_t i = 0; i < n && i < PUB_CACHE; ++i)
    if (atomic_load_explicit(&s->pubs[i].ready, memory_order_acquire) && !strcmp(s->pubs[i].name, name))
      return s->pubs[i].chan;
  const int c = find_channel(s, name);
  if (c < 0) return c;
  const uint32_t k = atomic_fetch_add(&s->npubs, 1);
  if (k < PUB_CACHE) {
    s->pubs[k].chan = c;
    snprintf(s->pubs[k].name, sizeof s->pubs[k].name, "%s", name);
    atomic_store_explicit(&s->pubs[k].ready, 1, memory_order_release);
  } else {
    atomic_store(&s->npubs, PUB_CACHE); /* full: later channels are looked up each time */
  }
  return c;
}

/* Why no entry could be found or claimed for a channel. */
static void table_full(sb_tp_shm_t *s, char *err, size_t errlen) {
  int ready = 0, claiming = 0;
  for (int i = 0; i < SB_SHM_CHANNELS; ++i) {
    const uint32_t st = atomic_load(&s->h->chan[i].state);
    ready += st == CH_READY;
    claiming += st == CH_CLAIMING;
  }
  snprintf(err, errlen, "%s: channel table full (%d channels: %d in use, %d stuck in a claim by a dead process or a "
                        "corrupted table)%s", s->path, SB_SHM_CHANNELS, ready, claiming,
           claiming ? ": remove it if no process uses it" : "");
}

int sb_tp_shm_subscribe(sb_tp_shm_t *s, const char *channel, sb_tp_handler_t h, void *user, char *err, size_t errlen) {
  if (s->nsubs == (int)(sizeof s->subs / sizeof s->subs[0])) {
    snprintf(err, errlen, "%s: too many subscriptions", s->path);
    return -1;
  }
  const int c = find_channel(s, channel);
  if (c < 0) {
    table_full(s, err, errlen);
    return -1;
  }
  s->sub_bits |= chan_bit(c);
  sub_t *sub = &s->subs[s->nsubs++];
  *sub = (sub_t){.chan = c, .cursor = atomic_load(&s->h->chan[c].head), .handler = h, .user = user};
  snprintf(sub->name, sizeof sub->name, "%s", channel);
  return 0;
}

int sb_tp_shm_publish(sb_tp_shm_t *s, const char *channel, const void *data, size_t len) {
  if (len > SB_SHM_SLOT_BYTES) {
    atomic_fetch_add(&s->too_large, 1);
    return -1;
  }
  const int c = pub_channel(s, channel);
  if (c < 0) return -1;
  const uint64_t pos = atomic_fetch_add_explicit(&s->h->chan[c].head, 1, memory_order_acq_rel);
  shm_slot_t *sl = sb_tp_shm_slot_at(s->h, c, pos);
  atomic_store_explicit(&sl->seq, 2 * pos + 1, memory_order_relaxed);
  atomic_thread_fence(memory_order_release);
  memcpy(sl->data, data, len);
  sl->len = (uint32_t)len;
  atomic_store_explicit(&sl->seq, 2 * pos + 2, memory_order_release);
  atomic_fetch_add(&s->published, 1);
  atomic_fetch_add_explicit(&s->h->doorbell, 1, memory_order_acq_rel);
  /* only the waiters subscribed to this channel (their bitset has its bit): a command does not
     wake the readers of the sensors, nor a status or truth message the control loop */
  futex_bitset(&s->h->doorbell, FUTEX_WAKE_BITSET, INT32_MAX, NULL, chan_bit(c));
  return 0;
}

/* The ring position a sequence word was written for, relative to pos, in positions (2 pos + 2
 * complete, 2 pos + 1 being written; modulo 2^63, as 2 pos + 2 wraps): 0 this position, a
 * multiple of SB_SHM_SLOTS another lap of the same slot (< 0 an earlier one), anything else a
 * word no writer of this slot wrote. */
static int64_t lap_offset(uint64_t seq, uint64_t pos) {
  return (int64_t)(seq + (seq & 1) - 2 * pos - 2) >> 1;
}

/* Whether a slot that is not complete at pos holds what a writer may leave there (never written,
 * being written or abandoned for pos, or an earlier lap not yet overwritten), else corrupt. */
static bool plausible_pending(uint64_t seq, uint64_t pos) {
  if (seq == 0) return true;
  const int64_t off = lap_offset(seq, pos);
  return off <= 0 && off % SB_SHM_SLOTS == 0;
}

/* Runs the handlers of everything complete on one subscribed ring. */
static int poll_ring(sb_tp_shm_t *s, sub_t *sub) {
  int handled = 0;
  _Atomic uint64_t *headp = &s->h->chan[sub->chan].head;
  for (int guard = 0; guard < 4 * SB_SHM_SLOTS; ++guard) {
    const uint64_t head = atomic_load(headp);
    const uint64_t avail = head - sub->cursor; /* wraps harmlessly: positions are modulo 2^64 */
    if (avail == 0) break;
    if (avail > SB_SHM_MAX_JUMP) { /* moved back, or jumped: not by publishing */
      atomic_fetch_add(&s->corrupt, 1);
      sub->cursor = head;
      break;
    }
    if (avail > SB_SHM_SLOTS) { /* a ring behind: to the oldest still there */
      const uint64_t oldest = head - SB_SHM_SLOTS + 1;
      atomic_fetch_add(&s->overruns, (int64_t)(oldest - sub->cursor));
      sub->lost += (int64_t)(oldest - sub->cursor);
      sub->cursor = oldest;
      continue;
    }
    shm_slot_t *sl = sb_tp_shm_slot_at(s->h, sub->chan, sub->cursor);
    const uint64_t want = 2 * sub->cursor + 2;
    const uint64_t seq = atomic_load_explicit(&sl->seq, memory_order_acquire);
    if (seq == want && seq != 0) { /* 0: never written (the position 2^63 - 1 mod 2^63, whose
                                      complete word would be 0 too, is lost as abandoned) */
      const uint32_t len = sl->len;
      if (len > SB_SHM_SLOT_BYTES) { /* no writer wrote that: skip it */
        atomic_fetch_add(&s->corrupt, 1);
        sub->cursor++;
        continue;
      }
      memcpy(s->copy, sl->data, len);
      atomic_thread_fence(memory_order_acquire);
      if (atomic_load_explicit(&sl->seq, memory_order_relaxed) != want) continue; /* overwritten meanwhile:
                                                                                   the head tells how far */
      sub->cursor++;
      atomic_fetch_add(&s->received, 1);
      sub->handler(sub->name, s->copy, len, sub->user);
      handled++;
      continue;
    }
    /* not complete: skipped only once a later slot up to the head is (its writer died, or no
       writer wrote that word), else waited for */
    uint64_t next = sub->cursor + 1;
    while (next != head && atomic_load_explicit(&sb_tp_shm_slot_at(s->h, sub->chan, next)->seq, memory_order_acquire) !=
                               2 * next + 2)
      ++next;
    if (want != 0 && atomic_load_explicit(&sl->seq, memory_order_acquire) == want) continue; /* completed meanwhile */
    if (next == head) break;
    /* lapped since the head was read: these slots may already hold a later lap's messages; the
       overrun is counted at the top (the words are not corrupt) */
    if (atomic_load(headp) - sub->cursor > SB_SHM_SLOTS) continue;
    for (uint64_t j = sub->cursor; j != next; ++j) {
      const uint64_t sj = atomic_load_explicit(&sb_tp_shm_slot_at(s->h, sub->chan, j)->seq, memory_order_relaxed);
      const bool pending = plausible_pending(sj, j);
      atomic_fetch_add(pending ? &s->abandoned : &s->corrupt, 1);
      sub->lost += pending;
    }
    sub->cursor = next;
  }
  return handled;
}

static int poll_rings(sb_tp_shm_t *s) {
  int handled = 0;
  for (int i = 0; i < s->nsubs; ++i) handled += poll_ring(s, &s->subs[i]);
  return handled;
}

int sb_tp_shm_handle(sb_tp_shm_t *s, int timeout_ms) { return sb_tp_shm_handle_ns(s, (int64_t)timeout_ms * 1000000); }

int sb_tp_shm_handle_ns(sb_tp_shm_t *s, int64_t timeout_ns) {
  /* doorbell first, then the pending flag: a wake after this load changes the doorbell and
     makes FUTEX_WAIT return at once; a wake before it is seen in the flag */
  uint32_t bell = atomic_load_explicit(&s->h->doorbell, memory_order_acquire);
  uint32_t woken = atomic_exchange(&s->woken, 0);
  int n = poll_rings(s);
  if (n > 0 || timeout_ns <= 0 || woken) return n;
  if (s->spin_skip > 0) {
    s->spin_skip--;
  } else if (s->spin_ns > 0 && s->nsubs > 0) {
    /* poll first: the doorbell word changes with every publish on the segment (one cache line
       read per turn); the rings are read when it changed. Then sleep as below, on the last value
       read before the last look at the rings. A spin that keeps finding nothing (a peer slower
       than the spin, or a host so loaded that the peer does not run meanwhile) backs off: after
       SPIN_FAILS in a row the next 2, 4, ... up to 256 waits sleep at once. */
    const int64_t t0 = mono_ns(), spin = s->spin_ns < timeout_ns ? s->spin_ns : timeout_ns;
    for (unsigned turn = 1;; ++turn) {
      /* a few pauses, then yields: where the peer waits for this CPU (a host whose other CPUs are
         busy), it runs at once instead of after the spin */
      if (turn < 64) cpu_relax();
      else sched_yield();
      const uint32_t b = atomic_load_explicit(&s->h->doorbell, memory_order_acquire);
      if (b != bell) {
        bell = b;
        woken = atomic_exchange(&s->woken, 0);
        n = poll_rings(s);
        if (n > 0 || woken) {
          s->spin_fails = 0;
          return n;
        }
      }
      if ((turn >= 64 || turn % 16 == 0) && mono_ns() - t0 >= spin) break;
    }
    if (++s->spin_fails >= SPIN_FAILS) {
      const int k = s->spin_fails - SPIN_FAILS + 1;
      s->spin_skip = 1u << (k < 8 ? k : 8);
    }
    const int64_t spent = mono_ns() - t0;
    if (spent >= timeout_ns) return 0;
    timeout_ns -= spent;
  }
  struct timespec ts = {.tv_sec = timeout_ns / 1000000000, .tv_nsec = (long)(timeout_ns % 1000000000)};
  /* no subscription: nothing on the segment is for this handle; only sb_tp_shm_wake (woken 0 -> 1
     after the exchange above makes FUTEX_WAIT return at once). Else woken by a publish on one of
     its channels (FUTEX_WAIT_BITSET takes an absolute CLOCK_MONOTONIC time) or by sb_tp_shm_wake. */
  long rc;
  if (s->nsubs == 0) {
    rc = futex(&s->woken, FUTEX_WAIT_PRIVATE, 0, &ts);
  } else {
    struct timespec abs;
    clock_gettime(CLOCK_MONOTONIC, &abs);
    abs.tv_sec += ts.tv_sec;
    abs.tv_nsec += ts.tv_nsec;
    if (abs.tv_nsec >= 1000000000) {
      abs.tv_sec++;
      abs.tv_nsec -= 1000000000;
    }
    rc = futex_bitset(&s->h->doorbell, FUTEX_WAIT_BITSET, bell, &abs, s->sub_bits);
  }
  if (rc != 0 && errno == EFAULT && s->map_slot >= 0) {
    /* the doorbell's page is gone (the file was truncated under it): what the SIGBUS handler does
       for an access from user space; the loss is reported by sb_tp_shm_check */
    replace_with_zeros(s->map_slot);
    return 0;
  }
  if (rc != 0 && errno != EAGAIN && errno != ETIMEDOUT && errno != EINTR) return -1;
  return poll_rings(s);
}

void sb_tp_shm_set_spin_ns(sb_tp_shm_t *s, int64_t spin_ns) { s->spin_ns = spin_ns > 0 ? spin_ns : 0; }

void sb_tp_shm_wake(sb_tp_shm_t *s) {
  atomic_store(&s->woken, 1);
  if (s->nsubs == 0) { /* its waiter sleeps on s->woken (subscriptions are made before any wait) */
    futex(&s->woken, FUTEX_WAKE_PRIVATE, INT32_MAX, NULL);
    return;
  }
  /* the value changes (a waiter between its look and its sleep returns at once); the wake-up goes
     to its own bit only (another handle that drew the same bit wakes spuriously and waits again) */
  atomic_fetch_add_explicit(&s->h->doorbell, 1, memory_order_acq_rel);
  futex_bitset(&s->h->doorbell, FUTEX_WAKE_BITSET, INT32_MAX, NULL, s->wake_bit);
}

void sb_tp_shm_stats(const sb_tp_shm_t *s, sb_tp_stats_t *st) {
  st->published = atomic_load(&s->published);
  st->received = atomic_load(&s->received);
  st->overruns = atomic_load(&s->overruns);
  st->abandoned = atomic_load(&s->abandoned);
  st->too_large = atomic_load(&s->too_large);
  st->stuck_claims = atomic_load(&s->stuck_claims);
  st->corrupt = atomic_load(&s->corrupt);
}

int64_t sb_tp_shm_channel_lost(const sb_tp_shm_t *s, const char *channel) {
  int64_t n = 0;
  for (int i = 0; i < s->nsubs; ++i)
    if (!strcmp(s->subs[i].name, channel)) n += s->subs[i].lost;
  return n;
}

/* ---- health while attached ---- */

/* The file behind the mapping: lost when its memory faulted, it was truncated, removed or
 * replaced at the path. 0 or -1 with the reason. *size its size (-1 unknown). */
static int check_file(sb_tp_shm_t *s, off_t *size, char *err, size_t errlen) {
  struct stat st, ls;
  *size = -1;
  if (fstat(s->fd, &st) == 0) *size = st.st_size;
  if (map_lost(s)) {
    snprintf(err, errlen, "%s: the segment's memory faulted (SIGBUS, caught): its file was truncated (now %lld bytes "
                          "of %zu) or lost its pages; this process no longer sees the others", s->path,
             (long long)*size, TOTAL_BYTES);
    return -1;
  }
  if (*size < 0) {
    snprintf(err, errlen, "%s: fstat: %s", s->path, strerror(errno));
    return -1;
  }
  if ((size_t)st.st_size < TOTAL_BYTES) {
    snprintf(err, errlen, "%s: truncated to %lld bytes while in use (the segment is %zu bytes)", s->path,
             (long long)st.st_size, TOTAL_BYTES);
    return -1;
  }
  if (st.st_nlink == 0 || lstat(s->path, &ls) != 0) {
    snprintf(err, errlen, "%s: removed while in use (the processes attached still share it, no new one can join)",
             s->path);
    return -1;
  }
  if (ls.st_ino != s->ino || ls.st_dev != s->dev) {
    snprintf(err, errlen, "%s: replaced by another file while in use (this process still holds the old segment)",
             s->path);
    return -1;
  }
  return 0;
}

/* This handle's table entry c (channel name): unchanged since it was looked up. */
static int check_entry(sb_tp_shm_t *s, int c, const char *name, char *err, size_t errlen) {
  const shm_chan_t *e = &s->h->chan[c];
  const uint32_t st = atomic_load(&e->state);
  if (st == CH_READY && !strncmp(e->name, name, sizeof e->name)) return 0;
  atomic_fetch_add(&s->corrupt, 1);
  snprintf(err, errlen, "%s: channel table entry %d (\"%s\", in use) overwritten: state %u, name \"%.*s\"", s->path, c,
           name, st, (int)strnlen(e->name, 32), e->name);
  return -1;
}

int sb_tp_shm_check(sb_tp_shm_t *s, char *err, size_t errlen) {
  off_t size;
  if (check_file(s, &size, err, errlen) != 0) return -1;
  const shm_header_t *h = s->h;
  if (h->magic != SB_SHM_MAGIC || h->version != SB_SHM_VERSION || h->header_bytes != HEADER_BYTES ||
      h->channels != SB_SHM_CHANNELS || h->slots != SB_SHM_SLOTS || h->slot_bytes != SB_SHM_SLOT_BYTES ||
      h->total_bytes != TOTAL_BYTES || atomic_load(&h->init_done) != 1) {
    atomic_fetch_add(&s->corrupt, 1);
    snprintf(err, errlen, "%s: header overwritten while in use (magic %016llx version %u, %u channels x %u slots x %u "
                          "bytes, init_done %u)", s->path, (unsigned long long)h->magic, h->version, h->channels,
             h->slots, h->slot_bytes, atomic_load(&h->init_done));
    return -1;
  }
  for (int i = 0; i < s->nsubs; ++i)
    if (check_entry(s, s->subs[i].chan, s->subs[i].name, err, errlen) != 0) return -1;
  const uint32_t n = atomic_load(&s->npubs);
  for (uint32_t i = 0; i < n && i < PUB_CACHE; ++i)
    if (atomic_load(&s->pubs[i].ready) && check_entry(s, s->pubs[i].chan, s->pubs[i].name, err, errlen) != 0)
      return -1;
  const int64_t c = atomic_load(&s->corrupt), before = atomic_exchange(&s->corrupt_reported, c);
  if (c != before) {
    snprintf(err, errlen, "%s: %lld inconsistent ring words (heads, sequence words, lengths) skipped since the last "
                          "check, %lld in all: something other than the transport writes the segment", s->path,
             (long long)(c - before), (long long)c);
    return 1;
  }
  return 0;
}

int sb_tp_shm_can_publish(sb_tp_shm_t *s, const char *channel, char *why, size_t n) {
  off_t size = -1;
  struct stat st;
  if (fstat(s->fd, &st) == 0) size = st.st_size;
  if (map_lost(s)) {
    snprintf(why, n, "%s: this process's mapping faulted (the file is %lld bytes of %zu): nothing it writes reaches the "
                     "others", s->path, (long long)size, TOTAL_BYTES);
    return 0;
  }
  int c = -1;
  const uint32_t np = atomic_load(&s->npubs);
  for (uint32_t i = 0; i < np && i < PUB_CACHE; ++i)
    if (atomic_load(&s->pubs[i].ready) && !strcmp(s->pubs[i].name, channel)) c = s->pubs[i].chan;
  if (c < 0) {
    snprintf(why, n, "%s: never published on \"%s\" (its ring is not known without reading the table)", s->path, channel);
    return 0;
  }
  const size_t end = HEADER_BYTES + (size_t)(c + 1) * SB_SHM_SLOTS * sizeof(shm_slot_t);
  if (size < 0 || (size_t)size < end) {
    snprintf(why, n, "%s: the file is %lld bytes, \"%s\"'s ring needs %zu: gone", s->path, (long long)size, channel, end);
    return 0;
  }
  return 1;
}
