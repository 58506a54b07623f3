#define _GNU_SOURCE
#include "sb_rt.h"

#include <errno.h>
#include <fcntl.h>
#include <unistd.h>
#include <pthread.h>
#include <sched.h>
#include <stdio.h>
#include <string.h>
#include <sys/mman.h>

int sb_rt_lock_memory(size_t stack_bytes, char *msg, size_t len) {
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    snprintf(msg, len, "mlockall failed: %s", strerror(errno));
    return -1;
  }
  /* Touch the stack now so that the first deep call in the loop does not page-fault. */
  volatile unsigned char buf[64 * 1024];
  size_t n = stack_bytes < sizeof buf ? stack_bytes : sizeof buf;
  for (size_t i = 0; i < n; i += 4096) buf[i] = 0;
  snprintf(msg, len, "mlockall: ok");
  return 0;
}

int sb_rt_set_thread_stack(size_t bytes, char *msg, size_t len) {
  pthread_attr_t a;
  int rc = pthread_attr_init(&a);
  if (rc == 0) rc = pthread_attr_setstacksize(&a, bytes);
  if (rc == 0) rc = pthread_setattr_default_np(&a);
  pthread_attr_destroy(&a);
  if (rc != 0) {
    snprintf(msg, len, "thread stack %zu KiB: %s", bytes / 1024, strerror(rc));
    return -1;
  }
  snprintf(msg, len, "thread stacks %zu KiB", bytes / 1024);
  return 0;
}

int sb_rt_set_fifo(int priority, char *msg, size_t len) {
  struct sched_param sp = {.sched_priority = priority};
  const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  if (rc != 0) {
    snprintf(msg, len, "SCHED_FIFO %d failed: %s", priority, strerror(rc));
    return -1;
  }
  snprintf(msg, len, "SCHED_FIFO %d: ok", priority);
  return 0;
}

int sb_rt_set_affinity(int cpu, char *msg, size_t len) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  const int rc = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
  if (rc != 0) {
    snprintf(msg, len, "affinity to CPU %d failed: %s", cpu, strerror(rc));
    return -1;
  }
  snprintf(msg, len, "affinity to CPU %d: ok", cpu);
  return 0;
}

int sb_rt_set_cpu_dma_latency(int us, char *msg, size_t len) {
  const int fd = open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
  if (fd < 0) {
    snprintf(msg, len, "/dev/cpu_dma_latency: %s", strerror(errno));
    return -1;
  }
  const int32_t v = us;
  if (write(fd, &v, sizeof v) != (ssize_t)sizeof v) {
    snprintf(msg, len, "/dev/cpu_dma_latency: write: %s", strerror(errno));
    close(fd);
    return -1;
  }
  /* the request holds while the descriptor is open: deliberately kept until exit */
  snprintf(msg, len, "cpu_dma_latency %d us: ok", us);
  return 0;
}

int64_t sb_rt_now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

int64_t sb_rt_utime(void) {
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

struct timespec sb_rt_ts(int64_t ns) {
  struct timespec ts = {.tv_sec = ns / 1000000000, .tv_nsec = ns % 1000000000};
  return ts;
}

int sb_rt_io_priority(int io_priority, int rt_priority) {
  return io_priority >= 0 ? io_priority : (rt_priority > 1 ? rt_priority - 1 : 0);
}

int sb_rt_set_loop_policy(int rt_priority, int io_prio, char *msg, size_t len) {
  if (rt_priority > 0) return sb_rt_set_fifo(rt_priority, msg, len);
  if (io_prio > 0) {
    const struct sched_param sp = {.sched_priority = 0};
    pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp); /* the loop itself stays normal */
  }
  return 1;
}

int sb_rt_thread_create(pthread_t *thread, void *(*fn)(void *), void *arg, const sigset_t *block) {
  sigset_t old;
  /* cannot fail: a valid `how` and valid sets */
  (void)pthread_sigmask(SIG_BLOCK, block, &old);
  const int rc = pthread_create(thread, NULL, fn, arg);
  (void)pthread_sigmask(SIG_SETMASK, &old, NULL);
  return rc;
}

void *sb_rt_start_io(const char *prog, const char *loop, int io_priority, int rt_priority, bool quiet,
                  const sigset_t *stop_set, void *(*create)(void *arg, char *err, size_t errlen), void *arg, char *err,
                  size_t errlen) {
  char msg[160];
  const int io_prio = sb_rt_io_priority(io_priority, rt_priority);
  if (io_prio > 0) {
    if (sb_rt_set_fifo(io_prio, msg, sizeof msg) != 0) fprintf(stderr, "%s: warning: I/O thread: %s\n", prog, msg);
    else if (!quiet) fprintf(stderr, "%s: I/O thread: %s\n", prog, msg);
  }
  sigset_t old;
  pthread_sigmask(SIG_BLOCK, stop_set, &old);
  void *handle = create(arg, err, errlen);
  pthread_sigmask(SIG_SETMASK, &old, NULL);
  if (!handle) return NULL;
  const int lp = sb_rt_set_loop_policy(rt_priority, io_prio, msg, sizeof msg);
  if (lp < 0) fprintf(stderr, "%s: warning: %s\n", prog, msg);
  else if (lp == 0 && !quiet) fprintf(stderr, "%s: %s: %s\n", prog, loop, msg);
  return handle;
}

int64_t sb_rt_wait_step(int64_t now, int64_t expected, int64_t period, int64_t limit) {
  if (expected == 0 || now >= expected + period / 2) return limit;
  const int64_t to_lead = expected - SB_RT_POLL_LEAD_NS - now;
  if (to_lead > 0) return to_lead < limit ? to_lead : limit;
  return limit < SB_RT_POLL_STEP_NS ? limit : SB_RT_POLL_STEP_NS;
}

void sb_rt_sleep_until(int64_t t_ns, const atomic_int *stop) {
  const struct timespec ts = sb_rt_ts(t_ns);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR)
    if (stop && *stop) return;
}

void sb_rt_sleep_until_precise(int64_t t_ns, const atomic_int *stop) {
  int64_t now = sb_rt_now_ns();
  if (t_ns - now > SB_RT_PRECISE_LEAD_NS) {
    sb_rt_sleep_until(t_ns - SB_RT_PRECISE_LEAD_NS, stop);
    now = sb_rt_now_ns();
  }
  while (t_ns - now > SB_RT_PRECISE_SPIN_NS && !(stop && *stop)) {
    const int64_t step = t_ns - SB_RT_PRECISE_SPIN_NS - now;
    sb_rt_sleep_until(now + (step < SB_RT_PRECISE_STEP_NS ? step : SB_RT_PRECISE_STEP_NS), stop);
    now = sb_rt_now_ns();
  }
  while (sb_rt_now_ns() < t_ns && !(stop && *stop)) {
  }
}

int sb_rt_catch_stop_signals(void (*handler)(int), sigset_t *set, char *msg, size_t len) {
  static const int fixed[] = {SIGHUP, SIGINT, SIGQUIT, SIGTERM, SIGUSR1, SIGUSR2, SIGALRM, SIGVTALRM, SIGPROF,
                              SIGXCPU, SIGIO, SIGPWR, SIGSTKFLT};
  sigemptyset(set);
  for (size_t i = 0; i < sizeof fixed / sizeof fixed[0]; ++i) sigaddset(set, fixed[i]);
  for (int s = SIGRTMIN; s <= SIGRTMAX; ++s) sigaddset(set, s);
  struct sigaction sa = {0};
  sa.sa_handler = handler;
  sa.sa_mask = *set; /* one handler at a time: the first signal is the one reported */
  for (int s = 1; s < NSIG; ++s) {
    if (sigismember(set, s) != 1 || sigaction(s, &sa, NULL) == 0) continue;
    if (s >= SIGRTMIN) { /* reserved by the runtime (valgrind keeps SIGRTMAX): not ours to catch */
      sigdelset(set, s);
      continue;
    }
    snprintf(msg, len, "sigaction(%d, %s): %s", s, strsignal(s), strerror(errno));
    return -1;
  }
  struct sigaction ign = {0};
  ign.sa_handler = SIG_IGN;
  sigemptyset(&ign.sa_mask);
  if (sigaction(SIGPIPE, &ign, NULL) != 0 || sigaction(SIGXFSZ, &ign, NULL) != 0) {
    snprintf(msg, len, "sigaction(SIGPIPE/SIGXFSZ, SIG_IGN): %s", strerror(errno));
    return -1;
  }
  return 0;
}

bool sb_rt_stop_request(int sig) { return sig == SIGINT || sig == SIGTERM || sig == SIGHUP; }
