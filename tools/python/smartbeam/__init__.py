"""smartbeam: the Python side of the smartbeam MROF-DSMC vibration control project.

Modules (one concern each):
  smartbeam.report     the command `python3 -m smartbeam.report` (installed: smartbeam-report): the
                       report of a set of runs, from beamlog's CSV files (summarize: its summary)
  smartbeam.runs       reading a run folder (the CSV files, gains.json and model.json beside them:
                       smartbeam.runs.read_run)
  smartbeam.metrics    the metrics of a run (pure functions, and their definitions); the tip on the
                       fine grid (every sample instant) when the log has it
  smartbeam.loop       the closed loop in one process: runs beamloop (tools/cloop), its runs as arrays
  smartbeam.bound      what the actuators allow: the full-state bang-bang reference at a voltage limit
                       and the fraction of its improvement a run realised (docs/bound.md)
  smartbeam.study      the command `python3 -m smartbeam.study SPEC --out DIR`: a design study over
                       the geometry and the hardware, on a Dask cluster (docs/study.md)
  smartbeam.claims     the verdicts: the paper's claims and the design's acceptance
  smartbeam.plots      the figures (matplotlib): each function returns its Figure
  smartbeam.markdown   report.md
  smartbeam.numfmt     numbers as the text writes them
  smartbeam.flags      the messages' flag constants the report reads
  smartbeam.progress   progress and warnings on stderr
  smartbeam.lcmlog     LCM log files read in pure Python, messages decoded by fingerprint, a log as
                       numpy arrays per channel (smartbeam.lcmlog.to_arrays); the command
                       `python3 -m smartbeam.lcmlog` (installed: smartbeam-log)
  smartbeam.model      model.json loaded and checked (smartbeam.model.load_model)
  smartbeam.gains      gains.json loaded and checked (smartbeam.gains.load_gains)
  smartbeam.systems    Model / Gains as scipy.signal and python-control systems (to_scipy, to_control)
  smartbeam.jsonfile   strict JSON reading: every refusal names the file and the key
  smartbeam.lcmtypes   the message types: lcm-gen --python of lcmtypes/*.lcm, kept generated in the
                       tree (tools/python/gen_lcmtypes.sh regenerates them after a change of a .lcm)

The message types are also reachable as LCM's own Python convention names them, from the
package of the .lcm files (`package smartbeam;`): `from smartbeam import actuator_cmd_t`.
"""

__version__ = "0.1.0"

_TYPES = ("actuator_cmd_t", "controller_status_t", "plant_truth_t", "sensor_batch_t", "sensor_sample_t")


def __getattr__(name):
    # PEP 562: smartbeam.<type> imports the generated modules only when a type is asked for (the
    # report needs none of them).
    if name in _TYPES:
        from . import lcmtypes
        return getattr(lcmtypes, name)
    raise AttributeError("module 'smartbeam' has no attribute %r" % name)
