/*
 * tap.h - the reading half of beamrec and beambridge: subscribes to chosen channels of a transport
 * URL (shm:// included) and hands every message to a sink (beamrec: an LCM log file; beambridge:
 * an LCM URL), until SIGINT/SIGTERM/SIGHUP, a duration, or the loss of the source; counts per
 * channel what the sink took, what it refused and what the source lost.
 *
 * Over shm:// a tap is one more reader of the segment: it keeps its own cursor per ring and no
 * writer ever waits for it (sb_shm.c), so it cannot block the loop; it is woken by each message
 * on its channels (the doorbell), so what it hands on keeps the loop's timing. What it costs the
 * loop is CPU time: with idle set it runs under SCHED_IDLE, only when a CPU has nothing else to
 * do (a realtime loop keeps its deadline slack), and falls behind when the loop keeps every CPU
 * busy (a free-running lockstep loop). A tap more than a ring (SB_SHM_SLOTS messages of one
 * channel) behind loses the oldest: counted per channel (lost). Over LCM it waits on the socket.
 * On a stop the rings are read once more, so what the loop published before it is not left out.
 */
#ifndef SMARTBEAM_TAP_H
#define SMARTBEAM_TAP_H

#include <stdint.h>
#include <stdio.h>

#include "sb_transport.h"

enum { TAP_MAX_CH = 16 };

/* Takes one message; 0 taken, -1 refused (counted failed; the tap goes on). */
typedef int (*tap_sink_t)(const char *channel, const void *data, size_t len, void *user);

typedef struct tap tap_t;
typedef struct tap_chan {
  const char *name;
  int64_t messages, bytes; /* taken by the sink */
  int64_t failed;          /* refused by the sink */
  int64_t lost;            /* lost on the source before the tap read them (sb_tp_channel_lost) */
  tap_t *tap;
} tap_chan_t;

struct tap {
  const char *prog;          /* message prefix */
  tap_chan_t ch[TAP_MAX_CH];
  int nch;                   /* 0 after beamlog_tap_init: beamlog_tap_run takes the five smartbeam channels */
  double duration_s;         /* wall seconds; 0 until a signal */
  int idle;                  /* run under SCHED_IDLE */
  int quiet;                 /* --quiet: no start line (nor counts: the programs print them) */
  int started;               /* beamlog_tap_run subscribed (the counts mean something) */
  tap_sink_t sink;
  void *sink_user;
  sb_tp_stats_t stats;       /* the source's counters at the end */
};

/* One of a program's two required options, "--NAME VALUE" (or -LETTER VALUE). */
typedef struct tap_arg {
  const char *name;
  int letter;
  const char **value; /* set when given; NULL before */
} tap_arg_t;

/* The usage text of the options every tap takes. */
#define TAP_OPTIONS_HELP                                                                              \
  "  --channel CH     a channel to take (repeat, up to 16; default BEAM_SENSORS, BEAM_SAMPLES,\n"        \
  "                   BEAM_CMD, BEAM_CTRL_STATUS, BEAM_TRUTH)\n"                                          \
  "  --duration S     stop after S seconds of wall time (default 0: at SIGINT/SIGTERM/SIGHUP)\n"           \
  "  --idle           run under SCHED_IDLE: only on CPU time nothing else wants (a realtime loop\n"      \
  "                   keeps its slack; behind a loop that keeps every CPU busy, more is dropped)\n"       \
  "  --quiet          no start line and no counts on stderr (errors still)\n"                         \
  "  --help           this text\n"                                                                    \
  "  --version        the version (smartbeam's, with the git commit)\n"

void beamlog_tap_init(tap_t *t, const char *prog);
/* Parses the command line: the program's two required options (own) and the tap's
 * (TAP_OPTIONS_HELP), --help (usage on stdout), --version. Returns -1 to go on, else the exit status to end
 * with now: 0 after --help or --version, 2 for a bad, missing or unexpected argument (said on stderr). */
int beamlog_tap_parse(tap_t *t, int argc, char **argv, const tap_arg_t own[2], void (*usage)(FILE *));
/* Opens url, subscribes to the channels and hands what arrives to sink until a stop (idle: the
 * calling thread to SCHED_IDLE first, a warning if refused). Exit status:
 * 0 stopped (signal or duration), 1 the source could not be opened or read, 3 the source was lost
 * mid-run (shm://: its segment removed, replaced, truncated or overwritten; sb_tp_check), each
 * said on stderr. The counts are in t->ch and t->stats. */
int beamlog_tap_run(tap_t *t, const char *url, tap_sink_t sink, void *user);
/* One line per channel and a total, "PROG: CH: N VERB, D dropped (L lost on the source, F not VERB),
 * B bytes", on f. */
void beamlog_tap_report(const tap_t *t, FILE *f, const char *verb, const char *route);

#endif /* SMARTBEAM_TAP_H */
