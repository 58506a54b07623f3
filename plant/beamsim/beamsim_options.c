/* beamsim_options.c - the command line: usage, options, their values (beamsim.h). */
#define _GNU_SOURCE
#include "beamsim.h"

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
          "      --latch-periods L     the timing contract: the command answering the data of period k is\n"
          "                            latched at (k + 1 + L) tau, L = 0 or 1; commands made for the other\n"
          "                            contract are refused (default: the model's gain table's\n"
          "                            controller.latch_periods)\n"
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


/* 0 ok, SB_EXIT_USAGE on a malformed command line (message printed). */
int beamsim_parse_options(int argc, char **argv, options_t *o) {
  *o = (options_t){.url = SB_TP_DEFAULT_URL, .cmd_ch = "BEAM_CMD", .truth_ch = "BEAM_TRUTH", .duration_s = 1.0,
                   .cmd_timeout_s = 0.25, .start_timeout_s = 10, .retries = 3, .gone_after = 5, .watchdog = 2,
                   .pub_gap_us = 50, .spin_us = 20, .io_priority = -1,
                   .limit_v = INFINITY, .seed = 1, .csv_every = 1};
  plant_sim_config_default(&o->sim);
  plant_dist_config_default(&o->dist);
  o->daq = (plant_daq_config_t){.noise_v = 0, .adc_bits = 0, .adc_range_v = PLANT_ADC_DEFAULT_RANGE_V};
  enum { O_EXPECT = 256, O_MODEL, O_INTEG, O_RTOL, O_ATOL, O_HMAX, O_DUR, O_DIST, O_DAMP, O_DSTART, O_DDUR, O_DFREQ,
         O_DBW, O_SEED, O_NOISE, O_BITS, O_RANGE, O_LIMIT, O_CLOCK, O_OPEN, O_OUTPUT, O_SENS, O_CMD, O_TRUTH, O_CTO,
         O_RETRIES, O_GONE, O_STO, O_WDOG, O_GAP, O_CSV, O_CSVE, O_CDELAY, O_LATCH, O_PRIO, O_IOPRIO, O_MLOCK, O_SPIN, O_SLACKREP, O_VERSION };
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
      {"cmd-delay", required_argument, 0, O_CDELAY}, {"latch-periods", required_argument, 0, O_LATCH},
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
      return SB_EXIT_USAGE;                                                                          \
    }                                                                                             \
    dst = d;                                                                                      \
  } while (0)
#define INT(dst)                                                                                  \
  do {                                                                                            \
    if (sb_parse_long(optarg, &l) || l < -1000000000L || l > 1000000000L) {                          \
      fprintf(stderr, "beamsim: --%s %s: not an integer\n", lo[idx].name, optarg);                \
      return SB_EXIT_USAGE;                                                                          \
    }                                                                                             \
    dst = l;                                                                                      \
  } while (0)
#define WORD(a, va, b, vb, dst)                                                                   \
  do {                                                                                            \
    if (!strcmp(optarg, a)) dst = va;                                                             \
    else if (!strcmp(optarg, b)) dst = vb;                                                        \
    else {                                                                                        \
      fprintf(stderr, "beamsim: --%s %s: expected %s or %s\n", lo[idx].name, optarg, a, b);        \
      return SB_EXIT_USAGE;                                                                          \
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
          return SB_EXIT_USAGE;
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
          return SB_EXIT_USAGE;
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
      case O_LATCH: INT(o->latch_periods); o->latch_given = true; break;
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
      case 'h': usage(stdout); exit(SB_EXIT_OK);
      case O_VERSION: printf("beamsim (smartbeam) %s\n%s\n", SMARTBEAM_VERSION, SMARTBEAM_VERSION_COMMIT_LINE); exit(SB_EXIT_OK);
      default: fprintf(stderr, "beamsim: see --help\n"); return SB_EXIT_USAGE;
    }
  }
#undef NUM
#undef INT
#undef WORD
  if (optind < argc) {
    fprintf(stderr, "beamsim: unexpected argument \"%s\" (the model is given with --model-file)\n", argv[optind]);
    return SB_EXIT_USAGE;
  }
  if (!o->model_file) {
    fprintf(stderr, "beamsim: --model-file MODEL.json is required (see --help)\n");
    return SB_EXIT_USAGE;
  }
  if (!o->sensor_ch) o->sensor_ch = o->per_sample ? "BEAM_SAMPLES" : "BEAM_SENSORS";
  if (!o->dist_duration_given) o->dist.duration_s = o->dist.kind == PLANT_DIST_PULSE ? PLANT_DIST_DEFAULT_PULSE_S : INFINITY;
  o->dist.seed = o->daq.seed = o->seed;
  return 0;
}

/* Values that do not need the model. 0 ok, SB_EXIT_REFUSED with a message. */
int beamsim_check_values(const options_t *o) {
#define BAD(...)                                 \
  do {                                           \
    fprintf(stderr, "beamsim: " __VA_ARGS__);    \
    fputc('\n', stderr);                         \
    return SB_EXIT_REFUSED;                           \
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
  if (o->latch_given && (o->latch_periods < 0 || o->latch_periods > 1))
    BAD("--latch-periods %d: expected 0 (latched at the boundary after the data) or 1 (a period later)",
        o->latch_periods);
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
