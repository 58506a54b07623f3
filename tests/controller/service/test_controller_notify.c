/*
 * beamctl's systemd notification (controller/service/ctl_notify.h) alone, with this test as systemd: its
 * own NOTIFY_SOCKET (a unix datagram socket in a scratch folder), WATCHDOG_USEC = 100 ms, and a
 * "control loop" thread that counts periods served (ctl_notify_served, once a millisecond) or,
 * hung, stops counting while the process and the notify thread live on: the case a SIGSTOP of
 * the whole process cannot show. Checks READY=1 with its STATUS, WATCHDOG=1 about every 50 ms
 * while the count advances, none while it does not (after at most one look that still sees the
 * last periods), the pings back when it advances again, STOPPING=1; and the environment cases:
 * no NOTIFY_SOCKET (nothing, 0), NOTIFY_SOCKET alone (READY and STATUS, no pings), a
 * WATCHDOG_PID of another process (no pings, as sd_watchdog_enabled says) and a WATCHDOG_USEC
 * that is not a number (-1, the reason). Skipped (cmocka skip) in a build without libsystemd.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <cmocka.h>

#include "ctl_notify.h"

static char g_dir[48], g_path[96];
static int g_fd = -1;

static int64_t now_ms(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

/* Every datagram for ms milliseconds: how many contain key; the last such one in last. */
static int count_for(const char *key, int ms, char *last, size_t n) {
  int count = 0;
  const int64_t end = now_ms() + ms;
  for (int64_t left; (left = end - now_ms()) > 0;) {
    struct pollfd p = {.fd = g_fd, .events = POLLIN};
    if (poll(&p, 1, (int)left) <= 0) continue;
    char buf[512];
    const ssize_t r = recv(g_fd, buf, sizeof buf - 1, 0);
    if (r <= 0) continue;
    buf[r] = '\0';
    if (strstr(buf, key)) {
      count++;
      if (last) snprintf(last, n, "%s", buf);
    }
  }
  return count;
}

static atomic_bool g_serving, g_quit;
static void *fake_loop(void *arg) {
  (void)arg;
  while (!atomic_load(&g_quit)) {
    if (atomic_load(&g_serving)) ctl_notify_served();
    usleep(1000); /* hung or serving, this thread lives */
  }
  return NULL;
}

static int setup(void **state) {
  (void)state;
  snprintf(g_dir, sizeof g_dir, "/tmp/ctl_notify.XXXXXX");
  if (!mkdtemp(g_dir)) return -1;
  snprintf(g_path, sizeof g_path, "%s/notify.sock", g_dir);
  g_fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  struct sockaddr_un a = {.sun_family = AF_UNIX};
  snprintf(a.sun_path, sizeof a.sun_path, "%s", g_path);
  if (g_fd < 0 || bind(g_fd, (struct sockaddr *)&a, sizeof a) != 0) return -1;
  return 0;
}
static int teardown(void **state) {
  (void)state;
  close(g_fd);
  unlink(g_path);
  rmdir(g_dir);
  return 0;
}

static void environment(const char *usec, const char *pid) {
  setenv("NOTIFY_SOCKET", g_path, 1);
  if (usec) setenv("WATCHDOG_USEC", usec, 1);
  else unsetenv("WATCHDOG_USEC");
  if (pid) setenv("WATCHDOG_PID", pid, 1);
  else unsetenv("WATCHDOG_PID");
}

static void test_watchdog_only_while_serving(void **state) {
  (void)state;
  if (strncmp(ctl_notify_backend(), "libsystemd", 10) != 0) skip();
  char msg[256], last[512] = "";
  char pid[24];
  snprintf(pid, sizeof pid, "%d", (int)getpid());
  environment("100000", pid);
  assert_int_equal(ctl_notify_start(msg, sizeof msg), 1);
  printf("  %s\n", msg);
  assert_non_null(strstr(msg, "every 0.05 s"));
  pthread_t loop;
  assert_int_equal(pthread_create(&loop, NULL, fake_loop, NULL), 0);
  ctl_notify_ready("waiting for data");
  assert_int_equal(count_for("READY=1", 200, last, sizeof last), 1);
  assert_non_null(strstr(last, "STATUS=waiting for data"));
  assert_int_equal(count_for("WATCHDOG=1", 200, NULL, 0), 0); /* ready, nothing served yet */

  atomic_store(&g_serving, true);
  int n = count_for("WATCHDOG=1", 1000, last, sizeof last);
  printf("  serving: %d pings in 1 s (expected about 20), the last: %s\n", n, last);
  assert_in_range(n, 15, 22);
  assert_non_null(strstr(last, "STATUS=serving: "));

  /* hung: the loop stops counting, the notify thread lives on */
  atomic_store(&g_serving, false);
  n = count_for("WATCHDOG=1", 150, NULL, 0); /* the next look (within 50 ms) may still see the last periods */
  assert_in_range(n, 0, 1);
  n = count_for("WATCHDOG=1", 1000, NULL, 0);
  printf("  hung: %d pings in 1 s after the first 150 ms\n", n);
  assert_int_equal(n, 0);

  atomic_store(&g_serving, true);
  n = count_for("WATCHDOG=1", 1000, NULL, 0);
  printf("  serving again: %d pings in 1 s\n", n);
  assert_in_range(n, 15, 22);

  ctl_notify_stopping("stopping");
  assert_int_equal(count_for("STOPPING=1", 200, NULL, 0), 1);
  atomic_store(&g_quit, true);
  pthread_join(loop, NULL);
  assert_int_equal(count_for("WATCHDOG=1", 200, NULL, 0), 0); /* stopped: nothing more */
}

static void test_environment(void **state) {
  (void)state;
  char msg[256];
  unsetenv("NOTIFY_SOCKET");
  assert_int_equal(ctl_notify_start(msg, sizeof msg), 0); /* not under systemd: nothing */
  assert_string_equal(msg, "");
  ctl_notify_ready("x");
  ctl_notify_stopping("x");
  if (strncmp(ctl_notify_backend(), "libsystemd", 10) != 0) {
    environment("100000", NULL);
    assert_int_equal(ctl_notify_start(msg, sizeof msg), -1); /* says it cannot */
    assert_non_null(strstr(msg, "without libsystemd"));
    skip();
  }
  assert_int_equal(count_for("=", 100, NULL, 0), 0);

  /* NOTIFY_SOCKET alone, and a WATCHDOG_PID of another process: READY and STATUS, no pings */
  const char *pids[] = {NULL, "1"};
  for (int i = 0; i < 2; ++i) {
    environment(i ? "100000" : NULL, pids[i]);
    assert_int_equal(ctl_notify_start(msg, sizeof msg), 1);
    assert_non_null(strstr(msg, "no watchdog"));
    ctl_notify_ready("waiting");
    assert_int_equal(count_for("READY=1", 200, NULL, 0), 1);
    for (int k = 0; k < 100; ++k) ctl_notify_served();
    assert_int_equal(count_for("WATCHDOG=1", 300, NULL, 0), 0);
    ctl_notify_stopping("stopping");
    assert_int_equal(count_for("STOPPING=1", 200, NULL, 0), 1);
  }

  environment("soon", NULL);
  assert_int_equal(ctl_notify_start(msg, sizeof msg), -1);
  printf("  WATCHDOG_USEC=soon: %s\n", msg);
  assert_non_null(strstr(msg, "WATCHDOG_USEC=soon"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_environment),
      cmocka_unit_test(test_watchdog_only_while_serving),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
