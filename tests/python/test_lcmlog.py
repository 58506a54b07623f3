#!/usr/bin/python3
"""smartbeam.lcmlog (the pure-Python LCM log reader and the generated smartbeam.lcmtypes) against
beamlog, an independent decoder (C, LCM's own eventlog reader and the lcm-gen C types), on logs of
the real chain (tools/run_one.sh: beamgen, beamsim, beamctl), and lcmlog.to_arrays (a log as numpy
arrays per channel) against the same CSV files and the report's reading of them:
  - a closed loop over udpm recorded by lcm-logger (sensor batches, commands, statuses, truth);
  - an open loop over shm:// with per-sample sensor messages recorded by beamrec (samples, truth).
Every CSV row of beamlog is compared with the message the Python reader decoded: integers and the
%.17g columns exactly (17 significant digits round-trip a double), the %.9f time columns within
5e-10 s (half their last digit) plus 1e-15 relative; the row counts equal; the event count equals
beamlog's summary.json. A log cut off in the middle of an event: the same byte offset of the damage
and the same whole events as beamlog; garbage before the first event is skipped. The flag
constants the report reads (smartbeam.flags) equal the generated types' constants.

usage: test_lcmlog.py BUILD/python BUILD SOURCE_DIR [unittest arguments]
"""

import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import numpy as np

PYDIR = BUILD = SRC = None
lcmlog = lcmtypes = wireflags = gains = runs = None
T_TOL = 5e-10  # beamlog writes t_s with %.9f
WORK = None


def run_chain(out, *args):
    cmd = [os.path.join(SRC, "tools", "run_one.sh"), "--out", out, "--build", BUILD, "--model", "reduced",
           "--integrator", "zoh"] + list(args)
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    if p.returncode != 0:
        logs = "".join(open(os.path.join(out, f)).read()[-2000:] for f in sorted(os.listdir(out)) if f.endswith(".log"))
        raise RuntimeError("run_one.sh %s: exit %d\n%s\n%s\n%s" % (" ".join(args), p.returncode, p.stdout, p.stderr, logs))
    return out


def beamlog(log, out):
    p = subprocess.run([os.path.join(BUILD, "bin", "beamlog"), log, "--out", out],
                       capture_output=True, text=True, timeout=120)
    with open(os.path.join(out, "summary.json")) as f:
        return p.returncode, json.load(f)


def rows(path):
    with open(path, newline="") as f:
        r = list(csv.reader(f))
    return r[0], r[1:]


def setUpModule():
    global WORK
    WORK = tempfile.mkdtemp(prefix="smartbeam-lcmlog-")
    run_chain(os.path.join(WORK, "closed"), "--duration", "0.15", "--structure", "mimo")
    run_chain(os.path.join(WORK, "samples"), "--duration", "0.05", "--open-loop", "--transport", "shm",
              "--", "--output", "sample")


def tearDownModule():
    if WORK:
        shutil.rmtree(WORK, ignore_errors=True)


class Compare:
    """Field-by-field comparison of a CSV row with the decoded message, with counts of what was compared."""

    def __init__(self, test):
        self.t, self.exact, self.timed, self.ints = test, 0, 0, 0

    def int(self, csv_text, value, what):
        self.t.assertEqual(int(csv_text), int(value), what)
        self.ints += 1

    def float(self, csv_text, value, what):
        self.t.assertEqual(float(csv_text), float(value), what)  # %.17g: the same double
        self.exact += 1

    def time(self, csv_text, value, what):
        self.t.assertLessEqual(abs(float(csv_text) - value), T_TOL + 1e-15 * abs(value), what)
        self.timed += 1

    def floats(self, row, col, prefix, values, what):
        for i, v in enumerate(values):
            self.float(row[col["%s%d" % (prefix, i)]], v, "%s %s%d" % (what, prefix, i))
        self.t.assertNotIn("%s%d" % (prefix, len(values)), col, what)


def closed_loop(cls):
    """The closed loop's folder, log and CSV folder, as class attributes dir, log, csv."""
    cls.dir = os.path.join(WORK, "closed")
    cls.log = os.path.join(cls.dir, "run.lcmlog")
    cls.csv = os.path.join(cls.dir, "csv")


def decoded(log, channel):
    out = []
    with lcmlog.LogFile(log) as lf:
        for ev in lf:
            if ev.channel == channel:
                m = lcmlog.decode(ev.data)
                if m is not None:
                    out.append((ev, m))
    return out


class ClosedLoopLog(unittest.TestCase):
    """lcm-logger's log of a closed loop (udpm, lockstep)."""

    @classmethod
    def setUpClass(cls):
        closed_loop(cls)
        with open(os.path.join(cls.csv, "summary.json")) as f:
            cls.summary = json.load(f)

    def test_events_and_channels_as_beamlog(self):
        with lcmlog.LogFile(self.log) as lf:
            events = list(lf)
            self.assertIsNone(lf.damaged_at, lf.damage)
        self.assertEqual(len(events), self.summary["events"])
        s = lcmlog.summarize(self.log)
        for name, c in self.summary["channels"].items():
            self.assertEqual(s["channels"][name]["messages"], c["messages"], name)
            self.assertEqual(s["channels"][name]["undecodable"], c["undecodable"], name)
            self.assertEqual(s["channels"][name]["type"], c["type"], name)
        # event numbers increase by one (lcm-logger numbers every event it writes)
        self.assertEqual([e.eventnum for e in events], list(range(events[0].eventnum, events[0].eventnum + len(events))))
        print("closed loop: %d events, channels %s" % (len(events), {n: c["messages"] for n, c in s["channels"].items()}))

    def test_sensor_batches(self):
        head, data = rows(os.path.join(self.csv, "BEAM_SENSORS.csv"))
        col = {h: i for i, h in enumerate(head)}
        msgs = [(e, m) for e, m in decoded(self.log, "BEAM_SENSORS") if m.nsamples > 0 and m.nchannels > 0]
        c, k = Compare(self), 0
        for ev, m in msgs:
            self.assertIsInstance(m, lcmtypes.sensor_batch_t)
            for j in range(m.nsamples):
                row, what = data[k], "BEAM_SENSORS row %d (period %d sample %d)" % (k + 1, m.period, j)
                c.int(row[col["log_utime"]], ev.timestamp, what)
                c.int(row[col["period"]], m.period, what)
                c.int(row[col["sample"]], m.first_sample + j, what)
                c.time(row[col["t_s"]], (m.t0_ns + j * m.dt_ns) * 1e-9, what)
                c.floats(row, col, "y", m.volts[j * m.nchannels:(j + 1) * m.nchannels], what)
                c.int(row[col["applied_period"]], m.applied_period, what)
                c.int(row[col["applied_flags"]], m.applied_flags, what)
                c.floats(row, col, "applied_u", m.applied_volts, what)
                k += 1
        self.assertEqual(k, len(data))
        self.assertGreater(k, 100)
        print("BEAM_SENSORS: %d messages, %d rows: %d integers and %d values exact, %d times within %g s"
              % (len(msgs), k, c.ints, c.exact, c.timed, T_TOL))

    def test_commands(self):
        head, data = rows(os.path.join(self.csv, "BEAM_CMD.csv"))
        col = {h: i for i, h in enumerate(head)}
        msgs = decoded(self.log, "BEAM_CMD")
        self.assertEqual(len(msgs), len(data))
        c = Compare(self)
        for k, (ev, m) in enumerate(msgs):
            row, what = data[k], "BEAM_CMD row %d" % (k + 1)
            self.assertIsInstance(m, lcmtypes.actuator_cmd_t)
            self.assertEqual(m.schema, lcmtypes.actuator_cmd_t.SCHEMA, what)
            for name, v in (("log_utime", ev.timestamp), ("utime", m.utime), ("period", m.period),
                            ("answers", m.answers), ("flags", m.flags), ("source", m.source & 0xFFFFFFFFFFFFFFFF)):
                c.int(row[col[name]], v, what + " " + name)
            c.floats(row, col, "u", m.volts, what)
        print("BEAM_CMD: %d rows: %d integers and %d values exact" % (len(data), c.ints, c.exact))

    def test_statuses(self):
        head, data = rows(os.path.join(self.csv, "BEAM_CTRL_STATUS.csv"))
        col = {h: i for i, h in enumerate(head)}
        msgs = decoded(self.log, "BEAM_CTRL_STATUS")
        self.assertEqual(len(msgs), len(data))
        c = Compare(self)
        counters = ("periods", "rejected", "missed", "saturated", "faults", "dropped_samples", "duplicate_samples",
                    "lost_messages", "wake_latency_ns", "compute_ns", "slack_ns", "late", "echo_mismatch")
        for k, (ev, m) in enumerate(msgs):
            row, what = data[k], "BEAM_CTRL_STATUS row %d" % (k + 1)
            self.assertIsInstance(m, lcmtypes.controller_status_t)
            for name, v in (("log_utime", ev.timestamp), ("period", m.period), ("state", m.state), ("flags", m.flags)):
                c.int(row[col[name]], v, what + " " + name)
            for prefix, v in (("S", m.sliding), ("Sd", m.sd), ("band", m.band), ("demanded", m.demanded_volts)):
                c.floats(row, col, prefix, v, what)
            for name in counters:
                c.int(row[col[name]], getattr(m, name), what + " " + name)
        self.assertEqual(head[-len(counters):], list(counters))
        print("BEAM_CTRL_STATUS: %d rows: %d integers and %d values exact" % (len(data), c.ints, c.exact))

    def test_truth(self):
        check_truth(self, self.log, self.csv)

    def test_damaged_log_as_beamlog(self):
        # cut the log in the middle of an event (the 2/3 point, inside its data): the same offset,
        # the same whole events
        with lcmlog.LogFile(self.log) as lf:
            events = list(lf)
        ev = events[2 * len(events) // 3]
        cut = ev.offset + 28 + len(ev.channel) + len(ev.data) // 2
        d = tempfile.mkdtemp(dir=WORK)
        bad = os.path.join(d, "cut.lcmlog")
        with open(self.log, "rb") as f, open(bad, "wb") as g:
            g.write(f.read(cut))
        rc, s = beamlog(bad, os.path.join(d, "csv"))
        with lcmlog.LogFile(bad) as lf:
            got = list(lf)
            self.assertEqual(lf.damaged_at, ev.offset)
            self.assertEqual(lf.damaged_at, s["damaged_at_byte"])
            self.assertIn("data length", lf.damage)
        self.assertEqual(rc, 1)
        self.assertEqual(len(got), s["events"])
        self.assertEqual(len(got), events.index(ev))
        self.assertEqual([e.data for e in got], [e.data for e in events[:len(got)]])
        # the header itself cut off
        with open(self.log, "rb") as f, open(bad, "wb") as g:
            g.write(f.read(ev.offset + 10))
        with lcmlog.LogFile(bad) as lf:
            self.assertEqual(len(list(lf)), events.index(ev))
            self.assertEqual(lf.damaged_at, ev.offset)
            self.assertIn("header cut off", lf.damage)
        print("cut at byte %d (event %d of %d at byte %d): damage found there by both readers, %d whole events"
              % (cut, events.index(ev) + 1, len(events), ev.offset, len(got)))

    def test_garbage_before_the_first_event_is_skipped(self):
        d = tempfile.mkdtemp(dir=WORK)
        p = os.path.join(d, "g.lcmlog")
        junk = bytes(range(7, 7 + 200))  # no sync word in it
        with open(self.log, "rb") as f, open(p, "wb") as g:
            g.write(junk + f.read())
        with lcmlog.LogFile(self.log) as a, lcmlog.LogFile(p) as b:
            ea, eb = list(a), list(b)
            self.assertEqual(b.skipped_bytes, len(junk))
            self.assertIsNone(b.damaged_at)
        self.assertEqual([e.data for e in ea], [e.data for e in eb])
        self.assertEqual(eb[0].offset, len(junk))

    def test_foreign_and_truncated_messages(self):
        msgs = decoded(self.log, "BEAM_CMD")
        data = msgs[0][0].data
        self.assertIsNone(lcmlog.decode(b"\x00" * 8 + data[8:]))  # another type's fingerprint
        with self.assertRaises(lcmlog.DecodeError):
            lcmlog.decode(data[:len(data) - 4])  # the volts cut short

    def test_command_line(self):
        env = dict(os.environ, PYTHONPATH=PYDIR)
        p = subprocess.run([sys.executable, "-m", "smartbeam.lcmlog", self.log], env=env, capture_output=True,
                           text=True, timeout=120)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("%d events" % self.summary["events"], p.stdout)
        for name, c in self.summary["channels"].items():
            self.assertRegex(p.stdout, r"\n  %s +%s +%d messages" % (name, c["type"], c["messages"]))
        p = subprocess.run([sys.executable, "-m", "smartbeam.lcmlog", self.log, "--dump", "BEAM_CMD", "-n", "3"],
                           env=env, capture_output=True, text=True, timeout=120)
        lines = [json.loads(x) for x in p.stdout.splitlines()]
        self.assertEqual(len(lines), 3)
        head, data = rows(os.path.join(self.csv, "BEAM_CMD.csv"))
        self.assertEqual([x["period"] for x in lines], [int(r[head.index("period")]) for r in data[:3]])
        for args, rc in (([os.path.join(WORK, "nonexistent.lcmlog")], 1), (["--help"], 0), ([], 2)):
            p = subprocess.run([sys.executable, "-m", "smartbeam.lcmlog"] + args, env=env, capture_output=True,
                               text=True, timeout=60)
            self.assertEqual(p.returncode, rc, (args, p.stderr))


def check_truth(test, log, csvdir):
    head, data = rows(os.path.join(csvdir, "BEAM_TRUTH.csv"))
    col = {h: i for i, h in enumerate(head)}
    msgs = decoded(log, "BEAM_TRUTH")
    test.assertEqual(len(msgs), len(data))
    c = Compare(test)
    for k, (ev, m) in enumerate(msgs):
        row, what = data[k], "BEAM_TRUTH row %d" % (k + 1)
        test.assertIsInstance(m, lcmtypes.plant_truth_t)
        for name, v in (("log_utime", ev.timestamp), ("period", m.period), ("flags", m.flags),
                        ("applied_period", m.applied_period), ("cmd_margin_ns", m.cmd_margin_ns)):
            c.int(row[col[name]], v, what + " " + name)
        c.time(row[col["t_s"]], m.t, what + " t_s")
        for name, v in (("tip_w_m", m.tip_w), ("tip_v_m_s", m.tip_v), ("force_n", m.force)):
            c.float(row[col[name]], v, what + " " + name)
        c.floats(row, col, "u", m.applied_volts, what)
        c.floats(row, col, "x", m.state, what)
    test.assertGreater(len(data), 10)
    print("BEAM_TRUTH (%s): %d rows: %d integers and %d values exact, %d times within %g s"
          % (os.path.basename(os.path.dirname(csvdir)), len(data), c.ints, c.exact, c.timed, T_TOL))


class PerSampleLog(unittest.TestCase):
    """beamrec's log of an open loop over shm:// with one sensor_sample_t per sample."""

    def test_samples(self):
        d = os.path.join(WORK, "samples")
        log, csvdir = os.path.join(d, "run.lcmlog"), os.path.join(d, "csv")
        head, data = rows(os.path.join(csvdir, "BEAM_SAMPLES.csv"))
        col = {h: i for i, h in enumerate(head)}
        msgs = decoded(log, "BEAM_SAMPLES")
        self.assertEqual(len(msgs), len(data))
        self.assertGreater(len(data), 100)
        c = Compare(self)
        for k, (ev, m) in enumerate(msgs):
            row, what = data[k], "BEAM_SAMPLES row %d" % (k + 1)
            self.assertIsInstance(m, lcmtypes.sensor_sample_t)
            for name, v in (("log_utime", ev.timestamp), ("sample", m.sample), ("applied_period", m.applied_period),
                            ("applied_flags", m.applied_flags)):
                c.int(row[col[name]], v, what + " " + name)
            c.time(row[col["t_s"]], m.t_ns * 1e-9, what + " t_s")
            c.floats(row, col, "y", m.volts, what)
            c.floats(row, col, "applied_u", m.applied_volts, what)
        print("BEAM_SAMPLES: %d rows: %d integers and %d values exact, %d times within %g s"
              % (len(data), c.ints, c.exact, c.timed, T_TOL))
        check_truth(self, log, csvdir)


def csv_columns(path):
    """beamlog's CSV as {column: float array}."""
    head, data = rows(path)
    a = np.array(data, dtype=float).reshape(len(data), len(head))
    return {h: a[:, i] for i, h in enumerate(head)}


def indexed(cols, prefix):
    k = 0
    while "%s%d" % (prefix, k) in cols:
        k += 1
    return np.column_stack([cols["%s%d" % (prefix, i)] for i in range(k)])


class LogArrays(unittest.TestCase):
    """lcmlog.to_arrays against beamlog's CSV of the same log (every row, with the repeats) and
    against the report's reading of that CSV (smartbeam.runs: the repeats dropped)."""

    @classmethod
    def setUpClass(cls):
        closed_loop(cls)
        cls.all = lcmlog.to_arrays(cls.log, drop_repeats=False)
        cls.a = lcmlog.to_arrays(cls.log)
        cls.g = gains.load_gains(os.path.join(cls.dir, "gen", "gains.json"))

    def test_sensor_batches_one_row_per_sample_without_the_start_request(self):
        s, c = self.all["BEAM_SENSORS"], csv_columns(os.path.join(self.csv, "BEAM_SENSORS.csv"))
        self.assertEqual(s.type, "sensor_batch_t")
        self.assertEqual(s.n, c["sample"].size)
        for name, col in (("log_utime", "log_utime"), ("period", "period"), ("sample", "sample"),
                          ("applied_period", "applied_period"), ("applied_flags", "applied_flags")):
            self.assertEqual(s[name].dtype, np.int64, name)
            np.testing.assert_array_equal(s[name], c[col].astype(np.int64), err_msg=name)
        np.testing.assert_array_equal(s.volts, indexed(c, "y"))
        np.testing.assert_array_equal(s.applied_volts, indexed(c, "applied_u"))
        self.assertLessEqual(float(np.abs(s.t - c["t_s"]).max()), T_TOL + 1e-15 * float(np.abs(s.t).max()))
        self.assertEqual(s.volts.shape, (s.n, self.g.p))
        # the plant's start request (period -1, no samples) is left out, and counted
        self.assertGreaterEqual(s.dropped["start requests"], 1)
        self.assertGreaterEqual(int(s.period.min()), 0)
        self.assertAlmostEqual(s.tau_s, self.g.tau_s, delta=1e-15)
        print("BEAM_SENSORS arrays: %r" % s)

    def test_commands_statuses_truth_as_beamlog(self):
        for channel, prefix, field, want_t in (("BEAM_CMD", "u", "volts", "period"),
                                               ("BEAM_CTRL_STATUS", "S", "sliding", "period"),
                                               ("BEAM_TRUTH", "u", "applied_volts", "t_s")):
            with self.subTest(channel):
                a, c = self.all[channel], csv_columns(os.path.join(self.csv, channel + ".csv"))
                if channel == "BEAM_TRUTH":  # the plant's closing message is not a period: left out
                    keep = (c["flags"].astype(np.int64) & lcmtypes.plant_truth_t.FLAG_STOPPED) == 0
                    self.assertEqual(a.dropped.get("closing messages"), int((~keep).sum()))
                    c = {k: v[keep] for k, v in c.items()}
                    np.testing.assert_array_equal(a.state, indexed(c, "x"))
                    np.testing.assert_array_equal(a.tip_w, c["tip_w_m"])
                self.assertEqual(a.n, c["period"].size)
                np.testing.assert_array_equal(a.period, c["period"].astype(np.int64))
                np.testing.assert_array_equal(a.log_utime, c["log_utime"].astype(np.int64))
                np.testing.assert_array_equal(a[field], indexed(c, prefix))
                t = a.period * self.g.tau_s if want_t == "period" else c["t_s"]
                self.assertLessEqual(float(np.abs(a.t - t).max()), T_TOL + 1e-12, channel)

    def test_repeats_dropped_as_the_report_reads_the_csv(self):
        r = runs.read_run("mimo", self.csv)
        for channel, table, key, pairs in (
                ("BEAM_SENSORS", r.sensors, "sample", (("volts", "y"), ("applied_volts", "applied_u"))),
                ("BEAM_CMD", r.cmd, "period", (("volts", "u"),)),
                ("BEAM_TRUTH", r.truth, "period", (("applied_volts", "u"), ("state", "x")))):
            with self.subTest(channel):
                a = self.a[channel]
                np.testing.assert_array_equal(a[key], table[key].astype(np.int64))
                for field, prefix in pairs:
                    np.testing.assert_array_equal(a[field], table.indexed(prefix), err_msg=field)
                self.assertTrue(np.all(np.diff(a[key]) > 0))
                self.assertEqual(a.n + a.dropped.get("repeats", 0), self.all[channel].n)

    def test_one_channel_and_the_names(self):
        s = lcmlog.to_arrays(self.log, "BEAM_CMD", tau_s=2e-3)
        self.assertIsInstance(s, lcmlog.Arrays)
        np.testing.assert_array_equal(s.t, s.period * 2e-3)
        self.assertRegex(repr(s), r"^<Arrays BEAM_CMD \(actuator_cmd_t\): \d+ rows: log_utime \d+, .*volts \d+x2")
        with self.assertRaises(AttributeError):
            s.no_such_field
        with self.assertRaises(KeyError):
            lcmlog.to_arrays(self.log, "NO_SUCH_CHANNEL")
        self.assertEqual(set(lcmlog.to_arrays(self.log, {"BEAM_CMD", "BEAM_TRUTH"})), {"BEAM_CMD", "BEAM_TRUTH"})

    def test_per_sample_messages(self):
        d = os.path.join(WORK, "samples")
        s = lcmlog.to_arrays(os.path.join(d, "run.lcmlog"), "BEAM_SAMPLES", drop_repeats=False)
        c = csv_columns(os.path.join(d, "csv", "BEAM_SAMPLES.csv"))
        self.assertEqual(s.type, "sensor_sample_t")
        np.testing.assert_array_equal(s.sample, c["sample"].astype(np.int64))
        np.testing.assert_array_equal(s.volts, indexed(c, "y"))
        self.assertLessEqual(float(np.abs(s.t - c["t_s"]).max()), T_TOL + 1e-12)


class Constants(unittest.TestCase):
    """The constants the report reads without the build (smartbeam.flags) are the messages' own."""

    def test_flags_are_the_generated_constants(self):
        pairs = [("FLAG_SAFE", lcmtypes.actuator_cmd_t.FLAG_SAFE), ("FLAG_SATURATED", lcmtypes.actuator_cmd_t.FLAG_SATURATED),
                 ("FLAG_FAULT", lcmtypes.actuator_cmd_t.FLAG_FAULT), ("FLAG_REACHING", lcmtypes.actuator_cmd_t.FLAG_REACHING),
                 ("FLAG_SHUTDOWN", lcmtypes.actuator_cmd_t.FLAG_SHUTDOWN),
                 ("FLAG_REJECTED", lcmtypes.actuator_cmd_t.FLAG_REJECTED),
                 ("TRUTH_NO_COMMAND", lcmtypes.plant_truth_t.FLAG_NO_COMMAND),
                 ("TRUTH_CLAMPED", lcmtypes.plant_truth_t.FLAG_CLAMPED),
                 ("TRUTH_STOPPED", lcmtypes.plant_truth_t.FLAG_STOPPED),
                 ("TRUTH_WATCHDOG", lcmtypes.plant_truth_t.FLAG_WATCHDOG),
                 ("TRUTH_LATE", lcmtypes.plant_truth_t.FLAG_LATE),
                 ("STATE_RUNNING", lcmtypes.controller_status_t.STATE_RUNNING)]
        for name, want in pairs:
            self.assertEqual(getattr(wireflags, name), want, name)

    def test_generated_modules_need_only_struct_and_io(self):
        import ast
        d = os.path.dirname(lcmtypes.__file__)
        for f in sorted(os.listdir(d)):
            if not f.endswith(".py") or f == "__init__.py":
                continue
            with open(os.path.join(d, f)) as fh:
                tree = ast.parse(fh.read())
            mods = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
            mods |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
            self.assertLessEqual(mods, {"struct", "io", "cStringIO"}, f)

    def test_lcm_convention_names(self):
        import smartbeam
        self.assertIs(smartbeam.actuator_cmd_t, lcmtypes.actuator_cmd_t)
        with self.assertRaises(AttributeError):
            smartbeam.no_such_type_t


if __name__ == "__main__":
    if len(sys.argv) < 4:
        sys.exit("usage: test_lcmlog.py BUILD/python BUILD SOURCE_DIR [unittest args]")
    PYDIR, BUILD, SRC = (os.path.abspath(a) for a in sys.argv[1:4])
    sys.dont_write_bytecode = True
    sys.path.insert(0, PYDIR)
    from smartbeam import flags as wireflags, gains, lcmlog, lcmtypes, runs  # noqa: E402
    unittest.main(argv=[sys.argv[0]] + sys.argv[4:], verbosity=2)
