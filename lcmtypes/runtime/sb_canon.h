/*
 * sb_canon - the canonical text of a table and its SHA-256: what beamgen hashes into model.json
 * and gains.json (model_sha256, gains_sha256) and the loaders recompute to check a file.
 *
 * Numbers are printed "%.17g" (round-trip exact), a matrix as "NAME:RxC:v,v,...;" row by row.
 * Building allocates (a growing buffer): once per load, never inside a loop. An allocation failure
 * is remembered and makes sb_canon_sha256 fail.
 */
#ifndef SMARTBEAM_SB_CANON_H
#define SMARTBEAM_SB_CANON_H

#include <stdbool.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct sb_canon {
  char *s;
  size_t len, cap;
  bool oom;
} sb_canon_t;

/* Appends the formatted text (at most 255 bytes per call). */
void sb_canon_add(sb_canon_t *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
/* Appends "NAME:RxC:" and the rows x cols entries row by row, entry (i, j) at
 * a[i * row_stride + j * col_stride] (row-major: (cols, 1); column-major, as Eigen: (1, rows)),
 * each "%.17g,", then ";". */
void sb_canon_matrix(sb_canon_t *b, const char *name, const double *a, int rows, int cols, size_t row_stride,
                     size_t col_stride);
/* The SHA-256 of len bytes as 64 lowercase hex digits into hex[65]. 0, or -1. */
int sb_sha256_hex(const void *data, size_t len, char hex[65]);
/* The SHA-256 of the text as 64 lowercase hex digits into hex[65]; frees the text. 0, or -1. */
int sb_canon_sha256(sb_canon_t *b, char hex[65]);

#ifdef __cplusplus
}
#endif

#endif
