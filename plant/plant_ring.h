/*
 * plant_ring.h - bounded single-producer single-consumer ring of fixed-size slots (C11 atomics).
 *
 * Lock-free: push and pop never block and never allocate. Exactly one thread pushes and exactly
 * one other thread pops. The slot storage (capacity * slot_size bytes, capacity a power of two)
 * belongs to the caller, which allocates it at set-up.
 */
#ifndef SMARTBEAM_PLANT_RING_H
#define SMARTBEAM_PLANT_RING_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <string.h>

typedef struct plant_ring {
  _Atomic size_t head; /* next slot to write (producer) */
  _Atomic size_t tail; /* next slot to read (consumer) */
  size_t mask;         /* capacity - 1 */
  size_t slot_size;
  unsigned char *slots;
} plant_ring_t;

static inline void plant_ring_init(plant_ring_t *q, void *slots, size_t capacity, size_t slot_size) {
  atomic_init(&q->head, 0);
  atomic_init(&q->tail, 0);
  q->mask = capacity - 1;
  q->slot_size = slot_size;
  q->slots = (unsigned char *)slots;
}

/* Slot to fill in place, or NULL when full. Producer only; publish it with plant_ring_commit. */
static inline void *plant_ring_claim(plant_ring_t *q) {
  const size_t h = atomic_load_explicit(&q->head, memory_order_relaxed);
  const size_t t = atomic_load_explicit(&q->tail, memory_order_acquire);
  if (h - t > q->mask) return NULL;
  return q->slots + (h & q->mask) * q->slot_size;
}
static inline void plant_ring_commit(plant_ring_t *q) {
  const size_t h = atomic_load_explicit(&q->head, memory_order_relaxed);
  atomic_store_explicit(&q->head, h + 1, memory_order_release);
}

/* Oldest slot to read in place, or NULL when empty. Consumer only; release it with
 * plant_ring_release. */
static inline const void *plant_ring_peek(plant_ring_t *q) {
  const size_t t = atomic_load_explicit(&q->tail, memory_order_relaxed);
  const size_t h = atomic_load_explicit(&q->head, memory_order_acquire);
  if (t == h) return NULL;
  return q->slots + (t & q->mask) * q->slot_size;
}
static inline void plant_ring_release(plant_ring_t *q) {
  const size_t t = atomic_load_explicit(&q->tail, memory_order_relaxed);
  atomic_store_explicit(&q->tail, t + 1, memory_order_release);
}

static inline bool plant_ring_push(plant_ring_t *q, const void *item) {
  void *s = plant_ring_claim(q);
  if (!s) return false;
  memcpy(s, item, q->slot_size);
  plant_ring_commit(q);
  return true;
}
static inline bool plant_ring_pop(plant_ring_t *q, void *item) {
  const void *s = plant_ring_peek(q);
  if (!s) return false;
  memcpy(item, s, q->slot_size);
  plant_ring_release(q);
  return true;
}

#endif /* SMARTBEAM_PLANT_RING_H */
