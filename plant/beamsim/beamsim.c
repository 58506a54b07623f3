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
 * by another catchable signal n (SIGUSR1, SIGALRM, ...: sb_rt.h). SIGPIPE is ignored.
 */
#define _GNU_SOURCE
#include "beamsim.h"

atomic_int beamsim_stop = 0; /* the handler's and the I/O thread's (a lost transport): a lock-free atomic */
volatile sig_atomic_t beamsim_signal = 0; /* the first signal that stopped the run */
static void on_signal(int sig) {
  if (!beamsim_signal) beamsim_signal = sig;
  beamsim_stop = 1;
}

/* The I/O side's constructor, as sb_rt_start_io calls it. */
static void *create_io(void *cfg, char *err, size_t errlen) { return beamsim_io_create((beamsim_io_config_t *)cfg, err, errlen); }

/* ---- the run ---- */

/* --slack-report: the slack of a command, the boundary of the period it names minus its arrival
 * (negative: late), binned (floor to 1 us). */
void beamsim_note_slack(run_t *R, int64_t slack_ns) {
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
  const beamsim_latch_counts_t *n_ = &R->L.n;
  const uint64_t f = atomic_load(&n_->foreign_source), own = atomic_load(&n_->owner);
  if (f && atomic_exchange(&R->warned_foreign, f) != f)
    fprintf(stderr, "beamsim: warning: %s: commands from a second source %016" PRIx64 " while source %016" PRIx64
                    " owns the channel: refused (one controller per command channel; is another beamctl "
                    "publishing on it?)\n", R->o->cmd_ch, f, atomic_load(&n_->foreign_owner));
  if (atomic_load(&n_->contract) > 0 && !atomic_exchange(&R->warned_contract, 1)) {
    const int lead = atomic_load(&n_->contract_lead);
    fprintf(stderr, "beamsim: warning: %s: refusing commands that answer the data of %d period(s) before the period "
                    "they name, from a controller whose table was made for latch_periods = %d; this plant latches "
                    "with latch_periods = %d (%s): regenerate the table with control.latch_periods = %d, or run "
                    "beamsim with --latch-periods %d\n",
            R->o->cmd_ch, lead, lead - 1, R->latch_periods,
            R->o->latch_given ? "--latch-periods" : "the model's gain table", R->latch_periods, lead - 1);
  }
  const int64_t n = atomic_load(&n_->owners), seen = atomic_exchange(&R->seen_owners, n);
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
  const double wall = (sb_rt_now_ns() - R->wall_start) * 1e-9, t = (double)k * R->tau;
  if (k == 0 && !R->o->open_loop && !R->o->csv && !R->o->realtime) {
    fprintf(stderr, "beamsim: waiting for the controller: start request on %s, answer expected on %s (%.0f s of %g s)\n",
            R->o->sensor_ch, R->o->cmd_ch, wall, R->o->start_timeout_s);
    return;
  }
  fprintf(stderr,
          "beamsim: t = %.3f s of %.3f s (%.0f%%), %.2f sim s per wall s; commands %" PRId64 ", no-command %" PRId64
          ", stale %" PRId64 ", clamped %" PRId64 "%s",
          t, (double)R->periods * R->tau, 100.0 * (double)k / (double)R->periods, wall > 0 ? t / wall : 0.0,
          atomic_load(&R->L.n.commands), atomic_load(&R->L.n.no_command), atomic_load(&R->L.n.stale),
          atomic_load(&R->L.n.clamped), R->o->realtime ? "" : "\n");
  if (R->o->realtime) /* periods whose simulation ended more than tau/2 late: the plant cannot keep up */
    fprintf(stderr, ", overruns %" PRId64 "\n", atomic_load(&R->overruns));
}

void beamsim_latch_setup(run_t *R, bool early_shutdown) {
  const beamsim_latch_cfg_t cfg = {.m = R->m, .limit_v = R->limit, .watchdog = R->o->watchdog,
                                   .latch_periods = R->latch_periods, .owner_silence_ns = OWNER_SILENCE_NS,
                                   .early_shutdown = early_shutdown};
  beamsim_latch_init(&R->L, &cfg);
}

/* One sub-interval: sample (with DAQ effects) into row jj of the period, then advance; the tip at the
 * sample instant into the period's fine-grid tip. */
static int sub_step(run_t *R, int64_t jg, int jj, const double *u) {
  double *y = R->y + (size_t)jj * R->p;
  if (R->tip_w) plant_sim_tip(R->sim, &R->tip_w[jj], &R->tip_v[jj]);
  if (plant_sim_step(R->sim, u, plant_dist_force(&R->dist, jg), y)) return -1;
  const int clip = plant_daq_sample(&R->o->daq, jg, y, R->p);
  if (clip) atomic_fetch_add(&R->adc_clipped, clip);
  return 0;
}

static int sim_failed(run_t *R) {
  fprintf(stderr, "beamsim: simulation failed at t = %.6f s: %s\n", plant_sim_time(R->sim), plant_sim_error(R->sim));
  return SB_EXIT_RUNTIME;
}

/* Simulates period k: over the first cmd_delay_subs sub-intervals the previous period's voltages
 * (--cmd-delay), then the ones latched for period k. */
int beamsim_sim_period(run_t *R, int64_t k, const double *u_prev, const double *u) {
  for (int jj = 0; jj < R->N; ++jj)
    if (sub_step(R, k * R->N + jj, jj, jj < R->cmd_delay_subs ? u_prev : u)) return sim_failed(R);
  return 0;
}

/* Offline: open loop, no bus, CSV rows of the state before each (K-th) sub-interval. */
static int run_csv(run_t *R) {
  const options_t *o = R->o;
  const bool to_stdout = !strcmp(o->csv, "-");
  FILE *f = to_stdout ? stdout : fopen(o->csv, "w");
  if (!f) {
    fprintf(stderr, "beamsim: cannot write %s: %s\n", o->csv, strerror(errno));
    return SB_EXIT_RUNTIME;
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
  int64_t next_report = sb_rt_now_ns() + 1000000000;
  int rc = SB_EXIT_OK;
  for (int64_t j = 0; j < total && !beamsim_stop; ++j) {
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
    if (!o->quiet && sb_rt_now_ns() >= next_report) {
      progress_tick(R);
      next_report = sb_rt_now_ns() + 1000000000;
    }
  }
  const bool werr = ferror(f) != 0;
  if ((!to_stdout && fclose(f) != 0) || werr || (to_stdout && fflush(f) != 0)) {
    fprintf(stderr, "beamsim: writing %s failed: %s\n", o->csv, strerror(errno));
    return SB_EXIT_RUNTIME;
  }
  return rc;
}

/* The run's state from the model and the options, with their checks: SB_EXIT_OK, or the exit status
 * of a refusal (said on stderr). */
static int set_up(run_t *R, const options_t *o, plant_model_t *md, char *err, size_t errlen) {
  R->o = o;
  R->md = md;
  R->ch_truth = -1;
  R->m = md->m;
  R->p = md->p;
  R->N = md->N;
  R->tau = md->tau_s;
  R->delta = md->delta_s;
  R->tau_ns = llround(md->tau_s * 1e9);
  R->delta_ns = llround(md->delta_s * 1e9);
  R->periods = (int64_t)ceil(o->duration_s / md->tau_s - 1e-9);
  R->limit = o->limit_given ? o->limit_v : md->voltage_limit_v;
  R->per_sample = o->per_sample;
  R->publish_wait_ns = o->realtime ? 0 : LOCKSTEP_PUBLISH_WAIT_NS;
  if (plant_dist_init(&R->dist, &o->dist, md->delta_s, err, errlen) != 0) {
    fprintf(stderr, "beamsim: refusing to start: %s\n", err);
    return SB_EXIT_REFUSED;
  }
  if (R->periods < 1) R->periods = 1;
  const double q = o->cmd_delay_s / md->delta_s;
  R->cmd_delay_subs = (int)llround(q);
  if (fabs(q - R->cmd_delay_subs) > 1e-6 || R->cmd_delay_subs >= R->N) {
    fprintf(stderr, "beamsim: --cmd-delay %g: expected a whole number of sub-intervals Delta = %g s below tau = %g s "
                    "(0, %g, ..., %g)\n", o->cmd_delay_s, md->delta_s, md->tau_s, md->delta_s, (R->N - 1) * md->delta_s);
    return SB_EXIT_REFUSED;
  }
  if (o->sim.kind == PLANT_FULL && !md->full_written) {
    fprintf(stderr, "beamsim: refusing to start: --model full: %s has no full matrices (%s); use --model reduced\n",
            md->name, md->full_reason);
    return SB_EXIT_REFUSED;
  }
  if (o->sim.kind == PLANT_FULL && o->sim.integrator == PLANT_ZOH && !md->full_zoh) {
    fprintf(stderr, "beamsim: refusing to start: --model full --integrator zoh: %s has no full.zoh (beamgen writes it "
                    "only with all frequencies); use --integrator cvode\n", md->name);
    return SB_EXIT_REFUSED;
  }
  R->sim = plant_sim_create(md, &o->sim, err, errlen);
  if (!R->sim) {
    fprintf(stderr, "beamsim: %s\n", err);
    return SB_EXIT_RUNTIME;
  }
  R->nx = (int)plant_sim_nstates(R->sim);
  R->latch_periods = o->latch_given ? o->latch_periods : md->latch_periods;
  R->y = calloc((size_t)R->N * R->p, sizeof(double));
  R->y_prev = calloc((size_t)R->N * R->p, sizeof(double));
  R->tip_w = calloc((size_t)R->N, sizeof(double));
  R->tip_v = calloc((size_t)R->N, sizeof(double));
  if (!R->y || !R->y_prev || !R->tip_w || !R->tip_v) {
    fprintf(stderr, "beamsim: out of memory\n");
    return SB_EXIT_RUNTIME;
  }
  return SB_EXIT_OK;
}

/* The run on the bus: the encode buffer for the largest message, the I/O side (its thread, with the
 * real-time set-up), the start line, the lockstep or realtime loop, and the last word (the
 * actuators at 0 V, STOPPED). Returns the exit status. */
static int run_bus(run_t *R, const sigset_t *stop_set, char *err, size_t errlen) {
  const options_t *o = R->o;
  const plant_model_t *md = R->md;
  /* the largest message: the batch, N samples, or the truth */
  smartbeam_sensor_batch_t b = {.nvalues = R->N * R->p, .volts = R->y, .nactuators = (int16_t)R->m};
  smartbeam_plant_truth_t t = {.m = (int16_t)R->m, .nstates = (int16_t)R->nx, .ntip = (int16_t)R->N};
  smartbeam_sensor_sample_t s = {.nchannels = (int16_t)R->p, .nactuators = (int16_t)R->m};
  size_t cap = (size_t)smartbeam_sensor_batch_t_encoded_size(&b);
  const size_t ts = (size_t)smartbeam_plant_truth_t_encoded_size(&t), ss = (size_t)smartbeam_sensor_sample_t_encoded_size(&s);
  if (ts > cap) cap = ts;
  if (ss > cap) cap = ss;
  R->enc_cap = cap + 64;
  R->enc = malloc(R->enc_cap);
  if (o->slack_report) R->margin_hist = calloc(MARGIN_BINS, sizeof *R->margin_hist);
  if (!R->enc || (o->slack_report && !R->margin_hist)) {
    fprintf(stderr, "beamsim: out of memory\n");
    return SB_EXIT_RUNTIME;
  }
  /* realtime: the loop publishes itself (no hand-off to the I/O thread on the way to the bus);
     lockstep over shm:// without pacing: it publishes and receives itself (a period costs the
     two wake-ups of the round trip, or none when the answer comes within --spin-us) */
  const bool direct_ls = !o->realtime && !o->open_loop && o->pub_gap_us == 0 && !strncmp(o->url, "shm://", 6);
  beamsim_io_config_t ioc = {.url = o->url, .cmd_channel = o->open_loop ? "" : o->cmd_ch, .m = R->m,
                           .max_msg_bytes = R->enc_cap, .out_slots = (size_t)(4 * (R->N + 2)) + 256,
                           .min_gap_ns = o->realtime ? 0 : (int64_t)llround(o->pub_gap_us * 1e3),
                           .direct_publish = o->realtime || direct_ls, .direct_receive = direct_ls,
                           .spin_ns = (int64_t)llround(o->spin_us * 1e3), .period_ns = o->realtime ? R->tau_ns : 0,
                           .tick = progress_tick, .tick_user = R, .stop_flag = &beamsim_stop};
  /* real-time set-up, as beamctl's: stacks before any thread exists; the I/O thread (and LCM's
     receive thread, which it starts) inherit the policy this thread has while it is created */
  char msg[160];
  if (o->mlock) {
    if (sb_rt_set_thread_stack(1024 * 1024, msg, sizeof msg) != 0) fprintf(stderr, "beamsim: warning: %s\n", msg);
    if (sb_rt_lock_memory(64 * 1024, msg, sizeof msg) != 0) fprintf(stderr, "beamsim: warning: %s\n", msg);
    else if (!o->quiet) fprintf(stderr, "beamsim: %s\n", msg);
  }
  R->io = sb_rt_start_io("beamsim", "simulation loop", o->io_priority, o->rt_priority, o->quiet, stop_set, create_io,
                         &ioc, err, errlen);
  if (!R->io) {
    fprintf(stderr, "beamsim: %s\n", err);
    return SB_EXIT_RUNTIME;
  }
  R->ch_sensor = beamsim_io_add_channel(R->io, o->sensor_ch);
  if (o->truth_ch[0]) R->ch_truth = beamsim_io_add_channel(R->io, o->truth_ch);
  if (!o->quiet)
    fprintf(stderr,
            "beamsim: %s: %s model (%d states), %s; tau %g s, N = %d, %" PRId64 " periods; disturbance %s %g N; "
            "limit %g V; latching each command %s (latch_periods %d); %s clock, %s%s output on %s, commands on %s, "
            "truth on %s\n",
            md->name, plant_kind_name(o->sim.kind), R->nx, plant_integrator_name(o->sim.integrator), R->tau, R->N,
            R->periods, plant_dist_kind_name(o->dist.kind), o->dist.amplitude_n, R->limit,
            R->latch_periods ? "one period after the boundary that follows its data" : "at the boundary that follows its data",
            R->latch_periods,
            o->realtime ? "realtime" : "lockstep", o->open_loop ? "open loop, " : "",
            o->per_sample ? "per-sample" : "batched", o->sensor_ch, o->open_loop ? "(none)" : o->cmd_ch,
            o->truth_ch[0] ? o->truth_ch : "(none)");
  int rc = o->realtime ? beamsim_run_realtime(R) : beamsim_run_lockstep(R);
  /* last word, however the run ended: the actuators are left at 0 V */
  const echo_t stopped = {.applied_period = -1, .truth_flags = SMARTBEAM_PLANT_TRUTH_T_FLAG_STOPPED};
  beamsim_publish_truth(R, atomic_load(&R->k_done), &stopped);
  char lost[320];
  if (beamsim_io_lost(R->io, lost, sizeof lost)) {
    fprintf(stderr, "beamsim: transport lost: %s: stopped with the actuators at 0 V\n", lost);
    rc = SB_EXIT_RUNTIME;
  }
  return rc;
}

/* The end-of-run line: periods, wall time, the integrator's work, and on the bus what the command
 * channel and the publisher counted. */
static void report_run(const run_t *R, int rc) {
  const options_t *o = R->o;
  const double wall = (sb_rt_now_ns() - R->wall_start) * 1e-9;
  const int64_t k = atomic_load(&R->k_done);
  plant_sim_stats_t st;
  plant_sim_get_stats(R->sim, &st);
  fprintf(stderr, "beamsim: %s after %" PRId64 " of %" PRId64 " periods (%.3f s simulated) in %.3f s wall (%.2f sim s "
                  "per wall s); %s: %ld steps, %ld right-hand sides, %ld re-inits",
          beamsim_stop ? "stopped" : rc == SB_EXIT_OK ? "done" : "failed", k, R->periods, (double)k * R->tau, wall,
          wall > 0 ? (double)k * R->tau / wall : 0.0, plant_integrator_name(o->sim.integrator), st.steps, st.rhs_evals,
          st.reinits);
  if (atomic_load(&R->adc_clipped)) fprintf(stderr, "; ADC clipped %" PRId64 " values", atomic_load(&R->adc_clipped));
  if (R->io) {
    beamsim_io_counters_t ic;
    beamsim_io_get_counters(R->io, &ic);
    fprintf(stderr,
            "\nbeamsim: commands %" PRId64 ", no-command periods %" PRId64 ", stale %" PRId64 ", rejected %" PRId64
            ", clamped periods %" PRId64 ", re-published %" PRId64 ", late %" PRId64 ", outdated %" PRId64
            ", foreign %" PRId64 ", another contract %" PRId64 ", owners %" PRId64 ", overruns %" PRId64
            "; messages published %" PRId64 ", dropped %" PRId64,
            atomic_load(&R->L.n.commands), atomic_load(&R->L.n.no_command), atomic_load(&R->L.n.stale), ic.rejected,
            atomic_load(&R->L.n.clamped), atomic_load(&R->republished), atomic_load(&R->L.n.late),
            atomic_load(&R->L.n.outdated), atomic_load(&R->L.n.foreign), atomic_load(&R->L.n.contract),
            atomic_load(&R->L.n.owners), atomic_load(&R->overruns), ic.published,
            ic.out_overflow + ic.publish_errors + ic.in_overflow);
  }
  fputc('\n', stderr);
}

/* --slack-report: pQ, the slack that a fraction Q of the commands had at least (the low tail is the
 * one that matters): the (1 - Q) quantile of the margin histogram. */
static void report_slack(const run_t *R) {
  double q[3] = {0.5, 0.01, 0.001}, v[3] = {NAN, NAN, NAN};
  for (int i = 0; i < 3; ++i) {
    int64_t want = (int64_t)ceil(q[i] * (double)R->margin_count), acc = 0;
    if (want < 1) want = 1;
    for (int b = 0; b < MARGIN_BINS; ++b)
      if ((acc += R->margin_hist[b]) >= want) { v[i] = b - MARGIN_RANGE_US + 0.5; break; }
  }
  printf("deadline slack (the period's boundary minus the command's arrival) over %" PRId64 " commands [us]: p50 %.1f "
         "p99 %.1f p99.9 %.1f min %.1f; misses %" PRId64 " of %" PRId64 " periods (no command by the boundary; late %"
         PRId64 ")\n",
         R->margin_count, v[0], v[1], v[2], R->margin_min_ns / 1e3, atomic_load(&R->L.n.no_command), R->margin_expected,
         atomic_load(&R->L.n.late));
}

int main(int argc, char **argv) {
  static options_t opt;
  int rc = beamsim_parse_options(argc, argv, &opt);
  if (rc) return rc;
  const options_t *o = &opt;
  char err[1024];
  /* Every catchable signal that would end the process stops the run cleanly (sb_rt.h; no
     SA_RESTART: waits return EINTR and the loops see beamsim_stop); SIGPIPE is ignored, so a line to a
     stderr whose reader went away (the progress line) fails quietly instead of killing the
     plant. The I/O thread starts with them blocked (sb_rt_start_io), so they reach the loop. */
  sigset_t stop_set;
  if (sb_rt_catch_stop_signals(on_signal, &stop_set, err, sizeof err) != 0) {
    fprintf(stderr, "beamsim: %s\n", err);
    return SB_EXIT_RUNTIME;
  }
  if ((rc = beamsim_check_values(o)) != 0) return rc;

  plant_model_t *md = NULL;
  if (plant_model_load_file(o->model_file, o->expect, &md, err, sizeof err) != 0) {
    fprintf(stderr, "beamsim: refusing to start: %s\n", err);
    return SB_EXIT_REFUSED;
  }
  static run_t R;
  rc = set_up(&R, o, md, err, sizeof err);
  if (rc == SB_EXIT_OK) {
    R.wall_start = sb_rt_now_ns();
    if (o->csv) {
      if (!o->quiet)
        fprintf(stderr, "beamsim: %s: %s model (%d states), %s; %" PRId64 " periods of %g s, N = %d; disturbance %s; "
                        "offline open loop to %s\n", md->name, plant_kind_name(o->sim.kind), R.nx,
                plant_integrator_name(o->sim.integrator), R.periods, R.tau, R.N, plant_dist_kind_name(o->dist.kind),
                o->csv);
      rc = run_csv(&R);
    } else {
      rc = run_bus(&R, &stop_set, err, sizeof err);
    }
    if (o->csv || R.io) { /* it ran (the bus: its I/O side started) */
      if (R.io && !beamsim_io_flush(R.io, 5000000000LL))
        fprintf(stderr, "beamsim: warning: messages still queued after 5 s (the bus is blocked?)\n");
      atomic_store(&R.finished, true);
      report_sources(&R); /* a foreign source seen since the last tick */
      if (!o->quiet) report_run(&R, rc);
      if (R.margin_hist && R.margin_count > 0) report_slack(&R);
    }
  }
  beamsim_io_destroy(R.io); /* publishes what is still queued */
  plant_sim_destroy(R.sim);
  plant_model_free(md);
  free(R.y);
  free(R.y_prev);
  free(R.tip_w);
  free(R.tip_v);
  free(R.enc);
  free(R.margin_hist);
  const int sig = beamsim_signal;
  if (sig && !sb_rt_stop_request(sig)) { /* not a stop request: the status says what ended the run */
    fprintf(stderr, "beamsim: stopped by signal %d (%s); exit status %d\n", sig, strsignal(sig), 128 + sig);
    return 128 + sig;
  }
  return rc;
}
