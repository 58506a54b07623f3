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

Not checked: names that begin with an underscore (the C library's and the toolchain's start-up
symbols, lcm-gen's __smartbeam_*_get_hash, C++ mangled names), versioned names (`stderr@GLIBC_2.2.5`:
a shared library's data copied into the program), `main`, and the start-up files' `data_start`.
"""
import subprocess
import sys

EXEMPT = {"main", "data_start"}
GLOBAL_TYPES = set("TDBRGSVWuiC")  # nm's upper-case (global) classes, weak V/W, unique u, indirect i


def globals_of(nm_output):
    """The global defined symbol names of `nm -g --defined-only -P` output (archive member
    headers "lib.a[x.o]:" and blank lines are skipped)."""
    names = []
    for line in nm_output.splitlines():
        parts = line.split()
        if len(parts) < 2 or parts[0].endswith(":") or parts[0].endswith("]:"):
            continue
        name, kind = parts[0], parts[1]
        if kind in GLOBAL_TYPES:
            names.append(name)
    return names


def offending(names, prefixes):
    """The names that are checked and start with none of prefixes, sorted, once each."""
    bad = set()
    for name in names:
        if name.startswith("_") or name in EXEMPT or "@" in name:
            continue
        if not name.startswith(tuple(prefixes)):
            bad.add(name)
    return sorted(bad)


def run(nm, specs):
    errors, nsym = [], 0
    for spec in specs:
        path, _, plist = spec.partition("=")
        prefixes = [p for p in plist.split(",") if p]
        if not path or not prefixes:
            errors.append("bad argument %r: expected FILE=PREFIX[,PREFIX...]" % spec)
            continue
        try:
            out = subprocess.run([nm, "-g", "--defined-only", "-P", path], check=True, capture_output=True,
                                 text=True).stdout
        except (OSError, subprocess.CalledProcessError) as e:
            errors.append("%s: nm failed: %s" % (path, e))
            continue
        names = globals_of(out)
        nsym += len(names)
        for name in offending(names, prefixes):
            errors.append("%s: global symbol %s has none of the prefixes %s" % (path, name, ", ".join(prefixes)))
    for e in errors:
        print(e)
    print("check_symbols: %d files, %d global symbols, %d without their part's prefix" % (len(specs), nsym,
                                                                                         len(errors)))
    return 1 if errors else 0


def self_test():
    sample = """libx.a[a.c.o]:
sb_tp_create T 0000000000000010 0000000000000020
sb_table D 0000000000000000 0000000000000008
latch T 0000000000000040 0000000000000010
counter B 0000000000000000 0000000000000004
local_helper t 0000000000000090 0000000000000010
__smartbeam_x_get_hash T 00000000000000a0 0000000000000010
_ZN4beam7ElementC1Ev W 00000000000000b0 0000000000000010
main T 00000000000000c0 0000000000000010
stderr@GLIBC_2.2.5 B 0000000000000000 0000000000000008
printf U
"""
    names = globals_of(sample)
    assert "local_helper" not in names, names          # static: not global
    assert "printf" not in names, names                # undefined: not ours
    assert "sb_tp_create" in names and "counter" in names, names
    bad = offending(names, ["sb_"])
    assert bad == ["counter", "latch"], bad            # underscored names and main exempt
    assert offending(names, ["sb_", "latch", "counter"]) == []
    assert offending(["plant_io_create", "plantx"], ["plant_"]) == ["plantx"]
    print("check_symbols self-test: passed")
    return 0


def main(argv):
    if argv[1:] == ["--self-test"]:
        return self_test()
    if len(argv) < 4 or argv[1] != "--nm":
        print(__doc__)
        return 2
    return run(argv[2], argv[3:])


if __name__ == "__main__":
    sys.exit(main(sys.argv))
