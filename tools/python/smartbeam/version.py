"""The version every smartbeam program prints (--version): the project's, with its git commit,
written at build time by tools/version.cmake into smartbeam/_version.py."""


def version_text(prog):
    """'PROG (smartbeam) VERSION' and the commit line, as the C programs print them."""
    try:
        from smartbeam import _version
        return "%s (smartbeam) %s\n%s" % (prog, _version.VERSION, _version.COMMIT_LINE)
    except ImportError:  # the package run from its sources, not from a build
        return "%s (smartbeam) unknown\ngit commit unknown (not a build)" % prog


def add_version_option(ap, module):
    """--version on an argparse parser: named as invoked (an installed smartbeam-* command), else
    as the module."""
    import os
    import sys
    prog = os.path.basename(sys.argv[0]) if sys.argv and os.path.basename(sys.argv[0]).startswith("smartbeam-") else module
    ap.add_argument("--version", action="version", version=version_text(prog),
                    help="the version (smartbeam's, with the git commit)")
