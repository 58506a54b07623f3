"""The layer table, read from the folders: each layer folder's README.md carries one line

    Layer: NAME. May include: NAME, NAME (or: nothing). Prefix: PREFIX.

(its own layer, the layers its code may #include, and the prefix of every global symbol its code
defines). A file belongs to the deepest folder above it that declares a layer. The same lines are
what a newcomer reads in each folder; arch.layers and arch.symbols check the code against them.

A prefix may extend another folder's (lcmtypes/runtime's sb_, lcmtypes/transport's sb_tp_): a
symbol belongs to the folder of the longest prefix it starts with, so sb_tp_open is the transport's
and may not be defined in the runtime. "generated" is the build's own header smartbeam_version.h,
which every layer may include.
"""
import os
import re

from prod_files import PRODUCTION_DIRS

GENERATED = "generated"
LINE_RE = re.compile(r"^Layer: ([a-z][a-z-]*)\. May include: ([a-z, -]+)\. Prefix: (\S+)\.\s*$", re.M)


class Layer:
    def __init__(self, folder, name, may_include, prefix):
        self.folder, self.name, self.may_include, self.prefix = folder, name, may_include, prefix


def read_layers(src):
    """({folder: Layer}, [errors]) for every README.md under the production folders that declares
    a layer; an unknown layer named in "May include", a layer declared twice, a prefix used by
    two folders and a README with a malformed Layer line are errors."""
    layers, errors = {}, []
    for top in PRODUCTION_DIRS:
        for root, dirs, files in os.walk(os.path.join(src, top)):
            dirs[:] = sorted(d for d in dirs if not (d.startswith((".", "build")) or d in ("out", "__pycache__")))
            if "README.md" not in files:
                continue
            rel = os.path.relpath(root, src).replace(os.sep, "/")
            with open(os.path.join(root, "README.md"), encoding="utf-8") as f:
                text = f.read()
            found = LINE_RE.findall(text)
            if not found:
                if re.search(r"^Layer:", text, re.M):
                    errors.append("%s/README.md: a Layer line not of the form 'Layer: NAME. May include: A, B. "
                                  "Prefix: P.'" % rel)
                continue
            if len(found) > 1:
                errors.append("%s/README.md: %d Layer lines (one per folder)" % (rel, len(found)))
            name, inc, prefix = found[0]
            may = set() if inc.strip() == "nothing" else {x.strip() for x in inc.split(",") if x.strip()}
            layers[rel] = Layer(rel, name, may, prefix)
    by_name, by_prefix = {}, {}
    for lay in sorted(layers.values(), key=lambda x: x.folder):
        if lay.name in by_name:
            errors.append("layer %s is declared by %s and %s" % (lay.name, by_name[lay.name].folder, lay.folder))
        by_name[lay.name] = lay
        if lay.prefix in by_prefix:
            errors.append("prefix %s is declared by %s and %s" % (lay.prefix, by_prefix[lay.prefix].folder, lay.folder))
        by_prefix[lay.prefix] = lay
    for lay in layers.values():
        for other in sorted(lay.may_include - set(by_name)):
            errors.append("%s/README.md: may include %s, which no folder declares" % (lay.folder, other))
    return layers, errors


def layer_of(layers, path):
    """The Layer of a file (its deepest declaring folder), or None."""
    d = os.path.dirname(path)
    while d:
        if d in layers:
            return layers[d]
        d = os.path.dirname(d)
    return None


def owner_of_symbol(layers, name):
    """The Layer whose prefix is the longest one name starts with, or None."""
    best = None
    for lay in layers.values():
        p = lay.prefix
        if name.startswith(p) and (best is None or len(p) > len(best.prefix)):
            best = lay
    return best
