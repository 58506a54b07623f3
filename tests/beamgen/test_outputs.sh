#!/usr/bin/env bash
# beamgen's outputs (issue 13, items 13 and 15):
# - the pair is replaced together or not at all: with a file-size limit (RLIMIT_FSIZE, SIGXFSZ
#   ignored: the write fails with EFBIG) that the new gains.json fits and the new model.json does
#   not, beamgen exits 3 naming model.json, the old pair is byte for byte as it was and no
#   temporary is left (before: the new gains.json sat beside the old model.json, another config
#   hash, and model.json.tmp stayed);
# - links and FIFOs planted at the old temporary names (DIR/gains.json.tmp, DIR/model.json.tmp)
#   are never opened: a victim file behind the link is unchanged (before: overwritten), the FIFO
#   does not hang beamgen (before: for ever); a link planted at DIR/gains.json is replaced, its
#   target untouched;
# - gains_sha256: written in gains.json and in model.json's "controller", equal to the hash of the
#   canonical text recomputed here independently from the JSON (mrof_gains_load.h), printed in the
#   summary; beamctl recomputes it: a table edited after beamgen (F_y = 1e308, the model hash
#   right, so --expect-model passes) is refused naming the file and both hashes; --expect-gains
#   pins it (the right hash runs, another one or a re-hashed edited table is refused).
# usage: test_outputs.sh BEAMGEN BEAMCTL
set -u
GEN=$1 CTL=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
pass=0 fail=0
ok() { echo "  ok    $*"; pass=$((pass + 1)); }
bad() { echo "  FAIL  $*"; fail=$((fail + 1)); }
pair_sum() { (cd "$1" && sha256sum gains.json model.json 2>&1); }
entries() { ls -A "$1" | tr '\n' ' '; }

echo "the pair is replaced together or not at all:"
d=$work/out
"$GEN" -q --out "$d" || { echo "FAIL: beamgen"; exit 1; }
before=$(pair_sum "$d")
gsize=$(stat -c %s "$d/gains.json") msize=$(stat -c %s "$d/model.json")
limit_kb=$(( (gsize + 4096) / 1024 + 1 ))  # the new gains.json fits, the new model.json does not
[ $((limit_kb * 1024)) -lt "$msize" ] || { echo "FAIL: model.json ($msize B) is not larger than the limit"; exit 1; }
( trap '' XFSZ; ulimit -f "$limit_kb"; exec "$GEN" -q --out "$d" --set control.n_star=7 ) > "$work/full.out" 2>&1
rc=$?
after=$(pair_sum "$d")
left=$(entries "$d")
if [ "$rc" = 3 ] && [ "$before" = "$after" ] && [ "$left" = "gains.json model.json " ] \
   && grep -q "model.json" "$work/full.out"; then
  ok "file-size limit $limit_kb KiB (gains.json $gsize B fits, model.json $msize B does not): exit 3, old pair intact, nothing else in the directory: $(head -c 200 "$work/full.out")"
else
  bad "file-size limit: exit $rc (want 3), pair $([ "$before" = "$after" ] && echo intact || echo CHANGED), directory holds: $left; $(head -c 300 "$work/full.out")"
fi
# the same limit on a fresh directory: nothing at all is left
( trap '' XFSZ; ulimit -f "$limit_kb"; exec "$GEN" -q --out "$work/fresh" ) > "$work/fresh.out" 2>&1
rc=$?
left=$(entries "$work/fresh")
[ "$rc" = 3 ] && [ -z "$left" ] && ok "file-size limit on an empty directory: exit 3, the directory stays empty" \
  || bad "file-size limit on an empty directory: exit $rc, left: $left"
"$GEN" -q --out "$d" --set control.n_star=7 || bad "beamgen without the limit"
[ "$(entries "$d")" = "gains.json model.json " ] && [ "$(pair_sum "$d")" != "$before" ] \
  && ok "without the limit the new pair replaces the old one, no temporary left" || bad "new pair: $(entries "$d")"

echo "planted links and FIFOs:"
p=$work/planted
mkdir -p "$p"
echo precious > "$work/victim1"; echo precious > "$work/victim2"; echo precious > "$work/victim3"
ln -s "$work/victim1" "$p/gains.json.tmp"
ln -s "$work/victim2" "$p/gains.json"
mkfifo "$p/model.json.tmp"
timeout 120 "$GEN" -q --out "$p" > "$work/planted.out" 2>&1
rc=$?
v="$(cat "$work/victim1")$(cat "$work/victim2")"
if [ "$rc" = 0 ] && [ "$v" = preciousprecious ] && [ -f "$p/gains.json" ] && [ ! -L "$p/gains.json" ] && [ -f "$p/model.json" ]; then
  ok "link at gains.json.tmp and at gains.json, FIFO at model.json.tmp: exit 0, victims unchanged, gains.json a regular file"
else
  bad "planted: exit $rc (124: hung on the FIFO), victims \"$v\", gains.json $(stat -c %F "$p/gains.json" 2>&1); $(head -c 200 "$work/planted.out")"
fi
tmp_left=$(ls -A "$p" | grep -vxE 'gains.json|model.json|gains.json.tmp|model.json.tmp' | tr '\n' ' ')
[ -z "$tmp_left" ] && ok "no temporary of beamgen's left beside the planted files" || bad "left behind: $tmp_left"

echo "gains_sha256:"
d=$work/h
"$GEN" --out "$d" > "$work/summary.out" || { echo "FAIL: beamgen"; exit 1; }
G=$d/gains.json
read -r stored in_model computed model_hash < <(/usr/bin/python3 - "$G" "$d/model.json" <<'EOF'
import hashlib, json, sys
g, m = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
def num(x):
    return "inf" if x is None else "%.17g" % x
d = g["dims"]
t = "model_sha256:%s;structure:%s;dims:%d,%d,%d,%d;" % (g["model_sha256"].lower(), g["structure"], d["n"], d["m"], d["p"], d["N"])
t += "tau_s:%s;delta_s:%s;observability_index:%d;n_star:%d;rearm:%d;voltage_limit_v:%s;" % (
    num(g["tau_s"]), num(g["delta_s"]), g["observability_index"], g["n_star"], 1 if g["rearm"] else 0, num(g["voltage_limit_v"]))
t += "latch_periods:%d;" % g["latch_periods"]
for k in "Phi_tau Gamma_tau C0 D0 Ly Lu P PGamma_inv F_y F_u F_ahead F_x S_y S_u".split():
    a = g[k]
    t += "%s:%dx%d:" % (k, len(a), len(a[0])) + "".join(num(x) + "," for row in a for x in row) + ";"
for k in "f0 f0_first f0_second zeta0 o0 delta_zeta delta_o".split():
    t += "%s:%dx1:" % (k, len(g[k])) + "".join(num(x) + "," for x in g[k]) + ";"
print(g.get("gains_sha256", "none"), m["controller"].get("gains_sha256", "none"), hashlib.sha256(t.encode()).hexdigest(), g["model_sha256"])
EOF
)
[ "$stored" = "$computed" ] && [ "$in_model" = "$computed" ] \
  && ok "gains.json and model.json carry gains_sha256 $stored, the hash of the canonical text recomputed here" \
  || bad "gains_sha256: gains.json $stored, model.json $in_model, recomputed $computed"
grep -q "gains sha256 $computed" "$work/summary.out" && grep -q "model sha256 $model_hash" "$work/summary.out" \
  && ok "the summary prints both: $(grep -o 'gains sha256 .*' "$work/summary.out" | cut -c1-120)" \
  || bad "the summary lacks the hashes: $(grep sha256 "$work/summary.out")"

# beamctl on memq:// (nothing leaves the process), realtime with no data: stops after 2 waits
run=(--url memq:// --clock realtime --periods 2 --status-channel "" -q)
"$CTL" --gains "$G" "${run[@]}" --expect-model "$model_hash" --expect-gains "$computed" 2> "$work/ctl.err"
rc=$?
[ "$rc" = 0 ] && ok "beamctl --expect-model and --expect-gains with the right hashes: exit 0" || bad "right hashes: exit $rc: $(cat "$work/ctl.err")"
other=$(printf '%s' "$computed" | tr '0-9a-f' '1-9a-f0')
"$CTL" --gains "$G" "${run[@]}" --expect-gains "$other" 2> "$work/ctl.err"
rc=$?
[ "$rc" = 1 ] && grep -q "gains_sha256: expected $other (--expect-gains), got $computed" "$work/ctl.err" \
  && ok "--expect-gains another hash: exit 1: $(cut -c1-150 "$work/ctl.err")" || bad "--expect-gains another hash: exit $rc: $(cat "$work/ctl.err")"
"$CTL" --gains "$G" "${run[@]}" --expect-gains xyz 2> "$work/ctl.err"
rc=$?
[ "$rc" = 2 ] && ok "--expect-gains xyz: exit 2: $(cut -c1-100 "$work/ctl.err")" || bad "--expect-gains xyz: exit $rc"

/usr/bin/python3 - "$G" "$work" <<'EOF'
import json, sys
g = json.load(open(sys.argv[1]))
g["F_y"][0][0] = 1e308  # finite, passes every check of the loader but the hash
json.dump(g, open(sys.argv[2] + "/tampered.json", "w"))
EOF
T=$work/tampered.json
"$CTL" --gains "$T" "${run[@]}" --expect-model "$model_hash" 2> "$work/ctl.err"
rc=$?
if [ "$rc" = 1 ] && grep -q "$T: gains_sha256: the file says $computed, but its tables hash to [0-9a-f]\{64\}" "$work/ctl.err"; then
  ok "F_y[0][0] = 1e308 with the right model hash: exit 1: $(cut -c1-220 "$work/ctl.err")"
else
  bad "F_y[0][0] = 1e308 with the right model hash (--expect-model passes): exit $rc: $(cat "$work/ctl.err")"
fi
# the same edit with gains_sha256 re-computed by whoever edited it: consistent, so only the pin
# catches it
newhash=$(grep -o 'hash to [0-9a-f]\{64\}' "$work/ctl.err" | cut -c9-)
if [ -n "$newhash" ]; then
  /usr/bin/python3 -c "
import json, sys
g = json.load(open(sys.argv[1])); g['gains_sha256'] = sys.argv[2]; json.dump(g, open(sys.argv[1], 'w'))" "$T" "$newhash"
  "$CTL" --gains "$T" "${run[@]}" --expect-gains "$computed" 2> "$work/ctl.err"
  rc=$?
  [ "$rc" = 1 ] && grep -q "gains_sha256: expected $computed (--expect-gains), got $newhash" "$work/ctl.err" \
    && ok "the edited table re-hashed: refused by --expect-gains: exit 1" || bad "re-hashed edit with --expect-gains: exit $rc: $(cat "$work/ctl.err")"
else
  bad "no recomputed hash in the refusal to re-hash the edit with"
fi

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
