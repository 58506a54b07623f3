/*
 * delay_relay - a test fixture: the delaying link between two hosts' LCM udpm buses, for a kernel
 * without tc netem (tests/wire/test_two_hosts.sh, tools/run_one.sh --link-delay-us).
 *
 * It runs where it reaches both sides (a namespace of its own, between two veth pairs) and owns
 * one UDP socket per side, bound to that side's interface (SO_BINDTODEVICE) and to the bus's group
 * and port. Each LCM datagram heard on one side (LCM's own framing, LC02 or LC03: every channel, a
 * long message's fragments one by one) is sent on the other after a delay drawn uniformly in
 * [d - j, d + j] from its kernel arrival time, never before the one heard before it on that side
 * (the order of each direction is kept: due = max(arrival + draw, the previous due)). The datagram
 * is forwarded as it came, not decoded: the relay is no LCM client. No loops: its sockets do not
 * loop multicast back (IP_MULTICAST_LOOP 0), take no other interface's traffic, and a datagram
 * whose source is one of this namespace's own addresses is never forwarded (counted "own").
 *
 * No allocation per datagram: each direction is a ring of fixed slots, allocated at start; a
 * datagram arriving on a full ring is dropped (counted). At exit (SIGINT, SIGTERM, SIGHUP or
 * --duration) the datagrams still queued are sent at their times, then the measured figures are
 * printed on stdout, one line per direction: the added latency (the return of its sendto minus its
 * kernel arrival), the delay drawn, how far behind its due time each was sent, and the time in
 * sendto (a veth delivers into the peer's stack within the call); 1 us bins.
 */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <getopt.h>
#include <ifaddrs.h>
#include <inttypes.h>
#include <math.h>
#include <net/if.h>
#include <netinet/in.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#define SLOT_BYTES 65536   /* any UDP datagram */
#define HIST_US 100000     /* histograms: 1 us bins to 100 ms (the last bin: beyond) */
#define MAX_OWN 64         /* this namespace's own IPv4 addresses */
#define LEAD_NS 250000     /* the wait: a sleep to 250 us before a due time, steps of 50 us, the */
#define STEP_NS 50000      /* last 15 us on the clock (a thread that sleeps for milliseconds */
#define SPIN_NS 15000      /* wakes tens of microseconds late on a virtual machine) */

static const char usage[] =
    "usage: delay_relay --a IFACE --b IFACE [options]\n"
    "A delaying link between two LCM udpm buses (a test fixture, for kernels without tc netem): each\n"
    "LCM datagram heard on IFACE A's side is sent on IFACE B's side after a delay drawn uniformly in\n"
    "[D - J, D + J], and the other way round, the order of each direction kept, every channel; the\n"
    "datagrams are forwarded as they came. Run it where it reaches both interfaces (e.g. in a network\n"
    "namespace between two veth pairs); needs CAP_NET_RAW (SO_BINDTODEVICE). At exit it prints on\n"
    "stdout its measured added latency per direction (median, p99, p99.9, min, max).\n"
    "  --a IFACE            side A's interface\n"
    "  --b IFACE            side B's interface\n"
    "  --url URL            the bus on both sides, udpm://GROUP:PORT[?ttl=T] (default\n"
    "                       udpm://239.255.76.67:7667?ttl=1); ttl is that of the datagrams sent (>= 1)\n"
    "  --delay-us D         the mean delay each way, microseconds (default 500)\n"
    "  --jitter-us J        the half-width of the uniform draw, 0 <= J <= D (default 0)\n"
    "  --seed N             the draws' seed: the same seed, the same sequence of delays per direction\n"
    "                       (default 1)\n"
    "  --slots N            datagrams queued per direction at most (default 256; 64 KiB each)\n"
    "  --duration S         stop by itself after S seconds (default: on SIGINT, SIGTERM or SIGHUP)\n"
    "  --rt-priority P      SCHED_FIFO priority P (1..99) and locked memory\n"
    "  -q, --quiet          no start-up line on stderr\n"
    "  -h, --help           this text\n"
    "Exit status: 0 done, 1 set-up failed (the reason on stderr), 2 bad command line.\n";

typedef struct {
  int64_t arrival, due, drawn; /* CLOCK_MONOTONIC ns; drawn: the delay drawn */
  uint32_t len;
  uint8_t data[SLOT_BYTES];
} slot_t;

typedef struct {
  uint32_t h[HIST_US + 1];
  int64_t n, min, max;
  double sum;
} hist_t;

typedef struct {
  char name[48];
  int in_fd, out_fd;
  struct sockaddr_in dst;
  slot_t *slot;
  uint64_t head, tail, nslots; /* head: the next to send; tail: the next free */
  int64_t last_due;
  uint64_t rng;
  int64_t received, forwarded, full, not_lcm, own, send_err, truncated;
  hist_t added, drawn, behind, call;
} dir_t;

static volatile sig_atomic_t stop_sig;
static void on_signal(int s) { stop_sig = s; }

static int64_t now_ns(clockid_t c) {
  struct timespec ts;
  clock_gettime(c, &ts);
  return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

/* splitmix64: a seed per direction, one draw per datagram */
static uint64_t next_rng(uint64_t *s) {
  uint64_t z = (*s += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

static void hist_add(hist_t *h, int64_t ns) {
  int64_t us = ns / 1000;
  h->h[us < 0 ? 0 : us > HIST_US ? HIST_US : us]++;
  if (h->n == 0 || ns < h->min) h->min = ns;
  if (h->n == 0 || ns > h->max) h->max = ns;
  h->n++;
  h->sum += (double)ns;
}

/* the q quantile [us] (bin centre), NAN without data */
static double hist_q(const hist_t *h, double q) {
  if (h->n == 0) return NAN;
  int64_t want = (int64_t)ceil(q * (double)h->n), acc = 0;
  if (want < 1) want = 1;
  for (int b = 0; b <= HIST_US; ++b)
    if ((acc += h->h[b]) >= want) return b + 0.5;
  return HIST_US;
}

static void hist_print(const char *what, const hist_t *h) {
  printf("; %s [us]: p50 %.1f p99 %.1f p99.9 %.1f min %.1f max %.1f mean %.1f", what, hist_q(h, 0.5), hist_q(h, 0.99),
         hist_q(h, 0.999), h->n ? h->min / 1e3 : NAN, h->n ? h->max / 1e3 : NAN, h->n ? h->sum / h->n / 1e3 : NAN);
}

static struct in_addr own[MAX_OWN];
static int n_own;

static bool is_own(struct in_addr a) {
  for (int i = 0; i < n_own; ++i)
    if (own[i].s_addr == a.s_addr) return true;
  return false;
}

static int parse_url(const char *url, struct sockaddr_in *g, int *ttl) {
  char host[64];
  unsigned port = 7667;
  const char *p = url;
  if (strncmp(p, "udpm://", 7)) return -1;
  p += 7;
  size_t n = strcspn(p, ":?");
  if (n == 0 || n >= sizeof host) return -1;
  memcpy(host, p, n);
  host[n] = 0;
  p += n;
  if (*p == ':') {
    char *end;
    unsigned long v = strtoul(p + 1, &end, 10);
    if (end == p + 1 || v < 1 || v > 65535) return -1;
    port = (unsigned)v;
    p = end;
  }
  *ttl = 1;
  if (*p == '?') {
    for (const char *o = p + 1; *o;) {
      size_t ol = strcspn(o, "&");
      if (!strncmp(o, "ttl=", 4)) *ttl = atoi(o + 4);
      o += ol + (o[ol] == '&');
    }
  } else if (*p) {
    return -1;
  }
  memset(g, 0, sizeof *g);
  g->sin_family = AF_INET;
  g->sin_port = htons((uint16_t)port);
  if (inet_pton(AF_INET, host, &g->sin_addr) != 1 || !IN_MULTICAST(ntohl(g->sin_addr.s_addr))) return -1;
  return 0;
}

/* One side's socket: bound to its interface and to the group's port, a member of the group there,
 * sending there with `ttl`, no loop-back, kernel receive times. -1 with the reason in err. */
static int open_side(const char *ifname, const struct sockaddr_in *g, int ttl, char *err, size_t errlen) {
  const unsigned idx = if_nametoindex(ifname);
  if (idx == 0) {
    snprintf(err, errlen, "interface %s: %s", ifname, strerror(errno));
    return -1;
  }
  int fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    snprintf(err, errlen, "socket: %s", strerror(errno));
    return -1;
  }
  const int one = 1, zero = 0, buf = 4 << 20;
  struct ip_mreqn mr = {.imr_multiaddr = g->sin_addr, .imr_ifindex = (int)idx};
  struct sockaddr_in bind_to = *g; /* the group's address: this socket takes that group only */
  const unsigned char t = (unsigned char)ttl, lp = 0;
  const char *what = NULL;
  if (setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one)) what = "SO_REUSEADDR";
  else if (setsockopt(fd, SOL_SOCKET, SO_BINDTODEVICE, ifname, (socklen_t)strlen(ifname))) what = "SO_BINDTODEVICE";
  else if (setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one)) what = "SO_TIMESTAMPNS";
  else if (setsockopt(fd, IPPROTO_IP, IP_MULTICAST_ALL, &zero, sizeof zero)) what = "IP_MULTICAST_ALL";
  else if (bind(fd, (const struct sockaddr *)&bind_to, sizeof bind_to)) what = "bind";
  else if (setsockopt(fd, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mr, sizeof mr)) what = "IP_ADD_MEMBERSHIP";
  else if (setsockopt(fd, IPPROTO_IP, IP_MULTICAST_IF, &mr, sizeof mr)) what = "IP_MULTICAST_IF";
  else if (setsockopt(fd, IPPROTO_IP, IP_MULTICAST_TTL, &t, sizeof t)) what = "IP_MULTICAST_TTL";
  else if (setsockopt(fd, IPPROTO_IP, IP_MULTICAST_LOOP, &lp, sizeof lp)) what = "IP_MULTICAST_LOOP";
  if (what) {
    snprintf(err, errlen, "%s on %s: %s", what, ifname, strerror(errno));
    close(fd);
    return -1;
  }
  if (setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &buf, sizeof buf)) /* root; else what rmem_max allows */
    (void)setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &buf, sizeof buf);
  return fd;
}

static bool is_lcm(const uint8_t *p, uint32_t len) {
  return len >= 8 && p[0] == 'L' && p[1] == 'C' && p[2] == '0' && (p[3] == '2' || p[3] == '3');
}

static uint8_t scratch[SLOT_BYTES]; /* what a full ring cannot take */

/* Takes every datagram waiting on d's input into its ring. */
static void drain(dir_t *d, int64_t delay_ns, int64_t jitter_ns) {
  for (;;) {
    const bool full = d->tail - d->head >= d->nslots;
    slot_t *s = &d->slot[d->tail % d->nslots];
    struct sockaddr_in src;
    union {
      char buf[CMSG_SPACE(sizeof(struct timespec))];
      struct cmsghdr align;
    } ctl;
    struct iovec iov = {.iov_base = full ? scratch : s->data, .iov_len = SLOT_BYTES};
    struct msghdr m = {.msg_name = &src, .msg_namelen = sizeof src, .msg_iov = &iov, .msg_iovlen = 1,
                       .msg_control = ctl.buf, .msg_controllen = sizeof ctl.buf};
    const ssize_t r = recvmsg(d->in_fd, &m, MSG_DONTWAIT);
    if (r < 0) return; /* EAGAIN (or an error: the poll says when there is more) */
    const int64_t mono = now_ns(CLOCK_MONOTONIC), real = now_ns(CLOCK_REALTIME);
    d->received++;
    if (m.msg_flags & MSG_TRUNC) {
      d->truncated++;
      continue;
    }
    if (is_own(src.sin_addr)) {
      d->own++;
      continue;
    }
    if (!is_lcm(iov.iov_base, (uint32_t)r)) {
      d->not_lcm++;
      continue;
    }
    if (full) {
      d->full++;
      continue;
    }
    int64_t arrival = mono; /* the kernel's receive time, on this clock */
    for (struct cmsghdr *c = CMSG_FIRSTHDR(&m); c; c = CMSG_NXTHDR(&m, c))
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
        struct timespec ts;
        memcpy(&ts, CMSG_DATA(c), sizeof ts);
        const int64_t k = mono - (real - ((int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec));
        if (k <= mono && mono - k < 1000000000) arrival = k;
      }
    const uint64_t span = (uint64_t)(2 * jitter_ns + 1);
    s->drawn = delay_ns - jitter_ns + (int64_t)(jitter_ns ? next_rng(&d->rng) % span : 0);
    s->arrival = arrival;
    s->due = arrival + s->drawn;
    if (s->due < d->last_due) s->due = d->last_due; /* never before the one heard before it */
    d->last_due = s->due;
    s->len = (uint32_t)r;
    d->tail++;
  }
}

/* Sends every datagram of d due by now. */
static void send_due(dir_t *d) {
  while (d->head != d->tail) {
    slot_t *s = &d->slot[d->head % d->nslots];
    const int64_t t = now_ns(CLOCK_MONOTONIC);
    if (s->due > t) return;
    const ssize_t w = sendto(d->out_fd, s->data, s->len, 0, (const struct sockaddr *)&d->dst, sizeof d->dst);
    const int64_t sent = now_ns(CLOCK_MONOTONIC);
    if (w == (ssize_t)s->len) {
      d->forwarded++;
      hist_add(&d->added, sent - s->arrival);
      hist_add(&d->drawn, s->drawn);
      hist_add(&d->behind, t - s->due);
      hist_add(&d->call, sent - t);
    } else {
      d->send_err++;
    }
    d->head++;
  }
}

static void report(const dir_t *d) {
  printf("delay_relay: %s: %" PRId64 " datagrams forwarded, %" PRId64 " received, dropped %" PRId64 " (ring full), %"
         PRId64 " not LCM, %" PRId64 " own, %" PRId64 " truncated, %" PRId64 " send errors",
         d->name, d->forwarded, d->received, d->full, d->not_lcm, d->own, d->truncated, d->send_err);
  hist_print("added latency (kernel arrival to sent)", &d->added);
  hist_print("drawn", &d->drawn);
  hist_print("sent behind its due time", &d->behind);
  hist_print("in sendto", &d->call);
  putchar('\n');
}

static int num(const char *opt, const char *s, double lo, double hi, double *v) {
  char *end;
  errno = 0;
  *v = strtod(s, &end);
  if (errno || end == s || *end || !(*v >= lo && *v <= hi)) {
    fprintf(stderr, "delay_relay: %s %s: expected a number in [%g, %g]\n", opt, s, lo, hi);
    return -1;
  }
  return 0;
}

int main(int argc, char **argv) {
  const char *ifa = NULL, *ifb = NULL, *url = "udpm://239.255.76.67:7667?ttl=1";
  double delay_us = 500, jitter_us = 0, seed = 1, slots = 256, duration = 0, prio = 0;
  bool quiet = false;
  static const struct option lo[] = {{"a", required_argument, 0, 'A'},        {"b", required_argument, 0, 'B'},
                                     {"url", required_argument, 0, 'u'},      {"delay-us", required_argument, 0, 'd'},
                                     {"jitter-us", required_argument, 0, 'j'}, {"seed", required_argument, 0, 's'},
                                     {"slots", required_argument, 0, 'n'},    {"duration", required_argument, 0, 't'},
                                     {"rt-priority", required_argument, 0, 'p'}, {"quiet", no_argument, 0, 'q'},
                                     {"help", no_argument, 0, 'h'},           {0, 0, 0, 0}};
  for (int c; (c = getopt_long(argc, argv, "qh", lo, NULL)) != -1;) {
    int bad = 0;
    switch (c) {
      case 'A': ifa = optarg; break;
      case 'B': ifb = optarg; break;
      case 'u': url = optarg; break;
      case 'd': bad = num("--delay-us", optarg, 0, 1e7, &delay_us); break;
      case 'j': bad = num("--jitter-us", optarg, 0, 1e7, &jitter_us); break;
      case 's': bad = num("--seed", optarg, 0, 9007199254740992.0, &seed); break;
      case 'n': bad = num("--slots", optarg, 1, 65536, &slots); break;
      case 't': bad = num("--duration", optarg, 0, 1e9, &duration); break;
      case 'p': bad = num("--rt-priority", optarg, 1, 99, &prio); break;
      case 'q': quiet = true; break;
      case 'h': fputs(usage, stdout); return 0;
      default: bad = 1;
    }
    if (bad) {
      fprintf(stderr, "delay_relay: see --help\n");
      return 2;
    }
  }
  if (optind < argc || !ifa || !ifb || jitter_us > delay_us || !strcmp(ifa, ifb)) {
    fprintf(stderr, "delay_relay: %s (see --help)\n",
            optind < argc            ? "stray argument"
            : !ifa || !ifb           ? "--a IFACE and --b IFACE are required"
            : jitter_us > delay_us   ? "--jitter-us must not exceed --delay-us"
                                     : "--a and --b must be two interfaces");
    return 2;
  }
  struct sockaddr_in g;
  int ttl;
  if (parse_url(url, &g, &ttl) || ttl < 1 || ttl > 255) {
    fprintf(stderr, "delay_relay: --url %s: expected udpm://GROUP:PORT[?ttl=T], a multicast group, ttl 1..255\n", url);
    return 2;
  }
  struct ifaddrs *ifs;
  if (getifaddrs(&ifs) == 0) {
    for (struct ifaddrs *i = ifs; i; i = i->ifa_next)
      if (i->ifa_addr && i->ifa_addr->sa_family == AF_INET && n_own < MAX_OWN)
        own[n_own++] = ((struct sockaddr_in *)i->ifa_addr)->sin_addr;
    freeifaddrs(ifs);
  }
  char err[256];
  const int fa = open_side(ifa, &g, ttl, err, sizeof err);
  const int fb = fa < 0 ? -1 : open_side(ifb, &g, ttl, err, sizeof err);
  if (fa < 0 || fb < 0) {
    fprintf(stderr, "delay_relay: %s\n", err);
    return 1;
  }
  static dir_t dir[2];
  const uint64_t s0 = (uint64_t)seed;
  for (int i = 0; i < 2; ++i) {
    dir_t *d = &dir[i];
    snprintf(d->name, sizeof d->name, "%s -> %s", i ? ifb : ifa, i ? ifa : ifb);
    d->in_fd = i ? fb : fa;
    d->out_fd = i ? fa : fb;
    d->dst = g;
    d->nslots = (uint64_t)slots;
    d->rng = s0 * 2 + (uint64_t)i; /* one stream per direction */
    d->slot = calloc(d->nslots, sizeof *d->slot);
    if (!d->slot) {
      fprintf(stderr, "delay_relay: out of memory for %g slots\n", slots);
      return 1;
    }
  }
  if (prio > 0) {
    struct sched_param sp = {.sched_priority = (int)prio};
    if (sched_setscheduler(0, SCHED_FIFO, &sp)) fprintf(stderr, "delay_relay: warning: SCHED_FIFO: %s\n", strerror(errno));
    if (mlockall(MCL_CURRENT | MCL_FUTURE)) fprintf(stderr, "delay_relay: warning: mlockall: %s\n", strerror(errno));
  }
  (void)prctl(PR_SET_TIMERSLACK, 1000UL, 0UL, 0UL, 0UL);
  /* the stop signals are blocked but inside the wait (ppoll), so none is lost between two waits */
  sigset_t block, during;
  sigemptyset(&block);
  sigaddset(&block, SIGINT);
  sigaddset(&block, SIGTERM);
  sigaddset(&block, SIGHUP);
  struct sigaction sa = {.sa_handler = on_signal};
  for (int s = 1; s < NSIG; ++s)
    if (sigismember(&block, s) == 1) sigaction(s, &sa, NULL);
  sigprocmask(SIG_BLOCK, &block, &during);
  sigdelset(&during, SIGINT);
  sigdelset(&during, SIGTERM);
  sigdelset(&during, SIGHUP);
  const int64_t delay_ns = (int64_t)llround(delay_us * 1e3), jitter_ns = (int64_t)llround(jitter_us * 1e3);
  if (!quiet)
    fprintf(stderr, "delay_relay: %s <-> %s on %s, delay %g +- %g us each way (uniform, order kept), seed %" PRIu64
                    ", %g slots per direction: forwarding\n", ifa, ifb, url, delay_us, jitter_us, s0, slots);
  const int64_t start = now_ns(CLOCK_MONOTONIC);
  const int64_t end = duration > 0 ? start + (int64_t)llround(duration * 1e9) : INT64_MAX;
  int64_t flush_end = INT64_MAX; /* after a stop: what is queued still goes, at its time */
  struct pollfd pf[2] = {{.fd = fa, .events = POLLIN}, {.fd = fb, .events = POLLIN}};
  for (;;) {
    send_due(&dir[0]);
    send_due(&dir[1]);
    int64_t now = now_ns(CLOCK_MONOTONIC);
    if ((stop_sig || now >= end) && flush_end == INT64_MAX) flush_end = now + delay_ns + jitter_ns + 10000000;
    const bool empty = dir[0].head == dir[0].tail && dir[1].head == dir[1].tail;
    if (flush_end != INT64_MAX && (empty || now >= flush_end)) break;
    int64_t next = end < flush_end ? end : flush_end;
    for (int i = 0; i < 2; ++i)
      if (dir[i].head != dir[i].tail && dir[i].slot[dir[i].head % dir[i].nslots].due < next)
        next = dir[i].slot[dir[i].head % dir[i].nslots].due;
    int64_t wait = next - now;
    if (wait > LEAD_NS) wait -= LEAD_NS;
    else if (wait > SPIN_NS) wait = wait - SPIN_NS < STEP_NS ? wait - SPIN_NS : STEP_NS;
    else wait = 0; /* the last microseconds on the clock, the sockets still read */
    if (wait > 100000000) wait = 100000000;
    const struct timespec ts = {.tv_sec = wait / 1000000000, .tv_nsec = wait % 1000000000};
    if (flush_end != INT64_MAX) { /* stopping: no new datagram */
      if (wait > 0) (void)ppoll(NULL, 0, &ts, &during);
      continue;
    }
    if (ppoll(pf, 2, &ts, &during) > 0) {
      if (pf[0].revents & POLLIN) drain(&dir[0], delay_ns, jitter_ns);
      if (pf[1].revents & POLLIN) drain(&dir[1], delay_ns, jitter_ns);
    }
  }
  for (int i = 0; i < 2; ++i) {
    const uint64_t left = dir[i].tail - dir[i].head;
    if (left) fprintf(stderr, "delay_relay: %s: %" PRIu64 " datagrams still queued at exit, not sent\n", dir[i].name, left);
    report(&dir[i]);
  }
  fflush(stdout);
  close(fa);
  close(fb);
  free(dir[0].slot);
  free(dir[1].slot);
  return 0;
}
