/*
 * Which sensor indices beamctl believes (controller/service/ctl_seq.h): a lone forged index (2^53, 2^62,
 * INT64_MAX, a jump ahead) is held and costs nothing; a jump or a lower count confirmed by the
 * next message, or after a silence, is a new count; a restarted source (counting from 0) is
 * followed after one message; the age of a period's data on the realtime clock: a backlog is
 * old, a jittery or drifting source is not, a source whose clock moved for good is re-anchored.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include <cmocka.h>

#include "ctl_seq.h"

#define MS 1000000LL
static const int64_t SILENCE = 100 * MS;

static void run_in_order(ctl_seq_t *s, int64_t from, int64_t to, int64_t *t) {
  for (int64_t k = from; k <= to; ++k) {
    *t += MS;
    assert_int_equal(ctl_seq_check(s, k, *t), CTL_SEQ_NEXT);
  }
}

static void test_in_order_repeat_stale(void **state) {
  (void)state;
  ctl_seq_t s;
  ctl_seq_init(&s, 0, 0, SILENCE);
  int64_t t = 0;
  run_in_order(&s, 0, 9, &t);
  assert_int_equal(ctl_seq_check(&s, 9, t), CTL_SEQ_REPEAT);
  assert_int_equal(ctl_seq_check(&s, 7, t), CTL_SEQ_HELD); /* reordered: stale */
  assert_int_equal(ctl_seq_check(&s, 9, t), CTL_SEQ_REPEAT); /* in sequence: the held one is forgotten */
  assert_int_equal(ctl_seq_check(&s, 8, t), CTL_SEQ_HELD);   /* 8 does not continue from 7 any more */
  assert_int_equal(ctl_seq_check(&s, 10, t), CTL_SEQ_NEXT);
}

static void test_lone_forged_index(void **state) {
  (void)state;
  const int64_t forged[] = {INT64_C(1) << 62, INT64_MAX, CTL_MAX_INDEX, CTL_MAX_INDEX + 1, 1000, -5, INT64_MIN};
  for (size_t i = 0; i < sizeof forged / sizeof forged[0]; ++i) {
    ctl_seq_t s;
    ctl_seq_init(&s, 0, 0, SILENCE);
    int64_t t = 0;
    run_in_order(&s, 0, 20, &t);
    assert_int_equal(ctl_seq_check(&s, forged[i], t), CTL_SEQ_HELD);
    /* the genuine source goes on as if nothing happened */
    run_in_order(&s, 21, 40, &t);
    /* a second forged index after genuine ones does not confirm the first */
    assert_int_equal(ctl_seq_check(&s, forged[i] == INT64_MIN ? INT64_MIN : forged[i] + (forged[i] < INT64_MAX), t),
                     CTL_SEQ_HELD);
    run_in_order(&s, 41, 45, &t);
  }
}

static void test_confirmed_jump_and_restart(void **state) {
  (void)state;
  ctl_seq_t s;
  ctl_seq_init(&s, 0, 0, SILENCE);
  int64_t t = 0;
  run_in_order(&s, 0, 1000, &t);
  /* a jump ahead, continued by the next message */
  assert_int_equal(ctl_seq_check(&s, 5000, t += MS), CTL_SEQ_HELD);
  assert_int_equal(ctl_seq_check(&s, 5001, t += MS), CTL_SEQ_RESTART);
  run_in_order(&s, 5002, 5010, &t);
  /* a restarted source, counting from 0 again: followed after one message, not after 5010 */
  assert_int_equal(ctl_seq_check(&s, 0, t += MS), CTL_SEQ_HELD);
  assert_int_equal(ctl_seq_check(&s, 1, t += MS), CTL_SEQ_RESTART);
  run_in_order(&s, 2, 10, &t);
  /* a lockstep source sending the held period again confirms it too */
  assert_int_equal(ctl_seq_check(&s, 300, t += MS), CTL_SEQ_HELD);
  assert_int_equal(ctl_seq_check(&s, 300, t += MS), CTL_SEQ_RESTART);
  assert_int_equal(ctl_seq_check(&s, 301, t += MS), CTL_SEQ_NEXT);
  /* the largest index taken, then the one after it is off the range: held, no overflow */
  assert_int_equal(ctl_seq_check(&s, CTL_MAX_INDEX - 1, t += MS), CTL_SEQ_HELD);
  assert_int_equal(ctl_seq_check(&s, CTL_MAX_INDEX, t += MS), CTL_SEQ_RESTART);
  assert_int_equal(ctl_seq_check(&s, CTL_MAX_INDEX, t += MS), CTL_SEQ_REPEAT);
  assert_int_equal(ctl_seq_check(&s, CTL_MAX_INDEX + 1, t += MS), CTL_SEQ_HELD);
  assert_int_equal(ctl_seq_check(&s, INT64_MAX, t += MS), CTL_SEQ_HELD);
}

static void test_silence(void **state) {
  (void)state;
  ctl_seq_t s;
  ctl_seq_init(&s, 0, 0, SILENCE);
  int64_t t = 0;
  run_in_order(&s, 0, 50, &t);
  assert_false(ctl_seq_idle(&s, t + SILENCE - 1, SILENCE));
  assert_true(ctl_seq_idle(&s, t + SILENCE, SILENCE));
  /* after a silence any index is a new count at once (a plant that came back) */
  assert_int_equal(ctl_seq_check(&s, 3, t + SILENCE), CTL_SEQ_RESTART);
  t += SILENCE;
  run_in_order(&s, 4, 8, &t);
  /* an index in sequence after a silence is just the next one */
  assert_int_equal(ctl_seq_check(&s, 9, t + 10 * SILENCE), CTL_SEQ_NEXT);
}

static void test_reset_and_first(void **state) {
  (void)state;
  ctl_seq_t s;
  ctl_seq_init(&s, 0, 0, SILENCE);
  assert_true(ctl_seq_idle(&s, 0, SILENCE));
  assert_int_equal(ctl_seq_check(&s, 0, 1), CTL_SEQ_NEXT); /* the expected first index */
  assert_false(ctl_seq_idle(&s, 2, SILENCE));
  ctl_seq_reset(&s); /* a start request taken */
  assert_true(ctl_seq_idle(&s, 2, SILENCE));
  assert_int_equal(ctl_seq_check(&s, 77, 3), CTL_SEQ_RESTART); /* a source that starts elsewhere */
  assert_int_equal(ctl_seq_check(&s, 78, 4), CTL_SEQ_NEXT);
}

static void test_samples_behind(void **state) {
  (void)state;
  const int N = 10;
  ctl_seq_t s;
  ctl_seq_init(&s, 0, 2 * N, SILENCE);
  int64_t t = 0;
  run_in_order(&s, 0, 99, &t);
  assert_int_equal(ctl_seq_check(&s, 99, t), CTL_SEQ_REPEAT);
  assert_int_equal(ctl_seq_check(&s, 90, t), CTL_SEQ_BEHIND);  /* a copy of the period before */
  assert_int_equal(ctl_seq_check(&s, 79, t), CTL_SEQ_BEHIND);
  assert_int_equal(ctl_seq_check(&s, 78, t), CTL_SEQ_HELD);    /* older than two periods */
  assert_int_equal(ctl_seq_check(&s, 100, t), CTL_SEQ_NEXT);
  /* one lost sample: the next is held, the one after it continues from it */
  assert_int_equal(ctl_seq_check(&s, 102, t), CTL_SEQ_HELD);
  assert_int_equal(ctl_seq_check(&s, 103, t), CTL_SEQ_RESTART);
}

static void test_age_backlog(void **state) {
  (void)state;
  const int64_t tau = 3 * MS;
  ctl_age_t a;
  ctl_age_init(&a, tau, 2 * tau);
  int64_t t = 1000 * MS;
  for (int64_t k = 0; k < 200; ++k) assert_false(ctl_age_old(&a, k, t + k * tau + (k % 3) * 100000));
  /* beamctl stopped for 1 s: the periods queued meanwhile arrive together afterwards */
  const int64_t cont = t + 199 * tau + 1000 * MS;
  for (int64_t k = 200; k < 300; ++k) assert_true(ctl_age_old(&a, k, cont + (k - 200) * 10000));
  /* the newest data, on time again, is used */
  const int64_t k_now = 200 + (1000 * MS) / tau;
  assert_false(ctl_age_old(&a, k_now, t + k_now * tau));
  assert_false(ctl_age_old(&a, k_now + 1, t + (k_now + 1) * tau));
  /* a count the anchor cannot place (a new count, a huge period) re-anchors, no overflow */
  assert_false(ctl_age_old(&a, 5, t));
  assert_false(ctl_age_old(&a, CTL_MAX_INDEX, t + tau));
  assert_false(ctl_age_old(&a, CTL_MAX_INDEX, INT64_MIN + 5));
}

static void test_age_jitter_drift_shift(void **state) {
  (void)state;
  const int64_t tau = 3 * MS;
  ctl_age_t a;
  ctl_age_init(&a, tau, 2 * tau);
  /* arrivals 0.6 .. 1.4 tau apart (fake_plant's realtime scenario): hardly ever old */
  unsigned seed = 4242;
  int64_t t = 0;
  int old = 0;
  for (int64_t k = 0; k < 20000; ++k) {
    t += (int64_t)((double)tau * (0.6 + 0.8 * (rand_r(&seed) / (double)RAND_MAX)));
    old += ctl_age_old(&a, k, t);
  }
  assert_true(old < 20000 / 100);
  /* a source clock 1 % slow: followed */
  ctl_age_reset(&a);
  for (int64_t k = 0; k < 20000; ++k) assert_false(ctl_age_old(&a, k, k * (tau + tau / 100)));
  /* a source whose offset moved by 1 s for good (paused, counting on): old for a while, then
     re-anchored: used again within CTL_AGE_REANCHOR periods */
  ctl_age_reset(&a);
  for (int64_t k = 0; k < 100; ++k) assert_false(ctl_age_old(&a, k, k * tau));
  int olds = 0;
  for (int64_t k = 100; k < 100 + 2 * CTL_AGE_REANCHOR; ++k) olds += ctl_age_old(&a, k, k * tau + 1000 * MS);
  assert_int_equal(olds, CTL_AGE_REANCHOR - 1);
}

static void test_sat_add(void **state) {
  (void)state;
  assert_int_equal(ctl_sat_add(1, 2), 3);
  assert_int_equal(ctl_sat_add(INT64_MAX - 1, 5), INT64_MAX);
  assert_int_equal(ctl_sat_add(INT64_MAX, INT64_MAX), INT64_MAX);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_in_order_repeat_stale), cmocka_unit_test(test_lone_forged_index),
      cmocka_unit_test(test_confirmed_jump_and_restart), cmocka_unit_test(test_silence),
      cmocka_unit_test(test_reset_and_first), cmocka_unit_test(test_samples_behind),
      cmocka_unit_test(test_age_backlog), cmocka_unit_test(test_age_jitter_drift_shift),
      cmocka_unit_test(test_sat_add),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
