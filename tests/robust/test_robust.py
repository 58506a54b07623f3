#!/usr/bin/python3
"""robust.performance: the shipped gain table at +-200 V driving perturbed full-order beams, each
against its own open loop (docs/design/timing.md, "Robust performance").

The table is designed once on the nominal beam; each plant is the same beam with one property
changed (tools/run_one.sh --plant-set: a beamgen override for the plant's model only). Every run is
a real beamctl + beamsim pair in lockstep over udpm on the full-order model with the exact
zero-order hold (deterministic, fast), logged, converted and reported by the project's own tools
(smartbeam.report); the criteria are checked on the report's summary.json:

  all six perturbed plants: settling (2 % envelope) <= 0.8 x and RMS tip < 1 x that plant's open loop
  the four near ones (face stiffness x0.95 / x1.05, face density x1.05, Rayleigh beta x0.5): every
    sensor's RMS after the pulse <= 1.03 x open loop
  stiffness x0.9 / x1.1 (the verification's plants): every sensor's RMS after the pulse <= 1.06 x
  the nominal beam: the design's acceptance (settling <= 0.8 x, RMS tip < 1 x, no sensor above 1 x,
    saturated at most 0.2 s)

usage: test_robust.py SOURCE_DIR BUILD_DIR [WORK_DIR]     exit 0 all met, 1 otherwise (the table printed)
"""
import json
import os
import subprocess
import sys
import tempfile

# the beam's properties (tools/config/beam.toml): a perturbation scales them
FACE_Q11, FACE_G13, FACE_RHO = 211e9, 78.7e9, 8030.0
PIEZO_Q11, PIEZO_G13, PIEZO_D15 = 68.4e9, 24.8e9, 1.34e-9
FOAM_Q11, FOAM_G13 = 85.5e6, 9.99e6
BETA = 0.0001


def stiffness(s):
    """Every modulus x s, so that K scales by s; d15 / s keeps the piezo coupling e15 = G13 d15
    (the actuators' and sensors' rows) as it was: the stiffness alone changes."""
    return ["materials.face.Q11_pa=%r" % (FACE_Q11 * s), "materials.face.G13_pa=%r" % (FACE_G13 * s),
            "materials.piezo.Q11_pa=%r" % (PIEZO_Q11 * s), "materials.piezo.G13_pa=%r" % (PIEZO_G13 * s),
            "materials.piezo.d15_m_per_v=%r" % (PIEZO_D15 / s),
            "materials.foam.Q11_pa=%r" % (FOAM_Q11 * s), "materials.foam.G13_pa=%r" % (FOAM_G13 * s)]


# (name, what, beamgen overrides of the plant, sensor limit after the pulse)
PLANTS = [
    ("nominal", "the design's beam", [], 1.0),
    ("face_stiffness_x0.95", "face stiffness x0.95",
     ["materials.face.Q11_pa=%r" % (FACE_Q11 * 0.95), "materials.face.G13_pa=%r" % (FACE_G13 * 0.95)], 1.03),
    ("face_stiffness_x1.05", "face stiffness x1.05",
     ["materials.face.Q11_pa=%r" % (FACE_Q11 * 1.05), "materials.face.G13_pa=%r" % (FACE_G13 * 1.05)], 1.03),
    ("face_density_x1.05", "face density x1.05", ["materials.face.rho_kg_m3=%r" % (FACE_RHO * 1.05)], 1.03),
    ("beta_x0.5", "Rayleigh beta x0.5", ["damping.rayleigh_beta=%r" % (BETA * 0.5)], 1.03),
    ("stiffness_x0.9", "stiffness x0.9", stiffness(0.9), 1.06),
    ("stiffness_x1.1", "stiffness x1.1", stiffness(1.1), 1.06),
]
SETTLE_MAX, SATURATED_MAX_S = 0.8, 0.2


def run(src, build, out, sets, open_loop):
    cmd = [os.path.join(src, "tools", "run_one.sh"), "--out", out, "--build", build, "--model", "full",
           "--integrator", "zoh", "--duration", "1.0"]
    for s in sets:
        cmd += ["--plant-set", s]
    if open_loop:
        cmd.append("--open-loop")
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        raise RuntimeError("%s failed (%d):\n%s%s" % (" ".join(cmd), p.returncode, p.stdout, p.stderr))


def report(src, build, work, name):
    out = os.path.join(work, name, "report")
    env = dict(os.environ, PYTHONPATH=os.path.join(build, "python"))
    cmd = ["/usr/bin/python3", "-m", "smartbeam.report", "--run", "open_loop=" + os.path.join(work, name, "open", "csv"),
           "--run", "mimo=" + os.path.join(work, name, "mimo", "csv"), "--out", out]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    if p.returncode != 0:
        raise RuntimeError("report of %s failed:\n%s%s" % (name, p.stdout, p.stderr))
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def main(argv):
    if len(argv) not in (3, 4):
        print(__doc__)
        return 2
    src, build = os.path.abspath(argv[1]), os.path.abspath(argv[2])
    work = argv[3] if len(argv) == 4 else tempfile.mkdtemp(prefix="smartbeam-robust-")
    rows, bad = [], []
    for name, what, sets, sensor_max in PLANTS:
        for kind, open_loop in (("open", True), ("mimo", False)):
            run(src, build, os.path.join(work, name, kind), sets, open_loop)
        s = report(src, build, work, name)
        m = s["runs"]["mimo"]
        r = m.get("ratios_to_open_loop") or {}
        settle, tip = r.get("settling_time"), r.get("rms_tip")
        sens = r.get("rms_sensor_after_pulse") or {}
        sat = m["actuators"]["saturation_time_s"]
        worst = max(sens.values()) if sens and None not in sens.values() else None
        checks = [(settle is not None and settle <= SETTLE_MAX, "settling %s > %g" % (settle, SETTLE_MAX)),
                  (tip is not None and tip < 1, "RMS tip %s >= 1" % tip),
                  (worst is not None and worst <= sensor_max, "sensor RMS after the pulse %s > %g" % (sens, sensor_max))]
        if name == "nominal":
            checks.append((sat is not None and sat <= SATURATED_MAX_S, "saturated %s s > %g" % (sat, SATURATED_MAX_S)))
        fails = [why for ok, why in checks if not ok]
        bad += ["%s: %s" % (what, f) for f in fails]
        rows.append((what, settle, tip, sens, sat, sensor_max, "ok" if not fails else "FAIL"))
    print("%-24s %9s %8s %-28s %9s %7s" % ("truth plant", "settling", "RMS tip", "sensor RMS after the pulse",
                                           "sat. [s]", "verdict"))
    for what, settle, tip, sens, sat, smax, verdict in rows:
        sl = ", ".join("%s %.3f" % (k, v) for k, v in sens.items())
        print("%-24s %9.3f %8.3f %-28s %9.3f %7s  (sensors <= %g)" % (what, settle, tip, sl, sat, verdict, smax))
    for b in bad:
        print("FAIL: " + b)
    print("robust.performance: %d plants, %d failures (runs in %s)" % (len(rows), len(bad), work))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
