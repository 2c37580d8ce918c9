#!/usr/bin/env bash
# Creates a Python venv with pinned packages. Without arguments: the venv of
# examples/compare_recordings.py at target/ci-venv from examples/requirements.txt
# (tests/compare_recordings.rs runs the script with target/ci-venv/bin/python and skips with a
# note when it is missing; tests/live.rs runs its rerun 0.36.3 gRPC server, tests/export.rs
# reads Parquet with its pandas, tests/schema.rs validates with its jsonschema). With `interop`: the venv of tests/interop/check.py at
# target/interop-venv from tests/interop/requirements.txt (Pinocchio, MuJoCo, yourdfpy, colcon;
# tests/interop.rs). With `python`: the venv of the Python package's tests at target/py-venv
# from python/requirements-test.txt (maturin, numpy, gymnasium, pytest; tests/python.rs builds
# the package into it).
#
# Idempotent: a venv whose marker (target/ci-venv/.requirements.sha256) matches the
# requirements file is reused as it is; an incomplete or outdated one is rebuilt. When the
# package index cannot be reached (or no usable python3 is there), it prints a note, leaves no
# venv behind, and exits 0, so the test skips; any other failure exits non-zero.
#
# Usage: bash .ci/python-venv.sh [interop|python]     (PYTHON=python3.11 to choose the interpreter)
set -euo pipefail
cd "$(dirname "$0")/.."

case "${1:-recordings}" in
  recordings)
    venv=target/ci-venv
    req=examples/requirements.txt
    probe=rerun-sdk
    test=compare_recordings
    imports='import rerun, datafusion, pandas, pyarrow, matplotlib, jsonschema; print("python venv: rerun-sdk", rerun.__version__, "datafusion", datafusion.__version__, "pandas", pandas.__version__, "pyarrow", pyarrow.__version__, "matplotlib", matplotlib.__version__, "jsonschema", jsonschema.__version__)'
    ;;
  interop)
    venv=target/interop-venv
    req=tests/interop/requirements.txt
    probe=pin
    test=interop
    imports='import pinocchio, mujoco, yourdfpy; print("python venv: pinocchio", pinocchio.__version__, "mujoco", mujoco.__version__, "yourdfpy", yourdfpy.__version__)'
    ;;
  python)
    venv=target/py-venv
    req=python/requirements-test.txt
    probe=gymnasium
    test=python
    imports='import gymnasium, numpy, pytest, maturin; print("python venv: gymnasium", gymnasium.__version__, "numpy", numpy.__version__, "pytest", pytest.__version__)'
    ;;
  *)
    echo "usage: bash .ci/python-venv.sh [interop|python]" >&2
    exit 2
    ;;
esac
marker="$venv/.requirements.sha256"
python=${PYTHON:-python3}

want=$(sha256sum "$req" | cut -d' ' -f1)
if [[ -x "$venv/bin/python" && -f "$marker" && "$(cat "$marker")" == "$want" ]]; then
  echo "python venv: reusing $venv ($req unchanged)"
  exit 0
fi

if ! command -v "$python" >/dev/null 2>&1; then
  echo "note: $python not found; no $venv, the $test test will skip"
  exit 0
fi
if ! "$python" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)'; then
  echo "note: $("$python" --version 2>&1) is older than 3.11 (the pinned pandas and matplotlib need it); no $venv, the $test test will skip"
  exit 0
fi

rm -rf "$venv"
mkdir -p target
# Remove a half-built venv on any failure, so the test never runs with missing packages.
trap 'rm -rf "$venv"' ERR INT TERM
if ! "$python" -m venv "$venv"; then
  rm -rf "$venv"
  echo "note: $python -m venv failed; no $venv, the $test test will skip"
  exit 0
fi
pip=("$venv/bin/python" -m pip --disable-pip-version-check --no-input)

# Is the package index reachable? (pip's own configured index, one quick query.)
if ! "${pip[@]}" index versions "$probe" --retries 1 --timeout 20 >/dev/null 2>&1; then
  rm -rf "$venv"
  trap - ERR INT TERM
  echo "note: pip cannot reach the package index; no $venv, the $test test will skip"
  exit 0
fi

start=$SECONDS
"${pip[@]}" install --quiet --requirement "$req"
"$venv/bin/python" -c "$imports"
echo "$want" >"$marker"
trap - ERR INT TERM
echo "python venv: $venv ready in $((SECONDS - start)) s"
