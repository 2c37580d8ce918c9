import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def bench():
    """The command line of the same build (tests/python.rs passes it; otherwise
    target/release/surgbench)."""
    exe = os.environ.get("SURGBENCH_BIN") or str(ROOT / "target" / "release" / "surgbench")
    if not os.path.exists(exe):
        pytest.fail(f"{exe} is missing: build it with cargo build --release")

    def run(*args, check=True):
        out = subprocess.run([exe, *map(str, args)], capture_output=True, text=True, cwd=ROOT)
        if check and out.returncode != 0:
            raise AssertionError(f"surgbench {' '.join(map(str, args))}: exit {out.returncode}\n{out.stderr}")
        return out

    return run
