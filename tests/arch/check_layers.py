#!/usr/bin/python3
"""arch.layers: every #include of production code goes down the layers, never up or sideways.

    check_layers.py SRC_DIR      check the tree; exit 1 listing each offending include
    check_layers.py --self-test  the checker against small synthetic trees

Each production C/C++ file (prod_files.py) gets a layer from its path (LAYERS, first match wins);
each #include "..." (and #include <...> that names a project header) is resolved the way the
compiler does: the including file's folder (quoted only), then INCLUDE_DIRS. Build outputs are
resolved to what they are made from: smartbeam/lcmtypes/X.h to lcmtypes/X.lcm, smartbeam_version.h
to the bottom "generated" layer, X to X.in where configure_file makes it. An include is an error
when the included file's layer is not in MAY_INCLUDE of the including file's layer, when a
quoted or <smartbeam/...> include names no project file, or when a file matches no layer.
"""
import fnmatch
import os
import re
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from prod_files import C_EXTS, production_files, strip_c_comments  # noqa: E402

# (layer, path pattern); first match wins. fnmatch's * also matches '/'.
LAYERS = [
    ("L0-generated", "<generated>/*"),      # smartbeam_version.h (tools/version.cmake)
    ("L0-runtime",   "lcmtypes/runtime/*"),
    ("L1-wire",      "lcmtypes/*"),         # transport, shm, ring, route, wire; the *.lcm messages
    ("L2-law",       "controller/mrof_*"),  # the pure law and its table loader
    ("L3-controller", "controller/*"),      # ctl_*, beamctl.c, bench_step.c
    ("L3-plant",     "plant/*"),
    ("L3-beamlog",   "tools/beamlog/*"),
    ("beamgen",      "tools/beamgen/*"),    # the C++ generator
]
_L0 = {"L0-generated", "L0-runtime"}
MAY_INCLUDE = {
    "L0-generated":  {"L0-generated"},
    "L0-runtime":    _L0,
    "L1-wire":       _L0 | {"L1-wire"},
    "L2-law":        _L0 | {"L2-law"},                         # not the bus
    "L3-controller": _L0 | {"L1-wire", "L2-law", "L3-controller"},
    "L3-plant":      _L0 | {"L1-wire", "L2-law", "L3-plant"},  # not the controller's headers
    "L3-beamlog":    _L0 | {"L1-wire", "L3-beamlog"},          # neither controller nor plant
    "beamgen":       _L0 | {"beamgen"},                        # only the schema/canon of L0
}
# where the build's -I flags point (CMakeLists' target_include_directories)
INCLUDE_DIRS = ["lcmtypes", "lcmtypes/runtime", "controller", "plant", "tools/beamgen", "tools/beamlog"]

INCLUDE_RE = re.compile(r'^[ \t]*#[ \t]*include[ \t]*([<"])([^>"]+)[>"]', re.M)


def layer_of(path):
    for layer, pattern in LAYERS:
        if fnmatch.fnmatchcase(path, pattern):
            return layer
    return None


def resolve(src, including, name, quoted):
    """The project file an include names (relative path), or None when it names none."""
    if name == "smartbeam_version.h":
        return "<generated>/smartbeam_version.h"
    m = re.fullmatch(r"smartbeam/lcmtypes/(\w+)\.h", name)
    if m:
        lcm = "lcmtypes/%s.lcm" % m.group(1)
        return lcm if os.path.isfile(os.path.join(src, lcm)) else None
    dirs = ([os.path.dirname(including)] if quoted else []) + INCLUDE_DIRS
    for d in dirs:
        for cand in (name, name + ".in"):
            rel = os.path.normpath(os.path.join(d, cand)).replace(os.sep, "/")
            if os.path.isfile(os.path.join(src, rel)):
                return rel
    return None


def check(src):
    """(errors, files scanned, project includes checked, external includes skipped)"""
    errors, checked, external = [], 0, 0
    files = production_files(src, C_EXTS)
    for path in files:
        mine = layer_of(path)
        if mine is None:
            errors.append("%s: matches no layer of check_layers.py's LAYERS" % path)
            continue
        with open(os.path.join(src, path), encoding="utf-8", errors="replace") as f:
            text = strip_c_comments(f.read())
        for m in INCLUDE_RE.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            quoted, name = m.group(1) == '"', m.group(2).strip()
            target = resolve(src, path, name, quoted)
            if target is None:
                if quoted or name.startswith("smartbeam/"):
                    errors.append('%s:%d: includes "%s", which names no project file' % (path, line, name))
                else:
                    external += 1
                continue
            checked += 1
            theirs = layer_of(target)
            if theirs not in MAY_INCLUDE[mine]:
                errors.append("%s:%d: includes %s (layer %s) from layer %s" % (path, line, target, theirs, mine))
    return errors, len(files), checked, external


def run(src):
    errors, nfiles, checked, external = check(src)
    if nfiles == 0 or checked == 0:  # a wrong folder would otherwise pass
        errors.append("%s: %d production files, %d project includes: not the project's source tree?"
                      % (src, nfiles, checked))
    for e in errors:
        print(e)
    print("check_layers: %d files scanned, %d project includes checked (%d external skipped), %d violations"
          % (nfiles, checked, external, len(errors)))
    return 1 if errors else 0


def self_test():
    """Synthetic trees: a clean one passes; each kind of violation is found and named."""
    clean = {
        "lcmtypes/runtime/sb_rt.h": "",
        "lcmtypes/runtime/sb_rt.c": '#include "sb_rt.h"\n#include <stdio.h>\n',
        "lcmtypes/sb_wire.h": '#include "sb_rt.h"\n',
        "lcmtypes/smartbeam_cmd_t.lcm": "",
        "controller/mrof_law.h": '#include "sb_rt.h"\n',
        "controller/ctl_io.c": '#include "mrof_law.h"\n#include "sb_wire.h"\n'
                               '#include <smartbeam/lcmtypes/smartbeam_cmd_t.h>\n#include "smartbeam_version.h"\n',
        "plant/plant_io.h": '// #include "ctl_io.h" in a comment is no include\n/* #include "ctl_io.h" */\n',
        "tools/beamgen/paths.hpp.in": "",
        "tools/beamgen/main.cpp": '#include "paths.hpp"\n#include "sb_rt.h"\n',
    }
    cases = [  # (extra files, the one expected error)
        ({}, None),
        ({"lcmtypes/runtime/rt_bad.c": '#include "ctl_io.h"\n'},  # there is no controller/ctl_io.h
         'lcmtypes/runtime/rt_bad.c:1: includes "ctl_io.h", which names no project file'),
        ({"controller/ctl_io.h": "", "lcmtypes/runtime/rt_bad.c": '\n  #  include "ctl_io.h"\n'},
         "lcmtypes/runtime/rt_bad.c:2: includes controller/ctl_io.h (layer L3-controller) from layer L0-runtime"),
        ({"controller/mrof_bad.c": '#include <sb_wire.h>\n'},
         "controller/mrof_bad.c:1: includes lcmtypes/sb_wire.h (layer L1-wire) from layer L2-law"),
        ({"plant/plant_bad.c": '#include "../controller/mrof_law.h"\n#include "mrof_law.h"\n'
                               '#include "../controller/ctl_io.c"\n'},
         "plant/plant_bad.c:3: includes controller/ctl_io.c (layer L3-controller) from layer L3-plant"),
        ({"tools/beamgen/bad.cpp": '#include "smartbeam/lcmtypes/smartbeam_cmd_t.h"\n'},
         "tools/beamgen/bad.cpp:1: includes lcmtypes/smartbeam_cmd_t.lcm (layer L1-wire) from layer beamgen"),
        ({"controller/ctl_bad.c": '#include <smartbeam/lcmtypes/smartbeam_nope_t.h>\n'},
         'controller/ctl_bad.c:1: includes "smartbeam/lcmtypes/smartbeam_nope_t.h", which names no project file'),
        ({"tools/newtool/x.c": ""}, "tools/newtool/x.c: matches no layer of check_layers.py's LAYERS"),
    ]
    failures = 0
    for extra, expected in cases:
        with tempfile.TemporaryDirectory() as tmp:
            for rel, body in {**clean, **extra}.items():
                os.makedirs(os.path.join(tmp, os.path.dirname(rel)), exist_ok=True)
                with open(os.path.join(tmp, rel), "w") as f:
                    f.write(body)
            errors = check(tmp)[0]
        want = [expected] if expected else []
        if errors != want:
            failures += 1
            print("self-test FAILED for %s:\n  expected %s\n  got      %s" % (sorted(extra), want, errors))
    print("check_layers self-test: %d cases, %d failed" % (len(cases), failures))
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    sys.exit(self_test() if sys.argv[1] == "--self-test" else run(sys.argv[1]))
