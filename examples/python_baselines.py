"""The Gymnasium environment's baselines (docs/python.md, "Baselines"): the scenario's built-in
law as the policy against uniform random offsets, per seed.

    target/py-venv/bin/python examples/python_baselines.py [--scenario paper_assisted] [--seeds 1-10]

Prints a Markdown table: the episode's return, its steps, and the run's combined path error
(the paper's metric, from the episode's metrics) for each policy.
"""

import argparse

import gymnasium
import numpy as np

import surgbench  # noqa: F401  (registers surgbench/Grinding-v0)
from surgbench.gym import RandomPolicy, ReferencePolicy, rollout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="paper_assisted")
    ap.add_argument("--seeds", default="1-10", help="first-last")
    a = ap.parse_args()
    first, last = (int(x) for x in a.seeds.split("-"))
    env = gymnasium.make("surgbench/Grinding-v0", scenario=a.scenario, terminate_on_crossing=False)
    rows = {"built-in law": [], "random offsets (±1 mm)": []}
    for seed in range(first, last + 1):
        for name, policy in [("built-in law", ReferencePolicy()),
                             ("random offsets (±1 mm)", RandomPolicy(env.action_space, seed=seed))]:
            total, steps, info = rollout(env, policy, seed=seed)
            m = info["metrics"]
            rows[name].append((total, steps, m["errors"]["combined_mm"], m["safety_crossings"]))
    print(f"{a.scenario}, seeds {first}–{last} (mean ± sd over seeds)\n")
    print("| policy | return | combined error (mm) | safety crossings (total) |")
    print("|---|---|---|---|")
    for name, r in rows.items():
        r = np.array(r)
        print(f"| {name} | {r[:, 0].mean():.0f} ± {r[:, 0].std(ddof=1):.0f} | "
              f"{r[:, 2].mean():.3f} ± {r[:, 2].std(ddof=1):.3f} | {int(r[:, 3].sum())} |")


if __name__ == "__main__":
    main()
