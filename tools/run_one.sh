#!/usr/bin/env bash
# One scenario of the main job, as real processes: beamgen -> lcm-logger + beamctl + beamsim
# (lockstep or realtime over LCM or shm) -> beamlog. Everything it starts is stopped when it ends, whatever happens.
#
# usage: tools/run_one.sh --out DIR [options] [-- extra beamsim options]
#   --config FILE         beamgen configuration (default: the shipped tools/config/beam.toml)
#   --structure mimo|siso (default mimo)
#   --limit V|inf         actuator limit for the controller and the plant (default: the config's)
#   --duration S          simulated seconds (default 1.0)
#   --transport udpm|shm  udpm (default, on a private port, logged with lcm-logger) or shm:// (logged
#                         with beamrec, which reads the segment: lcm-logger reaches only LCM's own
#                         transports); both logs are LCM logs (lcm-logplayer replays them)
#   --rt-priority P       SCHED_FIFO priority P for both processes' loops and I/O threads (root)
#   --open-loop           no controller
#   --model reduced|full  what the plant integrates (default full: shows spillover)
#   --integrator cvode|zoh (default cvode)
#   --clock lockstep|realtime  lockstep (default: the plant waits for each command) or both
#                         processes on their own wall clocks at tau (the DAQ case: the plant latches
#                         each command at its period boundary; a late one is held over, not applied)
#   --allow-unverified    generate and run a table whose verification fails (e.g. the paper's design,
#                         tools/config/beam-paper.toml): for comparison, not for deployment
#   --build DIR           build folder with the programs (default build-release)
#   --plant-set KEY=VALUE a beamgen override for the plant's model only (repeatable): the table's
#                         design drives a perturbed beam, e.g. materials.face.rho_kg_m3=8431.5
#                         (the plant's model in DIR/gen-plant/, written with --allow-unverified)
#   --link-delay-us D     two hosts (root: network namespaces): beamsim and lcm-logger in one network
#                         namespace, beamctl in another, LCM udpm (ttl=1) between them over veth, each
#                         datagram delayed D us each way (tc netem where the kernel has it, else
#                         tests/wire/delay_relay in a third namespace between two veth pairs)
#   --link-jitter-us J    with --link-delay-us: each delay drawn uniformly in [D - J, D + J] (default 0)
#   --link auto|netem|relay  how the link is delayed (default auto: netem, else the relay)
#   --link-seed N         the relay's seed for its draws (default 1)
# Writes DIR/gen/{model,gains}.json, DIR/run.lcmlog, DIR/csv/*.csv (BEAM_TRUTH_tip.csv: the tip at
# every sample instant), DIR/csv/run.json (the plant's options, for the report's bound), DIR/*.log
# (stderr of each; recorder.log: what beamrec recorded of a shm run). With a link: DIR/link.json and
# link.txt (the link, the latched periods, the commands' slack, the round trip from the batch to its
# command at the plant, the relay's measured added latency per direction), slack.txt (beamsim
# --slack-report, realtime), relay.txt (the relay's figures). Exit status 77: the link cannot be
# made here (no CAP_NET_ADMIN, no network namespaces, no veth): the reason on stderr.
set -euo pipefail
cd "$(dirname "$0")/.."
args=("$@")
out="" config="" structure=mimo limit="" duration=1.0 transport=udpm open=0 model=full integ=cvode build=build-release clock=lockstep allow=() prio=()
plant_sets=()
extra=() link_d="" link_j=0 link_mode=auto link_seed=1 relay_prio=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --config) config=$2; shift 2 ;;
    --structure) structure=$2; shift 2 ;;
    --limit) limit=$2; shift 2 ;;
    --duration) duration=$2; shift 2 ;;
    --transport) transport=$2; shift 2 ;;
    --open-loop) open=1; shift ;;
    --model) model=$2; shift 2 ;;
    --integrator) integ=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --clock) clock=$2; shift 2 ;;
    --rt-priority) prio=(--rt-priority "$2" --io-priority "$2"); relay_prio=(--rt-priority "$2"); shift 2 ;;
    --allow-unverified) allow=(--allow-unverified); shift ;;
    --plant-set) plant_sets+=(--set "$2"); shift 2 ;;
    --link-delay-us) link_d=$2; shift 2 ;;
    --link-jitter-us) link_j=$2; shift 2 ;;
    --link) link_mode=$2; shift 2 ;;
    --link-seed) link_seed=$2; shift 2 ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,39p' "$0"; exit 0 ;;
    *) echo "run_one.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$out" ] || { echo "run_one.sh: --out DIR is required (see --help)" >&2; exit 2; }
case "$structure" in mimo|siso) ;; *) echo "run_one.sh: --structure $structure: expected mimo or siso" >&2; exit 2 ;; esac
case "$clock" in lockstep|realtime) ;; *) echo "run_one.sh: --clock $clock: expected lockstep or realtime" >&2; exit 2 ;; esac
case "$transport" in udpm|shm) ;; *) echo "run_one.sh: --transport $transport: expected udpm or shm" >&2; exit 2 ;; esac
need=(beamgen beamctl beamsim beamlog beamrec)
if [ -n "$link_d" ]; then
  [[ "$link_d" =~ ^[0-9]+$ && "$link_j" =~ ^[0-9]+$ && "$link_seed" =~ ^[0-9]+$ ]] && [ "$link_j" -le "$link_d" ] ||
    { echo "run_one.sh: --link-delay-us D --link-jitter-us J --link-seed N: whole numbers, J <= D" >&2; exit 2; }
  case "$link_mode" in auto|netem|relay) ;; *) echo "run_one.sh: --link $link_mode: expected auto, netem or relay" >&2; exit 2 ;; esac
  [ "$transport" = udpm ] || { echo "run_one.sh: --link-delay-us needs --transport udpm (two hosts)" >&2; exit 2; }
  [ "$link_mode" = netem ] || need+=(delay_relay)
fi
for p in "${need[@]}"; do
  [ -x "$build/bin/$p" ] || { echo "run_one.sh: $build/bin/$p missing: build first (cmake --build $build)" >&2; exit 2; }
done
mkdir -p "$out"
pids=()
name=run$$
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  sleep 0.2
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  rm -f "/dev/shm/smartbeam.$name"
  [ -z "$link_d" ] || netns_link_down
}
trap cleanup EXIT
trap 'exit 1' INT TERM

sets=(--set "control.structure=$structure")
[ -n "$limit" ] && sets+=(--set "control.voltage_limit_v=$limit")
gen=(--out "$out/gen" --quiet "${allow[@]}")
[ -n "$config" ] && gen+=(--config "$config")
"$build/bin/beamgen" "${gen[@]}" "${sets[@]}"
plant_model=$out/gen/model.json
if [ "${#plant_sets[@]}" -gt 0 ]; then  # the same design, a perturbed beam for the plant
  pgen=(--out "$out/gen-plant" --quiet --allow-unverified)
  [ -n "$config" ] && pgen+=(--config "$config")
  "$build/bin/beamgen" "${pgen[@]}" "${sets[@]}" "${plant_sets[@]}"
  plant_model=$out/gen-plant/model.json
fi

lcm_url="udpm://239.255.76.67:$((20000 + $$ % 20000))?ttl=0"  # a private port: runs never cross-talk
url=$lcm_url in_plant=() in_ctl=() relay=""
[ "$transport" = shm ] && url="shm://$name"
if [ -n "$link_d" ]; then  # two hosts: the plant's side and the controller's, a delayed link between
  . tools/netns_link.sh
  lrc=0; netns_link_up $(( $$ % 100000 )) "$link_mode" "$link_d" "$link_j" || lrc=$?
  if [ "$lrc" -ne 0 ]; then
    echo "run_one.sh: two hosts: ${LINK_WHY:-the link could not be made}" >&2
    [ "$lrc" -eq 77 ] && exit 77
    exit 1
  fi
  lcm_url=${lcm_url%ttl=0}ttl=1
  url=$lcm_url
  if [ "$LINK_MODE" = netem ] && command -v ping > /dev/null; then  # the path's round trip, ICMP (20 echoes)
    ip netns exec "$LINK_PLANT_NS" ping -c 20 -i 0.01 -q 198.51.100.2 > "$out/ping.txt" 2>&1 || true
  fi
  in_plant=(ip netns exec "$LINK_PLANT_NS") in_ctl=(ip netns exec "$LINK_CTL_NS")
  if [ "$LINK_MODE" = relay ]; then
    # bounded: stopped below, and by itself at the latest well after the run
    ip netns exec "$LINK_RELAY_NS" "$build/bin/delay_relay" --a "$LINK_RELAY_A" --b "$LINK_RELAY_B" --url "$url" \
      --delay-us "$link_d" --jitter-us "$link_j" --seed "$link_seed" "${relay_prio[@]}" \
      --duration "$(/usr/bin/python3 -c "import sys; print(2 * float(sys.argv[1]) + 120)" "$duration")" \
      > "$out/relay.txt" 2> "$out/relay.log" & pids+=($!)
    relay=$!
    for _ in $(seq 100); do grep -qs "forwarding" "$out/relay.log" && break; kill -0 "$relay" 2>/dev/null || break; sleep 0.05; done
    grep -q "forwarding" "$out/relay.log" || { echo "run_one.sh: delay_relay did not start:" >&2; cat "$out/relay.log" >&2; exit 1; }
  fi
fi
if [ "$transport" = shm ]; then
  # lcm-logger reaches only LCM's own transports: beamrec records the segment itself, one more reader
  # that no writer waits for, with no queue to overflow (a bridge to lcm-logger lost messages on a
  # loaded host: docs/logging.md). It creates the segment; the loop attaches it. Realtime: under
  # SCHED_IDLE (--idle), so that its wake-ups never take the CPU from the loop.
  idle=(); [ "$clock" = realtime ] && idle=(--idle)
  "$build/bin/beamrec" --url "$url" --out "$out/run.lcmlog" "${idle[@]}" 2> "$out/recorder.log" & pids+=($!)
  logger=$!
  for _ in $(seq 100); do grep -q "reading .* channels" "$out/recorder.log" && break; sleep 0.05; done
else
  # a 4 MiB socket buffer (as far as net.core.rmem_max allows): a busy machine loses no message; with
  # the loops at SCHED_FIFO the logger at SCHED_FIFO 1, above everything else and below them (its
  # queue of 30 messages overflows when a busier process takes its CPU)
  logcmd=(lcm-logger -q -f --lcm-url="$lcm_url&recv_buf_size=4194304" "$out/run.lcmlog")
  [ "${#prio[@]}" -gt 0 ] && chrt -f 1 true 2> /dev/null && logcmd=(chrt -f 1 "${logcmd[@]}")
  "${in_plant[@]}" "${logcmd[@]}" 2> "$out/logger.log" & pids+=($!)
  logger=$!
fi
sleep 0.3
if [ "$open" -eq 0 ]; then
  "${in_ctl[@]}" "$build/bin/beamctl" --gains "$out/gen/gains.json" --url "$url" --timeout 2 --clock "$clock" "${allow[@]}" "${prio[@]}" \
    2> "$out/beamctl.log" &
  ctl=$!; pids+=($ctl)
  sleep 0.3  # subscribed before the plant's first message (realtime: its start request before period 0)
fi
sim=(--model-file "$plant_model" --model "$model" --integrator "$integ" --duration "$duration" --url "$url"
     --clock "$clock" "${prio[@]}")
[ "$open" -eq 1 ] && sim+=(--open-loop)
[ -n "$limit" ] && sim+=(--limit "$limit")
sim_out=/dev/stdout
if [ -n "$link_d" ] && [ "$clock" = realtime ] && [ "$open" -eq 0 ]; then sim+=(--slack-report); sim_out=$out/slack.txt; fi
if ! "${in_plant[@]}" "$build/bin/beamsim" "${sim[@]}" "${extra[@]}" 2> "$out/beamsim.log" > "$sim_out"; then
  echo "run_one.sh: beamsim failed:" >&2; tail -5 "$out/beamsim.log" >&2; exit 1
fi
if [ "$open" -eq 0 ]; then
  kill -TERM "$ctl"
  wait "$ctl" || { echo "run_one.sh: beamctl exit status $?" >&2; tail -3 "$out/beamctl.log" >&2; }
fi
sleep 0.3
if [ -n "$relay" ]; then
  kill -INT "$relay"; wait "$relay" || { echo "run_one.sh: delay_relay exit status $?" >&2; tail -3 "$out/relay.log" >&2; }
fi
kill -INT "$logger"; wait "$logger" || true
"$build/bin/beamlog" "$out/run.lcmlog" --out "$out/csv" > /dev/null
# The log against what beamsim published (sensor batches or samples, truth): lcm-logger (LCM 1.3.1)
# queues at most 30 messages and drops the rest without a word when its thread is descheduled on
# a loaded machine (beamrec counts its own losses, none measured). A lockstep run is deterministic: it is run again (at most twice more); a
# realtime run is what it was, and the shortfall is said.
published=$(sed -nE 's/.*messages published ([0-9]+),.*/\1/p' "$out/beamsim.log" | tail -1)
plant_logged=$(/usr/bin/python3 -c "import json,sys; c=json.load(open(sys.argv[1]))['channels']; print(sum(v['messages'] for n, v in c.items() if v['type'] in ('sensor_batch_t', 'sensor_sample_t', 'plant_truth_t')))" "$out/csv/summary.json")
if [ -n "$published" ] && [ "$plant_logged" != "$published" ]; then
  attempt=${RUN_ONE_ATTEMPT:-1}
  echo "run_one.sh: warning: the log holds $plant_logged of the $published messages beamsim published (lcm-logger lost some; attempt $attempt)" >&2
  if [ "$clock" = lockstep ] && [ "$attempt" -lt 3 ]; then
    cleanup; trap - EXIT
    rm -rf "$out/csv" "$out/run.lcmlog"
    RUN_ONE_ATTEMPT=$((attempt + 1)) exec "$0" "${args[@]}"
  fi
fi
cp "$out/gen/gains.json" "$out/csv/"  # the report reads them beside the CSVs: the controller's table
cp "$plant_model" "$out/csv/model.json"  # and the beam the plant was
# how the plant ran (run.json), for the report's bound: the same plant and disturbance again in beamloop
/usr/bin/python3 - "$out/csv/run.json" "$model" "$integ" "$clock" "$transport" "$duration" "${limit:-}" "$open" \
  "$structure" "${extra[@]}" <<'PY'
import json, sys
a = sys.argv
json.dump({"format": "smartbeam-run", "version": 1, "model": a[2], "integrator": a[3], "clock": a[4],
           "transport": a[5], "duration_s": float(a[6]), "limit": a[7] or None, "open_loop": a[8] == "1",
           "structure": a[9], "beamsim_args": a[10:]}, open(a[1], "w"), indent=1)
PY
tail -1 "$out/beamsim.log" | sed 's/^/  /'
if [ -n "$link_d" ]; then  # the link's figures: link.json, link.txt
  /usr/bin/python3 tools/link_summary.py "$out" "$LINK_MODE" "$link_d" "$link_j" | tee "$out/link.txt" | sed 's/^/  /'
fi
