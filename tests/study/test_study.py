#!/usr/bin/env python3
"""study.engines: the same small sweep (small.toml) serially and on a two-worker Dask local cluster
gives identical outputs: table.csv byte for byte, the best candidates and their ready configurations,
the Pareto front; the sweep covers a verified, an unverifiable (listed with its worst case and
radius) and a refused candidate (listed with beamgen's message), and the goal is reached by the
root placement.

    test_study.py BUILD_DIR SOURCE_DIR     (exit 77, skipped, when dask.distributed is not importable)
"""
import csv
import filecmp
import json
import os
import sys
import tempfile

BUILD, SRC = sys.argv[1], sys.argv[2]
sys.path.insert(0, os.path.join(BUILD, "python"))
try:
    import dask.distributed  # noqa: F401
except ImportError as e:
    print("SKIP: dask.distributed not importable (%s): the project's .venv (tools/install_deps.sh) has it" % e)
    sys.exit(77)
from smartbeam.study import run_study  # noqa: E402

SPEC = os.path.join(SRC, "tests", "study", "small.toml")


def main():
    fails = []

    def check(ok, what):
        print(("ok   " if ok else "FAIL ") + what)
        if not ok:
            fails.append(what)

    with tempfile.TemporaryDirectory() as d:
        a, b = os.path.join(d, "serial"), os.path.join(d, "cluster")
        # the workers are new processes: they import the package from the build's copy
        os.environ["PYTHONPATH"] = os.path.join(BUILD, "python") + os.pathsep + os.environ.get("PYTHONPATH", "")
        rows_a, meta_a = run_study(SPEC, a, serial=True, progress=False)
        rows_b, meta_b = run_study(SPEC, b, workers=2, progress=True)
        print("serial: %d candidates in %.1f s; local cluster: %d workers, %.1f s (%.1f s start-up)" % (
            len(rows_a), meta_a["wall_s"], meta_b["workers"], meta_b["wall_s"], meta_b["startup_s"]))
        check(meta_b["engine"] == "dask" and meta_b["workers"] == 2, "the cluster run used two Dask workers")
        check(filecmp.cmp(os.path.join(a, "table.csv"), os.path.join(b, "table.csv"), shallow=False),
              "table.csv identical, serial and on the cluster")
        sa, sb = ({**json.load(open(os.path.join(x, "study.json")))} for x in (a, b))
        check(sa["best"] == sb["best"] and sa["pareto"] == sb["pareto"] and sa["configs"] == sb["configs"],
              "the same best candidates and Pareto front")
        check(bool(sa["configs"]) and all(filecmp.cmp(os.path.join(a, c), os.path.join(b, c), shallow=False)
                                          for c in sa["configs"]),
              "the same ready configurations (%s)" % ", ".join(sa["configs"]))
        with open(os.path.join(a, "table.csv")) as f:
            t = list(csv.DictReader(f))
        st = {}
        for r in t:
            st.setdefault(r["status"], []).append(r)
        check(len(t) == 9, "9 candidates (8 of the sweep and the paper's placement): %d" % len(t))
        check(set(st) == {"verified", "unverifiable", "not generated"}, "statuses %s" % sorted(st))
        check(all(r["worst_radius"] and float(r["worst_radius"]) > 0.98 and r["worst_case"]
                  for r in st.get("unverifiable", [])), "an unverifiable candidate lists its worst case and radius")
        check(all("observ" in r["message"] for r in st.get("not generated", [])), "a refused one lists beamgen's message")
        check(sa["goal_reached"], "the goal reached (the root placement)")
        paper = [r for r in t if r["label"] == "paper"]
        check(bool(paper) and paper[0]["status"] == "verified" and 0.70 < float(paper[0]["settling_ratio"]) < 0.76,
              "the paper's placement: settling %s of open loop" % (paper[0]["settling_ratio"] if paper else None))
        for x in (a, b):
            check(all(os.path.getsize(os.path.join(x, f)) > 0 for f in ("report.md", "pareto.png", "study.json")),
                  "%s: report.md, pareto.png, study.json" % os.path.basename(x))
    print("%d passed, %d failed" % (13 - len(fails), len(fails)))
    return 1 if fails else 0


if __name__ == "__main__":  # the cluster's worker processes import this file again: nothing runs then
    sys.exit(main())
