/*
 * rt_util.h - real-time set-up helpers. Each reports success or why not (errno text) into a
 * caller buffer and returns 0 / -1; none is fatal by itself: the caller decides.
 */
#ifndef SMARTBEAM_RT_UTIL_H
#define SMARTBEAM_RT_UTIL_H

#include <stddef.h>
#include <stdint.h>
#include <time.h>

/* mlockall(MCL_CURRENT | MCL_FUTURE) and pre-faults stack_bytes of stack. */
int rt_lock_memory(size_t stack_bytes, char *msg, size_t len);
/* Stack size of every thread created afterwards without its own size, LCM's and GLib's
 * included (pthread_setattr_default_np). With mlockall each thread's whole stack is resident:
 * the default (RLIMIT_STACK, 8 MiB) would lock 8 MiB per thread. */
int rt_set_thread_stack(size_t bytes, char *msg, size_t len);
/* SCHED_FIFO at `priority` (1..99) for the calling thread. */
int rt_set_fifo(int priority, char *msg, size_t len);
/* Pins the calling thread to `cpu`. */
int rt_set_affinity(int cpu, char *msg, size_t len);

/* Holds /dev/cpu_dma_latency at `us` microseconds (PM QoS: keeps CPUs out of deep idle
 * states) for as long as the process lives, as cyclictest does. */
int rt_set_cpu_dma_latency(int us, char *msg, size_t len);

/* CLOCK_MONOTONIC in nanoseconds. */
int64_t rt_now_ns(void);
/* CLOCK_REALTIME in microseconds (LCM utime convention). */
int64_t rt_utime(void);
/* Sleeps until the absolute CLOCK_MONOTONIC time t_ns (restarts on EINTR unless *stop). */
void rt_sleep_until(int64_t t_ns, const volatile int *stop);
struct timespec rt_ts(int64_t ns);

#endif /* SMARTBEAM_RT_UTIL_H */
