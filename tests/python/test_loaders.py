#!/usr/bin/python3
"""smartbeam.model and smartbeam.gains against beamgen's own output: the shipped configurations
(the verified default, the paper's design, MIMO and SISO) load; gains.json and model.json's
"controller" are the same table, value for value; the hashes the loaders recompute (model_sha256
over A, B, C, E; gains_sha256 over the law) are the ones beamgen prints in its summary; the
dimensions, names and sampling agree with the configuration. Then hostile and broken files: each
is refused with a FileFormatError whose message names the file and the key (and the value where
there is one), and a FIFO does not hang the loader.

usage: test_loaders.py BUILD/python BEAMGEN SOURCE_DIR [unittest arguments]
"""

import copy
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

import numpy as np

PYDIR = BEAMGEN = SRC = None
model = gains = jsonfile = None
WORK = None
OUT = {}


def generate(name, *args):
    d = os.path.join(WORK, name)
    p = subprocess.run([BEAMGEN, "--out", d] + list(args), capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        raise RuntimeError("beamgen %s: exit %d: %s" % (" ".join(args), p.returncode, p.stderr))
    return d, p.stdout


def setUpModule():
    global WORK
    WORK = tempfile.mkdtemp(prefix="smartbeam-loaders-")
    OUT["default"] = generate("default")
    paper = os.path.join(SRC, "tools", "config", "beam-paper.toml")
    OUT["paper"] = generate("paper", "--config", paper, "--allow-unverified")
    # SISO: the paper's pair (one sensor does not observe the default's 6 modes)
    OUT["siso"] = generate("siso", "--config", paper, "--set", "control.structure=siso", "--allow-unverified")


def tearDownModule():
    if WORK:
        shutil.rmtree(WORK, ignore_errors=True)


class BeamgenOutputs(unittest.TestCase):

    def test_each_configuration_loads_and_agrees(self):
        for name, (d, summary) in OUT.items():
            with self.subTest(name):
                g = gains.load_gains(os.path.join(d, "gains.json"))
                mo = model.load_model(os.path.join(d, "model.json"))
                # the hashes recomputed by the loaders are the ones beamgen printed
                self.assertIn("gains sha256 %s" % g.gains_sha256, summary)
                self.assertIn("model sha256 %s" % mo.model_sha256, summary)
                self.assertEqual(gains.gains_hash(g), g.gains_sha256)
                self.assertEqual(model.model_hash(mo.A, mo.B, mo.C, mo.E), mo.model_sha256)
                # gains.json and model.json's controller: the same table, exactly
                c = mo.gains
                self.assertEqual(c.gains_sha256, g.gains_sha256)
                for k, _, _ in gains.MATRICES:
                    np.testing.assert_array_equal(getattr(c, k), getattr(g, k), err_msg=k)
                for k in gains.VECTORS:
                    np.testing.assert_array_equal(getattr(c, k), getattr(g, k), err_msg=k)
                self.assertEqual((g.n, g.m, g.p), (mo.n, mo.m, mo.p))
                self.assertEqual(g.Phi_tau.shape, (g.n, g.n))
                self.assertEqual(g.F_y.shape, (g.m, g.N * g.p))
                self.assertEqual(g.actuators, mo.inputs)
                self.assertEqual(g.sensors, mo.outputs)
                self.assertAlmostEqual(g.delta_s * g.N, g.tau_s, delta=1e-15)
                # omega from A, against the natural frequencies beamgen wrote (f = omega / 2 pi)
                np.testing.assert_allclose(mo.omega / (2 * np.pi), mo.natural_frequencies_hz[:mo.n // 2], rtol=1e-12)
                self.assertEqual(g.structure, "siso" if name == "siso" else "mimo")
                self.assertEqual(g.m, 1 if name == "siso" else 2)
                v = g.verification
                self.assertEqual(v["passed"], name == "default")
                print("%s: n %d m %d p %d N %d tau %.4g s, limit %s V, verified %s (worst %.4g), gains %s..., model %s..."
                      % (name, g.n, g.m, g.p, g.N, g.tau_s, g.voltage_limit_v, v["passed"], v["worst_radius"],
                         g.gains_sha256[:12], mo.model_sha256[:12]))

    def test_repr_says_what_the_table_is(self):
        # one line: the dimensions, tau, N, the hashes (first 8 hex digits) and the verdict
        verdicts = {"default": r"verified: passed, deployable \(radius 0\.\d+ <= ",
                    "paper": r"verification FAILED: not deployable \(radius \d\.\d+ > ",
                    "siso": r"verification FAILED: not deployable \(radius \S+ > 0\.98\)"}
        for name, (d, _) in OUT.items():
            with self.subTest(name):
                g = gains.load_gains(os.path.join(d, "gains.json"))
                mo = model.load_model(os.path.join(d, "model.json"))
                for obj, text in ((g, repr(g)), (mo, repr(mo))):
                    self.assertNotIn("\n", text)
                    self.assertNotIn(" object at 0x", text)
                    self.assertIn(obj.path, text)
                    self.assertIn("model %s" % obj.model_sha256[:8], text)
                    self.assertIn("config %s" % obj.config_sha256[:8], text)
                    self.assertIn("gains %s" % g.gains_sha256[:8], text)
                    self.assertRegex(text, verdicts[name])
                    self.assertIn("m=%d p=%d" % (g.m, g.p), text)
                    self.assertIn("N=%d" % g.N, text)
                    self.assertIn("tau=1 ms" if abs(g.tau_s - 1e-3) < 1e-15 else "tau=", text)
                self.assertRegex(repr(g), r"^<Gains .*: %s n=%d m=%d p=%d N=%d, tau=[0-9.]+ m?s, latch_periods=[01], limit %g V, n\*=%d, "
                                 % (g.structure, g.n, g.m, g.p, g.N, g.voltage_limit_v, g.n_star))
                self.assertRegex(repr(mo), r"^<Model .*: n=%d m=%d p=%d q=%d, %d modes [0-9.]+-[0-9.]+ Hz, tau=" %
                                 (mo.n, mo.m, mo.p, mo.q, mo.n // 2))
                print(repr(mo))
                print(repr(g))

    def test_unlimited_table(self):
        d, _ = generate("unlimited", "--set", "control.voltage_limit_v=inf")
        g = gains.load_gains(os.path.join(d, "gains.json"))
        self.assertIsNone(g.voltage_limit_v)
        self.assertIn(", no limit, ", repr(g))

    def test_full_model(self):
        mo = model.load_model(os.path.join(OUT["default"][0], "model.json"))
        self.assertIsNotNone(mo.full)
        ndof = mo.full["ndof"]
        self.assertEqual(mo.full["M"].shape, (ndof, ndof))
        # the retained mode shapes are M-orthonormal (tolerance 1e-9: beamgen writes 17 digits)
        T = mo.mode_shapes
        np.testing.assert_allclose(T.T @ mo.full["M"] @ T, np.eye(T.shape[1]), atol=1e-9)


def refused(test, path, loader, key_pattern, *more):
    """The loader refuses path with a FileFormatError naming the file and a key matching key_pattern."""
    with test.assertRaises(jsonfile.FileFormatError) as cm:
        loader(path)
    msg = str(cm.exception)
    test.assertTrue(msg.startswith(path + ": "), msg)
    if key_pattern is not None:
        test.assertRegex(msg, r"^%s: %s: " % (re.escape(path), key_pattern))
    for m in more:
        test.assertIn(m, msg)
    return msg


class BadFiles(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        d = OUT["default"][0]
        with open(os.path.join(d, "gains.json")) as f:
            cls.g = json.load(f)
        with open(os.path.join(d, "model.json")) as f:
            cls.m = json.load(f)
        cls.dir = tempfile.mkdtemp(dir=WORK)
        cls.n = 0

    def write(self, obj, text=None, name="gains.json"):
        BadFiles.n += 1
        p = os.path.join(self.dir, "%d-%s" % (BadFiles.n, name))
        with open(p, "w") as f:
            f.write(text if text is not None else json.dumps(obj))
        return p

    def gains_case(self, edit, key, *more):
        g = copy.deepcopy(self.g)
        edit(g)
        msg = refused(self, self.write(g), gains.load_gains, key, *more)
        print("  refused: " + msg[:160])

    def test_bad_gains(self):
        def drop(k):
            return lambda g: g.pop(k)
        def setv(k, v):
            return lambda g: g.__setitem__(k, v)
        self.gains_case(drop("F_y"), r"F_y", "missing")
        self.gains_case(lambda g: g["F_y"].pop(), r"F_y", "expected 2 x 32 matrix, got 1 rows")
        self.gains_case(lambda g: g["F_y"][1].pop(), r"F_y\[1\]", "expected 32 entries")
        self.gains_case(lambda g: g["S_u"][0].__setitem__(1, "7"), r"S_u\[0\]\[1\]", '"7"')
        self.gains_case(lambda g: g["f0"].append(0.0), r"f0", "expected 2 entries, got 3")
        self.gains_case(setv("format", "smartbeam-model"), r"format", "smartbeam-model")
        self.gains_case(setv("version", 1), r"version", "expected 2, got 1")
        self.gains_case(setv("latch_periods", 2), r"latch_periods", "outside 0..1")
        self.gains_case(setv("tau_s", 1e-10), r"tau_s", "1e-10: outside [1e-06, 1.0]")
        self.gains_case(setv("structure", "both"), r"structure", '"both"')
        self.gains_case(lambda g: g["dims"].__setitem__("Np", 31), r"dims\.Np", "31")
        self.gains_case(setv("n_star", 0), r"n_star", "0: outside")
        self.gains_case(setv("voltage_limit_v", -5), r"voltage_limit_v", "-5")
        self.gains_case(setv("rearm", 1), r"rearm", "expected true or false")
        self.gains_case(setv("model_sha256", "abc"), r"model_sha256", '"abc"', "64 hexadecimal digits")
        self.gains_case(lambda g: g["delta_zeta"].__setitem__(0, -1.0), r"delta_zeta", "negative")
        self.gains_case(lambda g: g["PGamma_inv"][0].__setitem__(0, g["PGamma_inv"][0][0] * 2), r"PGamma_inv",
                        "differs from I")
        # an edit that passes every value check: the hash catches it (beamctl's refusal)
        self.gains_case(lambda g: g["F_y"][0].__setitem__(0, 1e308), r"gains_sha256", self.g["gains_sha256"])
        self.gains_case(lambda g: g["sliding_poles"].__setitem__(0, [1.0]), r"sliding_poles\[0\]", "[re, im]")
        self.gains_case(lambda g: g["verification"].__setitem__("passed", "yes"), r"verification\.passed", '"yes"')

    def test_not_a_table(self):
        text = json.dumps(self.g)
        p = self.write(None, text[:len(text) // 2])
        refused(self, p, gains.load_gains, None, "not JSON: line 1 column")
        p = self.write(None, text.replace('"tau_s": %s' % json.dumps(self.g["tau_s"]), '"tau_s": NaN', 1))
        refused(self, p, gains.load_gains, None, "NaN is not a JSON number")
        p = self.write(None, text.replace('"n_star":', '"n_star": 3, "n_star":', 1))
        refused(self, p, gains.load_gains, None, 'duplicate key "n_star"')
        p = self.write(None, text.replace('"tau_s": %s' % json.dumps(self.g["tau_s"]), '"tau_s": 1e999', 1))
        refused(self, p, gains.load_gains, r"tau_s", "not finite")
        refused(self, self.write(None, "[1, 2]"), gains.load_gains, None, "expected a JSON object")
        refused(self, os.path.join(self.dir, "absent.json"), gains.load_gains, None, "cannot open")
        refused(self, self.dir, gains.load_gains, None, "a directory")
        fifo = os.path.join(self.dir, "fifo.json")
        os.mkfifo(fifo)
        refused(self, fifo, gains.load_gains, None, "a FIFO")  # refused unread: no hang
        refused(self, "/dev/zero", gains.load_gains, None, "a device")

    def model_case(self, edit, key, *more):
        m = copy.deepcopy(self.m)
        edit(m)
        msg = refused(self, self.write(m, name="model.json"), model.load_model, key, *more)
        print("  refused: " + msg[:160])

    def test_bad_models(self):
        ss = "state_space"
        self.model_case(lambda m: m[ss].pop("B"), r"state_space\.B", "missing")
        self.model_case(lambda m: m[ss]["B"].pop(), r"state_space\.B", "expected 12 x 2 matrix, got 11 rows")
        self.model_case(lambda m: m[ss]["C"][0].__setitem__(3, None), r"state_space\.C\[0\]\[3\]", "null")
        self.model_case(lambda m: m[ss]["D"][0].__setitem__(0, 1.0), r"state_space\.D", "zeros")
        self.model_case(lambda m: m[ss]["zoh"].__setitem__("delta_s", 1e-4), r"state_space\.zoh\.delta_s", "0.0001: expected")
        self.model_case(lambda m: m["sampling"].__setitem__("N", 0), r"sampling\.N", "0: outside")
        self.model_case(lambda m: m.__setitem__("version", 7), r"version", "expected 1, got 7")
        self.model_case(lambda m: m[ss]["A"][0].__setitem__(0, 1e-3), r"model_sha256", self.m["model_sha256"])
        self.model_case(lambda m: m["controller"].__setitem__("F_u", [[0.0]]), r"controller\.F_u", "expected 2 x 2")
        def other_model(m):  # the table made for another model, its own hash re-computed (consistent)
            m["controller"]["model_sha256"] = "0" * 64
            m["controller"]["gains_sha256"] = gains.gains_hash(gains.gains_from_json("-", m["controller"], check_hash=False))
        self.model_case(other_model, r"controller\.model_sha256", "0" * 64, "the model's own is " + self.m["model_sha256"])
        self.model_case(lambda m: m["full"]["M"][2].pop(), r"full\.M\[2\]", "expected 20 entries")
        self.model_case(lambda m: m.__setitem__("retained_modes", 3), r"retained_modes", "3: expected")
        self.model_case(lambda m: m[ss]["A"][7].__setitem__(1, 5.0), r"state_space\.A", "-diag(omega^2)")

    def test_unchecked_hash_loads_an_edited_table(self):
        g = copy.deepcopy(self.g)
        g["F_y"][0][0] = 0.5
        p = self.write(g)
        self.assertEqual(gains.load_gains(p, check_hash=False).F_y[0, 0], 0.5)


if __name__ == "__main__":
    if len(sys.argv) < 4:
        sys.exit("usage: test_loaders.py BUILD/python BEAMGEN SOURCE_DIR [unittest args]")
    PYDIR, BEAMGEN, SRC = (os.path.abspath(a) for a in sys.argv[1:4])
    sys.dont_write_bytecode = True
    sys.path.insert(0, PYDIR)
    from smartbeam import gains, jsonfile, model  # noqa: E402
    unittest.main(argv=[sys.argv[0]] + sys.argv[4:], verbosity=2)
