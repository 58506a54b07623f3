#include "sb_cli.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>

int sb_parse_double(const char *s, double *out) {
  char *end;
  errno = 0;
  const double v = strtod(s, &end);
  if (errno == ERANGE && isinf(v)) return -1; /* an overflow, not the literal "inf" */
  if (end == s || *end || isnan(v)) return -1;
  *out = v;
  return 0;
}

int sb_parse_long(const char *s, long *out) {
  char *end;
  errno = 0;
  const long v = strtol(s, &end, 10);
  if (errno || end == s || *end) return -1;
  *out = v;
  return 0;
}
