/* beamsim_realtime.c - the realtime clock: periods on the wall clock, commands latched at their boundaries (beamsim.h). */
#define _GNU_SOURCE
#include "beamsim.h"

/* Realtime: pending commands by period (the latch of period `next` takes the newest for it). */
enum { RT_SLOTS = 4 }; /* periods next .. next + 2 */
typedef struct rt_pending {
  bool used[RT_SLOTS];
  beamsim_cmd_t c[RT_SLOTS];
} rt_pending_t;

/* Moves the queued commands that pass beamsim_screen() into the slots: for period next (arrived by
 * latch_ns), next + 1 or next + 2 (kept: a newer one for another period never pushes one out);
 * for a past period late, outdated or stale (beamsim_past_cmd); beyond next + 2 stale (a controller still
 * counting the periods of a plant run that died). *late_next: a command for `next` arrived after
 * latch_ns (the loop woke late). */
static void rt_collect(run_t *R, hold_t *H, rt_pending_t *P, int64_t next, int64_t latch_ns, echo_t *E_last,
                       bool *late_next) {
  beamsim_cmd_t c;
  while (beamsim_io_pop_cmd(R->io, &c)) {
    if (!beamsim_screen(R, H, &c, next, E_last)) continue;
    if (c.period >= next - 1 && c.period <= next + 2) beamsim_note_slack(R, latch_ns + (c.period - next) * R->tau_ns - c.arrival_ns);
    if (c.period < next) {
      beamsim_past_cmd(R, H, &c, next, E_last);
    } else if (c.period > next + 2) {
      atomic_fetch_add(&R->stale, 1);
    } else if (c.period == next && c.arrival_ns > latch_ns) {
      atomic_fetch_add(&R->late, 1);
      *late_next = true;
    } else {
      const int s = (int)(c.period % RT_SLOTS);
      if (P->used[s]) atomic_fetch_add(&R->stale, 1); /* superseded: the newest for a period wins */
      P->used[s] = true;
      P->c[s] = c;
    }
  }
}

/* Realtime, on the plant's own period clock (t0 + k tau, CLOCK_MONOTONIC): at the latch of period k
 * the newest command for period k that arrived before t0 + k tau is taken (else the previous
 * voltages are held, then the watchdog's 0 V; period 0 expects none: nobody has seen data yet);
 * then the truth of period k - 1 is published (its state at k tau, LATE when a command for it came
 * after its latch), period k is simulated at once (its input is known from the latch on), and its
 * samples are published as they are taken: the batch at t0 + (k+1) tau - Delta, with the last
 * one; per-sample output, sample j at t0 + k tau + j Delta. The command for period k + 1 is due by
 * t0 + (k+1) tau, Delta later; one that arrives after is never applied (rt_collect: late). The
 * loop neither allocates nor prints, and publishes without waiting. */
int beamsim_run_realtime(run_t *R) {
  const options_t *o = R->o;
  hold_t H = {.period = -1, .last_latched = -1};
  rt_pending_t P = {0};
  echo_t E[2];
  int cur = 0;
  bool truth_due = false;    /* the truth of period k - 1 is still to be published */
  bool late_pending = false; /* a command for period k arrived after its latch (seen before it) */
  const double zero[PLANT_MAX_M] = {0};
  /* wake within ~1 us of each period boundary rather than the default 50 us timer slack */
  if (prctl(PR_SET_TIMERSLACK, 1000UL, 0UL, 0UL, 0UL) != 0 && !o->quiet)
    fprintf(stderr, "beamsim: warning: prctl(PR_SET_TIMERSLACK) failed: %s\n", strerror(errno));
  const int64_t t0 = sb_rt_now_ns() + 20000000; /* 20 ms to settle */
  /* A start request 20 and 10 ms before period 0 (batched output): the controller starts its law
   * and answers with u(0), which is latched at t0 when it is there; its first command on data,
   * u(1), then runs on warm paths (without this, u(1) was late in every realtime run measured). */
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
    bool late_k = late_pending;
    late_pending = false;
    if (!o->open_loop) rt_collect(R, &H, &P, k, latch_ns, truth_due ? Eprev : NULL, &late_k);
    const int s = (int)(k % RT_SLOTS);
    /* kept from an owner that has since been released (its SHUTDOWN, the watchdog): its own
       commands claim the channel again, another's (the channel was taken meanwhile) are stale */
    bool have = !o->open_loop && P.used[s] && P.c[s].period == k;
    if (have && H.owner && P.c[s].source != H.owner) {
      have = false;
      atomic_fetch_add(&R->stale, 1);
    }
    if (have && P.c[s].arrival_ns > latch_ns) { /* kept for a later period, but it came after this
                                                    latch (the loop ran late): never applied */
      have = false;
      late_k = true;
      atomic_fetch_add(&R->late, 1);
    }
    if (have && !H.owner) beamsim_claim_owner(R, &H, P.c[s].source, P.c[s].arrival_ns);
    beamsim_latch(R, &H, have ? &P.c[s] : NULL, !o->open_loop && k > 0, latch_ns, Ek);
    P.used[s] = false;
    if (late_k) Ek->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_LATE;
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
    if (!o->open_loop) rt_collect(R, &H, &P, k + 1, latch_ns + R->tau_ns, Ek, &late_pending);
    cur ^= 1;
  }
  if (truth_due) { /* the last period's truth: at its end, once a late command for it is known */
    if (!beamsim_stop) sb_rt_sleep_until(t0 + k * R->tau_ns, &beamsim_stop);
    bool late_next = false;
    if (!o->open_loop) rt_collect(R, &H, &P, k, t0 + k * R->tau_ns, &E[cur ^ 1], &late_next);
    beamsim_publish_truth(R, k - 1, &E[cur ^ 1]);
  }
  return SB_EXIT_OK;
}
