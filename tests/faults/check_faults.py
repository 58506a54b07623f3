#!/usr/bin/python3
"""Checks a fault run recorded by test_kill.sh (beamlog CSVs) against what issue 7 asks for.

usage: check_faults.py plant|plant_lockstep|ctl CSV_DIR GAINS_JSON

plant: beamsim was killed (-9) mid-run and started again.
  - the controller's first safe output comes within 3 of its periods after the last sensor data
    (counted in commands it published, and in log time), FAULT is flagged and reported in the
    status, and it keeps publishing (the safe output) while the plant is away;
  - when the plant returns (its period count restarts), the law runs again within 3 periods,
    with a fresh reaching phase (FLAG_REACHING);
plant_lockstep: the same with beamctl on the lockstep clock (--timeout 1.5 periods): it answers
  the silence with one safe output per timeout, so it keeps publishing at 1/1.5 of the rate;
ctl: beamctl was killed (-9) mid-run and started again.
  - the plant applies 0 V within its watchdog (2 periods) + 1 of the last command, flags the
    periods NO_COMMAND, and applies the new controller's commands within 3 periods of the first;
both: after SIGTERM the last command is the safe output (0 V, SAFE | SHUTDOWN) and the plant's
last message says it stopped with its actuators at 0 V (FLAG_STOPPED).
Every figure is printed; exit status 1 on any failed check.
"""
import csv
import json
import os
import sys

SAFE, FAULT, REACHING, SHUTDOWN = 1, 4, 8, 16
NO_COMMAND, STOPPED = 1, 4
STATE_FAULT = 2

failures = []


def check(ok, what):
    print(("  ok    " if ok else "  FAIL  ") + what)
    if not ok:
        failures.append(what)


def load(path):
    """The rows of a beamlog CSV as numbers (the 64-bit command source id exactly, as an int)."""
    with open(path, newline="") as f:
        return [{k: (int(v) if k == "source" else float(v)) for k, v in row.items()} for row in csv.DictReader(f)]


def volts(row):
    """The voltage columns u0, u1, ... of a row, in channel order."""
    return tuple(row[k] for k in sorted((k for k in row if k.startswith("u") and k[1:].isdigit()), key=lambda k: int(k[1:])))


def main():
    scen, d, gains = sys.argv[1], sys.argv[2], sys.argv[3]
    tau_us = json.load(open(gains))["tau_s"] * 1e6
    sens = load(os.path.join(d, "BEAM_SENSORS.csv"))
    cmd = load(os.path.join(d, "BEAM_CMD.csv"))
    stat = load(os.path.join(d, "BEAM_CTRL_STATUS.csv"))
    truth = load(os.path.join(d, "BEAM_TRUTH.csv"))
    print("log: %d sensor rows, %d commands, %d status, %d truth; tau %.0f us" % (len(sens), len(cmd), len(stat), len(truth), tau_us))
    # one entry per sensor period, in log order
    periods = []
    for r in sens:
        if not periods or periods[-1][0] != r["period"]:
            periods.append((r["period"], r["log_utime"]))

    # safe outputs per period while the plant is away: one per period on the realtime clock, one
    # per --timeout (1.5 periods) on the lockstep clock
    safe_rate = 1 / 1.5 if scen == "plant_lockstep" else 1.0
    if scen in ("plant", "plant_lockstep"):
        # the plant's second run restarts its period count
        cut = next((i for i in range(1, len(periods)) if periods[i][0] < periods[i - 1][0]), None)
        check(cut is not None, "the log shows two plant runs (period count restarted)")
        if cut is None:
            return
        p_last, t_last = periods[cut - 1]
        p_back, t_back = periods[cut]
        print("  plant gone after period %d, back at period %d after %.1f ms" % (p_last, p_back, (t_back - t_last) / 1e3))
        # the controller's last use of the dead plant's data: its last law command before the return
        # (the answers to the returning plant's warm-up start requests, u(0) before its period 0,
        # are neither: left out)
        before = [c for c in cmd if c["log_utime"] < t_back and (int(c["answers"]) != -1 or int(c["flags"]) & SAFE)]
        i_law = max(i for i, c in enumerate(before) if not int(c["flags"]) & SAFE)
        t_stop = before[i_law]["log_utime"]
        print("  last law command %.2f periods of log time after the last data (answers period %d)"
              % ((t_stop - t_last) / tau_us, before[i_law]["answers"]))
        after = before[i_law + 1:]
        check(len(after) > 0 and (after[0]["log_utime"] - t_last) / tau_us <= 3.5,
              "first safe output %.2f periods of log time after the last data (<= 3, +0.5 for logging)"
              % (((after[0]["log_utime"] - t_last) / tau_us) if after else float("nan")))
        first_fault = next((i for i, c in enumerate(after) if int(c["flags"]) & FAULT), None)
        check(first_fault is not None and first_fault <= 2,
              "FAULT flagged on safe output %s after the last law command (fault-after 3: the third)"
              % (None if first_fault is None else first_fault + 1))
        first_safe = 0
        check(any(int(s["state"]) == STATE_FAULT for s in stat if t_last < s["log_utime"] < t_back),
              "the status reports STATE_FAULT while the plant is away")
        gap_periods = (t_back - t_stop) / tau_us
        check(len(after) >= 0.8 * safe_rate * gap_periods,
              "kept running: %d safe outputs during a gap of %.0f periods (expected about %.0f)"
              % (len(after), gap_periods, safe_rate * gap_periods))
        check(all(v == 0.0 for c in after for v in volts(c)), "the safe output is 0 V on every channel")
        back = [c for c in cmd if c["log_utime"] > t_back]
        first_law = next((i for i, c in enumerate(back) if not int(c["flags"]) & SAFE), None)
        check(first_law is not None and first_law < 3, "law resumed on command %s after the plant's return (<= 3 periods)"
              % (None if first_law is None else first_law + 1))
        if first_law is not None:
            c = back[first_law]
            check(int(c["flags"]) & REACHING != 0, "with a fresh reaching phase (FLAG_REACHING, flags %d)" % int(c["flags"]))
            check(c["answers"] - p_back <= 2, "answering the returned plant's period %d (its first: %d)" % (c["answers"], p_back))
            dt = (c["log_utime"] - t_back) / tau_us
            check(dt <= 3.5, "law resumed %.2f periods of log time after the plant's return" % dt)
    else:
        # the controller's second run: a gap in the command log times
        gaps = [(cmd[i]["log_utime"] - cmd[i - 1]["log_utime"], i) for i in range(1, len(cmd))]
        g, i = max(gaps)
        check(g > 100 * tau_us, "the log shows the controller gone for %.1f ms" % (g / 1e3))
        last, first = cmd[i - 1], cmd[i]
        tr = {int(t["period"]): t for t in truth if not int(t["flags"]) & STOPPED}
        # the last period the plant applied a command of the first controller
        applied = [k for k, t in tr.items() if not int(t["flags"]) & NO_COMMAND and t["log_utime"] < first["log_utime"]]
        k_last = max(applied)
        zero = next((k for k in sorted(tr) if k > k_last and all(v == 0.0 for v in volts(tr[k]))), None)
        check(zero is not None and zero - k_last <= 3, "0 V applied from period %s, %s periods after the last command (watchdog 2)"
              % (zero, None if zero is None else zero - k_last))
        flagged = [k for k in range(k_last + 1, (zero or k_last) + 1) if int(tr.get(k, {"flags": 0})["flags"]) & NO_COMMAND]
        check(zero is not None and len(flagged) == zero - k_last, "every period from the last command to 0 V flagged NO_COMMAND")
        held = [k for k in tr if tr[k]["log_utime"] < first["log_utime"] and k >= (zero or 0)]
        check(all(all(v == 0.0 for v in volts(tr[k])) and int(tr[k]["flags"]) & NO_COMMAND for k in held),
              "0 V held and flagged NO_COMMAND over all %d periods without a controller" % len(held))
        resumed = next((k for k in sorted(tr) if k > (zero or 0) and not int(tr[k]["flags"]) & NO_COMMAND), None)
        k_first = int(first["answers"])
        check(resumed is not None and resumed - k_first <= 3,
              "the plant applied the new controller's commands from period %s (its first command answered period %d)"
              % (resumed, k_first))
    # SIGTERM: the last words
    lc = cmd[-1]
    check(int(lc["flags"]) & (SAFE | SHUTDOWN) == SAFE | SHUTDOWN and all(v == 0.0 for v in volts(lc)),
          "the last command is the safe output with SHUTDOWN (flags %d, volts %s)" % (int(lc["flags"]), volts(lc)))
    lt = truth[-1]
    check(int(lt["flags"]) & STOPPED != 0 and all(v == 0.0 for v in volts(lt)),
          "the plant's last message is STOPPED at 0 V (flags %d, volts %s)" % (int(lt["flags"]), volts(lt)))
    if failures:
        print("%d check(s) failed" % len(failures))
        sys.exit(1)


if __name__ == "__main__":
    main()
