#define _GNU_SOURCE
#include "sb_transport.h"

#include <errno.h>
#include <lcm/lcm.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <sys/select.h>
#include <unistd.h>

#include "sb_shm.h"

typedef struct lcm_sub {
  sb_tp_handler_t handler;
  void *user;
} lcm_sub_t;

struct sb_tp {
  lcm_t *lcm;          /* LCM backend */
  int wake_fd;
  lcm_sub_t subs[16];
  int nsubs;
  int handled;         /* messages dispatched by the current sb_tp_handle */
  sb_shm_t *shm;       /* shm backend */
};

int sb_tp_valid_channel(const char *s) {
  const size_t n = strlen(s);
  if (n == 0 || n > 63) return 0;
  for (size_t i = 0; i < n; ++i)
    if (!((s[i] >= 'A' && s[i] <= 'Z') || (s[i] >= 'a' && s[i] <= 'z') || (s[i] >= '0' && s[i] <= '9') ||
          s[i] == '_' || s[i] == '-' || s[i] == '.' || s[i] == '/'))
      return 0;
  return 1;
}

int sb_tp_valid_url(const char *url, char *err, size_t errlen) {
  if (strlen(url) > 255) {
    snprintf(err, errlen, "URL longer than 255 characters");
    return 0;
  }
  if (!strncmp(url, "shm://", 6)) {
    const char *name = url + 6;
    const size_t n = strlen(name);
    if (n == 0 || n > 48) {
      snprintf(err, errlen, "%s: shm://NAME needs a NAME of 1 to 48 characters", url);
      return 0;
    }
    for (size_t i = 0; i < n; ++i)
      if (!((name[i] >= 'A' && name[i] <= 'Z') || (name[i] >= 'a' && name[i] <= 'z') ||
            (name[i] >= '0' && name[i] <= '9') || name[i] == '_' || name[i] == '-')) {
        snprintf(err, errlen, "%s: shm:// names use only [A-Za-z0-9_-]", url);
        return 0;
      }
    return 1;
  }
  static const char *schemes[] = {"udpm://", "tcpq://", "memq://", "file://"};
  for (size_t i = 0; i < sizeof schemes / sizeof *schemes; ++i)
    if (!strncmp(url, schemes[i], strlen(schemes[i]))) return 1;
  snprintf(err, errlen, "%s: expected udpm://, tcpq://, memq://, file:// (LCM) or shm://NAME", url);
  return 0;
}

sb_tp_t *sb_tp_create(const char *url, char *err, size_t errlen) {
  if (!sb_tp_valid_url(url, err, errlen)) return NULL;
  sb_tp_t *t = calloc(1, sizeof *t);
  if (!t) {
    snprintf(err, errlen, "out of memory");
    return NULL;
  }
  t->wake_fd = -1;
  if (!strncmp(url, "shm://", 6)) {
    t->shm = sb_shm_open(url + 6, err, errlen);
    if (!t->shm) {
      free(t);
      return NULL;
    }
    return t;
  }
  t->lcm = lcm_create(url);
  if (!t->lcm) {
    snprintf(err, errlen, "lcm_create(\"%s\") failed (bad URL, or no multicast route: see README)", url);
    free(t);
    return NULL;
  }
  t->wake_fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (t->wake_fd < 0) {
    snprintf(err, errlen, "eventfd: %s", strerror(errno));
    lcm_destroy(t->lcm);
    free(t);
    return NULL;
  }
  return t;
}

void sb_tp_destroy(sb_tp_t *t) {
  if (!t) return;
  if (t->lcm) lcm_destroy(t->lcm);
  if (t->wake_fd >= 0) close(t->wake_fd);
  sb_shm_close(t->shm);
  free(t);
}

static void lcm_stub(const lcm_recv_buf_t *rb, const char *channel, void *user) {
  lcm_sub_t *s = user;
  s->handler(channel, rb->data, rb->data_size, s->user);
}

int sb_tp_subscribe(sb_tp_t *t, const char *channel, sb_tp_handler_t handler, void *user) {
  if (!sb_tp_valid_channel(channel)) return -1;
  if (t->shm) {
    char err[256];
    return sb_shm_subscribe(t->shm, channel, handler, user, err, sizeof err);
  }
  if (t->nsubs == 16) return -1;
  /* LCM takes a regular expression: match the name exactly */
  char re[160];
  size_t k = 0;
  re[k++] = '^';
  for (const char *c = channel; *c && k + 3 < sizeof re; ++c) {
    if (*c == '.') re[k++] = '\\';
    re[k++] = *c;
  }
  re[k++] = '$';
  re[k] = 0;
  lcm_sub_t *s = &t->subs[t->nsubs];
  s->handler = handler;
  s->user = user;
  if (!lcm_subscribe(t->lcm, re, lcm_stub, s)) return -1;
  t->nsubs++;
  return 0;
}

int sb_tp_publish(sb_tp_t *t, const char *channel, const void *data, size_t len) {
  if (t->shm) return sb_shm_publish(t->shm, channel, data, len);
  return lcm_publish(t->lcm, channel, data, (unsigned)len) == 0 ? 0 : -1;
}

int sb_tp_handle(sb_tp_t *t, int timeout_ms) {
  if (t->shm) return sb_shm_handle(t->shm, timeout_ms);
  const int lfd = lcm_get_fileno(t->lcm);
  int handled = 0;
  for (int round = 0; round < 64; ++round) {
    fd_set rd;
    FD_ZERO(&rd);
    FD_SET(lfd, &rd);
    FD_SET(t->wake_fd, &rd);
    const int ms = round == 0 ? timeout_ms : 0;  /* then drain what is already there */
    struct timeval tv = {.tv_sec = ms / 1000, .tv_usec = (ms % 1000) * 1000};
    const int rc = select((lfd > t->wake_fd ? lfd : t->wake_fd) + 1, &rd, NULL, NULL, &tv);
    if (rc < 0) return errno == EINTR ? handled : -1;
    if (rc == 0) break;
    if (FD_ISSET(t->wake_fd, &rd)) {
      uint64_t v;
      if (read(t->wake_fd, &v, sizeof v) < 0 && errno != EAGAIN) return -1;
      if (!FD_ISSET(lfd, &rd)) break;
    }
    if (FD_ISSET(lfd, &rd)) {
      if (lcm_handle(t->lcm) != 0) return -1;
      handled++;
    }
  }
  return handled;
}

void sb_tp_wake(sb_tp_t *t) {
  if (t->shm) {
    sb_shm_wake(t->shm);
    return;
  }
  const uint64_t one = 1;
  if (write(t->wake_fd, &one, sizeof one) < 0) { /* counter saturated: a wake-up is pending anyway */ }
}

const char *sb_tp_kind(const sb_tp_t *t) { return t->shm ? "shm" : "lcm"; }

void sb_tp_get_stats(const sb_tp_t *t, sb_tp_stats_t *s) {
  memset(s, 0, sizeof *s);
  if (t->shm) sb_shm_stats(t->shm, s);
}
