"""Environment steps per second on one core (BENCHMARKS.md, "Python environment").

    target/py-venv/bin/python benches/python_env.py [--steps N]

Three ways of stepping paper_assisted (1 kHz controller, so one step is 1 ms simulated) with
zero offsets (the built-in fixture's commands): the native environment alone, the Gymnasium
environment as gymnasium.make returns it (its checker wrappers) with the observation array
reused, and the same with a copy per step (the default). Each loops over whole episodes until
N steps; the figure is the best of three repeats.
"""

import argparse
import os
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=30_000)
    ap.add_argument("--scenario", default="paper_assisted")
    a = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    import gymnasium
    import surgbench
    from surgbench import _native

    zero = np.zeros(3)

    def native():
        s = surgbench.load(a.scenario)
        n = _native.Env.FIXED_OBS + 3 * s._native.path_points
        env = _native.Env(s._native, bytearray(8 * n), bytearray(24))
        done, k, seed = True, 0, 0
        t = time.perf_counter()
        while k < a.steps:
            if done:
                env.reset(seed)
                seed += 1
            _, term, trunc, _, _ = env.step(0.0, 0.0, 0.0)
            done = term or trunc
            k += 1
        return k / (time.perf_counter() - t)

    def gym(reuse):
        env = gymnasium.make("surgbench/Grinding-v0", scenario=a.scenario, reuse_obs=reuse)
        done, k, seed = True, 0, 0
        t = time.perf_counter()
        while k < a.steps:
            if done:
                env.reset(seed=seed)
                seed += 1
            _, _, term, trunc, _ = env.step(zero)
            done = term or trunc
            k += 1
        return k / (time.perf_counter() - t)

    for name, f in [("native Env.step", native), ("gymnasium.make, reuse_obs=True", lambda: gym(True)),
                    ("gymnasium.make, reuse_obs=False", lambda: gym(False))]:
        best = max(f() for _ in range(3))
        print(f"{name:<34} {best:>9.0f} steps/s  ({best / 1000:.1f}x real time at 1 kHz)")


if __name__ == "__main__":
    main()
