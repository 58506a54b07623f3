/*
 * ctl_notify.h - beamctl as a systemd Type=notify service: READY=1 once the loop runs, WATCHDOG=1
 * only while periods are being served, STATUS= lines, STOPPING=1 at the end (libsystemd's
 * sd_notify; README: the service).
 *
 * The control loop only counts the periods it serves (ctl_notify_served: one relaxed atomic
 * increment, no system call, nothing that blocks or prints). A thread of this module, at normal
 * priority, looks at the count every WATCHDOG_USEC / 2 on an absolute CLOCK_MONOTONIC grid and
 * sends WATCHDOG=1 (with a STATUS= line) only when it advanced since its last look. So a loop that
 * stops serving periods (no data: the DAQ or plant gone or stalled; the loop hung or stopped)
 * stops the pings, and systemd's watchdog restarts beamctl WatchdogSec after the last one. The
 * last ping comes at most WATCHDOG_USEC / 2 (and the thread's wake-up latency) after the last
 * period served.
 *
 * Without NOTIFY_SOCKET (not started by systemd) nothing is sent and no thread runs. With
 * NOTIFY_SOCKET but no WATCHDOG_USEC the thread only updates STATUS= once a second. Built without
 * libsystemd (SMARTBEAM_HAVE_SYSTEMD undefined), every call is a no-op and ctl_notify_start says
 * so when NOTIFY_SOCKET is set.
 */
#ifndef SMARTBEAM_CTL_NOTIFY_H
#define SMARTBEAM_CTL_NOTIFY_H

#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

/* Periods served by the control loop (its only writer): read by the notify thread. */
extern _Atomic uint64_t ctl_notify_periods;

/* Control loop: one period answered from data. Lock-free, wait-free, no system call. */
static inline void ctl_notify_served(void) {
  atomic_fetch_add_explicit(&ctl_notify_periods, 1, memory_order_relaxed);
}

/* Before the loop (and before the calling thread takes SCHED_FIFO: the thread inherits the
 * caller's policy; every signal is blocked in it): reads NOTIFY_SOCKET and WATCHDOG_USEC (with
 * WATCHDOG_PID, sd_watchdog_enabled) and starts the thread. Returns 0 not under systemd (nothing
 * to do, msg empty), 1 started (msg says what: the watchdog interval or status only), -1 when
 * NOTIFY_SOCKET is set but nothing can be sent (built without libsystemd, a bad WATCHDOG_USEC,
 * the thread not created; msg says why). */
int ctl_notify_start(char *msg, size_t n);
/* The loop is about to run: READY=1 with STATUS=status; the watchdog pings may begin. */
void ctl_notify_ready(const char *status);
/* The loop ended: STOPPING=1 with STATUS=status, and the thread stops (joined: its waits are
 * timed and it is woken). Idempotent; a no-op when ctl_notify_start did not start. */
void ctl_notify_stopping(const char *status);
/* "libsystemd N" or "none" (--version). */
const char *ctl_notify_backend(void);

#endif /* SMARTBEAM_CTL_NOTIFY_H */
