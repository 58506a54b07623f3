/* beamsim_latch.c - the command channel's owner and which command is latched (beamsim_latch.h). */
#include "beamsim_latch.h"

#include <string.h>

#include "plant_daq.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_plant_truth_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"

#define SHUTDOWN_FLAG SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN

/* single writer: a relaxed read-add-store is enough, and the progress line reads a whole value */
static void bump(_Atomic int64_t *c) { atomic_store_explicit(c, atomic_load_explicit(c, memory_order_relaxed) + 1, memory_order_relaxed); }

void beamsim_latch_init(beamsim_latch_t *L, const beamsim_latch_cfg_t *cfg) {
  memset(L, 0, sizeof *L);
  L->cfg = *cfg;
  L->period = -1;
  L->last_latched = -1;
}

static void release_owner(beamsim_latch_t *L) {
  L->owner = 0;
  atomic_store(&L->n.owner, 0);
}

static void claim_owner(beamsim_latch_t *L, uint64_t source, int64_t arrival_ns) {
  L->owner = source;
  L->owner_heard = true;
  L->owner_heard_ns = arrival_ns;
  atomic_store(&L->n.owner, source);
  if (source != L->last_owner) bump(&L->n.owners); /* not the same one back after a pause */
  L->last_owner = source;
}

/* The lead of a command made for contract L: it answers the data of period - 1 - L. */
static bool lead_ok(int64_t lead, int L) { return lead == 1 + (int64_t)L; }

beamsim_latch_verdict_t beamsim_latch_offer(beamsim_latch_t *L, const beamsim_cmd_t *c, int64_t next, int64_t latch_ns,
                                            int32_t *truth_flags) {
  if (L->owner && c->source == L->owner) { /* alive, whatever its data */
    L->owner_heard = true;
    L->owner_heard_ns = c->arrival_ns;
  }
  if (L->owner && c->source != L->owner) {
    if (atomic_fetch_add(&L->n.foreign, 1) == 0 || atomic_load(&L->n.foreign_source) != c->source) {
      atomic_store(&L->n.foreign_owner, L->owner);
      atomic_store(&L->n.foreign_source, c->source);
    }
    if (truth_flags) *truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_FOREIGN;
    return BEAMSIM_CMD_FOREIGN;
  }
  if (c->answers != -1) {
    const int64_t lead = c->period - c->answers;
    if (!lead_ok(lead, L->cfg.latch_periods) && c->answers < next && lead >= 1 && lead <= 2) {
      /* a controller made for the other contract: its commands would hold a period early or late */
      bump(&L->n.contract);
      atomic_store(&L->n.contract_lead, (int)lead);
      return BEAMSIM_CMD_CONTRACT;
    }
    if (!(lead_ok(lead, L->cfg.latch_periods) && c->answers < next)) {
      bump(&L->n.outdated); /* data not yet published (forged), or a controller answering a backlog */
      return BEAMSIM_CMD_AGED;
    }
  }
  const bool shutdown = (c->flags & SHUTDOWN_FLAG) != 0;
  if (shutdown && c->period < next && L->owner == c->source) release_owner(L); /* leaving, too late for
                                                                                 its period: free at once */
  else if (!L->owner && !(shutdown && c->period < next)) claim_owner(L, c->source, c->arrival_ns);
  if (!shutdown) L->heard++;
  if (c->period < next) { /* its latch has passed */
    if (c->period > L->last_latched && c->period == next - 1) {
      bump(&L->n.late);
      if (truth_flags) *truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_LATE;
      return BEAMSIM_CMD_LATE;
    }
    if (c->period > L->last_latched) {
      bump(&L->n.outdated); /* a controller that answers a backlog: its data are periods old */
      return BEAMSIM_CMD_OUTDATED;
    }
    bump(&L->n.stale);
    return BEAMSIM_CMD_STALE;
  }
  if (c->period >= next + BEAMSIM_LATCH_SLOTS) { /* a controller still counting a run that died */
    bump(&L->n.stale);
    return BEAMSIM_CMD_STALE;
  }
  if (c->period == next && c->arrival_ns > latch_ns) {
    bump(&L->n.late);
    L->late_next = true;
    return BEAMSIM_CMD_LATE;
  }
  const int s = (int)(c->period % BEAMSIM_LATCH_SLOTS);
  if (L->used[s]) bump(&L->n.stale); /* superseded: the newest for a period wins */
  L->used[s] = true;
  L->pend[s] = *c;
  return BEAMSIM_CMD_KEPT;
}

/* The slot holding a SHUTDOWN of the owner for a period after k (cfg.early_shutdown), or -1. */
static int later_shutdown(const beamsim_latch_t *L, int64_t k) {
  for (int s = 0; s < BEAMSIM_LATCH_SLOTS; ++s)
    if (L->used[s] && L->pend[s].period > k && (L->pend[s].flags & SHUTDOWN_FLAG) &&
        (!L->owner || L->pend[s].source == L->owner))
      return s;
  return -1;
}

bool beamsim_latch_ready(const beamsim_latch_t *L, int64_t k) {
  const int s = (int)(k % BEAMSIM_LATCH_SLOTS);
  if (L->used[s] && L->pend[s].period == k) return true;
  return L->cfg.early_shutdown && later_shutdown(L, k) >= 0;
}

void beamsim_latch_at(beamsim_latch_t *L, int64_t k, int64_t latch_ns, bool expect, beamsim_echo_t *E) {
  E->applied_flags = E->truth_flags = E->margin_ns = 0;
  int s = (int)(k % BEAMSIM_LATCH_SLOTS);
  bool have = L->used[s] && L->pend[s].period == k;
  if (!have && L->cfg.early_shutdown && (s = later_shutdown(L, k)) >= 0) have = true; /* the controller is leaving */
  const beamsim_cmd_t *c = have ? &L->pend[s] : NULL;
  /* kept from an owner that has since been released (its SHUTDOWN, the watchdog): its own commands
     claim the channel again, another's (the channel was taken meanwhile) are stale */
  if (c && L->owner && c->source != L->owner) {
    bump(&L->n.stale);
    c = NULL;
  }
  if (c && c->arrival_ns > latch_ns) { /* kept for a later period, but it came after this latch (the loop ran
                                           late): never applied */
    bump(&L->n.late);
    L->late_next = true;
    c = NULL;
  }
  if (c && !L->owner) claim_owner(L, c->source, c->arrival_ns);
  if (have) L->used[s] = false;
  if (c || expect) { /* an owner that sent nothing for more than --watchdog periods fell silent (late
                        commands are not silence: a loaded host must not hand the channel over) */
    L->owner_quiet = L->owner_heard ? 0 : L->owner_quiet + 1;
    L->owner_heard = false;
    if (L->owner && L->owner_quiet > L->cfg.watchdog && latch_ns - L->owner_heard_ns >= L->cfg.owner_silence_ns)
      release_owner(L);
  }
  const int m = L->cfg.m;
  L->shutdown_latched = c && (c->flags & SHUTDOWN_FLAG);
  if (c) {
    static const double zero[PLANT_MAX_M] = {0};
    const bool shutdown = (c->flags & SHUTDOWN_FLAG) != 0;
    L->clamped = plant_clamp_volts(shutdown ? zero : c->volts, L->u, m, L->cfg.limit_v) > 0;
    L->period = c->period;
    if (c->period > L->last_latched) L->last_latched = c->period;
    L->misses = 0;
    const int64_t margin = latch_ns - c->arrival_ns;
    E->margin_ns = margin > INT32_MAX ? INT32_MAX : margin < INT32_MIN ? INT32_MIN : (int32_t)margin;
    bump(&L->n.commands);
    if (shutdown) release_owner(L);
  } else if (expect) {
    L->misses++;
    bump(&L->n.no_command);
    E->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND;
    if (L->misses > L->cfg.watchdog) { /* the controller fell silent: the safe 0 V */
      for (int i = 0; i < m; ++i) L->u[i] = 0;
      L->period = -1;
      L->clamped = false;
      E->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_WATCHDOG;
      E->applied_flags |= SMARTBEAM_SENSOR_BATCH_T_APPLIED_WATCHDOG;
    } else {
      E->applied_flags |= SMARTBEAM_SENSOR_BATCH_T_APPLIED_HELD;
    }
  }
  if (L->late_next) {
    E->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_LATE;
    L->late_next = false;
  }
  if (L->clamped) {
    E->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_CLAMPED;
    E->applied_flags |= SMARTBEAM_SENSOR_BATCH_T_APPLIED_CLAMPED;
    bump(&L->n.clamped);
  }
  E->applied_period = L->period;
  for (int i = 0; i < m; ++i) E->u[i] = L->u[i];
}
