"""The production source files the arch checks read, and a C comment stripper.

Production code is what is under controller/, plant/, lcmtypes/ and tools/ of the source tree,
minus build output (build*/, out/), caches and hidden folders; tests/ is not production code.
Generated files (lcm-gen's C and Java message code, smartbeam_version.h, configured *.in) live in
the build folder, so none of them is read here; lcm-gen's Python modules are kept in the tree
(tools/python/smartbeam/lcmtypes/, checked against the .lcm files by python.lcmtypes) and left out
(GENERATED_DIRS).
"""
import os

PRODUCTION_DIRS = ("controller", "plant", "lcmtypes", "tools")
C_EXTS = (".c", ".h", ".cpp", ".hpp")
GENERATED_DIRS = ("tools/python/smartbeam/lcmtypes",)


def production_files(src, exts):
    """Paths (relative, '/'-separated, sorted) of the production files ending in one of exts."""
    found = []
    for top in PRODUCTION_DIRS:
        for root, dirs, files in os.walk(os.path.join(src, top)):
            dirs[:] = [d for d in dirs if not (d.startswith((".", "build")) or d in ("out", "__pycache__"))]
            if os.path.relpath(root, src).replace(os.sep, "/") in GENERATED_DIRS:
                dirs[:] = []
                continue
            for name in files:
                if name.endswith(exts):
                    found.append(os.path.relpath(os.path.join(root, name), src).replace(os.sep, "/"))
    return sorted(found)


def strip_c_comments(text):
    """text with every // and /* */ comment replaced by spaces (newlines kept, so line numbers
    hold); string and character literals are left alone, so "a//b" is not a comment."""
    out, i, n = [], 0, len(text)
    while i < n:
        c, nxt = text[i], text[i + 1:i + 2]
        if c == "/" and nxt == "/":
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif c == "/" and nxt == "*":
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            out.append(text[i:j + 1])
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)
