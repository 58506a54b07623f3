/*
 * Transport tests (sb_transport.h): round trip and order over shm://, memq:// and udpm://;
 * loss under a paced stream; ring overrun and oversize accounting, and a reader lapped again and
 * again by a writer in another process (every message received or counted lost); every wait times out;
 * the shm segment is created 0600, refuses another layout, open permissions or another owner,
 * and recovers from a creator that died, a process killed with SIGKILL and a writer that died
 * in the middle of a message; a channel table with a dead claim and a duplicated name works,
 * and a slow claim is waited for. Hostile segments (issue 13): what is at the path and not a
 * segment of ours (FIFO, symlink, device, directory, empty or half-initialised file) is refused
 * by name and left alone; creation allocates the whole segment or fails cleanly (a file size
 * limit, a full tmpfs); a segment truncated, removed or replaced while attached, or whose header
 * or channel table is overwritten, is reported lost without a SIGBUS; heads moved back or near
 * 2^64, foreign sequence words and lengths are skipped, counted, never replayed.
 * Three cases need privileges, each run alone (test_transport CASE, its own ctest test) and
 * skipped with the reason (exit 77) where the operation is refused: another owner
 * (test_other_owner: chown, CAP_CHOWN), a device at the path (test_device_at_path: mknod,
 * CAP_MKNOD), a full tmpfs (test_full_tmpfs: a private mount namespace, CAP_SYS_ADMIN).
 */
#define _GNU_SOURCE
#include <fcntl.h>
#include <sched.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/sysmacros.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>
#include <errno.h>

#include "sb_shm.h"
#include "sb_transport.h"

static char shm_url[96], shm_path[128], shm_name[32];

/* A privileged case whose operation was refused: says why, and main exits 77 (ctest's skip). */
static int g_skipped;
#define SKIP_BECAUSE(...)  \
  do {                     \
    printf("SKIP: ");      \
    printf(__VA_ARGS__);   \
    printf("\n");          \
    g_skipped = 1;         \
    skip();                \
  } while (0)

static int64_t now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

typedef struct rx {
  int count, bad_order, bad_content;
  uint32_t expect;
} rx_t;

static void on_msg(const char *ch, const void *data, size_t len, void *user) {
  (void)ch;
  rx_t *r = user;
  uint32_t seq;
  memcpy(&seq, data, sizeof seq);
  if (seq < r->expect) r->bad_order++;  /* a gap is loss, counted by the caller; going back is not */
  r->expect = seq + 1;
  const uint8_t *b = data;
  for (size_t i = 4; i < len; ++i)
    if (b[i] != (uint8_t)(seq + i)) { r->bad_content++; break; }
  r->count++;
}

/* Two handles on the test segment; b subscribed to ch with on_msg counting into r. */
static void shm_pair(sb_tp_t **a, sb_tp_t **b, const char *ch, rx_t *r) {
  char err[256];
  *a = sb_tp_create(shm_url, err, sizeof err);
  *b = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(*a);
  assert_non_null(*b);
  assert_int_equal(sb_tp_subscribe(*b, ch, on_msg, r), 0);
}

static void make_msg(uint8_t *buf, uint32_t seq, size_t len) {
  memcpy(buf, &seq, sizeof seq);
  for (size_t i = 4; i < len; ++i) buf[i] = (uint8_t)(seq + i);
}

/* A publishes K messages of varying size, paced; B receives them in order and intact, and all
 * of them unless the transport is lossy (udpm: at most max_loss of them may be missing). */
static void round_trip(const char *url, int K, int pace_us, double max_loss) {
  char err[256];
  sb_tp_t *a = sb_tp_create(url, err, sizeof err), *b = sb_tp_create(url, err, sizeof err);
  assert_non_null(a);
  assert_non_null(b);
  rx_t r = {0};
  assert_int_equal(sb_tp_subscribe(b, "T.X", on_msg, &r), 0);
  uint8_t buf[4096];
  for (int k = 0; k < K; ++k) {
    const size_t len = 4 + (size_t)(k * 37) % 2000;
    make_msg(buf, (uint32_t)k, len);
    assert_int_equal(sb_tp_publish(a, "T.X", buf, len), 0);
    if (pace_us) {
      const struct timespec ts = {0, pace_us * 1000};
      nanosleep(&ts, NULL);
    }
    while (sb_tp_handle(b, 0) > 0) {
    }
  }
  for (int i = 0; i < 50 && r.count < K; ++i) sb_tp_handle(b, 20);
  printf("  %s: %d of %d received (loss %.2f%%), %d out of order, %d corrupted\n", url, r.count, K,
         100.0 * (K - r.count) / K, r.bad_order, r.bad_content);
  if (max_loss == 0) assert_int_equal(r.count, K);
  else assert_true(K - r.count <= max_loss * K);
  assert_int_equal(r.bad_order, 0);
  assert_int_equal(r.bad_content, 0);
  sb_tp_destroy(a);
  sb_tp_destroy(b);
}

static void test_round_trip_shm(void **st) {
  (void)st;
  round_trip(shm_url, 5000, 0, 0.0);
}
static void test_round_trip_memq(void **st) {
  (void)st;
  /* memq is in-process: one instance both publishes and receives */
  char err[256];
  sb_tp_t *a = sb_tp_create("memq://", err, sizeof err);
  assert_non_null(a);
  rx_t r = {0};
  assert_int_equal(sb_tp_subscribe(a, "T.X", on_msg, &r), 0);
  uint8_t buf[4096];
  for (int k = 0; k < 1000; ++k) {
    make_msg(buf, (uint32_t)k, 4 + (size_t)k % 900);
    assert_int_equal(sb_tp_publish(a, "T.X", buf, 4 + (size_t)k % 900), 0);
    while (sb_tp_handle(a, 0) > 0) {
    }
  }
  assert_int_equal(r.count, 1000);
  assert_int_equal(r.bad_order + r.bad_content, 0);
  sb_tp_destroy(a);
}
static void test_round_trip_udpm(void **st) {
  (void)st;
  char url[96];
  snprintf(url, sizeof url, "udpm://239.255.76.67:%d?ttl=0", 20000 + getpid() % 20000);
  /* UDP may drop under load (the lockstep protocol re-sends); loss is measured, bounded at 5% */
  round_trip(url, 2000, 50, 0.05);
}

static void test_overrun_and_oversize(void **st) {
  (void)st;
  sb_tp_t *a, *b;
  rx_t r = {0};
  shm_pair(&a, &b, "T.O", &r);
  uint8_t buf[SB_SHM_SLOT_BYTES + 16];
  const int K = 5 * SB_SHM_SLOTS;
  for (int k = 0; k < K; ++k) {  /* B does not read: the ring wraps several times */
    make_msg(buf, (uint32_t)k, 64);
    assert_int_equal(sb_tp_publish(a, "T.O", buf, 64), 0);
  }
  r.expect = (uint32_t)(K - SB_SHM_SLOTS + 1);
  while (sb_tp_handle(b, 0) > 0) {
  }
  sb_tp_stats_t s;
  sb_tp_get_stats(b, &s);
  printf("  overrun: %d published, %d received (the newest), %lld counted lost\n", K, r.count, (long long)s.overruns);
  assert_int_equal(r.count + s.overruns, K);
  assert_int_equal(sb_tp_channel_lost(b, "T.O"), s.overruns); /* the channel's share: all of it */
  assert_int_equal(sb_tp_channel_lost(b, "T.X"), 0);          /* not subscribed */
  assert_true(r.count >= SB_SHM_SLOTS - 1);
  assert_int_equal(r.bad_order + r.bad_content, 0);
  /* larger than a slot: refused and counted */
  assert_int_equal(sb_tp_publish(a, "T.O", buf, SB_SHM_SLOT_BYTES + 1), -1);
  sb_tp_get_stats(a, &s);
  assert_int_equal(s.too_large, 1);
  sb_tp_destroy(a);
  sb_tp_destroy(b);
}

/* A reader lapped again and again by a writer in another process (it reads slower than the
 * writer publishes): every message is received or counted lost (overruns, abandoned), nothing
 * counted as a corrupt word (a slot overwritten by a later lap between the reader's look at the
 * head and at the slot was counted corrupt, not lost, and the check warned of a foreign writer). */
static void slow_handler(const char *ch, const void *data, size_t len, void *user) {
  on_msg(ch, data, len, user);
  const int64_t until = now_ns() + 2000;
  while (now_ns() < until) {
  }
}
static void test_lapped_reader(void **st) {
  (void)st;
  char err[256];
  sb_tp_t *b = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(b);
  rx_t r = {0};
  assert_int_equal(sb_tp_subscribe(b, "T.L", slow_handler, &r), 0);
  const int K = 200000;
  const pid_t w = fork();
  assert_true(w >= 0);
  if (w == 0) {
    sb_tp_t *a = sb_tp_create(shm_url, err, sizeof err);
    uint8_t buf[64];
    for (int k = 0; a && k < K; ++k) {
      make_msg(buf, (uint32_t)k, sizeof buf);
      sb_tp_publish(a, "T.L", buf, sizeof buf);
    }
    _exit(a ? 0 : 1);
  }
  int status = 0;
  while (waitpid(w, &status, WNOHANG) == 0) sb_tp_handle(b, 1);
  while (sb_tp_handle(b, 0) > 0) {
  }
  sb_tp_stats_t s;
  sb_tp_get_stats(b, &s);
  printf("  lapped: %d published, %d received, %lld overrun, %lld abandoned, %lld corrupt\n", K, r.count,
         (long long)s.overruns, (long long)s.abandoned, (long long)s.corrupt);
  assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  assert_int_equal(r.count + s.overruns + s.abandoned, K);
  assert_int_equal(s.corrupt, 0);
  assert_int_equal(sb_tp_channel_lost(b, "T.L"), s.overruns + s.abandoned);
  assert_int_equal(r.bad_order + r.bad_content, 0);
  assert_true(s.overruns > 0); /* it was lapped */
  sb_tp_destroy(b);
}

static void test_waits_time_out(void **st) {
  (void)st;
  char err[256];
  char url[96];
  snprintf(url, sizeof url, "udpm://239.255.76.67:%d?ttl=0", 20000 + (getpid() + 7) % 20000);
  const char *urls[2] = {shm_url, url};
  for (int i = 0; i < 2; ++i) {
    sb_tp_t *a = sb_tp_create(urls[i], err, sizeof err);
    assert_non_null(a);
    rx_t r = {0};
    sb_tp_subscribe(a, "T.SILENT", on_msg, &r);
    const int64_t t0 = now_ns();
    assert_int_equal(sb_tp_handle(a, 100), 0);
    const double el = (now_ns() - t0) / 1e6;
    printf("  %s: an empty wait of 100 ms returned after %.1f ms\n", urls[i], el);
    assert_true(el >= 90 && el < 1000);
    sb_tp_wake(a);  /* a pending wake-up makes the next wait return at once */
    const int64_t t1 = now_ns();
    sb_tp_handle(a, 1000);
    assert_true((now_ns() - t1) / 1e6 < 500);
    sb_tp_destroy(a);
  }
}

/* A handle without subscriptions (a publisher's, or one that only waits for sb_tp_wake) is woken
 * by its own sb_tp_wake without ringing the segment's doorbell, which would wake every reader;
 * its publishes still ring it. sb_tp_handle_ns takes a timeout below a millisecond. */
static void test_private_wake_and_ns_wait(void **st) {
  (void)st;
  sb_tp_t *a, *b;
  rx_t r = {0};
  shm_pair(&a, &b, "T.PW", &r);
  const int fd = open(shm_path, O_RDWR);
  assert_true(fd >= 0);
  shm_header_t *h = mmap(NULL, sizeof *h, PROT_READ, MAP_SHARED, fd, 0);
  close(fd);
  assert_true(h != MAP_FAILED);
  const uint32_t bell = atomic_load(&h->doorbell);
  sb_tp_wake(a);
  assert_int_equal(atomic_load(&h->doorbell), bell);
  const int64_t t0 = now_ns();
  assert_int_equal(sb_tp_handle(a, 1000), 0); /* the pending wake-up: at once */
  assert_true((now_ns() - t0) / 1e6 < 500);
  const int64_t t1 = now_ns();
  assert_int_equal(sb_tp_handle_ns(a, 200000), 0); /* 0.2 ms, nothing pending */
  const double el = (now_ns() - t1) / 1e6;
  printf("  a wait of 0.2 ms on a handle without subscriptions returned after %.3f ms\n", el);
  assert_true(el >= 0.15 && el < 500);
  uint32_t v = 7;
  assert_int_equal(sb_tp_publish(a, "T.PW", &v, sizeof v), 0);
  assert_true(atomic_load(&h->doorbell) != bell);
  for (int i = 0; i < 50 && r.count == 0; ++i) sb_tp_handle_ns(b, 10000000);
  assert_int_equal(r.count, 1);
  munmap(h, sizeof *h);
  sb_tp_destroy(a);
  sb_tp_destroy(b);
}

static void test_created_0600_and_refusals(void **st) {
  (void)st;
  char err[256];
  sb_tp_t *a = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(a);
  struct stat sb;
  assert_int_equal(stat(shm_path, &sb), 0);
  assert_int_equal(sb.st_mode & 0777, 0600);
  sb_tp_destroy(a);
  /* open permissions */
  assert_int_equal(chmod(shm_path, 0644), 0);
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "gives access to other users"));
  assert_int_equal(chmod(shm_path, 0600), 0);
  /* another owner: test_other_owner (privileged) */
  /* another layout: same size, other version */
  int fd = open(shm_path, O_RDWR);
  assert_true(fd >= 0);
  shm_header_t *h = mmap(NULL, sizeof *h, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  h->version = 99;
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "another layout"));
  h->version = SB_SHM_VERSION;
  munmap(h, sizeof *h);
  /* another size */
  assert_int_equal(truncate(shm_path, 4096), 0);
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  assert_non_null(strstr(err, "another layout"));
  unlink(shm_path);
  /* bad URLs and channel names */
  assert_null(sb_tp_create("shm://", err, sizeof err));
  assert_null(sb_tp_create("shm://a/b", err, sizeof err));
  assert_null(sb_tp_create("http://x", err, sizeof err));
  assert_int_equal(sb_tp_valid_channel("BEAM CMD"), 0);
  assert_int_equal(sb_tp_valid_channel(""), 0);
  assert_int_equal(sb_tp_valid_channel("BEAM_CMD"), 1);
}

static void test_recovery(void **st) {
  (void)st;
  char err[256];
  /* the path only ever holds a complete segment (created unnamed, linked when initialised): an
     empty file (an older creator that died before ftruncate) or a header never marked
     initialised is not one of ours to remove; refused, left in place */
  unlink(shm_path);
  int fd = open(shm_path, O_CREAT | O_RDWR, 0600);
  assert_true(fd >= 0);
  close(fd);
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "an empty regular file"));
  assert_int_equal(access(shm_path, F_OK), 0);
  unlink(shm_path);
  sb_tp_t *a = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(a);
  sb_tp_destroy(a);
  fd = open(shm_path, O_RDWR);
  shm_header_t *h = mmap(NULL, sizeof *h, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  atomic_store(&h->init_done, 0);
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "not initialised"));
  atomic_store(&h->init_done, 1);
  munmap(h, sizeof *h);
  a = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(a);
  /* a process killed with SIGKILL while publishing: the segment stays usable */
  const pid_t pid = fork();
  if (pid == 0) {
    sb_tp_t *c = sb_tp_create(shm_url, err, sizeof err);
    uint8_t buf[256];
    for (uint32_t k = 0;; ++k) {
      make_msg(buf, k, sizeof buf);
      sb_tp_publish(c, "T.K", buf, sizeof buf);
    }
  }
  usleep(20000);
  kill(pid, SIGKILL);
  waitpid(pid, NULL, 0);
  sb_tp_t *b = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(b);
  rx_t r = {0};
  assert_int_equal(sb_tp_subscribe(b, "T.K", on_msg, &r), 0);
  /* a writer that dies mid-message: it reserved a slot and never completed it */
  fd = open(shm_path, O_RDWR);
  h = mmap(NULL, HEADER_BYTES, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  int ch = -1;
  for (int i = 0; i < SB_SHM_CHANNELS; ++i)
    if (!strcmp(h->chan[i].name, "T.K")) ch = i;
  assert_true(ch >= 0);
  const uint64_t pos = atomic_fetch_add(&h->chan[ch].head, 1);
  fd = open(shm_path, O_RDWR);
  uint8_t *base = mmap(NULL, TOTAL_BYTES, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  shm_slot_t *sl = sb_tp_shm_slot_at(base, ch, pos);
  atomic_store(&sl->seq, 2 * pos + 1);  /* in progress, forever */
  uint8_t buf[256];
  make_msg(buf, 1000, sizeof buf);
  r.expect = 1000;
  assert_int_equal(sb_tp_publish(a, "T.K", buf, sizeof buf), 0);
  for (int i = 0; i < 10 && r.count == 0; ++i) sb_tp_handle(b, 10);
  sb_tp_stats_t s;
  sb_tp_get_stats(b, &s);
  printf("  recovery: after a dead writer, %d message(s) received, %lld slot(s) abandoned\n", r.count, (long long)s.abandoned);
  assert_int_equal(r.count, 1);
  assert_int_equal(s.abandoned, 1);
  assert_int_equal(sb_tp_channel_lost(b, "T.K"), 1);
  munmap(base, TOTAL_BYTES);
  munmap(h, HEADER_BYTES);
  sb_tp_destroy(a);
  sb_tp_destroy(b);
}

/* A new segment with a transport `a` on it, and its header mapped for the test to edit. */
static shm_header_t *fresh_segment(sb_tp_t **a) {
  char err[256];
  unlink(shm_path);
  *a = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(*a);
  const int fd = open(shm_path, O_RDWR);
  assert_true(fd >= 0);
  shm_header_t *h = mmap(NULL, HEADER_BYTES, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  assert_true(h != MAP_FAILED);
  return h;
}

/* The channel table after crashes and races: an entry left half-claimed (CH_CLAIMING) by a
 * process killed inside its claim is passed over, and each handle waits on it once (its first
 * lookup), never again on later publishes; a name claimed twice by a race (two READY entries)
 * is used through the lower entry by everyone. */
static void test_channel_table(void **st) {
  (void)st;
  char err[256];
  sb_tp_t *a;
  shm_header_t *h = fresh_segment(&a);
  atomic_store(&h->chan[0].state, CH_CLAIMING); /* killed inside its claim, forever */
  snprintf(h->chan[3].name, sizeof h->chan[3].name, "T.D");
  snprintf(h->chan[5].name, sizeof h->chan[5].name, "T.D");
  atomic_store(&h->chan[3].state, CH_READY);
  atomic_store(&h->chan[5].state, CH_READY);
  rx_t r = {0}, d = {0};
  assert_int_equal(sb_tp_subscribe(a, "T.C", on_msg, &r), 0); /* new: claims entry 1 */
  assert_int_equal(sb_tp_subscribe(a, "T.D", on_msg, &d), 0);
  assert_int_equal(atomic_load(&h->chan[1].state), CH_READY);
  assert_string_equal(h->chan[1].name, "T.C");
  sb_tp_stats_t sa, sb;
  sb_tp_get_stats(a, &sa);
  assert_int_equal(sa.stuck_claims, 1); /* the first lookup met the dead claim, the second knew it */
  sb_tp_t *b = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(b);
  uint8_t buf[64];
  const int K = 50;
  for (int k = 0; k < K; ++k) {
    make_msg(buf, (uint32_t)k, sizeof buf);
    assert_int_equal(sb_tp_publish(b, "T.C", buf, sizeof buf), 0);
    assert_int_equal(sb_tp_publish(b, "T.D", buf, sizeof buf), 0);
    if (k % 16 == 15) sb_tp_handle(a, 0);
  }
  for (int i = 0; i < 20 && (r.count < K || d.count < K); ++i) sb_tp_handle(a, 10);
  sb_tp_get_stats(b, &sb);
  printf("  channel table: %d + %d of %d messages through a table with a dead claim and a duplicate name; "
         "stuck claims met: subscriber %lld, publisher %lld\n", r.count, d.count, K, (long long)sa.stuck_claims,
         (long long)sb.stuck_claims);
  assert_int_equal(r.count, K);
  assert_int_equal(d.count, K);
  assert_int_equal(r.bad_order + r.bad_content + d.bad_order + d.bad_content, 0);
  assert_int_equal(sb.stuck_claims, 1); /* 100 publishes: one wait on the dead entry, the first */
  assert_int_equal(atomic_load(&h->chan[3].head), K);
  assert_int_equal(atomic_load(&h->chan[5].head), 0);
  munmap(h, HEADER_BYTES);
  sb_tp_destroy(a);
  sb_tp_destroy(b);
}

/* A claim in progress whose process is preempted for milliseconds (a loaded machine) is waited
 * for, not taken for a dead one: a second process looking up the same new name meanwhile ends
 * on the same entry, so the two never use different rings for one channel. */
static void test_slow_claim(void **st) {
  (void)st;
  char err[256];
  sb_tp_t *a;
  shm_header_t *h = fresh_segment(&a);
  atomic_store(&h->chan[0].state, CH_CLAIMING); /* claimed, name not yet written */
  const pid_t pid = fork();
  if (pid == 0) { /* the claimer, descheduled for 5 ms inside its claim */
    usleep(5000);
    snprintf(h->chan[0].name, sizeof h->chan[0].name, "T.W");
    atomic_store(&h->chan[0].state, CH_READY);
    _exit(0);
  }
  rx_t r = {0};
  const int64_t t0 = now_ns();
  assert_int_equal(sb_tp_subscribe(a, "T.W", on_msg, &r), 0);
  const double waited_ms = (now_ns() - t0) / 1e6;
  waitpid(pid, NULL, 0);
  sb_tp_stats_t sa;
  sb_tp_get_stats(a, &sa);
  int named = 0;
  for (int i = 0; i < SB_SHM_CHANNELS; ++i) named += !strcmp(h->chan[i].name, "T.W");
  printf("  slow claim: the lookup waited %.1f ms for a claim held 5 ms; entries named T.W: %d; stuck claims %lld\n",
         waited_ms, named, (long long)sa.stuck_claims);
  assert_int_equal(named, 1); /* no second entry: the lookup waited */
  assert_int_equal(sa.stuck_claims, 0);
  sb_tp_t *b = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(b);
  uint8_t buf[64];
  make_msg(buf, 0, sizeof buf);
  assert_int_equal(sb_tp_publish(b, "T.W", buf, sizeof buf), 0);
  for (int i = 0; i < 20 && r.count == 0; ++i) sb_tp_handle(a, 10);
  assert_int_equal(r.count, 1);
  assert_int_equal(atomic_load(&h->chan[0].head), 1);
  munmap(h, HEADER_BYTES);
  sb_tp_destroy(a);
  sb_tp_destroy(b);
}

/* ---- hostile segments (issue 13) ---- */

/* Item 3: a FIFO, a symlink, an empty file, a directory or a device at the path is refused with
 * a message naming the path and what is there, and left exactly as it was (a symlink's target
 * is never created). */
static void test_hostile_path(void **st) {
  (void)st;
  char err[512], victim[128];
  struct stat sb;
  snprintf(victim, sizeof victim, "/tmp/sb_victim.%d", (int)getpid());
  unlink(shm_path);
  unlink(victim);
  assert_int_equal(mkfifo(shm_path, 0600), 0);
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, shm_path));
  assert_non_null(strstr(err, "is a FIFO"));
  assert_int_equal(lstat(shm_path, &sb), 0);
  assert_true(S_ISFIFO(sb.st_mode));
  unlink(shm_path);
  assert_int_equal(symlink(victim, shm_path), 0);
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "is a symbolic link to"));
  assert_non_null(strstr(err, victim));
  assert_int_equal(lstat(shm_path, &sb), 0);
  assert_true(S_ISLNK(sb.st_mode));
  assert_int_not_equal(access(victim, F_OK), 0); /* not created through the link */
  unlink(shm_path);
  const int fd = open(shm_path, O_CREAT | O_EXCL | O_RDWR, 0600);
  assert_true(fd >= 0);
  close(fd);
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "an empty regular file"));
  assert_int_equal(stat(shm_path, &sb), 0);
  assert_int_equal(sb.st_size, 0);
  unlink(shm_path);
  assert_int_equal(mkdir(shm_path, 0700), 0);
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  assert_non_null(strstr(err, "is a directory"));
  rmdir(shm_path);
  /* a device: test_device_at_path (privileged) */
}

/* Privileged (CAP_CHOWN): a segment of another owner is refused. */
static void test_other_owner(void **st) {
  (void)st;
  char err[256];
  sb_tp_t *a = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(a);
  sb_tp_destroy(a);
  if (chown(shm_path, 65534, 65534) != 0)
    SKIP_BECAUSE("another owner: chown of the segment to uid 65534: %s (needs CAP_CHOWN)", strerror(errno));
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "owned by uid 65534"));
}

/* Privileged (CAP_MKNOD): a character device at the path is refused by name and kind, and left. */
static void test_device_at_path(void **st) {
  (void)st;
  char err[512];
  struct stat sb;
  unlink(shm_path);
  if (mknod(shm_path, S_IFCHR | 0600, makedev(1, 3)) != 0) /* /dev/null's numbers */
    SKIP_BECAUSE("a device at the path: mknod: %s (needs CAP_MKNOD)", strerror(errno));
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "is a character device 1:3"));
  assert_int_equal(lstat(shm_path, &sb), 0);
  assert_true(S_ISCHR(sb.st_mode));
}

/* Creation that cannot allocate, in a child: under a file size limit (variant 0) or on a 4 MiB
 * tmpfs over /dev/shm in a private mount namespace (variant 1). The child's exit status: 0 refused
 * as it should be, 77 no private mount here (the reason printed), else what went wrong. */
static int create_short_of_room(int variant) {
  char size[32];
  snprintf(size, sizeof size, "%zu bytes", TOTAL_BYTES);
  unlink(shm_path);
  fflush(stdout);
  const pid_t pid = fork();
  if (pid == 0) {
    if (variant == 0) {
      const struct rlimit rl = {1 << 20, 1 << 20};
      if (setrlimit(RLIMIT_FSIZE, &rl) != 0) _exit(10);
    } else {
      const char *what = "unshare(CLONE_NEWNS)";
      int ok = unshare(CLONE_NEWNS) == 0;
      if (ok && !(ok = mount("none", "/", NULL, MS_REC | MS_PRIVATE, NULL) == 0)) what = "mount --make-rprivate /";
      if (ok && !(ok = mount("tmpfs", "/dev/shm", "tmpfs", 0, "size=4m") == 0)) what = "mount -t tmpfs /dev/shm";
      if (!ok) {
        printf("SKIP: a full tmpfs: no private mount here: %s: %s (needs CAP_SYS_ADMIN; test_allocation checks "
               "the same path under a file size limit)\n", what, strerror(errno));
        fflush(stdout);
        _exit(77);
      }
    }
    char err[512];
    sb_tp_t *t = sb_tp_create(shm_url, err, sizeof err);
    if (t) _exit(1);
    printf("  refused (%s): %s\n", variant == 0 ? "RLIMIT_FSIZE 1 MiB" : "a 4 MiB tmpfs", err);
    fflush(stdout);
    if (!strstr(err, shm_path) || !strstr(err, "cannot allocate") || !strstr(err, size)) _exit(2);
    if (variant == 1 && !strstr(err, "No space left")) _exit(3);
    _exit(access(shm_path, F_OK) == 0 ? 4 : 0); /* nothing left at the path */
  }
  int status = 0;
  assert_int_equal(waitpid(pid, &status, 0), pid);
  assert_true(WIFEXITED(status)); /* not killed by SIGXFSZ or SIGBUS */
  return WEXITSTATUS(status);
}

/* Privileged (a private mount namespace): creation on a tmpfs too small for the segment fails
 * with a message naming it and its size, without a SIGBUS, and leaves nothing. */
static void test_full_tmpfs(void **st) {
  (void)st;
  const int rc = create_short_of_room(1);
  if (rc == 77) {
    g_skipped = 1;
    skip();
  }
  assert_int_equal(rc, 0);
}

/* Item 1: the creator allocates the whole segment (no holes to fault in later), or fails with a
 * message naming the segment and its size: under a file size limit (SIGXFSZ does not kill it;
 * a full tmpfs: test_full_tmpfs). Nothing is left behind. */
static void test_allocation(void **st) {
  (void)st;
  assert_int_equal(create_short_of_room(0), 0);
  char err[256];
  sb_tp_t *a = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(a);
  struct stat sb;
  assert_int_equal(stat(shm_path, &sb), 0);
  printf("  a new segment: %lld of %zu bytes allocated\n", (long long)sb.st_blocks * 512, TOTAL_BYTES);
  assert_true((size_t)sb.st_blocks * 512 >= TOTAL_BYTES);
  sb_tp_destroy(a);
}

/* Item 1: a segment truncated while attached: the check names it; an access that faults is
 * caught (zero pages over that mapping), the process lives, and the loss is reported; a SIGBUS
 * outside any segment still gets the default action. */
static void test_truncated_while_attached(void **st) {
  (void)st;
  sb_tp_t *a, *b;
  rx_t r = {0};
  shm_pair(&a, &b, "T.TR", &r);
  uint8_t buf[64];
  char why[512];
  make_msg(buf, 0, sizeof buf);
  assert_int_equal(sb_tp_publish(a, "T.TR", buf, sizeof buf), 0);
  for (int i = 0; i < 20 && r.count == 0; ++i) sb_tp_handle(b, 10);
  assert_int_equal(r.count, 1);
  assert_int_equal(sb_tp_check(a, why, sizeof why), 0);
  assert_int_equal(sb_tp_can_publish(a, "T.TR", why, sizeof why), 1);
  assert_int_equal(truncate(shm_path, (off_t)(TOTAL_BYTES / 2)), 0);
  assert_int_equal(sb_tp_check(b, why, sizeof why), -1);
  printf("  lost: %s\n", why);
  assert_non_null(strstr(why, "truncated to"));
  assert_int_equal(truncate(shm_path, 0), 0);
  make_msg(buf, 1, sizeof buf);
  assert_int_equal(sb_tp_publish(a, "T.TR", buf, sizeof buf), 0); /* faults, caught: into zeros */
  assert_true(sb_tp_handle(b, 10) >= 0);                          /* the same */
  assert_int_equal(sb_tp_check(a, why, sizeof why), -1);
  printf("  lost: %s\n", why);
  assert_non_null(strstr(why, "faulted (SIGBUS, caught)"));
  assert_int_equal(sb_tp_can_publish(a, "T.TR", why, sizeof why), 0);
  printf("  cannot publish: %s\n", why);
  assert_int_equal(sb_tp_check(b, why, sizeof why), -1);
  sb_tp_destroy(a);
  sb_tp_destroy(b);
  unlink(shm_path);
  const pid_t pid = fork();
  if (pid == 0) { /* the handler chains: a fault in another mapping kills as before */
    signal(SIGBUS, SIG_DFL); /* not cmocka's handler, in this child */
    char err[256], tmp[64];
    sb_tp_t *t = sb_tp_create(shm_url, err, sizeof err);
    if (!t) _exit(1);
    snprintf(tmp, sizeof tmp, "/tmp/sb_bus.%d", (int)getpid());
    const int fd = open(tmp, O_CREAT | O_RDWR | O_TRUNC, 0600);
    if (fd < 0 || ftruncate(fd, 4096) != 0) _exit(2);
    volatile uint8_t *m = mmap(NULL, 4096, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    unlink(tmp);
    if (m == MAP_FAILED || ftruncate(fd, 0) != 0) _exit(3);
    m[0] = 1; /* SIGBUS */
    _exit(4);
  }
  int status = 0;
  assert_int_equal(waitpid(pid, &status, 0), pid);
  assert_true(WIFSIGNALED(status));
  assert_int_equal(WTERMSIG(status), SIGBUS);
}

/* Item 5: a segment removed while attached: lost (no new process can join), but the processes
 * attached still share it, so a last command still reaches them; replaced by another file (a
 * hard link keeps the old one alive): lost as well. */
static void test_removed_while_attached(void **st) {
  (void)st;
  sb_tp_t *a, *b;
  rx_t r = {0};
  shm_pair(&a, &b, "T.RM", &r);
  uint8_t buf[64];
  char why[512], err[256];
  make_msg(buf, 0, sizeof buf);
  assert_int_equal(sb_tp_publish(a, "T.RM", buf, sizeof buf), 0);
  assert_int_equal(sb_tp_check(a, why, sizeof why), 0);
  assert_int_equal(unlink(shm_path), 0);
  assert_int_equal(sb_tp_check(a, why, sizeof why), -1);
  printf("  lost: %s\n", why);
  assert_non_null(strstr(why, "removed while in use"));
  assert_int_equal(sb_tp_can_publish(a, "T.RM", why, sizeof why), 1);
  make_msg(buf, 1, sizeof buf);
  assert_int_equal(sb_tp_publish(a, "T.RM", buf, sizeof buf), 0);
  for (int i = 0; i < 20 && r.count < 2; ++i) sb_tp_handle(b, 10);
  assert_int_equal(r.count, 2);
  sb_tp_t *c = sb_tp_create(shm_url, err, sizeof err); /* a new segment at the path */
  assert_non_null(c);
  assert_int_equal(sb_tp_check(c, why, sizeof why), 0);
  assert_int_equal(sb_tp_check(b, why, sizeof why), -1);
  char keep[160], other[160];
  snprintf(keep, sizeof keep, "%s.keep", shm_path);
  snprintf(other, sizeof other, "%s.other", shm_path);
  assert_int_equal(link(shm_path, keep), 0);
  const int fd = open(other, O_CREAT | O_EXCL | O_RDWR, 0600);
  assert_true(fd >= 0);
  close(fd);
  assert_int_equal(rename(other, shm_path), 0);
  assert_int_equal(sb_tp_check(c, why, sizeof why), -1);
  printf("  lost: %s\n", why);
  assert_non_null(strstr(why, "replaced by another file"));
  unlink(keep);
  sb_tp_destroy(a);
  sb_tp_destroy(b);
  sb_tp_destroy(c);
}

static uint64_t lcg(uint64_t *x) {
  *x = *x * 6364136223846793005ull + 1442695040888963407ull;
  return *x ^ (*x >> 29);
}

/* Item 2: random bytes over the header: an attacher refuses it, a handle attached reports it
 * lost (the rings still carry a last command); a corrupted table entry is refused; every entry
 * CLAIMING mid-run: publishes on established channels neither wait nor fail, and the check
 * reports it; a new channel then fails naming the stuck entries. */
static void test_header_overwritten(void **st) {
  (void)st;
  char err[512], why[512];
  sb_tp_t *a;
  shm_header_t *h = fresh_segment(&a);
  rx_t r = {0};
  assert_int_equal(sb_tp_subscribe(a, "T.H", on_msg, &r), 0);
  sb_tp_t *b = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(b);
  uint8_t buf[64];
  make_msg(buf, 0, sizeof buf);
  assert_int_equal(sb_tp_publish(b, "T.H", buf, sizeof buf), 0);
  assert_int_equal(sb_tp_check(b, why, sizeof why), 0);
  static uint8_t saved[HEADER_BYTES];
  memcpy(saved, (void *)h, HEADER_BYTES);
  uint64_t x = 42;
  for (size_t i = 0; i < HEADER_BYTES; ++i) ((volatile uint8_t *)h)[i] = (uint8_t)lcg(&x);
  assert_int_equal(sb_tp_check(b, why, sizeof why), -1);
  printf("  lost: %s\n", why);
  assert_non_null(strstr(why, "header overwritten"));
  sb_tp_stats_t s;
  sb_tp_get_stats(b, &s);
  assert_true(s.corrupt >= 1);
  assert_int_equal(sb_tp_can_publish(b, "T.H", why, sizeof why), 1); /* its ring: intact */
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "another layout"));
  memcpy((void *)h, saved, HEADER_BYTES);
  atomic_store(&h->chan[2].state, 0x5a);
  assert_null(sb_tp_create(shm_url, err, sizeof err));
  printf("  refused: %s\n", err);
  assert_non_null(strstr(err, "channel table entry 2 corrupted"));
  atomic_store(&h->chan[2].state, CH_FREE);
  /* every entry CLAIMING, mid-run */
  for (int i = 0; i < SB_SHM_CHANNELS; ++i) atomic_store(&h->chan[i].state, CH_CLAIMING);
  const int64_t t0 = now_ns();
  for (int k = 1; k <= 50; ++k) {
    make_msg(buf, (uint32_t)k, sizeof buf);
    assert_int_equal(sb_tp_publish(b, "T.H", buf, sizeof buf), 0);
  }
  const double ms = (now_ns() - t0) / 1e6;
  for (int i = 0; i < 20 && r.count < 51; ++i) sb_tp_handle(a, 10);
  printf("  every table entry CLAIMING: 50 publishes in %.2f ms, %d of 51 received\n", ms, r.count);
  assert_true(ms < 40); /* no 50 ms claim wait */
  assert_int_equal(r.count, 51);
  assert_int_equal(sb_tp_check(b, why, sizeof why), -1);
  printf("  lost: %s\n", why);
  assert_non_null(strstr(why, "channel table entry"));
  sb_tp_t *c = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(c);
  assert_int_equal(sb_tp_subscribe(c, "T.NEW", on_msg, &r), -1); /* the reason: below */
  munmap(h, HEADER_BYTES);
  sb_tp_destroy(a);
  sb_tp_destroy(b);
  sb_tp_destroy(c);
}

/* Item 2: ring words no writer wrote: a head moved near 2^64 or back is resynchronised (counted,
 * nothing replayed, the messages after it arrive, across the wrap of 2^64); a foreign sequence
 * word ahead of a reader does not send it back over the ring; a length over a slot and
 * reserved slots with random words are skipped and counted; the check warns once. */
static void test_ring_words_corrupted(void **st) {
  (void)st;
  sb_tp_t *a, *b;
  rx_t r = {0};
  shm_pair(&a, &b, "T.RW", &r);
  const int fd = open(shm_path, O_RDWR);
  assert_true(fd >= 0);
  uint8_t *base = mmap(NULL, TOTAL_BYTES, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  assert_true(base != MAP_FAILED);
  shm_header_t *h = (shm_header_t *)base;
  int ch = -1;
  for (int i = 0; i < SB_SHM_CHANNELS; ++i)
    if (!strcmp(h->chan[i].name, "T.RW")) ch = i;
  assert_true(ch >= 0);
  uint8_t buf[64];
  uint32_t k = 0;
#define PUB(n)                                                          \
  for (int i_ = 0; i_ < (n); ++i_) {                                    \
    make_msg(buf, k++, sizeof buf);                                     \
    assert_int_equal(sb_tp_publish(a, "T.RW", buf, sizeof buf), 0);     \
  }
#define DRAIN() for (int i_ = 0; i_ < 5; ++i_) sb_tp_handle(b, 2)
  PUB(5);
  DRAIN();
  assert_int_equal(r.count, 5);
  char why[512];
  assert_int_equal(sb_tp_check(b, why, sizeof why), 0);
  sb_tp_stats_t s;
  /* a head near 2^64 */
  atomic_store(&h->chan[ch].head, UINT64_MAX - 2);
  DRAIN();
  PUB(10);
  DRAIN();
  sb_tp_get_stats(b, &s);
  printf("  head near 2^64: %d of 15 received (the one at 2^64 - 1 abandoned), %lld corrupt, head now %llu\n", r.count, (long long)s.corrupt,
         (unsigned long long)atomic_load(&h->chan[ch].head));
  assert_int_equal(r.count, 14);
  assert_int_equal(s.corrupt, 1);
  assert_int_equal(s.abandoned, 1);
  /* a head moved back */
  atomic_store(&h->chan[ch].head, atomic_load(&h->chan[ch].head) - 3);
  DRAIN();
  PUB(3);
  DRAIN();
  assert_int_equal(r.count, 17);
  sb_tp_get_stats(b, &s);
  assert_int_equal(s.corrupt, 2);
  /* a foreign sequence word just ahead of the reader */
  uint64_t hd = atomic_load(&h->chan[ch].head);
  atomic_store(&sb_tp_shm_slot_at(base, ch, hd + 1)->seq, 0x9e3779b97f4a7c16ull);
  PUB(1);
  DRAIN();
  PUB(1);
  DRAIN();
  assert_int_equal(r.count, 19);
  /* a length over a slot on a complete slot */
  hd = atomic_load(&h->chan[ch].head);
  PUB(1);
  sb_tp_shm_slot_at(base, ch, hd)->len = 0xffffffffu;
  PUB(1);
  DRAIN();
  assert_int_equal(r.count, 20);
  sb_tp_get_stats(b, &s);
  assert_int_equal(s.corrupt, 3);
  /* three reserved slots with random sequence words, then a message */
  hd = atomic_fetch_add(&h->chan[ch].head, 3);
  uint64_t x = 7;
  for (uint64_t j = hd; j != hd + 3; ++j) atomic_store(&sb_tp_shm_slot_at(base, ch, j)->seq, lcg(&x) | 2);
  k += 3; /* the positions the reader loses */
  PUB(1);
  DRAIN();
  sb_tp_get_stats(b, &s);
  printf("  ring words: %d received, %d out of order, %lld corrupt, %lld abandoned\n", r.count, r.bad_order,
         (long long)s.corrupt, (long long)s.abandoned);
  assert_int_equal(r.count, 21);
  assert_int_equal(s.corrupt + s.abandoned, 7);
  assert_int_equal(r.bad_order + r.bad_content, 0); /* nothing replayed */
  assert_int_equal(sb_tp_check(b, why, sizeof why), 1);
  printf("  warning: %s\n", why);
  assert_non_null(strstr(why, "inconsistent ring words"));
  assert_int_equal(sb_tp_check(b, why, sizeof why), 0); /* said once */
#undef PUB
#undef DRAIN
  munmap(base, TOTAL_BYTES);
  sb_tp_destroy(a);
  sb_tp_destroy(b);
}

static int teardown(void **st) {
  (void)st;
  unlink(shm_path);
  return 0;
}

/* test_transport: every case that needs no privilege. test_transport CASE: that case alone (the
 * privileged ones: test_other_owner, test_device_at_path, test_full_tmpfs); exit 77 when it was
 * skipped for want of the privilege. */
int main(int argc, char **argv) {
  snprintf(shm_name, sizeof shm_name, "ttest%d", (int)getpid());
  snprintf(shm_url, sizeof shm_url, "shm://%s", shm_name);
  snprintf(shm_path, sizeof shm_path, "/dev/shm/smartbeam.%s", shm_name);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_teardown(test_round_trip_shm, teardown),
      cmocka_unit_test(test_round_trip_memq),
      cmocka_unit_test(test_round_trip_udpm),
      cmocka_unit_test_teardown(test_overrun_and_oversize, teardown),
      cmocka_unit_test_teardown(test_lapped_reader, teardown),
      cmocka_unit_test_teardown(test_waits_time_out, teardown),
      cmocka_unit_test_teardown(test_private_wake_and_ns_wait, teardown),
      cmocka_unit_test_teardown(test_created_0600_and_refusals, teardown),
      cmocka_unit_test_teardown(test_recovery, teardown),
      cmocka_unit_test_teardown(test_channel_table, teardown),
      cmocka_unit_test_teardown(test_slow_claim, teardown),
      cmocka_unit_test_teardown(test_hostile_path, teardown),
      cmocka_unit_test_teardown(test_allocation, teardown),
      cmocka_unit_test_teardown(test_truncated_while_attached, teardown),
      cmocka_unit_test_teardown(test_removed_while_attached, teardown),
      cmocka_unit_test_teardown(test_header_overwritten, teardown),
      cmocka_unit_test_teardown(test_ring_words_corrupted, teardown),
  };
  const struct CMUnitTest privileged[] = {
      cmocka_unit_test_teardown(test_other_owner, teardown),
      cmocka_unit_test_teardown(test_device_at_path, teardown),
      cmocka_unit_test_teardown(test_full_tmpfs, teardown),
  };
  if (argc < 2) return cmocka_run_group_tests(tests, NULL, NULL);
  cmocka_set_test_filter(argv[1]);
  const int rc = cmocka_run_group_tests(privileged, NULL, NULL);
  return rc ? rc : g_skipped ? 77 : 0;
}
