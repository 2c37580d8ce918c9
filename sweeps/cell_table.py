#!/usr/bin/env python3
"""A sweep's cells as the Markdown table the docs show, from its `summary.json`.

    python3 sweeps/cell_table.py results/tracker_rate
    python3 sweeps/cell_table.py results/design --metric errors.depth_mm --metric errors.combined_mm

One row per cell: the cell's axis values, each metric's mean with its 95 % confidence interval
(as `surgbench sweep` computed them), the boundary crossings (total, and in how many runs), the
upper 95 % bound of a run's crossing probability, and the diverged runs. The docs paste its
output with the date, the commit and the command that produced it. Standard library only.
"""
import argparse
import json
import os
import sys

DEFAULT_METRICS = [
    "errors.depth_mm",
    "errors.horizontal_mm",
    "errors.combined_mm",
    "max_penetration_mm",
]


def cell_value(v):
    if isinstance(v, list):
        return "[" + ", ".join(cell_value(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", help="the sweep's result folder (holds summary.json)")
    ap.add_argument("--metric", action="append", help="a metric of runs.jsonl (repeatable)")
    a = ap.parse_args()
    path = os.path.join(a.dir, "summary.json")
    try:
        with open(path) as f:
            s = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"{path}: cannot read the sweep's summary: {e}")
    metrics = a.metric or DEFAULT_METRICS
    cells = s.get("cells", [])
    if not cells:
        sys.exit(f"{path}: no cells")
    axes = list(cells[0]["params"].keys())
    head = axes + [f"{m} [95 % CI]" for m in metrics]
    head += ["crossings (runs)", "p(crossing) ≤ (95 %)", "diverged"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for c in cells:
        row = [cell_value(c["params"][k]) for k in axes]
        for m in metrics:
            st = c["metrics"].get(m)
            if st is None:
                row.append("—")
            else:
                lo, hi = st["ci95"]
                row.append(f"{st['mean']:.3f} [{lo:.3f}, {hi:.3f}]")
        sf = c["safety"]
        row.append(f"{sf['crossings_total']} ({sf['runs_with_crossings']})")
        row.append(f"{sf['crossing_probability_upper95']:.2f}")
        row.append(str(c["diverged"]))
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
