/* beamsim_latch.c - which command the actuators latch: the channel's owner, screening, latching, commands for periods gone (beamsim.h). */
#define _GNU_SOURCE
#include "beamsim.h"

static void release_owner(run_t *R, hold_t *H) {
  H->owner = 0;
  atomic_store(&R->owner, 0);
}
void beamsim_claim_owner(run_t *R, hold_t *H, uint64_t source, int64_t arrival_ns) {
  H->owner = source;
  H->owner_heard = true;
  H->owner_heard_ns = arrival_ns;
  atomic_store(&R->owner, source);
  if (source != H->last_owner) atomic_fetch_add(&R->owners, 1); /* not the same one back after a pause */
  H->last_owner = source;
}

/* Every command the loop takes off the queue passes here first, with `next` the period whose
 * command the loop collects (every period before it has been published). Refused: a command from
 * a source other than the channel's owner (counted foreign, FLAG_FOREIGN on E_last, the period
 * whose truth is still to be published, when given); one whose data are older than CMD_MAX_LEAD
 * periods before the period it names, or not yet published (answers >= next), counted outdated
 * (answers -1: no data, u(0) or a safe output). The first command that passes claims an unowned
 * channel; the owner's SHUTDOWN for a period already past releases it. */
bool beamsim_screen(run_t *R, hold_t *H, const beamsim_cmd_t *c, int64_t next, echo_t *E_last) {
  if (H->owner && c->source == H->owner) { /* alive, whatever its data */
    H->owner_heard = true;
    H->owner_heard_ns = c->arrival_ns;
  }
  if (H->owner && c->source != H->owner) {
    if (atomic_fetch_add(&R->foreign, 1) == 0 || atomic_load(&R->foreign_source) != c->source) {
      atomic_store(&R->foreign_owner, H->owner);
      atomic_store(&R->foreign_source, c->source);
    }
    if (E_last) E_last->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_FOREIGN;
    return false;
  }
  if (c->answers != -1 &&
      !(c->answers < c->period && c->period - c->answers <= CMD_MAX_LEAD && c->answers < next)) {
    atomic_fetch_add(&R->outdated, 1);
    return false;
  }
  if ((c->flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN) && c->period < next) {
    /* the owner leaving, too late for its period (the caller counts it): the channel is free at
       once, the watchdog brings 0 V */
    if (H->owner == c->source) release_owner(R, H);
    return true;
  }
  if (!H->owner) beamsim_claim_owner(R, H, c->source, c->arrival_ns);
  if (!(c->flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN)) H->heard++;
  return true;
}

/* The latch of period k, on the plant's period clock: c is the command for period k that was there
 * at latch_ns (NULL: none); `expect` false when none was due (open loop, period 0 of the
 * per-sample output). The owner is released when nothing came from it for more than --watchdog
 * latches and OWNER_SILENCE_NS. A SHUTDOWN is latched as 0 V, whatever volts it carries, and
 * releases the channel; the watchdog stays armed (the periods after it expect a command: a new
 * controller may take over). Updates the hold and fills E for period k. */
void beamsim_latch(run_t *R, hold_t *H, const beamsim_cmd_t *c, bool expect, int64_t latch_ns, echo_t *E) {
  E->applied_flags = E->truth_flags = E->margin_ns = 0;
  if (expect) R->margin_expected++;
  if (c || expect) { /* an owner that sent nothing for more than --watchdog periods fell silent (late
                        commands are not silence: a loaded host must not hand the channel over) */
    H->owner_quiet = H->owner_heard ? 0 : H->owner_quiet + 1;
    H->owner_heard = false;
    if (H->owner && H->owner_quiet > R->o->watchdog && latch_ns - H->owner_heard_ns >= OWNER_SILENCE_NS)
      release_owner(R, H);
  }
  if (c) {
    static const double zero[PLANT_MAX_M] = {0};
    const bool shutdown = (c->flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN) != 0;
    H->clamped = plant_clamp_volts(shutdown ? zero : c->volts, H->u, R->m, R->limit) > 0;
    H->period = c->period;
    if (c->period > H->last_latched) H->last_latched = c->period;
    H->misses = 0;
    const int64_t margin = latch_ns - c->arrival_ns;
    E->margin_ns = margin > INT32_MAX ? INT32_MAX : margin < INT32_MIN ? INT32_MIN : (int32_t)margin;
    atomic_fetch_add(&R->commands, 1);
    if (shutdown) release_owner(R, H);
  } else if (expect) {
    H->misses++;
    atomic_fetch_add(&R->no_command, 1);
    E->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND;
    if (H->misses > R->o->watchdog) { /* the controller fell silent: the safe 0 V */
      for (int i = 0; i < R->m; ++i) H->u[i] = 0;
      H->period = -1;
      H->clamped = false;
      E->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_WATCHDOG;
      E->applied_flags |= SMARTBEAM_SENSOR_BATCH_T_APPLIED_WATCHDOG;
    } else {
      E->applied_flags |= SMARTBEAM_SENSOR_BATCH_T_APPLIED_HELD;
    }
  }
  if (H->clamped) {
    E->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_CLAMPED;
    E->applied_flags |= SMARTBEAM_SENSOR_BATCH_T_APPLIED_CLAMPED;
    atomic_fetch_add(&R->clamped, 1);
  }
  E->applied_period = H->period;
  for (int i = 0; i < R->m; ++i) E->u[i] = H->u[i];
}

/* A command for a period whose latch has passed (c->period < next), never latched and newer than
 * the last one that was: late when it is for the period just past (counted; FLAG_LATE on that
 * period's truth when it is still to be published, E_last = the echo of period next - 1),
 * outdated when older (a controller that answers a backlog: its data are periods old); else
 * stale. */
void beamsim_past_cmd(run_t *R, const hold_t *H, const beamsim_cmd_t *c, int64_t next, echo_t *E_last) {
  if (c->period > H->last_latched && c->period == next - 1) {
    atomic_fetch_add(&R->late, 1);
    if (E_last) E_last->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_LATE;
  } else if (c->period > H->last_latched) {
    atomic_fetch_add(&R->outdated, 1);
  } else {
    atomic_fetch_add(&R->stale, 1);
  }
}
