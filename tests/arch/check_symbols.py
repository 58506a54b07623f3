#!/usr/bin/python3
"""arch.symbols: every global symbol the project defines carries its folder's prefix.

    check_symbols.py --src SRC --nm NM FILE=DIR ... [--programs FILE=DIR ...]
                     check the built files; exit 1 listing each symbol of the wrong folder
    check_symbols.py --self-test
                     the checker on synthetic nm output and a synthetic layer table

A FILE is a static library or a program, DIR the source folder it is made in (relative to SRC).
Each layer folder's README.md declares its prefix ("Layer: NAME. May include: A, B. Prefix: P.",
read by layers.py). A global defined symbol (nm -g --defined-only -P: code, data, read-only data,
bss, weak) belongs to the folder of the longest declared prefix it starts with; in a library it must
belong to the library's own folder, in a program to the program's folder or a layer that folder may
include. So the runtime's sb_ does not cover sb_tp_open, which is the transport's. The exported
static libraries are linked into other projects' programs, where an unprefixed global (`latch`,
`screen`) would collide with theirs; inside a program, the prefix says which folder a function is in.

Names are demangled (nm -C); a prefix ending in "::" is a C++ namespace (beamgen's `beam::`), and in
such a folder's files the weak symbols (instantiations of Eigen's, the standard library's and CLI11's
templates and inline functions, which the linker merges) are not checked. Not checked either: the C
library's and the toolchain's start-up symbols (_start, _init, __bss_start, ..., main), versioned
names (`stderr@GLIBC_2.2.5`: a shared library's data copied into the program), what a sanitizer or
coverage build adds (`__asan_*`, `__odr_asan.*`, `__ubsan_*`, ...), and lcm-gen's message code
(smartbeam_*, __smartbeam_*), which is the wire's (lcmtypes/) wherever the wire may be used. A file
with no global symbol read fails (stripped, or nm's output not understood), as does a call with no
file.
"""
import os
import sys
import re
import subprocess
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from layers import owner_of_symbol, read_layers  # noqa: E402

# the C library's and the toolchain's start-up symbols, in every program
TOOLCHAIN = {"main", "data_start", "_init", "_fini", "_start", "_edata", "_end", "__bss_start", "__data_start",
             "__dso_handle", "_IO_stdin_used", "__TMC_END__"}
# what a sanitizer or coverage build adds to every object (SMARTBEAM_SANITIZE, SMARTBEAM_FUZZ):
# __asan_option_detect_stack_use_after_return, __local_asan_preinit, __odr_asan.NAME, ...
INSTRUMENTATION = ("__asan", "__odr_asan", "__local_asan", "__ubsan", "__lsan", "__tsan", "__msan", "__sanitizer",
                   "__sancov", "__llvm")
STRONG = set("TDBRGS")  # defined here only: two of them collide at link time
WEAK = set("VWui")      # weak, unique or indirect: C++ template and inline instantiations (COMDAT)
LINE_RE = re.compile(r"^(.*) ([A-Za-z]) ([0-9a-fA-F]+)?( [0-9a-fA-F]+)?$")


def globals_of(nm_output):
    """(name, class) of every global defined symbol in `nm -g --defined-only -P -C` output (the
    demangled name may hold spaces; archive member headers "lib.a[x.o]:" and blank lines are
    skipped)."""
    syms = []
    for line in nm_output.splitlines():
        line = line.rstrip()
        if not line or line.endswith(":"):
            continue
        m = LINE_RE.match(line)
        if m and (m.group(2) in STRONG or m.group(2) in WEAK):
            syms.append((m.group(1), m.group(2)))
    return syms


GENERATED_WIRE = ("smartbeam_", "__smartbeam_")  # lcm-gen's C code of lcmtypes/*.lcm


def allowed(name, kind, layers, ok):
    """Whether a global symbol may be defined in a file whose allowed layer names are `ok`."""
    if name in TOOLCHAIN or "@" in name:  # versioned: a shared library's data copied into the program
        return True
    if name.startswith(INSTRUMENTATION):
        return True
    if kind in WEAK and any(lay.prefix.endswith("::") for lay in layers.values() if lay.name in ok):
        return True  # a C++ file's instantiations of templates and inline functions (Eigen, std, CLI11)
    if name.startswith(GENERATED_WIRE):
        return any(lay.folder == "lcmtypes" and lay.name in ok for lay in layers.values())
    owner = owner_of_symbol(layers, name)
    return owner is not None and owner.name in ok


def offending(syms, layers, ok):
    """The names that the allowed layers `ok` do not own, sorted, once each."""
    return sorted({name for name, kind in syms if not allowed(name, kind, layers, ok)})


def allowed_layers(layers, folder, program):
    lay = layers.get(folder)
    if lay is None:
        return None
    return {lay.name} | (lay.may_include if program else set())


def run(src, nm, libs, progs):
    layers, errors = read_layers(src)
    nsym = 0
    for spec, program in [(x, False) for x in libs] + [(x, True) for x in progs]:
        path, _, folder = spec.partition("=")
        ok = allowed_layers(layers, folder, program)
        if not path or ok is None:
            errors.append("bad argument %r: expected FILE=DIR with DIR a layer folder (its README.md says 'Layer: ...')"
                          % spec)
            continue
        try:
            out = subprocess.run([nm, "-g", "--defined-only", "-P", "-C", path], check=True, capture_output=True,
                                 text=True).stdout
        except (OSError, subprocess.CalledProcessError) as e:
            errors.append("%s: nm failed: %s" % (path, e))
            continue
        syms = globals_of(out)
        if not syms:
            errors.append("%s: no global symbols read (stripped, or nm's output not understood)" % path)
        nsym += len(syms)
        for name in offending(syms, layers, ok):
            owner = owner_of_symbol(layers, name)
            errors.append("%s (%s): global symbol %s is %s" % (
                os.path.basename(path), folder, name,
                "%s's (prefix %s)" % (owner.folder, owner.prefix) if owner else "of no folder (no declared prefix)"))
    if not libs and not progs:
        errors.append("no files to check")
    for e in errors:
        print(e)
    print("check_symbols: %d files, %d global symbols, %d errors" % (len(libs) + len(progs), nsym, len(errors)))
    return 1 if errors else 0


def self_test():
    sample = """libx.a[a.c.o]:
sb_tp_create T 0000000000000010 0000000000000020
sb_table D 0000000000000000 0000000000000008
latch T 0000000000000040 0000000000000010
counter B 0000000000000000 0000000000000004
_helper T 0000000000000050 0000000000000010
local_helper t 0000000000000090 0000000000000010
__smartbeam_x_get_hash T 00000000000000a0 0000000000000010
main T 00000000000000c0 0000000000000010
stderr@GLIBC_2.2.5 B 0000000000000000 0000000000000008
_start T 00000000000000d0 0000000000000022
__asan_option_detect_stack_use_after_return D 0000000000000000 0000000000000004
__odr_asan.latch B 0000000000000000 0000000000000001
printf U
"""
    syms = globals_of(sample)
    names = [n for n, _ in syms]
    assert "local_helper" not in names, names          # static: not global
    assert "printf" not in names, names                # undefined: not ours
    assert "sb_tp_create" in names and "counter" in names, names
    readme = "Layer: %s. May include: %s. Prefix: %s.\n"
    tree = {"lcmtypes/runtime": ("runtime", "nothing", "sb_"), "lcmtypes/transport": ("transport", "runtime", "sb_tp_"),
            "lcmtypes": ("wire", "runtime", "sb_wire_"), "plant/sim": ("plant-sim", "runtime", "plant_"),
            "plant/beamsim": ("plant", "runtime, transport, wire, plant-sim", "beamsim_"),
            "tools/beamgen": ("beamgen", "runtime", "beam::")}
    with tempfile.TemporaryDirectory() as tmp:
        for folder, line in tree.items():
            os.makedirs(os.path.join(tmp, folder), exist_ok=True)
            with open(os.path.join(tmp, folder, "README.md"), "w") as f:
                f.write(readme % line)
        layers, errors = read_layers(tmp)
    assert not errors, errors
    # a runtime library: sb_tp_create is the transport's (the longer prefix), lcm-gen's code the wire's
    rt = allowed_layers(layers, "lcmtypes/runtime", False)
    assert offending(syms, layers, rt) == ["__smartbeam_x_get_hash", "_helper", "counter", "latch", "sb_tp_create"]
    tp = allowed_layers(layers, "lcmtypes/transport", False)
    assert offending(syms, layers, tp) == ["__smartbeam_x_get_hash", "_helper", "counter", "latch", "sb_table"]
    # a program of plant/beamsim may hold what its layer may include, the wire's generated code too
    prog = allowed_layers(layers, "plant/beamsim", True)
    assert offending(syms, layers, prog) == ["_helper", "counter", "latch"]
    assert offending(globals_of("beamsim_io_create T 0 1\nplantx T 1 1\nplant_sim_x T 2 1\n"), layers,
                     allowed_layers(layers, "plant/sim", False)) == ["beamsim_io_create", "plantx"]
    cxx = """libg.a[fe.cpp.o]:
beam::laminate(std::vector<beam::Layer, std::allocator<beam::Layer> > const&, double, double) T 0 19b
Eigen::SparseMatrix<double, 0, int>::~SparseMatrix() W 10 20
helper(int) T 40 10
vtable for Foo V 0 18
"""
    syms = globals_of(cxx)
    assert len(syms) == 4, syms
    gen = allowed_layers(layers, "tools/beamgen", False)
    assert offending(syms, layers, gen) == ["helper(int)"]  # strong and outside the namespace
    assert offending(syms, layers, rt) == sorted(n for n, _ in syms)  # a C folder's weak symbols count too
    print("check_symbols self-test: passed")
    return 0


def main(argv):
    if argv[1:] == ["--self-test"]:
        return self_test()
    if len(argv) < 5 or argv[1] != "--src" or argv[3] != "--nm":
        print(__doc__)
        return 2
    rest = argv[5:]
    libs, progs = (rest[:rest.index("--programs")], rest[rest.index("--programs") + 1:]) if "--programs" in rest \
        else (rest, [])
    return run(argv[2], argv[4], libs, progs)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
