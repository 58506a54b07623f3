"""The closed loop in one process from Python: runs `beamloop` (tools/cloop, the law and the
simulated beam linked together, exact ZOH) and returns its runs as numpy arrays.

    from smartbeam.loop import run_loop
    res = run_loop("gen/model.json", runs={"open": "open", "mrof": "mrof", "bb1": "bangbang1"})
    res.runs["mrof"]["tip_w"]    # the tip at every sample instant t = i Delta [m]
    res.summary["runs"]["mrof"]  # beamloop's counts (saturated commands, peak demand, CPU time)

The program is found, in this order: the `beamloop` argument, $SMARTBEAM_BEAMLOOP, the build tree
beside this package (BUILD/python/smartbeam -> BUILD/bin/beamloop), the installation's bin/ (the
package below PREFIX/lib/python3*/dist-packages), the PATH."""

import json
import os
import shutil
import subprocess
import tempfile

import numpy as np


class LoopError(RuntimeError):
    """beamloop refused or failed: the message is its stderr's last lines."""


def find_beamloop(explicit=None):
    """The path of beamloop, or None."""
    here = os.path.dirname(os.path.abspath(__file__))
    cands = [explicit, os.environ.get("SMARTBEAM_BEAMLOOP"),
             os.path.join(os.path.dirname(os.path.dirname(here)), "bin", "beamloop")]
    up = here
    for _ in range(4):  # PREFIX/lib/python3.11/dist-packages/smartbeam -> PREFIX/bin
        up = os.path.dirname(up)
    cands.append(os.path.join(up, "bin", "beamloop"))
    for c in cands:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    return shutil.which("beamloop")


class LoopResult:
    """beamloop's summary (a dict, its JSON) and its runs: {name: {array name: ndarray}}; the
    fine-grid time t = i Delta of every run in `t`."""

    def __init__(self, summary, runs):
        self.summary, self.runs = summary, runs
        self.delta_s = summary["delta_s"]
        n = next(iter(runs.values()))["tip_w"].size if runs else 0
        self.t = np.arange(n) * self.delta_s


def _scratch_dir():
    return "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else None


def run_loop(model, gains=None, runs=None, duration=1.0, plant="full", integrator="zoh", limit=None,
             bang_volts=None, plant_args=(), allow_unverified=False, beamloop=None, timeout=600):
    """Runs beamloop on model.json (and gains.json: beside the model unless given) with `runs`
    ({name: law}, law mrof | open | bangbangK; default {"mrof": "mrof"}), the plant `plant` and
    `integrator`, `limit` (None: the table's; a number or "inf"), `bang_volts`, and further
    beamsim-style options in plant_args (--disturbance ..., --seed ..., --sensor-noise ...).
    Returns a LoopResult; raises LoopError when beamloop is missing, refuses or fails."""
    exe = find_beamloop(beamloop)
    if exe is None:
        raise LoopError("beamloop not found (build it: cmake --build BUILD --target beamloop; or set "
                        "SMARTBEAM_BEAMLOOP)")
    runs = runs or {"mrof": "mrof"}
    fd, arrays = tempfile.mkstemp(prefix="beamloop-", suffix=".f64", dir=_scratch_dir())
    os.close(fd)
    cmd = [exe, "--model-file", model, "--model", plant, "--integrator", integrator, "--duration", repr(float(duration)),
           "--arrays", arrays, "--quiet"]
    if gains:
        cmd += ["--gains", gains]
    if limit is not None:
        cmd += ["--limit", str(limit)]
    if bang_volts is not None:
        cmd += ["--bang-volts", repr(float(bang_volts))]
    if allow_unverified:
        cmd.append("--allow-unverified")
    for name, law in runs.items():
        cmd += ["--run", "%s=%s" % (name, law)]
    cmd += list(plant_args)
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if p.returncode != 0:
            raise LoopError("beamloop (exit %d): %s" % (p.returncode, " ".join(p.stderr.strip().splitlines()[-3:])))
        summary = json.loads(p.stdout)
        raw = np.fromfile(arrays, dtype="<f8")
    finally:
        os.unlink(arrays)
    out = {}
    for a in summary["arrays"]:
        run, _, what = a["name"].partition(".")
        rows, cols = a["shape"]
        v = raw[a["offset"]:a["offset"] + rows * cols].reshape(rows, cols)
        out.setdefault(run, {})[what] = v[:, 0] if cols == 1 and what not in ("y", "u", "cmd", "cmd_demand") else v
    return LoopResult(summary, out)
