#!/usr/bin/env bash
# The interop check by hand (issue 14): builds the bench, makes the virtual environment
# target/interop-venv from tests/interop/requirements.txt (first use only), and runs
# tests/interop/check.py against the shipped models. CI runs the same through tests/interop.rs.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release --quiet
bash .ci/python-venv.sh interop
if [[ ! -x target/interop-venv/bin/python ]]; then
  echo "no target/interop-venv (see the note above)" >&2
  exit 1
fi
exec target/interop-venv/bin/python tests/interop/check.py --bench target/release/surgbench "$@"
