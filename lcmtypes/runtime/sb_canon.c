#include "sb_canon.h"

#include <openssl/evp.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void sb_canon_add(sb_canon_t *b, const char *fmt, ...) {
  char piece[256];
  va_list ap;
  va_start(ap, fmt);
  const int l = vsnprintf(piece, sizeof piece, fmt, ap);
  va_end(ap);
  if (b->oom || l < 0 || (size_t)l >= sizeof piece) {
    b->oom = true;
    return;
  }
  if (b->len + (size_t)l + 1 > b->cap) {
    size_t cap = b->cap ? b->cap : 65536;
    while (b->len + (size_t)l + 1 > cap) cap *= 2;
    char *ns = realloc(b->s, cap);
    if (!ns) {
      b->oom = true;
      return;
    }
    b->s = ns;
    b->cap = cap;
  }
  memcpy(b->s + b->len, piece, (size_t)l + 1);
  b->len += (size_t)l;
}

void sb_canon_matrix(sb_canon_t *b, const char *name, const double *a, int rows, int cols, size_t row_stride,
                     size_t col_stride) {
  sb_canon_add(b, "%s:%dx%d:", name, rows, cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) sb_canon_add(b, "%.17g,", a[(size_t)i * row_stride + (size_t)j * col_stride]);
  sb_canon_add(b, ";");
}

int sb_sha256_hex(const void *data, size_t len, char hex[65]) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(data, len, md, &n, EVP_sha256(), NULL) != 1 || n != 32) return -1;
  for (unsigned i = 0; i < n; ++i) (void)snprintf(hex + 2 * i, 3, "%02x", md[i]);
  return 0;
}

int sb_canon_sha256(sb_canon_t *b, char hex[65]) {
  const int rc = b->oom ? -1 : sb_sha256_hex(b->s ? b->s : "", b->len, hex);
  free(b->s);
  *b = (sb_canon_t){0};
  return rc;
}
