/*
 * sb_route.c - where the kernel sends a udpm:// group (the threat model's ttl=0 check).
 *
 * With ttl=0 LCM's datagrams are looped back on this host and never transmitted, but LCM
 * issue 158 reports them reaching the network after the route's interface changed at run time
 * (a switch from wifi to ethernet, a VPN going up). A group routed to the loopback has no wire
 * to reach: `ip route add GROUP/32 dev lo` pins it. The programs call sb_tp_udpm_route at start
 * and warn when a ttl=0 group is routed elsewhere.
 */
#define _DEFAULT_SOURCE
#include "sb_transport.h"

#include <arpa/inet.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>
#include <net/if.h>
#include <netinet/in.h>
#include <sys/ioctl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

/* The group and port of a udpm URL (LCM's defaults where it gives none). 0 / -1. */
static int udpm_group(const char *url, struct sockaddr_in *sa) {
  char group[64] = "239.255.76.67";
  long port = 7667;
  const char *net = url + 7, *q = strchr(net, '?');
  const size_t nl = q ? (size_t)(q - net) : strlen(net);
  if (nl > 0) {
    const char *colon = memchr(net, ':', nl);
    if (!colon || (size_t)(colon - net) >= sizeof group) return -1;
    memcpy(group, net, (size_t)(colon - net));
    group[colon - net] = '\0';
    port = strtol(colon + 1, NULL, 10);
  }
  memset(sa, 0, sizeof *sa);
  sa->sin_family = AF_INET;
  sa->sin_port = htons((uint16_t)port);
  return inet_pton(AF_INET, group, &sa->sin_addr) == 1 ? 0 : -1;
}

/* The output interface of the kernel's route to dst (RTM_GETROUTE over rtnetlink, as `ip route
 * get` asks it): its index, 0 when there is no route or the query failed. */
static int route_oif(struct in_addr dst) {
  const int fd = socket(AF_NETLINK, SOCK_RAW | SOCK_CLOEXEC, NETLINK_ROUTE);
  if (fd < 0) return 0;
  struct {
    struct nlmsghdr nh;
    struct rtmsg rt;
    char attrs[64];
  } req;
  memset(&req, 0, sizeof req);
  req.nh.nlmsg_len = NLMSG_LENGTH(sizeof req.rt);
  req.nh.nlmsg_type = RTM_GETROUTE;
  req.nh.nlmsg_flags = NLM_F_REQUEST;
  req.nh.nlmsg_seq = 1;
  req.rt.rtm_family = AF_INET;
  req.rt.rtm_dst_len = 32;
  struct rtattr *a = (struct rtattr *)((char *)&req + NLMSG_ALIGN(req.nh.nlmsg_len));
  a->rta_type = RTA_DST;
  a->rta_len = RTA_LENGTH(sizeof dst);
  memcpy(RTA_DATA(a), &dst, sizeof dst);
  req.nh.nlmsg_len = NLMSG_ALIGN(req.nh.nlmsg_len) + RTA_ALIGN(a->rta_len);
  /* an answer within a second, or none: the kernel answers at once */
  const struct timeval tv = {.tv_sec = 1};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  int oif = 0;
  char buf[4096];
  if (send(fd, &req, req.nh.nlmsg_len, 0) == (ssize_t)req.nh.nlmsg_len) {
    const ssize_t n = recv(fd, buf, sizeof buf, 0);
    const struct nlmsghdr *h = (const struct nlmsghdr *)buf;
    if (n > 0 && NLMSG_OK(h, (size_t)n) && h->nlmsg_type == RTM_NEWROUTE) { /* else NLMSG_ERROR: no route */
      const struct rtmsg *rt = NLMSG_DATA(h);
      int len = (int)RTM_PAYLOAD(h);
      for (const struct rtattr *r = RTM_RTA(rt); RTA_OK(r, len); r = RTA_NEXT(r, len))
        if (r->rta_type == RTA_OIF) memcpy(&oif, RTA_DATA(r), sizeof oif);
    }
  }
  close(fd);
  return oif;
}

int sb_tp_udpm_route(const char *url, char *out, size_t outlen) {
  if (out && outlen) out[0] = '\0';
  if (sb_tp_udpm_ttl(url) != 0) return 0; /* not udpm, or meant to leave the host (warned apart) */
  struct sockaddr_in sa;
  if (udpm_group(url, &sa) != 0) return 0;
  const int oif = route_oif(sa.sin_addr);
  char ifname[IF_NAMESIZE] = "";
  if (oif <= 0 || !if_indextoname((unsigned)oif, ifname)) {
    snprintf(out, outlen, "no route to the group");
    return -1;
  }
  struct ifreq ifr;
  memset(&ifr, 0, sizeof ifr);
  snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", ifname);
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  const int loopback = fd >= 0 && ioctl(fd, SIOCGIFFLAGS, &ifr) == 0 && (ifr.ifr_flags & IFF_LOOPBACK);
  if (fd >= 0) close(fd);
  if (loopback) return 0;
  snprintf(out, outlen, "%s", ifname);
  return 1;
}

void sb_tp_warn_udpm(const char *prog, const char *opt, const char *url, const char *leaves) {
  const int ttl = sb_tp_udpm_ttl(url);
  if (ttl > 0)
    fprintf(stderr, "%s: warning: %s %s: ttl %d: %s (README: threat model)\n", prog, opt, url, ttl, leaves);
  char ifname[64];
  if (sb_tp_udpm_route(url, ifname, sizeof ifname) == 1)
    fprintf(stderr, "%s: warning: %s %s: the group is routed via %s, not the loopback: ttl=0 datagrams have reached "
                    "the network when that interface changed (LCM issue 158); pin the group to this host with `ip "
                    "route add GROUP/32 dev lo`, or use shm:// (README: threat model)\n", prog, opt, url, ifname);
}
