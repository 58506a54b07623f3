/* beamsim_lockstep.c - the lockstep protocol: the plant waits for each period's command (beamsim.h). */
#define _GNU_SOURCE
#include "beamsim.h"

typedef void (*republish_fn)(run_t *R, int64_t k);
static void republish_sensors(run_t *R, int64_t k) { beamsim_publish_sensors(R, k, R->echo_published); }
static void republish_start(run_t *R, int64_t k) {
  (void)k;
  beamsim_publish_start_request(R, 0);
}

/* Lockstep: waits for the command for period `want`: `attempts` slices of slice_ns, re-publishing
 * between them. Each passes beamsim_screen() first; a SHUTDOWN for a later period is taken (the
 * controller is leaving); commands for past periods are late, outdated or stale (beamsim_past_cmd, E_last
 * = the echo of period want - 1), for other later periods stale. 1 found, 0 none, -1 stop
 * requested. */
static int await_cmd(run_t *R, hold_t *H, int64_t want, int64_t slice_ns, int attempts, republish_fn again,
                     int64_t k, echo_t *E_last, beamsim_cmd_t *out) {
  for (int a = 0; a < attempts; ++a) {
    if (a > 0) {
      again(R, k);
      atomic_fetch_add(&R->republished, 1);
    }
    const int64_t deadline = sb_rt_now_ns() + slice_ns;
    for (;;) {
      beamsim_cmd_t c;
      while (beamsim_io_pop_cmd(R->io, &c)) {
        if (!beamsim_screen(R, H, &c, want, E_last)) continue;
        if (c.period == want || ((c.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN) && c.period > want)) {
          *out = c;
          return 1;
        }
        if (c.period < want) beamsim_past_cmd(R, H, &c, want, E_last);
        else atomic_fetch_add(&R->stale, 1);
      }
      if (beamsim_stop) return -1;
      const int64_t left = deadline - sb_rt_now_ns();
      if (left <= 0) break;
      (void)beamsim_io_wait_cmd(R->io, left); /* -1 (signal): the loop re-checks beamsim_stop */
    }
  }
  return 0;
}

/* Commands that nobody waits for any more (the last period, open loop). The answer to the last
 * batch (for period `periods`, never run) is dropped uncounted. */
static void drain_cmds(run_t *R, hold_t *H, int64_t next, echo_t *E_last) {
  beamsim_cmd_t c;
  while (beamsim_io_pop_cmd(R->io, &c)) {
    if (!beamsim_screen(R, H, &c, next, E_last)) continue;
    if (c.period < next) beamsim_past_cmd(R, H, &c, next, E_last);
    else if (!(c.period == R->periods && next == R->periods)) atomic_fetch_add(&R->stale, 1);
  }
}

/* Lockstep: period k runs on what was latched for it: its command, when it came before the plant
 * gave up waiting (--cmd-timeout x (1 + --retries)), else the previous voltages (the watchdog's
 * 0 V after --watchdog misses in a row). Truth k is published after the latch of k + 1, when a
 * late command for k is known. */
int beamsim_run_lockstep(run_t *R) {
  const options_t *o = R->o;
  hold_t H = {.period = -1, .last_latched = -1};
  echo_t E[2];
  int cur = 0;
  bool gone = false;
  int64_t heard_gone = 0; /* H.heard when the plant stopped waiting */
  beamsim_cmd_t c;
  const double zero[PLANT_MAX_M] = {0};
  const int64_t start_attempts = (int64_t)ceil(o->start_timeout_s * 1e9 / START_REPEAT_NS);
  if (!o->open_loop && !R->per_sample) {
    /* start request until the command for period 0 arrives */
    beamsim_publish_start_request(R, 0);
    const int rc = await_cmd(R, &H, 0, START_REPEAT_NS, (int)start_attempts, republish_start, 0, NULL, &c);
    if (rc < 0) return SB_EXIT_OK;
    if (rc == 0) {
      fprintf(stderr,
              "beamsim: no controller answered the start request on %s within %g s (no command for period 0 on %s); "
              "is beamctl running on %s? (--open-loop runs without one)\n",
              o->sensor_ch, o->start_timeout_s, o->cmd_ch, o->url);
      return SB_EXIT_RUNTIME;
    }
    beamsim_latch(R, &H, &c, true, sb_rt_now_ns(), &E[cur]);
  } else {
    /* open loop: 0 V throughout; per-sample output has no start request: period 0 at 0 V, unflagged */
    beamsim_latch(R, &H, NULL, false, 0, &E[cur]);
  }
  for (int64_t k = 0; k < R->periods && !beamsim_stop; ++k) {
    echo_t *Ek = &E[cur], *En = &E[cur ^ 1];
    if (beamsim_sim_period(R, k, k > 0 ? En->u : zero, Ek->u)) return SB_EXIT_RUNTIME; /* En: still period k-1 */
    R->echo_published = Ek;
    beamsim_publish_sensors(R, k, Ek);
    atomic_store(&R->k_done, k + 1);
    if (k + 1 == R->periods || o->open_loop) {
      if (!o->open_loop) drain_cmds(R, &H, k + 1, Ek);
      beamsim_latch(R, &H, NULL, false, 0, En); /* the same hold, unflagged */
      beamsim_publish_truth(R, k, Ek);
      cur ^= 1;
      continue;
    }
    if (gone && H.heard != heard_gone) { /* a controller (again, or a new one): wait for it again */
      gone = false;
      if (!o->quiet)
        fprintf(stderr, "beamsim: commands again (source %016" PRIx64 ", period %" PRId64 "): waiting for them\n",
                H.owner, k + 1);
    }
    int rc;
    if (R->per_sample && k == 0) /* the first answer plays the start handshake */
      rc = await_cmd(R, &H, 1, START_REPEAT_NS, (int)start_attempts, republish_sensors, k, Ek, &c);
    else if (gone)
      rc = await_cmd(R, &H, k + 1, 0, 1, republish_sensors, k, Ek, &c); /* poll only */
    else
      rc = await_cmd(R, &H, k + 1, (int64_t)(o->cmd_timeout_s * 1e9), 1 + o->retries, republish_sensors, k, Ek, &c);
    if (rc < 0) {
      beamsim_publish_truth(R, k, Ek);
      break;
    }
    if (rc == 0 && R->per_sample && k == 0) {
      fprintf(stderr, "beamsim: no controller answered period 0's samples on %s within %g s; is beamctl running "
                      "with --input sample on %s?\n", o->sensor_ch, o->start_timeout_s, o->url);
      return SB_EXIT_RUNTIME;
    }
    beamsim_latch(R, &H, rc == 1 ? &c : NULL, true, sb_rt_now_ns(), En);
    beamsim_publish_truth(R, k, Ek);
    if (rc == 1 && (c.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN)) {
      /* not waiting any more (a plant that waited for a controller that left would stall); the
         watchdog stays armed, and a controller heard from again (a new one, or the same one after
         a forged SHUTDOWN) is waited for again */
      gone = true;
      heard_gone = H.heard;
      if (!o->quiet)
        fprintf(stderr, "beamsim: the controller shut down (period %" PRId64 "): 0 V; finishing without waiting, a new "
                        "controller may take over\n", c.period);
    }
    if (rc == 0 && !gone && o->gone_after > 0 && H.misses >= o->gone_after) {
      gone = true;
      heard_gone = H.heard;
      if (!o->quiet)
        fprintf(stderr, "beamsim: no command for %" PRId64 " periods in a row: the controller is gone; finishing "
                        "without waiting (0 V after --watchdog %d misses)\n", H.misses, o->watchdog);
    }
    cur ^= 1;
  }
  return SB_EXIT_OK;
}

