"""Strict reading of the project's JSON files (model.json, gains.json): every refusal names the
file, the key (dotted path, with list indices) and the value or what is wrong with it."""

import json
import math
import os
import stat

import numpy as np


class FileFormatError(ValueError):
    """A file that cannot be used: str() is "FILE: KEY: what is wrong" (KEY omitted for the file
    as a whole)."""

    def __init__(self, path, key, message):
        self.path, self.key, self.message = path, key, message
        super().__init__("%s: %s%s" % (path, "%s: " % key if key else "", message))


def _refuse_constant(name):
    raise ValueError("%s is not a JSON number" % name)


def _no_duplicates(pairs):
    d = {}
    for k, v in pairs:
        if k in d:
            raise ValueError("duplicate key %s" % json.dumps(k))
        d[k] = v
    return d


def read_json(path, max_bytes):
    """The parsed JSON of a regular file of at most max_bytes (a FIFO, device or directory is
    refused unread, as the C loaders do); NaN and Infinity literals and duplicate keys are refused."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as e:
        raise FileFormatError(path, None, "cannot open: %s" % e.strerror) from e
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode) else
                    "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else
                    "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
            raise FileFormatError(path, None, "is %s, not a regular file" % kind)
        if st.st_size > max_bytes:
            raise FileFormatError(path, None, "%d bytes, above the limit of %d" % (st.st_size, max_bytes))
        with os.fdopen(fd, "rb") as f:
            fd = None
            text = f.read(max_bytes + 1)
    finally:
        if fd is not None:
            os.close(fd)
    try:
        return json.loads(text.decode("utf-8"), parse_constant=_refuse_constant, object_pairs_hook=_no_duplicates)
    except UnicodeDecodeError as e:
        raise FileFormatError(path, None, "not UTF-8 text (byte %d)" % e.start) from e
    except json.JSONDecodeError as e:
        raise FileFormatError(path, None, "not JSON: line %d column %d: %s" % (e.lineno, e.colno, e.msg)) from e
    except ValueError as e:
        raise FileFormatError(path, None, "not JSON: %s" % e) from e


def _show(v, limit=60):
    t = json.dumps(v)
    return t if len(t) <= limit else t[:limit] + "..."


class Fields:
    """Typed access to one JSON object of a file: each getter returns the value or raises
    FileFormatError naming the file and the key's full path (prefix + key)."""

    def __init__(self, path, obj, prefix=""):
        self.path, self.prefix = path, prefix
        if not isinstance(obj, dict):
            raise FileFormatError(path, prefix.rstrip(".") or None, "expected a JSON object, got %s" % _show(obj))
        self.obj = obj

    def key(self, k):
        return self.prefix + k

    def fail(self, k, message):
        raise FileFormatError(self.path, self.key(k), message)

    def has(self, k):
        return k in self.obj

    def raw(self, k):
        if k not in self.obj:
            self.fail(k, "missing")
        return self.obj[k]

    def sub(self, k):
        return Fields(self.path, self.raw(k), self.key(k) + ".")

    def head(self, fmt, version, target):
        """The head both beamgen files begin with: "format" must be fmt and "version" version;
        target gets path, raw, model_sha256 and config_sha256."""
        got = self.string("format")
        if got != fmt:
            self.fail("format", "expected %s, got %s" % (fmt, got))
        ver = self.integer("version")
        if ver != version:
            self.fail("version", "expected %d, got %d" % (version, ver))
        target.path, target.raw = self.path, self.obj
        target.model_sha256 = self.hexdigest("model_sha256")
        target.config_sha256 = self.hexdigest("config_sha256")
        return target

    def string(self, k, choices=None):
        v = self.raw(k)
        if not isinstance(v, str):
            self.fail(k, "expected a string, got %s" % _show(v))
        if choices is not None and v not in choices:
            self.fail(k, "%s: expected one of %s" % (_show(v), ", ".join(choices)))
        return v

    def boolean(self, k):
        v = self.raw(k)
        if not isinstance(v, bool):
            self.fail(k, "expected true or false, got %s" % _show(v))
        return v

    def integer(self, k, lo=None, hi=None):
        v = self.raw(k)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(k, "expected an integer, got %s" % _show(v))
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            self.fail(k, "%d: outside %s..%s" % (v, lo if lo is not None else "", hi if hi is not None else ""))
        return v

    def number(self, k, lo=None, hi=None, null=False):
        v = self.raw(k)
        if v is None and null:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(k, "expected a number%s, got %s" % (" or null" if null else "", _show(v)))
        v = float(v)
        if not math.isfinite(v):
            self.fail(k, "%r: not finite" % v)
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            self.fail(k, "%r: outside [%s, %s]" % (v, repr(float(lo)) if lo is not None else "",
                                                    repr(float(hi)) if hi is not None else ""))
        return v

    def hexdigest(self, k, digits=64):
        v = self.string(k)
        if len(v) != digits or any(c not in "0123456789abcdefABCDEF" for c in v):
            self.fail(k, "%s: expected %d hexadecimal digits" % (_show(v), digits))
        return v.lower()

    def vector(self, k, n=None):
        """A list of n finite numbers as a float array (n None: any length)."""
        v = self.raw(k)
        if not isinstance(v, list):
            self.fail(k, "expected a list of numbers, got %s" % _show(v))
        if n is not None and len(v) != n:
            self.fail(k, "expected %d entries, got %d" % (n, len(v)))
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise FileFormatError(self.path, "%s[%d]" % (self.key(k), i), "expected a finite number, got %s" % _show(x))
        return np.array(v, dtype=float)

    def matrix(self, k, rows=None, cols=None):
        """A list of `rows` lists of `cols` finite numbers as a (rows, cols) float array (None: any)."""
        v = self.raw(k)
        if not isinstance(v, list) or not all(isinstance(r, list) for r in v):
            self.fail(k, "expected a matrix (a list of rows), got %s" % _show(v))
        if rows is not None and len(v) != rows:
            self.fail(k, "expected %d x %s matrix, got %d rows" % (rows, cols if cols is not None else "?", len(v)))
        width = cols if cols is not None else (len(v[0]) if v else 0)
        for i, r in enumerate(v):
            if len(r) != width:
                raise FileFormatError(self.path, "%s[%d]" % (self.key(k), i),
                                      "expected %d entries (a %s x %d matrix), got %d" % (width, len(v), width, len(r)))
            for j, x in enumerate(r):
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                    raise FileFormatError(self.path, "%s[%d][%d]" % (self.key(k), i, j),
                                          "expected a finite number, got %s" % _show(x))
        return np.array(v, dtype=float).reshape(len(v), width)

    def complex_list(self, k):
        """A list of complex numbers written as [re, im] pairs (beamgen's poles)."""
        v = self.raw(k)
        if not isinstance(v, list):
            self.fail(k, "expected a list of [re, im] pairs, got %s" % _show(v))
        out = []
        for i, z in enumerate(v):
            ok = (isinstance(z, list) and len(z) == 2 and
                  all(not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) for x in z))
            if not ok:
                raise FileFormatError(self.path, "%s[%d]" % (self.key(k), i), "expected [re, im], got %s" % _show(z))
            out.append(complex(z[0], z[1]))
        return np.array(out, dtype=complex)


def canonical_matrix(name, X):
    """One matrix of the project's hash texts: "NAME:RxC:" then each entry "%.17g," row by row,
    then ";" (tools/beamgen/output.cpp hash_matrix; plant/sim/plant_model.h; controller/law/mrof_gains_load.h)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    return "%s:%dx%d:" % (name, X.shape[0], X.shape[1]) + "".join("%.17g," % x for x in X.ravel()) + ";"
