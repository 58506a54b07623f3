#!/usr/bin/python3
"""pip install tools/python, and pip install -e tools/python, as a user does it from a source
checkout: no CMake, no lcm-gen, no build folder. Each into a scratch venv made with
--system-site-packages (Debian's numpy and matplotlib satisfy the dependencies), offline
(--no-index --no-build-isolation: the venv's own setuptools builds it; nothing is downloaded), from
a copy of tools/python (pip builds in the source folder: the tree stays clean). Then, from another
folder: smartbeam, its message types and the loaders import from the installed package, the
commands smartbeam-log and smartbeam-report run, and an editable install sees an edit of the
source at once.

usage: test_pip_install.py SOURCE_DIR [unittest arguments]
Exit 77 (skipped) when python3 -m venv cannot make a venv with pip (python3-venv missing).
"""

import os
import shutil
import subprocess
import sys
import tempfile
import unittest

SRC = None
WORK = None
SKIP = 77


def run(cmd, cwd=None, timeout=240):
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if p.returncode != 0:
        raise AssertionError("%s: exit %d\n%s\n%s" % (" ".join(cmd), p.returncode, p.stdout[-3000:], p.stderr[-3000:]))
    return p.stdout


def make_venv(name):
    d = os.path.join(WORK, name)
    run([sys.executable, "-m", "venv", "--system-site-packages", d])
    return os.path.join(d, "bin", "python3")


def copy_source(name):
    """The distribution's files of tools/python: pyproject.toml and the package (examples, the
    scripts beside them are not part of it)."""
    d = os.path.join(WORK, name)
    os.makedirs(d)
    shutil.copy(os.path.join(SRC, "tools", "python", "pyproject.toml"), d)
    shutil.copytree(os.path.join(SRC, "tools", "python", "smartbeam"), os.path.join(d, "smartbeam"),
                    ignore=shutil.ignore_patterns("__pycache__", "_version.py"))
    return d


PIP = ["-m", "pip", "install", "--no-index", "--no-build-isolation", "--disable-pip-version-check", "--no-input", "-q"]

PROBE = r"""
import json, os, sys
import smartbeam, smartbeam.lcmtypes as t
from smartbeam import lcmlog, gains, model, plots, report, systems
from smartbeam import actuator_cmd_t
m = actuator_cmd_t()
m.schema, m.nchannels, m.volts = actuator_cmd_t.SCHEMA, 2, [1.5, -2.0]
back = lcmlog.decode(m.encode())
print(json.dumps({"file": smartbeam.__file__, "types": sorted(n for n in dir(t) if n.endswith("_t")),
                  "volts": back.volts, "kinds": len(lcmlog.types_by_fingerprint())}))
"""


class PipInstall(unittest.TestCase):

    def check_installed(self, py, where):
        """The installed package imports from where and works, from a folder outside the source."""
        out = run([py, "-c", PROBE], cwd=WORK)
        import json
        res = json.loads(out.splitlines()[-1])
        self.assertTrue(res["file"].startswith(where), res["file"])
        self.assertEqual(res["types"], ["actuator_cmd_t", "controller_status_t", "plant_truth_t", "sensor_batch_t",
                                        "sensor_sample_t"])
        self.assertEqual(res["volts"], [1.5, -2.0])
        self.assertEqual(res["kinds"], 5)
        bindir = os.path.dirname(py)
        for cmd in ("smartbeam-log", "smartbeam-report"):
            self.assertIn("usage:", run([os.path.join(bindir, cmd), "--help"], cwd=WORK), cmd)
        self.assertIn("(smartbeam)", run([os.path.join(bindir, "smartbeam-log"), "--version"], cwd=WORK))
        return res

    def test_install(self):
        py = make_venv("venv")
        src = copy_source("src")
        run([py] + PIP + [src], cwd=WORK)
        site = run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).strip()
        res = self.check_installed(py, site)
        print("pip install tools/python: %s (types %s)" % (res["file"], ", ".join(res["types"])))

    def test_editable_install(self):
        py = make_venv("venv-e")
        src = copy_source("src-e")
        run([py] + PIP + ["-e", src], cwd=WORK)
        res = self.check_installed(py, src)
        # an edit of the source is what the next import sees
        with open(os.path.join(src, "smartbeam", "numfmt.py"), "a") as f:
            f.write("\nEDITED = 42\n")
        self.assertEqual(run([py, "-c", "from smartbeam import numfmt; print(numfmt.EDITED)"], cwd=WORK).strip(), "42")
        print("pip install -e tools/python: %s" % res["file"])


def setUpModule():
    global WORK
    WORK = tempfile.mkdtemp(prefix="smartbeam-pip-")


def tearDownModule():
    if WORK:
        shutil.rmtree(WORK, ignore_errors=True)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: test_pip_install.py SOURCE_DIR [unittest args]")
    SRC = os.path.abspath(sys.argv[1])
    sys.dont_write_bytecode = True
    with tempfile.TemporaryDirectory() as d:
        p = subprocess.run([sys.executable, "-m", "venv", os.path.join(d, "v")], capture_output=True, text=True)
        if p.returncode != 0 or not os.path.exists(os.path.join(d, "v", "bin", "pip")):
            print("SKIP: %s -m venv cannot make a venv with pip (%s): install python3-venv (tools/install_deps.sh)"
                  % (sys.executable, (p.stderr.strip().splitlines() or ["no pip in it"])[-1]))
            sys.exit(SKIP)
    unittest.main(argv=[sys.argv[0]] + sys.argv[2:], verbosity=2)
