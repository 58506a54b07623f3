"""arch.layers: every #include of production code goes down the layers, never up or sideways.

    check_layers.py SRC_DIR      check the tree; exit 1 listing each offending include
    check_layers.py --self-test  the checker against small synthetic trees

The table is read from the folders (layers.py): each layer folder's README.md says "Layer: NAME.
May include: A, B. Prefix: P."; a production C/C++ file (prod_files.py) belongs to the deepest
folder above it that declares a layer. Each #include "..." (and #include <...> that names a project
header) is resolved the way the compiler does: the including file's folder (quoted only), then the
layer folders (the build's -I flags point at them). Build outputs are resolved to what they are made
from: smartbeam/lcmtypes/X.h to lcmtypes/X.lcm, smartbeam_version.h to the build's own "generated"
header (every layer may include it), X to X.in where configure_file makes it. An include is an error
when the included file's layer is not the including file's own or one it may include, when a quoted
or <smartbeam/...> include names no project file, or when a file is in no layer folder.
"""
import os
import re
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from layers import layer_of, read_layers  # noqa: E402
from prod_files import C_EXTS, production_files, strip_c_comments  # noqa: E402

INCLUDE_RE = re.compile(r'^[ \t]*#[ \t]*include[ \t]*([<"])([^>"]+)[>"]', re.M)


def resolve(src, layers, including, name, quoted):
    """The project file an include names (relative path), or None when it names none."""
    if name == "smartbeam_version.h":
        return "<generated>/smartbeam_version.h"
    m = re.fullmatch(r"smartbeam/lcmtypes/(\w+)\.h", name)
    if m:
        lcm = "lcmtypes/%s.lcm" % m.group(1)
        return lcm if os.path.isfile(os.path.join(src, lcm)) else None
    dirs = ([os.path.dirname(including)] if quoted else []) + sorted(layers)
    for d in dirs:
        for cand in (name, name + ".in"):
            rel = os.path.normpath(os.path.join(d, cand)).replace(os.sep, "/")
            if os.path.isfile(os.path.join(src, rel)):
                return rel
    return None


def check(src):
    """(errors, files scanned, project includes checked, external includes skipped)"""
    layers, errors = read_layers(src)
    checked, external = 0, 0
    files = production_files(src, C_EXTS)
    for path in files:
        mine = layer_of(layers, path)
        if mine is None:
            errors.append("%s: in no layer folder (no README.md above it says 'Layer: ...')" % path)
            continue
        with open(os.path.join(src, path), encoding="utf-8", errors="replace") as f:
            text = strip_c_comments(f.read())
        for m in INCLUDE_RE.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            quoted, name = m.group(1) == '"', m.group(2).strip()
            target = resolve(src, layers, path, name, quoted)
            if target is None:
                if quoted or name.startswith("smartbeam/"):
                    errors.append('%s:%d: includes "%s", which names no project file' % (path, line, name))
                else:
                    external += 1
                continue
            checked += 1
            if target.startswith("<generated>/"):
                continue
            theirs = layer_of(layers, target)
            tname = theirs.name if theirs else None
            if tname != mine.name and tname not in mine.may_include:
                errors.append("%s:%d: includes %s (layer %s) from layer %s" % (path, line, target, tname, mine.name))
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
    def readme(name, inc, prefix):
        return "# a folder\n\nLayer: %s. May include: %s. Prefix: %s.\n" % (name, inc, prefix)
    clean = {
        "lcmtypes/runtime/README.md": readme("runtime", "nothing", "sb_"),
        "lcmtypes/runtime/sb_rt.h": "",
        "lcmtypes/runtime/sb_rt.c": '#include "sb_rt.h"\n#include <stdio.h>\n',
        "lcmtypes/README.md": readme("wire", "runtime", "sb_wire_"),
        "lcmtypes/sb_wire.h": '#include "sb_rt.h"\n',
        "lcmtypes/smartbeam_cmd_t.lcm": "",
        "controller/README.md": "# the controller (no layer of its own)\n",
        "controller/law/README.md": readme("law", "runtime", "mrof_"),
        "controller/law/mrof_law.h": '#include "sb_rt.h"\n',
        "controller/service/README.md": readme("controller", "runtime, wire, law", "ctl_"),
        "controller/service/ctl_io.c": '#include "mrof_law.h"\n#include "sb_wire.h"\n'
                                       '#include <smartbeam/lcmtypes/smartbeam_cmd_t.h>\n#include "smartbeam_version.h"\n',
        "plant/beamsim/README.md": readme("plant", "runtime, wire", "beamsim_"),
        "plant/beamsim/beamsim_io.h": '// #include "ctl_io.h" in a comment is no include\n/* #include "ctl_io.h" */\n',
        "tools/beamgen/README.md": readme("beamgen", "runtime", "beam::"),
        "tools/beamgen/paths.hpp.in": "",
        "tools/beamgen/main.cpp": '#include "paths.hpp"\n#include "sb_rt.h"\n',
    }
    cases = [  # (extra files, the one expected error)
        ({}, None),
        ({"lcmtypes/runtime/rt_bad.c": '#include "ctl_io.h"\n'},  # there is no controller/service/ctl_io.h
         'lcmtypes/runtime/rt_bad.c:1: includes "ctl_io.h", which names no project file'),
        ({"controller/service/ctl_io.h": "", "lcmtypes/runtime/rt_bad.c": '\n  #  include "ctl_io.h"\n'},
         "lcmtypes/runtime/rt_bad.c:2: includes controller/service/ctl_io.h (layer controller) from layer runtime"),
        ({"controller/law/mrof_bad.c": '#include <sb_wire.h>\n'},
         "controller/law/mrof_bad.c:1: includes lcmtypes/sb_wire.h (layer wire) from layer law"),
        ({"plant/beamsim/plant_bad.c": '#include "../../controller/law/mrof_law.h"\n'},
         "plant/beamsim/plant_bad.c:1: includes controller/law/mrof_law.h (layer law) from layer plant"),
        ({"tools/beamgen/bad.cpp": '#include "smartbeam/lcmtypes/smartbeam_cmd_t.h"\n'},
         "tools/beamgen/bad.cpp:1: includes lcmtypes/smartbeam_cmd_t.lcm (layer wire) from layer beamgen"),
        ({"controller/service/ctl_bad.c": '#include <smartbeam/lcmtypes/smartbeam_nope_t.h>\n'},
         'controller/service/ctl_bad.c:1: includes "smartbeam/lcmtypes/smartbeam_nope_t.h", which names no project file'),
        ({"tools/newtool/x.c": ""}, "tools/newtool/x.c: in no layer folder (no README.md above it says 'Layer: ...')"),
        ({"controller/stray.c": ""}, "controller/stray.c: in no layer folder (no README.md above it says 'Layer: ...')"),
        ({"plant/sim/README.md": readme("plant-sim", "runtime, nosuch", "plant_")},
         "plant/sim/README.md: may include nosuch, which no folder declares"),
        ({"plant/sim/README.md": readme("plant-sim", "runtime", "sb_")},
         "prefix sb_ is declared by lcmtypes/runtime and plant/sim"),
        ({"plant/sim/README.md": "Layer: plant-sim, may include runtime\n"},
         "plant/sim/README.md: a Layer line not of the form 'Layer: NAME. May include: A, B. Prefix: P.'"),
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
