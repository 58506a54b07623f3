/*
 * beamlog's CSV columns: an LCM log written here with one message of every type (a start
 * request, a sensor batch, a sensor sample, two truths, a controller status, a command), each
 * field a distinct, exactly printable value, converted by the beamlog binary; every CSV must be
 * exactly the expected text: the columns in their order, the sensor echo (applied_period,
 * applied_flags, applied_u*) on every sample row, the truth's applied_period, cmd_margin_ns and state,
 * the status's slack_ns, late and echo_mismatch.
 * usage: test_beamlog BEAMLOG
 */
#define _GNU_SOURCE
#include <lcm/eventlog.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_controller_status_t.h"
#include "smartbeam/lcmtypes/smartbeam_plant_truth_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_sample_t.h"

static const char *beamlog;
static char work[] = "/tmp/smartbeam-test-beamlog.XXXXXX";
static lcm_eventlog_t *lg;
static int64_t evnum;
static unsigned char buf[65536];

static void write_event(const char *channel, int64_t utime, int len) {
  assert_true(len > 0);
  lcm_eventlog_event_t ev = {.eventnum = evnum++, .timestamp = utime, .channellen = (int32_t)strlen(channel),
                             .datalen = len, .channel = (char *)channel, .data = buf};
  assert_int_equal(lcm_eventlog_write_event(lg, &ev), 0);
}

static char *slurp(const char *name) {
  char path[512];
  snprintf(path, sizeof path, "%s/csv/%s", work, name);
  FILE *f = fopen(path, "r");
  if (!f) fail_msg("%s was not written", path);
  static char text[8192];
  const size_t n = fread(text, 1, sizeof text - 1, f);
  text[n] = 0;
  fclose(f);
  return text;
}

static void test_columns(void **state) {
  (void)state;
  char path[512];
  snprintf(path, sizeof path, "%s/run.lcmlog", work);
  lg = lcm_eventlog_create(path, "w");
  assert_non_null(lg);

  double none[1] = {0};
  smartbeam_sensor_batch_t start = {.schema = SMARTBEAM_SENSOR_BATCH_T_SCHEMA, .utime = 1, .period = -1,
                                    .dt_ns = 100000, .volts = none, .applied_period = -1, .applied_volts = none};
  write_event("BEAM_SENSORS", 1000, smartbeam_sensor_batch_t_encode(buf, 0, sizeof buf, &start));

  double y[4] = {1.5, -2.25, 0.375, 0.0625}, held[2] = {200, -0.125};
  smartbeam_sensor_batch_t b = {.schema = SMARTBEAM_SENSOR_BATCH_T_SCHEMA, .utime = 2, .period = 5, .first_sample = 10,
                                .t0_ns = 5000000, .dt_ns = 100000, .nsamples = 2, .nchannels = 2, .nvalues = 4,
                                .volts = y, .applied_period = 4,
                                .applied_flags = SMARTBEAM_SENSOR_BATCH_T_APPLIED_HELD | SMARTBEAM_SENSOR_BATCH_T_APPLIED_CLAMPED,
                                .nactuators = 2, .applied_volts = held};
  write_event("BEAM_SENSORS", 2000, smartbeam_sensor_batch_t_encode(buf, 0, sizeof buf, &b));

  double ys[2] = {0.5, -0.5}, zero[2] = {0, 0};
  smartbeam_sensor_sample_t s = {.schema = SMARTBEAM_SENSOR_SAMPLE_T_SCHEMA, .utime = 3, .sample = 11,
                                 .t_ns = 5100000, .nchannels = 2, .volts = ys, .applied_period = -1,
                                 .applied_flags = SMARTBEAM_SENSOR_BATCH_T_APPLIED_WATCHDOG, .nactuators = 2,
                                 .applied_volts = zero};
  write_event("BEAM_SAMPLES", 3000, smartbeam_sensor_sample_t_encode(buf, 0, sizeof buf, &s));

  double x[2] = {1, 2}, u6[2] = {7.5, -8};
  smartbeam_plant_truth_t t = {.schema = SMARTBEAM_PLANT_TRUTH_T_SCHEMA, .utime = 4, .period = 5, .t = 0.006,
                               .tip_w = 0.25, .tip_v = -0.5, .force = 10,
                               .flags = SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND | SMARTBEAM_PLANT_TRUTH_T_FLAG_LATE,
                               .m = 2, .applied_volts = held, .applied_period = 4, .cmd_margin_ns = 0, .nstates = 2,
                               .state = x};
  write_event("BEAM_TRUTH", 4000, smartbeam_plant_truth_t_encode(buf, 0, sizeof buf, &t));
  t.period = 6;
  t.t = 0.007;
  t.flags = 0;
  t.applied_volts = u6;
  t.applied_period = 6;
  t.cmd_margin_ns = 73125;
  write_event("BEAM_TRUTH", 5000, smartbeam_plant_truth_t_encode(buf, 0, sizeof buf, &t));

  double S[2] = {0.5, 1}, Sd[2] = {0, 0.25}, band[2] = {2, 4}, dem[2] = {300, -1.5};
  int32_t ns[2] = {3, 3};
  smartbeam_controller_status_t st = {
      .schema = SMARTBEAM_CONTROLLER_STATUS_T_SCHEMA, .utime = 6, .period = 7, .state = 1, .flags = 2, .m = 2,
      .sliding = S, .sd = Sd, .band = band, .n_star = ns, .demanded_volts = dem, .periods = 8, .rejected = 1,
      .missed = 2, .saturated = 3, .faults = 0, .dropped_samples = 4, .duplicate_samples = 5, .lost_messages = 6,
      .wake_latency_ns = 1234, .compute_ns = 5678, .slack_ns = -4200, .late = 9, .echo_mismatch = 10};
  write_event("BEAM_CTRL_STATUS", 6000, smartbeam_controller_status_t_encode(buf, 0, sizeof buf, &st));

  smartbeam_actuator_cmd_t c = {.schema = SMARTBEAM_ACTUATOR_CMD_T_SCHEMA, .utime = 7, .source = -1, .period = 7,
                                .answers = 6, .flags = 2, .nchannels = 2, .volts = u6};
  write_event("BEAM_CMD", 7000, smartbeam_actuator_cmd_t_encode(buf, 0, sizeof buf, &c));
  lcm_eventlog_destroy(lg);

  char cmd[2048];
  snprintf(cmd, sizeof cmd, "'%s' '%s/run.lcmlog' --out '%s/csv' > /dev/null", beamlog, work, work);
  assert_int_equal(system(cmd), 0);

  assert_string_equal(slurp("BEAM_SENSORS.csv"),
                      "log_utime,period,sample,t_s,y0,y1,applied_period,applied_flags,applied_u0,applied_u1\n"
                      "2000,5,10,0.005000000,1.5,-2.25,4,5,200,-0.125\n"
                      "2000,5,11,0.005100000,0.375,0.0625,4,5,200,-0.125\n");
  assert_string_equal(slurp("BEAM_SAMPLES.csv"),
                      "log_utime,sample,t_s,y0,y1,applied_period,applied_flags,applied_u0,applied_u1\n"
                      "3000,11,0.005100000,0.5,-0.5,-1,2,0,0\n");
  assert_string_equal(slurp("BEAM_TRUTH.csv"),
                      "log_utime,period,t_s,tip_w_m,tip_v_m_s,force_n,flags,u0,u1,applied_period,cmd_margin_ns,x0,x1\n"
                      "4000,5,0.006000000,0.25,-0.5,10,17,200,-0.125,4,0,1,2\n"
                      "5000,6,0.007000000,0.25,-0.5,10,0,7.5,-8,6,73125,1,2\n");
  assert_string_equal(slurp("BEAM_CTRL_STATUS.csv"),
                      "log_utime,period,state,flags,S0,S1,Sd0,Sd1,band0,band1,demanded0,demanded1,periods,rejected,"
                      "missed,saturated,faults,dropped_samples,duplicate_samples,lost_messages,wake_latency_ns,"
                      "compute_ns,slack_ns,late,echo_mismatch\n"
                      "6000,7,1,2,0.5,1,0,0.25,2,4,300,-1.5,8,1,2,3,0,4,5,6,1234,5678,-4200,9,10\n");
  assert_string_equal(slurp("BEAM_CMD.csv"), "log_utime,utime,period,answers,flags,source,u0,u1\n7000,7,7,6,2,18446744073709551615,7.5,-8\n");
  const char *sum = slurp("summary.json");
  assert_non_null(strstr(sum, "\"BEAM_SENSORS\": {\"type\": \"sensor_batch_t\", \"messages\": 2, \"undecodable\": 0"));
  assert_non_null(strstr(sum, "\"BEAM_TRUTH\": {\"type\": \"plant_truth_t\", \"messages\": 2, \"undecodable\": 0, "
                              "\"period_gaps\": 0, \"period_repeats\": 0}"));
}

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: test_beamlog BEAMLOG\n");
    return 2;
  }
  beamlog = argv[1];
  if (!mkdtemp(work)) return 2;
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_columns)};
  const int rc = cmocka_run_group_tests(tests, NULL, NULL);
  char cmd[600];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", work);
  if (system(cmd) != 0) fprintf(stderr, "test_beamlog: could not remove %s\n", work);
  return rc;
}
