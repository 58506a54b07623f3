/*
 * cloop.h - the closed loop in one process: the MROF-DSMC law (controller/law) and the simulated
 * beam (plant/sim) stepped together, as beamctl and beamsim step them in lockstep, with no bus.
 *
 * What a run does, period k = 0 .. periods-1, sub-interval j = 0 .. N-1 (t = (k N + j) Delta):
 * the tip (displacement and velocity) at the sample instant, then plant_sim_step with the voltages
 * held over that sub-interval and the disturbance of plant_dist.h, the sensor samples through the
 * DAQ effects of plant_daq.h. The voltages come from the run's law:
 *
 *   CLOOP_MROF      the gain table's law, its timing contract L included (docs/design/timing.md):
 *                   the start answered with u(0) (mrof_law_start) and, with L = 1, u(1)
 *                   (mrof_law_start_next); the N samples of period k and the echo of what was held
 *                   over it give the command for period k + 1 + L (mrof_law_step_ahead, with the
 *                   command sent for period k + 1 as u_ahead); the plant holds each command over
 *                   the period it names, clamped to its own limit (plant_clamp_volts). This is what
 *                   beamctl's supervisor (controller/service/ctl_supervisor.c) and beamsim's
 *                   lockstep loop do when every command arrives in time, so the commands are the
 *                   same, bit for bit, as those of the two processes on the same table and options
 *                   (tests/cloop: cloop.lockstep). Rejected periods (the law's scrubbing) give its
 *                   safe output, as there.
 *   CLOOP_OPEN      0 V throughout.
 *   CLOOP_BANGBANG  the full-state reference: before each sub-interval, the modal rates a'_i of the
 *                   lowest bb_modes retained modes from the plant's true state (plant_sim_modal: the
 *                   full plant's state projected on the mass-normalised modes), and actuator q at
 *                   u_q = -U sign(s_q), s_q = sum_i Bq[i][q] a'_i (0 V when s_q = 0): each actuator
 *                   at full voltage against the rate it excites on those modes, which makes the
 *                   power it delivers into their energy as negative as a limit of +-U allows.
 *                   Updated every Delta (the sample rate); U = bb_volts.
 *
 * No I/O, no printing; it allocates the result's arrays and the law's state (freed by
 * cloop_result_free). Units: SI (m, m/s, V, s).
 */
#ifndef SMARTBEAM_CLOOP_H
#define SMARTBEAM_CLOOP_H

#include <stddef.h>
#include <stdint.h>

#include "mrof_gains.h"
#include "plant_daq.h"
#include "plant_dist.h"
#include "plant_model.h"
#include "plant_sim.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum cloop_law { CLOOP_OPEN = 0, CLOOP_MROF = 1, CLOOP_BANGBANG = 2 } cloop_law_t;

typedef struct cloop_config {
  plant_sim_config_t sim;    /* what the plant integrates (default: full model, exact ZOH) */
  plant_dist_config_t dist;  /* the tip force (default: the paper's 10 N pulse for 60 ms) */
  plant_daq_config_t daq;    /* sensor noise and ADC (default: none), seeded as beamsim's --seed */
  double plant_limit_v;      /* the plant's clamp [V]; NAN (default): the model's gain-table limit, as
                                beamsim without --limit; INFINITY: none */
  double law_limit_v;        /* lowers the table's limit for the law, as beamctl --limit (INFINITY,
                                default: the table's) */
  cloop_law_t law;           /* default CLOOP_MROF */
  int bb_modes;              /* CLOOP_BANGBANG: the lowest this many retained modes, 1..r (default 1) */
  double bb_volts;           /* CLOOP_BANGBANG: U [V], > 0 and finite; NAN (default): the plant's limit */
  int64_t periods;           /* periods simulated, >= 1 */
} cloop_config_t;

typedef struct cloop_result {
  cloop_law_t law;
  int64_t periods;
  int N, m, p, latch;
  double tau_s, delta_s;
  double plant_limit_v, law_limit_v, bb_volts;
  int64_t samples;   /* periods * N: the fine grid, t = i Delta */
  double *tip_w;     /* samples: tip displacement at t = i Delta, before sub-interval i [m] */
  double *tip_v;     /* samples: tip velocity there [m/s] */
  double *force;     /* samples: the tip force held over sub-interval i [N] */
  double *y;         /* samples x p: the sensor samples (after the DAQ effects) [V] */
  double *u;         /* samples x m: the voltages held over sub-interval i (after the clamp) [V] */
  /* CLOOP_MROF: the commands in the order the controller produced them, ncmd = periods + 1 + L:
     the start's (u(0) for period 0, L = 1: u(1) for period 1), then one per period's samples */
  int64_t ncmd;
  int64_t *cmd_period;   /* ncmd: the period each command is for */
  int64_t *cmd_answers;  /* ncmd: the period of the samples it answers (-1: the start) */
  double *cmd;           /* ncmd x m: the voltages sent [V] (the law's output, clamped to its limit) */
  double *cmd_demand;    /* ncmd x m: what the law asked before clamping [V] */
  unsigned *cmd_flags;   /* ncmd: mrof_status_t flags (MROF_ST_*) */
  int64_t saturated;     /* commands with a component clamped by the law */
  int64_t rejected;      /* commands the law rejected (its safe output was sent) */
  int64_t plant_clamped; /* periods (MROF) or sub-intervals (bang-bang) the plant's clamp changed */
  double peak_demand_v;  /* max |demand| over the commands [V] */
  int64_t switches;      /* CLOOP_BANGBANG: sign changes of any actuator between sub-intervals */
} cloop_result_t;

/* Full model, exact ZOH, the paper's pulse, no DAQ effects, the model's limit, CLOOP_MROF, one mode,
 * 338 periods (1 s of the default table, rounded up: cloop_periods_for). */
void cloop_config_default(cloop_config_t *cfg);

/* Periods covering duration_s of a period tau_s, rounded up as beamsim rounds --duration. */
int64_t cloop_periods_for(double duration_s, double tau_s);

/*
 * One run of the loop on the model md (borrowed) and, for CLOOP_MROF, the gain table g (borrowed;
 * NULL for the other laws; its dimensions, tau, N and model hash must be the model's). *res is
 * filled (arrays allocated: free with cloop_result_free, also after a failure). Returns 0, or -1
 * with the reason in err: a bad configuration, a table that does not fit the model, the law's or
 * the simulator's set-up, or the simulator's failure (the time is named).
 */
int cloop_run(const plant_model_t *md, const mrof_gains_t *g, const cloop_config_t *cfg, cloop_result_t *res,
              char *err, size_t errlen);

/* Frees the arrays of a result (NULL arrays are fine) and zeroes it. */
void cloop_result_free(cloop_result_t *res);

const char *cloop_law_name(cloop_law_t law);

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_CLOOP_H */
