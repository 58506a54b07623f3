#!/usr/bin/env bash
# The main job on a fresh Debian 12 machine: installs what is missing (apt), builds, and runs the
# paper's scenario as real processes (beamsim plant + beamctl controller over LCM, every run
# recorded with lcm-logger): open loop, SISO and MIMO MROF-DSMC with the +-200 V limit, and both
# without the limit (the paper's unconstrained simulation), on the reduced plant as the paper
# simulated it; then open loop and MIMO against the full 20-DOF FE plant; plots and two reports.
#   tools/run_demo.sh [OUTDIR] [DURATION_S]     defaults out/demo-YYYYmmdd-HHMMSS, 1.0
# Any single run again, with other options: tools/run_one.sh --help
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in -h|--help) sed -n '2,7p' "$0"; exit 0 ;; esac
out=${1:-out/demo-$(date +%Y%m%d-%H%M%S)}
dur=${2:-1.0}
step() { printf '\n== [%s] %s\n' "$(date +%H:%M:%S)" "$*"; }

step "1/4 dependencies"
tools/install_deps.sh
step "2/4 build (Release)"
cmake -S . -B build-release -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build build-release
mkdir -p "$out"
step "3/4 model and gains from the default configuration (the paper's tables)"
build-release/tools/beamgen/beamgen --out "$out/gains-mimo" | tee "$out/beamgen-summary.txt"

# The paper's set: its MATLAB simulation used the reduced 3-mode model as the plant.
paper=(open_loop siso mimo siso_unlimited mimo_unlimited)
# The same controller against the full 20-DOF FE plant: the 17 modes it does not model show.
full=(open_loop_full mimo_full mimo_unlimited_full)
total=$(( ${#paper[@]} + ${#full[@]} ))
i=0
for r in "${paper[@]}" "${full[@]}"; do
  i=$((i + 1))
  case "$r" in *_full) model=full ;; *) model=reduced ;; esac
  step "4/4 run $i/$total: $r ($model plant, CVODE), ${dur} s, 10 N tip pulse for 60 ms"
  args=(--out "$out/$r" --duration "$dur" --model "$model" --integrator cvode)
  case "$r" in
    open_loop*) args+=(--open-loop) ;;
    siso) args+=(--structure siso) ;;
    mimo|mimo_full) args+=(--structure mimo) ;;
    siso_unlimited) args+=(--structure siso --limit inf) ;;
    mimo_unlimited*) args+=(--structure mimo --limit inf) ;;
  esac
  tools/run_one.sh "${args[@]}" || echo "  run $r failed: see $out/$r/*.log (the report marks it)"
done

step "reports"
rargs=()
for r in "${paper[@]}"; do rargs+=(--run "$r=$out/$r/csv"); done
/usr/bin/python3 tools/report.py "${rargs[@]}" --gains "$out/mimo/gen/gains.json" --out "$out/report"
/usr/bin/python3 tools/report.py --run "open_loop=$out/open_loop_full/csv" --run "mimo=$out/mimo_full/csv" \
  --run "mimo_unlimited=$out/mimo_unlimited_full/csv" --gains "$out/mimo_full/gen/gains.json" --out "$out/report-full-plant"
cat > "$out/README.md" <<EOM
# MROF-DSMC demo run ($(date -u +%Y-%m-%dT%H:%M:%SZ), ${dur} s per run)

- [report/report.md](report/report.md): the paper's scenario on the reduced 3-mode plant, as the
  paper simulated it: open loop, SISO and MIMO with the +-200 V limit and without it.
- [report-full-plant/report.md](report-full-plant/report.md): the same MIMO controller against the
  full 20-DOF FE plant, whose 17 unmodelled modes the law does not see (spillover).
- Per run: \`gen/\` (model.json, gains.json from beamgen), \`run.lcmlog\` (lcm-logger, all channels),
  \`csv/\` (beamlog), and the stderr of each process (\`beamsim.log\`, \`beamctl.log\`).
- Model and gains summary: [beamgen-summary.txt](beamgen-summary.txt). Rerun one scenario:
  \`tools/run_one.sh --help\`.
EOM
step "done"
echo "output folder: $(cd "$out" && pwd)"
echo "  report, the paper's scenario (reduced plant): $(cd "$out" && pwd)/report/report.md"
echo "  report, the full 20-DOF plant (spillover):     $(cd "$out" && pwd)/report-full-plant/report.md"
