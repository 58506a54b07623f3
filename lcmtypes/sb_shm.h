/* sb_shm.h - internal: the shared-memory backend of sb_transport (see sb_shm.c). */
#ifndef SMARTBEAM_SB_SHM_H
#define SMARTBEAM_SB_SHM_H

#include "sb_transport.h"

typedef struct sb_shm sb_shm_t;
sb_shm_t *sb_shm_open(const char *name, char *err, size_t errlen);
void sb_shm_close(sb_shm_t *s);
int sb_shm_subscribe(sb_shm_t *s, const char *channel, sb_tp_handler_t h, void *user, char *err, size_t errlen);
int sb_shm_publish(sb_shm_t *s, const char *channel, const void *data, size_t len);
int sb_shm_handle(sb_shm_t *s, int timeout_ms);
void sb_shm_wake(sb_shm_t *s);
void sb_shm_stats(const sb_shm_t *s, sb_tp_stats_t *st);

/* Layout constants (checked on attach). */
#define SB_SHM_MAGIC 0x534253484d303031ull /* "SBSHM001" */
#define SB_SHM_VERSION 1
#define SB_SHM_CHANNELS 16
#define SB_SHM_SLOTS 64
#define SB_SHM_SLOT_BYTES 8192

#endif
