#!/usr/bin/python3
"""Checks a run of test_cmd_source.sh (beamlog CSVs and beamsim's stderr) against issue 13's
items 4, 7 and 9: what the plant applies from its command channel.

usage: check_cmd_source.py SCENARIO CSV_DIR GAINS_JSON BEAMSIM_STDERR

two_ctl        every period latched while the first controller owned the channel holds its
               command, never the second's (their volts differ in most periods: another table);
               the second source is reported once on stderr and counted (foreign); after the
               first's SHUTDOWN the second's commands are applied (owners 2)
shutdown       no period holds the forged 150 V; both forged commands refused (foreign, reported
               once, FLAG_FOREIGN); the real controller's commands are latched to the end
spoof          no period holds 150 V; the spoofed SHUTDOWN was latched as 0 V; the plant, which
               stopped waiting, waits for the real controller again, whose commands are latched in
               every one of the last 100 periods (how soon it catches up depends on the host's load)
safe_volts(_rt) the SHUTDOWN carries 120 V; no period from its period on holds 120 V, and the
               plant ends at 0 V
stop_ctl       no period holds a command computed from data more than 2 periods before the one it
               names, or logged over 100 ms before it; the commands computed from the backlog are
               counted outdated in beamsim's report
stale          no period holds the forged 77 V (data 50 periods old); counted outdated
Every figure is printed; exit status 1 on any failed check.
"""
import json
import os
import re
import sys

SAFE, SHUTDOWN = 1, 16
NO_COMMAND, STOPPED, FOREIGN = 1, 4, 32

# the checks and the CSV reading shared with the kill tests
from check_faults import check, failures, load, volts  # noqa: E402


def report(err_text):
    m = re.search(r"beamsim: commands (\d+), no-command periods (\d+), stale (\d+), rejected (\d+), clamped periods "
                  r"(\d+), re-published (\d+), late (\d+), outdated (\d+), foreign (\d+), another contract (\d+), "
                  r"owners (\d+)", err_text)
    keys = ("commands", "no_command", "stale", "rejected", "clamped", "republished", "late", "outdated", "foreign",
            "contract", "owners")
    return dict(zip(keys, map(int, m.groups()))) if m else None


def main():
    scen, d, gains, err_path = sys.argv[1:5]
    tau_us = json.load(open(gains))["tau_s"] * 1e6
    cmd = load(os.path.join(d, "BEAM_CMD.csv"))
    truth = [t for t in load(os.path.join(d, "BEAM_TRUTH.csv")) if not int(t["flags"]) & STOPPED]
    err = open(err_path).read()
    rep = report(err)
    print("log: %d commands, %d truth periods; tau %.0f us; beamsim's report: %s" % (len(cmd), len(truth), tau_us, rep))
    check(rep is not None, "beamsim's report counts outdated and foreign commands, those of another timing contract "
          "and the channel's owners")
    rep = rep or {}
    # every program and forgery here is made for the plant's contract (the model's table)
    check(rep.get("contract") == 0, "no command refused for another timing contract (%s)" % rep.get("contract"))
    own = [t for t in truth if t["applied_period"] == t["period"] and not int(t["flags"]) & NO_COMMAND]
    by_period = {}
    for c in cmd:
        by_period.setdefault(int(c["period"]), []).append(c)
    has_source = cmd and "source" in cmd[0]

    if scen == "two_ctl":
        check(has_source, "commands carry a source id (beamlog's source column)")
        if not has_source:
            return
        first = {}
        for c in cmd:
            first.setdefault(c["source"], c["log_utime"])
        srcs = sorted(first, key=first.get)
        check(len(srcs) == 2, "two sources on the command channel (%d)" % len(srcs))
        if len(srcs) != 2:
            return
        a, b = srcs
        warn = [l for l in err.splitlines() if "second source" in l]
        check(len(warn) == 1 and ("%016x" % b) in warn[0],
              "the second source %016x reported once on stderr (%d lines)" % (b, len(warn)))
        check(rep.get("foreign", 0) > 0, "the second source's commands counted (foreign %s)" % rep.get("foreign"))
        sd = [c for c in cmd if c["source"] == a and int(c["flags"]) & SHUTDOWN]
        check(len(sd) == 1, "the first controller's SHUTDOWN is in the log")
        if not sd:
            return
        p_sd = int(sd[0]["period"])

        def vs(k, s):
            return {volts(c) for c in by_period.get(k, []) if c["source"] == s}

        both = wrong = of_a = 0
        for t in own:
            k = int(t["period"])
            if k >= p_sd:
                continue
            va, vb = vs(k, a), vs(k, b)
            of_a += volts(t) in va
            if va and vb and not (va & vb):
                both += 1
                wrong += volts(t) in vb and volts(t) not in va
        print("  first controller owns the channel until its SHUTDOWN for period %d: %d periods latched its command, "
              "%d with differing commands from both" % (p_sd, of_a, both))
        check(both >= 50, "the two tables command different volts in %d latched periods (>= 50: not vacuous)" % both)
        check(wrong == 0, "%d periods held the second controller's command while the first owned the channel" % wrong)
        after = [t for t in own if t["period"] > p_sd]
        of_b = [t for t in after if volts(t) in vs(int(t["period"]), b)]
        of_a_after = [t for t in after if volts(t) in vs(int(t["period"]), a) and volts(t) not in vs(int(t["period"]), b)]
        n_after = len([t for t in truth if t["period"] > p_sd])
        first_b = min((int(t["period"]) for t in of_b), default=None)
        print("  after the SHUTDOWN: %d of %d periods latched the second controller's command, the first from period %s"
              % (len(of_b), n_after, first_b))
        # The channel is freed by the owner's SHUTDOWN when it is latched (or arrives for a past
        # period); when it came too late for both on a loaded host, by the owner's silence: more
        # than --watchdog (2) latches and 250 ms. The takeover follows within 30 periods of either.
        latched = any(int(t["period"]) == p_sd and int(t["applied_period"]) == p_sd for t in truth)
        bound = 30 if latched else 30 + 2 + int(0.25e6 / tau_us + 1)
        check(first_b is not None and first_b - p_sd <= bound,
              "the second controller took over within %d periods of the first's SHUTDOWN (from %s; the SHUTDOWN "
              "%s latched)" % (bound, first_b, "was" if latched else "was not"))
        check(len(of_b) >= 0.25 * n_after, "and kept it (%d of %d periods latched its commands)" % (len(of_b), n_after))
        check(not of_a_after, "%d periods after the SHUTDOWN held the first controller's command" % len(of_a_after))
        check(rep.get("owners", 0) == 2, "two owners in turn (owners %s)" % rep.get("owners"))
    elif scen in ("shutdown", "spoof"):
        forged = [int(l.split()[2]) for l in open(os.path.join(os.path.dirname(err_path), "forge.out"))
                  if l.startswith("forged:")]
        print("  forged SHUTDOWN with 150 V for periods %s" % forged)
        check(len(forged) == 2, "two forged commands sent")
        held150 = [int(t["period"]) for t in truth if any(abs(v) == 150 for v in volts(t))]
        check(not held150, "no period holds the forged 150 V (%d do, from %s)" % (len(held150), held150[:1]))
        last = int(truth[-1]["period"]) if truth else 0
        tail = [t for t in truth if t["period"] >= max(forged or [0]) + 10]
        tail_own = [t for t in tail if t["applied_period"] == t["period"] and not int(t["flags"]) & NO_COMMAND]
        print("  periods %d..%d: %d of %d latched their own command" % (max(forged or [0]) + 10, last, len(tail_own),
                                                                        len(tail)))
        last100 = [t for t in truth if t["period"] > last - 100]
        own100 = [t for t in last100 if t["applied_period"] == t["period"] and not int(t["flags"]) & NO_COMMAND]
        check(len(tail) > 100 and len(own100) == len(last100),
              "the real controller's commands latched again after the forgery: in every one of the last %d periods "
              "(%d)" % (len(last100), len(own100)))
        if scen == "shutdown":
            check(rep.get("foreign", 0) >= 2, "both forged commands refused as another source's (foreign %s)"
                  % rep.get("foreign"))
            check(len([l for l in err.splitlines() if "second source" in l]) == 1, "reported once on stderr")
            check(any(int(t["flags"]) & FOREIGN for t in truth), "a truth message flags FOREIGN")
        else:
            zero = [int(t["period"]) for t in truth if t["applied_period"] in forged and all(v == 0 for v in volts(t))]
            check(bool(zero), "the spoofed SHUTDOWN latched as 0 V (periods %s)" % zero)
            check("commands again" in err, "the plant waits for the real controller again (stderr: commands again)")
    elif scen in ("safe_volts", "safe_volts_rt"):
        sd = [c for c in cmd if int(c["flags"]) & SHUTDOWN]
        check(len(sd) == 1 and all(v == 120 for v in volts(sd[-1])),
              "beamctl's last word: SHUTDOWN with 120 V (%s)" % ([volts(c) for c in sd]))
        if not sd:
            return
        p_sd = int(sd[-1]["period"])
        later = [t for t in truth if t["period"] >= p_sd]
        held = [int(t["period"]) for t in later if any(v == 120 for v in volts(t))]
        print("  SHUTDOWN for period %d; %d periods after it, %d holding 120 V" % (p_sd, len(later), len(held)))
        check(len(later) >= 50, "the plant ran on after the SHUTDOWN (%d periods)" % len(later))
        check(not held, "no period from the SHUTDOWN on holds its 120 V (%d do)" % len(held))
        check(all(all(v == 0 for v in volts(t)) for t in later[-50:]), "the plant's last 50 periods at 0 V")
    elif scen == "stop_ctl":
        sens = load(os.path.join(d, "BEAM_SENSORS.csv"))
        at = {}
        for r in sens:
            at.setdefault(int(r["period"]), r["log_utime"])
        old = [c for c in cmd if c["answers"] >= 0 and int(c["answers"]) in at
               and c["log_utime"] - at[int(c["answers"])] > 100000]
        bad = []
        for t in own:
            k = int(t["period"])
            cs = [c for c in by_period.get(k, []) if volts(c) == volts(t)]
            for c in cs:
                a = int(c["answers"])
                age = c["log_utime"] - at[a] if a in at else 0
                if a >= 0 and (k - a > 2 or age > 100000):
                    bad.append((k, a, age / 1e3))
        print("  %d commands in the log computed from data logged over 100 ms before them (the backlog); %d periods "
              "latched their own command" % (len(old), len(own)))
        if not old:
            print("  (no command from the backlog: the controller kept only the newest data)")
        check(not bad, "no latched command was computed from old data (%d were: %s)" % (len(bad), bad[:3]))
        check(not old or rep.get("outdated", 0) > 0,
              "the commands from the backlog were refused and counted (outdated %s)" % rep.get("outdated"))
    elif scen == "stale":
        forged = sum(1 for l in open(os.path.join(os.path.dirname(err_path), "forge.out")) if l.startswith("forged:"))
        held = [int(t["period"]) for t in truth if any(v == 77 for v in volts(t))]
        print("  %d forged commands; %d periods hold their 77 V" % (forged, len(held)))
        check(forged > 10, "the forger answered (%d commands)" % forged)
        check(not held, "no period holds a command computed from data 50 periods old (%d do)" % len(held))
        check(rep.get("outdated", 0) > 0, "counted outdated (%s)" % rep.get("outdated"))
    else:
        check(False, "unknown scenario " + scen)


if __name__ == "__main__":
    main()
    if failures:
        print("%d check(s) failed" % len(failures))
        sys.exit(1)
