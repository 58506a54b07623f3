/* beamsim_lockstep.c - the lockstep protocol: the plant waits for each period's command (beamsim.h). */
#define _GNU_SOURCE
#include "beamsim.h"

typedef void (*republish_fn)(run_t *R, int64_t k);
/* The batches the awaited command (for period k + 1) may answer: period k - latch_periods, and with
 * latch_periods 1 period k after it, oldest first (a controller answers a repeated period with the
 * command it sent for it: the lost one, or the one to keep for the next period). */
static void republish_sensors(run_t *R, int64_t k) {
  if (R->latch_periods && k > 0) {
    double *cur = R->y; /* the batch of period k - 1 from its copy */
    R->y = R->y_prev;
    beamsim_publish_sensors(R, k - 1, &R->echo_prev);
    R->y = cur;
  }
  beamsim_publish_sensors(R, k, &R->echo_cur);
}
static void republish_start(run_t *R, int64_t k) {
  (void)k;
  beamsim_publish_start_request(R, 0);
}

/* Lockstep: waits until the latch of period `want` has something to take (beamsim_latch_ready: its
 * command, or the owner's SHUTDOWN for a later period): `attempts` slices of slice_ns, re-publishing
 * between them. Every command taken off the queue is offered to the latch (beamsim_latch_offer:
 * truth_flags those of period want - 1). 1 ready, 0 not, -1 stop requested. */
static int await_cmd(run_t *R, int64_t want, int64_t slice_ns, int attempts, republish_fn again, int64_t k,
                     int32_t *truth_flags) {
  for (int a = 0; a < attempts; ++a) {
    if (a > 0) {
      again(R, k);
      atomic_fetch_add(&R->republished, 1);
    }
    const int64_t deadline = sb_rt_now_ns() + slice_ns;
    for (;;) {
      beamsim_cmd_t c;
      while (beamsim_io_pop_cmd(R->io, &c)) (void)beamsim_latch_offer(&R->L, &c, want, INT64_MAX, truth_flags);
      if (beamsim_latch_ready(&R->L, want)) return 1;
      if (beamsim_stop) return -1;
      const int64_t left = deadline - sb_rt_now_ns();
      if (left <= 0) break;
      (void)beamsim_io_wait_cmd(R->io, left); /* -1 (signal): the loop re-checks beamsim_stop */
    }
  }
  return 0;
}

/* Commands that nobody waits for any more (the last period, open loop). The answers to the last
 * batches (for periods not run) are dropped uncounted. */
static void drain_cmds(run_t *R, int64_t next, int32_t *truth_flags) {
  beamsim_cmd_t c;
  while (beamsim_io_pop_cmd(R->io, &c)) {
    if (c.period >= R->periods && next == R->periods) continue;
    (void)beamsim_latch_offer(&R->L, &c, next, INT64_MAX, truth_flags);
  }
}

/* Lockstep: period k runs on what was latched for it: its command, when it came before the plant
 * gave up waiting (--cmd-timeout x (1 + --retries)), else the previous voltages (the watchdog's 0 V
 * after --watchdog misses in a row). With latch_periods 1 the command for period k + 1 answers the
 * batch of period k - 1, so it was computed while the plant simulated period k, and the wait after
 * the batch of k is usually none. Truth k is published after the latch of k + 1, when a late
 * command for k is known. Per-sample output sends no start request: the periods before the first
 * a controller can answer from period 0's samples (1 + latch_periods) run at 0 V, unflagged. */
int beamsim_run_lockstep(run_t *R) {
  const options_t *o = R->o;
  beamsim_latch_setup(R, true);
  echo_t E[2];
  int cur = 0;
  bool gone = false;
  int64_t heard_gone = 0; /* heard when the plant stopped waiting */
  const double zero[PLANT_MAX_M] = {0};
  const int64_t start_attempts = (int64_t)ceil(o->start_timeout_s * 1e9 / START_REPEAT_NS);
  const int64_t first_answer = 1 + R->latch_periods; /* per-sample: the first period with a command */
  if (!o->open_loop && !R->per_sample) {
    /* start request until the command for period 0 arrives */
    beamsim_publish_start_request(R, 0);
    const int rc = await_cmd(R, 0, START_REPEAT_NS, (int)start_attempts, republish_start, 0, NULL);
    if (rc < 0) return SB_EXIT_OK;
    if (rc == 0) {
      fprintf(stderr,
              "beamsim: no controller answered the start request on %s within %g s (no command for period 0 on %s); "
              "is beamctl running on %s? (--open-loop runs without one)\n",
              o->sensor_ch, o->start_timeout_s, o->cmd_ch, o->url);
      return SB_EXIT_RUNTIME;
    }
    beamsim_latch_at(&R->L, 0, sb_rt_now_ns(), true, &E[cur]);
  } else {
    /* open loop: 0 V throughout; per-sample output has no start request: period 0 at 0 V, unflagged */
    beamsim_latch_at(&R->L, 0, 0, false, &E[cur]);
  }
  for (int64_t k = 0; k < R->periods && !beamsim_stop; ++k) {
    echo_t *Ek = &E[cur], *En = &E[cur ^ 1];
    if (R->latch_periods && k > 0) { /* the batch of period k - 1, kept for a re-publication */
      memcpy(R->y_prev, R->y, (size_t)R->N * (size_t)R->p * sizeof(double));
      R->echo_prev = R->echo_cur;
    }
    if (beamsim_sim_period(R, k, k > 0 ? En->u : zero, Ek->u)) return SB_EXIT_RUNTIME; /* En: still period k-1 */
    R->echo_cur = *Ek;
    beamsim_publish_sensors(R, k, Ek);
    atomic_store(&R->k_done, k + 1);
    if (k + 1 == R->periods || o->open_loop) {
      if (!o->open_loop) drain_cmds(R, k + 1, &Ek->truth_flags);
      /* open loop: the same hold, unflagged. No latch for the period after the run: a command kept
         for it (with latch_periods 1 the answer to the batch before the last may come while the
         plant waits for the last period's) is dropped uncounted, as drain_cmds drops the others */
      if (k + 1 < R->periods) beamsim_latch_at(&R->L, k + 1, 0, false, En);
      beamsim_publish_truth(R, k, Ek);
      cur ^= 1;
      continue;
    }
    if (gone && R->L.heard != heard_gone) { /* a controller (again, or a new one): wait for it again */
      gone = false;
      if (!o->quiet)
        fprintf(stderr, "beamsim: commands again (source %016" PRIx64 ", period %" PRId64 "): waiting for them\n",
                R->L.owner, k + 1);
    }
    int rc;
    if (R->per_sample && k + 1 < first_answer) /* no controller can answer yet */
      rc = -2;
    else if (R->per_sample && k + 1 == first_answer) /* the first answer plays the start handshake */
      rc = await_cmd(R, k + 1, START_REPEAT_NS, (int)start_attempts, republish_sensors, k, &Ek->truth_flags);
    else if (gone)
      rc = await_cmd(R, k + 1, 0, 1, republish_sensors, k, &Ek->truth_flags); /* poll only */
    else
      rc = await_cmd(R, k + 1, (int64_t)(o->cmd_timeout_s * 1e9), 1 + o->retries, republish_sensors, k,
                     &Ek->truth_flags);
    if (rc == -1) {
      beamsim_publish_truth(R, k, Ek);
      break;
    }
    if (rc == 0 && R->per_sample && k + 1 == first_answer) {
      fprintf(stderr, "beamsim: no controller answered period 0's samples on %s within %g s; is beamctl running "
                      "with --input sample on %s?\n", o->sensor_ch, o->start_timeout_s, o->url);
      return SB_EXIT_RUNTIME;
    }
    beamsim_latch_at(&R->L, k + 1, sb_rt_now_ns(), rc != -2, En);
    beamsim_publish_truth(R, k, Ek);
    if (R->L.shutdown_latched) {
      /* the controller left: not waiting any more (a plant that waited for a controller that left
         would stall); the watchdog stays armed, and a controller heard from again (a new one, or the
         same one after a forged SHUTDOWN) is waited for again */
      gone = true;
      heard_gone = R->L.heard;
      if (!o->quiet)
        fprintf(stderr, "beamsim: the controller shut down (period %" PRId64 "): 0 V; finishing without waiting, a new "
                        "controller may take over\n", R->L.period);
    }
    if (rc == 0 && !gone && o->gone_after > 0 && R->L.misses >= o->gone_after) {
      gone = true;
      heard_gone = R->L.heard;
      if (!o->quiet)
        fprintf(stderr, "beamsim: no command for %" PRId64 " periods in a row: the controller is gone; finishing "
                        "without waiting (0 V after --watchdog %d misses)\n", R->L.misses, o->watchdog);
    }
    cur ^= 1;
  }
  return SB_EXIT_OK;
}
