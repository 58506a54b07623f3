#!/usr/bin/python3
"""The lockstep pair's log (beamlog's CSV) against beamloop's run of the same table: bit for bit.

    check_lockstep.py CSV_DIR LOOP.json LOOP.f64

Checks: the plant latched every command in time (no NO_COMMAND, LATE, WATCHDOG period) and beamctl
answered every period from its law's running state (no period missed, no safe output, so no restart
from a reconstructed state). Otherwise the pair ran another experiment from the first such period on:
what came before it is compared as below, and the exit status is 2 when that part is the same (the
caller runs the pair again). Then every command beamctl sent (but its closing SHUTDOWN) is beamloop's for the
same period, answering the same data, equal to the last bit (%.17g round-trips a double); beamloop
sent no command beamctl did not; the plant's tip at every sample instant (BEAM_TRUTH_tip.csv) and
its sensor samples (BEAM_SENSORS.csv) are beamloop's, bit for bit. Prints what it compared."""
import csv
import json
import sys

import numpy as np

FLAG_SAFE, FLAG_SHUTDOWN = 1, 16  # actuator_cmd_t.FLAG_SAFE, FLAG_SHUTDOWN
TRUTH_BAD = 1 | 8 | 16  # plant_truth_t NO_COMMAND | WATCHDOG | LATE


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def arrays(summary, path):
    raw = np.fromfile(path, dtype="<f8")
    return {a["name"]: raw[a["offset"]:a["offset"] + a["shape"][0] * a["shape"][1]].reshape(a["shape"])
            for a in summary["arrays"]}


def main(csv_dir, loop_json, loop_f64):
    s = json.load(open(loop_json))
    A = arrays(s, loop_f64)
    m, p = s["m"], s["p"]
    fails = []
    truth = rows(csv_dir + "/BEAM_TRUTH.csv")
    bad = [r["period"] for r in truth if int(r["flags"]) & TRUTH_BAD]
    status = rows(csv_dir + "/BEAM_CTRL_STATUS.csv")
    missed = int(status[-1]["missed"]) if status else -1
    safe = [int(r["period"]) for r in rows(csv_dir + "/BEAM_CMD.csv") if int(r["flags"]) & FLAG_SAFE
            and not int(r["flags"]) & FLAG_SHUTDOWN]
    other = bool(bad or missed != 0 or safe)
    # where the pair left the experiment: the first period held over, answered with a safe output, or
    # after which beamctl counted a period missed (it restarts its law there); before it, the same
    cut = min([int(b) for b in bad] + safe + [int(r["period"]) - 1 for r in status if int(r["missed"]) > 0]
              + [1 << 62])
    if other:
        print("the pair ran another experiment: held periods (NO_COMMAND/LATE/WATCHDOG) %s, periods beamctl missed "
              "%d, safe outputs for periods %s (a loaded host); compared before period %d only" % (bad[:10], missed,
                                                                                                    safe[:10], cut))
    mine = {int(k): (int(a), A["mrof.cmd"][i]) for i, (k, a) in
            enumerate(zip(A["mrof.cmd_period"][:, 0], A["mrof.cmd_answers"][:, 0]))}
    sent, same = set(), 0
    for r in rows(csv_dir + "/BEAM_CMD.csv"):
        if int(r["flags"]) & FLAG_SHUTDOWN or (other and (int(r["period"]) >= cut or int(r["answers"]) >= cut - 1)):
            continue
        k = int(r["period"])
        sent.add(k)
        u = np.array([float(r["u%d" % i]) for i in range(m)])
        if k not in mine:
            fails.append("beamctl sent a command for period %d, beamloop none" % k)
            continue
        a, v = mine[k]
        if a != int(r["answers"]) or not np.array_equal(u, v):
            fails.append("period %d: beamctl %s (answers %s), beamloop %s (answers %d): differ by %s" % (
                k, u.tolist(), r["answers"], v.tolist(), a, (u - v).tolist()))
        else:
            same += 1
    extra = sorted(k for k in set(mine) - sent if not other or k < cut)
    # beamloop answers every period's samples; the pair's last answers may be cut by the stop
    if extra and extra[0] < max(sent, default=-1):
        fails.append("beamloop sent commands beamctl did not: periods %s" % extra[:10])
    tip = rows(csv_dir + "/BEAM_TRUTH_tip.csv")
    idx = np.array([int(r["tip_sample"]) for r in tip])
    w = np.array([float(r["tip_w_m"]) for r in tip])
    v = np.array([float(r["tip_v_m_s"]) for r in tip])
    lw, lv = A["mrof.tip_w"][:, 0], A["mrof.tip_v"][:, 0]
    N = lw.size // max(1, s["periods"])
    if other:  # the samples of the periods before the cut
        n = max(0, min(cut - 1, s["periods"])) * N
        idx, w, v, lw, lv = idx[:n], w[:n], v[:n], lw[:n], lv[:n]
    if idx.size != lw.size or not np.array_equal(idx, np.arange(lw.size)):
        fails.append("fine-grid tip: %d rows in the log, %d samples in beamloop's run" % (idx.size, lw.size))
    elif not (np.array_equal(w, lw) and np.array_equal(v, lv)):
        i = int(np.flatnonzero((w != lw) | (v != lv))[0])
        fails.append("fine-grid tip differs first at sample %d: %r against %r" % (i, w[i], lw[i]))
    sens = {int(r["sample"]): r for r in rows(csv_dir + "/BEAM_SENSORS.csv")}  # a re-published batch: the last copy
    si = np.array(sorted(sens))
    y = np.array([[float(sens[k]["y%d" % i]) for i in range(p)] for k in si])
    ly = A["mrof.y"]
    if other:
        n = max(0, min(cut - 1, s["periods"])) * N
        si, y, ly = si[:n], y[:n], ly[:n]
    if si.size != ly.shape[0] or not np.array_equal(si, np.arange(ly.shape[0])) or not np.array_equal(y, ly):
        fails.append("sensor samples differ (%d in the log, %d in beamloop's run)" % (si.size, ly.shape[0]))
    print("compared %d commands (%d of beamloop's not sent by the stopped pair), %d tip samples, %d sensor samples"
          % (same, len(extra), idx.size, si.size))
    for f in fails:
        print("FAIL " + f)
    print("%d passed, %d failed" % (0 if fails else 1, 1 if fails else 0))
    return 1 if fails else 2 if other else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
