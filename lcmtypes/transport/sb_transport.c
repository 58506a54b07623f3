#define _GNU_SOURCE
#include "sb_transport.h"

/* messages LCM may queue per subscription (its default is 30) */
#define SB_TP_LCM_QUEUE 1024

#include <errno.h>
#include <lcm/lcm.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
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
  sb_tp_shm_t *shm;       /* shm backend */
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

int sb_tp_check_channels(const sb_tp_channel_opt_t *ch, int n, char *err, size_t errlen) {
  for (int i = 0; i < n; ++i)
    if (!((ch[i].may_be_empty && !ch[i].val[0]) || sb_tp_valid_channel(ch[i].val))) {
      snprintf(err, errlen, "%s \"%.80s\": channel names are 1..63 characters of [A-Za-z0-9_.-/]%s", ch[i].opt,
               ch[i].val, ch[i].may_be_empty ? " (or \"\" for none)" : "");
      return 0;
    }
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (ch[i].val[0] && !strcmp(ch[i].val, ch[j].val)) {
        snprintf(err, errlen, "%s and %s are both \"%s\": each needs its own channel", ch[i].opt, ch[j].opt, ch[i].val);
        return 0;
      }
  return 1;
}

/* Parses a decimal integer in [lo, hi] from s[0..n). */
static int parse_uint(const char *s, size_t n, long lo, long hi, long *out) {
  if (n == 0 || n > 10) return 0;
  long v = 0;
  for (size_t i = 0; i < n; ++i) {
    if (s[i] < '0' || s[i] > '9') return 0;
    v = v * 10 + (s[i] - '0');
  }
  if (v < lo || v > hi) return 0;
  *out = v;
  return 1;
}

/* udpm://[A.B.C.D:PORT][?ttl=T&recv_buf_size=B]: an IPv4 multicast group, a port, LCM's options. */
static int valid_udpm(const char *url, const char *net, char *err, size_t errlen) {
  const char *q = strchr(net, '?');
  const size_t nl = q ? (size_t)(q - net) : strlen(net);
  if (nl > 0) {
    const char *colon = memchr(net, ':', nl);
    if (!colon) {
      snprintf(err, errlen, "%s: expected udpm://GROUP:PORT (e.g. udpm://239.255.76.67:7667?ttl=0)", url);
      return 0;
    }
    long oct[4], port;
    const char *a = net;
    for (int i = 0; i < 4; ++i) {
      const char *e = a;
      while (e < colon && *e != '.') ++e;
      if ((i < 3 && (e == colon)) || (i == 3 && e != colon) || !parse_uint(a, (size_t)(e - a), 0, 255, &oct[i])) {
        snprintf(err, errlen, "%s: the group is not a dotted IPv4 address", url);
        return 0;
      }
      a = e + 1;
    }
    if (oct[0] < 224 || oct[0] > 239) {
      snprintf(err, errlen, "%s: %ld.%ld.%ld.%ld is not a multicast group (224.0.0.0 to 239.255.255.255)", url, oct[0],
               oct[1], oct[2], oct[3]);
      return 0;
    }
    if (!parse_uint(colon + 1, (size_t)(net + nl - colon - 1), 1, 65535, &port)) {
      snprintf(err, errlen, "%s: the port must be 1 to 65535", url);
      return 0;
    }
  }
  for (const char *o = q ? q + 1 : NULL; o && *o;) {
    const char *amp = strchr(o, '&');
    const size_t ol = amp ? (size_t)(amp - o) : strlen(o);
    const char *eq = memchr(o, '=', ol);
    long v;
    if (eq && (size_t)(eq - o) == 3 && !strncmp(o, "ttl", 3)) {
      if (!parse_uint(eq + 1, ol - 4, 0, 255, &v)) {
        snprintf(err, errlen, "%s: ttl must be 0 to 255", url);
        return 0;
      }
    } else if (eq && (size_t)(eq - o) == 13 && !strncmp(o, "recv_buf_size", 13)) {
      if (!parse_uint(eq + 1, ol - 14, 1, 1L << 30, &v)) {
        snprintf(err, errlen, "%s: recv_buf_size must be 1 to 2^30 bytes", url);
        return 0;
      }
    } else {
      snprintf(err, errlen, "%s: unknown udpm option \"%.*s\" (expected ttl=T or recv_buf_size=B)", url, (int)ol, o);
      return 0;
    }
    o = amp ? amp + 1 : NULL;
  }
  return 1;
}

int sb_tp_udpm_ttl(const char *url) {
  if (strncmp(url, "udpm://", 7)) return -1;
  const char *q = strchr(url, '?');
  for (const char *o = q ? q + 1 : NULL; o && *o;) {
    if (!strncmp(o, "ttl=", 4)) return atoi(o + 4);
    o = strchr(o, '&');
    if (o) ++o;
  }
  return 0; /* LCM's default */
}

int sb_tp_valid_url(const char *url, char *err, size_t errlen) {
  if (strlen(url) > 255) {
    snprintf(err, errlen, "URL longer than 255 characters");
    return 0;
  }
  for (const char *c = url; *c; ++c)
    if (*c <= ' ' || *c == 0x7f) {
      snprintf(err, errlen, "URL contains a space or control character");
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
  if (!strncmp(url, "udpm://", 7)) return valid_udpm(url, url + 7, err, errlen);
  if (!strncmp(url, "tcpq://", 7)) {
    const char *h = url + 7, *colon = strrchr(h, ':');
    long port;
    if (!colon || colon == h || strchr(h, '?') || !parse_uint(colon + 1, strlen(colon + 1), 1, 65535, &port)) {
      snprintf(err, errlen, "%s: expected tcpq://HOST:PORT", url);
      return 0;
    }
    return 1;
  }
  if (!strncmp(url, "memq://", 7)) {
    if (url[7]) {
      snprintf(err, errlen, "%s: memq:// takes no address or options", url);
      return 0;
    }
    return 1;
  }
  if (!strncmp(url, "file://", 7)) {
    if (!url[7] || url[7] == '?') {
      snprintf(err, errlen, "%s: expected file://PATH[?mode=r|w|a]", url);
      return 0;
    }
    return 1;
  }
  snprintf(err, errlen, "%s: expected udpm://, tcpq://, memq://, file:// (LCM) or shm://NAME", url);
  return 0;
}

/* Why lcm_create failed. LCM says nothing useful (with no descriptor left it printed a garbage
 * address, and the only guess left was a bad URL or a missing multicast route): a process out of
 * file descriptors is told apart by LCM's errno or by trying to open a few more. `url` is the
 * user's, as given. */
#define FD_PROBE 8 /* about what one LCM instance opens (sockets, its notification pipe) */
static void lcm_create_failed(const char *url, int lcm_errno, char *err, size_t errlen) {
  int e = lcm_errno == EMFILE || lcm_errno == ENFILE ? lcm_errno : 0;
  int probe[FD_PROBE], n = 0;
  for (; !e && n < FD_PROBE; ++n)
    if ((probe[n] = eventfd(0, EFD_CLOEXEC)) < 0) {
      if (errno == EMFILE || errno == ENFILE) e = errno;
      break;
    }
  for (int i = 0; i < n; ++i)
    if (probe[i] >= 0) close(probe[i]);
  if (!e) {
    snprintf(err, errlen, "%s: lcm_create failed (a bad URL, or no multicast route: see README)", url);
    return;
  }
  if (e == ENFILE) {
    snprintf(err, errlen, "%s: lcm_create failed: the system is out of file descriptors (%s): the system-wide limit "
                          "fs.file-max is reached, not a problem of the URL", url, strerror(e));
    return;
  }
  struct rlimit rl = {0};
  (void)getrlimit(RLIMIT_NOFILE, &rl);
  long open_fds = 0; /* counted without opening anything (/proc would need a descriptor) */
  const long upto = rl.rlim_cur == RLIM_INFINITY || rl.rlim_cur > 65536 ? 65536 : (long)rl.rlim_cur;
  for (long fd = 0; fd < upto; ++fd)
    if (fcntl((int)fd, F_GETFD) != -1) open_fds++;
  snprintf(err, errlen, "%s: lcm_create failed: out of file descriptors (%s: %ld open, RLIMIT_NOFILE soft limit "
                        "%lld): raise the limit (ulimit -n, systemd LimitNOFILE=), not a problem of the URL", url,
           strerror(e), open_fds, rl.rlim_cur == RLIM_INFINITY ? -1LL : (long long)rl.rlim_cur);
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
    t->shm = sb_tp_shm_open(url + 6, err, errlen);
    if (!t->shm) {
      free(t);
      return NULL;
    }
    return t;
  }
  errno = 0;
  t->lcm = lcm_create(url);
  if (!t->lcm) {
    lcm_create_failed(url, errno, err, errlen);
    free(t);
    return NULL;
  }
  t->wake_fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (t->wake_fd < 0) {
    const int e = errno;
    struct rlimit rl = {0};
    (void)getrlimit(RLIMIT_NOFILE, &rl);
    if (e == EMFILE)
      snprintf(err, errlen, "%s: eventfd: out of file descriptors (%s, RLIMIT_NOFILE soft limit %lld): raise the "
                            "limit (ulimit -n, systemd LimitNOFILE=)", url, strerror(e),
               rl.rlim_cur == RLIM_INFINITY ? -1LL : (long long)rl.rlim_cur);
    else
      snprintf(err, errlen, "%s: eventfd: %s", url, strerror(e));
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
  sb_tp_shm_close(t->shm);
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
    return sb_tp_shm_subscribe(t->shm, channel, handler, user, err, sizeof err);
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
  lcm_subscription_t *sub = lcm_subscribe(t->lcm, re, lcm_stub, s);
  if (!sub) return -1;
  /* LCM queues at most 30 received messages per subscription and drops the rest, uncounted, when
     the thread that handles them is descheduled for a few periods (a loaded host): a deeper queue,
     so that the receiver's own rules (a backlog handled newest first, overruns counted) decide */
  (void)lcm_subscription_set_queue_capacity(sub, SB_TP_LCM_QUEUE);
  t->nsubs++;
  return 0;
}

int sb_tp_publish(sb_tp_t *t, const char *channel, const void *data, size_t len) {
  if (t->shm) return sb_tp_shm_publish(t->shm, channel, data, len);
  return lcm_publish(t->lcm, channel, data, (unsigned)len) == 0 ? 0 : -1;
}

int sb_tp_handle(sb_tp_t *t, int timeout_ms) { return sb_tp_handle_ns(t, (int64_t)timeout_ms * 1000000); }

int sb_tp_handle_ns(sb_tp_t *t, int64_t timeout_ns) {
  if (timeout_ns < 0) timeout_ns = 0;
  if (t->shm) return sb_tp_shm_handle_ns(t->shm, timeout_ns);
  const int lfd = lcm_get_fileno(t->lcm);
  int handled = 0;
  for (int round = 0; round < 64; ++round) {
    fd_set rd;
    FD_ZERO(&rd);
    FD_SET(lfd, &rd);
    FD_SET(t->wake_fd, &rd);
    const int64_t us = round == 0 ? (timeout_ns + 999) / 1000 : 0;  /* then drain what is already there */
    struct timeval tv = {.tv_sec = (time_t)(us / 1000000), .tv_usec = (suseconds_t)(us % 1000000)};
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
  if (!t) return; /* a detached user (no transport): nothing to wake */
  if (t->shm) {
    sb_tp_shm_wake(t->shm);
    return;
  }
  const uint64_t one = 1;
  if (write(t->wake_fd, &one, sizeof one) < 0) { /* counter saturated: a wake-up is pending anyway */ }
}

void sb_tp_set_spin_ns(sb_tp_t *t, int64_t spin_ns) {
  if (t->shm) sb_tp_shm_set_spin_ns(t->shm, spin_ns);
}

const char *sb_tp_kind(const sb_tp_t *t) { return t->shm ? "shm" : "lcm"; }

void sb_tp_get_stats(const sb_tp_t *t, sb_tp_stats_t *s) {
  memset(s, 0, sizeof *s);
  if (t->shm) sb_tp_shm_stats(t->shm, s);
}

int64_t sb_tp_channel_lost(const sb_tp_t *t, const char *channel) {
  return t->shm ? sb_tp_shm_channel_lost(t->shm, channel) : 0;
}

int sb_tp_check(sb_tp_t *t, char *err, size_t errlen) { return t->shm ? sb_tp_shm_check(t->shm, err, errlen) : 0; }

int sb_tp_check_set(sb_tp_t *const *tps, int n, const char *prog, _Atomic int *lost, char *why, size_t whylen) {
  for (int i = 0; i < n && atomic_load(lost) == 0; ++i) {
    char msg[320];
    const int rc = tps[i] ? sb_tp_check(tps[i], msg, sizeof msg) : 0;
    if (rc > 0) fprintf(stderr, "%s: warning: %s\n", prog, msg);
    int expect = 0;
    if (rc < 0 && atomic_compare_exchange_strong(lost, &expect, 1)) {
      snprintf(why, whylen, "%s", msg);
      atomic_store(lost, 2);
      return 1;
    }
  }
  return 0;
}

int sb_tp_can_publish(sb_tp_t *t, const char *channel, char *why, size_t n) {
  return t->shm ? sb_tp_shm_can_publish(t->shm, channel, why, n) : 1;
}
