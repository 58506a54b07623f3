#include "fuzz_common.h"

#include <stdio.h>
#include <stdlib.h>

int fuzz_verdict = -1;

void fuzz_fail(const char *file, int line, const char *what) {
  fprintf(stderr, "%s:%d: invariant violated: %s\n", file, line, what);
  abort();
}

/* Sanitizer defaults of every harness binary (ASan builds only read them). The generated LCM
 * decoders allocate count * size before checking the buffer holds that much, so a negative
 * count asks malloc for ~2^64 bytes: glibc returns NULL (and the decoder then fails cleanly);
 * ASan must do the same instead of aborting. */
const char *__asan_default_options(void);
const char *__asan_default_options(void) { return "allocator_may_return_null=1"; }
