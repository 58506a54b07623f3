/* beamsim_realtime.c - the realtime clock: periods on the wall clock, commands latched at their boundaries (beamsim.h). */
#define _GNU_SOURCE
#include "beamsim.h"

/* Offers every queued command to the latch (beamsim_latch.h) before the latch of period next at
 * latch_ns; the slack of each one for a period near it (--slack-report). truth_flags: those of the
 * period whose truth is still to be published, or NULL. */
static void rt_collect(run_t *R, int64_t next, int64_t latch_ns, int32_t *truth_flags) {
  beamsim_cmd_t c;
  while (beamsim_io_pop_cmd(R->io, &c)) {
    const beamsim_latch_verdict_t v = beamsim_latch_offer(&R->L, &c, next, latch_ns, truth_flags);
    if (v != BEAMSIM_CMD_FOREIGN && v != BEAMSIM_CMD_CONTRACT && v != BEAMSIM_CMD_AGED && c.period >= next - 1 &&
        c.period <= next + 2)
      beamsim_note_slack(R, latch_ns + (c.period - next) * R->tau_ns - c.arrival_ns);
  }
}

/* Realtime, on the plant's own period clock (t0 + k tau, CLOCK_MONOTONIC): at the latch of period k
 * the newest command for period k that arrived before t0 + k tau is taken (else the previous
 * voltages are held, then the watchdog's 0 V; period 0 expects none: nobody has seen data yet, and
 * per-sample output, which sends no start request, expects none before period 1 + latch_periods,
 * the first a controller can answer from period 0's samples);
 * then the truth of period k - 1 is published (its state at k tau, LATE when a command for it came
 * after its latch), period k is simulated at once (its input is known from the latch on), and its
 * samples are published as they are taken: the batch at t0 + (k+1) tau - Delta, with the last
 * one; per-sample output, sample j at t0 + k tau + j Delta. The command computed from the batch of
 * period k is for period k + 1 + latch_periods, due by its boundary (Delta later with latch_periods 0,
 * tau + Delta with 1); one that arrives after is never applied (beamsim_latch: late). The loop
 * neither allocates nor prints, and publishes without waiting. */
int beamsim_run_realtime(run_t *R) {
  const options_t *o = R->o;
  beamsim_latch_setup(R, false);
  echo_t E[2];
  int cur = 0;
  bool truth_due = false; /* the truth of period k - 1 is still to be published */
  const double zero[PLANT_MAX_M] = {0};
  const int64_t first_expected = R->per_sample ? 1 + R->latch_periods : 1;
  /* wake within ~1 us of each period boundary rather than the default 50 us timer slack */
  if (prctl(PR_SET_TIMERSLACK, 1000UL, 0UL, 0UL, 0UL) != 0 && !o->quiet)
    fprintf(stderr, "beamsim: warning: prctl(PR_SET_TIMERSLACK) failed: %s\n", strerror(errno));
  const int64_t t0 = sb_rt_now_ns() + 20000000; /* 20 ms to settle */
  /* A start request 20 and 10 ms before period 0 (batched output): the controller starts its law
   * and answers with u(0) (and u(1) with latch_periods 1), latched at t0 (and t0 + tau) when they
   * are there; its first command on data then runs on warm paths (without this, it was late in
   * every realtime run measured). */
  if (!o->open_loop && !R->per_sample) {
    beamsim_publish_start_request(R, t0);
    sb_rt_sleep_until(t0 - 10000000, &beamsim_stop);
    beamsim_publish_start_request(R, t0);
  }
  int64_t k = 0;
  for (; k < R->periods && !beamsim_stop; ++k) {
    echo_t *Ek = &E[cur], *Eprev = &E[cur ^ 1];
    const int64_t latch_ns = t0 + k * R->tau_ns, due_ns = latch_ns + R->tau_ns - R->delta_ns;
    sb_rt_sleep_until(latch_ns, &beamsim_stop);
    if (beamsim_stop) break;
    if (!o->open_loop) rt_collect(R, k, latch_ns, truth_due ? &Eprev->truth_flags : NULL);
    beamsim_latch_at(&R->L, k, latch_ns, !o->open_loop && k >= first_expected, Ek);
    if (!o->open_loop && k >= first_expected) R->margin_expected++;
    if (truth_due) beamsim_publish_truth(R, k - 1, Eprev);
    if (beamsim_sim_period(R, k, k > 0 ? Eprev->u : zero, Ek->u)) return SB_EXIT_RUNTIME;
    if (R->per_sample) {
      for (int j = 0; j < R->N && !beamsim_stop; ++j) {
        sb_rt_sleep_until_precise(latch_ns + j * R->delta_ns, &beamsim_stop);
        beamsim_publish_sample(R, k, j, Ek);
      }
    } else {
      sb_rt_sleep_until_precise(due_ns, &beamsim_stop); /* the batch on time: the slack starts here */
      beamsim_publish_sensors(R, k, Ek);
    }
    if (sb_rt_now_ns() - due_ns > R->tau_ns / 2) atomic_fetch_add(&R->overruns, 1);
    atomic_store(&R->k_done, k + 1);
    truth_due = true;
    if (!o->open_loop) rt_collect(R, k + 1, latch_ns + R->tau_ns, &Ek->truth_flags);
    cur ^= 1;
  }
  if (truth_due) { /* the last period's truth: at its end, once a late command for it is known */
    if (!beamsim_stop) sb_rt_sleep_until(t0 + k * R->tau_ns, &beamsim_stop);
    if (!o->open_loop) rt_collect(R, k, t0 + k * R->tau_ns, &E[cur ^ 1].truth_flags);
    beamsim_publish_truth(R, k - 1, &E[cur ^ 1]);
  }
  return SB_EXIT_OK;
}
