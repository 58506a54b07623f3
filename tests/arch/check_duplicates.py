#!/usr/bin/python3
"""arch.duplicates: no block of six or more lines is repeated in production code.

    check_duplicates.py SRC_DIR      check the tree; exit 1 listing each repeated block
    check_duplicates.py --self-test  the checker against small synthetic trees

Files: the production C/C++ (*.c *.h *.cpp *.hpp), shell (tools/**/*.sh) and Python
(tools/python/**/*.py) sources (prod_files.py; generated code is in the build folder, not read).
Each file's lines are normalised: comments removed (C: // and /* */, outside string literals;
shell and Python: lines whose first non-blank character is #, shebang included), leading and
trailing whitespace stripped, runs of blanks inside a line made one, and a line dropped when it
is left with no letter or digit (blank lines, comment-only lines, lone braces, "});", ")", "*/").
#include lines are dropped too: a list of headers says what a file uses, it is no code of its
own. Two windows of MIN_LINES consecutive normalised lines that are equal, in two files or in two
non-overlapping places of one file, are a repeated block; overlapping windows of one repetition
are merged, and each block is reported as fileA:FIRST-LAST and fileB:FIRST-LAST (lines of the
files as they are) with its text. There is no allow-list: a repeated block is fixed in the code.
"""
import os
import re
import sys
import tempfile
from collections import defaultdict

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from prod_files import C_EXTS, production_files, strip_c_comments  # noqa: E402

MIN_LINES = 6
HASH_COMMENT_EXTS = (".sh", ".py")


def source_files(src):
    files = production_files(src, C_EXTS)
    files += [f for f in production_files(src, HASH_COMMENT_EXTS)
              if f.startswith("tools/") and (f.endswith(".sh") or f.startswith("tools/python/"))]
    return sorted(files)


def normalised(text, path):
    """[(line number, normalised text)] of the lines that count."""
    c_like = path.endswith(C_EXTS)
    if c_like:
        text = strip_c_comments(text)
    kept = []
    for number, line in enumerate(text.splitlines(), 1):
        line = " ".join(line.split())
        if not re.search(r"[A-Za-z0-9]", line):
            continue
        if c_like and re.match(r"#\s*include\b", line):
            continue
        if not c_like and line.startswith("#"):
            continue
        kept.append((number, line))
    return kept


def find_repeats(src, files):
    """[(fileA, firstA, lastA, fileB, firstB, lastB, [normalised lines])], merged blocks."""
    lines = {}
    where = defaultdict(list)  # window text -> [(file, index of its first normalised line)]
    for path in files:
        with open(os.path.join(src, path), encoding="utf-8", errors="replace") as f:
            lines[path] = normalised(f.read(), path)
        texts = [t for _, t in lines[path]]
        for i in range(len(texts) - MIN_LINES + 1):
            where[tuple(texts[i:i + MIN_LINES])].append((path, i))
    pairs = set()  # (fileA, iA, fileB, iB), A before B
    for places in where.values():
        for k, (fa, ia) in enumerate(places):
            for fb, ib in places[k + 1:]:
                if fa != fb or abs(ia - ib) >= MIN_LINES:
                    pairs.add((fa, ia, fb, ib))
    blocks = []
    for fa, ia, fb, ib in sorted(pairs):
        if (fa, ia - 1, fb, ib - 1) in pairs:
            continue  # inside a block started earlier
        n = 1
        while (fa, ia + n, fb, ib + n) in pairs:
            n += 1
        a, b = lines[fa][ia:ia + n + MIN_LINES - 1], lines[fb][ib:ib + n + MIN_LINES - 1]
        blocks.append((fa, a[0][0], a[-1][0], fb, b[0][0], b[-1][0], [t for _, t in a]))
    return blocks


def run(src):
    files = source_files(src)
    blocks = find_repeats(src, files)
    for fa, a0, a1, fb, b0, b1, text in blocks:
        print("%s:%d-%d and %s:%d-%d (%d lines):" % (fa, a0, a1, fb, b0, b1, len(text)))
        for t in text:
            print("    " + t)
    print("check_duplicates: %d files scanned, %d repeated blocks of %d or more lines"
          % (len(files), len(blocks), MIN_LINES))
    if not files:  # a wrong folder would otherwise pass
        print("%s: no production files: not the project's source tree?" % src)
        return 1
    return 1 if blocks else 0


def self_test():
    """A block of six copied into two files (with other comments, indents and braces) is found,
    with its line ranges; a block of five is not; nor is a run of 11 equal lines (its windows
    overlap: no two copies of six)."""
    six = ["int a = f(x);", "b = g(a);", "if (b > 0) {", "c += b;", "}", "d = h(c);", "e = d * 2;"]
    base = {
        "controller/a.c": "\n".join(["int u = 1;"] + six + ["return e;"]) + "\n",
        "plant/b.c": "\n".join(["/* header */", "#include <x.h>", "", "double v;",
                                "  " + "\n\n    ".join(s + " // note" for s in six), "v = 0;"]) + "\n",
        "lcmtypes/c.h": "\n".join(six[:6] + ["zz = 9;"]) + "\n",  # the first five only
        "tools/run.sh": "#!/bin/sh\n" + "x=1\n" * 11,            # windows of it overlap
    }
    cases = [
        (base, ["controller/a.c:2-8 and plant/b.c:5-17 (6 lines)"]),
        ({**base, "controller/a.c": "int u = 1;\n" + "\n".join(six[1:]) + "\n"}, []),
    ]
    failures = 0
    for tree, expected in cases:
        with tempfile.TemporaryDirectory() as tmp:
            for rel, body in tree.items():
                os.makedirs(os.path.join(tmp, os.path.dirname(rel)), exist_ok=True)
                with open(os.path.join(tmp, rel), "w") as f:
                    f.write(body)
            got = ["%s:%d-%d and %s:%d-%d (%d lines)" % (b[:6] + (len(b[6]),))
                   for b in find_repeats(tmp, source_files(tmp))]
        if got != expected:
            failures += 1
            print("self-test FAILED:\n  expected %s\n  got      %s" % (expected, got))
    print("check_duplicates self-test: %d cases, %d failed" % (len(cases), failures))
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    sys.exit(self_test() if sys.argv[1] == "--self-test" else run(sys.argv[1]))
