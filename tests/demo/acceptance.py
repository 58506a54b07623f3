"""The acceptance of each closed-loop run of a report (smartbeam.report's summary.json), one line a
run: NAME PASS|FAIL, then each check and what it measured (tests/demo/test_demo.sh,
tests/wire/test_two_hosts.sh).

    acceptance.py SUMMARY_JSON"""
import json
import sys

s = json.load(open(sys.argv[1]))
for a in s["acceptance"]:
    print(a["run"], "PASS" if a["passed"] else "FAIL", "; ".join("%s: %s" % (c["check"], c["measured"]) for c in a["checks"]))
