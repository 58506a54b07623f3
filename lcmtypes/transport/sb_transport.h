/*
 * sb_transport.h - the one small transport interface of the plant and the controller.
 *
 * Selected by URL:
 *   udpm://..., tcpq://..., memq://, file://...  any LCM provider (LCM encodes nothing itself
 *                 here: callers publish bytes already encoded with the generated lcmtypes)
 *   shm://NAME    the same encoded messages through POSIX shared memory, same host only:
 *                 segment /dev/shm/smartbeam.NAME, one ring of fixed-size slots per channel,
 *                 a futex doorbell for wake-ups (see sb_shm.c for the layout and protocol).
 *
 * Threads: one thread calls sb_tp_handle (and runs the handlers); sb_tp_publish may be called
 * from that thread or, for shm://, from any thread (it is lock-free and allocation-free there);
 * sb_tp_wake may be called from any thread. Every wait has a timeout.
 * Return codes: 0 / -1 (or NULL) with a one-line reason in the caller's buffer.
 */
#ifndef SMARTBEAM_SB_TRANSPORT_H
#define SMARTBEAM_SB_TRANSPORT_H

#include <stddef.h>
#include <stdint.h>

/* The URL beamctl and beamsim use without --url: LCM's own default group and port, on this host
 * only (ttl=0). */
#define SB_TP_DEFAULT_URL "udpm://239.255.76.67:7667?ttl=0"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct sb_tp sb_tp_t;

/* data is valid for the duration of the call only. */
typedef void (*sb_tp_handler_t)(const char *channel, const void *data, size_t len, void *user);

/* Counters of the transport (shm only; zero for LCM, which keeps its own). */
typedef struct sb_tp_stats {
  int64_t published, received;
  int64_t overruns;      /* messages lost because this reader fell more than a ring behind */
  int64_t abandoned;     /* slots skipped because their writer died mid-write */
  int64_t too_large;     /* publishes refused: message larger than a slot */
  int64_t stuck_claims;  /* shm: lookups that waited out the whole spin on a channel-table
                            entry half-claimed by a dead process (once per entry and handle;
                            the entry is then passed over) */
  int64_t corrupt;       /* shm: words of the segment no transport wrote (a head moved back or
                            jumped, a sequence word foreign to its slot, a length over a slot):
                            skipped or resynchronised; a header or an entry in use overwritten */
} sb_tp_stats_t;

/* Creates a transport from url. NULL on failure, with the reason in err. */
sb_tp_t *sb_tp_create(const char *url, char *err, size_t errlen);
void sb_tp_destroy(sb_tp_t *t);

/* Subscribes handler to the exact channel name. 0 / -1. At most 16 subscriptions. */
int sb_tp_subscribe(sb_tp_t *t, const char *channel, sb_tp_handler_t handler, void *user);

/* Publishes len bytes on channel. 0 / -1 (too large, or the provider failed). */
int sb_tp_publish(sb_tp_t *t, const char *channel, const void *data, size_t len);

/* Waits up to timeout_ms for messages (or sb_tp_wake), runs the handlers of everything that
 * arrived. Returns the number of messages handled (0: timeout or woken), -1 on error. */
int sb_tp_handle(sb_tp_t *t, int timeout_ms);
/* The same with a timeout in nanoseconds (0..2^31 ms), for waits shorter than a millisecond. */
int sb_tp_handle_ns(sb_tp_t *t, int64_t timeout_ns);

/* Makes a concurrent or the next sb_tp_handle return promptly. Async-signal-safe. */
void sb_tp_wake(sb_tp_t *t); /* NULL: a no-op */
/* shm:// only (ignored by LCM): a wait of sb_tp_handle_ns first polls the segment for up to
 * spin_ns (0, the default: never) before it sleeps on the doorbell. On a host whose idle CPUs
 * take microseconds to wake (a VM halts them), a lockstep peer that answers within the spin is
 * heard without a wake-up; the cost is a CPU busy for up to spin_ns per wait. */
void sb_tp_set_spin_ns(sb_tp_t *t, int64_t spin_ns);

/* The transport's health, for a thread outside the control period to call every few tens of
 * milliseconds (shm://: an fstat and an lstat; LCM: nothing, always 0). 0 healthy; 1 healthy,
 * but inconsistent ring words were skipped since the last call (a warning in err, say so); -1
 * lost (the reason in err, naming the segment): its file truncated, removed or replaced, its
 * header or a channel entry in use overwritten, or its memory faulted (the SIGBUS is caught:
 * the mapping then reads zeros and nothing published reaches the others). A lost transport
 * stays lost; the caller ends the run (README: failure table). */
int sb_tp_check(sb_tp_t *t, char *err, size_t errlen);
/* sb_tp_check over the n transports of one I/O thread (NULL entries skipped), for the thread that
 * watches them: a warning (inconsistent words skipped) goes to stderr prefixed "PROG: warning: ";
 * the first loss found is recorded once in *lost (0 healthy, 1 the reason being written, 2 lost,
 * with the reason in why). Returns 1 when this call recorded the loss, else 0. */
int sb_tp_check_set(sb_tp_t *const *tps, int n, const char *prog, _Atomic int *lost, char *why, size_t whylen);
/* 1 when a publish on channel still reaches the other processes (shm://: this mapping did not
 * fault, the file still holds that channel's ring, which this handle already published on; so
 * also after an unlink or an overwritten header), else 0 with the reason in why. LCM: 1. */
int sb_tp_can_publish(sb_tp_t *t, const char *channel, char *why, size_t n);

/* "lcm" or "shm". */
const char *sb_tp_kind(const sb_tp_t *t);
void sb_tp_get_stats(const sb_tp_t *t, sb_tp_stats_t *s);
/* Messages lost on this handle's subscription to channel: shm://, its share of overruns and
 * abandoned (over all subscriptions they add up to those two counters); 0 for LCM, which cannot
 * tell, and for a channel not subscribed to. For the thread that calls sb_tp_handle. */
int64_t sb_tp_channel_lost(const sb_tp_t *t, const char *channel);

/* Checks a channel name: 1..63 characters of [A-Za-z0-9_.-/]. 1 valid, 0 not. */
int sb_tp_valid_channel(const char *name);
/* One program's channel options, as checked together by sb_tp_check_channels. */
typedef struct sb_tp_channel_opt {
  const char *opt;    /* the option's name, for the message ("--cmd-channel") */
  const char *val;    /* its value */
  int may_be_empty;   /* "" means none */
} sb_tp_channel_opt_t;
/* Checks every channel name (sb_tp_valid_channel, or "" where allowed) and that no two are the
 * same. 1 valid, 0 not (reason in err, naming the options and values). */
int sb_tp_check_channels(const sb_tp_channel_opt_t *ch, int n, char *err, size_t errlen);
/* Checks a URL before anything is opened: at most 255 characters, no spaces or control
 * characters, and one of
 *   udpm://[GROUP:PORT][?ttl=0..255&recv_buf_size=B]  (GROUP in 224.0.0.0/4, PORT 1..65535)
 *   tcpq://HOST:PORT   memq://   file://PATH[?...]   shm://NAME (1..48 of [A-Za-z0-9_-]).
 * 1 valid, 0 not (reason in err, naming the URL). */
int sb_tp_valid_url(const char *url, char *err, size_t errlen);
/* The multicast TTL a udpm:// URL asks for (LCM's default 0 when it gives none); -1 for any
 * other scheme. Above 0 the messages leave this host: callers warn (README, threat model). */
int sb_tp_udpm_ttl(const char *url);
/* For a udpm:// URL with ttl 0: 1 when the kernel routes its group through an interface other
 * than the loopback (out: its name), 0 when through the loopback or for any other URL,
 * -1 when no route (out: the reason). Callers warn on 1: LCM issue 158 reports ttl=0 datagrams
 * leaking to the network when that interface changes (README, threat model). Sends nothing. */
int sb_tp_udpm_route(const char *url, char *out, size_t outlen);
/* The two warnings on stderr, "PROG: warning: OPT URL: ...": ttl > 0 (leaves says what then leaves
 * this host, e.g. "commands leave this host"), and a ttl=0 group not routed via the loopback
 * (sb_tp_udpm_route). Nothing for any other URL. */
void sb_tp_warn_udpm(const char *prog, const char *opt, const char *url, const char *leaves);

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_SB_TRANSPORT_H */
