/*
 * Transport tests (sb_transport.h): round trip and order over shm://, memq:// and udpm://;
 * loss under a paced stream; ring overrun and oversize accounting; every wait times out;
 * the shm segment is created 0600, refuses another layout, open permissions or another owner,
 * and recovers from a creator that died, a process killed with SIGKILL and a writer that died
 * in the middle of a message; a channel table with a dead claim and a duplicated name works,
 * and a slow claim is waited for.
 */
#define _GNU_SOURCE
#include <fcntl.h>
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
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "sb_shm.h"
#include "sb_transport.h"

static char shm_url[96], shm_path[128], shm_name[32];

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
  assert_true(r.count >= SB_SHM_SLOTS - 1);
  assert_int_equal(r.bad_order + r.bad_content, 0);
  /* larger than a slot: refused and counted */
  assert_int_equal(sb_tp_publish(a, "T.O", buf, SB_SHM_SLOT_BYTES + 1), -1);
  sb_tp_get_stats(a, &s);
  assert_int_equal(s.too_large, 1);
  sb_tp_destroy(a);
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
  /* another owner (needs root to arrange) */
  if (geteuid() == 0) {
    assert_int_equal(chown(shm_path, 65534, 65534), 0);
    assert_null(sb_tp_create(shm_url, err, sizeof err));
    printf("  refused: %s\n", err);
    assert_non_null(strstr(err, "owned by uid 65534"));
    assert_int_equal(chown(shm_path, 0, 0), 0);
  } else {
    printf("  another owner: not checked (needs root to chown the segment)\n");
  }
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
  /* a creator that died between shm_open and ftruncate left an empty file */
  unlink(shm_path);
  int fd = open(shm_path, O_CREAT | O_RDWR, 0600);
  assert_true(fd >= 0);
  close(fd);
  sb_tp_t *a = sb_tp_create(shm_url, err, sizeof err);
  assert_non_null(a);
  sb_tp_destroy(a);
  /* a creator that died before marking the header initialised */
  fd = open(shm_path, O_RDWR);
  shm_header_t *h = mmap(NULL, sizeof *h, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  atomic_store(&h->init_done, 0);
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
  shm_slot_t *sl = sb_shm_slot_at(base, ch, pos);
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

static int teardown(void **st) {
  (void)st;
  unlink(shm_path);
  return 0;
}

int main(void) {
  snprintf(shm_name, sizeof shm_name, "ttest%d", (int)getpid());
  snprintf(shm_url, sizeof shm_url, "shm://%s", shm_name);
  snprintf(shm_path, sizeof shm_path, "/dev/shm/smartbeam.%s", shm_name);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_teardown(test_round_trip_shm, teardown),
      cmocka_unit_test(test_round_trip_memq),
      cmocka_unit_test(test_round_trip_udpm),
      cmocka_unit_test_teardown(test_overrun_and_oversize, teardown),
      cmocka_unit_test_teardown(test_waits_time_out, teardown),
      cmocka_unit_test_teardown(test_private_wake_and_ns_wait, teardown),
      cmocka_unit_test_teardown(test_created_0600_and_refusals, teardown),
      cmocka_unit_test_teardown(test_recovery, teardown),
      cmocka_unit_test_teardown(test_channel_table, teardown),
      cmocka_unit_test_teardown(test_slow_claim, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
