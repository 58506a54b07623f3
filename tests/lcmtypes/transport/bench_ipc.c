/*
 * bench_ipc - the floor under the plant-controller round trip, printed (not a test): a ping-pong
 * between two processes (fork), K round trips, each timed from the ping to the pong's arrival.
 *
 * usage: bench_ipc futex|spin|shm K [URL]
 *   futex  a bare futex ping-pong: each side writes a shared word and FUTEX_WAKEs the other, which
 *          sleeps in FUTEX_WAIT on it (what two processes pay to hand over a turn, no data)
 *   spin   the same, both sides spinning on the words (the cache-line transfer alone)
 *   shm    sb_transport over shm://NAME (URL): a message of a period's batch size (the default
 *          table's, 280 bytes) on one channel, answered with one of a command's size (80 bytes) on
 *          another: the transport's rings and doorbell without beamctl's threads
 * Prints "ipc MODE over K round trips [us]: median M p99 P max X".
 */
#define _GNU_SOURCE
#include <linux/futex.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "sb_transport.h"

static int64_t now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static void fwait(_Atomic uint32_t *w, uint32_t val) {
  const struct timespec ts = {1, 0}; /* a bounded wait: the peer may be gone */
  syscall(SYS_futex, (uint32_t *)w, FUTEX_WAIT, val, &ts, NULL, 0);
}
static void fwake(_Atomic uint32_t *w) { syscall(SYS_futex, (uint32_t *)w, FUTEX_WAKE, 1, NULL, NULL, 0); }

static int cmp_i64(const void *a, const void *b) {
  const int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
  return x < y ? -1 : x > y;
}

static void report(const char *mode, int64_t *rtt, int k) {
  qsort(rtt, (size_t)k, sizeof *rtt, cmp_i64);
  printf("ipc %s over %d round trips [us]: median %.2f p99 %.2f max %.1f\n", mode, k, rtt[k / 2] / 1e3,
         rtt[(int)(0.99 * (k - 1))] / 1e3, rtt[k - 1] / 1e3);
}

/* futex / spin: word 0 the ping (parent -> child), word 1 the pong, each the round's number. */
static int words(int K, int spin, int64_t *rtt) {
  _Atomic uint32_t *w = mmap(NULL, 4096, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (w == MAP_FAILED) return -1;
  atomic_store(&w[0], 0);
  atomic_store(&w[1], 0);
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    for (uint32_t i = 1; i <= (uint32_t)K + 10; ++i) {
      const int64_t t0 = now_ns();
      uint32_t v;
      while ((v = atomic_load(&w[0])) != i) {
        if (now_ns() - t0 > 2000000000) _exit(1);
        if (!spin) fwait(&w[0], v);
      }
      atomic_store(&w[1], i);
      if (!spin) fwake(&w[1]);
    }
    _exit(0);
  }
  for (uint32_t i = 1; i <= (uint32_t)K + 10; ++i) { /* 10 rounds of warm-up */
    const int64_t t0 = now_ns();
    atomic_store(&w[0], i);
    if (!spin) fwake(&w[0]);
    uint32_t v;
    while ((v = atomic_load(&w[1])) != i) {
      if (now_ns() - t0 > 2000000000) {
        kill(pid, SIGKILL);
        waitpid(pid, NULL, 0);
        return -1;
      }
      if (!spin) fwait(&w[1], v);
    }
    if (i > 10) rtt[i - 11] = now_ns() - t0;
  }
  waitpid(pid, NULL, 0);
  return 0;
}

static sb_tp_t *g_tp;
static uint8_t g_pong[80];
static volatile int g_got;
static void on_ping(const char *ch, const void *d, size_t n, void *u) {
  (void)ch; (void)d; (void)n; (void)u;
  sb_tp_publish(g_tp, "IPC_PONG", g_pong, sizeof g_pong);
  g_got++;
}
static void on_pong(const char *ch, const void *d, size_t n, void *u) {
  (void)ch; (void)d; (void)n; (void)u;
  g_got++;
}

static int shm(int K, const char *url, int64_t *rtt) {
  char err[512];
  sb_tp_t *mine = sb_tp_create(url, err, sizeof err); /* subscribed before the child can answer */
  if (!mine) { fprintf(stderr, "bench_ipc: %s\n", err); return -1; }
  sb_tp_subscribe(mine, "IPC_PONG", on_pong, NULL);
  sb_tp_subscribe(mine, "IPC_READY", on_pong, NULL);
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    g_tp = sb_tp_create(url, err, sizeof err);
    if (!g_tp || sb_tp_subscribe(g_tp, "IPC_PING", on_ping, NULL) != 0) _exit(1);
    sb_tp_publish(g_tp, "IPC_READY", "", 0);
    const int64_t t0 = now_ns();
    while (g_got < K + 10 && now_ns() - t0 < 60000000000) sb_tp_handle(g_tp, 100);
    sb_tp_destroy(g_tp);
    _exit(0);
  }
  g_tp = mine;
  uint8_t ping[280] = {0};
  int rc = 0;
  for (int64_t t0 = now_ns(); g_got == 0; sb_tp_handle(g_tp, 10)) /* the child subscribed */
    if (now_ns() - t0 > 5000000000) { rc = -1; break; }
  for (int i = 0; rc == 0 && i < K + 10; ++i) {
    g_got = 0;
    const int64_t t0 = now_ns();
    sb_tp_publish(g_tp, "IPC_PING", ping, sizeof ping);
    while (!g_got) {
      if (now_ns() - t0 > 2000000000) { rc = -1; break; }
      sb_tp_handle(g_tp, 100);
    }
    if (i >= 10) rtt[i - 10] = now_ns() - t0;
  }
  if (rc) kill(pid, SIGKILL);
  waitpid(pid, NULL, 0);
  sb_tp_destroy(g_tp);
  return rc;
}

int main(int argc, char **argv) {
  if (argc < 3 || (strcmp(argv[1], "futex") && strcmp(argv[1], "spin") && strcmp(argv[1], "shm")) ||
      (!strcmp(argv[1], "shm") && argc < 4)) {
    fprintf(stderr, "usage: bench_ipc futex|spin|shm K [shm://NAME]\n");
    return 2;
  }
  const int K = atoi(argv[2]);
  if (K < 1) return 2;
  int64_t *rtt = calloc((size_t)K, sizeof *rtt);
  const int rc = !strcmp(argv[1], "shm") ? shm(K, argv[3], rtt) : words(K, !strcmp(argv[1], "spin"), rtt);
  if (rc != 0) {
    fprintf(stderr, "bench_ipc %s: the peer stopped answering\n", argv[1]);
    return 1;
  }
  report(argv[1], rtt, K);
  free(rtt);
  return 0;
}
