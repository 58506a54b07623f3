/*
 * beamsim.h - beamsim's parts (one process; not a library): the options (beamsim_options.c), the
 * messages it publishes (beamsim_wire.c), the rules by which a command is latched
 * (beamsim_latch.c), the lockstep protocol (beamsim_lockstep.c), the realtime clock
 * (beamsim_realtime.c), and the run, the offline CSV mode and main (beamsim.c).
 */
#ifndef SMARTBEAM_BEAMSIM_H
#define SMARTBEAM_BEAMSIM_H

#include <errno.h>
#include <getopt.h>
#include <inttypes.h>
#include <math.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <pthread.h>
#include <sched.h>
#include <sys/prctl.h>

#include "plant_daq.h"
#include "plant_dist.h"
#include "beamsim_io.h"
#include "sb_rt.h"
#include "sb_cli.h"
#include "sb_exit.h"
#include "plant_model.h"
#include "plant_sim.h"
#include "sb_transport.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_plant_truth_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"
#include "smartbeam_version.h"


#define START_REPEAT_NS 100000000LL /* start request every 100 ms */
#define LOCKSTEP_PUBLISH_WAIT_NS 1000000000LL

/* set by the stop signals (beamsim.c); every wait and loop looks at it */
extern atomic_int beamsim_stop;
extern volatile sig_atomic_t beamsim_signal;

typedef struct options {
  const char *model_file, *expect, *url, *sensor_ch, *cmd_ch, *truth_ch, *csv;
  plant_sim_config_t sim;
  double duration_s;
  bool realtime, open_loop, per_sample, quiet, mlock;
  int rt_priority, io_priority; /* SCHED_FIFO of the loop and of the I/O thread (0 normal, -1 default) */
  double cmd_timeout_s, start_timeout_s;
  int retries, gone_after, watchdog;
  double pub_gap_us, cmd_delay_s, spin_us;
  bool slack_report;
  plant_dist_config_t dist;
  bool dist_duration_given;
  plant_daq_config_t daq;
  double limit_v;
  bool limit_given;
  uint64_t seed;
  long csv_every;
} options_t;

typedef struct run {
  const options_t *o;
  plant_model_t *md;
  plant_sim_t *sim;
  plant_dist_t dist;
  beamsim_io_t *io;
  int m, p, N, nx;
  double tau, delta, limit;
  int64_t tau_ns, delta_ns, periods;
  int ch_sensor, ch_truth;
  double *y;   /* N x p samples of the period, sample-major */
  unsigned char *enc;
  size_t enc_cap;
  int64_t wall_start;
  bool per_sample;
  /* counters (the progress tick reads them from the I/O thread) */
  atomic_bool finished; /* no more progress lines */
  _Atomic int64_t k_done, commands, no_command, stale, clamped, republished, late, overruns, adc_clipped;
  /* one controller per command channel: the owner's source id (0: none), the owners in turn (a
   * source that takes the channel back after a pause is not counted again), commands refused from
   * other sources (the first of them), and commands refused for their data's age */
  _Atomic uint64_t owner, foreign_source, foreign_owner;
  _Atomic int64_t owners, foreign, outdated;
  _Atomic uint64_t warned_foreign; /* the foreign source last reported (0: none) */
  _Atomic int64_t seen_owners;     /* owners already reported */
  int64_t publish_wait_ns;
  int cmd_delay_subs;           /* --cmd-delay in sub-intervals */
  const struct echo *echo_published; /* the echo of the batch a lockstep wait re-publishes */
  uint32_t *margin_hist;        /* --slack-report, realtime: each command's slack, its period's boundary
                                   minus its arrival, 1 us bins from -MARGIN_RANGE_US (ends: overflow) */
  int64_t margin_count, margin_min_ns, margin_expected; /* and the periods that expected a command */
} run_t;
#define MARGIN_RANGE_US 100000 /* +-100 ms */
#define MARGIN_BINS (2 * MARGIN_RANGE_US + 1)

/* What the actuators held over one period: the sensor messages' echo and the truth's fields. */
typedef struct echo {
  int64_t applied_period; /* the command held (-1: none: before the first, or the watchdog's 0 V) */
  int32_t applied_flags;  /* sensor_batch_t APPLIED_* */
  int32_t truth_flags;    /* plant_truth_t FLAG_* (LATE is added until the truth is published) */
  int32_t margin_ns;      /* latch time minus the arrival of the command latched (0: none latched) */
  double u[PLANT_MAX_M];  /* held, after the plant's clamp */
} echo_t;

/* The actuator state across periods. */
typedef struct hold {
  double u[PLANT_MAX_M];
  int64_t period;       /* the command held, -1 none */
  int64_t last_latched; /* the newest command period ever latched (-1 none): older ones are stale */
  int64_t misses;       /* periods in a row at whose latch no command was there */
  uint64_t owner;       /* the source whose commands are taken, 0: none yet, or released (its
                           SHUTDOWN was latched, or nothing came from it for more than --watchdog
                           periods and OWNER_SILENCE_NS): the next one claims it */
  uint64_t last_owner;  /* the previous owner (0: none yet) */
  bool owner_heard;     /* a command from the owner came since the last latch (in time or not) */
  int64_t owner_quiet;  /* latches in a row without one */
  int64_t owner_heard_ns; /* the arrival of its last command */
  int64_t heard;        /* commands that passed beamsim_screen(), SHUTDOWNs left out: a controller is there */
  bool clamped;
} hold_t;

/* The owner fell silent: nothing from it for more than --watchdog latches and at least this long
 * (a loaded host stalls a live controller for milliseconds, a restart takes longer) */
#define OWNER_SILENCE_NS 250000000LL

/* A command's data are at most CMD_MAX_LEAD periods before the period it names (beamctl: 1, the
 * period just before; 2: a controller that answers a period ahead) */
#define CMD_MAX_LEAD 2

/* beamsim_options.c: the command line (0 ok, SB_EXIT_USAGE on a malformed one: message printed), and
 * the values against each other and the model (0, or SB_EXIT_REFUSED) */
int beamsim_parse_options(int argc, char **argv, options_t *o);
int beamsim_check_values(const options_t *o);
/* beamsim_wire.c: what the plant publishes */
void beamsim_publish_start_request(run_t *R, int64_t t0_ns);
void beamsim_publish_sample(run_t *R, int64_t k, int j, const echo_t *E);
void beamsim_publish_sensors(run_t *R, int64_t k, const echo_t *E);
void beamsim_publish_truth(run_t *R, int64_t k, const echo_t *E);
/* beamsim_latch.c: the command channel's owner and which command is latched */
void beamsim_claim_owner(run_t *R, hold_t *H, uint64_t source, int64_t arrival_ns);
bool beamsim_screen(run_t *R, hold_t *H, const beamsim_cmd_t *c, int64_t next, echo_t *E_last);
void beamsim_latch(run_t *R, hold_t *H, const beamsim_cmd_t *c, bool expect, int64_t latch_ns, echo_t *E);
void beamsim_past_cmd(run_t *R, const hold_t *H, const beamsim_cmd_t *c, int64_t next, echo_t *E_last);
/* the two clocks' loops (EXIT_* codes) */
int beamsim_run_lockstep(run_t *R);
int beamsim_run_realtime(run_t *R);
/* beamsim.c: --slack-report's bins; one period simulated and sampled (u_prev over the first
 * --cmd-delay sub-intervals, then u) */
void beamsim_note_slack(run_t *R, int64_t slack_ns);
int beamsim_sim_period(run_t *R, int64_t k, const double *u_prev, const double *u);

#endif
