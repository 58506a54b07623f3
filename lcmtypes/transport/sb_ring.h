/*
 * sb_ring.h - bounded single-producer single-consumer ring of fixed-size slots (C11 atomics).
 *
 * Lock-free: push and pop never block and never allocate. Exactly one thread pushes and exactly
 * one other thread pops. The slot storage (capacity * slot_size bytes, capacity a power of two)
 * belongs to the caller, which allocates it at set-up. Used by beamctl and beamsim to hand data
 * between their real-time loop and their I/O thread.
 */
#ifndef SMARTBEAM_SB_RING_H
#define SMARTBEAM_SB_RING_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <string.h>

typedef struct sb_ring {
  _Atomic size_t head; /* next slot to write (producer) */
  _Atomic size_t tail; /* next slot to read (consumer) */
  size_t mask;         /* capacity - 1 */
  size_t slot_size;
  unsigned char *slots;
} sb_ring_t;

static inline void sb_ring_init(sb_ring_t *q, void *slots, size_t capacity, size_t slot_size) {
  atomic_init(&q->head, 0);
  atomic_init(&q->tail, 0);
  q->mask = capacity - 1;
  q->slot_size = slot_size;
  q->slots = (unsigned char *)slots;
}

/* Slot to fill in place, or NULL when full. Producer only; publish it with sb_ring_commit. */
static inline void *sb_ring_claim(sb_ring_t *q) {
  const size_t h = atomic_load_explicit(&q->head, memory_order_relaxed);
  const size_t t = atomic_load_explicit(&q->tail, memory_order_acquire);
  if (h - t > q->mask) return NULL;
  return q->slots + (h & q->mask) * q->slot_size;
}
static inline void sb_ring_commit(sb_ring_t *q) {
  const size_t h = atomic_load_explicit(&q->head, memory_order_relaxed);
  atomic_store_explicit(&q->head, h + 1, memory_order_release);
}

/* Oldest slot to read in place, or NULL when empty. Consumer only; release it with
 * sb_ring_release. */
static inline const void *sb_ring_peek(sb_ring_t *q) {
  const size_t t = atomic_load_explicit(&q->tail, memory_order_relaxed);
  const size_t h = atomic_load_explicit(&q->head, memory_order_acquire);
  if (t == h) return NULL;
  return q->slots + (t & q->mask) * q->slot_size;
}
static inline void sb_ring_release(sb_ring_t *q) {
  const size_t t = atomic_load_explicit(&q->tail, memory_order_relaxed);
  atomic_store_explicit(&q->tail, t + 1, memory_order_release);
}

static inline bool sb_ring_push(sb_ring_t *q, const void *item) {
  void *s = sb_ring_claim(q);
  if (!s) return false;
  memcpy(s, item, q->slot_size);
  sb_ring_commit(q);
  return true;
}
static inline bool sb_ring_pop(sb_ring_t *q, void *item) {
  const void *s = sb_ring_peek(q);
  if (!s) return false;
  memcpy(item, s, q->slot_size);
  sb_ring_release(q);
  return true;
}

/* True when nothing is queued (either side may ask; the answer may be stale at once). */
static inline bool sb_ring_empty(sb_ring_t *q) {
  return atomic_load_explicit(&q->tail, memory_order_acquire) == atomic_load_explicit(&q->head, memory_order_acquire);
}

#endif /* SMARTBEAM_SB_RING_H */
