#!/usr/bin/env bash
# Real-time factor, peak memory and every joint's largest error of one grinding repetition
# (scenarios/paper_assisted.toml, seed 1, one core) for several solver settings.
# Usage: bash benches/solver_settings.sh ["RATE SUBSTEPS PGS [SOLVER]" ...]   (after
# `cargo build --release`; SOLVER is rapier, the default here, or reduced, which ignores PGS;
# with no arguments, the settings below). Each run is pinned to core 0 (`taskset -c 0`).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/surgbench
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
printf "%-8s %-6s %-9s %-5s %8s %6s %8s %8s %8s %10s %12s %12s\n" solver rate_hz substeps pgs wall_s rtf peak_MB loop_um tree_um tree_mrad support_mrad combined_mm
settings=("$@")
[[ ${#settings[@]} -gt 0 ]] || settings=("1000 2 4" "1000 4 4" "1000 8 4" "1000 12 4" "1000 16 4" "1000 4 16" "2000 8 4" "1000 1 1 reduced" "1000 2 1 reduced" "1000 8 1 reduced")
for s in "${settings[@]}"; do
  set -- $s
  solver=${4:-rapier}
  f="$tmp/s.toml"
  sed -e "s|\"\.\./models|\"$PWD/models|" scenarios/paper_assisted.toml > "$f"
  printf "\n[physics]\nsolver = \"%s\"\nrate_hz = %s\nsubsteps = %s\npgs_iterations = %s\n" "$solver" "$1" "$2" "$3" >> "$f"
  t0=$(date +%s%N)
  out=$( { taskset -c 0 /usr/bin/time -f "TIME %e %M" "$bin" run "$f" --repeats 1 --quiet --json; } 2>&1 )
  t1=$(date +%s%N)
  wall=$(awk -v ns="$((t1 - t0))" 'BEGIN { printf "%.3f", ns * 1e-9 }')
  mem=$(echo "$out" | awk '/^TIME/ {printf "%.0f", $3/1024}')
  json=$(echo "$out" | grep -v '^TIME')
  read -r loop tree treer supr < <(echo "$json" | python3 -c 'import json,sys; j=json.load(sys.stdin)[0]["runs"][0]["max_joint_errors"]; print("%.2f %.2f %.3f %.2e" % (j["loops_mm"]*1e3, j["tree_mm"]*1e3, j["tree_mrad"], j["support_mrad"]))')
  comb=$(echo "$json" | python3 -c 'import json,sys; r=json.load(sys.stdin)[0]["runs"][0]; print("%.3f" % r["errors"]["combined_mm"])')
  rtf=$(python3 -c "print('%.1f' % (10.0/max($wall, 0.01)))")
  printf "%-8s %-6s %-9s %-5s %8s %6s %8s %8s %8s %10s %12s %12s\n" "$solver" "$1" "$2" "$3" "$wall" "$rtf" "$mem" "$loop" "$tree" "$treer" "$supr" "$comb"
done
