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
#include "beamsim_latch.h"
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
  int latch_periods;  /* the timing contract, 0 or 1, when latch_given (else the model's gain table's) */
  bool latch_given;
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
  double *tip_w, *tip_v; /* the tip at the period's N sample instants (the truth's fine grid) */
  unsigned char *enc;
  size_t enc_cap;
  int64_t wall_start;
  bool per_sample;
  int latch_periods; /* the timing contract the plant latches by (--latch-periods, or the model's table) */
  /* the command channel (beamsim_latch.h): its counters are read by the progress tick */
  beamsim_latch_t L;
  /* counters (the progress tick reads them from the I/O thread) */
  atomic_bool finished; /* no more progress lines */
  _Atomic int64_t k_done, republished, overruns, adc_clipped;
  _Atomic uint64_t warned_foreign; /* the foreign source last reported (0: none) */
  _Atomic int64_t seen_owners;     /* owners already reported */
  _Atomic int warned_contract;     /* the contract warning was printed */
  int64_t publish_wait_ns;
  int cmd_delay_subs;           /* --cmd-delay in sub-intervals */
  /* lockstep: the batches a wait re-publishes (the one the awaited command answers, and with
     latch_periods 1 the one after it): their samples and echoes */
  double *y_prev;               /* the samples of the period before the current one */
  struct beamsim_echo echo_prev, echo_cur;
  uint32_t *margin_hist;        /* --slack-report, realtime: each command's slack, its period's boundary
                                   minus its arrival, 1 us bins from -MARGIN_RANGE_US (ends: overflow) */
  int64_t margin_count, margin_min_ns, margin_expected; /* and the periods that expected a command */
} run_t;
#define MARGIN_RANGE_US 100000 /* +-100 ms */
#define MARGIN_BINS (2 * MARGIN_RANGE_US + 1)

typedef beamsim_echo_t echo_t;

/* The owner fell silent: nothing from it for more than --watchdog latches and at least this long
 * (a loaded host stalls a live controller for milliseconds, a restart takes longer) */
#define OWNER_SILENCE_NS 250000000LL

/* beamsim_options.c: the command line (0 ok, SB_EXIT_USAGE on a malformed one: message printed), and
 * the values against each other and the model (0, or SB_EXIT_REFUSED) */
int beamsim_parse_options(int argc, char **argv, options_t *o);
int beamsim_check_values(const options_t *o);
/* beamsim_wire.c: what the plant publishes */
void beamsim_publish_start_request(run_t *R, int64_t t0_ns);
void beamsim_publish_sample(run_t *R, int64_t k, int j, const echo_t *E);
void beamsim_publish_sensors(run_t *R, int64_t k, const echo_t *E);
void beamsim_publish_truth(run_t *R, int64_t k, const echo_t *E);
/* beamsim.c: the command channel's state machine (beamsim_latch.h) for this run */
void beamsim_latch_setup(run_t *R, bool early_shutdown);
/* the two clocks' loops (EXIT_* codes) */
int beamsim_run_lockstep(run_t *R);
int beamsim_run_realtime(run_t *R);
/* beamsim.c: --slack-report's bins; one period simulated and sampled (u_prev over the first
 * --cmd-delay sub-intervals, then u) */
void beamsim_note_slack(run_t *R, int64_t slack_ns);
int beamsim_sim_period(run_t *R, int64_t k, const double *u_prev, const double *u);

#endif
