/*
 * beamsim's command channel (plant/beamsim/beamsim_latch.h) driven in-process, table-driven: one row
 * per rule of the plant in README.md's failure table ("What happens when something fails": the
 * controller killed, two controllers, forged and spoofed SHUTDOWN, --safe-volts, a stopped
 * controller's backlog, stale data) and per rule of the timing contract (docs/design/timing.md:
 * the command answering period k - 1 - L is latched at k; another contract's, data not yet
 * published or too old; late, outdated, stale, superseded, too far ahead; held, the watchdog's 0 V,
 * the clamp; the lockstep's early SHUTDOWN). Each row is an input sequence (offers with their
 * arrival times, the period whose latch comes next and its time; latches with their times) with
 * the expected output of each step: the verdict of an offer and the flags it adds to the truth
 * still to be published, the echo of a latch (the command held, its volts bit for bit, the echo's
 * and the truth's flags, the margin), whether a latch is ready (lockstep), the owner and the
 * counters. Every row runs for latch_periods L = 0 and L = 1 unless it is about one of them: leads
 * are written OWN (1 + L, this contract's) and OTHER (2 - L, the other's).
 *
 * Times are in milliseconds: realtime rows latch period k at k ms (tau 1 ms); lockstep rows offer
 * with no latch time (LS) and latch at the wall time the plant gives.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "beamsim_latch.h"
#include "smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h"
#include "smartbeam/lcmtypes/smartbeam_plant_truth_t.h"
#include "smartbeam/lcmtypes/smartbeam_sensor_batch_t.h"

/* the flags, short */
#define SD (SMARTBEAM_ACTUATOR_CMD_T_FLAG_SHUTDOWN | SMARTBEAM_ACTUATOR_CMD_T_FLAG_SAFE)
#define T_NC SMARTBEAM_PLANT_TRUTH_T_FLAG_NO_COMMAND
#define T_WD SMARTBEAM_PLANT_TRUTH_T_FLAG_WATCHDOG
#define T_CL SMARTBEAM_PLANT_TRUTH_T_FLAG_CLAMPED
#define T_LATE SMARTBEAM_PLANT_TRUTH_T_FLAG_LATE
#define T_FOR SMARTBEAM_PLANT_TRUTH_T_FLAG_FOREIGN
#define A_HELD SMARTBEAM_SENSOR_BATCH_T_APPLIED_HELD
#define A_WD SMARTBEAM_SENSOR_BATCH_T_APPLIED_WATCHDOG
#define A_CL SMARTBEAM_SENSOR_BATCH_T_APPLIED_CLAMPED

/* the sources: two controllers and a forger */
#define SA 0xA11CEULL
#define SB 0xB0BULL
#define SF 0xF0F0ULL

/* leads (period - answers): this contract's, the other's, or none (answers -1); any other value
 * is the lead itself */
#define OWN 1000
#define OTHER 1001
#define NONE 1002
#define LS (-1.0) /* lockstep: no latch time for the next period (INT64_MAX) */

enum { END, OFFER, LATCH, READY, COUNTS, OWNER, FOREIGN_IDS, CONTRACT_LEAD };

typedef struct counts {
  int64_t commands, no_command, stale, late, outdated, foreign, contract, clamped, owners;
} counts_t;

typedef struct step {
  int op;
  uint64_t src;          /* OFFER: the command's source; OWNER, FOREIGN_IDS: the expected ids */
  uint64_t src2;         /* FOREIGN_IDS: the owner when it was refused */
  int64_t period;        /* OFFER: the period it names; LATCH, READY: the period latched */
  int lead;              /* OFFER */
  int32_t flags;         /* OFFER: actuator_cmd_t FLAG_* */
  double v;              /* OFFER: volts (v on channel 0, -v on channel 1); LATCH: the volts held */
  double at_ms;          /* OFFER: arrival; LATCH: the latch's time */
  int64_t next;          /* OFFER: the period whose latch comes next */
  double latch_ms;       /* OFFER: its time (LS: lockstep) */
  int verdict;           /* OFFER */
  int32_t tflags;        /* OFFER: what it adds to the truth still to be published; LATCH: the truth's flags */
  bool expect;           /* LATCH: a command was due */
  int64_t applied;       /* LATCH: the command held */
  int32_t aflags;        /* LATCH: the echo's APPLIED_* */
  double margin_ms;      /* LATCH: latch minus the arrival of the command latched (0: none) */
  bool shutdown;         /* LATCH: a SHUTDOWN was latched */
  bool ready;            /* READY */
  counts_t n;            /* COUNTS */
} step_t;

#define O(src_, period_, lead_, flags_, v_, at_, next_, latch_, verdict_, tflags_)                                 \
  {.op = OFFER, .src = (src_), .period = (period_), .lead = (lead_), .flags = (flags_), .v = (v_), .at_ms = (at_), \
   .next = (next_), .latch_ms = (latch_), .verdict = BEAMSIM_CMD_##verdict_, .tflags = (tflags_)}
#define LA(k_, at_, expect_, applied_, aflags_, tflags_, v_, margin_)                                           \
  {.op = LATCH, .period = (k_), .at_ms = (at_), .expect = (expect_), .applied = (applied_), .aflags = (aflags_), \
   .tflags = (tflags_), .v = (v_), .margin_ms = (margin_)}
/* a latch that takes a SHUTDOWN */
#define LSD(k_, at_, applied_, margin_)                                                                      \
  {.op = LATCH, .period = (k_), .at_ms = (at_), .expect = true, .applied = (applied_), .v = 0, .margin_ms = (margin_), \
   .shutdown = true}
#define RD(k_, yes_) {.op = READY, .period = (k_), .ready = (yes_)}
#define N(...) {.op = COUNTS, .n = {__VA_ARGS__}}
#define OWN_IS(src_) {.op = OWNER, .src = (src_)}
#define FOREIGN_WAS(src_, owner_) {.op = FOREIGN_IDS, .src = (src_), .src2 = (owner_)}
#define LEAD_WAS(lead_) {.op = CONTRACT_LEAD, .lead = (lead_)}

typedef struct row {
  const char *name;
  int only_l;           /* -1: both contracts, else only this one */
  int watchdog;         /* 0: 2 */
  bool early_shutdown;  /* lockstep */
  step_t s[40];
} row_t;

/* ---- the rows ---- */
static const row_t rows[] = {
    /* the contract */
    {"own contract: latched at the boundary it names, not before; clamped; margin", -1, 0, false,
     {O(SA, 2, OWN, 0, 50, 1.5, 2, 2.0, KEPT, 0),
      O(SA, 3, NONE, 0, 150, 1.8, 2, 2.0, KEPT, 0), /* a period ahead: waits for its own boundary */
      LA(2, 2.0, true, 2, 0, 0, 50, 0.5),
      LA(3, 3.0, true, 3, A_CL, T_CL, 100, 1.2),
      N(.commands = 2, .clamped = 1, .owners = 1), OWN_IS(SA)}},
    {"another contract's command: refused, counted, never claims; answers -1 passes either", -1, 0, false,
     {O(SA, 2, OTHER, 0, 50, 1.5, 2, 2.0, CONTRACT, 0), OWN_IS(0), LEAD_WAS(OTHER),
      O(SA, 2, NONE, 0, 20, 1.6, 2, 2.0, KEPT, 0), OWN_IS(SA),
      LA(2, 2.0, true, 2, 0, 0, 20, 0.4),
      O(SA, 3, OTHER, 0, 30, 2.7, 3, 3.0, CONTRACT, 0),
      LA(3, 3.0, true, 2, A_HELD, T_NC, 20, 0),
      O(SB, 4, OTHER, 0, 30, 3.5, 4, 4.0, FOREIGN, T_FOR), /* another source: foreign first */
      N(.commands = 1, .no_command = 1, .foreign = 1, .contract = 2, .owners = 1)}},
    {"start: u(0) and u(1) answer the start request (answers -1) under either contract", -1, 0, false,
     {O(SA, 0, NONE, 0, 5, -20.0, 0, 0.0, KEPT, 0), O(SA, 1, NONE, 0, 6, -19.9, 0, 0.0, KEPT, 0),
      O(SA, 0, NONE, 0, 5, -10.0, 0, 0.0, KEPT, 0), /* the second start request's answer supersedes */
      LA(0, 0.0, false, 0, 0, 0, 5, 10.0), LA(1, 1.0, true, 1, 0, 0, 6, 20.9),
      N(.commands = 2, .stale = 1, .owners = 1)}},
    {"data not yet published, or older than the contract: refused (outdated), never claims", -1, 0, false,
     {O(SA, 5, 0, 0, 9, 2.5, 3, 3.0, AGED, 0),   /* answers its own period */
      O(SA, 5, OWN, 0, 9, 2.5, 3, 3.0, AGED, 0), /* answers next + 1 - L >= next: not published */
      O(SA, 5, 3, 0, 9, 2.5, 3, 3.0, AGED, 0),   /* lead 3: older than either contract */
      O(SA, 4, -1, 0, 9, 2.5, 3, 3.0, AGED, 0),  /* answers a later period */
      OWN_IS(0), N(.outdated = 4)}},
    {"L = 0: a command for the period after next answers data not yet published", 0, 0, false,
     {O(SA, 4, OWN, 0, 9, 2.5, 3, 3.0, AGED, 0), OWN_IS(0), N(.outdated = 1)}},
    {"L = 1: the answer to the batch just published names the period after next, held to its boundary", 1, 0,
     false,
     {O(SA, 3, OWN, 0, 30, 1.5, 2, 2.0, KEPT, 0), /* answers 1, published at 2 - Delta */
      O(SA, 4, OWN, 0, 40, 2.6, 3, 3.0, KEPT, 0), /* answers 2 */
      LA(2, 2.0, true, -1, A_HELD, T_NC, 0, 0), LA(3, 3.0, true, 3, 0, 0, 30, 1.5),
      LA(4, 4.0, true, 4, 0, 0, 40, 1.4), N(.commands = 2, .no_command = 1, .owners = 1)}},
    /* late, outdated, stale */
    {"lockstep: a command for the period just latched is late, never applied, LATE on that truth", -1, 0, false,
     {O(SA, 2, OWN, 0, 10, 1.0, 2, LS, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 10, 1.0),
      LA(3, 5.0, true, 2, A_HELD, T_NC, 10, 0), /* the plant gave up waiting */
      O(SA, 3, OWN, 0, 30, 6.0, 4, LS, LATE, T_LATE), O(SA, 4, OWN, 0, 40, 6.1, 4, LS, KEPT, 0),
      LA(4, 6.2, true, 4, 0, 0, 40, 0.1),
      O(SA, 3, OWN, 0, 30, 7.0, 5, LS, STALE, 0), /* older than one latched */
      N(.commands = 2, .no_command = 1, .late = 1, .stale = 1, .owners = 1)}},
    {"realtime: after its boundary is late; kept early but arrived after its latch (the loop ran late): late",
     -1, 0, false,
     {O(SA, 2, OWN, 0, 10, 1.9, 2, 2.0, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 10, 0.1),
      O(SA, 3, OWN, 0, 30, 3.05, 3, 3.0, LATE, 0), /* LATE goes on period 3's own truth */
      LA(3, 3.0, true, 2, A_HELD, T_NC | T_LATE, 10, 0),
      O(SA, 5, NONE, 0, 50, 4.1, 4, 4.0, KEPT, 0), /* for 5: in time */
      O(SA, 4, NONE, 0, 40, 4.1, 3, 3.0, KEPT, 0), /* collected for 3's latch, arrived after 4's */
      LA(4, 4.0, true, 2, A_HELD, T_NC | T_LATE, 10, 0), LA(5, 5.0, true, 5, 0, 0, 50, 0.9),
      N(.commands = 2, .no_command = 2, .late = 2, .owners = 1)}},
    {"the newest command for a period wins (the one it supersedes: stale)", -1, 0, false,
     {O(SA, 2, OWN, 0, 10, 1.5, 2, 2.0, KEPT, 0), O(SA, 2, NONE, 0, 20, 1.6, 2, 2.0, KEPT, 0),
      LA(2, 2.0, true, 2, 0, 0, 20, 0.4), O(SA, 2, OWN, 0, 30, 2.1, 3, 3.0, STALE, 0),
      N(.commands = 1, .stale = 2, .owners = 1)}},
    {"more than BEAMSIM_LATCH_SLOTS - 1 periods ahead: stale (a controller counting a run that died)", -1, 0, false,
     {O(SA, 5, NONE, 0, 50, 1.5, 2, 2.0, KEPT, 0), O(SA, 6, NONE, 0, 60, 1.5, 2, 2.0, STALE, 0),
      O(SA, 1000, NONE, 0, 60, 1.5, 2, 2.0, STALE, 0), LA(2, 2.0, true, -1, A_HELD, T_NC, 0, 0),
      LA(3, 3.0, true, -1, A_HELD, T_NC, 0, 0), LA(4, 4.0, true, -1, A_WD, T_NC | T_WD, 0, 0),
      LA(5, 5.0, true, 5, 0, 0, 50, 3.5), N(.commands = 1, .no_command = 3, .stale = 2, .owners = 1)}},
    /* held, the watchdog, the clamp */
    {"controller killed: held --watchdog periods, then 0 V, every one NO_COMMAND; back: applied at once", -1, 0,
     false,
     {O(SA, 2, OWN, 0, 10, 1.5, 2, 2.0, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 10, 0.5),
      LA(3, 3.0, true, 2, A_HELD, T_NC, 10, 0), LA(4, 4.0, true, 2, A_HELD, T_NC, 10, 0),
      LA(5, 5.0, true, -1, A_WD, T_NC | T_WD, 0, 0), LA(6, 6.0, true, -1, A_WD, T_NC | T_WD, 0, 0),
      LA(7, 7.0, true, -1, A_WD, T_NC | T_WD, 0, 0), O(SA, 8, OWN, 0, 80, 7.5, 8, 8.0, KEPT, 0),
      LA(8, 8.0, true, 8, 0, 0, 80, 0.5), LA(9, 9.0, true, 8, A_HELD, T_NC, 80, 0),
      N(.commands = 2, .no_command = 6, .owners = 1), OWN_IS(SA)}},
    {"--watchdog 1: one period held, then 0 V", -1, 1, false,
     {O(SA, 2, OWN, 0, 10, 1.5, 2, 2.0, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 10, 0.5),
      LA(3, 3.0, true, 2, A_HELD, T_NC, 10, 0), LA(4, 4.0, true, -1, A_WD, T_NC | T_WD, 0, 0),
      N(.commands = 1, .no_command = 2, .owners = 1)}},
    {"clamped to the limit, the held periods too (CLAMPED), not the watchdog's 0 V", -1, 0, false,
     {O(SA, 2, OWN, 0, -150, 1.5, 2, 2.0, KEPT, 0), LA(2, 2.0, true, 2, A_CL, T_CL, -100, 0.5),
      LA(3, 3.0, true, 2, A_HELD | A_CL, T_NC | T_CL, -100, 0),
      LA(4, 4.0, true, 2, A_HELD | A_CL, T_NC | T_CL, -100, 0),
      LA(5, 5.0, true, -1, A_WD, T_NC | T_WD, 0, 0), N(.commands = 1, .no_command = 3, .clamped = 3, .owners = 1)}},
    {"no command due (open loop, before the first answer): held unflagged, the owner's silence not counted", -1, 0,
     false,
     {LA(0, 0.0, false, -1, 0, 0, 0, 0), LA(1, 1.0, false, -1, 0, 0, 0, 0),
      O(SA, 3, NONE, 0, 30, 2.0, 2, 2.0, KEPT, 0), LA(2, 400.0, false, -1, 0, 0, 0, 0),
      LA(3, 401.0, false, 3, 0, 0, 30, 399.0), LA(4, 402.0, false, 3, 0, 0, 30, 0), OWN_IS(SA),
      N(.commands = 1, .owners = 1)}},
    /* the channel's owner */
    {"two controllers: the second refused, FOREIGN, both ids; the first's SHUTDOWN frees the channel", -1, 0, false,
     {O(SA, 2, OWN, 0, 10, 1.5, 2, 2.0, KEPT, 0), O(SB, 2, OWN, 0, 90, 1.6, 2, 2.0, FOREIGN, T_FOR),
      FOREIGN_WAS(SB, SA), LA(2, 2.0, true, 2, 0, 0, 10, 0.5),
      O(SA, 3, NONE, SD, 5, 2.5, 3, 3.0, KEPT, 0), O(SB, 3, OWN, 0, 90, 2.6, 3, 3.0, FOREIGN, T_FOR),
      LSD(3, 3.0, 3, 0.5), OWN_IS(0), LA(4, 4.0, true, 3, A_HELD, T_NC, 0, 0),
      O(SB, 5, OWN, 0, 50, 4.5, 5, 5.0, KEPT, 0), OWN_IS(SB), LA(5, 5.0, true, 5, 0, 0, 50, 0.5),
      O(SA, 6, OWN, 0, 10, 5.5, 6, 6.0, FOREIGN, T_FOR), FOREIGN_WAS(SA, SB),
      N(.commands = 3, .no_command = 1, .foreign = 3, .owners = 2)}},
    {"the owner's SHUTDOWN for a period already past: late, and the channel free at once", -1, 0, false,
     {O(SA, 2, OWN, 0, 10, 1.5, 2, 2.0, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 10, 0.5),
      LA(3, 3.0, true, 2, A_HELD, T_NC, 10, 0),
      O(SA, 3, NONE, SD, 0, 3.2, 4, 4.0, LATE, T_LATE), OWN_IS(0),
      O(SB, 4, OWN, 0, 40, 3.5, 4, 4.0, KEPT, 0), OWN_IS(SB),
      N(.commands = 1, .no_command = 1, .late = 1, .owners = 2)}},
    {"an owner silent for more than --watchdog latches and 250 ms frees the channel, not sooner", -1, 0, false,
     {O(SA, 2, OWN, 0, 10, 1.0, 2, LS, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 10, 1.0),
      LA(3, 3.0, true, 2, A_HELD, T_NC, 10, 0), LA(4, 4.0, true, 2, A_HELD, T_NC, 10, 0),
      LA(5, 5.0, true, -1, A_WD, T_NC | T_WD, 0, 0), OWN_IS(SA), /* 3 latches, 4 ms */
      O(SB, 6, OWN, 0, 60, 5.5, 6, LS, FOREIGN, T_FOR),
      LA(6, 250.0, true, -1, A_WD, T_NC | T_WD, 0, 0), OWN_IS(SA), /* 249 ms since its last */
      LA(7, 251.0, true, -1, A_WD, T_NC | T_WD, 0, 0), OWN_IS(0),
      O(SB, 8, OWN, 0, 80, 251.5, 8, LS, KEPT, 0), OWN_IS(SB), LA(8, 252.0, true, 8, 0, 0, 80, 0.5),
      N(.commands = 2, .no_command = 5, .foreign = 1, .owners = 2)}},
    {"lockstep: 250 ms of silence in --watchdog latches is not enough (a slow wait, not a silence)", -1, 0, false,
     {O(SA, 2, OWN, 0, 10, 1.0, 2, LS, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 10, 1.0),
      LA(3, 1000.0, true, 2, A_HELD, T_NC, 10, 0), LA(4, 2000.0, true, 2, A_HELD, T_NC, 10, 0), OWN_IS(SA),
      LA(5, 3000.0, true, -1, A_WD, T_NC | T_WD, 0, 0), OWN_IS(0), N(.commands = 1, .no_command = 3, .owners = 1)}},
    {"late and refused commands of the owner are no silence (a loaded host keeps its controller)", -1, 0, false,
     {O(SA, 2, OWN, 0, 10, 1.0, 2, LS, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 10, 1.0),
      LA(3, 100.0, true, 2, A_HELD, T_NC, 10, 0), O(SA, 3, OWN, 0, 30, 101.0, 4, LS, LATE, T_LATE),
      LA(4, 200.0, true, 2, A_HELD, T_NC, 10, 0), O(SA, 9, 7, 0, 30, 201.0, 5, LS, AGED, 0),
      LA(5, 300.0, true, -1, A_WD, T_NC | T_WD, 0, 0), LA(6, 400.0, true, -1, A_WD, T_NC | T_WD, 0, 0),
      OWN_IS(SA), O(SB, 7, OWN, 0, 70, 401.0, 7, LS, FOREIGN, T_FOR),
      N(.commands = 1, .no_command = 4, .late = 1, .outdated = 1, .foreign = 1, .owners = 1)}},
    {"forged SHUTDOWN with 150 V from another source: refused, counted, FLAG_FOREIGN; the loop goes on", -1, 0,
     false,
     {O(SA, 2, OWN, 0, 10, 1.5, 2, 2.0, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 10, 0.5),
      O(SF, 3, OWN, SD, 150, 2.1, 3, 3.0, FOREIGN, T_FOR), O(SF, 4, OWN, SD, 150, 2.1, 3, 3.0, FOREIGN, T_FOR),
      FOREIGN_WAS(SF, SA), O(SA, 3, OWN, 0, 30, 2.5, 3, 3.0, KEPT, 0), LA(3, 3.0, true, 3, 0, 0, 30, 0.5),
      O(SA, 4, OWN, 0, 40, 3.5, 4, 4.0, KEPT, 0), LA(4, 4.0, true, 4, 0, 0, 40, 0.5), OWN_IS(SA),
      N(.commands = 3, .foreign = 2, .owners = 1)}},
    {"SHUTDOWN with 150 V under the owner's id: 0 V, never 150 V; the owner's next command takes it again", -1, 0,
     false,
     {O(SA, 2, OWN, 0, 10, 1.5, 2, 2.0, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 10, 0.5),
      O(SA, 3, OWN, SD, 150, 2.1, 3, 3.0, KEPT, 0), O(SA, 4, NONE, SD, 150, 2.1, 3, 3.0, KEPT, 0),
      LSD(3, 3.0, 3, 0.9), OWN_IS(0),
      O(SA, 4, OWN, 0, 40, 3.5, 4, 4.0, KEPT, 0), OWN_IS(SA), /* supersedes the forged one */
      LA(4, 4.0, true, 4, 0, 0, 40, 0.5), N(.commands = 3, .stale = 1, .owners = 1)}},
    {"--safe-volts 120 in the SHUTDOWN: 0 V from its period, the watchdog armed", -1, 0, false,
     {O(SA, 2, OWN, 0, 50, 1.5, 2, 2.0, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 50, 0.5),
      O(SA, 3, NONE, SD, 120, 2.5, 3, 3.0, KEPT, 0), LSD(3, 3.0, 3, 0.5),
      LA(4, 4.0, true, 3, A_HELD, T_NC, 0, 0), LA(5, 5.0, true, 3, A_HELD, T_NC, 0, 0),
      LA(6, 6.0, true, -1, A_WD, T_NC | T_WD, 0, 0), N(.commands = 2, .no_command = 3, .owners = 1)}},
    {"lockstep: the owner's SHUTDOWN for a later period is latched at once when the period has none", -1, 0, true,
     {O(SA, 2, OWN, 0, 50, 1.0, 2, LS, KEPT, 0), RD(2, true), LA(2, 2.0, true, 2, 0, 0, 50, 1.0),
      O(SA, 4, NONE, SD, 120, 2.5, 3, LS, KEPT, 0), RD(3, true), LSD(3, 3.0, 4, 0.5), OWN_IS(0),
      RD(4, false), LA(4, 4.0, true, 4, A_HELD, T_NC, 0, 0), N(.commands = 2, .no_command = 1, .owners = 1)}},
    {"lockstep: a period with a command of its own takes it before the SHUTDOWN that follows", -1, 0, true,
     {O(SA, 2, OWN, 0, 50, 1.0, 2, LS, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 50, 1.0),
      O(SA, 4, NONE, SD, 120, 2.5, 3, LS, KEPT, 0), O(SA, 3, OWN, 0, 30, 2.6, 3, LS, KEPT, 0),
      RD(3, true), LA(3, 3.0, true, 3, 0, 0, 30, 0.4), RD(4, true), LSD(4, 4.0, 4, 1.5), OWN_IS(0),
      N(.commands = 3, .owners = 1)}},
    {"realtime: a SHUTDOWN waits for its own boundary", -1, 0, false,
     {O(SA, 2, OWN, 0, 50, 1.5, 2, 2.0, KEPT, 0), RD(2, true), LA(2, 2.0, true, 2, 0, 0, 50, 0.5),
      O(SA, 4, NONE, SD, 120, 2.5, 3, 3.0, KEPT, 0), RD(3, false), LA(3, 3.0, true, 2, A_HELD, T_NC, 50, 0),
      OWN_IS(SA), RD(4, true), LSD(4, 4.0, 4, 1.5), OWN_IS(0), N(.commands = 2, .no_command = 1, .owners = 1)}},
    /* what the controller computes from old data */
    {"a stopped controller's backlog: long past outdated, latched stale, the period just past late, old data "
     "outdated; never applied, the watchdog's 0 V meanwhile", -1, 0, false,
     {O(SA, 2, OWN, 0, 10, 1.5, 2, 2.0, KEPT, 0), LA(2, 2.0, true, 2, 0, 0, 10, 0.5),
      LA(3, 3.0, true, 2, A_HELD, T_NC, 10, 0), LA(4, 4.0, true, 2, A_HELD, T_NC, 10, 0),
      LA(5, 5.0, true, -1, A_WD, T_NC | T_WD, 0, 0), LA(6, 6.0, true, -1, A_WD, T_NC | T_WD, 0, 0),
      O(SA, 2, OWN, 0, 20, 6.1, 7, 7.0, STALE, 0), O(SA, 3, OWN, 0, 30, 6.1, 7, 7.0, OUTDATED, 0),
      O(SA, 5, OWN, 0, 50, 6.1, 7, 7.0, OUTDATED, 0), O(SA, 6, OWN, 0, 60, 6.2, 7, 7.0, LATE, T_LATE),
      O(SA, 8, 5, 0, 80, 6.3, 7, 7.0, AGED, 0), /* the newest period's number, data 5 periods old */
      LA(7, 7.0, true, -1, A_WD, T_NC | T_WD, 0, 0), LA(8, 8.0, true, -1, A_WD, T_NC | T_WD, 0, 0), OWN_IS(SA),
      N(.commands = 1, .no_command = 6, .stale = 1, .late = 1, .outdated = 3, .owners = 1)}},
    {"a controller answering from data 50 periods old with the newest numbers: outdated, never applied", -1, 0, false,
     {O(SF, 0, NONE, 0, 0, -5.0, 0, 0.0, KEPT, 0), LA(0, 0.0, false, 0, 0, 0, 0, 5.0),
      O(SF, 61, 51, 0, 77, 59.5, 60, 60.0, AGED, 0), O(SF, 62, 51, 0, 77, 60.5, 61, 61.0, AGED, 0),
      LA(60, 60.0, true, 0, A_HELD, T_NC, 0, 0), LA(61, 61.0, true, 0, A_HELD, T_NC, 0, 0),
      LA(62, 62.0, true, -1, A_WD, T_NC | T_WD, 0, 0), N(.commands = 1, .no_command = 3, .outdated = 2, .owners = 1)}},
};

/* ---- the driver ---- */

static int64_t ns(double ms) { return (int64_t)llround(ms * 1e6); }

static int lead_of(int code, int l) { return code == OWN ? 1 + l : code == OTHER ? 2 - l : code; }

static const char *verdict_name(int v) {
  static const char *const names[] = {"KEPT", "FOREIGN", "CONTRACT", "AGED", "LATE", "OUTDATED", "STALE"};
  return v >= 0 && v < (int)(sizeof names / sizeof names[0]) ? names[v] : "?";
}

/* A failed step: the row, the contract and the step, then what differed. */
#define FAIL(...) failf(r, l, i, __VA_ARGS__)
static void failf(const row_t *r, int l, int i, const char *fmt, ...) __attribute__((format(printf, 4, 5)));
static void failf(const row_t *r, int l, int i, const char *fmt, ...) {
  char what[600];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(what, sizeof what, fmt, ap);
  va_end(ap);
  fail_msg("%s (L = %d), step %d: %s", r->name, l, i, what);
}

static void run_row(const row_t *r, int l) {
  const beamsim_latch_cfg_t cfg = {.m = 2, .limit_v = 100, .watchdog = r->watchdog ? r->watchdog : 2,
                                   .latch_periods = l, .owner_silence_ns = 250000000,
                                   .early_shutdown = r->early_shutdown};
  beamsim_latch_t L;
  beamsim_latch_init(&L, &cfg);
  for (int i = 0; r->s[i].op != END; ++i) {
    const step_t *s = &r->s[i];
    switch (s->op) {
      case OFFER: {
        beamsim_cmd_t c = {.source = s->src, .period = s->period, .arrival_ns = ns(s->at_ms), .flags = s->flags,
                           .n = 2, .volts = {s->v, -s->v}};
        c.answers = s->lead == NONE ? -1 : s->period - lead_of(s->lead, l);
        int32_t truth = 0;
        const int v = beamsim_latch_offer(&L, &c, s->next, s->latch_ms == LS ? INT64_MAX : ns(s->latch_ms), &truth);
        if (v != s->verdict)
          FAIL("the command for %lld answering %lld (next %lld): %s, expected %s", (long long)c.period,
               (long long)c.answers, (long long)s->next, verdict_name(v), verdict_name(s->verdict));
        if (truth != s->tflags) FAIL("the offer flagged the truth %d, expected %d", truth, s->tflags);
        break;
      }
      case LATCH: {
        beamsim_echo_t E;
        memset(&E, 0x5a, sizeof E); /* every field must be written */
        beamsim_latch_at(&L, s->period, ns(s->at_ms), s->expect, &E);
        if (E.applied_period != s->applied || E.applied_flags != s->aflags || E.truth_flags != s->tflags)
          FAIL("latch of %lld: holds %lld, echo flags %d, truth flags %d; expected %lld, %d, %d",
               (long long)s->period, (long long)E.applied_period, E.applied_flags, E.truth_flags,
               (long long)s->applied, s->aflags, s->tflags);
        if (E.u[0] != s->v || E.u[1] != -s->v) /* exact (a command's -0.0 is as good as 0) */
          FAIL("latch of %lld: volts %.17g %.17g, expected %.17g %.17g", (long long)s->period, E.u[0], E.u[1], s->v,
               -s->v);
        if (E.margin_ns != (int32_t)ns(s->margin_ms))
          FAIL("latch of %lld: margin %d ns, expected %lld", (long long)s->period, E.margin_ns,
               (long long)ns(s->margin_ms));
        if (L.shutdown_latched != s->shutdown)
          FAIL("latch of %lld: shutdown_latched %d, expected %d", (long long)s->period, L.shutdown_latched,
               s->shutdown);
        break;
      }
      case READY:
        if (beamsim_latch_ready(&L, s->period) != s->ready)
          FAIL("ready(%lld) is %d", (long long)s->period, !s->ready);
        break;
      case OWNER:
        if (beamsim_latch_owner(&L) != s->src || atomic_load(&L.n.owner) != s->src)
          FAIL("owner %llx (counters %llx), expected %llx", (unsigned long long)beamsim_latch_owner(&L),
               (unsigned long long)atomic_load(&L.n.owner), (unsigned long long)s->src);
        break;
      case FOREIGN_IDS:
        if (atomic_load(&L.n.foreign_source) != s->src || atomic_load(&L.n.foreign_owner) != s->src2)
          FAIL("foreign source %llx while %llx owned, expected %llx and %llx",
               (unsigned long long)atomic_load(&L.n.foreign_source),
               (unsigned long long)atomic_load(&L.n.foreign_owner), (unsigned long long)s->src,
               (unsigned long long)s->src2);
        break;
      case CONTRACT_LEAD:
        if (atomic_load(&L.n.contract_lead) != lead_of(s->lead, l))
          FAIL("contract lead %d, expected %d", atomic_load(&L.n.contract_lead), lead_of(s->lead, l));
        break;
      case COUNTS: {
        const counts_t *w = &s->n;
        const counts_t got = {atomic_load(&L.n.commands), atomic_load(&L.n.no_command), atomic_load(&L.n.stale),
                              atomic_load(&L.n.late), atomic_load(&L.n.outdated), atomic_load(&L.n.foreign),
                              atomic_load(&L.n.contract), atomic_load(&L.n.clamped), atomic_load(&L.n.owners)};
        if (memcmp(&got, w, sizeof got))
          FAIL("counters (commands, no_command, stale, late, outdated, foreign, contract, clamped, owners) %lld %lld "
               "%lld %lld %lld %lld %lld %lld %lld; expected %lld %lld %lld %lld %lld %lld %lld %lld %lld",
               (long long)got.commands, (long long)got.no_command, (long long)got.stale, (long long)got.late,
               (long long)got.outdated, (long long)got.foreign, (long long)got.contract, (long long)got.clamped,
               (long long)got.owners, (long long)w->commands, (long long)w->no_command, (long long)w->stale,
               (long long)w->late, (long long)w->outdated, (long long)w->foreign, (long long)w->contract,
               (long long)w->clamped, (long long)w->owners);
        break;
      }
      default:
        fail_msg("%s: step %d: unknown op %d", r->name, i, s->op);
    }
  }
}

typedef struct param {
  const row_t *row;
  int l;
  char name[200];
} param_t;

static void test_row(void **state) {
  const param_t *p = *state;
  run_row(p->row, p->l);
}

int main(void) {
  enum { NROWS = sizeof rows / sizeof rows[0] };
  static param_t params[2 * NROWS];
  static struct CMUnitTest tests[2 * NROWS];
  size_t n = 0;
  for (int l = 0; l <= 1; ++l)
    for (size_t i = 0; i < NROWS; ++i) {
      if (rows[i].only_l >= 0 && rows[i].only_l != l) continue;
      param_t *p = &params[n];
      p->row = &rows[i];
      p->l = l;
      snprintf(p->name, sizeof p->name, "L%d: %s", l, rows[i].name);
      tests[n] = (struct CMUnitTest){.name = p->name, .test_func = test_row, .initial_state = p};
      n++;
    }
  return _cmocka_run_group_tests("plant.latch", tests, n, NULL, NULL);
}
