#define _GNU_SOURCE
#include "sb_file.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const char *kind_of(mode_t m) {
  if (S_ISDIR(m)) return "a directory";
  if (S_ISFIFO(m)) return "a FIFO";
  if (S_ISCHR(m)) return "a character device";
  if (S_ISBLK(m)) return "a block device";
  if (S_ISSOCK(m)) return "a socket";
  return "not a regular file";
}

int sb_read_regular_file(const char *path, size_t max_bytes, const char *max_name, char **text, size_t *len,
                         char *err, size_t errlen) {
  if (err && errlen) err[0] = '\0';
  *text = NULL;
  *len = 0;
  /* O_NONBLOCK: opening a FIFO with no writer would otherwise block here; O_NOCTTY: a terminal
     device must not become the controlling terminal */
  const int fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) {
    snprintf(err, errlen, "unable to open: %s", strerror(errno));
    return -1;
  }
  struct stat st;
  if (fstat(fd, &st) != 0) {
    snprintf(err, errlen, "fstat: %s", strerror(errno));
    close(fd);
    return -1;
  }
  if (!S_ISREG(st.st_mode)) {
    snprintf(err, errlen, "not a regular file (%s): refusing to read it", kind_of(st.st_mode));
    close(fd);
    return -1;
  }
  if (st.st_size < 0 || (unsigned long long)st.st_size > max_bytes) {
    snprintf(err, errlen, "file of %lld bytes exceeds the maximum %zu (%s)", (long long)st.st_size, max_bytes,
             max_name);
    close(fd);
    return -1;
  }
  /* One byte more than the size: a file that grows while it is read is still capped below. */
  size_t cap = (size_t)st.st_size + 1, n = 0;
  char *buf = malloc(cap + 1);
  if (!buf) {
    snprintf(err, errlen, "out of memory (%zu bytes)", cap + 1);
    close(fd);
    return -1;
  }
  for (;;) {
    if (n == cap) {
      if (cap > max_bytes) {
        snprintf(err, errlen, "file grew beyond the maximum %zu bytes (%s) while being read", max_bytes, max_name);
        goto fail;
      }
      const size_t ncap = cap * 2 > max_bytes + 1 ? max_bytes + 1 : cap * 2;
      char *nb = realloc(buf, ncap + 1);
      if (!nb) {
        snprintf(err, errlen, "out of memory (%zu bytes)", ncap + 1);
        goto fail;
      }
      buf = nb;
      cap = ncap;
    }
    const ssize_t r = read(fd, buf + n, cap - n);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) {
      snprintf(err, errlen, "read: %s", strerror(errno));
      goto fail;
    }
    if (r == 0) break;
    n += (size_t)r;
  }
  close(fd);
  buf[n] = '\0';
  *text = buf;
  *len = n;
  return 0;
fail:
  free(buf);
  close(fd);
  return -1;
}
