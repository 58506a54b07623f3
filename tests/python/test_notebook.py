#!/usr/bin/python3
"""The example notebook tools/python/examples/run_and_model.ipynb, executed headless as a user
would (jupyter nbconvert --to notebook --execute, an IPython kernel, matplotlib's inline backend)
on runs this test makes (tools/run_one.sh: an open loop and a MIMO loop beside it, reduced model,
exact ZOH): every cell runs without error; it loads the run (the one-line reprs of Model and Gains,
the log's arrays), shows the report's figures and its own inline (PNG outputs), and its
comparison of the measured open loop with scipy.signal's simulation of the model (dlsim over
Delta, lsim of the continuous system) agrees within SIM_TOL. The notebook in the tree is kept
without outputs.

usage: test_notebook.py BUILD/python BUILD SOURCE_DIR [unittest arguments]
Run by the interpreter of the project's .venv (tools/install_deps.sh: nbconvert, nbclient,
ipykernel from PyPI); exit 77 (skipped, with the reason) where they are not importable.
"""

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

PYDIR = BUILD = SRC = None
WORK = None
SKIP = 77
SIM_TOL = 1e-9  # reduced model, exact ZOH: the plant is the model (measured 7e-16 dlsim, 7e-14 lsim)
NOTEBOOK = ("tools", "python", "examples", "run_and_model.ipynb")
RESULT = None


def run_chain(out, *args):
    cmd = [os.path.join(SRC, "tools", "run_one.sh"), "--out", out, "--build", BUILD, "--model", "reduced",
           "--integrator", "zoh", "--duration", "0.3"] + list(args)
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    if p.returncode != 0:
        raise RuntimeError("run_one.sh %s: exit %d\n%s\n%s" % (" ".join(args), p.returncode, p.stdout, p.stderr))


def setUpModule():
    global WORK, RESULT
    WORK = tempfile.mkdtemp(prefix="smartbeam-notebook-")
    runs = os.path.join(WORK, "runs")
    run_chain(os.path.join(runs, "open_loop"), "--open-loop")
    run_chain(os.path.join(runs, "mimo"), "--structure", "mimo")
    env = dict(os.environ, SMARTBEAM_RUN=os.path.join(runs, "open_loop"), PYTHONPATH=PYDIR,
               PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""),
               MPLCONFIGDIR=os.path.join(WORK, "mpl"), IPYTHONDIR=os.path.join(WORK, "ipython"),
               JUPYTER_RUNTIME_DIR=os.path.join(WORK, "jupyter-runtime"), JUPYTER_PLATFORM_DIRS="1")
    out = os.path.join(WORK, "executed")
    cmd = [sys.executable, "-m", "nbconvert", "--to", "notebook", "--execute", "--ExecutePreprocessor.timeout=240",
           "--output-dir", out, os.path.join(SRC, *NOTEBOOK)]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300, cwd=WORK)
    if p.returncode != 0:
        raise RuntimeError("%s: exit %d\n%s" % (" ".join(cmd), p.returncode, p.stderr[-6000:]))
    with open(os.path.join(out, NOTEBOOK[-1])) as f:
        RESULT = json.load(f)


def tearDownModule():
    if WORK:
        shutil.rmtree(WORK, ignore_errors=True)


def outputs(nb):
    return [o for c in nb["cells"] if c["cell_type"] == "code" for o in c["outputs"]]


def text(nb):
    return "".join("".join(o.get("text", "")) for o in outputs(nb) if o["output_type"] == "stream")


class Notebook(unittest.TestCase):

    def test_every_cell_ran(self):
        errors = [o for o in outputs(RESULT) if o["output_type"] == "error"]
        self.assertEqual(errors, [], "\n".join("%s: %s" % (e["ename"], e["evalue"]) for e in errors))
        counts = [c["execution_count"] for c in RESULT["cells"] if c["cell_type"] == "code"]
        self.assertEqual(counts, list(range(1, len(counts) + 1)))

    def test_it_loaded_the_run_with_the_package_under_test(self):
        t = text(RESULT)
        self.assertIn("smartbeam from %s" % os.path.join(PYDIR, "smartbeam"), t)
        self.assertRegex(t, r"<Model \S+/open_loop/gen/model\.json: n=\d+ m=2 p=2 q=1, ")
        self.assertRegex(t, r"<Gains \S+: mimo n=\d+ m=2 p=2 N=\d+, ")
        self.assertRegex(t, r"<Arrays BEAM_SENSORS \(sensor_batch_t\): \d+ rows: ")
        self.assertIn("runs: ['open_loop', 'mimo']", t)

    def test_figures_inline(self):
        pngs = [o for o in outputs(RESULT) if o["output_type"] == "display_data" and "image/png" in o.get("data", {})]
        self.assertGreaterEqual(len(pngs), 5)  # 4 of the report's and the comparison

    def test_open_loop_matches_scipy(self):
        t = text(RESULT)
        for how in ("dlsim", "lsim"):
            m = re.search(r"max \|y_log - y_%s\| +/ max \|y_log\| = (\S+)" % how, t)
            self.assertIsNotNone(m, t[-2000:])
            self.assertLessEqual(float(m.group(1)), SIM_TOL, how)
            print("open loop against scipy.signal.%s: relative difference %s" % (how, m.group(1)))

    def test_the_tree_keeps_it_without_outputs(self):
        with open(os.path.join(SRC, *NOTEBOOK)) as f:
            nb = json.load(f)
        for c in nb["cells"]:
            if c["cell_type"] == "code":
                self.assertEqual((c["outputs"], c["execution_count"]), ([], None), "".join(c["source"])[:60])


if __name__ == "__main__":
    if len(sys.argv) < 4:
        sys.exit("usage: test_notebook.py BUILD/python BUILD SOURCE_DIR [unittest args]")
    PYDIR, BUILD, SRC = (os.path.abspath(a) for a in sys.argv[1:4])
    sys.dont_write_bytecode = True
    missing = []
    for mod in ("nbconvert", "nbclient", "ipykernel", "scipy", "matplotlib_inline"):
        try:
            __import__(mod)
        except ImportError as e:
            missing.append("%s (%s)" % (mod, e))
    if missing:
        print("SKIP: %s cannot import %s: the notebook's test needs the project's .venv: run tools/install_deps.sh "
              "(it says why it could not make it), then configure again (cmake -S . -B BUILD: the test takes "
              ".venv/bin/python3 where it exists; -DSMARTBEAM_PYTHON_NOTEBOOK=PYTHON names another interpreter)"
              % (sys.executable, ", ".join(missing)))
        sys.exit(SKIP)
    unittest.main(argv=[sys.argv[0]] + sys.argv[4:], verbosity=2)
