"""Numbers as the report's text writes them."""

import math


def fnum(x, digits=3):
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if x == 0:
        return "0"
    if math.isinf(x):
        return "inf"
    a = abs(x)
    if 100 <= a < 1e6:
        return "%.0f" % x
    if 1e-3 <= a < 100:
        return ("%." + str(digits) + "g") % x
    return ("%." + str(digits - 1) + "e") % x


def fduration(x):
    """A duration in seconds as people write it: 1 ms, 62.5 us, 0.2 s."""
    for unit, f in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if abs(x) >= f:
            return "%.4g %s" % (x / f, unit)
    return "%.4g ns" % (x * 1e9)


def fsec(x):
    return "not settled" if x is None else "%.3f s" % x


def chan_list(d, digits=3):
    return ", ".join("%s %s" % (k, fnum(v, digits)) for k, v in d.items()) if d else "n/a"
