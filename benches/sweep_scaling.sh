#!/usr/bin/env bash
# The sweep's two scaling figures (issue 10), measured, not asserted (BENCHMARKS.md):
#   1. throughput: runs per second of one 40-run sweep with --jobs 1 and --jobs 2 (three rounds
#      each, alternating, the median kept): the workers share nothing but the writer;
#   2. memory: peak resident set (GNU time's %M) of a 2 000-run sweep against a 20-run one, the
#      same cell (results stream to disk; a cell's model is dropped after its last run).
# The runs are the paper's assisted scenario shortened ([set] duration_s) so that the figures
# take minutes, not hours; the run itself is the product's.
# Usage: bash benches/sweep_scaling.sh   (after `cargo build --release`)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$PWD/target/release/surgbench
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
scenario=$PWD/scenarios/paper_assisted.toml
sweep() { # file seeds duration_s
  printf 'scenario = "%s"\nseeds = %s\n[set]\nduration_s = %s\n' "$scenario" "$2" "$3" > "$1"
}
sweep "$tmp/throughput.toml" 40 2.0
sweep "$tmp/small.toml" 20 0.2
sweep "$tmp/large.toml" 2000 0.2

echo "== throughput: 40 runs of 2 s simulated (plus the 0.5 s positioning), one cell"
declare -A rates
for round in 1 2 3; do
  for jobs in 1 2; do
    rm -rf "$tmp/out"
    t0=$(date +%s.%N)
    "$bin" sweep "$tmp/throughput.toml" --out "$tmp/out" --jobs "$jobs" --quiet > /dev/null
    t1=$(date +%s.%N)
    r=$(python3 -c "print(f'{40 / ($t1 - $t0):.3f}')")
    rates[$jobs]="${rates[$jobs]:-} $r"
    echo "round $round --jobs $jobs: $(python3 -c "print(f'{$t1 - $t0:.2f}')") s, $r runs/s"
  done
done
median() { python3 -c "import statistics,sys; print(statistics.median(map(float, sys.argv[1:])))" $1; }
m1=$(median "${rates[1]}")
m2=$(median "${rates[2]}")
echo "median: --jobs 1 $m1 runs/s, --jobs 2 $m2 runs/s, speed-up $(python3 -c "print(f'{$m2 / $m1:.2f}')")× (target ≥ 1.8× on two cores)"

echo "== memory: peak RSS, the same cell, 20 and 2 000 runs of 0.2 s simulated, --jobs 2"
for n in small large; do
  rm -rf "$tmp/out"
  /usr/bin/time -f "%M %e" -o "$tmp/time" "$bin" sweep "$tmp/$n.toml" --out "$tmp/out" --jobs 2 --quiet > /dev/null
  read -r kb s < "$tmp/time"
  lines=$(wc -l < "$tmp/out/runs.jsonl")
  echo "$n: $lines runs, peak RSS $((kb / 1024)) MiB, $s s"
  eval "rss_$n=$kb"
done
echo "ratio 2000-run / 20-run peak RSS: $(python3 -c "print(f'{$rss_large / $rss_small:.3f}')") (target ≤ 1.5)"
