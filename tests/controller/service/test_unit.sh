#!/usr/bin/env bash
# The example service unit as the build installs it (build/bin/beamctl.service):
#   - systemd-analyze verify: no error and no warning (it exits 0 on unknown keys and bad values,
#     so any output fails); the installed beamctl path is replaced by the build's, since verify
#     checks that ExecStart's program exists;
#   - what the watchdog and the service need is there: Type=notify, NotifyAccess=main, a WatchdogSec,
#     a WatchdogSignal beamctl catches, Restart=on-failure, RemoveIPC=no, ExecStart at the installed
#     beamctl, User= and Group= the system user of smartbeam.sysusers;
#   - smartbeam.sysusers, applied by systemd-sysusers to an empty scratch root, makes that user a
#     system user (UID below 1000, no login shell).
# systemd need not be PID 1 (it is not here). Skipped (77) with the reason when systemd-analyze is
# missing or cannot verify even a minimal unit in this environment.
# usage: test_unit.sh UNIT SYSUSERS BEAMCTL INSTALLED_BINDIR
set -u
UNIT=$1 SYSUSERS=$2 BEAMCTL=$3 BINDIR=$4
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

command -v systemd-analyze > /dev/null || { echo "SKIP: systemd-analyze is not installed (Debian: systemd)"; exit 77; }
printf '[Unit]\nDescription=probe\n[Service]\nType=oneshot\nExecStart=/bin/true\n' > "$work/probe.service"
if ! systemd-analyze verify "$work/probe.service" > "$work/probe.out" 2>&1 || [ -s "$work/probe.out" ]; then
  echo "SKIP: systemd-analyze verify does not work here, even on a minimal unit: $(head -c 300 "$work/probe.out")"
  exit 77
fi

grep -q "^ExecStart=$BINDIR/beamctl " "$UNIT" || fail "ExecStart does not start $BINDIR/beamctl: $(grep '^ExecStart' "$UNIT")"
sed "s#^ExecStart=$BINDIR/beamctl #ExecStart=$BEAMCTL #" "$UNIT" > "$work/beamctl.service"
systemd-analyze verify "$work/beamctl.service" > "$work/verify.out" 2>&1; rc=$?
echo "systemd-analyze verify: exit status $rc, $(wc -l < "$work/verify.out") line(s) of output"
cat "$work/verify.out"
[ "$rc" = 0 ] && [ ! -s "$work/verify.out" ] || fail "systemd-analyze verify complains about the unit"

key() { sed -n "s/^$1=//p" "$UNIT" | tail -1; }
[ "$(key Type)" = notify ] || fail "Type=$(key Type), not notify"
[ "$(key NotifyAccess)" = main ] || fail "NotifyAccess=$(key NotifyAccess), not main"
[ -n "$(key WatchdogSec)" ] || fail "no WatchdogSec"
[ "$(key Restart)" = on-failure ] || fail "Restart=$(key Restart), not on-failure (a watchdog timeout must restart it)"
[ "$(key RemoveIPC)" = no ] || fail "RemoveIPC=$(key RemoveIPC): it would remove the shm segment of a running pair"
# the watchdog's signal must reach beamctl's handler (the safe output last), not kill it outright
sig=$(key WatchdogSignal)
case "$sig" in SIGTERM|SIGINT|SIGHUP|SIGQUIT|SIGUSR1|SIGUSR2) ;; *) fail "WatchdogSignal=$sig: beamctl does not catch it" ;; esac
echo "unit: Type=notify, WatchdogSec=$(key WatchdogSec), WatchdogSignal=$sig, User=$(key User), Group=$(key Group)"

user=$(awk '$1 == "u" { print $2; exit }' "$SYSUSERS")
[ -n "$user" ] || fail "$SYSUSERS creates no user"
[ "$(key User)" = "$user" ] && [ "$(key Group)" = "$user" ] || fail "User=$(key User) Group=$(key Group), but $SYSUSERS creates $user"
if command -v systemd-sysusers > /dev/null; then
  mkdir -p "$work/root/etc"
  systemd-sysusers --root="$work/root" "$SYSUSERS" > "$work/sysusers.out" 2>&1 || fail "systemd-sysusers: $(cat "$work/sysusers.out")"
  entry=$(grep "^$user:" "$work/root/etc/passwd") || fail "systemd-sysusers did not create $user"
  echo "systemd-sysusers (scratch root): $entry"
  uid=$(cut -d: -f3 <<<"$entry") shell=$(cut -d: -f7 <<<"$entry")
  [ "$uid" -lt 1000 ] || fail "$user gets UID $uid: not a system user (logind's RemoveIPC would apply)"
  case "$shell" in */nologin|*/false) ;; *) fail "$user gets the login shell $shell" ;; esac
else
  echo "systemd-sysusers not installed: the user entry is not applied"
fi
echo "PASS: the unit verifies; $user is a system user"
