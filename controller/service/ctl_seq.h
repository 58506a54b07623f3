/*
 * ctl_seq.h - which sensor messages beamctl believes: pure decisions on message indices (batch
 * periods, per-sample sample numbers) and on the age of a period's data, with their state. The
 * I/O thread (ctl_io.c) runs them on every message; the tests run them alone.
 *
 * Sequence (ctl_seq_check): an index in sequence (the next one, or within `ahead` after it) is
 * taken at once; the newest again is a repeat; down to `behind` below it, a late or duplicated
 * message of the run (the caller decides, as the period assembly does with samples). Any other
 * index is off the sequence: a jump ahead (a forged 2^62, a source that skipped) or a lower count
 * (a restarted source, a forged one). It is held, never used, until the next message confirms it
 * by continuing from it (the same index again, or up to ahead + 1 after it): then it is a new count
 * (RESTART). So a lone forged index costs nothing beyond the message, and a restarted source is
 * followed after one message instead of being ignored until it passes its old count. After a
 * silence (no index taken for silence_ns) any index starts a new count at once. Indices are
 * bounded (CTL_MAX_INDEX, refused by the decoders) so that no arithmetic on them overflows.
 *
 * Age (ctl_age_old, realtime clock only): a source on a period clock sends period k about
 * k tau after its period 0, so arrival - (k - base) tau is about constant for data delivered
 * promptly. The reference is the smallest such offset seen, relaxed upward by tau/8 per period
 * checked (a source whose clock drifts, or jitters, is followed); data whose offset is more than
 * bound_ns above it waited somewhere (a backlog after beamctl was stopped, a queue that keeps the
 * oldest): its command would answer the past, so it is not used. A source whose offset moved for
 * good (old by the same amount for CTL_AGE_REANCHOR periods over as many tau) is re-anchored.
 */
#ifndef SMARTBEAM_CTL_SEQ_H
#define SMARTBEAM_CTL_SEQ_H

#include <stdbool.h>
#include <stdint.h>

#define CTL_MAX_INDEX (INT64_C(1) << 53) /* largest period or sample index taken (285 years at 1 MHz) */
#define CTL_AGE_REANCHOR 8

typedef enum ctl_seq_verdict {
  CTL_SEQ_NEXT,    /* in sequence: taken */
  CTL_SEQ_REPEAT,  /* the newest taken index again */
  CTL_SEQ_BEHIND,  /* 2 .. behind + 1 below the next: a late or duplicated message of this run */
  CTL_SEQ_HELD,    /* off the sequence, not confirmed: not used (counted by the caller) */
  CTL_SEQ_RESTART, /* a new count: a held one confirmed, any after a silence, or the first one after
                      the start or a reset unless it is the one expected (0) */
} ctl_seq_verdict_t;

typedef struct ctl_seq {
  int64_t next;       /* one past the newest index taken (0 at the start and after a reset) */
  bool any;           /* an index was taken since the start or the last reset */
  int64_t held;       /* the off-sequence index seen last, -1: none */
  int64_t last_ns;    /* arrival of the newest index taken (or repeated) */
  int64_t ahead;      /* up to next + ahead is in sequence */
  int64_t behind;     /* BEHIND range below next - 1 */
  int64_t silence_ns; /* no index taken for this long: any index is a new count */
} ctl_seq_t;

void ctl_seq_init(ctl_seq_t *s, int64_t ahead, int64_t behind, int64_t silence_ns);
/* Nothing taken yet (after a start request): index 0 is next, any other starts a new count. */
void ctl_seq_reset(ctl_seq_t *s);
ctl_seq_verdict_t ctl_seq_check(ctl_seq_t *s, int64_t index, int64_t now_ns);
/* True when nothing was taken since the start or a reset, or nothing for at least span_ns. */
bool ctl_seq_idle(const ctl_seq_t *s, int64_t now_ns, int64_t span_ns);

typedef struct ctl_age {
  int64_t tau_ns, bound_ns;
  bool have;
  int64_t base;      /* period of the anchor */
  int64_t ref_ns;    /* reference offset: arrival - (period - base) tau of prompt data */
  int olds;          /* consecutive periods judged old */
  int64_t old_since; /* arrival of the first of them */
} ctl_age_t;

void ctl_age_init(ctl_age_t *a, int64_t tau_ns, int64_t bound_ns);
/* Forgets the anchor: the next period checked sets it (a new count). */
void ctl_age_reset(ctl_age_t *a);
/* True when period `period`, complete at now_ns, is older than the bound (not to be used). */
bool ctl_age_old(ctl_age_t *a, int64_t period, int64_t now_ns);

/* a + b, saturated at INT64_MAX (counters; b >= 0) */
static inline int64_t ctl_sat_add(int64_t a, int64_t b) { return a > INT64_MAX - b ? INT64_MAX : a + b; }

#endif /* SMARTBEAM_CTL_SEQ_H */
