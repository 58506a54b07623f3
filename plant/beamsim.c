/*
 * beamsim - plays the smart beam for the controller on the LCM bus (the paper's MATLAB
 * simulation, as a process). Loads model.json from beamgen, simulates the reduced modal model or
 * the full FE model with CVODE or the exact zero-order hold, applies the held actuator voltages
 * and the tip-force disturbance, samples the sensors every Delta = tau / N and publishes them,
 * with a truth message per period. Offline (--csv) it runs open loop without the bus and writes
 * a CSV file. Protocol, options and choices: README.md in this folder; `beamsim --help`.
 *
 * Exit status: 0 done (duration reached, or SIGINT / SIGTERM / SIGHUP: clean stop), 1 bad model
 * file or option values, 2 bad command line, 3 run-time failure (LCM, integrator, no controller
 * answered the start request, output file; the shm:// segment lost mid-run: truncated, removed,
 * replaced or overwritten, the run stopped with the actuators at 0 V), 128 + n stopped (cleanly)
 * by another catchable signal n (SIGUSR1, SIGALRM, ...: rt_util.h). SIGPIPE is ignored.
 */
#define _GNU_SOURCE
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
#include "plant_io.h"
#include "rt_util.h"
#include "sb_cli.h"
#include "plant_model.h"
#include "plant_sim.h"
#include "sb_transport.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_plant_truth_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"
#include "smartbeam_version.h"

enum { EXIT_DONE = 0, EXIT_VALUE = 1, EXIT_USAGE = 2, EXIT_RUNTIME = 3 };
#define START_REPEAT_NS 100000000LL /* start request every 100 ms */
#define LOCKSTEP_PUBLISH_WAIT_NS 1000000000LL

static volatile int g_stop = 0;
static volatile sig_atomic_t g_signal = 0; /* the first signal that stopped the run */
static void on_signal(int sig) {
  if (!g_signal) g_signal = sig;
  g_stop = 1;
}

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

static void usage(FILE *f) {
  fprintf(f,
          "Usage: beamsim --model-file MODEL.json [options]\n"
          "Simulates the smart sandwich beam of a beamgen model.json and plays it on the LCM bus (or\n"
          "offline with --csv). The sensors are sampled every Delta = tau/N, before each sub-interval.\n\n"
          "Model and integrator:\n"
          "  -f, --model-file FILE     model.json written by beamgen; required\n"
          "      --expect-model HEX    refuse a model whose model_sha256 differs\n"
          "      --model reduced|full  retained modes (A, B, C, E) or the full FE model (M, K, g, b, f)\n"
          "                            that shows spillover into the modes the controller ignores\n"
          "                            (default reduced)\n"
          "      --integrator cvode|zoh  CVODE (BDF, dense, exact Jacobian, re-initialised at every input\n"
          "                            change) or the exact zero-order hold of model.json (default cvode)\n"
          "      --rtol R, --atol A    CVODE tolerances (default %g, %g; state in m, rad, m/s, rad/s)\n"
          "      --hmax-div K          CVODE steps at most Delta/K (default %d)\n"
          "      --duration S          simulated time [s], rounded up to whole periods (default 1)\n\n"
          "Disturbance (tip force, held over each Delta; edges rounded to the Delta grid):\n"
          "      --disturbance pulse|step|impulse|sine|noise|none   (default pulse: the paper's 10 N, 60 ms)\n"
          "      --dist-amplitude N    force [N]; noise: RMS (default %g)\n"
          "      --dist-start S        start time [s] (default 0)\n"
          "      --dist-duration S     length [s] or inf (default %g for pulse, inf otherwise;\n"
          "                            impulse: always one sub-interval, amplitude*Delta N s)\n"
          "      --dist-frequency HZ   sine frequency (default %g)\n"
          "      --dist-bandwidth HZ   noise bandwidth, at most 1/(2 Delta) (default %g)\n"
          "      --seed N              random seed of noise and sensor noise (default 1)\n\n"
          "Data acquisition:\n"
          "      --sensor-noise V      Gaussian sensor noise, standard deviation [V] (default 0)\n"
          "      --adc-bits B          ADC quantisation, 0 = off (default 0)\n"
          "      --adc-range V         ADC full scale +-V (default %g)\n"
          "      --limit V|inf         actuator limit enforced by the plant [V] (default: the gain\n"
          "                            table's controller.voltage_limit_v in model.json)\n\n"
          "Bus and clock:\n"
          "  -u, --url URL             transport: an LCM URL (udpm://, tcpq://, memq://, file://) or\n"
          "                            shm://NAME for same-host shared memory (default " SB_TP_DEFAULT_URL ")\n"
          "      --clock lockstep|realtime  lockstep: advance when the command for the next period has\n"
          "                            arrived; realtime: paced to the wall clock at tau (default lockstep)\n"
          "      --open-loop           no controller: 0 V, no waiting\n"
          "      --output batch|sample one sensor_batch_t per period (default) or one sensor_sample_t\n"
          "                            per sample\n"
          "      --sensor-channel CH   default BEAM_SENSORS (batch) or BEAM_SAMPLES (sample)\n"
          "      --cmd-channel CH      default BEAM_CMD\n"
          "      --truth-channel CH    default BEAM_TRUTH; \"\" for none\n"
          "      --cmd-timeout S       lockstep: wait this long for a command before re-publishing the\n"
          "                            period's samples [s] (default 0.25)\n"
          "      --retries N           lockstep: re-publish up to N times, then hold the previous\n"
          "                            voltages for the period and flag NO_COMMAND (default 3)\n"
          "      --gone-after N        lockstep: after N periods in a row without a command, stop\n"
          "                            waiting (default 5; 0 = always wait)\n"
          "      --start-timeout S     give up when no controller answers the start request [s]\n"
          "                            (default 10)\n"
          "      --watchdog N          hold the previous voltages for up to N periods in a row without a\n"
          "                            command latched, then 0 V (default 2)\n"
          "      --cmd-delay S         the command of period k takes effect at k tau + S, not k tau (a DAQ\n"
          "                            that cannot latch); a multiple of Delta below tau (default 0)\n"
          "      --pub-gap US          lockstep: at least US microseconds between two published\n"
          "                            messages, so that receivers keep up with a free-running plant\n"
          "                            (default 50; 0 = none)\n"
          "      --spin-us US          lockstep over shm:// with --pub-gap 0 (the loop then receives the\n"
          "                            commands itself): poll the segment this long for the command\n"
          "                            before sleeping on the doorbell (default 20; 0 = never)\n"
          "      --slack-report        realtime: print at exit (stdout) the distribution of the commands'\n"
          "                            slack, the boundary of the period a command names minus its\n"
          "                            arrival (what is left of Delta after the last sample's\n"
          "                            publication; < 0: late), p50, p99 and p99.9 (the slack that\n"
          "                            50, 99 and 99.9 %% of the commands had at least), and the periods\n"
          "                            whose boundary passed with no command (misses)\n"
          "      --rt-priority P       SCHED_FIFO priority of the simulation loop (1..99; default normal)\n"
          "      --io-priority P       SCHED_FIFO priority of the I/O thread that receives the commands\n"
          "                            (0..99, 0 = normal; default P - 1 with --rt-priority, else normal)\n"
          "      --mlock               lock all memory (mlockall)\n\n"
          "Offline:\n"
          "      --csv FILE|-          run open loop without the bus and write CSV (t, tip_w, tip_v,\n"
          "                            force, y...) to FILE or stdout\n"
          "      --csv-every K         one row every K sub-intervals (default 1)\n\n"
          "  -q, --quiet               no start-up line, progress or final report on stderr\n"
          "  -h, --help                this text\n"
          "      --version             the version (smartbeam's, with the git commit)\n\n"
          "Exit status: 0 done (or stopped by SIGINT/SIGTERM/SIGHUP), 1 bad model file or option values,\n"
          "2 bad command line, 3 run-time failure (transport, integrator, no controller, output file; the\n"
          "shm segment lost mid-run), 128+N stopped cleanly by another signal N (SIGUSR1, SIGALRM, ...).\n"
          "SIGPIPE is ignored.\n",
          PLANT_DEFAULT_RTOL, PLANT_DEFAULT_ATOL, PLANT_DEFAULT_HMAX_DIV, PLANT_DIST_DEFAULT_AMPLITUDE_N,
          PLANT_DIST_DEFAULT_PULSE_S, PLANT_DIST_DEFAULT_FREQUENCY_HZ, PLANT_DIST_DEFAULT_BANDWIDTH_HZ,
          PLANT_ADC_DEFAULT_RANGE_V);
}


/* 0 ok, EXIT_USAGE on a malformed command line (message printed). */
static int parse_options(int argc, char **argv, options_t *o) {
  *o = (options_t){.url = SB_TP_DEFAULT_URL, .cmd_ch = "BEAM_CMD", .truth_ch = "BEAM_TRUTH", .duration_s = 1.0,
                   .cmd_timeout_s = 0.25, .start_timeout_s = 10, .retries = 3, .gone_after = 5, .watchdog = 2,
                   .pub_gap_us = 50, .spin_us = 20, .io_priority = -1,
                   .limit_v = INFINITY, .seed = 1, .csv_every = 1};
  plant_sim_config_default(&o->sim);
  plant_dist_config_default(&o->dist);
  o->daq = (plant_daq_config_t){.noise_v = 0, .adc_bits = 0, .adc_range_v = PLANT_ADC_DEFAULT_RANGE_V};
  enum { O_EXPECT = 256, O_MODEL, O_INTEG, O_RTOL, O_ATOL, O_HMAX, O_DUR, O_DIST, O_DAMP, O_DSTART, O_DDUR, O_DFREQ,
         O_DBW, O_SEED, O_NOISE, O_BITS, O_RANGE, O_LIMIT, O_CLOCK, O_OPEN, O_OUTPUT, O_SENS, O_CMD, O_TRUTH, O_CTO,
         O_RETRIES, O_GONE, O_STO, O_WDOG, O_GAP, O_CSV, O_CSVE, O_CDELAY, O_PRIO, O_IOPRIO, O_MLOCK, O_SPIN, O_SLACKREP, O_VERSION };
  static const struct option lo[] = {
      {"model-file", required_argument, 0, 'f'}, {"expect-model", required_argument, 0, O_EXPECT},
      {"model", required_argument, 0, O_MODEL}, {"integrator", required_argument, 0, O_INTEG},
      {"rtol", required_argument, 0, O_RTOL}, {"atol", required_argument, 0, O_ATOL},
      {"hmax-div", required_argument, 0, O_HMAX}, {"duration", required_argument, 0, O_DUR},
      {"disturbance", required_argument, 0, O_DIST}, {"dist-amplitude", required_argument, 0, O_DAMP},
      {"dist-start", required_argument, 0, O_DSTART}, {"dist-duration", required_argument, 0, O_DDUR},
      {"dist-frequency", required_argument, 0, O_DFREQ}, {"dist-bandwidth", required_argument, 0, O_DBW},
      {"seed", required_argument, 0, O_SEED}, {"sensor-noise", required_argument, 0, O_NOISE},
      {"adc-bits", required_argument, 0, O_BITS}, {"adc-range", required_argument, 0, O_RANGE},
      {"limit", required_argument, 0, O_LIMIT}, {"url", required_argument, 0, 'u'},
      {"clock", required_argument, 0, O_CLOCK}, {"open-loop", no_argument, 0, O_OPEN},
      {"output", required_argument, 0, O_OUTPUT}, {"sensor-channel", required_argument, 0, O_SENS},
      {"cmd-channel", required_argument, 0, O_CMD}, {"truth-channel", required_argument, 0, O_TRUTH},
      {"cmd-timeout", required_argument, 0, O_CTO}, {"retries", required_argument, 0, O_RETRIES},
      {"gone-after", required_argument, 0, O_GONE}, {"start-timeout", required_argument, 0, O_STO},
      {"watchdog", required_argument, 0, O_WDOG}, {"pub-gap", required_argument, 0, O_GAP},
      {"cmd-delay", required_argument, 0, O_CDELAY},
      {"rt-priority", required_argument, 0, O_PRIO}, {"io-priority", required_argument, 0, O_IOPRIO},
      {"mlock", no_argument, 0, O_MLOCK}, {"spin-us", required_argument, 0, O_SPIN},
      {"slack-report", no_argument, 0, O_SLACKREP},
      {"csv", required_argument, 0, O_CSV},
      {"csv-every", required_argument, 0, O_CSVE}, {"quiet", no_argument, 0, 'q'}, {"help", no_argument, 0, 'h'},
      {"version", no_argument, 0, O_VERSION}, {0, 0, 0, 0}};
  int c, idx = 0;
  double d;
  long l;
#define NUM(dst)                                                                                  \
  do {                                                                                            \
    if (sb_parse_double(optarg, &d)) {                                                               \
      fprintf(stderr, "beamsim: --%s %s: not a number\n", lo[idx].name, optarg);                  \
      return EXIT_USAGE;                                                                          \
    }                                                                                             \
    dst = d;                                                                                      \
  } while (0)
#define INT(dst)                                                                                  \
  do {                                                                                            \
    if (sb_parse_long(optarg, &l) || l < -1000000000L || l > 1000000000L) {                          \
      fprintf(stderr, "beamsim: --%s %s: not an integer\n", lo[idx].name, optarg);                \
      return EXIT_USAGE;                                                                          \
    }                                                                                             \
    dst = l;                                                                                      \
  } while (0)
#define WORD(a, va, b, vb, dst)                                                                   \
  do {                                                                                            \
    if (!strcmp(optarg, a)) dst = va;                                                             \
    else if (!strcmp(optarg, b)) dst = vb;                                                        \
    else {                                                                                        \
      fprintf(stderr, "beamsim: --%s %s: expected %s or %s\n", lo[idx].name, optarg, a, b);        \
      return EXIT_USAGE;                                                                          \
    }                                                                                             \
  } while (0)
  while ((c = getopt_long(argc, argv, "f:u:qh", lo, &idx)) != -1) {
    switch (c) {
      case 'f': o->model_file = optarg; break;
      case O_EXPECT: o->expect = optarg; break;
      case O_MODEL: WORD("reduced", PLANT_REDUCED, "full", PLANT_FULL, o->sim.kind); break;
      case O_INTEG: WORD("cvode", PLANT_CVODE, "zoh", PLANT_ZOH, o->sim.integrator); break;
      case O_RTOL: NUM(o->sim.rtol); break;
      case O_ATOL: NUM(o->sim.atol); break;
      case O_HMAX: INT(o->sim.hmax_div); break;
      case O_DUR: NUM(o->duration_s); break;
      case O_DIST: {
        const int k = plant_dist_kind_parse(optarg);
        if (k < 0) {
          fprintf(stderr, "beamsim: --disturbance %s: expected pulse, step, impulse, sine, noise or none\n", optarg);
          return EXIT_USAGE;
        }
        o->dist.kind = (plant_dist_kind_t)k;
        break;
      }
      case O_DAMP: NUM(o->dist.amplitude_n); break;
      case O_DSTART: NUM(o->dist.start_s); break;
      case O_DDUR: NUM(o->dist.duration_s); o->dist_duration_given = true; break;
      case O_DFREQ: NUM(o->dist.frequency_hz); break;
      case O_DBW: NUM(o->dist.bandwidth_hz); break;
      case O_SEED: {
        char *end;
        errno = 0;
        const unsigned long long s = strtoull(optarg, &end, 10);
        if (errno || end == optarg || *end || optarg[0] == '-') {
          fprintf(stderr, "beamsim: --seed %s: expected a non-negative integer\n", optarg);
          return EXIT_USAGE;
        }
        o->seed = s;
        break;
      }
      case O_NOISE: NUM(o->daq.noise_v); break;
      case O_BITS: INT(o->daq.adc_bits); break;
      case O_RANGE: NUM(o->daq.adc_range_v); break;
      case O_LIMIT: NUM(o->limit_v); o->limit_given = true; break;
      case 'u': o->url = optarg; break;
      case O_CLOCK: WORD("lockstep", false, "realtime", true, o->realtime); break;
      case O_OPEN: o->open_loop = true; break;
      case O_OUTPUT: WORD("batch", false, "sample", true, o->per_sample); break;
      case O_SENS: o->sensor_ch = optarg; break;
      case O_CMD: o->cmd_ch = optarg; break;
      case O_TRUTH: o->truth_ch = optarg; break;
      case O_CTO: NUM(o->cmd_timeout_s); break;
      case O_RETRIES: INT(o->retries); break;
      case O_GONE: INT(o->gone_after); break;
      case O_STO: NUM(o->start_timeout_s); break;
      case O_WDOG: INT(o->watchdog); break;
      case O_GAP: NUM(o->pub_gap_us); break;
      case O_PRIO: INT(o->rt_priority); break;
      case O_IOPRIO: INT(o->io_priority); break;
      case O_MLOCK: o->mlock = true; break;
      case O_SPIN: NUM(o->spin_us); break;
      case O_SLACKREP: o->slack_report = true; break;
      case O_CDELAY: NUM(o->cmd_delay_s); break;
      case O_CSV: o->csv = optarg; break;
      case O_CSVE: INT(o->csv_every); break;
      case 'q': o->quiet = true; break;
      case 'h': usage(stdout); exit(EXIT_DONE);
      case O_VERSION: printf("beamsim (smartbeam) %s\n%s\n", SMARTBEAM_VERSION, SMARTBEAM_VERSION_COMMIT_LINE); exit(EXIT_DONE);
      default: fprintf(stderr, "beamsim: see --help\n"); return EXIT_USAGE;
    }
  }
#undef NUM
#undef INT
#undef WORD
  if (optind < argc) {
    fprintf(stderr, "beamsim: unexpected argument \"%s\" (the model is given with --model-file)\n", argv[optind]);
    return EXIT_USAGE;
  }
  if (!o->model_file) {
    fprintf(stderr, "beamsim: --model-file MODEL.json is required (see --help)\n");
    return EXIT_USAGE;
  }
  if (!o->sensor_ch) o->sensor_ch = o->per_sample ? "BEAM_SAMPLES" : "BEAM_SENSORS";
  if (!o->dist_duration_given) o->dist.duration_s = o->dist.kind == PLANT_DIST_PULSE ? PLANT_DIST_DEFAULT_PULSE_S : INFINITY;
  o->dist.seed = o->daq.seed = o->seed;
  return 0;
}

/* Values that do not need the model. 0 ok, EXIT_VALUE with a message. */
static int check_values(const options_t *o) {
#define BAD(...)                                 \
  do {                                           \
    fprintf(stderr, "beamsim: " __VA_ARGS__);    \
    fputc('\n', stderr);                         \
    return EXIT_VALUE;                           \
  } while (0)
  if (!(o->duration_s > 0 && o->duration_s <= 1e6)) BAD("--duration %g: expected 0 < duration <= 1e6 s", o->duration_s);
  if (o->sim.integrator == PLANT_CVODE) {
    if (!(o->sim.rtol >= 1e-15 && o->sim.rtol < 1)) BAD("--rtol %g: expected 1e-15 <= rtol < 1", o->sim.rtol);
    if (!(o->sim.atol > 0 && isfinite(o->sim.atol))) BAD("--atol %g: expected a finite atol > 0", o->sim.atol);
  }
  if (o->sim.hmax_div < 1 || o->sim.hmax_div > 1000) BAD("--hmax-div %d: expected 1..1000", o->sim.hmax_div);
  if (!(o->limit_v > 0)) BAD("--limit %g: expected > 0 V, or inf for no limit", o->limit_v);
  if (!(o->cmd_timeout_s > 0 && o->cmd_timeout_s <= 3600)) BAD("--cmd-timeout %g: expected 0 < S <= 3600", o->cmd_timeout_s);
  if (!(o->start_timeout_s > 0 && o->start_timeout_s <= 86400))
    BAD("--start-timeout %g: expected 0 < S <= 86400", o->start_timeout_s);
  if (o->retries < 0 || o->retries > 1000) BAD("--retries %d: expected 0..1000", o->retries);
  if (o->gone_after < 0) BAD("--gone-after %d: expected >= 0 (0 = always wait)", o->gone_after);
  if (o->watchdog < 1) BAD("--watchdog %d: expected >= 1 periods", o->watchdog);
  if (!(o->pub_gap_us >= 0 && o->pub_gap_us <= 1e6)) BAD("--pub-gap %g: expected 0..1e6 us", o->pub_gap_us);
  if (!(o->spin_us >= 0 && o->spin_us <= 1e6)) BAD("--spin-us %g: expected 0..1e6 us", o->spin_us);
  if (o->rt_priority < 0 || o->rt_priority > 99) BAD("--rt-priority %d: expected 1..99", o->rt_priority);
  if (o->io_priority < -1 || o->io_priority > 99) BAD("--io-priority %d: expected 0..99", o->io_priority);
  if (!(o->cmd_delay_s >= 0 && o->cmd_delay_s < 1e3)) BAD("--cmd-delay %g: expected 0 <= S < tau", o->cmd_delay_s);
  if (o->csv_every < 1) BAD("--csv-every %ld: expected >= 1", o->csv_every);
  char err[256];
  if (plant_daq_check(&o->daq, err, sizeof err)) BAD("%s", err);
  const sb_tp_channel_opt_t ch[] = {
      {"--sensor-channel", o->sensor_ch, 0}, {"--cmd-channel", o->cmd_ch, 0}, {"--truth-channel", o->truth_ch, 1}};
  if (!sb_tp_check_channels(ch, 3, err, sizeof err)) BAD("%s", err);
  if (!sb_tp_valid_url(o->url, err, sizeof err)) BAD("--url: %s", err);
  if (!o->csv && !o->quiet) /* (--csv: no bus) */
    sb_tp_warn_udpm("beamsim", "--url", o->url, "sensor data leaves this host and commands are accepted from the network");
  if (o->csv && o->realtime) BAD("--csv runs offline as fast as it can: it cannot be combined with --clock realtime");
  return 0;
#undef BAD
}

/* ---- the run ---- */

typedef struct run {
  const options_t *o;
  plant_model_t *md;
  plant_sim_t *sim;
  plant_dist_t dist;
  plant_io_t *io;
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

/* --slack-report: the slack of a command, the boundary of the period it names minus its arrival
 * (negative: late), binned (floor to 1 us). */
static void note_slack(run_t *R, int64_t slack_ns) {
  if (!R->margin_hist) return;
  int64_t b = slack_ns / 1000;
  if (slack_ns < 0 && slack_ns % 1000) b--;
  b += MARGIN_RANGE_US;
  R->margin_hist[b < 0 ? 0 : b > MARGIN_BINS - 1 ? MARGIN_BINS - 1 : b]++;
  if (R->margin_count++ == 0 || slack_ns < R->margin_min_ns) R->margin_min_ns = slack_ns;
}

/* The command channel's ownership, reported from the I/O thread (the loop never prints): the
 * first command refused from a second source (once per source; counted in the final report), and
 * a new source taking over after the first owner shut down or fell silent. Warnings: even with -q. */
static void report_sources(run_t *R) {
  const uint64_t f = atomic_load(&R->foreign_source), own = atomic_load(&R->owner);
  if (f && atomic_exchange(&R->warned_foreign, f) != f)
    fprintf(stderr, "beamsim: warning: %s: commands from a second source %016" PRIx64 " while source %016" PRIx64
                    " owns the channel: refused (one controller per command channel; is another beamctl "
                    "publishing on it?)\n", R->o->cmd_ch, f, atomic_load(&R->foreign_owner));
  const int64_t n = atomic_load(&R->owners), seen = atomic_exchange(&R->seen_owners, n);
  if (n > seen && seen > 0 && own && !R->o->quiet)
    fprintf(stderr, "beamsim: source %016" PRIx64 " now owns %s (the previous one shut down or fell silent)\n",
            own, R->o->cmd_ch);
}

static void progress_tick(void *user) {
  run_t *R = user;
  if (atomic_load(&R->finished)) return;
  report_sources(R);
  if (R->o->quiet) return;
  const int64_t k = atomic_load(&R->k_done);
  const double wall = (rt_now_ns() - R->wall_start) * 1e-9, t = (double)k * R->tau;
  if (k == 0 && !R->o->open_loop && !R->o->csv && !R->o->realtime) {
    fprintf(stderr, "beamsim: waiting for the controller: start request on %s, answer expected on %s (%.0f s of %g s)\n",
            R->o->sensor_ch, R->o->cmd_ch, wall, R->o->start_timeout_s);
    return;
  }
  fprintf(stderr,
          "beamsim: t = %.3f s of %.3f s (%.0f%%), %.2f sim s per wall s; commands %" PRId64 ", no-command %" PRId64
          ", stale %" PRId64 ", clamped %" PRId64 "%s",
          t, (double)R->periods * R->tau, 100.0 * (double)k / (double)R->periods, wall > 0 ? t / wall : 0.0,
          atomic_load(&R->commands), atomic_load(&R->no_command), atomic_load(&R->stale), atomic_load(&R->clamped),
          R->o->realtime ? "" : "\n");
  if (R->o->realtime) /* periods whose simulation ended more than tau/2 late: the plant cannot keep up */
    fprintf(stderr, ", overruns %" PRId64 "\n", atomic_load(&R->overruns));
}

/* One sub-interval: sample (with DAQ effects) into row jj of the period, then advance. */
static int sub_step(run_t *R, int64_t jg, int jj, const double *u) {
  double *y = R->y + (size_t)jj * R->p;
  if (plant_sim_step(R->sim, u, plant_dist_force(&R->dist, jg), y)) return -1;
  const int clip = plant_daq_sample(&R->o->daq, jg, y, R->p);
  if (clip) atomic_fetch_add(&R->adc_clipped, clip);
  return 0;
}

static void publish(run_t *R, int ch, int len) {
  if (len > 0) plant_io_publish(R->io, ch, R->enc, (size_t)len, R->publish_wait_ns);
}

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
  int64_t heard;        /* commands that passed screen(), SHUTDOWNs left out: a controller is there */
  bool clamped;
} hold_t;

/* The owner fell silent: nothing from it for more than --watchdog latches and at least this long
 * (a loaded host stalls a live controller for milliseconds, a restart takes longer) */
#define OWNER_SILENCE_NS 250000000LL

/* A command's data are at most CMD_MAX_LEAD periods before the period it names (beamctl: 1, the
 * period just before; 2: a controller that answers a period ahead) */
#define CMD_MAX_LEAD 2

/* t0_ns: 0 in lockstep; in realtime the plant's period-0 time (a warm-up request: the controller
 * answers u(0) and starts its law afresh on the first data). */
static void publish_start_request(run_t *R, int64_t t0_ns) {
  smartbeam_sensor_batch_t b = {.schema = SMARTBEAM_SENSOR_BATCH_T_SCHEMA, .utime = rt_utime(), .period = -1,
                                .first_sample = 0, .t0_ns = t0_ns, .dt_ns = (int32_t)R->delta_ns, .nsamples = 0,
                                .nchannels = 0, .nvalues = 0, .volts = R->y, .applied_period = -1,
                                .applied_flags = 0, .nactuators = 0, .applied_volts = R->y};
  publish(R, R->ch_sensor, smartbeam_sensor_batch_t_encode(R->enc, 0, (int)R->enc_cap, &b));
}

/* Sample j of period k (per-sample output), with the echo of what was held over the period. */
static void publish_sample(run_t *R, int64_t k, int j, const echo_t *E) {
  smartbeam_sensor_sample_t s = {.schema = SMARTBEAM_SENSOR_SAMPLE_T_SCHEMA, .utime = rt_utime(),
                                 .sample = k * R->N + j, .t_ns = k * R->tau_ns + j * R->delta_ns,
                                 .nchannels = (int16_t)R->p, .volts = R->y + (size_t)j * R->p,
                                 .applied_period = E->applied_period, .applied_flags = E->applied_flags,
                                 .nactuators = (int16_t)R->m, .applied_volts = (double *)E->u};
  publish(R, R->ch_sensor, smartbeam_sensor_sample_t_encode(R->enc, 0, (int)R->enc_cap, &s));
}

/* The batch (or the N samples) of period k, with the echo of what was held over it. */
static void publish_sensors(run_t *R, int64_t k, const echo_t *E) {
  const int N = R->N, p = R->p;
  if (!R->per_sample) {
    const int64_t ut = rt_utime();
    smartbeam_sensor_batch_t b = {.schema = SMARTBEAM_SENSOR_BATCH_T_SCHEMA, .utime = ut, .period = k,
                                  .first_sample = k * N, .t0_ns = k * R->tau_ns, .dt_ns = (int32_t)R->delta_ns,
                                  .nsamples = (int16_t)N, .nchannels = (int16_t)p, .nvalues = N * p, .volts = R->y,
                                  .applied_period = E->applied_period, .applied_flags = E->applied_flags,
                                  .nactuators = (int16_t)R->m, .applied_volts = (double *)E->u};
    publish(R, R->ch_sensor, smartbeam_sensor_batch_t_encode(R->enc, 0, (int)R->enc_cap, &b));
    return;
  }
  for (int j = 0; j < N; ++j) publish_sample(R, k, j, E);
}

/* The truth of period k from the simulator's current state (at (k+1) tau). */
static void publish_truth(run_t *R, int64_t k, const echo_t *E) {
  if (R->ch_truth < 0) return;
  double w, v;
  plant_sim_tip(R->sim, &w, &v);
  smartbeam_plant_truth_t t = {.schema = SMARTBEAM_PLANT_TRUTH_T_SCHEMA, .utime = rt_utime(), .period = k,
                               .t = (double)(k + 1) * R->tau, .tip_w = w, .tip_v = v,
                               .force = plant_dist_mean(&R->dist, k * R->N, R->N), .flags = E->truth_flags,
                               .m = (int16_t)R->m, .applied_volts = (double *)E->u,
                               .applied_period = E->applied_period, .cmd_margin_ns = E->margin_ns,
                               .nstates = (int16_t)R->nx, .state = (double *)plant_sim_state(R->sim)};
  publish(R, R->ch_truth, smartbeam_plant_truth_t_encode(R->enc, 0, (int)R->enc_cap, &t));
}

static int sim_failed(run_t *R) {
  fprintf(stderr, "beamsim: simulation failed at t = %.6f s: %s\n", plant_sim_time(R->sim), plant_sim_error(R->sim));
  return EXIT_RUNTIME;
}

/* Simulates period k: over the first cmd_delay_subs sub-intervals the previous period's voltages
 * (--cmd-delay), then the ones latched for period k. */
static int sim_period(run_t *R, int64_t k, const double *u_prev, const double *u) {
  for (int jj = 0; jj < R->N; ++jj)
    if (sub_step(R, k * R->N + jj, jj, jj < R->cmd_delay_subs ? u_prev : u)) return sim_failed(R);
  return 0;
}

static void release_owner(run_t *R, hold_t *H) {
  H->owner = 0;
  atomic_store(&R->owner, 0);
}
static void claim_owner(run_t *R, hold_t *H, uint64_t source, int64_t arrival_ns) {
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
static bool screen(run_t *R, hold_t *H, const plant_cmd_t *c, int64_t next, echo_t *E_last) {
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
  if (!H->owner) claim_owner(R, H, c->source, c->arrival_ns);
  if (!(c->flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN)) H->heard++;
  return true;
}

/* The latch of period k, on the plant's period clock: c is the command for period k that was there
 * at latch_ns (NULL: none); `expect` false when none was due (open loop, period 0 of the
 * per-sample output). The owner is released when nothing came from it for more than --watchdog
 * latches and OWNER_SILENCE_NS. A SHUTDOWN is latched as 0 V, whatever volts it carries, and
 * releases the channel; the watchdog stays armed (the periods after it expect a command: a new
 * controller may take over). Updates the hold and fills E for period k. */
static void latch(run_t *R, hold_t *H, const plant_cmd_t *c, bool expect, int64_t latch_ns, echo_t *E) {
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
static void past_cmd(run_t *R, const hold_t *H, const plant_cmd_t *c, int64_t next, echo_t *E_last) {
  if (c->period > H->last_latched && c->period == next - 1) {
    atomic_fetch_add(&R->late, 1);
    if (E_last) E_last->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_LATE;
  } else if (c->period > H->last_latched) {
    atomic_fetch_add(&R->outdated, 1);
  } else {
    atomic_fetch_add(&R->stale, 1);
  }
}

typedef void (*republish_fn)(run_t *R, int64_t k);
static void republish_sensors(run_t *R, int64_t k) { publish_sensors(R, k, R->echo_published); }
static void republish_start(run_t *R, int64_t k) {
  (void)k;
  publish_start_request(R, 0);
}

/* Lockstep: waits for the command for period `want`: `attempts` slices of slice_ns, re-publishing
 * between them. Each passes screen() first; a SHUTDOWN for a later period is taken (the
 * controller is leaving); commands for past periods are late, outdated or stale (past_cmd, E_last
 * = the echo of period want - 1), for other later periods stale. 1 found, 0 none, -1 stop
 * requested. */
static int await_cmd(run_t *R, hold_t *H, int64_t want, int64_t slice_ns, int attempts, republish_fn again,
                     int64_t k, echo_t *E_last, plant_cmd_t *out) {
  for (int a = 0; a < attempts; ++a) {
    if (a > 0) {
      again(R, k);
      atomic_fetch_add(&R->republished, 1);
    }
    const int64_t deadline = rt_now_ns() + slice_ns;
    for (;;) {
      plant_cmd_t c;
      while (plant_io_pop_cmd(R->io, &c)) {
        if (!screen(R, H, &c, want, E_last)) continue;
        if (c.period == want || ((c.flags & SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN) && c.period > want)) {
          *out = c;
          return 1;
        }
        if (c.period < want) past_cmd(R, H, &c, want, E_last);
        else atomic_fetch_add(&R->stale, 1);
      }
      if (g_stop) return -1;
      const int64_t left = deadline - rt_now_ns();
      if (left <= 0) break;
      (void)plant_io_wait_cmd(R->io, left); /* -1 (signal): the loop re-checks g_stop */
    }
  }
  return 0;
}

/* Commands that nobody waits for any more (the last period, open loop). The answer to the last
 * batch (for period `periods`, never run) is dropped uncounted. */
static void drain_cmds(run_t *R, hold_t *H, int64_t next, echo_t *E_last) {
  plant_cmd_t c;
  while (plant_io_pop_cmd(R->io, &c)) {
    if (!screen(R, H, &c, next, E_last)) continue;
    if (c.period < next) past_cmd(R, H, &c, next, E_last);
    else if (!(c.period == R->periods && next == R->periods)) atomic_fetch_add(&R->stale, 1);
  }
}

/* Lockstep: period k runs on what was latched for it: its command, when it came before the plant
 * gave up waiting (--cmd-timeout x (1 + --retries)), else the previous voltages (the watchdog's
 * 0 V after --watchdog misses in a row). Truth k is published after the latch of k + 1, when a
 * late command for k is known. */
static int run_lockstep(run_t *R) {
  const options_t *o = R->o;
  hold_t H = {.period = -1, .last_latched = -1};
  echo_t E[2];
  int cur = 0;
  bool gone = false;
  int64_t heard_gone = 0; /* H.heard when the plant stopped waiting */
  plant_cmd_t c;
  const double zero[PLANT_MAX_M] = {0};
  const int64_t start_attempts = (int64_t)ceil(o->start_timeout_s * 1e9 / START_REPEAT_NS);
  if (!o->open_loop && !R->per_sample) {
    /* start request until the command for period 0 arrives */
    publish_start_request(R, 0);
    const int rc = await_cmd(R, &H, 0, START_REPEAT_NS, (int)start_attempts, republish_start, 0, NULL, &c);
    if (rc < 0) return EXIT_DONE;
    if (rc == 0) {
      fprintf(stderr,
              "beamsim: no controller answered the start request on %s within %g s (no command for period 0 on %s); "
              "is beamctl running on %s? (--open-loop runs without one)\n",
              o->sensor_ch, o->start_timeout_s, o->cmd_ch, o->url);
      return EXIT_RUNTIME;
    }
    latch(R, &H, &c, true, rt_now_ns(), &E[cur]);
  } else {
    /* open loop: 0 V throughout; per-sample output has no start request: period 0 at 0 V, unflagged */
    latch(R, &H, NULL, false, 0, &E[cur]);
  }
  for (int64_t k = 0; k < R->periods && !g_stop; ++k) {
    echo_t *Ek = &E[cur], *En = &E[cur ^ 1];
    if (sim_period(R, k, k > 0 ? En->u : zero, Ek->u)) return EXIT_RUNTIME; /* En: still period k-1 */
    R->echo_published = Ek;
    publish_sensors(R, k, Ek);
    atomic_store(&R->k_done, k + 1);
    if (k + 1 == R->periods || o->open_loop) {
      if (!o->open_loop) drain_cmds(R, &H, k + 1, Ek);
      latch(R, &H, NULL, false, 0, En); /* the same hold, unflagged */
      publish_truth(R, k, Ek);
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
      publish_truth(R, k, Ek);
      break;
    }
    if (rc == 0 && R->per_sample && k == 0) {
      fprintf(stderr, "beamsim: no controller answered period 0's samples on %s within %g s; is beamctl running "
                      "with --input sample on %s?\n", o->sensor_ch, o->start_timeout_s, o->url);
      return EXIT_RUNTIME;
    }
    latch(R, &H, rc == 1 ? &c : NULL, true, rt_now_ns(), En);
    publish_truth(R, k, Ek);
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
  return EXIT_DONE;
}

/* Realtime: pending commands by period (the latch of period `next` takes the newest for it). */
enum { RT_SLOTS = 4 }; /* periods next .. next + 2 */
typedef struct rt_pending {
  bool used[RT_SLOTS];
  plant_cmd_t c[RT_SLOTS];
} rt_pending_t;

/* Moves the queued commands that pass screen() into the slots: for period next (arrived by
 * latch_ns), next + 1 or next + 2 (kept: a newer one for another period never pushes one out);
 * for a past period late, outdated or stale (past_cmd); beyond next + 2 stale (a controller still
 * counting the periods of a plant run that died). *late_next: a command for `next` arrived after
 * latch_ns (the loop woke late). */
static void rt_collect(run_t *R, hold_t *H, rt_pending_t *P, int64_t next, int64_t latch_ns, echo_t *E_last,
                       bool *late_next) {
  plant_cmd_t c;
  while (plant_io_pop_cmd(R->io, &c)) {
    if (!screen(R, H, &c, next, E_last)) continue;
    if (c.period >= next - 1 && c.period <= next + 2) note_slack(R, latch_ns + (c.period - next) * R->tau_ns - c.arrival_ns);
    if (c.period < next) {
      past_cmd(R, H, &c, next, E_last);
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
static int run_realtime(run_t *R) {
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
  const int64_t t0 = rt_now_ns() + 20000000; /* 20 ms to settle */
  /* A start request 20 and 10 ms before period 0 (batched output): the controller starts its law
   * and answers with u(0), which is latched at t0 when it is there; its first command on data,
   * u(1), then runs on warm paths (without this, u(1) was late in every realtime run measured). */
  if (!o->open_loop && !R->per_sample) {
    publish_start_request(R, t0);
    rt_sleep_until(t0 - 10000000, &g_stop);
    publish_start_request(R, t0);
  }
  int64_t k = 0;
  for (; k < R->periods && !g_stop; ++k) {
    echo_t *Ek = &E[cur], *Eprev = &E[cur ^ 1];
    const int64_t latch_ns = t0 + k * R->tau_ns, due_ns = latch_ns + R->tau_ns - R->delta_ns;
    rt_sleep_until(latch_ns, &g_stop);
    if (g_stop) break;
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
    if (have && !H.owner) claim_owner(R, &H, P.c[s].source, P.c[s].arrival_ns);
    latch(R, &H, have ? &P.c[s] : NULL, !o->open_loop && k > 0, latch_ns, Ek);
    P.used[s] = false;
    if (late_k) Ek->truth_flags |= SMARTBEAM_PLANT_TRUTH_T_FLAG_LATE;
    if (truth_due) publish_truth(R, k - 1, Eprev);
    if (sim_period(R, k, k > 0 ? Eprev->u : zero, Ek->u)) return EXIT_RUNTIME;
    if (R->per_sample) {
      for (int j = 0; j < R->N && !g_stop; ++j) {
        rt_sleep_until_precise(latch_ns + j * R->delta_ns, &g_stop);
        publish_sample(R, k, j, Ek);
      }
    } else {
      rt_sleep_until_precise(due_ns, &g_stop); /* the batch on time: the slack starts here */
      publish_sensors(R, k, Ek);
    }
    if (rt_now_ns() - due_ns > R->tau_ns / 2) atomic_fetch_add(&R->overruns, 1);
    atomic_store(&R->k_done, k + 1);
    truth_due = true;
    if (!o->open_loop) rt_collect(R, &H, &P, k + 1, latch_ns + R->tau_ns, Ek, &late_pending);
    cur ^= 1;
  }
  if (truth_due) { /* the last period's truth: at its end, once a late command for it is known */
    if (!g_stop) rt_sleep_until(t0 + k * R->tau_ns, &g_stop);
    bool late_next = false;
    if (!o->open_loop) rt_collect(R, &H, &P, k, t0 + k * R->tau_ns, &E[cur ^ 1], &late_next);
    publish_truth(R, k - 1, &E[cur ^ 1]);
  }
  return EXIT_DONE;
}

/* Offline: open loop, no bus, CSV rows of the state before each (K-th) sub-interval. */
static int run_csv(run_t *R) {
  const options_t *o = R->o;
  const bool to_stdout = !strcmp(o->csv, "-");
  FILE *f = to_stdout ? stdout : fopen(o->csv, "w");
  if (!f) {
    fprintf(stderr, "beamsim: cannot write %s: %s\n", o->csv, strerror(errno));
    return EXIT_RUNTIME;
  }
  const plant_dist_config_t *d = &R->dist.cfg;
  fprintf(f,
          "# beamsim: %s (model_sha256 %s); %s model, %s", R->md->name, R->md->model_sha256,
          plant_kind_name(o->sim.kind), plant_integrator_name(o->sim.integrator));
  if (o->sim.integrator == PLANT_CVODE) fprintf(f, " rtol %g atol %g hmax Delta/%d", o->sim.rtol, o->sim.atol, o->sim.hmax_div);
  fprintf(f, "; open loop, 0 V; disturbance %s %g N from %g s for %g s", plant_dist_kind_name(d->kind), d->amplitude_n,
          d->start_s, d->duration_s);
  if (d->kind == PLANT_DIST_SINE) fprintf(f, " at %g Hz", d->frequency_hz);
  if (d->kind == PLANT_DIST_NOISE) fprintf(f, " bandwidth %g Hz", d->bandwidth_hz);
  fprintf(f, "; sensor noise %g V, adc %d bits +-%g V; seed %" PRIu64 "; Delta %.17g s, one row every %ld\n",
          o->daq.noise_v, o->daq.adc_bits, o->daq.adc_range_v, o->seed, R->delta, o->csv_every);
  fprintf(f, "t_s,tip_w_m,tip_v_m_per_s,force_n");
  for (int i = 0; i < R->p; ++i) fprintf(f, ",y_%s_v", R->md->outputs[i]);
  fputc('\n', f);
  const int64_t total = R->periods * R->N;
  int64_t next_report = rt_now_ns() + 1000000000;
  int rc = EXIT_DONE;
  for (int64_t j = 0; j < total && !g_stop; ++j) {
    double w, v;
    plant_sim_tip(R->sim, &w, &v); /* the state at t_j, when y is sampled */
    const double r = plant_dist_force(&R->dist, j);
    if (sub_step(R, j, 0, NULL)) {
      rc = sim_failed(R);
      break;
    }
    if (j % o->csv_every == 0) {
      fprintf(f, "%.17g,%.17g,%.17g,%.17g", (double)j * R->delta, w, v, r);
      for (int i = 0; i < R->p; ++i) fprintf(f, ",%.17g", R->y[i]);
      fputc('\n', f);
    }
    if ((j + 1) % R->N == 0) atomic_store(&R->k_done, (j + 1) / R->N);
    if (!o->quiet && rt_now_ns() >= next_report) {
      progress_tick(R);
      next_report = rt_now_ns() + 1000000000;
    }
  }
  const bool werr = ferror(f) != 0;
  if ((!to_stdout && fclose(f) != 0) || werr || (to_stdout && fflush(f) != 0)) {
    fprintf(stderr, "beamsim: writing %s failed: %s\n", o->csv, strerror(errno));
    return EXIT_RUNTIME;
  }
  return rc;
}

int main(int argc, char **argv) {
  static options_t opt;
  int rc = parse_options(argc, argv, &opt);
  if (rc) return rc;
  const options_t *o = &opt;
  char err[1024];
  /* Every catchable signal that would end the process stops the run cleanly (rt_util.h; no
     SA_RESTART: waits return EINTR and the loops see g_stop); SIGPIPE is ignored, so a line to a
     stderr whose reader went away (the progress line) fails quietly instead of killing the
     plant. The I/O thread starts with them blocked (below), so they reach the loop. */
  sigset_t stop_set, old_mask;
  if (rt_catch_stop_signals(on_signal, &stop_set, err, sizeof err) != 0) {
    fprintf(stderr, "beamsim: %s\n", err);
    return EXIT_RUNTIME;
  }
  if ((rc = check_values(o)) != 0) return rc;

  plant_model_t *md = NULL;
  if (plant_model_load_file(o->model_file, o->expect, &md, err, sizeof err) != 0) {
    fprintf(stderr, "beamsim: refusing to start: %s\n", err);
    return EXIT_VALUE;
  }
  static run_t R;
  R.o = o;
  R.md = md;
  R.sim = NULL;
  R.io = NULL;
  R.y = NULL;
  R.enc = NULL;
  R.ch_truth = -1;
  R.m = md->m;
  R.p = md->p;
  R.N = md->N;
  R.tau = md->tau_s;
  R.delta = md->delta_s;
  R.tau_ns = llround(md->tau_s * 1e9);
  R.delta_ns = llround(md->delta_s * 1e9);
  R.periods = (int64_t)ceil(o->duration_s / md->tau_s - 1e-9);
  R.limit = o->limit_given ? o->limit_v : md->voltage_limit_v;
  R.per_sample = o->per_sample;
  R.publish_wait_ns = o->realtime ? 0 : LOCKSTEP_PUBLISH_WAIT_NS;
  rc = EXIT_DONE;
  if (plant_dist_init(&R.dist, &o->dist, md->delta_s, err, sizeof err) != 0) {
    fprintf(stderr, "beamsim: refusing to start: %s\n", err);
    rc = EXIT_VALUE;
    goto out;
  }
  if (R.periods < 1) R.periods = 1;
  {
    const double q = o->cmd_delay_s / md->delta_s;
    R.cmd_delay_subs = (int)llround(q);
    if (fabs(q - R.cmd_delay_subs) > 1e-6 || R.cmd_delay_subs >= R.N) {
      fprintf(stderr, "beamsim: --cmd-delay %g: expected a whole number of sub-intervals Delta = %g s below tau = %g s "
                      "(0, %g, ..., %g)\n", o->cmd_delay_s, md->delta_s, md->tau_s, md->delta_s, (R.N - 1) * md->delta_s);
      rc = EXIT_VALUE;
      goto out;
    }
  }
  if (o->sim.kind == PLANT_FULL && !md->full_written) {
    fprintf(stderr, "beamsim: refusing to start: --model full: %s has no full matrices (%s); use --model reduced\n",
            md->name, md->full_reason);
    rc = EXIT_VALUE;
    goto out;
  }
  if (o->sim.kind == PLANT_FULL && o->sim.integrator == PLANT_ZOH && !md->full_zoh) {
    fprintf(stderr, "beamsim: refusing to start: --model full --integrator zoh: %s has no full.zoh (beamgen writes it "
                    "only with all frequencies); use --integrator cvode\n", md->name);
    rc = EXIT_VALUE;
    goto out;
  }
  R.sim = plant_sim_create(md, &o->sim, err, sizeof err);
  if (!R.sim) {
    fprintf(stderr, "beamsim: %s\n", err);
    rc = EXIT_RUNTIME;
    goto out;
  }
  R.nx = (int)plant_sim_nstates(R.sim);
  R.y = calloc((size_t)R.N * R.p, sizeof(double));
  if (!R.y) {
    fprintf(stderr, "beamsim: out of memory\n");
    rc = EXIT_RUNTIME;
    goto out;
  }

  R.wall_start = rt_now_ns();

  if (o->csv) {
    if (!o->quiet)
      fprintf(stderr, "beamsim: %s: %s model (%d states), %s; %" PRId64 " periods of %g s, N = %d; disturbance %s; "
                      "offline open loop to %s\n", md->name, plant_kind_name(o->sim.kind), R.nx,
              plant_integrator_name(o->sim.integrator), R.periods, R.tau, R.N, plant_dist_kind_name(o->dist.kind), o->csv);
    rc = run_csv(&R);
  } else {
    /* the largest message: the batch, N samples, or the truth */
    smartbeam_sensor_batch_t b = {.nvalues = R.N * R.p, .volts = R.y, .nactuators = (int16_t)R.m};
    smartbeam_plant_truth_t t = {.m = (int16_t)R.m, .nstates = (int16_t)R.nx};
    smartbeam_sensor_sample_t s = {.nchannels = (int16_t)R.p, .nactuators = (int16_t)R.m};
    size_t cap = (size_t)smartbeam_sensor_batch_t_encoded_size(&b);
    const size_t ts = (size_t)smartbeam_plant_truth_t_encoded_size(&t), ss = (size_t)smartbeam_sensor_sample_t_encoded_size(&s);
    if (ts > cap) cap = ts;
    if (ss > cap) cap = ss;
    R.enc_cap = cap + 64;
    R.enc = malloc(R.enc_cap);
    if (o->slack_report) R.margin_hist = calloc(MARGIN_BINS, sizeof *R.margin_hist);
    if (!R.enc || (o->slack_report && !R.margin_hist)) {
      fprintf(stderr, "beamsim: out of memory\n");
      rc = EXIT_RUNTIME;
      goto out;
    }
    /* realtime: the loop publishes itself (no hand-off to the I/O thread on the way to the bus);
       lockstep over shm:// without pacing: it publishes and receives itself (a period costs the
       two wake-ups of the round trip, or none when the answer comes within --spin-us) */
    const bool direct_ls = !o->realtime && !o->open_loop && o->pub_gap_us == 0 && !strncmp(o->url, "shm://", 6);
    plant_io_config_t ioc = {.url = o->url, .cmd_channel = o->open_loop ? "" : o->cmd_ch, .m = R.m,
                             .max_msg_bytes = R.enc_cap, .out_slots = (size_t)(4 * (R.N + 2)) + 256,
                             .min_gap_ns = o->realtime ? 0 : (int64_t)llround(o->pub_gap_us * 1e3),
                             .direct_publish = o->realtime || direct_ls, .direct_receive = direct_ls,
                             .spin_ns = (int64_t)llround(o->spin_us * 1e3), .period_ns = o->realtime ? R.tau_ns : 0,
                             .tick = progress_tick, .tick_user = &R, .stop_flag = &g_stop};
    /* real-time set-up, as beamctl's: stacks before any thread exists; the I/O thread (and LCM's
       receive thread, which it starts) inherit the policy this thread has while it is created */
    char msg[160];
    if (o->mlock) {
      if (rt_set_thread_stack(1024 * 1024, msg, sizeof msg) != 0) fprintf(stderr, "beamsim: warning: %s\n", msg);
      if (rt_lock_memory(64 * 1024, msg, sizeof msg) != 0) fprintf(stderr, "beamsim: warning: %s\n", msg);
      else if (!o->quiet) fprintf(stderr, "beamsim: %s\n", msg);
    }
    const int io_prio = rt_io_priority(o->io_priority, o->rt_priority);
    if (io_prio > 0) {
      if (rt_set_fifo(io_prio, msg, sizeof msg) != 0) fprintf(stderr, "beamsim: warning: I/O thread: %s\n", msg);
      else if (!o->quiet) fprintf(stderr, "beamsim: I/O thread: %s\n", msg);
    }
    pthread_sigmask(SIG_BLOCK, &stop_set, &old_mask);
    R.io = plant_io_create(&ioc, err, sizeof err);
    pthread_sigmask(SIG_SETMASK, &old_mask, NULL);
    if (!R.io) {
      fprintf(stderr, "beamsim: %s\n", err);
      rc = EXIT_RUNTIME;
      goto out;
    }
    const int lp = rt_set_loop_policy(o->rt_priority, io_prio, msg, sizeof msg);
    if (lp < 0) fprintf(stderr, "beamsim: warning: %s\n", msg);
    else if (lp == 0 && !o->quiet) fprintf(stderr, "beamsim: simulation loop: %s\n", msg);
    R.ch_sensor = plant_io_add_channel(R.io, o->sensor_ch);
    if (o->truth_ch[0]) R.ch_truth = plant_io_add_channel(R.io, o->truth_ch);
    if (!o->quiet)
      fprintf(stderr,
              "beamsim: %s: %s model (%d states), %s; tau %g s, N = %d, %" PRId64 " periods; disturbance %s %g N; "
              "limit %g V; %s clock, %s%s output on %s, commands on %s, truth on %s\n",
              md->name, plant_kind_name(o->sim.kind), R.nx, plant_integrator_name(o->sim.integrator), R.tau, R.N,
              R.periods, plant_dist_kind_name(o->dist.kind), o->dist.amplitude_n, R.limit,
              o->realtime ? "realtime" : "lockstep", o->open_loop ? "open loop, " : "",
              o->per_sample ? "per-sample" : "batched", o->sensor_ch, o->open_loop ? "(none)" : o->cmd_ch,
              o->truth_ch[0] ? o->truth_ch : "(none)");
    rc = o->realtime ? run_realtime(&R) : run_lockstep(&R);
    /* last word, however the run ended: the actuators are left at 0 V */
    const echo_t stopped = {.applied_period = -1, .truth_flags = SMARTBEAM_PLANT_TRUTH_T_FLAG_STOPPED};
    publish_truth(&R, atomic_load(&R.k_done), &stopped);
    char lost[320];
    if (plant_io_lost(R.io, lost, sizeof lost)) {
      fprintf(stderr, "beamsim: transport lost: %s: stopped with the actuators at 0 V\n", lost);
      rc = EXIT_RUNTIME;
    }
  }

  if (R.io && !plant_io_flush(R.io, 5000000000LL))
    fprintf(stderr, "beamsim: warning: messages still queued after 5 s (the bus is blocked?)\n");
  atomic_store(&R.finished, true);
  report_sources(&R); /* a foreign source seen since the last tick */
  if (!o->quiet && R.sim) {
    const double wall = (rt_now_ns() - R.wall_start) * 1e-9;
    const int64_t k = atomic_load(&R.k_done);
    plant_sim_stats_t st;
    plant_sim_get_stats(R.sim, &st);
    fprintf(stderr, "beamsim: %s after %" PRId64 " of %" PRId64 " periods (%.3f s simulated) in %.3f s wall (%.2f sim s "
                    "per wall s); %s: %ld steps, %ld right-hand sides, %ld re-inits",
            g_stop ? "stopped" : rc == EXIT_DONE ? "done" : "failed", k, R.periods, (double)k * R.tau, wall,
            wall > 0 ? (double)k * R.tau / wall : 0.0, plant_integrator_name(o->sim.integrator), st.steps, st.rhs_evals, st.reinits);
    if (atomic_load(&R.adc_clipped)) fprintf(stderr, "; ADC clipped %" PRId64 " values", atomic_load(&R.adc_clipped));
    if (R.io) {
      plant_io_counters_t ic;
      plant_io_get_counters(R.io, &ic);
      fprintf(stderr,
              "\nbeamsim: commands %" PRId64 ", no-command periods %" PRId64 ", stale %" PRId64 ", rejected %" PRId64
              ", clamped periods %" PRId64 ", re-published %" PRId64 ", late %" PRId64 ", outdated %" PRId64
              ", foreign %" PRId64 ", owners %" PRId64 ", overruns %" PRId64 "; messages published %" PRId64
              ", dropped %" PRId64,
              atomic_load(&R.commands), atomic_load(&R.no_command), atomic_load(&R.stale), ic.rejected,
              atomic_load(&R.clamped), atomic_load(&R.republished), atomic_load(&R.late), atomic_load(&R.outdated),
              atomic_load(&R.foreign), atomic_load(&R.owners), atomic_load(&R.overruns), ic.published,
              ic.out_overflow + ic.publish_errors + ic.in_overflow);
    }
    fputc('\n', stderr);
  }
  if (R.margin_hist && R.margin_count > 0) { /* --slack-report */
    /* pQ: the slack that a fraction Q of the commands had at least (the low tail is the one that
       matters): the (1 - Q) quantile */
    double q[3] = {0.5, 0.01, 0.001}, v[3] = {NAN, NAN, NAN};
    for (int i = 0; i < 3; ++i) {
      int64_t want = (int64_t)ceil(q[i] * (double)R.margin_count), acc = 0;
      if (want < 1) want = 1;
      for (int b = 0; b < MARGIN_BINS; ++b)
        if ((acc += R.margin_hist[b]) >= want) { v[i] = b - MARGIN_RANGE_US + 0.5; break; }
    }
    printf("deadline slack (the period's boundary minus the command's arrival) over %" PRId64 " commands [us]: p50 %.1f "
           "p99 %.1f p99.9 %.1f min %.1f; misses %" PRId64 " of %" PRId64 " periods (no command by the boundary; late %"
           PRId64 ")\n",
           R.margin_count, v[0], v[1], v[2], R.margin_min_ns / 1e3, atomic_load(&R.no_command), R.margin_expected,
           atomic_load(&R.late));
  }
out:
  plant_io_destroy(R.io); /* publishes what is still queued */
  plant_sim_destroy(R.sim);
  plant_model_free(md);
  free(R.y);
  free(R.enc);
  free(R.margin_hist);
  const int sig = g_signal;
  if (sig && !rt_stop_request(sig)) { /* not a stop request: the status says what ended the run */
    fprintf(stderr, "beamsim: stopped by signal %d (%s); exit status %d\n", sig, strsignal(sig), 128 + sig);
    return 128 + sig;
  }
  return rc;
}
