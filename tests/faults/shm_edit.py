#!/usr/bin/env python3
"""Edits a live smartbeam shm segment the way a hostile or broken same-user process could
(lcmtypes/transport/sb_shm.h has the layout): used by test_shm_hostile.sh.

usage: shm_edit.py PATH header-random            random bytes over the whole header
       shm_edit.py PATH claiming                 every channel-table entry CLAIMING
       shm_edit.py PATH rings CMD_CH SENSOR_CH   CMD_CH's head near 2^64, SENSOR_CH's head 5 back
                                                 and random sequence words over its ring
       shm_edit.py PATH head CH                  prints CH's head (messages published on it)
"""
import mmap
import os
import random
import struct
import sys

CHANNELS, SLOTS, SLOT_BYTES = 16, 64, 8192
CHAN0 = 48                      # magic 8, version/header_bytes/channels/slots/slot_bytes/pad 24,
                                # total_bytes 8, init_done 4, doorbell 4
CHAN_BYTES = 64 + 4 + 4 + 8     # name, state, pad, head
HEADER = (CHAN0 + CHANNELS * CHAN_BYTES + 63) // 64 * 64
SLOT = 8 + 4 + 4 + SLOT_BYTES   # seq, len, pad, data


def entry(m, name):
    for i in range(CHANNELS):
        off = CHAN0 + i * CHAN_BYTES
        if m[off:off + 64].split(b"\0")[0] == name.encode():
            return i, off
    sys.exit(f"shm_edit.py: no channel {name} in the table")


def main():
    path, what = sys.argv[1], sys.argv[2]
    fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW)
    m = mmap.mmap(fd, HEADER + CHANNELS * SLOTS * SLOT)
    rnd = random.Random(13)
    if what == "header-random":
        m[0:HEADER] = bytes(rnd.getrandbits(8) for _ in range(HEADER))
    elif what == "claiming":
        for i in range(CHANNELS):
            struct.pack_into("<I", m, CHAN0 + i * CHAN_BYTES + 64, 1)
    elif what == "rings":
        _, off = entry(m, sys.argv[3])
        struct.pack_into("<Q", m, off + 72, 2**64 - 3)
        i, off = entry(m, sys.argv[4])
        head = struct.unpack_from("<Q", m, off + 72)[0]
        for k in range(SLOTS):
            struct.pack_into("<Q", m, HEADER + (i * SLOTS + k) * SLOT, rnd.getrandbits(64) & ~1)
        struct.pack_into("<Q", m, off + 72, max(head - 5, 0))
    elif what == "head":
        _, off = entry(m, sys.argv[3])
        print(struct.unpack_from("<Q", m, off + 72)[0])
    else:
        sys.exit(f"shm_edit.py: unknown edit {what}")
    m.close()
    os.close(fd)


if __name__ == "__main__":
    main()
