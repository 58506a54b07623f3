#!/usr/bin/env python3
"""beamctl under systemd's notify protocol, with this test playing systemd (no systemd as PID 1
here): it binds its own NOTIFY_SOCKET (a unix datagram socket), starts beamctl with
WATCHDOG_USEC and WATCHDOG_PID (beamctl's own PID, as systemd sets it) and the realtime plant
beamsim over shm://, and checks, from the time each datagram arrives:

  ready     READY=1 once the loop runs (before any data), and no WATCHDOG=1 before the plant
            serves the first period;
  rhythm    while periods are served, WATCHDOG=1 every WATCHDOG_USEC/2: each gap below
            WATCHDOG_USEC (what systemd needs: a longer gap is a restart), the median within
            WATCHDOG_USEC/2 +- 20 %;
  loop stopped (SIGSTOP of beamctl, the plant running on: a stalled loop) no ping during the
            stop; after SIGCONT the rhythm is back once the loop serves again;
  plant stopped (SIGSTOP of beamsim: the data stalls, beamctl runs on, answering with the safe
            output) no ping later than WATCHDOG_USEC/2 + TOL after the stop, STATUS= "not serving";
  plant gone (the stopped beamsim killed) still no ping, beamctl lives on (systemd would have
            restarted it WATCHDOG_USEC after the last ping);
  plant restarted (a new beamsim, as a restarted DAQ) the rhythm is back, beamctl not restarted;
  stop      SIGTERM: STOPPING=1, exit 0; READY=1 was sent once.
(A stopped beamsim is not let go on: on SIGCONT it runs the periods it missed late, about 1 s
behind its grid, and beamctl drops most of that old data, as it should.)
Then beamctl with NOTIFY_SOCKET and no WATCHDOG_USEC: READY=1 and STATUS=, never WATCHDOG=1.
(A loop that hangs while the notify thread lives is controller.notify's case: the count of
periods served stops, and with it the pings.)

usage: test_watchdog.py BEAMCTL BEAMSIM BEAMGEN
"""
import os
import shutil
import signal
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time

WATCHDOG_S = 0.2          # WATCHDOG_USEC = 200 ms: pings every 100 ms
TOL_S = 0.08              # wake-up and scheduling tolerance of a ping on a loaded 2-core host
PHASE_S = 2.0             # serving phases
STALL_S = 1.0             # each stop

BEAMCTL, BEAMSIM, BEAMGEN = sys.argv[1:4]
failures = []
lis = None


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)


SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)  # Linux; the control message has the same number


class Listener:
    """The NOTIFY_SOCKET end: every datagram with its arrival time on the CLOCK_MONOTONIC scale of
    time.monotonic(), from the kernel's receive timestamp (SO_TIMESTAMPNS, CLOCK_REALTIME), so that
    this thread's own scheduling delays under load do not count against beamctl."""

    def __init__(self, path):
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)
        self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        self.sock.settimeout(0.05)
        self.msgs = []  # (t, {key: value})
        self.lock = threading.Lock()
        self.stop = False
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        while not self.stop:
            try:
                data, anc, _, _ = self.sock.recvmsg(4096, socket.CMSG_SPACE(16))
            except socket.timeout:
                continue
            t = time.monotonic()
            for level, kind, raw in anc:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(raw) >= 16:
                    sec, nsec = struct.unpack("qq", raw[:16])
                    t = sec + nsec * 1e-9 - (time.time() - time.monotonic())
            fields = dict(line.split("=", 1) for line in data.decode().split("\n") if "=" in line)
            with self.lock:
                self.msgs.append((t, fields))

    def times(self, key, t0=0.0, t1=float("inf")):
        with self.lock:
            return [t for t, f in self.msgs if key in f and t0 <= t < t1]

    def values(self, key, t0=0.0, t1=float("inf")):
        with self.lock:
            return [f[key] for t, f in self.msgs if key in f and t0 <= t < t1]

    def wait_for(self, key, timeout, t0=0.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.times(key, t0):
                return self.times(key, t0)[0]
            time.sleep(0.01)
        return None

    def close(self):
        self.stop = True
        self.thread.join(2)
        self.sock.close()


def start_ctl(work, sock, url, watchdog):
    env = dict(os.environ, NOTIFY_SOCKET=sock)
    env.pop("WATCHDOG_USEC", None)
    env.pop("WATCHDOG_PID", None)
    cmd = [BEAMCTL, "--gains", f"{work}/g/gains.json", "--url", url, "--clock", "realtime"]
    if watchdog:
        env["WATCHDOG_USEC"] = str(int(WATCHDOG_S * 1e6))
        # systemd sets WATCHDOG_PID to the service's main PID: sh's PID is beamctl's after exec
        cmd = ["sh", "-c", 'WATCHDOG_PID=$$ exec "$@"', "sh"] + cmd
    return subprocess.Popen(cmd, env=env, stderr=open(f"{work}/ctl{int(watchdog)}.err", "w"))


def start_sim(work, url, i):
    return subprocess.Popen([BEAMSIM, "-f", f"{work}/g/model.json", "--url", url, "--clock", "realtime",
                             "--duration", "60", "--model", "reduced", "--integrator", "zoh",
                             "--disturbance", "noise", "--dist-amplitude", "2"],
                            stderr=open(f"{work}/sim{i}.err", "w"))


def gaps(ts):
    return [b - a for a, b in zip(ts, ts[1:])]


def unexplained_gaps(ts):
    """The gaps between pings that skipped a look (over 3/4 WATCHDOG_USEC) with no STATUS= "not
    serving" in them: a look that found no period served says so once, so a gap with that message
    is the plant's (beamsim on a loaded host falls behind its clock, and beamctl drops its late
    data: no period served, rightly no ping); one without it is a look that came late, the notify
    thread's. Returns (unexplained, explained) gap lengths."""
    bad, ok = [], []
    for a, b in zip(ts, ts[1:]):
        if b - a > 0.75 * WATCHDOG_S:
            said = any(s.startswith("not serving") for s in lis.values("STATUS", a, b))
            (ok if said else bad).append(b - a)
    return bad, ok


def check_resumed(what, t0):
    """The rhythm is back, not a single ping: the first look after a stop may still count the
    periods served before it; from WATCHDOG_USEC after t0 (a SIGCONT, a start) on, a ping at every
    look that found periods served."""
    ts = lis.times("WATCHDOG", t0 + WATCHDOG_S, time.monotonic())
    bad, ok = unexplained_gaps(ts)
    check(len(ts) >= 5 and not bad, "%s: the rhythm is back (%d pings in the second after, max gap %.1f ms; "
          "%d gap(s) while the plant fell behind, %d late look(s))" %
          (what, len(ts), max(gaps(ts)) * 1e3 if len(ts) > 1 else float("nan"), len(ok), len(bad)))


def main():
    version = subprocess.run([BEAMCTL, "--version"], capture_output=True, text=True).stdout
    if "sd_notify: libsystemd" not in version:
        print("SKIP: this beamctl was built without libsystemd (%s): nothing to notify with; install "
              "libsystemd-dev (tools/install_deps.sh) and rebuild" % version.strip().splitlines()[-1])
        sys.exit(77)
    work = tempfile.mkdtemp()
    name = f"wd{os.getpid()}"
    url = f"shm://{name}"
    procs = []
    global lis
    try:
        subprocess.run([BEAMGEN, "--out", f"{work}/g", "-q"], check=True)
        sock = f"{work}/notify.sock"
        lis = Listener(sock)

        t_start = time.monotonic()
        ctl = start_ctl(work, sock, url, True)
        procs.append(ctl)
        t_ready = lis.wait_for("READY", 10)
        check(t_ready is not None, "READY=1 once the loop runs%s" %
              (" (%.0f ms after the start)" % ((t_ready - t_start) * 1e3) if t_ready else ""))
        if t_ready is None:
            return
        time.sleep(3 * WATCHDOG_S)
        check(not lis.times("WATCHDOG"), "no WATCHDOG=1 before the first period is served (no data yet)")

        sim = start_sim(work, url, 1)
        procs.append(sim)
        t_sim = time.monotonic()
        t_first = lis.wait_for("WATCHDOG", 5, t_sim)
        check(t_first is not None, "WATCHDOG=1 once periods are served%s" %
              (" (%.0f ms after beamsim started)" % ((t_first - t_sim) * 1e3) if t_first else ""))
        if t_first is None:
            return
        time.sleep(PHASE_S)
        t_end = time.monotonic()
        ts = lis.times("WATCHDOG", t_first, t_end)
        g = gaps(ts)
        med = statistics.median(g) if g else float("nan")
        print("  rhythm: %d pings in %.2f s, gap median %.1f ms, min %.1f, max %.1f (WATCHDOG_USEC %.0f ms)" %
              (len(ts), t_end - t_first, med * 1e3, min(g) * 1e3, max(g) * 1e3, WATCHDOG_S * 1e3))
        bad, ok = unexplained_gaps(ts)
        check(len(g) >= PHASE_S / (WATCHDOG_S / 2) - 2 - 3 * len(ok),
              "a ping every WATCHDOG_USEC/2 while serving (%d gaps)" % len(g))
        check(not bad, "a ping at every look that found periods served: no late look (%d; %d gap(s) while the "
              "plant fell behind its clock, said in STATUS=)" % (len(bad), len(ok)))
        check(max(g) < WATCHDOG_S or ok, "every gap below WATCHDOG_USEC while the plant kept up (max %.1f ms)" %
              (max(g) * 1e3))
        check(abs(med - WATCHDOG_S / 2) < 0.2 * WATCHDOG_S / 2, "median gap %.1f ms within 20 %% of %.0f ms" %
              (med * 1e3, WATCHDOG_S / 2 * 1e3))
        status = lis.values("STATUS", t_first, t_end)
        check(any(s.startswith("serving: ") for s in status), "STATUS= says serving (%s)" % (status[-1] if status else "none"))

        # the loop stalls: beamctl stopped (its notify thread with it), the plant runs on
        os.kill(ctl.pid, signal.SIGSTOP)
        t_stop = time.monotonic()
        time.sleep(STALL_S)
        t_cont = time.monotonic()
        during = lis.times("WATCHDOG", t_stop + TOL_S, t_cont)
        check(not during, "loop stopped: no ping during the stop (%d)" % len(during))
        os.kill(ctl.pid, signal.SIGCONT)
        t_back = lis.wait_for("WATCHDOG", 3, t_cont)
        check(t_back is not None, "loop continued: pings again once it serves%s" %
              (" (%.0f ms after SIGCONT)" % ((t_back - t_cont) * 1e3) if t_back else ""))
        time.sleep(1.0)
        check_resumed("loop continued", t_cont)

        # the data stalls: the plant stopped, beamctl runs on (its safe outputs are not served periods)
        os.kill(sim.pid, signal.SIGSTOP)
        t_stop = time.monotonic()
        time.sleep(STALL_S)
        late = lis.times("WATCHDOG", t_stop + WATCHDOG_S / 2 + TOL_S)
        last = lis.times("WATCHDOG", 0, time.monotonic())
        print("  plant stopped: last ping %.1f ms after SIGSTOP" % ((last[-1] - t_stop) * 1e3))
        check(not late, "plant stopped: no ping later than WATCHDOG_USEC/2 + %.0f ms after the stop (%d)" %
              (TOL_S * 1e3, len(late)))
        check(any(s.startswith("not serving") for s in lis.values("STATUS", t_stop)),
              "plant stopped: STATUS= says not serving (%s)" % (lis.values("STATUS", t_stop) or ["none"])[-1])
        check(ctl.poll() is None, "plant stopped: beamctl runs on")

        # the data is gone: the stopped plant killed; still no ping, beamctl lives on (systemd would
        # have restarted it WATCHDOG_USEC after the last ping)
        t_kill = time.monotonic()
        sim.kill()
        sim.wait()
        time.sleep(STALL_S)
        late = lis.times("WATCHDOG", t_stop + WATCHDOG_S / 2 + TOL_S)
        check(not late, "plant gone: no ping since (%d)" % len(late))
        check(ctl.poll() is None, "plant gone: beamctl runs on")

        # a new plant (a restarted DAQ): served again, the pings come back without a restart of beamctl
        sim = start_sim(work, url, 2)
        procs.append(sim)
        t_sim = time.monotonic()
        t_back = lis.wait_for("WATCHDOG", 5, t_sim)
        check(t_back is not None, "plant restarted: pings again%s" %
              (" (%.0f ms after beamsim started)" % ((t_back - t_sim) * 1e3) if t_back else ""))
        time.sleep(1.0)
        check_resumed("plant restarted", t_sim)
        sim.send_signal(signal.SIGTERM)
        sim.wait(10)

        t_term = time.monotonic()
        ctl.send_signal(signal.SIGTERM)
        rc = ctl.wait(10)
        check(rc == 0, "SIGTERM: exit status %d" % rc)
        check(lis.wait_for("STOPPING", 2, t_term) is not None, "SIGTERM: STOPPING=1")
        check(len(lis.times("READY")) == 1, "READY=1 sent once (%d)" % len(lis.times("READY")))

        # NOTIFY_SOCKET without WATCHDOG_USEC: READY and STATUS, no pings
        t0 = time.monotonic()
        ctl = start_ctl(work, sock, url, False)
        procs.append(ctl)
        check(lis.wait_for("READY", 10, t0) is not None, "no watchdog: READY=1")
        time.sleep(0.3)
        ctl.send_signal(signal.SIGTERM)
        rc = ctl.wait(10)
        check(rc == 0 and not lis.times("WATCHDOG", t0), "no watchdog: no WATCHDOG=1, exit status %d" % rc)
    finally:
        for p in procs:
            if p.poll() is None:
                try:
                    os.kill(p.pid, signal.SIGCONT)
                except ProcessLookupError:
                    pass
                p.kill()
                p.wait()
        if lis:
            lis.close()
        if failures:
            for f in sorted(os.listdir(work)):
                if f.endswith(".err"):
                    print("--- %s:\n%s" % (f, open(os.path.join(work, f)).read()[-1500:]))
        shutil.rmtree(work, ignore_errors=True)
        try:
            os.unlink(f"/dev/shm/smartbeam.{name}")
        except FileNotFoundError:
            pass


main()
print("FAILED: %d check(s)" % len(failures) if failures else "all checks passed")
sys.exit(1 if failures else 0)
