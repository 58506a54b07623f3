"""The figures of a two-host run of tools/run_one.sh (--link-delay-us): DIR/link.json, and the same
as text on stdout.

    link_summary.py DIR MODE DELAY_US JITTER_US

Reads DIR/gen/gains.json (tau, Delta, the latch), DIR/beamsim.log (beamsim's report), DIR/slack.txt
(beamsim --slack-report, realtime runs), DIR/relay.txt (delay_relay's figures, relay mode) and
DIR/ping.txt (netem mode). The round trip is the batch's publication to its command's arrival at
the plant: a command answering period k is latched at (k + 1 + L) tau and the batch went out at
(k + 1) tau - Delta, so the round trip is L tau + Delta minus the command's slack (its p99 from
the slack that 99 % of the commands had at least)."""
import json
import os
import re
import sys

NUM = r"(-?[0-9.]+|nan|-nan|inf)"


def read(path):
    try:
        with open(path) as f:
            return f.read()
    except OSError:
        return ""


def stats(text):
    """'p50 1 p99 2 ...' -> {'p50': 1.0, ...}"""
    return {k: float(v) for k, v in re.findall(r"(p50|p99\.9|p99|min|max|mean) " + NUM, text)}


def main():
    out, mode, d, j = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    g = json.load(open(os.path.join(out, "gen", "gains.json")))
    tau_us, delta_us, latch = g["tau_s"] * 1e6, g["delta_s"] * 1e6, int(g.get("latch_periods", 0))
    s = {"mode": mode, "delay_us": d, "jitter_us": j, "tau_us": tau_us, "delta_us": delta_us, "latch_periods": latch}
    m = re.search(r"beamsim: commands (\d+), no-command periods (\d+),.* late (\d+),", read(os.path.join(out, "beamsim.log")))
    if m:
        s["commands"], s["no_command_periods"], s["late"] = (int(x) for x in m.groups())
    sl = read(os.path.join(out, "slack.txt"))
    m = re.search(r"over (\d+) commands \[us\]: (.*?); misses (\d+) of (\d+) periods .*late (\d+)", sl)
    if m:
        q = stats(m.group(2))
        s["slack_us"] = q
        s["misses"], s["periods_expected"] = int(m.group(3)), int(m.group(4))
        s["latched_fraction"] = (s["periods_expected"] - s["misses"]) / s["periods_expected"] if s["periods_expected"] else None
        base = latch * tau_us + delta_us
        s["round_trip_us"] = {"p50": base - q["p50"], "p99": base - q["p99"], "max": base - q["min"]}
    names = {0: "plant_to_controller", 1: "controller_to_plant"}  # the relay's --a faces the plant
    lines = [ln for ln in read(os.path.join(out, "relay.txt")).splitlines() if ln.startswith("delay_relay: ")]
    if lines:
        s["relay"] = {}
        for i, ln in enumerate(lines[:2]):
            parts = ln.split("; ")
            c = re.search(r"(\d+) datagrams forwarded, (\d+) received, dropped (\d+)", parts[0])
            s["relay"][names[i]] = {
                "forwarded": int(c.group(1)), "received": int(c.group(2)), "dropped": int(c.group(3)),
                "added_us": stats(parts[1]), "drawn_us": stats(parts[2]), "behind_due_us": stats(parts[3]),
                "sendto_us": stats(parts[4])}
    m = re.search(r"rtt min/avg/max/mdev = ([0-9.]+)/([0-9.]+)/([0-9.]+)/([0-9.]+) ms", read(os.path.join(out, "ping.txt")))
    if m:
        s["ping_rtt_us"] = dict(zip(("min", "avg", "max", "mdev"), (1e3 * float(x) for x in m.groups())))
    json.dump(s, open(os.path.join(out, "link.json"), "w"), indent=1)

    def f(x):
        return "n/a" if x is None else "%.1f" % x
    print("two hosts (%s, %g +- %g us each way)" % (mode, d, j))
    if "latched_fraction" in s:
        print("latched on time: %d of %d periods (%.1f %%), late %d; slack [us] p50 %s p99 %s min %s; round trip "
              "(batch to its command at the plant) [us] p50 %s p99 %s max %s" % (
                  s["periods_expected"] - s["misses"], s["periods_expected"], 100 * s["latched_fraction"], s.get("late", -1),
                  f(s["slack_us"].get("p50")), f(s["slack_us"].get("p99")), f(s["slack_us"].get("min")),
                  f(s["round_trip_us"]["p50"]), f(s["round_trip_us"]["p99"]), f(s["round_trip_us"]["max"])))
    elif "commands" in s:
        print("commands %d, no-command periods %d, late %d" % (s["commands"], s["no_command_periods"], s["late"]))
    for name, r in s.get("relay", {}).items():
        a, b = r["added_us"], r["behind_due_us"]
        print("relay %s: added latency [us] p50 %s p99 %s (min %s max %s; drawn p50 %s), sent behind its due time "
              "p50 %s p99 %s, in sendto p50 %s; %d forwarded, %d dropped" % (
                  name.replace("_", " "), f(a.get("p50")), f(a.get("p99")), f(a.get("min")), f(a.get("max")),
                  f(r["drawn_us"].get("p50")), f(b.get("p50")), f(b.get("p99")), f(r["sendto_us"].get("p50")),
                  r["forwarded"], r["dropped"]))
    if "ping_rtt_us" in s:
        p = s["ping_rtt_us"]
        print("ICMP round trip of the path [us]: min %s avg %s max %s" % (f(p["min"]), f(p["avg"]), f(p["max"])))


if __name__ == "__main__":
    main()
