"""docs.links: every relative link of the project's Markdown resolves, and none leaves the repository.

    check_links.py SRC_DIR      check the tree; exit 1 listing each broken link or outside reference
    check_links.py --self-test  the checker against small synthetic trees

Files: README.md, docs/**/*.md and every other *.md of the source tree (the folders' README.md
files), minus build output (build*/, out/), hidden folders, virtual environments and caches.

Links are Markdown's inline links and images, [text](target) and ![alt](target), reference
definitions ([label]: target) and HTML href/src attributes, outside fenced code blocks and code
spans. A target with a scheme (https:, mailto:) is not a file and is not checked; any other target
is a path relative to the file that holds it, with an optional #anchor:
  - the path must stay inside the source tree and name a file or folder that exists (an absolute
    path, a file: URL or a path that climbs out of the tree is an error even when it exists);
  - an anchor into a Markdown file must be one of that file's headings, as GitHub makes them (the
    heading's text in lower case, punctuation dropped, spaces made hyphens; a repeated heading gets
    -1, -2, ...), or an explicit <a id="..."> / <a name="...">; "#anchor" alone is the same file.
References in the text, code spans and code blocks included: a path that begins with ../ and climbs
out of the source tree from the file's folder, and any mention of a document that is kept outside
the repository (OUTSIDE_NAMES), are errors: the project's documents state what they use in their
own words.
"""
import os
import re
import sys
import tempfile

SKIP_DIRS = ("out", "__pycache__", "node_modules", "Testing")
# documents that live outside the repository: the docs must not cite them (their content is the
# project's own account in docs/design/)
OUTSIDE_NAMES = ("SPEC.md", "mrof-dtsmc-sandwich-beam", "shared/seed")

FENCE_RE = re.compile(r"^[ \t]{0,3}(```+|~~~+)")
INLINE_LINK_RE = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]*)>?(?:\s+\"[^\"]*\")?\s*\)")
REF_DEF_RE = re.compile(r"^[ \t]{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$")
HTML_ATTR_RE = re.compile(r"\b(?:href|src)\s*=\s*[\"']([^\"']*)[\"']", re.I)
HTML_ANCHOR_RE = re.compile(r"<a\s+(?:[^>]*\s)?(?:id|name)\s*=\s*[\"']([^\"']+)[\"']", re.I)
HEADING_RE = re.compile(r"^[ \t]{0,3}(#{1,6})[ \t]+(.*?)[ \t]*#*[ \t]*$")
CODE_SPAN_RE = re.compile(r"(`+)(.+?)\1")
SCHEME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
UP_PATH_RE = re.compile(r"(?<![\w./-])((?:\.\./)+[\w.+-]*(?:/[\w.+-]+)*)")


def markdown_files(src):
    found = []
    for root, dirs, files in os.walk(src):
        dirs[:] = sorted(d for d in dirs
                         if not (d.startswith((".", "build")) or d in SKIP_DIRS or d.endswith(".egg-info")))
        for name in files:
            if name.endswith(".md"):
                found.append(os.path.relpath(os.path.join(root, name), src).replace(os.sep, "/"))
    return sorted(found)


def split_code(text):
    """[(line number, line, in a fenced block)] of the file."""
    out, fence = [], None
    for number, line in enumerate(text.splitlines(), 1):
        m = FENCE_RE.match(line)
        if fence is None and m:
            fence = m.group(1)[0] * len(m.group(1))
            out.append((number, line, True))
        elif fence is not None:
            out.append((number, line, True))
            if line.strip().startswith(fence) and not line.strip().strip(fence[0]):
                fence = None
        else:
            out.append((number, line, False))
    return out


def slug(heading):
    """GitHub's anchor for a heading's text."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link: its text
    text = re.sub(r"<[^>]+>", "", text)                          # HTML tags
    text = text.replace("`", "").replace("*", "").lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors_of(text):
    """The anchors a Markdown file defines."""
    seen, anchors = {}, set()
    for _, line, code in split_code(text):
        if code:
            continue
        anchors.update(HTML_ANCHOR_RE.findall(line))
        m = HEADING_RE.match(line)
        if m:
            s = slug(m.group(2))
            n = seen.get(s, 0)
            seen[s] = n + 1
            anchors.add(s if n == 0 else "%s-%d" % (s, n))
    return anchors


def inside(src, path):
    real_src, real = os.path.realpath(src), os.path.realpath(path)
    return real == real_src or real.startswith(real_src + os.sep)


def check(src):
    """(errors, files, links checked)"""
    errors, nlinks, cache = [], 0, {}

    def anchors(path):
        if path not in cache:
            with open(path, encoding="utf-8", errors="replace") as f:
                cache[path] = anchors_of(f.read())
        return cache[path]

    files = markdown_files(src)
    for rel in files:
        path = os.path.join(src, rel)
        folder = os.path.dirname(path)
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
        for number, line, code in split_code(text):
            where = "%s:%d" % (rel, number)
            # the text's references (a link's target is checked as a link below)
            text_only = line if code else INLINE_LINK_RE.sub(" ", line)
            for m in UP_PATH_RE.finditer(text_only):
                if not inside(src, os.path.join(folder, m.group(1))):
                    errors.append("%s: refers to %s, outside the repository" % (where, m.group(1)))
            for name in OUTSIDE_NAMES:
                if name in text_only:
                    errors.append("%s: refers to %s, a document outside the repository" % (where, name))
            if code:
                continue
            prose = CODE_SPAN_RE.sub(lambda s: " " * len(s.group(0)), line)
            targets = INLINE_LINK_RE.findall(prose) + HTML_ATTR_RE.findall(prose)
            m = REF_DEF_RE.match(prose)
            if m:
                targets.append(m.group(1))
            for target in targets:
                nlinks += 1
                if not target:
                    errors.append("%s: an empty link" % where)
                    continue
                if SCHEME_RE.match(target) and not target.lower().startswith("file:"):
                    continue  # a web address, not a file of the tree
                file_part, _, anchor = target.partition("#")
                if target.lower().startswith("file:") or file_part.startswith("/"):
                    errors.append("%s: link to %s: an absolute path, not one relative to the file" % (where, target))
                    continue
                dest = os.path.normpath(os.path.join(folder, file_part)) if file_part else path
                if not inside(src, dest):
                    errors.append("%s: link to %s leaves the repository" % (where, target))
                elif not os.path.exists(dest):
                    errors.append("%s: link to %s: no such file or folder" % (where, target))
                elif anchor and dest.endswith(".md") and os.path.isfile(dest) and anchor not in anchors(dest):
                    errors.append("%s: link to %s: %s has no heading or anchor '%s'"
                                  % (where, target, os.path.relpath(dest, src).replace(os.sep, "/"), anchor))
    return errors, files, nlinks


def run(src):
    errors, files, nlinks = check(src)
    for e in errors:
        print(e)
    print("check_links: %d Markdown files, %d links checked, %d errors" % (len(files), nlinks, len(errors)))
    if "README.md" not in files:  # a wrong folder would otherwise pass
        print("%s: no README.md: not the project's source tree?" % src)
        return 1
    return 1 if errors else 0


def self_test():
    """A synthetic tree: good links (files, folders, anchors of headings with code, links and
    punctuation, a repeated heading, an explicit anchor, a reference definition, a web address, a
    link inside code) pass; each broken or outside one is found, with its file and line."""
    tree = {
        "README.md": "\n".join([
            "# Project",                                                  # 1
            "See [the guide](docs/guide.md), [design](docs/design/) and [web](https://example.org/x).",
            "[Its start](docs/guide.md#the-beamctl-command-line-v2) and [again](docs/guide.md#setup-1).",
            "[Explicit](docs/guide.md#here) and [self](#project).",
            "![a figure](docs/missing.png)",                              # 5: missing
            "[gone](docs/gone.md) and [bad anchor](docs/guide.md#nowhere)",  # 6: two errors
            "[out](../outside.md) [abs](/etc/passwd) [file](file:///etc/passwd)",  # 7: three errors
            "The maths follow `../shared/SPEC.md`.",                      # 8: two errors (path, name)
            "```sh",
            "cat [not a link](nowhere.md)",                               # 10: in code, not a link
            "```",
            "[ref]: docs/guide.md#setup",
            "[badref]: docs/nothing.md",                                  # 13
            "Inline `[code](nowhere.md)` is no link either.",
        ]) + "\n",
        "docs/guide.md": "\n".join([
            "# Guide", "## The `beamctl` command line (v2)", "## Setup", "text", "## Setup",
            '<a id="here"></a>', "See [the folder](../plant/README.md) and [up](../README.md#project).",
            "Also [sibling](design/x.md#the-x-page).",
        ]) + "\n",
        "docs/design/x.md": "# The X page\n[wrong](../../../elsewhere/y.md)\n",  # 2: leaves
        "plant/README.md": "# plant\nSee `../README.md` and `../../other/SPEC.md`.\n",  # 2: three errors
    }
    expected = [
        "README.md:5: link to docs/missing.png: no such file or folder",
        "README.md:6: link to docs/gone.md: no such file or folder",
        "README.md:6: link to docs/guide.md#nowhere: docs/guide.md has no heading or anchor 'nowhere'",
        "README.md:7: link to ../outside.md leaves the repository",
        "README.md:7: link to /etc/passwd: an absolute path, not one relative to the file",
        "README.md:7: link to file:///etc/passwd: an absolute path, not one relative to the file",
        "README.md:8: refers to ../shared/SPEC.md, outside the repository",
        "README.md:8: refers to SPEC.md, a document outside the repository",
        "README.md:13: link to docs/nothing.md: no such file or folder",
        "docs/design/x.md:2: link to ../../../elsewhere/y.md leaves the repository",
        "plant/README.md:2: refers to ../../other/SPEC.md, outside the repository",
        "plant/README.md:2: refers to SPEC.md, a document outside the repository",
    ]
    failures = 0
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "src")
        for rel, body in tree.items():
            os.makedirs(os.path.join(src, os.path.dirname(rel)), exist_ok=True)
            with open(os.path.join(src, rel), "w") as f:
                f.write(body)
        with open(os.path.join(tmp, "outside.md"), "w") as f:  # exists, but outside the tree
            f.write("# outside\n")
        os.makedirs(os.path.join(src, "build", "x"))
        with open(os.path.join(src, "build", "x", "gen.md"), "w") as f:  # build output: not read
            f.write("[broken](nowhere.md)\n")
        errors, files, _ = check(src)
        if sorted(errors) != sorted(expected):
            failures += 1
            print("self-test FAILED:\n  expected:\n    %s\n  got:\n    %s"
                  % ("\n    ".join(expected), "\n    ".join(errors)))
        if files != ["README.md", "docs/design/x.md", "docs/guide.md", "plant/README.md"]:
            failures += 1
            print("self-test FAILED: files read %s" % files)
    for heading, want in [("The `beamctl` command line (v2)", "the-beamctl-command-line-v2"),
                          ("Errata of the paper: eq. 11-15", "errata-of-the-paper-eq-11-15"),
                          ("[Links](x.md) and *emphasis*", "links-and-emphasis"),
                          ("plant_truth_t, sensor_batch_t", "plant_truth_t-sensor_batch_t")]:
        if slug(heading) != want:
            failures += 1
            print("self-test FAILED: slug(%r) = %r, expected %r" % (heading, slug(heading), want))
    print("check_links self-test: %d failed" % failures)
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    sys.exit(self_test() if sys.argv[1] == "--self-test" else run(sys.argv[1]))
