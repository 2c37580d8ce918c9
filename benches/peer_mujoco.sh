#!/usr/bin/env bash
# The bench against a peer engine (issue 13), in one run on one core: MuJoCo steps the same
# handheld mechanism (benches/peer_mujoco.py: the URDF's tree, the parallelogram loops as
# equality constraints, position-servo sliders, no contact, no cutting) and the bench runs
# scenarios/paper_assisted.toml (one repetition: the loops, the drives, the operator, the
# tracker, the fixture, the bone and the cutting model). Prints both steps per second and
# their ratio (bench with cutting ÷ MuJoCo without), the figure BENCHMARKS.md tracks.
#
# Usage: bash benches/peer_mujoco.sh      (after `cargo build --release`; makes the Python
# virtual environment target/peer-venv with benches/peer-requirements.txt on first use)
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/peer-venv
req=benches/peer-requirements.txt
want=$(sha256sum "$req" | cut -d' ' -f1)
if [[ ! -x "$venv/bin/python" || "$(cat "$venv/.requirements.sha256" 2>/dev/null)" != "$want" ]]; then
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q -r "$req"
  echo "$want" > "$venv/.requirements.sha256"
fi
bin=target/release/surgbench
[[ -x $bin ]] || { echo "build first: cargo build --release" >&2; exit 1; }
peer=$(taskset -c 0 "$venv/bin/python" benches/peer_mujoco.py models/handheld/handheld.urdf --seconds 10 --repeats 5)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
rates=()
# Wall time from the clock in nanoseconds (a run takes about 0.15 s; /usr/bin/time's 10 ms
# would be 7 % of it).
for i in 1 2 3 4 5; do
  t0=$(date +%s%N)
  taskset -c 0 "$bin" run scenarios/paper_assisted.toml --repeats 1 --quiet --json > "$tmp/run.json"
  t1=$(date +%s%N)
  steps=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[0]["runs"][0]["steps"])' "$tmp/run.json")
  rates+=("$(awk -v s="$steps" -v ns="$((t1 - t0))" 'BEGIN { printf "%d", s / (ns * 1e-9) }')")
done
python3 - "$peer" "${rates[@]}" <<'PY'
import json, statistics, sys
peer = json.loads(sys.argv[1])
bench = [int(x) for x in sys.argv[2:]]
m, b = statistics.median(peer["steps_per_s"]), statistics.median(bench)
print(f"MuJoCo {peer['mujoco']} ({peer['dofs']} dofs, {peer['equalities']} loop equalities, loop error {peer['loop_max_um']:.1f} µm): "
      f"{peer['steps_per_s']} steps/s, median {m:.0f}")
print(f"surgbench paper_assisted, one repetition, whole process: {bench} steps/s, median {b:.0f}")
print(f"ratio bench/MuJoCo: {b / m:.3f} (target ≥ 0.5)")
PY
