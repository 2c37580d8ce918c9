#!/usr/bin/env bash
# Two builds of the bench side by side on this machine (a refactor must not be slower beyond
# noise): for paper_assisted and teleop_haptic, one repetition each, the instructions of the
# whole process under callgrind (deterministic: the figure to compare) and the measured steps'
# wall time from `run --timing` over ROUNDS alternating rounds, pinned to core 0 (noisy: the
# median and the range).
#
# Usage: bash benches/compare_binaries.sh BEFORE_BIN AFTER_BIN [ROUNDS]
#   e.g. git worktree add /tmp/before <commit>; build it with its own CARGO_TARGET_DIR; then
#   bash benches/compare_binaries.sh /tmp/before-target/release/surgbench target/release/surgbench
# Needs valgrind (Debian's `valgrind`) for the instruction counts; without it prints only the
# wall times.
set -euo pipefail
cd "$(dirname "$0")/.."
before=${1:?usage: compare_binaries.sh BEFORE_BIN AFTER_BIN [ROUNDS]}
after=${2:?usage: compare_binaries.sh BEFORE_BIN AFTER_BIN [ROUNDS]}
rounds=${3:-7}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
scenarios=(scenarios/paper_assisted.toml scenarios/teleop_haptic.toml)

instructions() { # BIN SCENARIO
  valgrind --tool=callgrind --callgrind-out-file="$tmp/cg.out" "$1" run "$2" --repeats 1 --quiet --json \
    >/dev/null 2>"$tmp/cg.err"
  awk '/^summary:/ {print $2}' "$tmp/cg.out"
}

measured_s() { # BIN SCENARIO: the measured steps' wall time (s) of `run --timing`
  taskset -c 0 "$1" run "$2" --repeats 1 --quiet --json --timing 2>&1 >/dev/null \
    | sed -n 's/.*measured steps in \([0-9.]*\) s.*/\1/p'
}

stats() { # values on stdin -> "median [min, max]"
  sort -g | awk '{v[NR]=$1} END {m = (NR % 2) ? v[(NR+1)/2] : (v[NR/2] + v[NR/2+1]) / 2;
    printf "%.4f [%.4f, %.4f]", m, v[1], v[NR]}'
}

printf "%-24s %-7s %16s %30s\n" scenario build instructions "measured steps s (median [range])"
for s in "${scenarios[@]}"; do
  name=$(basename "$s" .toml)
  : >"$tmp/before.t"
  : >"$tmp/after.t"
  for _ in $(seq "$rounds"); do
    measured_s "$before" "$s" >>"$tmp/before.t"
    measured_s "$after" "$s" >>"$tmp/after.t"
  done
  for b in before after; do
    bin=$before
    [[ $b == after ]] && bin=$after
    if command -v valgrind >/dev/null 2>&1; then ins=$(instructions "$bin" "$s"); else ins=n/a; fi
    printf "%-24s %-7s %16s %30s\n" "$name" "$b" "$ins" "$(stats <"$tmp/$b.t")"
  done
done
