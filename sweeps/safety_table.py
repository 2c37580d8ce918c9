#!/usr/bin/env python3
"""The safety table of docs/scenarios.md from the safety sweeps' result folders.

    python3 sweeps/safety_table.py results/                  # the guarded cells
    python3 sweeps/safety_table.py results/ --guard false    # the unguarded ones

Reads each `safety_<class>/` (an unsharded or merged sweep, or the finished shards of one:
only the cells whose shards have run) and prints one Markdown row per law and one column per
fault class. Each cell: the runs with a crossing out of the runs, with the deepest
penetration of those (mm) and their mean time beyond the boundary (s), or with none how
clear the closest run stayed (mm); the sweep's own 95 % upper bound of the per-run crossing
probability (from its summary.json); the mean time the spindle was stopped (s; guarded
cells only) and the mean combined error (mm). Standard library only.
"""
import argparse
import glob
import json
import os
import sys

CLASSES = ["occlusion", "latency_spike", "dropped_frames", "encoder", "drive_stall",
           "missed_servo", "imu"]
HEADERS = ["occlusion", "latency spike", "dropped frames", "encoder", "drive stall",
           "missed servo", "imu"]
LAWS = ["locked", "virtual_fixture", "predictive_fixture", "imu_fusion"]


def cells_of(folder):
    """(summary cell, its runs) of every finished cell: an unsharded or merged sweep's
    `summary.json`, else each finished shard's (a shard writes its summary when it ends)."""
    summaries = [os.path.join(folder, "summary.json")]
    if not os.path.exists(summaries[0]):
        summaries = sorted(glob.glob(os.path.join(folder, "shard-*", "summary.json")))
    for f in summaries:
        with open(f) as fh:
            cells = [c for c in json.load(fh)["cells"] if c["runs"] > 0]
        runs = {}
        with open(os.path.join(os.path.dirname(f), "runs.jsonl")) as fh:
            for line in fh:
                r = json.loads(line)
                if r.get("status") == "ok":
                    runs.setdefault(r["cell"], []).append(r["metrics"])
        for c in cells:
            yield c, runs.get(c["index"], [])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", help="the folder holding safety_<class>/")
    ap.add_argument("--guard", choices=["true", "false"], default="true")
    a = ap.parse_args()
    guard = a.guard == "true"
    cells = {}
    for cls in CLASSES:
        folder = os.path.join(a.results, f"safety_{cls}")
        if not os.path.isdir(folder):
            continue
        for c, ms in cells_of(folder):
            p = c["params"]
            if p.get("guard.enabled") == guard:
                cells[(p["controller.kind"], cls)] = (c, ms)
    if not cells:
        sys.exit(f"{a.results}: no runs with guard.enabled = {a.guard}")
    print("| law | " + " | ".join(HEADERS) + " |")
    print("|---|" + "---|" * len(CLASSES))
    for law in LAWS:
        row = []
        for cls in CLASSES:
            if (law, cls) not in cells:
                row.append("not run")
                continue
            c, ms = cells[(law, cls)]
            n = c["ok"]
            crossed = [m for m in ms if m["safety_crossings"] > 0]
            deepest = max((m["max_penetration_mm"] for m in crossed), default=None)
            beyond_s = sum(m["time_beyond_boundary_s"] for m in crossed) / max(len(crossed), 1)
            # Only a guarded run stops its spindle (an unguarded run's JSON has no such key).
            stopped = [m["spindle_stopped_s"] for m in ms if "spindle_stopped_s" in m]
            combined = sum(m["errors"]["combined_mm"] for m in ms) / n
            cross = f"{c['safety']['runs_with_crossings']}/{n}"
            if deepest is not None:
                cross += f" (≤ {deepest:.2f} mm deep, {beyond_s:.2f} s beyond)"
            elif ms:
                closest = -max(m["max_penetration_mm"] for m in ms)
                cross += f" (≥ {closest:.2f} mm clear)"
            bound = 100 * c["safety"]["crossing_probability_upper95"]
            stop = f" {sum(stopped) / n:.2f} s;" if stopped else ""
            row.append(f"{cross}; ≤ {bound:.2g} %;{stop} {combined:.2f} mm")
        print(f"| `{law}` | " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
