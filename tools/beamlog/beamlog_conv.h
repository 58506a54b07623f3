/*
 * beamlog_conv - beamlog's conversion of an LCM log, event by event, into one CSV file per
 * channel (the columns: beamlog.c; a truth channel's fine-grid tip into a second file,
 * CHANNEL_tip.csv), with per-channel counts. One conversion at a time (the
 * channels are this module's state); beamlog.c is its command line, tests/fuzz/fuzz_beamlog.c
 * its fuzz harness.
 */
#ifndef SMARTBEAM_BEAMLOG_CONV_H
#define SMARTBEAM_BEAMLOG_CONV_H

#include <lcm/eventlog.h>
#include <stddef.h>
#include <stdint.h>

/* A big-endian 32-bit word (LCM's byte order, in the log framing and in messages). */
uint32_t beamlog_be32(const uint8_t *p);
/* Walks the event framing of an LCM log the way LCM's reader does (resync on the magic word,
 * then event number, timestamp, channel length, data length, channel, data) without trusting
 * it: LCM 1.3's reader allocates a declared length + 1 in an int, so a crafted length crashes
 * it. Returns how many events are whole (-1: the file cannot be read); *bad_at is the byte
 * offset of the first one that is not (-1: none), described in why. */
int64_t beamlog_check_framing(const char *path, int64_t *bad_at, char *why, size_t whylen);

/* Where the CSV files go (an existing folder; the string is borrowed until the end). */
void beamlog_set_outdir(const char *dir);
/* One event: its message recognised by fingerprint, checked, decoded and written as a row of its
 * channel's CSV file (opened at the channel's first message). */
void beamlog_handle(const lcm_eventlog_event_t *ev);

typedef struct beamlog_channel {
  const char *name, *type; /* borrowed until beamlog_reset */
  int64_t messages, undecodable, gaps, repeats;
  int has_csv;
  int64_t tip_rows, tip_dt_ns; /* truth: rows of CHANNEL_tip.csv (the tip at every sample instant) and
                                  their spacing [ns]; 0 when the messages carry none */
} beamlog_channel_t;
int beamlog_nchannels(void);
void beamlog_channel(int i, beamlog_channel_t *out);
/* Closes the CSV files: 0, or -1 when one failed to close (a write error). */
int beamlog_close(void);
/* Closes and forgets every channel: the next event starts a new conversion. */
void beamlog_reset(void);

#endif
