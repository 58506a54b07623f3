"""Progress and warnings of the report, on stderr."""

import sys


def log(msg):
    print("report: " + msg, file=sys.stderr, flush=True)
