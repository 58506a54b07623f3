/*
 * mrof_err.h - the law's and its table's error messages (inside controller_law only).
 */
#ifndef SMARTBEAM_MROF_ERR_H
#define SMARTBEAM_MROF_ERR_H

#include <stddef.h>

/* Writes the message into err[errlen] (when given; a truncated one is still NUL-terminated) and
 * returns -1, for `return mrof_fail(err, errlen, ...)`. */
int mrof_fail(char *err, size_t errlen, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

#endif /* SMARTBEAM_MROF_ERR_H */
