#!/usr/bin/python3
"""arch.symbols: every global symbol the project defines carries its part's prefix.

    check_symbols.py --nm NM FILE=PREFIX[,PREFIX...] ...   check the built files; exit 1 listing
                                                           each symbol without an allowed prefix
    check_symbols.py --self-test                           the checker on synthetic nm output

A FILE is a static library or a program. Its global defined symbols (nm -g --defined-only -P:
code, data, read-only data, bss, weak) must each start with one of its PREFIXes. For a library that
is its module's prefix (smartbeam_transport: sb_; controller_law: mrof_; plant_io: plant_); for a
program, its own prefix and those of the libraries linked into it. The exported static libraries
are linked into other projects' programs, where an unprefixed global (`latch`, `screen`) would
collide with theirs; inside a program, the prefix says which part a function belongs to.

Names are demangled (nm -C); a PREFIX ending in "::" is a C++ namespace (beamgen's `beam::`), and
in such a file the weak symbols (instantiations of Eigen's, the standard library's and CLI11's
templates and inline functions, which the linker merges) are not checked. Not checked either: the
C library's and the toolchain's start-up symbols (_start, _init, __bss_start, ..., main),
versioned names (`stderr@GLIBC_2.2.5`: a shared library's data copied into the program), what a
sanitizer or coverage build adds (`__asan_*`, `__odr_asan.*`, `__ubsan_*`, ...) and, where
smartbeam_ is allowed, lcm-gen's __smartbeam_*. A file with no global symbol read fails (stripped,
or nm's output not understood), as does a call with no file.
"""
import re
import subprocess
import sys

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


def allowed(name, kind, prefixes):
    if name in TOOLCHAIN or "@" in name:  # versioned: a shared library's data copied into the program
        return True
    if name.startswith(INSTRUMENTATION):
        return True
    if kind in WEAK and any(p.endswith("::") for p in prefixes):
        return True  # a C++ file's instantiations of templates and inline functions (Eigen, std, CLI11)
    if name.startswith("__smartbeam_") and "smartbeam_" in prefixes:
        return True  # lcm-gen's __smartbeam_X_t_get_hash and friends
    return name.startswith(tuple(prefixes))


def offending(syms, prefixes):
    """The names that none of prefixes allows, sorted, once each."""
    return sorted({name for name, kind in syms if not allowed(name, kind, prefixes)})


def run(nm, specs):
    errors, nsym = [], 0
    for spec in specs:
        path, _, plist = spec.partition("=")
        prefixes = [p for p in plist.split(",") if p]
        if not path or not prefixes:
            errors.append("bad argument %r: expected FILE=PREFIX[,PREFIX...]" % spec)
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
        for name in offending(syms, prefixes):
            errors.append("%s: global symbol %s has none of the prefixes %s" % (path, name, ", ".join(prefixes)))
    if not specs:
        errors.append("no files to check")
    for e in errors:
        print(e)
    print("check_symbols: %d files, %d global symbols, %d errors" % (len(specs), nsym, len(errors)))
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
    bad = offending(syms, ["sb_"])
    assert bad == ["__smartbeam_x_get_hash", "_helper", "counter", "latch"], bad  # toolchain names exempt
    assert offending(syms, ["sb_", "smartbeam_"]) == ["_helper", "counter", "latch"]
    assert offending(globals_of("plant_io_create T 0 1\nplantx T 1 1\n"), ["plant_"]) == ["plantx"]
    cxx = """libg.a[fe.cpp.o]:
beam::laminate(std::vector<beam::Layer, std::allocator<beam::Layer> > const&, double, double) T 0 19b
Eigen::SparseMatrix<double, 0, int>::~SparseMatrix() W 10 20
helper(int) T 40 10
vtable for Foo V 0 18
"""
    syms = globals_of(cxx)
    assert len(syms) == 4, syms
    assert offending(syms, ["beam::"]) == ["helper(int)"]  # strong and outside the namespace
    assert offending(syms, ["sb_"]) == sorted(n for n, _ in syms)  # a C file's weak symbols count too
    print("check_symbols self-test: passed")
    return 0


def main(argv):
    if argv[1:] == ["--self-test"]:
        return self_test()
    if len(argv) < 3 or argv[1] != "--nm":
        print(__doc__)
        return 2
    return run(argv[2], argv[3:])


if __name__ == "__main__":
    sys.exit(main(sys.argv))
