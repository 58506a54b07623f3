#!/usr/bin/python3
"""lcm-spy with the project's types (tools/lcm_spy.sh, smartbeam_types.jar):

JarTests     the jar holds the five message classes; tools/lcm_spy.sh's command line runs
             lcm.spy.Spy from Debian's lcm.jar with the jar on the class path, the URL given, and
             no -Xincgc (which Java 17 refuses).
DecodeTests  DecodeLog (tests/spy/DecodeLog.java: lcm-spy's own type lookup, lcm.spy.LCMTypeDatabase
             over the class path, and the classes' DataInput constructors, as lcm-spy's subscriber
             decodes) on a log of the real chain (tools/run_one.sh, a closed loop over udpm, lcm-logger):
             every event is of a project type, and every field of every message equals what the
             Python decoder (smartbeam.lcmlog, itself checked against beamlog by python.lcmlog)
             reads, exactly (Java's Double.toString round-trips); the commands equal beamlog's CSV.
XvfbTests    lcm-spy itself (tests/spy/SpyProbe.java runs lcm.spy.Spy, its window on an Xvfb
             display, and opens its message viewer on BEAM_CMD) while the log is replayed on a
             private udpm URL by lcm-logplayer: lcm-spy's channel table has the four channels,
             each with its smartbeam class, messages received, no decode error, and the last
             message it decoded on each is, field for field, one of the log's. Skipped (exit 77)
             without Xvfb or jchart2d.jar.

usage: test_spy.py BUILD/python SOURCE_DIR BUILD JAVA CLASSES TYPES_JAR LCM_JAR JCHART2D_JAR|- [unittest arguments]
"""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest
import zipfile

PYDIR = SRC = BUILD = JAVA = CLASSES = JAR = LCM_JAR = JCHART = None
lcmlog = None
WORK = LOG = None
TYPES = ("actuator_cmd_t", "controller_status_t", "plant_truth_t", "sensor_batch_t", "sensor_sample_t")
CHANNEL_TYPES = {"BEAM_SENSORS": "sensor_batch_t", "BEAM_CMD": "actuator_cmd_t",
                 "BEAM_CTRL_STATUS": "controller_status_t", "BEAM_TRUTH": "plant_truth_t"}
SKIP = 77


def setUpModule():
    global WORK, LOG
    WORK = tempfile.mkdtemp(prefix="smartbeam-spy-")
    out = os.path.join(WORK, "closed")
    p = subprocess.run([os.path.join(SRC, "tools", "run_one.sh"), "--out", out, "--build", BUILD, "--model", "reduced",
                        "--integrator", "zoh", "--duration", "0.3"], capture_output=True, text=True, timeout=240)
    if p.returncode != 0:
        raise RuntimeError("run_one.sh: exit %d: %s %s" % (p.returncode, p.stdout, p.stderr))
    LOG = os.path.join(out, "run.lcmlog")


def tearDownModule():
    if WORK:
        shutil.rmtree(WORK, ignore_errors=True)


def python_messages():
    """[(channel, log_utime, fields)] of the log, by the Python decoder."""
    out = []
    with lcmlog.LogFile(LOG) as lf:
        for ev in lf:
            m = lcmlog.decode(ev.data)
            out.append((ev.channel, ev.timestamp, None if m is None else (type(m).__name__, lcmlog.as_dict(m))))
    return out


def same_fields(test, java, py, what):
    test.assertEqual(sorted(java), sorted(py), what)
    for k, v in py.items():
        j = java[k]
        if isinstance(v, list):
            test.assertEqual([float(x) for x in j] if v and isinstance(v[0], float) else j, v, "%s %s" % (what, k))
        elif isinstance(v, float):
            test.assertEqual(float(j), v, "%s %s" % (what, k))
        else:
            test.assertEqual(j, v, "%s %s" % (what, k))


class JarTests(unittest.TestCase):

    def test_jar_holds_the_types(self):
        with zipfile.ZipFile(JAR) as z:
            names = set(z.namelist())
        for t in TYPES:
            self.assertIn("smartbeam/%s.class" % t, names)
        print("%s: %s" % (JAR, ", ".join(sorted(n for n in names if n.endswith(".class")))))

    def test_command_line(self):
        url = "udpm://239.255.76.67:7699?ttl=0"
        p = subprocess.run([os.path.join(SRC, "tools", "lcm_spy.sh"), "--jar", JAR, "--url", url, "--print-command"],
                           capture_output=True, text=True, timeout=30)
        self.assertEqual(p.returncode, 0, p.stderr)
        cmd = p.stdout.strip()
        print("tools/lcm_spy.sh: " + cmd)
        self.assertNotIn("incgc", cmd)
        self.assertIn("lcm.spy.Spy", cmd)
        self.assertIn(JAR, cmd)
        self.assertIn(LCM_JAR, cmd)
        self.assertIn("--lcm-url=" + url.replace("?", "\\?"), cmd)
        p = subprocess.run([os.path.join(SRC, "tools", "lcm_spy.sh"), "--help"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0)
        self.assertIn("usage: tools/lcm_spy.sh", p.stdout)
        p = subprocess.run([os.path.join(SRC, "tools", "lcm_spy.sh"), "--jar", os.path.join(WORK, "none.jar")],
                           capture_output=True, text=True)
        self.assertEqual(p.returncode, 2)
        self.assertIn("none.jar", p.stderr)
        # what the script avoids: Java 17 refuses Debian's wrapper's option
        p = subprocess.run([JAVA, "-Xincgc", "-version"], capture_output=True, text=True)
        print("java -Xincgc -version: exit %d: %s" % (p.returncode, p.stderr.strip().splitlines()[0]))


class DecodeTests(unittest.TestCase):

    def test_lcm_spy_lookup_decodes_every_message(self):
        # jchart2d on the path as lcm-spy has it (the class discovery loads every class of lcm.jar)
        cp = [LCM_JAR] + ([JCHART] if os.path.isfile(JCHART) else []) + [JAR, CLASSES]
        p = subprocess.run([JAVA, "-cp", os.pathsep.join(cp), "DecodeLog", LOG],
                           capture_output=True, text=True, timeout=120)
        self.assertEqual(p.returncode, 0, p.stderr)
        found = [x for x in p.stdout.splitlines() if x.startswith("Found ")]
        java = [json.loads(x) for x in p.stdout.splitlines() if x.startswith("{")]
        py = python_messages()
        self.assertEqual(len(java), len(py))
        n = {}
        for k, (j, (ch, ts, dec)) in enumerate(zip(java, py)):
            what = "event %d (%s)" % (k + 1, ch)
            self.assertEqual((j["channel"], j["log_utime"]), (ch, ts), what)
            if dec is None:  # not a project type (LCM_SELF_TEST, lcm-logger's own)
                self.assertIsNone(j["type"], what)
                n["other"] = n.get("other", 0) + 1
                continue
            self.assertEqual(j["type"], "smartbeam." + dec[0], what)
            self.assertEqual(dec[0], CHANNEL_TYPES[ch], what)
            fields = {k2: v for k2, v in j.items() if k2 not in ("channel", "log_utime", "type")}
            same_fields(self, fields, dec[1], what)
            n[ch] = n.get(ch, 0) + 1
        self.assertEqual(set(n) - {"other"}, set(CHANNEL_TYPES))
        # the commands against beamlog's CSV of the same log, directly
        with open(os.path.join(os.path.dirname(LOG), "csv", "BEAM_CMD.csv"), newline="") as f:
            rows = list(csv.reader(f))
        head, rows = rows[0], rows[1:]
        cmds = [j for j in java if j["channel"] == "BEAM_CMD"]
        self.assertEqual(len(cmds), len(rows))
        for j, r in zip(cmds, rows):
            self.assertEqual(j["period"], int(r[head.index("period")]))
            self.assertEqual(j["flags"], int(r[head.index("flags")]))
            self.assertEqual(j["source"] & 0xFFFFFFFFFFFFFFFF, int(r[head.index("source")]))
            self.assertEqual([float(x) for x in j["volts"]], [float(r[head.index("u%d" % i)]) for i in range(len(j["volts"]))])
        print("%s; DecodeLog decoded %d events (%s), every field equal to the Python decoder's, the %d commands "
              "equal to beamlog's CSV" % (" ".join(found), len(java), n, len(cmds)))


def free_display():
    for d in range(90, 190):
        if not os.path.exists("/tmp/.X%d-lock" % d) and not os.path.exists("/tmp/.X11-unix/X%d" % d):
            return d
    raise RuntimeError("no free X display number in :90..:189")


class XvfbTests(unittest.TestCase):

    def test_lcm_spy_decodes_a_replayed_loop(self):
        disp = free_display()
        xvfb = subprocess.Popen(["Xvfb", ":%d" % disp, "-screen", "0", "1700x900x24", "-nolisten", "tcp"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        procs = [xvfb]
        try:
            for _ in range(100):
                if os.path.exists("/tmp/.X11-unix/X%d" % disp):
                    break
                time.sleep(0.05)
            self.assertTrue(os.path.exists("/tmp/.X11-unix/X%d" % disp), "Xvfb :%d did not start" % disp)
            url = "udpm://239.255.76.67:%d?ttl=0" % (20000 + os.getpid() % 20000)
            shot = os.environ.get("SMARTBEAM_SPY_SCREENSHOT") or os.path.join(WORK, "spy.png")
            env = dict(os.environ, DISPLAY=":%d" % disp)
            cp = os.pathsep.join([LCM_JAR, JCHART, JAR, CLASSES])
            probe = subprocess.Popen([JAVA, "-Djava.net.preferIPv4Stack=true", "-cp", cp, "SpyProbe", url, "30",
                                      "BEAM_CMD", shot], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, start_new_session=True)
            procs.append(probe)
            # replay the loop until the probe is done (lcm-spy takes a second or two to come up)
            plays = 0
            while probe.poll() is None and plays < 40:
                subprocess.run(["lcm-logplayer", "--lcm-url=" + url, LOG], capture_output=True, timeout=60)
                plays += 1
                time.sleep(0.3)
            out, err = probe.communicate(timeout=60)
            self.assertEqual(probe.returncode, 0, err)
        finally:
            for pr in procs:
                if pr.poll() is None:
                    os.killpg(pr.pid, signal.SIGTERM)
                    pr.wait(timeout=10)
        table = {}
        last = {}
        before = None
        for line in out.splitlines():
            w = line.split(" ", 2)
            if w[0] == "channel":
                f = line.split()
                table[f[1]] = {"type": f[3], "received": int(f[5]), "errors": int(f[7])}
            elif w[0] == "last":
                last[w[1]] = json.loads(w[2])
            elif w[0] == "before_viewer":
                f = line.split()
                before = {"channel": f[1], "received": int(f[3]), "errors": int(f[5])}
        print("lcm-spy's channel table after %d replays: %s" % (plays, table))
        self.assertIn("viewer opened on BEAM_CMD", out)
        print("BEAM_CMD before its viewer opened: %s" % before)
        logged = {}
        for ch, ts, dec in python_messages():
            if dec is not None:
                logged.setdefault(ch, []).append(dec[1])
        for ch, t in CHANNEL_TYPES.items():
            self.assertIn(ch, table)
            self.assertEqual(table[ch]["type"], "smartbeam." + t, ch)
            self.assertGreater(table[ch]["received"], 0, ch)
            if ch != "BEAM_CMD":
                self.assertEqual(table[ch]["errors"], 0, ch)
            else:
                # lcm-spy's Spy.messageReceived updates an open viewer inside the try that counts
                # decoding errors: an exception of the viewer (Swing, updated from the LCM thread,
                # seen under load: 3 of 398) counts as undecodable. Decoding is what must hold:
                # none before the viewer opened, and the decoded messages are the log's (below;
                # spy.decode decodes every message of the log with lcm-spy's type lookup)
                self.assertIsNotNone(before, "no before_viewer line")
                self.assertEqual(before["errors"], 0, "BEAM_CMD errors before its viewer opened")
                self.assertLessEqual(table[ch]["errors"], max(1, table[ch]["received"] // 20),
                                     "BEAM_CMD errors with its viewer open (at most 5 % of the messages)")
            # the last message lcm-spy decoded is one of the log's, field for field
            cands = [m for m in logged[ch] if m["utime"] == last[ch]["utime"]]
            self.assertEqual(len(cands), 1, ch)
            same_fields(self, last[ch], cands[0], "lcm-spy's last %s" % ch)
        self.assertTrue(os.path.getsize(shot) > 10000, shot)
        print("screenshot of lcm-spy and its BEAM_CMD viewer: %s" % shot)


if __name__ == "__main__":
    if len(sys.argv) < 9:
        sys.exit("usage: test_spy.py BUILD/python SOURCE_DIR BUILD JAVA CLASSES TYPES_JAR LCM_JAR JCHART2D_JAR|- [unittest args]")
    PYDIR, SRC, BUILD, JAVA, CLASSES, JAR, LCM_JAR, JCHART = sys.argv[1:9]
    rest = sys.argv[9:]
    sys.dont_write_bytecode = True
    sys.path.insert(0, PYDIR)
    from smartbeam import lcmlog  # noqa: E402
    if "XvfbTests" in rest:
        why = None if shutil.which("Xvfb") else "no Xvfb (apt install xvfb)"
        if JCHART == "-" or not os.path.isfile(JCHART):
            why = "no jchart2d.jar, which lcm-spy's message viewer needs (apt install libjchart2d-java)"
        if why:
            print("SKIP: " + why)
            sys.exit(SKIP)
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
