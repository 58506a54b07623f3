"""Flag and state constants of the messages, as the report reads them from beamlog's CSV files.

They mirror the constants of lcmtypes/*.lcm (tests/python checks them against the generated
smartbeam.lcmtypes), kept here so that the report runs from the source tree, without the build."""


# actuator_cmd_t / controller_status_t flags
FLAG_SAFE, FLAG_SATURATED, FLAG_FAULT, FLAG_REACHING, FLAG_SHUTDOWN, FLAG_REJECTED = 1, 2, 4, 8, 16, 32
# plant_truth_t flags
TRUTH_NO_COMMAND, TRUTH_CLAMPED, TRUTH_STOPPED, TRUTH_WATCHDOG, TRUTH_LATE = 1, 2, 4, 8, 16
STATE_RUNNING = 1
