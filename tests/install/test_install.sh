#!/usr/bin/env bash
# Installs the build into a scratch DESTDIR (cmake --install) and checks what came out:
#   - every program in bin/ answers --version, exit 0, with "NAME (smartbeam) VERSION" first, the
#     same VERSION for all, the one the build generated (build/generated/smartbeam_version.h:
#     project(VERSION) of CMakeLists.txt, +g and the commit), and "git commit HASH" second, the
#     commit the header was generated from (the source tree's HEAD at the build);
#   - (with help2man) each has share/man/man1/NAME.1, which man -l renders, and which names every
#     long option (--xyz) the program's --help lists;
#   - the service unit (ExecStart at the installed beamctl) and smartbeam.sysusers are installed.
# usage: test_install.sh BUILD SOURCE PREFIX BINDIR MANDIR DATADIR man|noman
set -u
BUILD=$1 SRC=$2 PREFIX=$3 BINDIR=$4 MANDIR=$5 DATADIR=$6 MAN=$7
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
abs() { case "$1" in /*) echo "$1" ;; *) echo "$PREFIX/$1" ;; esac; }
root=$work/root

DESTDIR=$root cmake --install "$BUILD" > "$work/install.out" 2>&1 || { cat "$work/install.out"; fail "cmake --install"; }
bin=$root$(abs "$BINDIR") man1=$root$(abs "$MANDIR")/man1 data=$root$(abs "$DATADIR")
progs=$(cd "$bin" && ls) || fail "nothing in $bin"
echo "installed programs: $(tr '\n' ' ' <<<"$progs")"

expect=$(sed -n 's/^#define SMARTBEAM_VERSION "\(.*\)"/\1/p' "$BUILD/generated/smartbeam_version.h")
number=$(sed -n 's/^project(smartbeam VERSION \([0-9.]*\).*/\1/p' "$SRC/CMakeLists.txt")
[ -n "$expect" ] && [ -n "$number" ] || fail "no version in the generated header or CMakeLists.txt"
case "$expect" in "$number"|"$number+"*) ;; *) fail "the generated version $expect is not project(VERSION) $number" ;; esac
commit=$(sed -n 's/^#define SMARTBEAM_GIT_COMMIT "\([0-9a-f]*\|unknown\)".*/\1/p' "$BUILD/generated/smartbeam_version.h")
[ -n "$commit" ] || fail "no commit in the generated header"
head=$(git -C "$SRC" rev-parse HEAD 2>/dev/null) && [ "$head" != "$commit" ] &&
  echo "note: the source tree's HEAD is $head now, the build's commit $commit (rebuild to update)"

for p in $progs; do
  out=$("$bin/$p" --version 2> "$work/err"); rc=$?
  [ "$rc" = 0 ] || fail "$p --version: exit status $rc ($(cat "$work/err"))"
  first=$(head -1 <<<"$out") second=$(sed -n 2p <<<"$out")
  [ "$first" = "$p (smartbeam) $expect" ] || fail "$p --version: \"$first\", expected \"$p (smartbeam) $expect\""
  case "$second" in "git commit $commit"*) ;; *) fail "$p --version: \"$second\", expected the commit $commit" ;; esac
  echo "  $p: $first; $second"
done

if [ "$MAN" = man ]; then
  for p in $progs; do
    page=$man1/$p.1
    [ -s "$page" ] || fail "no man page $page"
    if command -v man > /dev/null; then
      # wide and plain: no line breaks or hyphenation inside an option's name
      text=$(MANWIDTH=1000 LC_ALL=C man -P cat -l "$page" 2> "$work/err") || fail "man -l $page: $(cat "$work/err")"
    else
      text=$(sed 's/\\-/-/g' "$page") # troff source: \- is the hyphen of an option
    fi
    missing=""
    for opt in $("$bin/$p" --help | grep -o -- '--[a-z][a-z0-9-]*' | sort -u); do
      grep -qF -- "$opt" <<<"$text" || missing+=" $opt"
    done
    [ -z "$missing" ] || fail "man page of $p lacks:$missing"
    echo "  $p.1: $(grep -c . <<<"$text") lines, names all $("$bin/$p" --help | grep -o -- '--[a-z][a-z0-9-]*' | sort -u | wc -l) long options of --help"
  done
else
  echo "help2man was not found at configure time: no man pages to check"
fi

unit=$data/smartbeam/systemd/beamctl.service
[ -s "$unit" ] || fail "no $unit"
[ -s "$data/smartbeam/systemd/smartbeam.sysusers" ] || fail "no smartbeam.sysusers"
grep -q "^ExecStart=$(abs "$BINDIR")/beamctl " "$unit" || fail "the unit's ExecStart is not the installed beamctl: $(grep '^ExecStart' "$unit")"
echo "PASS: $(wc -w <<<"$progs") programs at version $expect"
