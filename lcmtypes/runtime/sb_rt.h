/*
 * sb_rt.h - real-time set-up helpers. Each reports success or why not (errno text) into a
 * caller buffer and returns 0 / -1; none is fatal by itself: the caller decides.
 */
#ifndef SMARTBEAM_SB_RT_H
#define SMARTBEAM_SB_RT_H

#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <time.h>

/* mlockall(MCL_CURRENT | MCL_FUTURE) and pre-faults stack_bytes of stack. */
int sb_rt_lock_memory(size_t stack_bytes, char *msg, size_t len);
/* Stack size of every thread created afterwards without its own size, LCM's and GLib's
 * included (pthread_setattr_default_np). With mlockall each thread's whole stack is resident:
 * the default (RLIMIT_STACK, 8 MiB) would lock 8 MiB per thread. */
int sb_rt_set_thread_stack(size_t bytes, char *msg, size_t len);
/* SCHED_FIFO at `priority` (1..99) for the calling thread. */
int sb_rt_set_fifo(int priority, char *msg, size_t len);
/* Pins the calling thread to `cpu`. */
int sb_rt_set_affinity(int cpu, char *msg, size_t len);

/* Holds /dev/cpu_dma_latency at `us` microseconds (PM QoS: keeps CPUs out of deep idle
 * states) for as long as the process lives, as cyclictest does. */
int sb_rt_set_cpu_dma_latency(int us, char *msg, size_t len);

/* CLOCK_MONOTONIC in nanoseconds. */
int64_t sb_rt_now_ns(void);
/* CLOCK_REALTIME in microseconds (LCM utime convention). */
int64_t sb_rt_utime(void);
/* The stop flags are atomic_int, written by signal handlers and by other threads: lock-free, so a
 * handler may store to them (C11 7.14.1.1). */
_Static_assert(ATOMIC_INT_LOCK_FREE == 2, "atomic_int must be lock-free: the stop flags are set in signal handlers");
/* Sleeps until the absolute CLOCK_MONOTONIC time t_ns (restarts on EINTR unless *stop). */
void sb_rt_sleep_until(int64_t t_ns, const atomic_int *stop);
/* The same, on time: a thread woken after a sleep of milliseconds is late by 30-60 us median
 * (hundreds at p90) on a virtual machine whose idle CPU halts, against ~10 us after a sleep
 * below ~0.2 ms. So this sleeps until t_ns - SB_RT_PRECISE_LEAD_NS, then in steps of at most
 * SB_RT_PRECISE_STEP_NS to t_ns - SB_RT_PRECISE_SPIN_NS, then reads the clock until t_ns (a spin of at
 * most that long, nothing when already late). */
#define SB_RT_PRECISE_LEAD_NS 250000
#define SB_RT_PRECISE_STEP_NS 50000
#define SB_RT_PRECISE_SPIN_NS 15000
void sb_rt_sleep_until_precise(int64_t t_ns, const atomic_int *stop);
struct timespec sb_rt_ts(int64_t ns);

/* The priority of an I/O thread on the control path: io_priority when given (>= 0), else one
 * below the loop's rt_priority (0: normal). */
int sb_rt_io_priority(int io_priority, int rt_priority);
/* The calling loop's policy once its I/O thread is started (that thread inherited io_prio):
 * SCHED_FIFO rt_priority when > 0 (0 / -1 with the result in msg), else back to SCHED_OTHER when
 * it took io_prio for the I/O thread. 1 when nothing was asked (msg untouched). */
int sb_rt_set_loop_policy(int rt_priority, int io_prio, char *msg, size_t len);

/* pthread_create with the signals of `block` blocked in the new thread; the caller's own mask is
 * left as it was. 0, or pthread_create's error number. */
int sb_rt_thread_create(pthread_t *thread, void *(*fn)(void *), void *arg, const sigset_t *block);

/* Starts a process's I/O side the way both programs do: the calling thread takes the I/O priority
 * (sb_rt_io_priority) while create(arg) runs, with the signals of stop_set blocked, so that every
 * thread it starts (the I/O thread, LCM's receive thread) inherits that policy and leaves the stop
 * signals to this thread; then this thread takes its own policy (sb_rt_set_loop_policy; `loop` names
 * it in the messages). What each step did, or why not, goes to stderr as "PROG: ..." (the
 * successes unless quiet). Returns create's result: NULL with create's reason in err. */
void *sb_rt_start_io(const char *prog, const char *loop, int io_priority, int rt_priority, bool quiet,
                  const sigset_t *stop_set, void *(*create)(void *arg, char *err, size_t errlen), void *arg, char *err,
                  size_t errlen);

/* Waking near a message expected once a period: a thread that sleeps for milliseconds is woken
 * 30-60 us late (hundreds at p90) on a virtual machine whose idle CPUs halt, ~10 us late after
 * sleeps below ~0.2 ms. The next wait of a receiving thread, at most `limit` ns: from
 * SB_RT_POLL_LEAD_NS before `expected` (CLOCK_MONOTONIC; 0: none yet) to period/2 after it in steps
 * of at most SB_RT_POLL_STEP_NS, otherwise `limit`. */
#define SB_RT_POLL_LEAD_NS 250000
#define SB_RT_POLL_STEP_NS 50000
int64_t sb_rt_wait_step(int64_t now, int64_t expected, int64_t period, int64_t limit);

/* Signals. A stray SIGHUP (the terminal or ssh session closed), SIGUSR1, SIGALRM, SIGXCPU (the
 * RLIMIT_RTTIME of a SCHED_FIFO thread) or a real-time signal would otherwise end the process at
 * once, without the last word a clean stop gives (beamctl's safe output with SHUTDOWN), and a
 * write to a closed pipe (stderr into a pipe whose reader went away) would kill it by SIGPIPE.
 * sb_rt_catch_stop_signals installs `handler` (no SA_RESTART: blocking waits return EINTR) for every
 * signal whose default action ends the process and that can be caught and returned from: HUP,
 * INT, QUIT, TERM, USR1, USR2, ALRM, VTALRM, PROF, XCPU, IO, PWR, STKFLT and SIGRTMIN..SIGRTMAX
 * (those the runtime refuses, such as valgrind's SIGRTMAX, are left out; not the faults SEGV, BUS, FPE, ILL, ABRT, TRAP, SYS: returning from those re-runs the fault);
 * ignores SIGPIPE and SIGXFSZ (the write fails with EPIPE / EFBIG instead); fills *set with the
 * caught signals, for blocking them in threads started afterwards (pthread_sigmask around their
 * creation) so that they reach the thread whose waits must end. 0, or -1 with the reason in msg. */
int sb_rt_catch_stop_signals(void (*handler)(int), sigset_t *set, char *msg, size_t len);
/* A request to stop (SIGINT, SIGTERM, SIGHUP: exit status as for a normal end) rather than an
 * unexpected signal (the process ends, after its last word, with status 128 + sig as if killed). */
bool sb_rt_stop_request(int sig);

#endif /* SMARTBEAM_SB_RT_H */
