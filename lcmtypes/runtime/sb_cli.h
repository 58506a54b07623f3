/*
 * sb_cli - the numbers of the programs' command lines, parsed whole: strtod/strtol of the full
 * argument (no trailing text), refusing an overflow and NaN; "inf" is a number (a limit may be
 * infinite; each option checks its own range after).
 */
#ifndef SMARTBEAM_SB_CLI_H
#define SMARTBEAM_SB_CLI_H

/* 0 with *out set, or -1 (empty, trailing text, out of range, NaN). */
int sb_parse_double(const char *s, double *out);
int sb_parse_long(const char *s, long *out);

#endif
