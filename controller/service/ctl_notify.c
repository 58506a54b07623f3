/*
 * ctl_notify.c - sd_notify for beamctl (ctl_notify.h). The protocol itself is libsystemd's: a
 * datagram per call on NOTIFY_SOCKET, sent by this module's thread, never by the control loop.
 */
#define _GNU_SOURCE
#include "ctl_notify.h"

#include <errno.h>
#include <pthread.h>
#include <semaphore.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sb_rt.h"

#ifdef SMARTBEAM_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif

_Atomic uint64_t ctl_notify_periods;

#ifdef SMARTBEAM_HAVE_SYSTEMD

#define STATUS_ONLY_NS 1000000000LL /* no watchdog: STATUS= once a second */
#define MIN_STEP_NS 1000000LL       /* a WATCHDOG_USEC below 2 ms still gets 1 ms looks */

static struct {
  pthread_t thread;
  sem_t wake;            /* posted by ctl_notify_stopping */
  atomic_bool stop, ready;
  bool started;
  int64_t step_ns;       /* WATCHDOG_USEC / 2, or STATUS_ONLY_NS */
  bool watchdog;
} N;

static void *notify_thread(void *arg) {
  (void)arg;
  uint64_t last = atomic_load_explicit(&ctl_notify_periods, memory_order_relaxed);
  int64_t next = sb_rt_now_ns() + N.step_ns, last_served_ns = 0;
  bool serving = false;
  while (!atomic_load(&N.stop)) {
    const struct timespec ts = sb_rt_ts(next);
    if (sem_clockwait(&N.wake, CLOCK_MONOTONIC, &ts) == 0) continue; /* woken: look at stop */
    if (errno == EINTR) continue;
    const int64_t now = sb_rt_now_ns();
    /* an absolute grid: the pings keep WATCHDOG_USEC / 2 apart on average; after a stall of this
       thread (the host, a SIGSTOP) the grid restarts from now instead of pinging back to back */
    next += N.step_ns;
    if (next <= now) next = now + N.step_ns;
    if (!atomic_load(&N.ready)) continue;
    const uint64_t n = atomic_load_explicit(&ctl_notify_periods, memory_order_relaxed);
    if (n != last) {
      const double rate = (double)(n - last) * 1e9 / (double)N.step_ns;
      sd_notifyf(0, "%sSTATUS=serving: %llu periods, %.0f/s", N.watchdog ? "WATCHDOG=1\n" : "",
                 (unsigned long long)n, rate);
      last = n;
      last_served_ns = now;
      serving = true;
    } else if (serving) { /* once, when serving stops: what systemctl status shows */
      serving = false;
      sd_notifyf(0, "STATUS=not serving: no period answered from data for %.1f s (%llu served)%s",
                 (double)(now - last_served_ns) / 1e9, (unsigned long long)n,
                 N.watchdog ? "; the watchdog is no longer fed" : "");
    }
  }
  return NULL;
}

int ctl_notify_start(char *msg, size_t n) {
  msg[0] = '\0';
  if (!getenv("NOTIFY_SOCKET")) return 0;
  uint64_t usec = 0;
  const int w = sd_watchdog_enabled(0, &usec);
  if (w < 0) {
    snprintf(msg, n, "sd_notify: WATCHDOG_USEC=%s: %s; no READY or watchdog pings will be sent",
             getenv("WATCHDOG_USEC") ? getenv("WATCHDOG_USEC") : "", strerror(-w));
    return -1;
  }
  atomic_store(&N.stop, false);
  atomic_store(&N.ready, false);
  N.watchdog = w > 0;
  N.step_ns = N.watchdog ? (int64_t)(usec * 1000 / 2) : STATUS_ONLY_NS;
  if (N.step_ns < MIN_STEP_NS) N.step_ns = MIN_STEP_NS;
  if (sem_init(&N.wake, 0, 0) != 0) {
    snprintf(msg, n, "sd_notify: sem_init: %s", strerror(errno));
    return -1;
  }
  /* every signal blocked in the thread: the stop signals must reach the control thread (they cut
     its wait short) */
  sigset_t all;
  sigfillset(&all);
  const int rc = sb_rt_thread_create(&N.thread, notify_thread, NULL, &all);
  if (rc != 0) {
    sem_destroy(&N.wake);
    snprintf(msg, n, "sd_notify: pthread_create: %s; no READY or watchdog pings will be sent", strerror(rc));
    return -1;
  }
  N.started = true;
  if (N.watchdog)
    snprintf(msg, n, "sd_notify: watchdog %.3g s: WATCHDOG=1 every %.3g s while periods are served", usec / 1e6,
             N.step_ns / 1e9);
  else
    snprintf(msg, n, "sd_notify: no watchdog (WATCHDOG_USEC unset): READY and STATUS only");
  return 1;
}

void ctl_notify_ready(const char *status) {
  if (!N.started) return;
  sd_notifyf(0, "READY=1\nSTATUS=%s", status);
  atomic_store(&N.ready, true);
}

void ctl_notify_stopping(const char *status) {
  if (!N.started) return;
  N.started = false;
  atomic_store(&N.stop, true);
  sem_post(&N.wake);
  pthread_join(N.thread, NULL); /* it is in a timed wait or a non-blocking send */
  sem_destroy(&N.wake);
  sd_notifyf(0, "STOPPING=1\nSTATUS=%s", status);
}

#define STR_(x) #x
#define STR(x) STR_(x)
const char *ctl_notify_backend(void) { return "libsystemd " STR(SMARTBEAM_SYSTEMD_VERSION); }

#else /* no libsystemd */

int ctl_notify_start(char *msg, size_t n) {
  msg[0] = '\0';
  if (!getenv("NOTIFY_SOCKET")) return 0;
  snprintf(msg, n, "NOTIFY_SOCKET is set but this beamctl was built without libsystemd: no READY=1 (a "
                   "Type=notify unit times out at start) and no watchdog pings (install libsystemd-dev, "
                   "tools/install_deps.sh, and rebuild)");
  return -1;
}
void ctl_notify_ready(const char *status) { (void)status; }
void ctl_notify_stopping(const char *status) { (void)status; }
const char *ctl_notify_backend(void) { return "none (built without libsystemd)"; }

#endif
