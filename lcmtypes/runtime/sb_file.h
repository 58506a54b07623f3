/*
 * sb_file.h - reads a small configuration file (gains.json, model.json) whole, refusing what is
 * not one: a FIFO (which would block the reader for ever), a device such as /dev/zero (endless
 * input), a socket or a directory, named by kind; and a file above a stated size.
 *
 * Symbolic links are followed: a link to a regular file is the normal way to point a service at
 * its current configuration (the target is checked, not the link). The file is opened with
 * O_NONBLOCK so that opening a FIFO returns at once, then checked with fstat on the open
 * descriptor (no race between the check and the read). Not real-time: allocates and reads.
 */
#ifndef SMARTBEAM_SB_FILE_H
#define SMARTBEAM_SB_FILE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/*
 * Reads the regular file at path into a new NUL-terminated buffer (*text, free() it; *len bytes
 * without the NUL). max_bytes: the largest size accepted; max_name names that limit in the
 * message (e.g. "MROF_GAINS_MAX_BYTES"). Returns 0, or -1 with a one-line message in err that
 * starts with the problem (the caller prefixes the file name), e.g.
 *   "unable to open: No such file or directory"
 *   "not a regular file (a FIFO): refusing to read it"
 *   "file of 70000000 bytes exceeds the maximum 67108864 (MROF_GAINS_MAX_BYTES)"
 * err is always NUL-terminated when errlen > 0.
 */
int sb_read_regular_file(const char *path, size_t max_bytes, const char *max_name, char **text, size_t *len,
                         char *err, size_t errlen);

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_SB_FILE_H */
