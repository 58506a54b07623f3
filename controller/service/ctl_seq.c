#include "ctl_seq.h"

void ctl_seq_init(ctl_seq_t *s, int64_t ahead, int64_t behind, int64_t silence_ns) {
  *s = (ctl_seq_t){.next = 0, .held = -1, .ahead = ahead, .behind = behind, .silence_ns = silence_ns};
}

void ctl_seq_reset(ctl_seq_t *s) {
  s->next = 0;
  s->any = false;
  s->held = -1;
}

bool ctl_seq_idle(const ctl_seq_t *s, int64_t now_ns, int64_t span_ns) {
  return !s->any || now_ns - s->last_ns >= span_ns;
}

static ctl_seq_verdict_t take(ctl_seq_t *s, int64_t index, int64_t now_ns, ctl_seq_verdict_t v) {
  s->next = index + 1;
  s->any = true;
  s->held = -1;
  s->last_ns = now_ns;
  return v;
}

ctl_seq_verdict_t ctl_seq_check(ctl_seq_t *s, int64_t index, int64_t now_ns) {
  if (index < 0 || index > CTL_MAX_INDEX) return CTL_SEQ_HELD; /* the decoders refuse these */
  if (!s->any) return take(s, index, now_ns, index == s->next ? CTL_SEQ_NEXT : CTL_SEQ_RESTART);
  /* all within [0, 2^53 + 1]: no difference below overflows */
  if (index >= s->next && index - s->next <= s->ahead) return take(s, index, now_ns, CTL_SEQ_NEXT);
  if (index == s->next - 1) {
    s->held = -1;
    s->last_ns = now_ns;
    return CTL_SEQ_REPEAT;
  }
  if (index < s->next - 1 && s->next - 1 - index <= s->behind) return CTL_SEQ_BEHIND;
  /* off the sequence */
  if (now_ns - s->last_ns >= s->silence_ns) return take(s, index, now_ns, CTL_SEQ_RESTART);
  if (s->held >= 0 && index >= s->held && index - s->held <= s->ahead + 1)
    return take(s, index, now_ns, CTL_SEQ_RESTART); /* the message after it continues from it */
  s->held = index;
  return CTL_SEQ_HELD;
}

void ctl_age_init(ctl_age_t *a, int64_t tau_ns, int64_t bound_ns) {
  *a = (ctl_age_t){.tau_ns = tau_ns, .bound_ns = bound_ns};
}

void ctl_age_reset(ctl_age_t *a) { a->have = false; }

static bool anchor(ctl_age_t *a, int64_t period, int64_t now_ns) {
  a->have = true;
  a->base = period;
  a->ref_ns = now_ns;
  a->olds = 0;
  return false;
}

bool ctl_age_old(ctl_age_t *a, int64_t period, int64_t now_ns) {
  if (!a->have) return anchor(a, period, now_ns);
  const int64_t d = period - a->base; /* periods bounded by CTL_MAX_INDEX: no overflow */
  int64_t dt, off, age;
  if (d < 0 || __builtin_mul_overflow(d, a->tau_ns, &dt) || __builtin_sub_overflow(now_ns, dt, &off) ||
      __builtin_sub_overflow(off, a->ref_ns, &age))
    return anchor(a, period, now_ns); /* a count the anchor cannot place: a new one */
  if (age < 0) { /* the freshest data yet: the reference at once */
    a->ref_ns = off;
    age = 0;
  } else { /* followed upward by tau/8 a period (drift, jitter) */
    const int64_t up = age < a->tau_ns / 8 ? age : a->tau_ns / 8;
    a->ref_ns += up;
    age -= up;
  }
  if (age <= a->bound_ns) {
    a->olds = 0;
    return false;
  }
  if (a->olds++ == 0) a->old_since = now_ns;
  /* old by about the same amount period after period, at the source's pace: its clock moved */
  if (a->olds >= CTL_AGE_REANCHOR && now_ns - a->old_since >= (CTL_AGE_REANCHOR - 1) * a->tau_ns)
    return anchor(a, period, now_ns);
  return true;
}
