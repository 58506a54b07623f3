/*
 * The control law against values worked out by hand on the tiny table of ctl_test_util.h, plus
 * the behaviours that need no plant: the k = 0 rule, the n* clamp, the linear Sd, re-arming,
 * saturation and its feedback, the safe output on bad input, SISO == MIMO with decoupled channels,
 * u(k-1) from the plant's echo (mrof_law_step_applied) and its refusals, the restart from measured
 * outputs (mrof_law_restart_from) and its refusals; latched one period later (latch_periods 1):
 * u(1) before any data (mrof_law_start_next), the step on the echo and the command sent ahead
 * (mrof_law_step_ahead), the restart predicted to the latch (mrof_law_restart_ahead), and their
 * refusals.
 */
#include "ctl_test_util.h"
#include "mrof_law.h"

#define TOL 1e-12

static mrof_gains_t g; /* large: static */
static mrof_law_t law, law2, law3;

static void init_or_fail(mrof_law_t *l, const mrof_gains_t *t, const mrof_law_options_t *o) {
  char err[256];
  if (mrof_law_init(l, t, o, err, sizeof err) != 0) fail_msg("mrof_law_init: %s", err);
}

static void step2(mrof_law_t *l, double y0, double y1, mrof_status_t *st, int expect_rc) {
  const double y[2] = {y0, y1};
  assert_int_equal(mrof_law_step(l, y, 2, st), expect_rc);
}

/* Every number below is the arithmetic of the comment beside it (see tiny_table). */
static void test_hand_computed_sequence(void **state) {
  (void)state;
  tiny_table(&g);
  init_or_fail(&law, &g, NULL);
  mrof_status_t st;
  /* k = 0, x0 = [2, 1]: S(0) = 2 > 2 delta = 0.25; ratio 8 > n_star = 4, so n* = 4.
   * Sd(1) = 3/4 * 2 = 1.5; u(0) = -2 + 0.5 + 0.2 + 2 * 1.5 = 1.7. */
  const double x0[2] = {2.0, 1.0};
  assert_int_equal(mrof_law_start(&law, x0, 2, &st), 0);
  assert_int_equal(st.k, 0);
  assert_int_equal(st.m, 1);
  assert_int_equal(st.n_star[0], 4);
  ASSERT_NEAR(st.S[0], 2.0, TOL);
  ASSERT_NEAR(st.Sd_next[0], 1.5, TOL);
  ASSERT_NEAR(st.u[0], 1.7, TOL);
  assert_true(st.flags & MROF_ST_REARMED);
  assert_true(st.flags & MROF_ST_REACHING);
  assert_false(st.flags & MROF_ST_REJECTED);
  /* k = 1, y = [1, 0.5]: S(1) = 0.25 + 0.25 + 1.7 = 2.2; Sd(2) = 2/4 * 2 = 1;
   * u(1) = 1 - 1 + 0.5 * 1.7 + 0.1 + 2 * 1 = 2.95. */
  step2(&law, 1.0, 0.5, &st, 0);
  assert_int_equal(st.k, 1);
  ASSERT_NEAR(st.S[0], 2.2, TOL);
  ASSERT_NEAR(st.Sd_next[0], 1.0, TOL);
  ASSERT_NEAR(st.u[0], 2.95, TOL);
  assert_false(st.flags & MROF_ST_REARMED);
  /* k = 2, y = [-1, 2]: S(2) = -0.25 + 1 + 2.95 = 3.7; Sd(3) = 1/4 * 2 = 0.5;
   * u(2) = -1 - 4 + 1.475 + 0.1 + 1 = -2.425. */
  step2(&law, -1.0, 2.0, &st, 0);
  ASSERT_NEAR(st.S[0], 3.7, TOL);
  ASSERT_NEAR(st.Sd_next[0], 0.5, TOL);
  ASSERT_NEAR(st.u[0], -2.425, TOL);
  /* k = 3, y = [0.5, 0.25]: S(3) = 0.125 + 0.125 - 2.425 = -2.175; Sd(4) = 0;
   * u(3) = 0.5 - 0.5 - 1.2125 + 0.1 = -1.1125. */
  step2(&law, 0.5, 0.25, &st, 0);
  ASSERT_NEAR(st.S[0], -2.175, TOL);
  ASSERT_NEAR(st.Sd_next[0], 0.0, 0.0);
  ASSERT_NEAR(st.u[0], -1.1125, TOL);
  assert_false(st.flags & MROF_ST_REACHING);
  /* k = 4, y = 0: S(4) = -1.1125; u(4) = -0.55625 + 0.1 = -0.45625. */
  step2(&law, 0.0, 0.0, &st, 0);
  assert_int_equal(st.k, 4);
  ASSERT_NEAR(st.S[0], -1.1125, TOL);
  ASSERT_NEAR(st.u[0], -0.45625, TOL);
  assert_int_equal(st.rejected_count, 0);
  assert_int_equal(st.saturated_count, 0);
}

/* Eq. 19 with the beam at rest: x0 = 0 gives S(0) = 0, no reaching phase, u(0) = f0_first. */
static void test_u0_rule_at_rest(void **state) {
  (void)state;
  tiny_table(&g);
  init_or_fail(&law, &g, NULL);
  mrof_status_t st;
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  ASSERT_NEAR(st.u[0], 0.2, 0.0);
  ASSERT_NEAR(st.S[0], 0.0, 0.0);
  ASSERT_NEAR(st.Sd_next[0], 0.0, 0.0);
  assert_int_equal(st.n_star[0], 0);
  assert_int_equal(st.flags & (MROF_ST_REACHING | MROF_ST_REARMED), 0);
  /* An explicit zero state is the same thing. */
  const double x0[2] = {0.0, 0.0};
  assert_int_equal(mrof_law_start(&law, x0, 2, &st), 0);
  ASSERT_NEAR(st.u[0], 0.2, 0.0);
  /* k = 1 uses F_y, F_u and f0 (not f0_first): y = [1, 0] gives 1 + 0.5 * 0.2 + 0.1 = 1.2. */
  step2(&law, 1.0, 0.0, &st, 0);
  ASSERT_NEAR(st.u[0], 1.2, TOL);
  /* With x0 on the boundary |S(0)| = 2 delta there is still no phase (strict inequality). */
  const double xb[2] = {0.25, 0.0};
  assert_int_equal(mrof_law_start(&law, xb, 2, &st), 0);
  assert_int_equal(st.n_star[0], 0);
  ASSERT_NEAR(st.u[0], -0.25 + 0.2, TOL);
}

/* n* < |S(0)| / (2 delta): the table's 4 is clamped to the largest integer below the ratio. */
static void test_n_star_clamp(void **state) {
  (void)state;
  tiny_table(&g);
  init_or_fail(&law, &g, NULL);
  static const struct { double S0; int n_star; } cases[] = {
      {2.0, 4},    /* ratio 8: table value */
      {1.25, 4},   /* ratio 5 */
      {1.0, 3},    /* ratio 4 == table: strict inequality leaves 3 */
      {-1.0, 3},   /* sign does not matter */
      {0.625, 2},  /* ratio 2.5 */
      {0.375, 1},  /* ratio 1.5 */
      {0.2500000000000001, 1}, /* just above 2 delta */
  };
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
    const double x0[2] = {cases[c].S0, 0.0};
    mrof_status_t st;
    assert_int_equal(mrof_law_start(&law, x0, 2, &st), 0);
    assert_int_equal(st.n_star[0], cases[c].n_star);
    const int ns = cases[c].n_star;
    /* Sd(1) = (n* - 1)/n* S(0) */
    ASSERT_NEAR(st.Sd_next[0], (double)(ns - 1) / ns * cases[c].S0, TOL);
  }
  /* delta = 0: no clamp, any nonzero S(0) starts a phase of the table's length. */
  g.delta_zeta[0] = 0.0;
  g.delta_o[0] = 0.0;
  init_or_fail(&law, &g, NULL);
  const double x0[2] = {1e-9, 0.0};
  mrof_status_t st;
  assert_int_equal(mrof_law_start(&law, x0, 2, &st), 0);
  assert_int_equal(st.n_star[0], 4);
}

/* Sd(k) = ((n* - k)/n*) S(0) for k <= n*, then 0, whatever the samples are. */
static void test_sd_decreases_linearly(void **state) {
  (void)state;
  tiny_table(&g);
  g.n_star = 7;
  init_or_fail(&law, &g, NULL);
  mrof_status_t st;
  const double S0 = -3.5; /* ratio 14 > 7 */
  const double x0[2] = {S0, 0.0};
  assert_int_equal(mrof_law_start(&law, x0, 2, &st), 0);
  assert_int_equal(st.n_star[0], 7);
  ASSERT_NEAR(st.Sd_next[0], 6.0 / 7.0 * S0, TOL);
  uint64_t rng = 7;
  for (int k = 1; k <= 12; ++k) {
    step2(&law, test_urand(&rng) - 0.5, test_urand(&rng) - 0.5, &st, 0);
    const double expect = k + 1 <= 7 ? (double)(7 - (k + 1)) / 7.0 * S0 : 0.0;
    ASSERT_NEAR(st.Sd_next[0], expect, TOL);
    assert_int_equal(!!(st.flags & MROF_ST_REACHING), k + 1 < 7);
    /* u(k) carries 2 Sd(k+1) on top of the k >= 1 law. */
    ASSERT_NEAR(st.u[0] - st.u_demand[0], 0.0, 0.0);
  }
}

static void test_saturation_and_feedback(void **state) {
  (void)state;
  tiny_table(&g);
  g.voltage_limit_v = 2.5;
  init_or_fail(&law, &g, NULL);
  mrof_status_t st;
  const double x0[2] = {2.0, 1.0};
  assert_int_equal(mrof_law_start(&law, x0, 2, &st), 0);
  ASSERT_NEAR(st.u[0], 1.7, TOL); /* within the limit */
  assert_int_equal(st.saturated_mask, 0);
  /* k = 1: demand 2.95 (as in the hand sequence) is clamped to 2.5. */
  step2(&law, 1.0, 0.5, &st, 0);
  ASSERT_NEAR(st.u_demand[0], 2.95, TOL);
  ASSERT_NEAR(st.u[0], 2.5, 0.0);
  assert_true(st.flags & MROF_ST_SATURATED);
  assert_int_equal(st.saturated_mask, 1);
  /* k = 2 must feed back the applied 2.5, not 2.95:
   * S(2) = -0.25 + 1 + 2.5 = 3.25; u(2) = -5 + 1.25 + 0.1 + 1 = -2.65 -> -2.5.
   * (Feeding back 2.95 would give S = 3.7 and u = -2.425, inside the limit.) */
  step2(&law, -1.0, 2.0, &st, 0);
  ASSERT_NEAR(st.S[0], 3.25, TOL);
  ASSERT_NEAR(st.u_demand[0], -2.65, TOL);
  ASSERT_NEAR(st.u[0], -2.5, 0.0);
  assert_int_equal(st.saturated_mask, 1);
  /* k = 3: S = 0.25 - 2.5 = -2.25; u = 0 - 1.25 + 0.1 = -1.15, not clamped. */
  step2(&law, 0.5, 0.25, &st, 0);
  ASSERT_NEAR(st.S[0], -2.25, TOL);
  ASSERT_NEAR(st.u[0], -1.15, TOL);
  assert_int_equal(st.saturated_mask, 0);
  assert_false(st.flags & MROF_ST_SATURATED);
  assert_int_equal(st.saturated_count, 2);
  /* A demand exactly at the limit is applied as is and not flagged: limit 0.2 = u(0) at rest. */
  g.voltage_limit_v = 0.2;
  init_or_fail(&law, &g, NULL);
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  ASSERT_NEAR(st.u[0], 0.2, 0.0);
  assert_int_equal(st.saturated_mask, 0);
}

/* Bad samples never reach the state: the safe output is returned and becomes u(k-1). */
static void test_safe_output_on_bad_input(void **state) {
  (void)state;
  tiny_table(&g);
  g.voltage_limit_v = 10.0;
  mrof_law_options_t o;
  mrof_law_options_default(&o);
  ASSERT_NEAR(o.max_abs_y_v, 1e4, 0.0);
  ASSERT_NEAR(o.safe_u_v[0], 0.0, 0.0);
  assert_int_equal(o.rearm, MROF_REARM_TABLE);

  /* Default safe output 0 V. */
  init_or_fail(&law, &g, &o);
  mrof_status_t st;
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  step2(&law, NAN, 0.0, &st, -1);
  assert_true(st.flags & MROF_ST_REJECT_NONFINITE);
  ASSERT_NEAR(st.u[0], 0.0, 0.0);
  assert_int_equal(st.rejected_count, 1);

  o.safe_u_v[0] = 0.7;
  init_or_fail(&law, &g, &o);
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0); /* u(0) = 0.2 */
  const double cases[][2] = {{NAN, 1.0}, {1.0, INFINITY}, {-INFINITY, 0.0}, {1e4 * (1 + 1e-15), 0.0}, {0.0, -2e4}};
  const unsigned why[] = {MROF_ST_REJECT_NONFINITE, MROF_ST_REJECT_NONFINITE, MROF_ST_REJECT_NONFINITE,
                          MROF_ST_REJECT_RANGE, MROF_ST_REJECT_RANGE};
  for (size_t c = 0; c < 5; ++c) {
    step2(&law, cases[c][0], cases[c][1], &st, -1);
    assert_int_equal(st.k, 1 + c);
    assert_int_equal(st.flags & MROF_ST_REJECTED, why[c]);
    ASSERT_NEAR(st.u[0], 0.7, 0.0);
    ASSERT_NEAR(st.S[0], 0.0, 0.0);
    assert_int_equal(st.rejected_count, c + 1);
  }
  /* Wrong sizes and NULL. */
  const double y3[3] = {0, 0, 0};
  assert_int_equal(mrof_law_step(&law, y3, 3, &st), -1);
  assert_true(st.flags & MROF_ST_REJECT_SIZE);
  assert_int_equal(mrof_law_step(&law, y3, 1, &st), -1);
  assert_true(st.flags & MROF_ST_REJECT_SIZE);
  assert_int_equal(mrof_law_step(&law, y3, 0, &st), -1);
  assert_int_equal(mrof_law_step(&law, NULL, 2, &st), -1);
  assert_true(st.flags & MROF_ST_REJECT_SIZE);
  ASSERT_NEAR(st.u[0], 0.7, 0.0);
  assert_int_equal(st.rejected_count, 9);
  assert_int_equal(st.k, 9);
  /* Exactly at the threshold is accepted. The next valid period sees u(k-1) = 0.7 (what the
   * plant received): y = [1e4, 0] gives S = 2500 + 0.7, u = 1e4 + 0.35 + 0.1 -> clamp 10. */
  step2(&law, 1e4, 0.0, &st, 0);
  ASSERT_NEAR(st.S[0], 2500.7, 1e-9);
  ASSERT_NEAR(st.u_demand[0], 10000.45, 1e-9);
  /* y = [1, 0.5] after u = 10: S = 0.5 + 10 = 10.5, u = 0 + 5 + 0.1 = 5.1. */
  step2(&law, 1.0, 0.5, &st, 0);
  ASSERT_NEAR(st.S[0], 10.5, TOL);
  ASSERT_NEAR(st.u[0], 5.1, TOL);

  /* A configurable threshold. */
  o.max_abs_y_v = 10.0;
  init_or_fail(&law, &g, &o);
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  step2(&law, 10.5, 0.0, &st, -1);
  assert_true(st.flags & MROF_ST_REJECT_RANGE);
  step2(&law, 9.5, 0.0, &st, 0);

  /* A bad x0 at k = 0 is rejected the same way, and k still advances. */
  const double xbad[2] = {NAN, 0.0};
  assert_int_equal(mrof_law_start(&law, xbad, 2, &st), -1);
  assert_true(st.flags & MROF_ST_REJECT_NONFINITE);
  ASSERT_NEAR(st.u[0], 0.7, 0.0);
  assert_int_equal(mrof_law_start(&law, xbad, 1, &st), -1);
  assert_true(st.flags & MROF_ST_REJECT_SIZE);
  assert_int_equal(mrof_law_start(&law, NULL, 2, &st), -1);
  step2(&law, 0.0, 0.0, &st, 0); /* k = 1 after a rejected start: u = 0.5 * 0.7 + 0.1 */
  assert_int_equal(st.k, 1);
  ASSERT_NEAR(st.u[0], 0.45, TOL);

  /* A voltage that overflows is not sent either: gains this large pass the table checks. */
  g.F_y[0][0] = 1e308;
  init_or_fail(&law, &g, &o);
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  step2(&law, 5.0, 0.0, &st, -1);
  assert_true(st.flags & MROF_ST_REJECT_OUTPUT);
  ASSERT_NEAR(st.u[0], 0.7, 0.0);
}

static void test_sequence_errors(void **state) {
  (void)state;
  tiny_table(&g);
  mrof_status_t st;
  /* A struct that was never initialised refuses everything. */
  static mrof_law_t zero;
  const double y[2] = {0, 0};
  assert_int_equal(mrof_law_step(&zero, y, 2, &st), -1);
  assert_true(st.flags & MROF_ST_NOT_INITIALISED);
  assert_int_equal(st.m, 0);
  assert_int_equal(mrof_law_start(&zero, NULL, 0, &st), -1);
  assert_int_equal(mrof_law_step(&zero, y, 2, NULL), -1);
  assert_int_equal(mrof_law_step(NULL, y, 2, &st), -1);
  mrof_law_reset(&zero); /* no effect, no crash */
  /* step before start: rejected, k does not advance. */
  init_or_fail(&law, &g, NULL);
  assert_int_equal(mrof_law_step(&law, y, 2, &st), -1);
  assert_true(st.flags & MROF_ST_NOT_STARTED);
  assert_int_equal(st.k, 0);
  /* reset returns to the state right after init. */
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  step2(&law, 1.0, 0.0, &st, 0);
  step2(&law, NAN, 0.0, &st, -1);
  mrof_law_reset(&law);
  assert_int_equal(mrof_law_step(&law, y, 2, &st), -1);
  assert_true(st.flags & MROF_ST_NOT_STARTED);
  assert_int_equal(st.rejected_count, 1); /* counters restarted at reset; this call is the first */
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  assert_int_equal(st.k, 0);
  step2(&law, 1.0, 0.0, &st, 0);
  ASSERT_NEAR(st.u[0], 1.2, TOL); /* u(k-1) was cleared: same as a fresh run */
}

/* Init validates the table and the options and leaves the target untouched when it refuses. */
static void test_init_refusals(void **state) {
  (void)state;
  char err[256];
  tiny_table(&g);
  init_or_fail(&law, &g, NULL);
  mrof_status_t st;
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  step2(&law, 1.0, 0.0, &st, 0); /* k is now 2 */
  memcpy(&law2, &law, sizeof law);

  mrof_law_options_t o;
  mrof_law_options_default(&o);
  g.voltage_limit_v = 1.0;
  o.safe_u_v[0] = 1.5;
  assert_int_equal(mrof_law_init(&law, &g, &o, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "safe_u_v[0]");
  o.safe_u_v[0] = NAN;
  assert_int_equal(mrof_law_init(&law, &g, &o, err, sizeof err), -1);
  mrof_law_options_default(&o);
  o.max_abs_y_v = 0.0;
  assert_int_equal(mrof_law_init(&law, &g, &o, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "max_abs_y_v");
  o.max_abs_y_v = NAN;
  assert_int_equal(mrof_law_init(&law, &g, &o, err, sizeof err), -1);
  mrof_law_options_default(&o);
  o.rearm = (mrof_rearm_t)7;
  assert_int_equal(mrof_law_init(&law, &g, &o, err, sizeof err), -1);

  tiny_table(&g);
  g.n = MROF_MAX_N + 1;
  assert_int_equal(mrof_law_init(&law, &g, NULL, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "dims.n = 21 exceeds the maximum 20");
  tiny_table(&g);
  g.Np = 3;
  assert_int_equal(mrof_law_init(&law, &g, NULL, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "dims.Np = 3");
  tiny_table(&g);
  g.m = 2;
  assert_int_equal(mrof_law_init(&law, &g, NULL, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "siso");
  tiny_table(&g);
  g.S_y[0][1] = NAN;
  assert_int_equal(mrof_law_init(&law, &g, NULL, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "S_y[0][1]: not finite");
  tiny_table(&g);
  g.PGamma_inv[0][0] = 2.0 + 1e-7;
  assert_int_equal(mrof_law_init(&law, &g, NULL, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "PGamma_inv");
  tiny_table(&g);
  g.n_star = 0;
  assert_int_equal(mrof_law_init(&law, &g, NULL, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "n_star");
  tiny_table(&g);
  g.delta_o[0] = -1e-3;
  assert_int_equal(mrof_law_init(&law, &g, NULL, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "delta_o[0]");
  tiny_table(&g);
  g.voltage_limit_v = 0.0;
  assert_int_equal(mrof_law_init(&law, &g, NULL, err, sizeof err), -1);
  ASSERT_CONTAINS(err, "voltage_limit_v");
  assert_int_equal(mrof_law_init(&law, NULL, NULL, err, sizeof err), -1);
  assert_int_equal(mrof_law_init(NULL, &g, NULL, err, sizeof err), -1);
  assert_int_equal(mrof_law_init(&law, NULL, NULL, NULL, 0), -1); /* no buffer: still refuses */

  /* None of the refusals touched the running instance. */
  assert_memory_equal(&law, &law2, sizeof law);
}

/* Re-arming restarts the reaching phase from S(k) at k >= 2 when S leaves the plan by more than
 * 2 delta; a phase in progress that follows its plan is left alone. */
static void test_rearm(void **state) {
  (void)state;
  tiny_table(&g);
  g.rearm = true;
  init_or_fail(&law, &g, NULL);
  mrof_status_t st;
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0); /* u(0) = 0.2 */
  /* k = 1, y = [4, 0]: S(1) = 1 + 0.2 = 1.2 > 0.25, but k < 2: no re-arm.
   * u(1) = 4 + 0.1 + 0.1 = 4.2. */
  step2(&law, 4.0, 0.0, &st, 0);
  assert_false(st.flags & MROF_ST_REARMED);
  ASSERT_NEAR(st.u[0], 4.2, TOL);
  /* k = 2, y = 0: S(2) = 4.2: re-arm with n* = 4 (ratio 16.8), Sd(3) = 3/4 * 4.2 = 3.15,
   * u(2) = 0.5 * 4.2 + 0.1 + 2 * 3.15 = 8.5. */
  step2(&law, 0.0, 0.0, &st, 0);
  assert_true(st.flags & MROF_ST_REARMED);
  assert_int_equal(st.rearmed_mask, 1);
  assert_int_equal(st.n_star[0], 4);
  ASSERT_NEAR(st.S[0], 4.2, TOL);
  ASSERT_NEAR(st.Sd_next[0], 3.15, TOL);
  ASSERT_NEAR(st.u[0], 8.5, TOL);
  memcpy(&law2, &law, sizeof law);
  memcpy(&law3, &law, sizeof law);
  /* k = 3 on plan: y = [-21.4, 0] gives S(3) = -5.35 + 8.5 = 3.15 = Sd(3): no re-arm,
   * Sd(4) = 2/4 * 4.2 = 2.1 although S(3) > 2 delta. */
  step2(&law, -21.4, 0.0, &st, 0);
  assert_false(st.flags & MROF_ST_REARMED);
  ASSERT_NEAR(st.Sd_next[0], 2.1, TOL);
  /* k = 3 off plan (same history): y = 0 gives S(3) = 8.5, 5.35 away from Sd(3): re-arm from
   * 8.5, Sd(4) = 3/4 * 8.5 = 6.375. */
  step2(&law2, 0.0, 0.0, &st, 0);
  assert_true(st.flags & MROF_ST_REARMED);
  ASSERT_NEAR(st.S[0], 8.5, TOL);
  ASSERT_NEAR(st.Sd_next[0], 6.375, TOL);
  /* k = 3 knocked towards zero (same history): y = [-33.6, 0] gives S(3) = 0.1, inside the band
   * but 3.05 away from the plan: the plan is replaced by no phase at all. */
  step2(&law3, -33.6, 0.0, &st, 0);
  ASSERT_NEAR(st.S[0], 0.1, 1e-12);
  assert_true(st.flags & MROF_ST_REARMED);
  assert_false(st.flags & MROF_ST_REACHING);
  assert_int_equal(st.n_star[0], 0);
  ASSERT_NEAR(st.Sd_next[0], 0.0, 0.0);
  /* Small departures (< 2 delta) never re-arm. */
  init_or_fail(&law, &g, NULL);
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  uint64_t rng = 3;
  for (int k = 1; k < 50; ++k) {
    /* Choose y so that S(k) = t (|t| <= 0.1 < 2 delta) and the law's u(k) = w stays small:
     *   0.25 y0 + 0.5 y1 = t - u(k-1),   y0 - 2 y1 = w - 0.5 u(k-1) - 0.1. */
    const double t = 0.2 * (test_urand(&rng) - 0.5), w = test_urand(&rng) - 0.5, up = st.u[0];
    const double y0 = (4.0 * (t - up) + w - 0.5 * up - 0.1) / 2.0, y1 = (4.0 * (t - up) - y0) / 2.0;
    step2(&law, y0, y1, &st, 0);
    ASSERT_NEAR(st.S[0], t, 1e-12);
    ASSERT_NEAR(st.u[0], w, 1e-12);
    assert_false(st.flags & MROF_ST_REARMED);
  }
  /* A period rejected for an unusable voltage does not keep the re-arm it triggered: with
   * F_y[0][0] = 1e305, y0 = 1e4 both re-arms (S = 2500.2) and overflows u. */
  g.F_y[0][0] = 1e305;
  init_or_fail(&law, &g, NULL);
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  step2(&law, 0.0, 0.0, &st, 0);
  step2(&law, 1e4, 0.0, &st, -1);
  assert_true(st.flags & MROF_ST_REJECT_OUTPUT);
  assert_int_equal(st.n_star[0], 0);
  step2(&law, 0.0, 0.0, &st, 0); /* S = u(k-1) = safe 0: nothing to re-arm, no plan left over */
  assert_int_equal(st.n_star[0], 0);
  ASSERT_NEAR(st.Sd_next[0], 0.0, 0.0);
  assert_false(st.flags & (MROF_ST_REACHING | MROF_ST_REARMED));
  g.F_y[0][0] = 1.0;
  /* The option overrides the table either way. */
  mrof_law_options_t o;
  mrof_law_options_default(&o);
  o.rearm = MROF_REARM_OFF;
  init_or_fail(&law, &g, &o);
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  step2(&law, 4.0, 0.0, &st, 0);
  step2(&law, 0.0, 0.0, &st, 0);
  assert_false(st.flags & MROF_ST_REARMED);
  ASSERT_NEAR(st.u[0], 2.2, TOL); /* 0.5 * 4.2 + 0.1, no Sd */
  g.rearm = false;
  o.rearm = MROF_REARM_ON;
  init_or_fail(&law, &g, &o);
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  step2(&law, 4.0, 0.0, &st, 0);
  step2(&law, 0.0, 0.0, &st, 0);
  assert_true(st.flags & MROF_ST_REARMED);
  ASSERT_NEAR(st.u[0], 8.5, TOL);
}

/* A second decoupled SISO channel, different numbers (and a different n* clamp). */
static void tiny_table_b(mrof_gains_t *t) {
  tiny_table(t);
  t->Gamma_tau[0][0] = 0.25; /* with P = [2, 0]: P Gamma_tau = 0.5, inverse 2 */
  t->P[0][0] = 2.0;
  t->PGamma_inv[0][0] = 2.0;
  t->F_y[0][0] = -0.75;
  t->F_y[0][1] = 0.3;
  t->F_u[0][0] = -0.2;
  t->F_x[0][0] = 0.4;
  t->F_x[0][1] = -1.5;
  t->S_y[0][0] = 1.5;
  t->S_y[0][1] = -0.125;
  t->S_u[0][0] = 0.6;
  t->f0[0] = -0.05;
  t->f0_first[0] = 0.03;
  t->delta_zeta[0] = 0.1;
  t->delta_o[0] = 0.15;
}

/* Channel c of status a against the single channel of status s (relative tolerance rel). */
static void same_channel(const mrof_status_t *a, int c, const mrof_status_t *s, double rel) {
  assert_int_equal(a->k, s->k);
  ASSERT_NEAR(a->u[c], s->u[0], rel * (1.0 + fabs(s->u[0])));
  ASSERT_NEAR(a->u_demand[c], s->u_demand[0], rel * (1.0 + fabs(s->u_demand[0])));
  ASSERT_NEAR(a->S[c], s->S[0], rel * (1.0 + fabs(s->S[0])));
  ASSERT_NEAR(a->Sd_next[c], s->Sd_next[0], rel * (1.0 + fabs(s->Sd_next[0])));
  assert_int_equal(a->n_star[c], s->n_star[0]);
  assert_int_equal((a->saturated_mask >> c) & 1u, s->saturated_mask);
  assert_int_equal((a->rearmed_mask >> c) & 1u, s->rearmed_mask);
  assert_int_equal((a->reaching_mask >> c) & 1u, s->reaching_mask);
}

/* Two SISO laws side by side equal one MIMO law with block-diagonal gains: per-component
 * reaching phases, clamps, re-arming, saturation and rejection do not leak between channels. */
static void test_siso_equals_mimo(void **state) {
  (void)state;
  static mrof_gains_t a, b, mm;
  static mrof_law_t la, lb, lm;
  tiny_table(&a);
  tiny_table_b(&b);
  a.rearm = b.rearm = true;
  a.voltage_limit_v = b.voltage_limit_v = 6.0;
  memset(&mm, 0, sizeof mm);
  memcpy(mm.model_sha256, a.model_sha256, sizeof mm.model_sha256);
  memcpy(mm.config_sha256, a.config_sha256, sizeof mm.config_sha256);
  mm.structure = MROF_STRUCTURE_MIMO;
  mm.n = 4;
  mm.m = 2;
  mm.p = 2;
  mm.N = 2;
  mm.Np = 4;
  strcpy(mm.actuators[0], "A1");
  strcpy(mm.actuators[1], "A2");
  strcpy(mm.sensors[0], "S1");
  strcpy(mm.sensors[1], "S2");
  mm.tau_s = a.tau_s;
  mm.delta_s = a.delta_s;
  mm.observability_index = 2;
  mm.n_star = a.n_star;
  mm.rearm = true;
  mm.voltage_limit_v = 6.0;
  const mrof_gains_t *ch[2] = {&a, &b};
  for (int c = 0; c < 2; ++c) {
    const mrof_gains_t *s = ch[c];
    const int x = 2 * c; /* state offset */
    for (int i = 0; i < 2; ++i) {
      for (int j = 0; j < 2; ++j) {
        mm.Phi_tau[x + i][x + j] = s->Phi_tau[i][j];
        mm.C0[2 * i + c][x + j] = s->C0[i][j]; /* sample i, sensor c */
        mm.Ly[x + i][2 * j + c] = s->Ly[i][j];
      }
      mm.Gamma_tau[x + i][c] = s->Gamma_tau[i][0];
      mm.D0[2 * i + c][c] = s->D0[i][0];
      mm.Lu[x + i][c] = s->Lu[i][0];
      mm.P[c][x + i] = s->P[0][i];
      mm.F_x[c][x + i] = s->F_x[0][i];
      mm.F_y[c][2 * i + c] = s->F_y[0][i];
      mm.S_y[c][2 * i + c] = s->S_y[0][i];
    }
    mm.PGamma_inv[c][c] = s->PGamma_inv[0][0];
    mm.F_u[c][c] = s->F_u[0][0];
    mm.S_u[c][c] = s->S_u[0][0];
    mm.f0[c] = s->f0[0];
    mm.f0_first[c] = s->f0_first[0];
    mm.zeta0[c] = s->zeta0[0];
    mm.o0[c] = s->o0[0];
    mm.delta_zeta[c] = s->delta_zeta[0];
    mm.delta_o[c] = s->delta_o[0];
  }
  init_or_fail(&la, &a, NULL);
  init_or_fail(&lb, &b, NULL);
  init_or_fail(&lm, &mm, NULL);
  /* The same table labelled "mimo" behaves exactly like its "siso" self. */
  static mrof_gains_t a_mimo;
  static mrof_law_t la_mimo;
  a_mimo = a;
  a_mimo.structure = MROF_STRUCTURE_MIMO;
  init_or_fail(&la_mimo, &a_mimo, NULL);

  mrof_status_t sa, sb, sm, sam;
  const double xa[2] = {1.0, 0.3}, xb[2] = {-0.6, 0.2}; /* n* 3 and 2 */
  const double xm[4] = {xa[0], xa[1], xb[0], xb[1]};
  assert_int_equal(mrof_law_start(&la, xa, 2, &sa), 0);
  assert_int_equal(mrof_law_start(&la_mimo, xa, 2, &sam), 0);
  assert_int_equal(mrof_law_start(&lb, xb, 2, &sb), 0);
  assert_int_equal(mrof_law_start(&lm, xm, 4, &sm), 0);
  uint64_t rng = 11;
  int saw_sat = 0, saw_rearm = 0, saw_diff_nstar = 0;
  for (int k = 0; k < 400; ++k) {
    if (k > 0) {
      double ya[2], yb[2], ym[4];
      for (int j = 0; j < 2; ++j) {
        /* mostly small, sometimes a kick, to exercise re-arming and saturation */
        const double scale = test_urand(&rng) < 0.05 ? 40.0 : 1.0;
        ya[j] = scale * (test_urand(&rng) - 0.5);
        yb[j] = scale * (test_urand(&rng) - 0.5);
        ym[2 * j + 0] = ya[j];
        ym[2 * j + 1] = yb[j];
      }
      int ra = mrof_law_step(&la, ya, 2, &sa);
      const int ram = mrof_law_step(&la_mimo, ya, 2, &sam);
      int rb = mrof_law_step(&lb, yb, 2, &sb);
      const int rm = mrof_law_step(&lm, ym, 4, &sm);
      assert_int_equal(ra, 0);
      assert_int_equal(ram, 0);
      assert_int_equal(rb, 0);
      assert_int_equal(rm, 0);
    }
    same_channel(&sam, 0, &sa, 0.0);
    const mrof_status_t *one[2] = {&sa, &sb};
    for (int c = 0; c < 2; ++c) {
      /* Adding the other channel's exact zeros does not change a sum: 1e-13 is generous. */
      same_channel(&sm, c, one[c], 1e-13);
      saw_sat |= (int)one[c]->saturated_mask;
      saw_rearm |= (int)one[c]->rearmed_mask;
    }
    saw_diff_nstar |= sa.n_star[0] != sb.n_star[0];
  }
  /* The run must have exercised what it claims to compare. */
  assert_true(saw_sat);
  assert_true(saw_rearm);
  assert_true(saw_diff_nstar);
}

/* mrof_law_step_applied fed the law's own output as the echo is mrof_law_step, bit for bit,
 * through a reaching phase, saturation and a rejected period; an echo that differs (the plant
 * held the previous command) is used instead of the law's own u(k-1). */
static void test_applied_echo(void **state) {
  (void)state;
  tiny_table(&g);
  g.voltage_limit_v = 2.5;
  init_or_fail(&law, &g, NULL);
  init_or_fail(&law2, &g, NULL);
  mrof_status_t a, b;
  const double x0[2] = {2.0, 1.0};
  assert_int_equal(mrof_law_start(&law, x0, 2, &a), 0);
  assert_int_equal(mrof_law_start(&law2, x0, 2, &b), 0);
  const double ys[][2] = {{1.0, 0.5}, {-1.0, 2.0}, {NAN, 0.0}, {0.5, 0.25}, {0.0, 0.0}, {0.3, -0.2}, {-0.1, 0.1}};
  int saturated = 0, rejected = 0;
  for (size_t k = 0; k < sizeof ys / sizeof ys[0]; ++k) {
    const double echo = b.u[0]; /* the law's last output: what a plant that latched it holds */
    const int ra = mrof_law_step(&law, ys[k], 2, &a);
    const int rb = mrof_law_step_applied(&law2, ys[k], 2, &echo, 1, &b);
    assert_int_equal(ra, rb);
    assert_memory_equal(&a.u[0], &b.u[0], sizeof(double));
    assert_memory_equal(&a.u_demand[0], &b.u_demand[0], sizeof(double));
    assert_memory_equal(&a.S[0], &b.S[0], sizeof(double));
    assert_memory_equal(&a.Sd_next[0], &b.Sd_next[0], sizeof(double));
    assert_int_equal(a.flags, b.flags);
    assert_int_equal(a.k, b.k);
    saturated += (a.flags & MROF_ST_SATURATED) != 0;
    rejected += ra != 0;
  }
  assert_true(saturated >= 1);
  assert_int_equal(rejected, 1);
  /* The hand sequence's k = 1 (u(0) = 1.7), but the plant held 0.5 instead (the previous
   * command): S(1) = 0.25 + 0.25 + 0.5 = 1.0; u(1) = 1 - 1 + 0.5 * 0.5 + 0.1 + 2 * 1 = 2.35. */
  g.voltage_limit_v = 10.0;
  init_or_fail(&law, &g, NULL);
  assert_int_equal(mrof_law_start(&law, x0, 2, &a), 0);
  const double y1[2] = {1.0, 0.5}, held = 0.5;
  assert_int_equal(mrof_law_step_applied(&law, y1, 2, &held, 1, &a), 0);
  ASSERT_NEAR(a.S[0], 1.0, TOL);
  ASSERT_NEAR(a.u[0], 2.35, TOL);
  /* beyond the limit is still what was held: used, not clamped (u(1) = 1 - 1 + 10 + 0.1 + 2) */
  init_or_fail(&law, &g, NULL);
  assert_int_equal(mrof_law_start(&law, x0, 2, &a), 0);
  const double big = 20.0;
  assert_int_equal(mrof_law_step_applied(&law, y1, 2, &big, 1, &a), 0);
  ASSERT_NEAR(a.S[0], 0.25 + 0.25 + 20.0, TOL);
  ASSERT_NEAR(a.u_demand[0], 1 - 1 + 10 + 0.1 + 2, TOL);
}

/* An echo that is missing, of the wrong count or not finite rejects the period: the safe output,
 * flagged MROF_ST_REJECT_APPLIED, counted, k advanced, and the law recovers at the next clean
 * period. Before the start it is MROF_ST_NOT_STARTED, as for mrof_law_step. */
static void test_applied_refusals(void **state) {
  (void)state;
  tiny_table(&g);
  g.voltage_limit_v = 10.0;
  mrof_law_options_t o;
  mrof_law_options_default(&o);
  o.safe_u_v[0] = 0.25;
  init_or_fail(&law, &g, &o);
  mrof_status_t st;
  const double y[2] = {0.1, 0.2}, good = 0.3, two[2] = {0.3, 0.3};
  assert_int_equal(mrof_law_step_applied(&law, y, 2, &good, 1, &st), -1);
  assert_true(st.flags & MROF_ST_NOT_STARTED);
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  const double bad[] = {NAN, INFINITY, -INFINITY};
  uint64_t k = 1;
  for (int i = 0; i < 5; ++i, ++k) {
    int rc;
    if (i < 3) rc = mrof_law_step_applied(&law, y, 2, &bad[i], 1, &st);
    else if (i == 3) rc = mrof_law_step_applied(&law, y, 2, NULL, 1, &st);
    else rc = mrof_law_step_applied(&law, y, 2, two, 2, &st);
    assert_int_equal(rc, -1);
    assert_true(st.flags & MROF_ST_REJECT_APPLIED);
    assert_true(st.flags & MROF_ST_REJECTED);
    ASSERT_NEAR(st.u[0], 0.25, 0.0);
    assert_int_equal(st.k, k);
    assert_int_equal(st.rejected_count, (uint64_t)i + 2); /* + the call before the start */
  }
  /* a count of 0 is refused too */
  assert_int_equal(mrof_law_step_applied(&law, y, 2, &good, 0, &st), -1);
  assert_true(st.flags & MROF_ST_REJECT_APPLIED);
  k++;
  /* the next clean period is the law again: u = 0.5 y0 - 2 y1 ... as mrof_law_step with u(k-1) = good */
  init_or_fail(&law2, &g, &o);
  mrof_status_t ref;
  assert_int_equal(mrof_law_start(&law2, NULL, 0, &ref), 0);
  assert_int_equal(mrof_law_step_applied(&law2, y, 2, &good, 1, &ref), 0);
  assert_int_equal(mrof_law_step_applied(&law, y, 2, &good, 1, &st), 0);
  assert_int_equal(st.k, k);
  ASSERT_NEAR(st.u[0], ref.u[0], 1e-12);
}

/* mrof_law_restart_from: x0 = L_y y + L_u u_held worked out by hand on the tiny table with a
 * reconstruction that mixes both samples and the echo, then u(0) from x0 (eq. 19), and the run
 * that follows bit-identical to a law started from that x0. */
static void test_restart_from_outputs(void **state) {
  (void)state;
  tiny_table(&g);
  g.Ly[0][1] = 0.5;
  g.Ly[1][0] = -0.25;
  g.Lu[0][0] = 0.5;
  g.Lu[1][0] = -1.0;
  init_or_fail(&law, &g, NULL);
  init_or_fail(&law2, &g, NULL);
  mrof_status_t st, ref;
  /* y = [2, 1], u_held = 0.5: x0 = [2 + 0.5 + 0.25, -0.5 + 1 - 0.5] = [2.75, 0]; S(0) = 2.75,
   * ratio 11 > n_star = 4, so n* = 4 and Sd(1) = 3/4 * 2.75 = 2.0625;
   * u(0) = -2.75 + 0 + 0.2 + 2 * 2.0625 = 1.575. */
  const double y[2] = {2.0, 1.0}, held = 0.5;
  assert_int_equal(mrof_law_restart_from(&law, y, 2, &held, 1, &st), 0);
  assert_int_equal(st.k, 0);
  assert_int_equal(st.n_star[0], 4);
  ASSERT_NEAR(st.S[0], 2.75, TOL);
  ASSERT_NEAR(st.Sd_next[0], 2.0625, TOL);
  ASSERT_NEAR(st.u[0], 1.575, TOL);
  assert_true(st.flags & MROF_ST_REARMED);
  assert_true(st.flags & MROF_ST_REACHING);
  const double x0[2] = {2.75, 0.0};
  assert_int_equal(mrof_law_start(&law2, x0, 2, &ref), 0);
  assert_memory_equal(&st.u[0], &ref.u[0], sizeof(double));
  /* from here on the same law: a restart mid-run (k reset to 1, a new reaching plan) */
  const double ys[][2] = {{1.0, 0.5}, {-1.0, 2.0}, {0.5, 0.25}};
  for (size_t k = 0; k < 3; ++k) {
    assert_int_equal(mrof_law_step(&law, ys[k], 2, &st), 0);
    assert_int_equal(mrof_law_step(&law2, ys[k], 2, &ref), 0);
    assert_memory_equal(&st.u[0], &ref.u[0], sizeof(double));
    assert_memory_equal(&st.S[0], &ref.S[0], sizeof(double));
    assert_int_equal(st.k, k + 1);
  }
  assert_int_equal(mrof_law_restart_from(&law, y, 2, &held, 1, &st), 0);
  assert_int_equal(st.k, 0);
  ASSERT_NEAR(st.u[0], 1.575, TOL);
}

/* Refusals, as mrof_law_start's: the safe output, counted (counters kept across restarts), k = 1
 * afterwards and the law started, so that the next clean period steps. */
static void test_restart_from_refusals(void **state) {
  (void)state;
  tiny_table(&g);
  mrof_law_options_t o;
  mrof_law_options_default(&o);
  o.safe_u_v[0] = 0.25;
  mrof_status_t st;
  static mrof_law_t never; /* never initialised */
  assert_int_equal(mrof_law_restart_from(&never, NULL, 0, NULL, 0, &st), -1);
  assert_int_equal(st.flags, MROF_ST_NOT_INITIALISED);
  init_or_fail(&law, &g, &o);
  const double y[2] = {0.1, 0.2}, nan_y[2] = {NAN, 0.2}, held = 0.3, two[2] = {0.3, 0.3}, inf_u = INFINITY;
  const double big_y[2] = {0.1, 2 * o.max_abs_y_v}; /* finite, out of range: refused as by a step */
  struct { const double *y; size_t ny; const double *u; size_t nu; unsigned why; } bad[] = {
      {NULL, 2, &held, 1, MROF_ST_REJECT_SIZE},       {y, 1, &held, 1, MROF_ST_REJECT_SIZE},
      {y, 3, &held, 1, MROF_ST_REJECT_SIZE},          {y, 2, NULL, 1, MROF_ST_REJECT_APPLIED},
      {y, 2, two, 2, MROF_ST_REJECT_APPLIED},         {y, 2, &held, 0, MROF_ST_REJECT_APPLIED},
      {nan_y, 2, &held, 1, MROF_ST_REJECT_NONFINITE}, {y, 2, &inf_u, 1, MROF_ST_REJECT_NONFINITE},
      {big_y, 2, &held, 1, MROF_ST_REJECT_RANGE}};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
    assert_int_equal(mrof_law_restart_from(&law, bad[i].y, bad[i].ny, bad[i].u, bad[i].nu, &st), -1);
    assert_int_equal(st.flags, bad[i].why);
    ASSERT_NEAR(st.u[0], 0.25, 0.0);
    assert_int_equal(st.k, 0);
    assert_int_equal(st.rejected_count, (uint64_t)i + 1);
  }
  /* started: the next period steps from u(k-1) = the safe output, as after a rejected start */
  init_or_fail(&law2, &g, &o);
  mrof_status_t ref;
  const double no_x0[2] = {NAN, 0.0};
  assert_int_equal(mrof_law_start(&law2, no_x0, 2, &ref), -1);
  assert_int_equal(mrof_law_step(&law, y, 2, &st), 0);
  assert_int_equal(mrof_law_step(&law2, y, 2, &ref), 0);
  assert_int_equal(st.k, 1);
  assert_memory_equal(&st.u[0], &ref.u[0], sizeof(double));
}

/* The tiny table latched one period later: F_ahead = 0.25, f0_second = 0.3 (round numbers, not
 * F_x Gamma_tau: the law applies the table as given). Every number is the arithmetic beside it. */
static void test_latch_one_period_later(void **state) {
  (void)state;
  tiny_table(&g);
  g.latch_periods = 1;
  g.F_ahead[0][0] = 0.25;
  g.f0_second[0] = 0.3;
  init_or_fail(&law, &g, NULL);
  mrof_status_t st;
  /* u(0) as latched at the boundary: 1.7 (test_hand_computed_sequence), S(0) = 2, n* = 4 */
  const double x0[2] = {2.0, 1.0};
  assert_int_equal(mrof_law_start(&law, x0, 2, &st), 0);
  ASSERT_NEAR(st.u[0], 1.7, TOL);
  /* u(1): x^(1) = Phi_tau x0 + Gamma_tau u(0) = [2 + 0.1 + 0.85, 1 + 1.7] = [2.95, 2.7];
   * S(1) = 2.95; Sd(2) = 2/4 * 2 = 1; u(1) = -2.95 + 1.35 + 0.3 + 2 * 1 = 0.7 */
  assert_int_equal(mrof_law_start_next(&law, &st), 0);
  assert_int_equal(st.k, 1);
  ASSERT_NEAR(st.S[0], 2.95, TOL);
  ASSERT_NEAR(st.Sd_next[0], 1.0, TOL);
  ASSERT_NEAR(st.u[0], 0.7, TOL);
  /* no second lead */
  assert_int_equal(mrof_law_start_next(&law2, &st), -1); /* law2 never initialised */
  /* u(2) from period 0's samples y = [1, 0.5], the echo u(0) = 1.7 and u(1) = 0.7 sent ahead:
   * 1 - 1 + 0.5 * 1.7 + 0.25 * 0.7 + 0.1 + 2 * Sd(3) (= 1/4 * 2 = 0.5) = 2.125; S(1) = 0.25 + 0.25 + 1.7 */
  step2(&law, 1.0, 0.5, &st, 0);
  assert_int_equal(st.k, 2);
  ASSERT_NEAR(st.S[0], 2.2, TOL);
  ASSERT_NEAR(st.Sd_next[0], 0.5, TOL);
  ASSERT_NEAR(st.u[0], 2.125, TOL);
  /* u(3) from y = [-1, 2] with what the plant says it held over period 1 (0.5, not 0.7) and the
   * command sent for period 2 (2.125): -1 - 4 + 0.25 + 0.53125 + 0.1 + 2 * Sd(4) (= 0) = -4.11875;
   * S = -0.25 + 1 + 0.5 = 1.25 */
  const double y3[2] = {-1.0, 2.0}, held = 0.5, ahead = 2.125;
  assert_int_equal(mrof_law_step_ahead(&law, y3, 2, &held, &ahead, 1, &st), 0);
  assert_int_equal(st.k, 3);
  ASSERT_NEAR(st.S[0], 1.25, TOL);
  ASSERT_NEAR(st.u[0], -4.11875, TOL);
  assert_false(st.flags & MROF_ST_REACHING);
  /* u(4) on the law's own outputs: the echo u(2) = 2.125, ahead u(3) = -4.11875, y = 0:
   * 1.0625 - 1.0296875 + 0.1 = 0.1328125; S = u(2) = 2.125 */
  step2(&law, 0.0, 0.0, &st, 0);
  ASSERT_NEAR(st.S[0], 2.125, TOL);
  ASSERT_NEAR(st.u[0], 0.1328125, TOL);
  /* the restart predicted to the latch: x^ = Ly y + Lu u_held = [1, 0.5 + 0.5] for y = [1, 0.5],
   * u_held = 1; x0 = Phi_tau x^ + Gamma_tau u_ahead = [1 + 0.1 + 1, 1 + 2] = [2.1, 3] for u_ahead = 2;
   * S(0) = 2.1, ratio 8.4: n* = 4, Sd(1) = 1.575; u(0) = -2.1 + 1.5 + 0.2 + 3.15 = 2.75 */
  const double yr[2] = {1.0, 0.5}, uh = 1.0, ua = 2.0;
  assert_int_equal(mrof_law_restart_ahead(&law, yr, 2, &uh, &ua, 1, &st), 0);
  assert_int_equal(st.k, 0);
  assert_int_equal(st.n_star[0], 4);
  ASSERT_NEAR(st.S[0], 2.1, TOL);
  ASSERT_NEAR(st.u[0], 2.75, TOL);
  /* a restart's output is from data: no lead after it (the safe output, 0 V) */
  assert_int_equal(mrof_law_start_next(&law, &st), -1);
  assert_true(st.flags & MROF_ST_NO_LEAD);
  ASSERT_NEAR(st.u[0], 0.0, 0.0);
}

static void test_latch_refusals(void **state) {
  (void)state;
  tiny_table(&g);
  init_or_fail(&law, &g, NULL); /* latched at the boundary: no lead, u_ahead unused */
  mrof_status_t st;
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  assert_int_equal(mrof_law_start_next(&law, &st), -1);
  assert_true(st.flags & MROF_ST_NO_LEAD);
  assert_true(st.flags & MROF_ST_REJECTED);
  const double y[2] = {1.0, 0.5}, held = 1.0;
  /* latch 0: step_ahead is step_applied, u_ahead may be NULL; bit-identical to it */
  init_or_fail(&law, &g, NULL);
  init_or_fail(&law2, &g, NULL);
  mrof_status_t a, b;
  assert_int_equal(mrof_law_start(&law, NULL, 0, &a), 0);
  assert_int_equal(mrof_law_start(&law2, NULL, 0, &b), 0);
  assert_int_equal(mrof_law_step_ahead(&law, y, 2, &held, NULL, 1, &a), 0);
  assert_int_equal(mrof_law_step_applied(&law2, y, 2, &held, 1, &b), 0);
  assert_memory_equal(&a.u[0], &b.u[0], sizeof(double));
  /* latch 1: u_ahead NULL or not finite is refused (the safe output), so is a start_next twice */
  g.latch_periods = 1;
  g.F_ahead[0][0] = 0.25;
  init_or_fail(&law, &g, NULL);
  assert_int_equal(mrof_law_start(&law, NULL, 0, &st), 0);
  assert_int_equal(mrof_law_start_next(&law, &st), 0);
  assert_int_equal(mrof_law_start_next(&law, &st), -1);
  assert_true(st.flags & MROF_ST_NO_LEAD);
  assert_int_equal(mrof_law_step_ahead(&law, y, 2, &held, NULL, 1, &st), -1);
  assert_true(st.flags & MROF_ST_REJECT_APPLIED);
  const double nan_ahead = NAN;
  assert_int_equal(mrof_law_step_ahead(&law, y, 2, &held, &nan_ahead, 1, &st), -1);
  assert_true(st.flags & MROF_ST_REJECT_APPLIED);
  assert_int_equal(mrof_law_restart_ahead(&law, y, 2, &held, NULL, 1, &st), -1);
  assert_true(st.flags & MROF_ST_REJECT_APPLIED);
  /* a rejected start has no lead either */
  const double bad_x0[2] = {NAN, 0.0};
  assert_int_equal(mrof_law_start(&law, bad_x0, 2, &st), -1);
  assert_int_equal(mrof_law_start_next(&law, &st), -1);
  assert_true(st.flags & MROF_ST_NO_LEAD);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_hand_computed_sequence),
      cmocka_unit_test(test_u0_rule_at_rest),
      cmocka_unit_test(test_n_star_clamp),
      cmocka_unit_test(test_sd_decreases_linearly),
      cmocka_unit_test(test_saturation_and_feedback),
      cmocka_unit_test(test_safe_output_on_bad_input),
      cmocka_unit_test(test_sequence_errors),
      cmocka_unit_test(test_init_refusals),
      cmocka_unit_test(test_rearm),
      cmocka_unit_test(test_siso_equals_mimo),
      cmocka_unit_test(test_applied_echo),
      cmocka_unit_test(test_applied_refusals),
      cmocka_unit_test(test_restart_from_outputs),
      cmocka_unit_test(test_restart_from_refusals),
      cmocka_unit_test(test_latch_one_period_later),
      cmocka_unit_test(test_latch_refusals),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
