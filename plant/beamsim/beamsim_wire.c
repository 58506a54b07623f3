/* beamsim_wire.c - the messages beamsim publishes: start request, samples, batches, truth (beamsim.h). */
#define _GNU_SOURCE
#include "beamsim.h"

static void publish(run_t *R, int ch, int len) {
  if (len > 0) beamsim_io_publish(R->io, ch, R->enc, (size_t)len, R->publish_wait_ns);
}

/* t0_ns: 0 in lockstep; in realtime the plant's period-0 time (a warm-up request: the controller
 * answers u(0) and starts its law afresh on the first data). */
void beamsim_publish_start_request(run_t *R, int64_t t0_ns) {
  smartbeam_sensor_batch_t b = {.schema = SMARTBEAM_SENSOR_BATCH_T_SCHEMA, .utime = sb_rt_utime(), .period = -1,
                                .first_sample = 0, .t0_ns = t0_ns, .dt_ns = (int32_t)R->delta_ns, .nsamples = 0,
                                .nchannels = 0, .nvalues = 0, .volts = R->y, .applied_period = -1,
                                .applied_flags = 0, .nactuators = 0, .applied_volts = R->y,
                                .latch_periods = (int8_t)R->latch_periods};
  publish(R, R->ch_sensor, smartbeam_sensor_batch_t_encode(R->enc, 0, (int)R->enc_cap, &b));
}

/* Sample j of period k (per-sample output), with the echo of what was held over the period. */
void beamsim_publish_sample(run_t *R, int64_t k, int j, const echo_t *E) {
  smartbeam_sensor_sample_t s = {.schema = SMARTBEAM_SENSOR_SAMPLE_T_SCHEMA, .utime = sb_rt_utime(),
                                 .sample = k * R->N + j, .t_ns = k * R->tau_ns + j * R->delta_ns,
                                 .nchannels = (int16_t)R->p, .volts = R->y + (size_t)j * R->p,
                                 .applied_period = E->applied_period, .applied_flags = E->applied_flags,
                                 .nactuators = (int16_t)R->m, .applied_volts = (double *)E->u,
                                 .latch_periods = (int8_t)R->latch_periods};
  publish(R, R->ch_sensor, smartbeam_sensor_sample_t_encode(R->enc, 0, (int)R->enc_cap, &s));
}

/* The batch (or the N samples) of period k, with the echo of what was held over it. */
void beamsim_publish_sensors(run_t *R, int64_t k, const echo_t *E) {
  const int N = R->N, p = R->p;
  if (!R->per_sample) {
    const int64_t ut = sb_rt_utime();
    smartbeam_sensor_batch_t b = {.schema = SMARTBEAM_SENSOR_BATCH_T_SCHEMA, .utime = ut, .period = k,
                                  .first_sample = k * N, .t0_ns = k * R->tau_ns, .dt_ns = (int32_t)R->delta_ns,
                                  .nsamples = (int16_t)N, .nchannels = (int16_t)p, .nvalues = N * p, .volts = R->y,
                                  .applied_period = E->applied_period, .applied_flags = E->applied_flags,
                                  .nactuators = (int16_t)R->m, .applied_volts = (double *)E->u,
                                 .latch_periods = (int8_t)R->latch_periods};
    publish(R, R->ch_sensor, smartbeam_sensor_batch_t_encode(R->enc, 0, (int)R->enc_cap, &b));
    return;
  }
  for (int j = 0; j < N; ++j) beamsim_publish_sample(R, k, j, E);
}

/* The truth of period k from the simulator's current state (at (k+1) tau). */
void beamsim_publish_truth(run_t *R, int64_t k, const echo_t *E) {
  if (R->ch_truth < 0) return;
  double w, v;
  plant_sim_tip(R->sim, &w, &v);
  smartbeam_plant_truth_t t = {.schema = SMARTBEAM_PLANT_TRUTH_T_SCHEMA, .utime = sb_rt_utime(), .period = k,
                               .t = (double)(k + 1) * R->tau, .tip_w = w, .tip_v = v,
                               .force = plant_dist_mean(&R->dist, k * R->N, R->N), .flags = E->truth_flags,
                               .m = (int16_t)R->m, .applied_volts = (double *)E->u,
                               .applied_period = E->applied_period, .cmd_margin_ns = E->margin_ns,
                               .nstates = (int16_t)R->nx, .state = (double *)plant_sim_state(R->sim),
                               .tip_dt_ns = (int32_t)R->delta_ns, .ntip = (int16_t)R->N, .tip_w_fine = R->tip_w,
                               .tip_v_fine = R->tip_v};
  publish(R, R->ch_truth, smartbeam_plant_truth_t_encode(R->enc, 0, (int)R->enc_cap, &t));
}
