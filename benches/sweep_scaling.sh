#!/usr/bin/env bash
# The sweep's two scaling figures (issue 10), measured, not asserted (BENCHMARKS.md):
#   1. throughput: one 40-run sweep with --jobs 1 and --jobs 2, back to back, five rounds, the
#      median of the rounds' speed-ups (the workers share nothing but the writer);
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
# Each round runs --jobs 1 then --jobs 2 back to back, so that both see the same machine; the
# speed-up is the median of the rounds' ratios.
ratios=""
for round in 1 2 3 4 5; do
  for jobs in 1 2; do
    rm -rf "$tmp/out"
    t0=$(date +%s.%N)
    "$bin" sweep "$tmp/throughput.toml" --out "$tmp/out" --jobs "$jobs" --quiet > /dev/null
    t1=$(date +%s.%N)
    eval "d$jobs=$(python3 -c "print($t1 - $t0)")"
  done
  r=$(python3 -c "print(f'{$d1 / $d2:.3f}')")
  ratios="$ratios $r"
  echo "round $round: --jobs 1 $(python3 -c "print(f'{$d1:.2f} s, {40 / $d1:.2f} runs/s')"), --jobs 2 $(python3 -c "print(f'{$d2:.2f} s, {40 / $d2:.2f} runs/s')"), speed-up ${r}×"
done
echo "median speed-up of --jobs 2 over --jobs 1: $(python3 -c "import statistics,sys; print(statistics.median(map(float, sys.argv[1:])))" $ratios)× (target ≥ 1.8× on two cores)"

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
