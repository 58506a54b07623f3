# cyclictest_pct.awk - percentiles of a cyclictest histogram (cyclictest -q -t 1 -h 20000):
#   awk -v q="0.5 0.99 0.999" -f tools/cyclictest_pct.awk cyclictest.txt
# prints "p50 V p99 V p99.9 V max M" [us] for the quantiles in q; exit status 1 without a
# histogram. Used by tools/run_bench.sh and tools/run_load.sh for their cyclictest anchors.
/^# Histogram/ { h = 1; next }
h && /^[0-9]/ { c[$1 + 0] = $2; tot += $2 }
/^# Max Latencies/ { mx = $NF + 0 }
END {
  if (!tot) exit 1
  n = split(q, qs, " ")
  acc = 0
  for (i = 0; i <= 20000; i++) {
    acc += c[i]
    for (j = 1; j <= n; j++) if (!done[j] && acc >= qs[j] * tot) { p[j] = i; done[j] = 1 }
  }
  for (j = 1; j <= n; j++) printf "p%g %s ", qs[j] * 100, p[j]
  printf "max %d\n", mx
}
