/*
 * spsc.h - bounded single-producer single-consumer ring of fixed-size slots (C11 atomics).
 *
 * Lock-free and wait-free: push and pop never block and never allocate. Exactly one thread may
 * push and exactly one other thread may pop. Capacity is a power of two fixed at compile time by
 * the user's slot array. Used to hand data between the real-time loop and the I/O thread.
 */
#ifndef SMARTBEAM_SPSC_H
#define SMARTBEAM_SPSC_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <string.h>

typedef struct spsc {
  _Atomic size_t head; /* next slot to write (producer) */
  _Atomic size_t tail; /* next slot to read (consumer) */
  size_t mask;         /* capacity - 1 */
  size_t slot_size;    /* bytes per slot */
  unsigned char *slots;
} spsc_t;

/* slots: caller-owned storage of capacity * slot_size bytes; capacity must be a power of two. */
static inline void spsc_init(spsc_t *q, void *slots, size_t capacity, size_t slot_size) {
  atomic_init(&q->head, 0);
  atomic_init(&q->tail, 0);
  q->mask = capacity - 1;
  q->slot_size = slot_size;
  q->slots = (unsigned char *)slots;
}

/* Copies *item in. Returns false (item dropped) when the ring is full. Producer only. */
static inline bool spsc_push(spsc_t *q, const void *item) {
  const size_t h = atomic_load_explicit(&q->head, memory_order_relaxed);
  const size_t t = atomic_load_explicit(&q->tail, memory_order_acquire);
  if (h - t > q->mask) return false;
  memcpy(q->slots + (h & q->mask) * q->slot_size, item, q->slot_size);
  atomic_store_explicit(&q->head, h + 1, memory_order_release);
  return true;
}

/* Copies the oldest item out. Returns false when empty. Consumer only. */
static inline bool spsc_pop(spsc_t *q, void *item) {
  const size_t t = atomic_load_explicit(&q->tail, memory_order_relaxed);
  const size_t h = atomic_load_explicit(&q->head, memory_order_acquire);
  if (t == h) return false;
  memcpy(item, q->slots + (t & q->mask) * q->slot_size, q->slot_size);
  atomic_store_explicit(&q->tail, t + 1, memory_order_release);
  return true;
}

#endif /* SMARTBEAM_SPSC_H */
