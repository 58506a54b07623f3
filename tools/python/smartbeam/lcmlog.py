"""smartbeam.lcmlog - reads LCM log files (lcm-logger's and beamrec's) in pure Python and decodes
their messages with the generated types of smartbeam.lcmtypes, by LCM type fingerprint (as beamlog
does), so that a log of renamed channels (a DAQ's) decodes too. No network, no lcm Python module.

usage:
  python3 -m smartbeam.lcmlog LOG                      channels, types, message counts
  python3 -m smartbeam.lcmlog LOG --dump CHANNEL [-n K] each message of CHANNEL as a JSON line
In Python:
  from smartbeam import lcmlog
  with lcmlog.LogFile("run.lcmlog") as log:
      for ev in log:                     # Event(offset, eventnum, timestamp [us], channel, data)
          msg = lcmlog.decode(ev.data)   # a smartbeam.lcmtypes object, or None for another type
      log.damaged_at                     # byte offset of a damaged event, None when whole
  a = lcmlog.to_arrays("run.lcmlog")     # {channel: Arrays}: each field a numpy array (below)
  s = a["BEAM_SENSORS"]                  # one row per sample: s.t [s], s.sample, s.period, s.volts (n x p)

The file format (LCM's eventlog): events one after another, each a big-endian header of sync word
0xEDA1DA01, event number (int64), timestamp (int64, us), channel length (int32), data length
(int32), then the channel name and the message. The reader stops at the first event that is not
whole (header cut off, channel length outside 1..999, data running past the end of the file), as
beamlog does, and says where; bytes between events that are not a sync word are skipped.

Exit status of the command: 0 read (a damaged log included: the damage is printed), 1 unreadable
file, 2 bad command line.
"""

import argparse
import json
import mmap
import os
import struct
import sys
from collections import namedtuple

from .version import add_version_option

SYNC = 0xEDA1DA01
_SYNC_BYTES = struct.pack(">I", SYNC)
_HEADER = struct.Struct(">qqii")  # after the sync word: event number, timestamp, channel and data length
MAX_CHANNEL = 999  # as beamlog and LCM's reader: longer names mean a damaged event

Event = namedtuple("Event", "offset eventnum timestamp channel data")
Event.__doc__ = """One logged message: byte offset of its sync word, event number, log timestamp [us]
(the logger's receive time), channel name (str) and the encoded message (bytes)."""


class LogFile:
    """An LCM log file, read event by event (iterate over it). After the iteration, damaged_at is
    the byte offset of the first event that is not whole (None: the file ended cleanly) and damage
    says why; skipped_bytes counts bytes outside events (resynchronised over)."""

    def __init__(self, path):
        self.path = path
        self.f = open(path, "rb")
        self.size = os.fstat(self.f.fileno()).st_size
        self.damaged_at = None
        self.damage = None
        self.skipped_bytes = 0

    def close(self):
        self.f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __iter__(self):
        size = self.size
        self.damaged_at, self.damage, self.skipped_bytes = None, None, 0
        if size == 0:
            return
        mm = mmap.mmap(self.f.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            pos = 0
            while True:
                at = mm.find(_SYNC_BYTES, pos)
                if at < 0:
                    self.skipped_bytes += size - pos
                    return
                self.skipped_bytes += at - pos
                start = at + 4 + _HEADER.size
                if start > size:
                    self._damaged(at, "event header cut off by the end of the file")
                    return
                eventnum, ts, clen, dlen = _HEADER.unpack_from(mm, at + 4)
                left = size - start
                if clen <= 0 or clen > MAX_CHANNEL:
                    self._damaged(at, "channel length %d (expected 1..%d)" % (clen, MAX_CHANNEL))
                    return
                if dlen < 0 or clen + dlen > left:
                    self._damaged(at, "data length %d with %d bytes left in the file" % (dlen, left - clen))
                    return
                channel = mm[start:start + clen].decode("utf-8", errors="replace")
                pos = start + clen + dlen
                yield Event(at, eventnum, ts, channel, mm[start + clen:pos])
        finally:
            mm.close()

    def _damaged(self, at, why):
        self.damaged_at, self.damage = at, why


def _types():
    from . import lcmtypes  # kept generated in the tree (tools/python/gen_lcmtypes.sh)
    return [getattr(lcmtypes, n) for n in ("sensor_batch_t", "sensor_sample_t", "actuator_cmd_t",
                                             "controller_status_t", "plant_truth_t")]


_BY_FINGERPRINT = None


def types_by_fingerprint():
    """{8-byte packed fingerprint: generated class} of the five message types."""
    global _BY_FINGERPRINT
    if _BY_FINGERPRINT is None:
        _BY_FINGERPRINT = {t._get_packed_fingerprint(): t for t in _types()}
    return _BY_FINGERPRINT


def message_type(data):
    """The generated class of an encoded message (by its fingerprint), or None for another type."""
    return types_by_fingerprint().get(bytes(data[:8]))


class DecodeError(ValueError):
    """A message of one of the project's types that does not decode (truncated, a bad count)."""


def decode(data):
    """The message decoded with its generated class; None when it is of none of the project's
    types; DecodeError when it is of one but does not decode."""
    t = message_type(data)
    if t is None:
        return None
    try:
        return t.decode(bytes(data))
    except (struct.error, ValueError, OverflowError, MemoryError) as e:
        raise DecodeError("%s: %s" % (t.__name__, e)) from e


def as_dict(msg):
    """A decoded message's fields as a dict (arrays as lists), in declaration order."""
    return {k: (list(v) if isinstance(v, (tuple, list)) else v) for k, v in ((k, getattr(msg, k)) for k in msg.__slots__)}


def read_messages(path, channels=None):
    """(event, message) for every event of the log whose message decodes with the project's types
    (channels: only these). Returns a generator; undecodable and foreign messages are skipped."""
    with LogFile(path) as log:
        for ev in log:
            if channels is not None and ev.channel not in channels:
                continue
            try:
                msg = decode(ev.data)
            except DecodeError:
                continue
            if msg is not None:
                yield ev, msg


class Arrays(dict):
    """The messages of one channel as numpy arrays, one per field, by the field's name (item or
    attribute: a["volts"] is a.volts), with one row per message, or per sample for sensor
    batches. Scalars are 1-D arrays (int64 or float64), the message's arrays 2-D (rows x length;
    rows of another length padded with NaN). Also: channel, type (the generated class's name), n
    (rows), dropped ({why: how many messages}, what was left out), tau_s (the period used for t,
    or None)."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError("%s has no field %r (fields: %s)" % (self.channel, name, ", ".join(self))) from None

    def __repr__(self):
        shapes = ", ".join("%s %s" % (k, "x".join(str(d) for d in v.shape)) for k, v in self.items())
        left = "; dropped " + ", ".join("%d %s" % (v, k) for k, v in self.dropped.items()) if self.dropped else ""
        return "<Arrays %s (%s): %d rows: %s%s>" % (self.channel, self.type, self.n, shapes, left)


def _column(values):
    import numpy as np
    if not values:
        return np.zeros(0)
    if isinstance(values[0], (list, tuple)):
        width = max(len(v) for v in values)
        if all(len(v) == width for v in values):
            return np.array(values, dtype=float).reshape(len(values), width)
        out = np.full((len(values), width), np.nan)
        for i, v in enumerate(values):
            out[i, :len(v)] = v
        return out
    return np.array(values, dtype=float if isinstance(values[0], float) else np.int64)


def _batch_rows(msgs, cols):
    """The columns of sensor batches expanded to one row per sample: sample = first_sample + j,
    t_ns = t0_ns + j dt_ns, volts (samples x channels); the batch's other fields repeated."""
    import numpy as np
    ns = cols["nsamples"]
    idx = np.repeat(np.arange(ns.size), ns)
    j = np.arange(idx.size) - np.repeat(np.cumsum(ns) - ns, ns)
    p = int(cols["nchannels"].max()) if ns.size else 0
    volts = np.full((idx.size, p), np.nan)
    at = 0
    for m in msgs:
        k = m.nsamples
        volts[at:at + k, :m.nchannels] = np.asarray(m.volts[:k * m.nchannels], dtype=float).reshape(k, m.nchannels)
        at += k
    out = {}
    for name, v in cols.items():
        if name == "first_sample":
            out["sample"] = v[idx] + j
        elif name == "t0_ns":
            out["t_ns"] = v[idx] + j * cols["dt_ns"][idx]
        else:
            out[name] = volts if name == "volts" else v[idx]
    return out


def to_arrays(path, channels=None, tau_s=None, drop_repeats=True):
    """The log's messages as numpy arrays, channel by channel: {channel: Arrays}, or the Arrays of
    one channel when channels is its name (a str); channels a set: only those.

    Fields as in lcmtypes/*.lcm, plus log_utime (the log's timestamp [us]) and t [s]:
      sensor_batch_t    one row per sample: sample (global index), t_ns and t (its time), volts
                        (samples x p), and the batch's period, applied_period, applied_flags,
                        applied_volts (samples x m), ... repeated on each of its samples;
      sensor_sample_t   one row per sample: t = t_ns * 1e-9;
      plant_truth_t     one row per period: t (its end), tip_w, force, applied_volts, state, ...;
      actuator_cmd_t, controller_status_t  one row per period: t = period * tau_s (when known).
    Left out (counted in .dropped): the plant's start requests (sensor batches of period -1 and
    no samples), its closing truth message (FLAG_STOPPED: not a period), and with drop_repeats a
    repeated sample or period (the plant repeats an unanswered message): the last one is kept,
    rows sorted by sample (sensors) or period (others), as the report reads beamlog's CSV files.
    tau_s: the control period for t of commands and statuses; None: from the log (nsamples *
    dt_ns of the sensor batches, else the truth's times), absent when it has neither.

        from smartbeam import lcmlog
        a = lcmlog.to_arrays("out/x/mimo/run.lcmlog")
        y, u, truth = a["BEAM_SENSORS"], a["BEAM_CMD"], a["BEAM_TRUTH"]
        plt.plot(y.t, y.volts[:, 0]); plt.step(u.t, u.volts[:, 0], where="post"); plt.plot(truth.t, truth.tip_w)
    """
    import numpy as np

    from .runs import unique_last
    single = isinstance(channels, str)
    want = {channels} if single else (set(channels) if channels is not None else None)
    grouped = {}  # channel: [type, [(timestamp, message)], messages of another type]
    for ev, msg in read_messages(path, want):
        g = grouped.setdefault(ev.channel, [type(msg), [], 0])
        if type(msg) is g[0]:
            g[1].append((ev.timestamp, msg))
        else:
            g[2] += 1
    types = {t.__name__: t for t in _types()}
    if tau_s is None:
        tau_s = _log_period(path)
    out = {}
    for channel, (t, items, foreign) in grouped.items():
        dropped = {}
        if foreign:
            dropped["messages of another type"] = foreign
        keep = items
        if t is types["sensor_batch_t"]:
            keep = [(ts, m) for ts, m in items if m.nsamples > 0]
            dropped["start requests"] = len(items) - len(keep)
        elif t is types["plant_truth_t"]:
            keep = [(ts, m) for ts, m in items if not m.flags & t.FLAG_STOPPED]
            dropped["closing messages"] = len(items) - len(keep)
        msgs = [m for _, m in keep]
        cols = {"log_utime": _column([ts for ts, _ in keep])}
        for name in t.__slots__:
            cols[name] = _column([getattr(m, name) for m in msgs])
        if t is types["sensor_batch_t"]:
            cols = _batch_rows(msgs, cols)
        n = cols["log_utime"].size
        key = "sample" if "sample" in cols else "period"
        if drop_repeats and key in cols and n:
            idx = unique_last(cols[key])
            dropped["repeats"] = n - idx.size
            cols = {k: v[idx] for k, v in cols.items()}
        if "t_ns" in cols:
            cols["t"] = cols["t_ns"] * 1e-9
        elif "t" not in cols and "period" in cols and tau_s is not None:
            cols["t"] = cols["period"] * tau_s
        a = Arrays(cols)
        a.channel, a.type, a.n, a.tau_s = channel, t.__name__, a["log_utime"].size, tau_s
        a.dropped = {k: v for k, v in dropped.items() if v}
        out[channel] = a
    if single:
        if channels not in out:
            raise KeyError("%s: no message of the project's types on channel %s" % (path, channels))
        return out[channels]
    return out


def _log_period(path):
    """tau [s] from the log: nsamples * dt_ns of its first sensor batch with samples, or t /
    (period + 1) of its first truth message (the state at the end of period k, at (k + 1) tau),
    whichever comes first; None when it has neither."""
    for _, m in read_messages(path):
        name = type(m).__name__
        if name == "sensor_batch_t" and m.nsamples > 0 and m.dt_ns > 0:
            return m.nsamples * m.dt_ns * 1e-9
        if name == "plant_truth_t" and m.period >= 0 and not m.flags & m.FLAG_STOPPED and m.t > 0:
            return m.t / (m.period + 1)
    return None


def summarize(path):
    """{"events", "damaged_at", "damage", "channels": {name: {"type", "messages", "undecodable"}}},
    the channels in order of first appearance; type "unknown" for a channel of no project type
    (beamlog's summary.json has the same names and counts)."""
    chans = {}
    n = 0
    with LogFile(path) as log:
        for ev in log:
            n += 1
            c = chans.setdefault(ev.channel, {"type": "unknown", "messages": 0, "undecodable": 0})
            c["messages"] += 1
            t = message_type(ev.data)
            try:
                ok = t is not None and (c["type"] in ("unknown", t.__name__)) and decode(ev.data) is not None
            except DecodeError:
                ok = False
            if ok:
                c["type"] = t.__name__
            else:
                c["undecodable"] += 1
        return {"log": path, "events": n, "damaged_at": log.damaged_at, "damage": log.damage,
                "skipped_bytes": log.skipped_bytes, "channels": chans}


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m smartbeam.lcmlog", description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n", 2)[2])
    ap.add_argument("log", metavar="LOG", help="an LCM log file (lcm-logger, beamrec)")
    ap.add_argument("--dump", metavar="CHANNEL", help="print each message of CHANNEL as one JSON line")
    ap.add_argument("-n", type=int, default=None, metavar="K", help="with --dump: the first K messages only")
    add_version_option(ap, "smartbeam.lcmlog")
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if a.dump is None:
            s = summarize(a.log)
            print("%s: %d events%s" % (a.log, s["events"], "" if s["damaged_at"] is None else
                                       ", damaged at byte %d: %s" % (s["damaged_at"], s["damage"])))
            for name, c in s["channels"].items():
                print("  %-24s %-20s %8d messages%s" % (name, c["type"], c["messages"],
                                                        ", %d undecodable" % c["undecodable"] if c["undecodable"] else ""))
            return 0
        k = 0
        for ev, msg in read_messages(a.log, {a.dump}):
            if a.n is not None and k >= a.n:
                break
            d = {"log_utime": ev.timestamp, "channel": ev.channel, "type": type(msg).__name__}
            d.update(as_dict(msg))
            print(json.dumps(d))
            k += 1
        return 0
    except OSError as e:
        print("smartbeam.lcmlog: %s: %s" % (a.log, e.strerror or e), file=sys.stderr)
        return 1
    except ImportError as e:
        print("smartbeam.lcmlog: %s" % e, file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
