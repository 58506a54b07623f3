/*
 * Harness: beamlog's per-event handler on the events of an LCM log: each message recognised by
 * its type fingerprint, decoded with the generated decoder (after beamlog's own checks) and
 * written as a CSV row (beamlog_conv.h, beamlog's own conversion); the CSV files go to a private
 * scratch folder, emptied after every input.
 * Input: an LCM log file. Its framing (sync word, event number, timestamp, channel and data
 * lengths, big-endian) is read here as lcm_eventlog_read_next_event reads it, with the same
 * checks, but into buffers of exactly the sizes present: LCM's own reader (liblcm 1.3.1)
 * allocates whatever data length an event declares before reading it (up to 2 GiB for a
 * corrupt log) and crashes on a declared length of 2^31 - 1 (calloc(len + 1) overflows, then
 * fread writes through NULL); that is a defect of the library, not fuzzed here.
 * Verdict: accepted when the log holds at least one event and every event decoded.
 */
#include <dirent.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "beamlog_conv.h"

#include "fuzz_common.h"

static char scratch[] = "/tmp/smartbeam-fuzz-beamlog.XXXXXX";

static void empty_scratch(void) {
  DIR *d = opendir(scratch);
  if (!d) return;
  struct dirent *e;
  while ((e = readdir(d)) != NULL) {
    if (e->d_name[0] == '.') continue;
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", scratch, e->d_name);
    (void)unlink(path);
  }
  closedir(d);
}

static void remove_scratch(void) {
  empty_scratch();
  (void)rmdir(scratch);
}

static int64_t be64(const uint8_t *p) { return (int64_t)((uint64_t)beamlog_be32(p) << 32 | beamlog_be32(p + 4)); }
static bool have_outdir;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  if (!have_outdir) {
    if (!mkdtemp(scratch)) abort();
    beamlog_set_outdir(scratch);
    have_outdir = true;
    atexit(remove_scratch);
  }
  int64_t events = 0;
  size_t pos = 0;
  for (;;) {
    uint32_t magic = 0; /* as LCM: slide byte by byte to the next sync word */
    while (pos < size && magic != 0xEDA1DA01u) magic = magic << 8 | data[pos++];
    if (magic != 0xEDA1DA01u || size - pos < 24) break;
    lcm_eventlog_event_t ev = {.eventnum = be64(data + pos), .timestamp = be64(data + pos + 8),
                               .channellen = (int32_t)beamlog_be32(data + pos + 16),
                               .datalen = (int32_t)beamlog_be32(data + pos + 20)};
    pos += 24;
    if (ev.channellen <= 0 || ev.channellen >= 1000 || ev.datalen < 0) break;
    if (size - pos < (size_t)ev.channellen) break;
    ev.channel = calloc(1, (size_t)ev.channellen + 1);
    if (!ev.channel) abort();
    memcpy(ev.channel, data + pos, (size_t)ev.channellen);
    pos += (size_t)ev.channellen;
    if (size - pos < (size_t)ev.datalen) {
      free(ev.channel);
      break;
    }
    ev.data = malloc(ev.datalen ? (size_t)ev.datalen : 1);
    if (!ev.data) abort();
    memcpy(ev.data, data + pos, (size_t)ev.datalen);
    pos += (size_t)ev.datalen;
    beamlog_handle(&ev);
    events++;
    free(ev.channel);
    free(ev.data);
  }
  int64_t messages = 0, undecodable = 0;
  bool files = false;
  for (int i = 0; i < beamlog_nchannels(); ++i) {
    beamlog_channel_t ch;
    beamlog_channel(i, &ch);
    messages += ch.messages;
    undecodable += ch.undecodable;
    FUZZ_CHECK(ch.undecodable <= ch.messages);
    files |= ch.has_csv != 0;
  }
  FUZZ_CHECK(beamlog_close() == 0);
  FUZZ_CHECK(messages <= events);
  fuzz_verdict = events > 0 && undecodable == 0 && messages == events;
  beamlog_reset();
  if (files) empty_scratch();
  return 0;
}
