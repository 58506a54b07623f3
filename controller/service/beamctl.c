/*
 * beamctl - the MROF-DSMC controller service. Loads a gain table written by beamgen, then runs
 * the control law once per period: it reads the sensor samples of the previous period and
 * publishes the actuator voltages for the next one (LCM), plus a status message.
 *
 * Clocks:
 *   lockstep  each period is triggered by the arrival of that period's sensor data (simulation
 *             and replay; deterministic). A start request (sensor_batch_t with period -1) asks
 *             for u(0).
 *   realtime  computes as soon as a period's data is complete (no wake grid): the source (a DAQ,
 *             the plant) latches u(k) at k tau on its own clock, and the command is due then, Delta
 *             after the last sample of period k-1 (SPEC.md section 8). A wait for data that
 *             passes --rt-timeout answers the awaited period with the safe output.
 * Every sensor message echoes what the actuators held over its period; that echo (validated by
 * the decoder: m finite volts) is the law's u(k-1), never the command beamctl believes it sent.
 * An echo that differs from the command sent for that period (held because the command came
 * late, clamped, the source's watchdog) is counted in echo_mismatch; a message with a bad echo is
 * rejected like a bad sample. Each status reports slack_ns, the command's deadline minus its
 * publish time, and late, the commands published after their deadline.
 * In both, a period with missing, stale or rejected data is answered with the safe output;
 * after --fault-after such periods in a row the state is FAULT, and when data returns the law
 * restarts from the reconstructed state with a fresh reaching phase. Those decisions are the
 * supervisor's (ctl_supervisor.h); this file holds the options, the files, the signals, the I/O
 * (ctl_io.h) and the loops that feed the supervisor and publish what it answers.
 *
 * Exit status: 0 clean shutdown (SIGINT, SIGTERM, SIGHUP or --periods reached; the safe output is
 * the last command published), 1 refused to start (bad gain table, a table whose verification
 * failed or is missing without --allow-unverified, a hash other than --expect-model /
 * --expect-gains, or option values), 2 bad command line, 3 run-time failure (LCM or thread
 * creation; the shm:// segment lost mid-run: truncated, removed, replaced or overwritten, after
 * the safe output where its command ring still reaches the plant), 128 + n stopped by another
 * catchable signal n (SIGUSR1, SIGALRM, SIGXCPU, ...: the safe output is still the last command;
 * sb_rt.h lists them). SIGPIPE is ignored.
 *
 * Under systemd (NOTIFY_SOCKET, ctl_notify.h): READY=1 once the loop runs, WATCHDOG=1 only while
 * periods are answered from data (the loop counts them; a thread of ctl_notify sends), STOPPING=1.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <getopt.h>
#include <stdint.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/prctl.h>

#include "ctl_io.h"
#include "ctl_notify.h"
#include "ctl_seq.h"
#include "ctl_supervisor.h"
#include "mrof_gains_load.h"
#include "mrof_law.h"
#include "sb_rt.h"
#include "sb_cli.h"
#include "sb_exit.h"
#include "sb_transport.h"
#include "smartbeam_version.h"


/* g_stop: set by the handler and by the I/O thread (a lost transport), read by the loop: a lock-free
 * atomic, safe in a handler; g_signal: the first signal that stopped the loop */
static atomic_int g_stop = 0;
static volatile sig_atomic_t g_signal = 0;
static void on_signal(int sig) {
  if (!g_signal) g_signal = sig;
  g_stop = 1;
}

/* The I/O side's constructor, as sb_rt_start_io calls it. */
static void *create_io(void *cfg, char *err, size_t errlen) { return ctl_io_create((ctl_io_config_t *)cfg, err, errlen); }

typedef struct options {
  const char *gains, *expect_hash, *expect_gains, *url, *sensor_ch, *cmd_ch, *status_ch;
  bool per_sample, realtime, mlock, source_monotonic;
  double timeout_s, out_gain, in_scale, limit_v, safe_v, max_abs_y, rt_timeout_s, spin_us;
  int fault_after, rt_priority, io_priority, cpu, dma_latency_us;
  long periods;
  bool quiet, latency_report, allow_unverified;
} options_t;

static void usage(FILE *f) {
  fprintf(f,
          "Usage: beamctl --gains FILE [options]\n"
          "Runs the MROF-DSMC law of a beamgen gain table once per period over LCM.\n\n"
          "  -g, --gains FILE          gain table (gains.json from beamgen); required\n"
          "      --expect-model HEX    refuse a table made for another model (its model_sha256: the\n"
          "                            model's A, B, C, E; not the gains)\n"
          "      --expect-gains HEX    refuse a table whose gains_sha256 differs (the gain tables,\n"
          "                            bounds, limit, sampling and model hash: beamgen prints it)\n"
          "      --allow-unverified    run a table whose verification failed (not deployable: the\n"
          "                            paper's design, for comparison) or that has none (an older\n"
          "                            beamgen), with a warning; refused without it\n"
          "  -u, --url URL             transport: an LCM URL (udpm://, tcpq://, memq://, file://) or\n"
          "                            shm://NAME for same-host shared memory (default " SB_TP_DEFAULT_URL ")\n"
          "      --input batch|sample  sensor input: one message per period (default) or per sample\n"
          "      --sensor-channel CH   default BEAM_SENSORS (batch) or BEAM_SAMPLES (sample)\n"
          "      --cmd-channel CH      default BEAM_CMD\n"
          "      --status-channel CH   default BEAM_CTRL_STATUS; \"\" for none\n"
          "      --clock lockstep|realtime   default lockstep\n"
          "      --timeout S           lockstep: wait for data this long before answering with the\n"
          "                            safe output [s] (default 1.0)\n"
          "      --rt-timeout S        realtime: a period is missing (safe output) when its data has\n"
          "                            not arrived this long after the previous period's [s]\n"
          "                            (default 1.5 tau)\n"
          "      --source-clock monotonic|unknown   monotonic (default): the sensor messages' times\n"
          "                            (t0_ns, t_ns) are this host's CLOCK_MONOTONIC, and the slack is\n"
          "                            measured to the source's period boundary; a time over 1 s from\n"
          "                            the arrival (beamsim stamps k tau from 0) and unknown: estimated\n"
          "                            as Delta - (publish - arrival)\n"
          "      --offset S, --sync M  obsolete (the realtime clock computes on data arrival, with no\n"
          "                            wake grid): accepted and ignored, with a warning\n"
          "      --fault-after N       missing or rejected periods in a row before FAULT (default 3)\n"
          "      --out-gain G          DAQ volts per actuator volt on the command channel (default 1)\n"
          "      --in-scale G          conditioned sensor volts per received volt (default 1)\n"
          "      --limit V             actuator limit [V]; may only lower the table's limit\n"
          "      --safe-volts V        safe output per actuator [V] (default 0)\n"
          "      --max-abs-y V         reject a period with any |y| above V (default 1e4)\n"
          "      --rt-priority P       SCHED_FIFO priority of the control loop (1..99)\n"
          "      --io-priority P       SCHED_FIFO priority of the I/O thread that receives the data and\n"
          "                            publishes the commands, 0 = normal (default: P - 1 with\n"
          "                            --rt-priority, else normal)\n"
          "      --mlock               lock all memory (mlockall)\n"
          "      --cpu N               pin the control loop to CPU N\n"
          "      --cpu-dma-latency US  hold /dev/cpu_dma_latency at US (0: no deep idle states)\n"
          "      --spin-us US          shm:// batches: the control thread polls the segment this long\n"
          "                            for the next data before it sleeps on the doorbell (default 20\n"
          "                            on the lockstep clock, 0 on the realtime clock; 0: never)\n"
          "      --periods N           stop after N commands (default 0: run until a signal)\n"
          "      --latency-report      print at exit (stdout) the latency from data arrival to compute\n"
          "                            start, the wake-up latency of timed-out waits and the slack\n"
          "  -q, --quiet               no start-up and exit report on stderr\n"
          "  -h, --help                this text\n"
          "      --version             the version (smartbeam's, with the git commit) and how beamctl\n"
          "                            notifies systemd (sd_notify)\n\n"
          "Exit status: 0 clean shutdown (SIGINT, SIGTERM, SIGHUP), 1 refused to start (bad gains, unverified gains\n"
          "or values), 2 bad command line, 3 run-time failure (LCM, threads, the shm segment lost mid-run), 128+N\n"
          "stopped by another signal N (the safe output with SHUTDOWN is the last command in every case).\n\n"
          "Under systemd (Type=notify: NOTIFY_SOCKET set): READY=1 once the loop runs, then, with WATCHDOG_USEC,\n"
          "WATCHDOG=1 every WATCHDOG_USEC/2 only while periods are answered from data (no data, or a stalled loop:\n"
          "no pings, and systemd restarts beamctl), STATUS= lines, STOPPING=1 at the end.\n");
}


static int parse_options(int argc, char **argv, options_t *o) {
  *o = (options_t){.url = SB_TP_DEFAULT_URL, .cmd_ch = "BEAM_CMD", .status_ch = "BEAM_CTRL_STATUS",
                   .timeout_s = 1.0, .out_gain = 1, .in_scale = 1, .limit_v = INFINITY, .safe_v = 0,
                   .max_abs_y = MROF_DEFAULT_MAX_ABS_Y_V, .rt_timeout_s = 0, .spin_us = -1, .fault_after = 3,
                   .source_monotonic = true,
                   .rt_priority = 0, .io_priority = -1, .cpu = -1, .dma_latency_us = -1};
  enum { O_EXPECT = 256, O_EXPECT_GAINS, O_INPUT, O_SENS, O_CMD, O_STAT, O_CLOCK, O_TIMEOUT, O_OFFSET, O_FAULT, O_OUTG,
         O_INS, O_LIMIT, O_SAFE, O_MAXY, O_PRIO, O_MLOCK, O_CPU, O_PERIODS, O_LATREP, O_DMA, O_SYNC, O_IOPRIO,
         O_RTTIMEOUT, O_SRCCLOCK, O_UNVERIFIED, O_SPIN, O_VERSION };
  static const struct option lo[] = {
      {"gains", required_argument, 0, 'g'}, {"expect-model", required_argument, 0, O_EXPECT},
      {"expect-gains", required_argument, 0, O_EXPECT_GAINS},
      {"url", required_argument, 0, 'u'}, {"input", required_argument, 0, O_INPUT},
      {"sensor-channel", required_argument, 0, O_SENS}, {"cmd-channel", required_argument, 0, O_CMD},
      {"status-channel", required_argument, 0, O_STAT}, {"clock", required_argument, 0, O_CLOCK},
      {"timeout", required_argument, 0, O_TIMEOUT}, {"offset", required_argument, 0, O_OFFSET},
      {"fault-after", required_argument, 0, O_FAULT}, {"out-gain", required_argument, 0, O_OUTG},
      {"in-scale", required_argument, 0, O_INS}, {"limit", required_argument, 0, O_LIMIT},
      {"safe-volts", required_argument, 0, O_SAFE}, {"max-abs-y", required_argument, 0, O_MAXY},
      {"rt-priority", required_argument, 0, O_PRIO}, {"mlock", no_argument, 0, O_MLOCK},
      {"cpu", required_argument, 0, O_CPU}, {"periods", required_argument, 0, O_PERIODS},
      {"latency-report", no_argument, 0, O_LATREP}, {"cpu-dma-latency", required_argument, 0, O_DMA},
      {"sync", required_argument, 0, O_SYNC}, {"io-priority", required_argument, 0, O_IOPRIO},
      {"rt-timeout", required_argument, 0, O_RTTIMEOUT}, {"source-clock", required_argument, 0, O_SRCCLOCK},
      {"allow-unverified", no_argument, 0, O_UNVERIFIED}, {"spin-us", required_argument, 0, O_SPIN}, {"quiet", no_argument, 0, 'q'}, {"help", no_argument, 0, 'h'},
      {"version", no_argument, 0, O_VERSION}, {0, 0, 0, 0}};
  int c;
  long l;
  double d;
#define NEED_D(name, cond)                                                                  \
  do {                                                                                      \
    if (sb_parse_double(optarg, &d) || !(cond)) {                                              \
      fprintf(stderr, "beamctl: --%s %s: expected %s\n", name, optarg, #cond);              \
      return SB_EXIT_USAGE;                                                                             \
    }                                                                                       \
  } while (0)
  while ((c = getopt_long(argc, argv, "g:u:qh", lo, NULL)) != -1) {
    switch (c) {
      case 'g': o->gains = optarg; break;
      case O_EXPECT: o->expect_hash = optarg; break;
      case O_EXPECT_GAINS:
        if (strlen(optarg) != MROF_SHA256_HEX || strspn(optarg, "0123456789abcdefABCDEF") != MROF_SHA256_HEX) {
          fprintf(stderr, "beamctl: --expect-gains %.80s: expected 64 hex digits (the gains_sha256 beamgen prints)\n",
                  optarg);
          return SB_EXIT_USAGE;
        }
        o->expect_gains = optarg;
        break;
      case 'u': o->url = optarg; break;
      case O_INPUT:
        if (!strcmp(optarg, "batch")) o->per_sample = false;
        else if (!strcmp(optarg, "sample")) o->per_sample = true;
        else { fprintf(stderr, "beamctl: --input %s: expected batch or sample\n", optarg); return SB_EXIT_USAGE; }
        break;
      case O_SENS: o->sensor_ch = optarg; break;
      case O_CMD: o->cmd_ch = optarg; break;
      case O_STAT: o->status_ch = optarg; break;
      case O_CLOCK:
        if (!strcmp(optarg, "lockstep")) o->realtime = false;
        else if (!strcmp(optarg, "realtime")) o->realtime = true;
        else { fprintf(stderr, "beamctl: --clock %s: expected lockstep or realtime\n", optarg); return SB_EXIT_USAGE; }
        break;
      case O_TIMEOUT: NEED_D("timeout", d > 0 && d <= 3600); o->timeout_s = d; break;
      case O_OFFSET:
      case O_SYNC:
        fprintf(stderr, "beamctl: warning: --%s is obsolete and ignored: the realtime clock computes as soon as a "
                        "period's data is complete, with no wake grid (README: beamctl)\n", c == O_OFFSET ? "offset" : "sync");
        break;
      case O_RTTIMEOUT: NEED_D("rt-timeout", d > 0 && d <= 3600); o->rt_timeout_s = d; break;
      case O_SPIN: NEED_D("spin-us", d >= 0 && d <= 1e6); o->spin_us = d; break;
      case O_SRCCLOCK:
        if (!strcmp(optarg, "monotonic")) o->source_monotonic = true;
        else if (!strcmp(optarg, "unknown")) o->source_monotonic = false;
        else { fprintf(stderr, "beamctl: --source-clock %s: expected monotonic or unknown\n", optarg); return SB_EXIT_USAGE; }
        break;
      case O_FAULT:
        if (sb_parse_long(optarg, &l) || l < 1 || l > 1000000) { fprintf(stderr, "beamctl: --fault-after %s: expected 1..1000000\n", optarg); return SB_EXIT_USAGE; }
        o->fault_after = (int)l; break;
      case O_OUTG: NEED_D("out-gain", isfinite(d) && d != 0); o->out_gain = d; break;
      case O_INS: NEED_D("in-scale", isfinite(d) && d != 0); o->in_scale = d; break;
      case O_LIMIT: NEED_D("limit", d > 0); o->limit_v = d; break;
      case O_SAFE: NEED_D("safe-volts", isfinite(d)); o->safe_v = d; break;
      case O_MAXY: NEED_D("max-abs-y", d > 0); o->max_abs_y = d; break;
      case O_PRIO:
        if (sb_parse_long(optarg, &l) || l < 1 || l > 99) { fprintf(stderr, "beamctl: --rt-priority %s: expected 1..99\n", optarg); return SB_EXIT_USAGE; }
        o->rt_priority = (int)l; break;
      case O_IOPRIO:
        if (sb_parse_long(optarg, &l) || l < 0 || l > 99) { fprintf(stderr, "beamctl: --io-priority %s: expected 0..99\n", optarg); return SB_EXIT_USAGE; }
        o->io_priority = (int)l; break;
      case O_MLOCK: o->mlock = true; break;
      case O_CPU:
        if (sb_parse_long(optarg, &l) || l < 0 || l > 1023) { fprintf(stderr, "beamctl: --cpu %s: expected 0..1023\n", optarg); return SB_EXIT_USAGE; }
        o->cpu = (int)l; break;
      case O_PERIODS:
        if (sb_parse_long(optarg, &l) || l < 0) { fprintf(stderr, "beamctl: --periods %s: expected >= 0\n", optarg); return SB_EXIT_USAGE; }
        o->periods = l; break;
      case O_LATREP: o->latency_report = true; break;
      case O_UNVERIFIED: o->allow_unverified = true; break;
      case O_DMA:
        if (sb_parse_long(optarg, &l) || l < 0 || l > 1000000) { fprintf(stderr, "beamctl: --cpu-dma-latency %s: expected 0..1000000\n", optarg); return SB_EXIT_USAGE; }
        o->dma_latency_us = (int)l; break;
      case 'q': o->quiet = true; break;
      case 'h': usage(stdout); exit(0);
      case O_VERSION:
        printf("beamctl (smartbeam) %s\n%s\nsd_notify: %s\n", SMARTBEAM_VERSION, SMARTBEAM_VERSION_COMMIT_LINE,
               ctl_notify_backend());
        exit(0);
      default: usage(stderr); return SB_EXIT_USAGE;
    }
  }
#undef NEED_D
  if (optind < argc) { fprintf(stderr, "beamctl: unexpected argument %s\n", argv[optind]); return SB_EXIT_USAGE; }
  if (!o->gains) { fprintf(stderr, "beamctl: --gains FILE is required (see --help)\n"); return SB_EXIT_USAGE; }
  if (!o->sensor_ch) o->sensor_ch = o->per_sample ? "BEAM_SAMPLES" : "BEAM_SENSORS";
  return 0;
}

/* Everything the loop touches lives here, statically: no allocation after start-up. The
 * supervisor (ctl_supervisor.h) holds the law and decides every period; this file feeds it. */
static mrof_gains_t g_gains;
static ctl_sup_t g_sup;
static struct {
  options_t opt;
  ctl_io_t *io;
} S;

/* Latency histograms (--latency-report): 1 us bins up to 20 ms, the last bin overflow. Data:
 * from the arrival of a period's data (complete batch, or its last sample) to the start of the
 * computation. Timeout: wake-up after the deadline of a wait that timed out (no data), what
 * cyclictest measures. */
#define LAT_BINS 20001
typedef struct lat_hist {
  uint32_t bin[LAT_BINS];
  int64_t count, max_ns;
} lat_hist_t;
static lat_hist_t g_lat_data, g_lat_timeout;
static void lat_record(lat_hist_t *h, int64_t ns) {
  if (ns < 0) ns = 0;
  const int64_t b = ns / 1000;
  h->bin[b < LAT_BINS - 1 ? b : LAT_BINS - 1]++;
  h->count++;
  if (ns > h->max_ns) h->max_ns = ns;
}
static double lat_percentile_us(const lat_hist_t *h, double q) {
  const int64_t want = (int64_t)ceil(q * (double)h->count);
  int64_t acc = 0;
  for (int b = 0; b < LAT_BINS; ++b) {
    acc += h->bin[b];
    if (acc >= want && acc > 0) return b + 0.5;
  }
  return NAN;
}

static bool done(void) { return g_stop || (S.opt.periods > 0 && g_sup.periods >= S.opt.periods); }

/* One input period, at now: the supervisor's answer is published (a stale period has none). */
static ctl_sup_verdict_t handle_input(const ctl_in_t *in, int64_t now) {
  ctl_out_t o;
  const ctl_sup_verdict_t v = ctl_sup_on_input(&g_sup, in, now, &o);
  if (v >= CTL_SUP_START) ctl_io_push_output(S.io, &o);
  while (ctl_sup_pending(&g_sup, &o)) ctl_io_push_output(S.io, &o); /* u(1) of a start, latched one period later */
  if (v == CTL_SUP_COMMAND) ctl_notify_served(); /* a period answered from data: the systemd watchdog may be fed */
  return v;
}

/* A wait that timed out at now: the safe output when the supervisor calls for one. */
static void handle_timeout(int64_t now) {
  ctl_out_t o;
  if (ctl_sup_on_timeout(&g_sup, now, &o)) ctl_io_push_output(S.io, &o);
}

/* Pops every input queued; the supervisor keeps the last start request and the newest period
 * after it (ctl_sup_queue_add: the older ones are counted in backlog), and latched one period later
 * the period before the newest (a repeat of it, or in lockstep its data). */
static void take_queued(ctl_sup_queue_t *q) {
  ctl_in_t in;
  ctl_sup_queue_clear(q);
  while (ctl_io_pop_input(S.io, &in)) ctl_sup_queue_add(&g_sup, q, &in);
}

static void run_lockstep(void) {
  const int64_t timeout = (int64_t)(S.opt.timeout_s * 1e9);
  ctl_sup_queue_t q;
  while (!done()) {
    const int w = ctl_io_wait_input(S.io, timeout);
    if (w == 0) {  /* nothing arrived: the safe output for the period we wait on (none while waiting) */
      handle_timeout(sb_rt_now_ns());
      continue;
    }
    take_queued(&q);
    if (q.start) handle_input(&q.req, sb_rt_now_ns()); /* u(0) */
    if (q.have_prev) handle_input(&q.prev, sb_rt_now_ns()); /* the period before the newest, first */
    if (q.have && !done()) {
      const int64_t now = sb_rt_now_ns();
      lat_record(&g_lat_data, now - q.data.arrival_ns);
      handle_input(&q.data, now);
    }
  }
}

/* Realtime: computes as soon as a period's data is complete (no wake grid: the source's clock
 * decides, and the command is due at its next period boundary). Each wait for data has a
 * deadline (the supervisor's: the previous period's arrival + --rt-timeout, 1.5 tau: the next data
 * is expected one period later); when it passes, the awaited period is answered with the safe
 * output (missed, FAULT after --fault-after in a row), and so is every period after it, one per
 * tau, until data returns. Before any data the waits are one tau long and publish nothing. */
static void run_realtime(void) {
  /* the short waits near the data's arrival (ctl_io.h) are not stretched by the default 50 us
     timer slack; nothing to do if refused */
  (void)prctl(PR_SET_TIMERSLACK, 1000UL, 0UL, 0UL, 0UL);
  ctl_sup_rt_begin(&g_sup, sb_rt_now_ns());
  ctl_sup_queue_t q;
  /* --periods counts awaited periods here (answered or timed out), so a controller with no data
   * still stops */
  for (int64_t waits = 0; !g_stop && !(S.opt.periods > 0 && waits >= S.opt.periods);) {
    const int64_t deadline = g_sup.deadline_ns, left = deadline - sb_rt_now_ns();
    const int w = left > 0 ? ctl_io_wait_input_until(S.io, deadline) : 0;
    if (g_stop) break;
    if (w != 0) { /* data (or a signal: look anyway) */
      /* the newest period (an older one is past its deadline), after a start request between
         runs if one came (beamsim sends two before period 0) */
      take_queued(&q);
      /* u(0) for the plant to latch at its period 0; the law, the I/O and the publish path are
         then warm for u(1). The deadline moves past the plant's start lead. */
      if (q.start) handle_input(&q.req, sb_rt_now_ns());
      if (q.have_prev) (void)handle_input(&q.prev, sb_rt_now_ns()); /* a repeat: nothing new (or stale) */
      if (!q.have) continue;
      const int64_t now = sb_rt_now_ns();
      const ctl_sup_verdict_t v = handle_input(&q.data, now);
      if (v == CTL_SUP_DUPLICATE) continue; /* a repeat of the period already answered: nothing new */
      lat_record(&g_lat_data, now - q.data.arrival_ns);
      if (v == CTL_SUP_STALE) continue; /* the wait goes on */
      waits++;
      continue;
    }
    const int64_t now = sb_rt_now_ns();
    lat_record(&g_lat_timeout, now - g_sup.deadline_ns);
    waits++;
    handle_timeout(now); /* the awaited period's data did not arrive in time */
  }
}

/* The deployment policy on the table's verification (SPEC.md section 8): only a table whose
 * verification ran and passed (beamgen's "deployable") runs; a failed one or one without a
 * "verification" object (an older beamgen) is refused, or with --allow-unverified run with a
 * warning. Returns false to refuse. */
static bool verification_ok(const char *path, const mrof_verification_t *v, bool allow) {
  char why[512];
  if (!v->present)
    snprintf(why, sizeof why, "%s: no \"verification\" object: the table comes from an older beamgen and was never "
                              "checked against the truth plants; regenerate it with the current beamgen", path);
  else if (!v->verified)
    snprintf(why, sizeof why, "%s: verification.verified is false: the table was never checked against the truth "
                              "plants; regenerate it with the current beamgen", path);
  else if (!v->passed || !v->deployable)
    snprintf(why, sizeof why, "%s: verification failed, not deployable: worst case \"%s\" has spectral radius %.4g%s "
                              "(verify.max_radius %.4g, %d cases); beamgen wrote it only because of its "
                              "--allow-unverified; choose a design that passes (README: beamgen)", path,
             v->worst_case, v->worst_radius, v->worst_radius >= 1 ? " (unstable)" : "", v->max_radius, v->ncases);
  else
    return true;
  if (!allow) {
    fprintf(stderr, "beamctl: refusing to start: %s, or pass --allow-unverified to run it anyway\n", why);
    return false;
  }
  fprintf(stderr, "beamctl: warning: %s; running it anyway (--allow-unverified)\n", why);
  return true;
}

/* The gain table, checked (the pins, the verification, the limit), and the supervisor on it: 0, or
 * the exit status of a refusal (said on stderr). */
static int load_table(const options_t *o, char *err, size_t errlen) {
  if (mrof_gains_load_file(o->gains, o->expect_hash, &g_gains, err, errlen) != 0) {
    fprintf(stderr, "beamctl: refusing to start: %s\n", err);
    return SB_EXIT_REFUSED;
  }
  if (o->expect_gains && strcasecmp(o->expect_gains, g_gains.gains_sha256) != 0) {
    fprintf(stderr, "beamctl: refusing to start: %s: gains_sha256: expected %s (--expect-gains), got %s (another "
                    "table)\n", o->gains, o->expect_gains, g_gains.gains_sha256);
    return SB_EXIT_REFUSED;
  }
  if (!verification_ok(o->gains, &g_gains.verification, o->allow_unverified)) return SB_EXIT_REFUSED;
  if (o->limit_v < g_gains.voltage_limit_v) g_gains.voltage_limit_v = o->limit_v;
  else if (isfinite(o->limit_v) && o->limit_v > g_gains.voltage_limit_v) {
    fprintf(stderr, "beamctl: refusing to start: --limit %g V is above the table's limit %g V\n", o->limit_v,
            g_gains.voltage_limit_v);
    return SB_EXIT_REFUSED;
  }
  mrof_law_options_t lo;
  mrof_law_options_default(&lo);
  lo.max_abs_y_v = o->max_abs_y;
  for (int i = 0; i < g_gains.m; ++i) lo.safe_u_v[i] = o->safe_v;
  const ctl_sup_opts_t so = {.realtime = o->realtime, .source_monotonic = o->source_monotonic,
                             .fault_after = o->fault_after, .out_gain = o->out_gain,
                             .rt_timeout_ns = o->rt_timeout_s > 0 ? (int64_t)llround(o->rt_timeout_s * 1e9) : 0,
                             .clock_ns = sb_rt_now_ns};
  if (ctl_sup_init(&g_sup, &g_gains, &lo, &so, err, errlen) != 0) {
    fprintf(stderr, "beamctl: refusing to start: %s: %s\n", o->gains, err);
    return SB_EXIT_REFUSED;
  }
  return 0;
}

/* The process's real-time set-up (PM QoS, thread stacks, locked memory), systemd's notify thread,
 * then the I/O side (sb_rt_start_io) and the start line: 0, or 3 (said on stderr). */
static int start_io(const options_t *o, const sigset_t *stop_set, char *err, size_t errlen) {
  char msg[160];
  if (o->dma_latency_us >= 0) {
    if (sb_rt_set_cpu_dma_latency(o->dma_latency_us, msg, sizeof msg) != 0) fprintf(stderr, "beamctl: warning: %s\n", msg);
    else if (!o->quiet) fprintf(stderr, "beamctl: %s\n", msg);
  }
  /* Before any thread exists: the I/O thread and LCM's receive thread need little stack, and
   * with --mlock all of it is locked (8 MiB each at the default). */
  if (sb_rt_set_thread_stack(1024 * 1024, msg, sizeof msg) != 0) fprintf(stderr, "beamctl: warning: %s\n", msg);
  if (o->mlock && sb_rt_lock_memory(256 * 1024, msg, sizeof msg) != 0) fprintf(stderr, "beamctl: warning: %s\n", msg);
  else if (o->mlock && !o->quiet) fprintf(stderr, "beamctl: %s\n", msg);

  /* systemd (NOTIFY_SOCKET): the notify thread starts here, before any thread takes SCHED_FIFO */
  char nmsg[320];
  const int nt = ctl_notify_start(nmsg, sizeof nmsg);
  if (nt < 0) fprintf(stderr, "beamctl: warning: %s\n", nmsg);
  else if (nt > 0 && !o->quiet) fprintf(stderr, "beamctl: %s\n", nmsg);

  ctl_io_config_t ioc = {.url = o->url, .sensor_channel = o->sensor_ch, .cmd_channel = o->cmd_ch,
                         .status_channel = o->status_ch, .per_sample = o->per_sample, .N = g_gains.N,
                         .p = g_gains.p, .m = g_gains.m, .delta_ns = (int64_t)llround(g_gains.delta_s * 1e9),
                         .in_scale = o->in_scale, .stop_flag = &g_stop, .realtime = o->realtime,
                         .spin_ns = (int64_t)llround((o->spin_us >= 0 ? o->spin_us : o->realtime ? 0 : 20) * 1e3),
                         .latch_periods = g_gains.latch_periods};
  /* a source silent for the time that makes a period missing may come back with any count; one
     silent until FAULT (--fault-after of them) has gone away, and its start request is taken */
  const int64_t tau_ns = (int64_t)g_gains.N * ioc.delta_ns;
  ioc.silence_ns = o->realtime ? (o->rt_timeout_s > 0 ? (int64_t)llround(o->rt_timeout_s * 1e9) : tau_ns + tau_ns / 2)
                               : (int64_t)(o->timeout_s * 1e9);
  ioc.start_silence_ns = ioc.silence_ns * o->fault_after;
  /* The I/O thread is on the control path (data in, commands out): under load a normal-priority
   * I/O thread makes the loop miss periods. It (and LCM's receive thread) starts with the I/O
   * priority and the stop signals blocked: they reach this thread, whose waits they cut short. */
  S.io = sb_rt_start_io("beamctl", "control loop", o->io_priority, o->rt_priority, o->quiet, stop_set, create_io, &ioc,
                        err, errlen);
  if (!S.io) {
    fprintf(stderr, "beamctl: %s\n", err);
    return SB_EXIT_RUNTIME;
  }
  if (o->cpu >= 0) {
    if (sb_rt_set_affinity(o->cpu, msg, sizeof msg) != 0) fprintf(stderr, "beamctl: warning: %s\n", msg);
    else if (!o->quiet) fprintf(stderr, "beamctl: %s\n", msg);
  }
  if (!o->quiet)
    fprintf(stderr, "beamctl: %s: %s, n=%d m=%d p=%d N=%d tau=%g s, limit %g V, latched %s (latch_periods %d); %s "
                    "clock, %s input on %s, commands on %s\n",
            o->gains, g_gains.structure == MROF_STRUCTURE_SISO ? "SISO" : "MIMO", g_gains.n, g_gains.m, g_gains.p,
            g_gains.N, g_gains.tau_s, g_gains.voltage_limit_v,
            g_gains.latch_periods ? "one period after the boundary that follows its samples" : "at the boundary that follows its samples",
            g_gains.latch_periods, o->realtime ? "realtime" : "lockstep", o->per_sample ? "per-sample" : "batched",
            o->sensor_ch, o->cmd_ch);
  return 0;
}

/* The last word: the safe output (a lost transport: where its command ring still reaches the
 * plant). Returns whether the transport was lost. */
static bool last_word(const options_t *o) {
  ctl_out_t last;
  ctl_sup_shutdown(&g_sup, &last);
  char lost[320], why[320];
  const bool tp_lost = ctl_io_lost(S.io, lost, sizeof lost);
  if (tp_lost) fprintf(stderr, "beamctl: transport lost: %s\n", lost);
  if (!tp_lost || ctl_io_cmd_usable(S.io, why, sizeof why)) {
    ctl_io_push_output(S.io, &last);
    if (tp_lost) fprintf(stderr, "beamctl: published the safe output (%g V, SAFE and SHUTDOWN) for period %lld on the "
                                 "plant's behalf before exiting\n", o->safe_v, (long long)last.period);
  } else {
    fprintf(stderr, "beamctl: the safe output could not be published: %s; the plant goes to 0 V on its own (it sees "
                    "the same loss, or its watchdog)\n", why);
  }
  return tp_lost;
}

/* --latency-report: the wake-up latency of the periods with data and of the timed-out waits, and
 * the commands' slack (stdout). */
static void latency_report(const options_t *o, const ctl_io_counters_t *c) {
  const lat_hist_t *h = &g_lat_data;
  if (h->count > 0)
    printf("wake-up latency over %lld periods [us] (data arrival to compute start): p50 %.1f p90 %.1f p99 %.1f "
           "p99.9 %.1f max %.1f\n", (long long)h->count, lat_percentile_us(h, 0.5), lat_percentile_us(h, 0.9),
           lat_percentile_us(h, 0.99), lat_percentile_us(h, 0.999), h->max_ns / 1e3);
  h = &g_lat_timeout;
  if (h->count > 0)
    printf("wake-up latency over %lld timed-out waits [us] (wake-up after the deadline, no data): p50 %.1f p90 %.1f "
           "p99 %.1f p99.9 %.1f max %.1f; wake-ups skipped (a period or more late) %lld\n", (long long)h->count,
           lat_percentile_us(h, 0.5), lat_percentile_us(h, 0.9), lat_percentile_us(h, 0.99),
           lat_percentile_us(h, 0.999), h->max_ns / 1e3, (long long)g_sup.skipped);
  if (c->slack_count > 0)
    printf("slack over %lld commands [us] (%s): median %.1f, 10%% below %.1f, 1%% below %.1f, min %.1f; "
           "late commands (slack < 0) %lld\n", (long long)c->slack_count,
           o->source_monotonic && g_sup.clock_implausible < c->slack_count ? "to the source's period boundary"
                                                                      : "estimated: Delta - (publish - arrival)",
           ctl_io_slack_percentile_us(S.io, 0.5), ctl_io_slack_percentile_us(S.io, 0.1),
           ctl_io_slack_percentile_us(S.io, 0.01), c->slack_min_ns / 1e3, (long long)c->late);
}

/* The end-of-run lines on stderr: timing, then every count of the run. */
static void summary(const options_t *o, const ctl_io_counters_t *c) {
  fprintf(stderr, "beamctl: timing: late commands %lld of %lld with a deadline, slack min %.1f us; echo mismatches %lld",
          (long long)c->late, (long long)c->slack_count, c->slack_count > 0 ? c->slack_min_ns / 1e3 : NAN,
          (long long)g_sup.echo_mismatch);
  if (o->source_monotonic && g_sup.clock_implausible > 0)
    fprintf(stderr, "; %lld periods with a source time over 1 s from the arrival (not this host's CLOCK_MONOTONIC: "
                    "slack estimated)", (long long)g_sup.clock_implausible);
  fprintf(stderr, "\n");
  fprintf(stderr,
          "beamctl: stopped after %lld periods: %llu rejected by the law, %lld missed, %llu saturated, %lld faults; "
          "stale periods %lld; messages rejected %lld (of a source with another timing contract %lld), lost %lld, "
          "samples dropped %lld, duplicate %lld, stale %lld; "
          "periods with differing echoes %lld; periods with conflicting duplicate samples %lld; start requests ignored "
          "(a run in progress) %lld; periods dropped as a backlog %lld; overflow in %lld out %lld\n",
          (long long)g_sup.periods, (unsigned long long)g_sup.law.rejected_count, (long long)g_sup.missed,
          (unsigned long long)g_sup.law.saturated_count, (long long)g_sup.faults, (long long)ctl_sat_add(g_sup.stale, c->stale_periods), (long long)c->rejected_msgs,
          (long long)c->contract_rejected, (long long)c->lost_messages, (long long)c->dropped_samples, (long long)c->duplicate_samples,
          (long long)c->stale_samples, (long long)c->echo_rejected, (long long)c->conflict_rejected,
          (long long)c->start_ignored, (long long)ctl_sat_add(g_sup.backlog, c->backlog_dropped), (long long)c->input_overflow,
          (long long)c->output_overflow);
}

int main(int argc, char **argv) {
  int rc = parse_options(argc, argv, &S.opt);
  if (rc) return rc;
  const options_t *o = &S.opt;
  char err[512];
  /* Every catchable signal that would end the process stops the loop instead, so that the safe
   * output with SHUTDOWN is the last command (a SIGHUP once killed beamctl with -200 V as its last
   * command; one during start-up ends the run right after its first word); SIGPIPE is ignored,
   * from here on: a message to a closed stderr must not kill beamctl either. */
  sigset_t stop_set;
  if (sb_rt_catch_stop_signals(on_signal, &stop_set, err, sizeof err) != 0) {
    fprintf(stderr, "beamctl: %s\n", err);
    return SB_EXIT_RUNTIME;
  }
  const sb_tp_channel_opt_t ch[] = {
      {"--sensor-channel", o->sensor_ch, 0}, {"--cmd-channel", o->cmd_ch, 0}, {"--status-channel", o->status_ch, 1}};
  if (!sb_tp_check_channels(ch, 3, err, sizeof err)) {
    fprintf(stderr, "beamctl: %s\n", err);
    return SB_EXIT_USAGE;
  }
  if (!sb_tp_valid_url(o->url, err, sizeof err)) {
    fprintf(stderr, "beamctl: --url: %s\n", err);
    return SB_EXIT_USAGE;
  }
  if (!o->quiet)
    sb_tp_warn_udpm("beamctl", "--url", o->url, "commands leave this host and sensor data is accepted from the network");
  if ((rc = load_table(o, err, sizeof err)) != 0) return rc;
  if ((rc = start_io(o, &stop_set, err, sizeof err)) != 0) return rc;

  char nmsg[320];
  snprintf(nmsg, sizeof nmsg, "waiting for data on %s (%s clock)", o->sensor_ch, o->realtime ? "realtime" : "lockstep");
  ctl_notify_ready(nmsg);
  if (o->realtime) run_realtime();
  else run_lockstep();
  snprintf(nmsg, sizeof nmsg, "stopping after %lld periods: the safe output last", (long long)g_sup.periods);
  ctl_notify_stopping(nmsg);

  const bool tp_lost = last_word(o);
  ctl_io_stop(S.io); /* everything published: the counters and the slack are final */
  ctl_io_counters_t c;
  ctl_io_get_counters(S.io, &c);
  if (o->latency_report) latency_report(o, &c);
  ctl_io_destroy(S.io);
  if (!o->quiet) summary(o, &c);
  if (tp_lost) return SB_EXIT_RUNTIME;
  const int sig = g_signal;
  if (sig && !sb_rt_stop_request(sig)) { /* not a stop request: the status says what ended the run */
    fprintf(stderr, "beamctl: stopped by signal %d (%s), the safe output published; exit status %d\n", sig,
            strsignal(sig), 128 + sig);
    return 128 + sig;
  }
  if (sig && !o->quiet) fprintf(stderr, "beamctl: stopped by signal %d (%s)\n", sig, strsignal(sig));
  return 0;
}
