#define _GNU_SOURCE
#include "sb_io.h"

#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <sys/prctl.h>
#include <time.h>

#include "sb_rt.h"

void sb_tp_io_copy_str(char *dst, size_t n, const char *src) { (void)snprintf(dst, n, "%s", src ? src : ""); }

int sb_tp_io_init(sb_tp_io_t *io, const char *prog, atomic_int *stop_flag, void *in_slots, size_t in_cap,
               size_t in_size, void *out_slots, size_t out_cap, size_t out_size, char *err, size_t errlen) {
  memset(io, 0, sizeof *io); /* no transport, no thread, not direct, healthy */
  io->prog = prog;
  io->stop_flag = stop_flag;
  sb_ring_init(&io->inq, in_slots, in_cap, in_size);
  if (out_slots) sb_ring_init(&io->outq, out_slots, out_cap, out_size);
  atomic_init(&io->stop, 0);
  atomic_init(&io->lost, 0);
  if (sem_init(&io->ready, 0, 0) != 0) {
    (void)snprintf(err, errlen, "sem_init: %s", strerror(errno));
    return -1;
  }
  io->sem_ok = true;
  return 0;
}

void sb_tp_io_set_tp(sb_tp_io_t *io, int i, sb_tp_t *tp) {
  if (i >= 0 && i < SB_TP_IO_MAX_TP) io->tp[i] = tp;
}

void sb_tp_io_set_direct(sb_tp_io_t *io, sb_tp_t *tp) { io->direct = tp; }

static void *trampoline(void *self) {
  sb_tp_io_t *io = self;
  /* the short waits near the data's arrival: not stretched by the default 50 us timer slack
     (nothing to do if refused) */
  (void)prctl(PR_SET_TIMERSLACK, 1000UL, 0UL, 0UL, 0UL);
  return io->run(io->arg);
}

int sb_tp_io_start(sb_tp_io_t *io, void *(*fn)(void *), void *arg, char *err, size_t errlen) {
  if (io->started) {
    (void)snprintf(err, errlen, "sb_tp_io_start: the I/O thread is already running");
    return -1;
  }
  io->run = fn;
  io->arg = arg;
  /* the stop signals go to the loop, whose waits they interrupt, not to this thread */
  sigset_t block;
  sigemptyset(&block);
  sigaddset(&block, SIGINT);
  sigaddset(&block, SIGTERM);
  sigaddset(&block, SIGHUP);
  const int rc = sb_rt_thread_create(&io->thread, trampoline, io, &block);
  if (rc != 0) {
    (void)snprintf(err, errlen, "pthread_create: %s", strerror(rc));
    return -1;
  }
  io->started = true;
  return 0;
}

bool sb_tp_io_stop(sb_tp_io_t *io) {
  if (!io->started) return false;
  atomic_store(&io->stop, 1);
  if (io->tp[0]) sb_tp_wake(io->tp[0]);
  pthread_join(io->thread, NULL);
  io->started = false;
  return true;
}

void sb_tp_io_fini(sb_tp_io_t *io) {
  (void)sb_tp_io_stop(io);
  for (int i = 0; i < SB_TP_IO_MAX_TP; ++i) {
    sb_tp_destroy(io->tp[i]);
    io->tp[i] = NULL;
  }
  io->direct = NULL;
  if (io->sem_ok) sem_destroy(&io->ready);
  io->sem_ok = false;
}

void sb_tp_io_inbox_commit(sb_tp_io_t *io) {
  sb_ring_commit(&io->inq);
  if (!io->direct) sem_post(&io->ready); /* the direct path's reader is the loop itself */
}

void sb_tp_io_inbox_release(sb_tp_io_t *io) {
  sb_ring_release(&io->inq);
  if (io->direct) return;
  while (sem_trywait(&io->ready) != 0 && errno == EINTR) {
  }
}

void sb_tp_io_wake_loop(sb_tp_io_t *io) {
  if (io->sem_ok) sem_post(&io->ready);
}

static bool stopping_loop(const sb_tp_io_t *io) { return io->stop_flag && atomic_load(io->stop_flag); }

/* One sleep of the wait: the caller's step, at most SB_TP_IO_STOP_POLL_NS with a stop flag. */
static int64_t sleep_of(const sb_tp_io_t *io, sb_tp_io_step_fn step, void *user, int64_t now, int64_t left) {
  int64_t s = step ? step(user, now, left) : left;
  if (s > left) s = left;
  if (io->stop_flag && s > SB_TP_IO_STOP_POLL_NS) s = SB_TP_IO_STOP_POLL_NS;
  return s < 0 ? 0 : s;
}

int sb_tp_io_wait_until(sb_tp_io_t *io, int64_t deadline, sb_tp_io_step_fn step, sb_tp_io_after_fn after, void *user) {
  if (io->direct) {
    /* the doorbell rings for every message on the segment (other channels too): wait again until
       input is queued or the deadline passes */
    for (;;) {
      if (!sb_ring_empty(&io->inq)) return 1;
      if (stopping_loop(io)) return -1;
      const int64_t now = sb_rt_now_ns(), left = deadline - now;
      if (left <= 0) return 0;
      const int n = sb_tp_handle_ns(io->direct, sleep_of(io, step, user, now, left));
      if (after) after(user);
      if (n < 0) return -1;
    }
  }
  /* The count follows the queued inputs, but not exactly: the I/O thread commits, then posts, and
     a release between the two finds no token to take. The token then posted has no input behind
     it: taken here and dropped (kept, it would make every later wait return at once with nothing
     to take, and a timeout, the safe outcome when data stops, would never come). */
  for (;;) {
    const int64_t now = sb_rt_now_ns();
    if (deadline - now <= 0) {
      while (sem_trywait(&io->ready) == 0)
        if (!sb_ring_empty(&io->inq)) return sem_post(&io->ready), 1;
      return sb_ring_empty(&io->inq) ? 0 : 1;
    }
    if (stopping_loop(io)) return sb_ring_empty(&io->inq) ? -1 : 1;
    const struct timespec ts = sb_rt_ts(now + sleep_of(io, step, user, now, deadline - now));
    if (sem_clockwait(&io->ready, CLOCK_MONOTONIC, &ts) == 0) {
      if (sb_ring_empty(&io->inq)) continue; /* a token whose input was already taken */
      sem_post(&io->ready);                  /* the count stays with the queued inputs; release takes it */
      return 1;
    }
    if (errno != ETIMEDOUT) return -1; /* EINTR: a signal, the caller looks at its stop flag */
  }
}

/* Every instance's health now: a lost one sets the stop flag and wakes the loop. */
static bool look(sb_tp_io_t *io) {
  if (!sb_tp_check_set(io->tp, SB_TP_IO_MAX_TP, io->prog, &io->lost, io->why, sizeof io->why)) return false;
  if (io->stop_flag) atomic_store(io->stop_flag, 1);
  sb_tp_io_wake_loop(io); /* a waiting loop looks at once (the direct wait at its next step) */
  return true;
}

bool sb_tp_io_check(sb_tp_io_t *io, int64_t now, bool force) {
  if (!force && now < io->next_check_ns) return false;
  io->next_check_ns = now + SB_TP_IO_CHECK_NS;
  return look(io);
}

bool sb_tp_io_lost(sb_tp_io_t *io, char *why, size_t n) {
  if (atomic_load(&io->lost) == 0) (void)look(io); /* what happened since the I/O thread's last look */
  /* the other thread is writing the reason (a few hundred bytes): a loop at a higher SCHED_FIFO
     priority on its CPU would never let it finish by yielding, so it sleeps */
  const struct timespec nap = {.tv_sec = 0, .tv_nsec = 100000};
  while (atomic_load(&io->lost) == 1) nanosleep(&nap, NULL);
  if (atomic_load(&io->lost) != 2) return false;
  (void)snprintf(why, n, "%s", io->why);
  return true;
}

void sb_tp_io_stats(sb_tp_io_t *io, sb_tp_stats_t *sum) {
  *sum = (sb_tp_stats_t){0};
  for (int i = 0; i < SB_TP_IO_MAX_TP; ++i) {
    if (!io->tp[i]) continue;
    sb_tp_stats_t s = {0};
    sb_tp_get_stats(io->tp[i], &s);
    sum->published += s.published;
    sum->received += s.received;
    sum->overruns += s.overruns;
    sum->abandoned += s.abandoned;
    sum->too_large += s.too_large;
    sum->stuck_claims += s.stuck_claims;
    sum->corrupt += s.corrupt;
  }
}

bool sb_tp_io_outbox_flush(sb_tp_io_t *io, int64_t timeout_ns) {
  const int64_t deadline = sb_rt_now_ns() + timeout_ns;
  const struct timespec nap = {.tv_sec = 0, .tv_nsec = 200000};
  for (;;) {
    if (sb_ring_empty(&io->outq)) return true;
    if (sb_rt_now_ns() >= deadline) return false;
    nanosleep(&nap, NULL);
  }
}
