/*
 * The I/O-thread skeleton (lcmtypes/transport/sb_io.h) both processes' I/O threads are built on: the loop's
 * wait for input (deadline, tokens, a token with nothing behind it, the stop flag without a
 * signal, the direct path over a transport), the thread's start and stop with the stop signals
 * blocked in it, the outbox flush and the transports' health on a removed shm segment.
 * The time bounds are one-sided and wide (a loaded host only makes waits longer). The helper
 * threads record what they saw; only the test's own thread asserts.
 */
#define _GNU_SOURCE
#include <semaphore.h>
#include <setjmp.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "sb_io.h"
#include "sb_rt.h"

#define CAP 8
#define MS 1000000LL

typedef struct fixture {
  sb_tp_io_t io;
  int64_t in[CAP], out[CAP];
  atomic_int stop;
} fixture_t;

static int setup(void **st) {
  static fixture_t f;
  memset(&f, 0, sizeof f);
  char err[128];
  if (sb_tp_io_init(&f.io, "test_io", &f.stop, f.in, CAP, sizeof(int64_t), f.out, CAP, sizeof(int64_t), err,
                 sizeof err) != 0)
    return -1;
  *st = &f;
  return 0;
}

static int teardown(void **st) {
  fixture_t *f = *st;
  sb_tp_io_fini(&f->io);
  return 0;
}

/* Queues v; false when the inbox is full (callable from any one producer thread). */
static bool offer(sb_tp_io_t *io, int64_t v) {
  int64_t *slot = sb_tp_io_inbox_claim(io);
  if (!slot) return false;
  *slot = v;
  sb_tp_io_inbox_commit(io);
  return true;
}

static void put(sb_tp_io_t *io, int64_t v) { assert_true(offer(io, v)); }

static int tokens(sb_tp_io_t *io) {
  int v = -1;
  assert_int_equal(sem_getvalue(&io->ready, &v), 0);
  return v;
}

static int64_t take(sb_tp_io_t *io) {
  const int64_t *slot = sb_tp_io_inbox_peek(io);
  assert_non_null(slot);
  const int64_t v = *slot;
  sb_tp_io_inbox_release(io);
  return v;
}

/* Nothing queued: 0 at the deadline, not before. */
static void test_deadline(void **st) {
  fixture_t *f = *st;
  const int64_t t0 = sb_rt_now_ns();
  assert_int_equal(sb_tp_io_wait_until(&f->io, t0 + 30 * MS, NULL, NULL, NULL), 0);
  assert_true(sb_rt_now_ns() - t0 >= 30 * MS);
}

/* Queued inputs: the wait returns at once, in order, and every release takes its token (after
 * three taken, the next wait runs to its deadline). */
static void test_tokens_follow_inputs(void **st) {
  fixture_t *f = *st;
  for (int64_t v = 1; v <= 3; ++v) put(&f->io, v);
  assert_int_equal(tokens(&f->io), 3);
  for (int64_t v = 1; v <= 3; ++v) {
    assert_int_equal(sb_tp_io_wait_until(&f->io, sb_rt_now_ns() + 1000 * MS, NULL, NULL, NULL), 1);
    assert_int_equal(tokens(&f->io), 4 - (int)v); /* the wait gave its token back */
    assert_int_equal(take(&f->io), v);
  }
  assert_true(sb_tp_io_inbox_empty(&f->io));
  assert_int_equal(tokens(&f->io), 0);
  const int64_t t0 = sb_rt_now_ns();
  assert_int_equal(sb_tp_io_wait_until(&f->io, t0 + 20 * MS, NULL, NULL, NULL), 0);
  assert_true(sb_rt_now_ns() - t0 >= 20 * MS);
}

/* A token with nothing behind it (the producer commits, the loop takes the input before the post,
 * then the post comes): the wait does not return 1 for it, neither at once nor repeatedly, and
 * still times out at its deadline. */
static void test_stale_token(void **st) {
  fixture_t *f = *st;
  for (int i = 0; i < 3; ++i) sb_tp_io_wake_loop(&f->io);
  const int64_t t0 = sb_rt_now_ns();
  assert_int_equal(sb_tp_io_wait_until(&f->io, t0 + 20 * MS, NULL, NULL, NULL), 0);
  assert_true(sb_rt_now_ns() - t0 >= 20 * MS);
  assert_int_equal(tokens(&f->io), 0); /* taken and dropped */
  put(&f->io, 7); /* and an input after them is still seen */
  assert_int_equal(sb_tp_io_wait_until(&f->io, sb_rt_now_ns() + 1000 * MS, NULL, NULL, NULL), 1);
  assert_int_equal(take(&f->io), 7);
}

static void *late_producer(void *arg) {
  fixture_t *f = arg;
  usleep(10000);
  return offer(&f->io, 42) ? arg : NULL;
}

/* An input committed by another thread during the wait ends it. */
static void test_wakes_on_input(void **st) {
  fixture_t *f = *st;
  pthread_t t;
  assert_int_equal(pthread_create(&t, NULL, late_producer, f), 0);
  const int64_t t0 = sb_rt_now_ns();
  assert_int_equal(sb_tp_io_wait_until(&f->io, t0 + 5000 * MS, NULL, NULL, NULL), 1);
  assert_true(sb_rt_now_ns() - t0 < 4000 * MS);
  assert_int_equal(take(&f->io), 42);
  void *ok = NULL;
  pthread_join(t, &ok);
  assert_non_null(ok);
}

/* Queued input wins over the stop flag and over a deadline already past, even when its token has
 * not been posted yet (the producer between its commit and its post). */
static void test_input_first(void **st) {
  fixture_t *f = *st;
  put(&f->io, 1);
  atomic_store(&f->stop, 1);
  assert_int_equal(sb_tp_io_wait_until(&f->io, sb_rt_now_ns() + 1000 * MS, NULL, NULL, NULL), 1);
  atomic_store(&f->stop, 0);
  assert_int_equal(take(&f->io), 1);
  int64_t *slot = sb_ring_claim(&f->io.inq); /* committed, not posted */
  assert_non_null(slot);
  *slot = 2;
  sb_ring_commit(&f->io.inq);
  assert_int_equal(sb_tp_io_wait_until(&f->io, sb_rt_now_ns() - 1, NULL, NULL, NULL), 1);
}

static void *late_stop(void *arg) {
  fixture_t *f = arg;
  usleep(10000);
  atomic_store(&f->stop, 1); /* no signal, no post: only the flag */
  return NULL;
}

/* The stop flag set with no signal and no token ends a wait of seconds within a few of its
 * SB_TP_IO_STOP_POLL_NS steps (-1), not at its deadline. */
static void test_stop_flag(void **st) {
  fixture_t *f = *st;
  pthread_t t;
  assert_int_equal(pthread_create(&t, NULL, late_stop, f), 0);
  const int64_t t0 = sb_rt_now_ns();
  assert_int_equal(sb_tp_io_wait_until(&f->io, t0 + 5000 * MS, NULL, NULL, NULL), -1);
  assert_true(sb_rt_now_ns() - t0 < 2000 * MS);
  pthread_join(t, NULL);
  atomic_store(&f->stop, 0);
}

static void on_usr1(int sig) { (void)sig; }

typedef struct kicker {
  pthread_t target;
  int sent;
} kicker_t;

static void *kick(void *arg) {
  kicker_t *k = arg;
  usleep(10000);
  k->sent = pthread_kill(k->target, SIGUSR1) == 0;
  return NULL;
}

/* A signal interrupting the sleep (EINTR, the flag untouched) returns -1 at once: the caller looks
 * at its flags. */
static void test_eintr(void **st) {
  fixture_t *f = *st;
  struct sigaction sa = {.sa_handler = on_usr1}, old; /* no SA_RESTART */
  sigemptyset(&sa.sa_mask);
  assert_int_equal(sigaction(SIGUSR1, &sa, &old), 0);
  kicker_t k = {.target = pthread_self()};
  pthread_t t;
  assert_int_equal(pthread_create(&t, NULL, kick, &k), 0);
  const int64_t t0 = sb_rt_now_ns();
  assert_int_equal(sb_tp_io_wait_until(&f->io, t0 + 5000 * MS, NULL, NULL, NULL), -1);
  assert_true(sb_rt_now_ns() - t0 < 2000 * MS);
  pthread_join(t, NULL);
  assert_int_equal(k.sent, 1);
  assert_int_equal(atomic_load(&f->stop), 0);
  sigaction(SIGUSR1, &old, NULL);
}

typedef struct hook_log {
  int calls;
  int64_t max_left;
} hook_log_t;

static int64_t step_5ms(void *user, int64_t now, int64_t left) {
  (void)now;
  hook_log_t *h = user;
  h->calls++;
  if (left > h->max_left) h->max_left = left;
  return 5 * MS;
}

static int64_t step_10s(void *user, int64_t now, int64_t left) {
  (void)now;
  (void)left;
  ((hook_log_t *)user)->calls++;
  return 10000 * MS;
}

/* The step hook runs before every sleep and sets its length; a step longer than what is left is cut
 * to the deadline, and with a stop flag to SB_TP_IO_STOP_POLL_NS. */
static void test_step_hook(void **st) {
  fixture_t *f = *st;
  hook_log_t h = {0};
  int64_t t0 = sb_rt_now_ns();
  assert_int_equal(sb_tp_io_wait_until(&f->io, t0 + 40 * MS, step_5ms, NULL, &h), 0);
  assert_true(sb_rt_now_ns() - t0 >= 40 * MS);
  assert_true(h.calls >= 2); /* 40 ms in steps of 5 (8 when each sleep is on time) */
  assert_true(h.max_left > 30 * MS && h.max_left <= 40 * MS);
  /* a 10 s step with a stop flag: sleeps of at most 20 ms, so 100 ms take at least 3 of them
     (5 on time), not one */
  h = (hook_log_t){0};
  t0 = sb_rt_now_ns();
  assert_int_equal(sb_tp_io_wait_until(&f->io, t0 + 100 * MS, step_10s, NULL, &h), 0);
  assert_true(sb_rt_now_ns() - t0 < 5000 * MS);
  assert_true(h.calls >= 3);
  /* without a stop flag: one sleep, to the deadline */
  sb_tp_io_t bare;
  int64_t slots[CAP];
  char err[128];
  assert_int_equal(sb_tp_io_init(&bare, "test_io", NULL, slots, CAP, sizeof(int64_t), NULL, 0, 0, err, sizeof err), 0);
  h = (hook_log_t){0};
  t0 = sb_rt_now_ns();
  assert_int_equal(sb_tp_io_wait_until(&bare, t0 + 30 * MS, step_10s, NULL, &h), 0);
  assert_true(sb_rt_now_ns() - t0 >= 30 * MS && sb_rt_now_ns() - t0 < 5000 * MS);
  assert_true(h.calls >= 1 && h.calls <= 2);
  sb_tp_io_fini(&bare);
  sb_tp_io_fini(&bare); /* idempotent */
}

typedef struct thread_probe {
  sb_tp_io_t *io;
  int term_blocked, int_blocked, hup_blocked, usr1_blocked, bus_blocked, segv_blocked;
  atomic_int ran;
} thread_probe_t;

static void *body(void *arg) {
  thread_probe_t *p = arg;
  sigset_t cur;
  pthread_sigmask(SIG_BLOCK, NULL, &cur);
  p->term_blocked = sigismember(&cur, SIGTERM);
  p->int_blocked = sigismember(&cur, SIGINT);
  p->hup_blocked = sigismember(&cur, SIGHUP);
  p->usr1_blocked = sigismember(&cur, SIGUSR1);
  p->bus_blocked = sigismember(&cur, SIGBUS);
  p->segv_blocked = sigismember(&cur, SIGSEGV);
  while (!sb_tp_io_stopping(p->io)) usleep(1000);
  atomic_store(&p->ran, 1);
  return NULL;
}

/* The thread starts with the stop signals blocked (they must reach the loop), the faults not (the
 * shm transport catches SIGBUS) and what the caller blocked still blocked; the caller's mask is
 * left as it was; a second start is refused; sb_tp_io_stop ends and joins it, once. */
static void test_thread(void **st) {
  fixture_t *f = *st;
  thread_probe_t p = {.io = &f->io};
  char err[128];
  sigset_t usr1, before, after;
  sigemptyset(&usr1);
  sigaddset(&usr1, SIGUSR1);
  pthread_sigmask(SIG_BLOCK, &usr1, &before);
  pthread_sigmask(SIG_BLOCK, NULL, &before);
  assert_int_equal(sb_tp_io_start(&f->io, body, &p, err, sizeof err), 0);
  assert_int_equal(sb_tp_io_start(&f->io, body, &p, err, sizeof err), -1);
  pthread_sigmask(SIG_BLOCK, NULL, &after);
  const int sigs[] = {SIGINT, SIGTERM, SIGHUP, SIGUSR1, SIGBUS};
  for (size_t i = 0; i < sizeof sigs / sizeof sigs[0]; ++i)
    assert_int_equal(sigismember(&after, sigs[i]), sigismember(&before, sigs[i]));
  usleep(20000);
  assert_true(sb_tp_io_stop(&f->io));
  pthread_sigmask(SIG_UNBLOCK, &usr1, NULL);
  assert_int_equal(atomic_load(&p.ran), 1);
  assert_int_equal(p.term_blocked, 1);
  assert_int_equal(p.int_blocked, 1);
  assert_int_equal(p.hup_blocked, 1);
  assert_int_equal(p.usr1_blocked, 1);
  assert_int_equal(p.bus_blocked, 0);
  assert_int_equal(p.segv_blocked, 0);
  assert_false(sb_tp_io_stop(&f->io));
}

/* The outbox flush: true once the consumer has taken everything, false at its timeout before. */
static void test_outbox_flush(void **st) {
  fixture_t *f = *st;
  const int64_t v = 5;
  assert_true(sb_tp_io_outbox_flush(&f->io, 0));
  assert_true(sb_ring_push(&f->io.outq, &v));
  const int64_t t0 = sb_rt_now_ns();
  assert_false(sb_tp_io_outbox_flush(&f->io, 10 * MS));
  assert_true(sb_rt_now_ns() - t0 >= 10 * MS);
  int64_t got;
  assert_true(sb_ring_pop(&f->io.outq, &got));
  assert_true(sb_tp_io_outbox_flush(&f->io, 0));
}

typedef struct direct_ctx {
  sb_tp_io_t *io;
  int after_calls;
} direct_ctx_t;

static void on_msg(const char *channel, const void *data, size_t len, void *user) {
  (void)channel;
  direct_ctx_t *c = user;
  int64_t v = 0;
  memcpy(&v, data, len < sizeof v ? len : sizeof v);
  put(c->io, v);
}

static void count_after(void *user) { ((direct_ctx_t *)user)->after_calls++; }

/* The direct path: the loop reads its own instance inside the wait (no tokens), `after` runs after
 * each read; the deadline and the stop flag hold there too. */
static void test_direct(void **st) {
  fixture_t *f = *st;
  char err[256];
  sb_tp_t *tp = sb_tp_create("memq://", err, sizeof err);
  assert_non_null(tp);
  direct_ctx_t c = {.io = &f->io};
  assert_int_equal(sb_tp_subscribe(tp, "IO_TEST", on_msg, &c), 0);
  sb_tp_io_set_tp(&f->io, 1, tp); /* freed by sb_tp_io_fini */
  sb_tp_io_set_direct(&f->io, tp);
  const int64_t v = 99;
  assert_int_equal(sb_tp_publish(tp, "IO_TEST", &v, sizeof v), 0);
  assert_int_equal(sb_tp_io_wait_until(&f->io, sb_rt_now_ns() + 1000 * MS, NULL, count_after, &c), 1);
  assert_true(c.after_calls >= 1);
  assert_int_equal(take(&f->io), 99);
  assert_int_equal(tokens(&f->io), 0); /* the direct path posts none */
  int64_t t0 = sb_rt_now_ns();
  assert_int_equal(sb_tp_io_wait_until(&f->io, t0 + 20 * MS, NULL, count_after, &c), 0);
  assert_true(sb_rt_now_ns() - t0 >= 20 * MS);
  /* the flag set by another thread during a wait of seconds: seen within a few 20 ms steps */
  pthread_t t;
  assert_int_equal(pthread_create(&t, NULL, late_stop, f), 0);
  t0 = sb_rt_now_ns();
  assert_int_equal(sb_tp_io_wait_until(&f->io, t0 + 5000 * MS, NULL, NULL, NULL), -1);
  assert_true(sb_rt_now_ns() - t0 < 2000 * MS);
  pthread_join(t, NULL);
  atomic_store(&f->stop, 0);
}

/* The health: a removed shm segment is found by sb_tp_io_check (when due, or forced), which sets the
 * loop's stop flag once, and sb_tp_io_lost gives the reason from any thread. */
static void test_health(void **st) {
  fixture_t *f = *st;
  char name[64], url[80], err[256], why[320];
  snprintf(name, sizeof name, "sbio_test_%d", (int)getpid());
  snprintf(url, sizeof url, "shm://%s", name);
  sb_tp_t *tp = sb_tp_create(url, err, sizeof err);
  if (!tp) fail_msg("shm:// segment %s: %s", url, err); /* the suite runs over shm everywhere */
  sb_tp_io_set_tp(&f->io, 0, tp);
  assert_false(sb_tp_io_check(&f->io, sb_rt_now_ns(), true));
  assert_false(sb_tp_io_lost(&f->io, why, sizeof why));
  assert_int_equal(atomic_load(&f->stop), 0);
  assert_int_equal(tokens(&f->io), 0);
  char path[96];
  snprintf(path, sizeof path, "/dev/shm/smartbeam.%s", name);
  assert_int_equal(unlink(path), 0);
  assert_false(sb_tp_io_check(&f->io, sb_rt_now_ns(), false)); /* not due: the forced look was just now */
  assert_true(sb_tp_io_check(&f->io, sb_rt_now_ns(), true));
  assert_int_equal(atomic_load(&f->stop), 1);
  assert_int_equal(tokens(&f->io), 1); /* a waiting loop is woken */
  assert_int_equal(sb_tp_io_wait_until(&f->io, sb_rt_now_ns() + 1000 * MS, NULL, NULL, NULL), -1);
  assert_false(sb_tp_io_check(&f->io, sb_rt_now_ns(), true)); /* once */
  assert_true(sb_tp_io_lost(&f->io, why, sizeof why));
  assert_true(strlen(why) > 0);
  print_message("lost: %s\n", why);
  atomic_store(&f->stop, 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_deadline, setup, teardown),
      cmocka_unit_test_setup_teardown(test_tokens_follow_inputs, setup, teardown),
      cmocka_unit_test_setup_teardown(test_stale_token, setup, teardown),
      cmocka_unit_test_setup_teardown(test_wakes_on_input, setup, teardown),
      cmocka_unit_test_setup_teardown(test_input_first, setup, teardown),
      cmocka_unit_test_setup_teardown(test_stop_flag, setup, teardown),
      cmocka_unit_test_setup_teardown(test_eintr, setup, teardown),
      cmocka_unit_test_setup_teardown(test_step_hook, setup, teardown),
      cmocka_unit_test_setup_teardown(test_thread, setup, teardown),
      cmocka_unit_test_setup_teardown(test_outbox_flush, setup, teardown),
      cmocka_unit_test_setup_teardown(test_direct, setup, teardown),
      cmocka_unit_test_setup_teardown(test_health, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
