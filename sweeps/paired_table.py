#!/usr/bin/env python3
"""Paired-by-seed comparison of one axis's values against a baseline value, from a sweep.

    python3 sweeps/paired_table.py results/tremor_drives
    python3 sweeps/paired_table.py results/tremor_drives --axis controller.kind \\
        --baseline virtual_fixture --metric tremor_attenuation_db --metric errors.combined_mm

Reads the sweep's `runs.jsonl` (an unsharded or merged sweep). Each run of a cell whose `axis`
is not the baseline is paired with the baseline's run of the same seed and the same value of
every other axis; per cell and metric it prints the mean of the paired difference (cell minus
baseline), its 95 % confidence interval (Student's t, n − 1 degrees of freedom, computed here
from the t distribution's CDF), the range of the differences, and how many seeds reach
`--at-least` (if given) on the first metric. Every figure is a prediction of the bench, not a
measurement of the paper's robot. Standard library only.
"""
import argparse
import json
import math
import os
import sys


def betacf(a, b, x):
    """Continued fraction of the regularized incomplete beta function (Lentz's method)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 300):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return h


def betainc(a, b, x):
    """The regularized incomplete beta function I_x(a, b)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log(1 - x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * betacf(b, a, 1.0 - x) / b


def t_cdf(t, dof):
    """Student's t CDF."""
    x = dof / (dof + t * t)
    tail = 0.5 * betainc(dof / 2.0, 0.5, x)
    return 1.0 - tail if t > 0 else tail


def t_quantile(p, dof):
    """Student's t quantile by bisection on the CDF."""
    lo, hi = -1e3, 1e3
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def metric(m, path):
    for k in path.split("."):
        m = m[k]
    return float(m)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", help="a sweep's result folder (holding runs.jsonl)")
    ap.add_argument("--axis", default="controller.kind")
    ap.add_argument("--baseline", default="virtual_fixture")
    ap.add_argument("--metric", action="append",
                    help="a metric's path in the run JSON (repeatable) "
                         "[default: tremor_attenuation_db and errors.combined_mm]")
    ap.add_argument("--at-least", type=float, default=10.0,
                    help="count the seeds whose first metric's difference reaches this [10]")
    a = ap.parse_args()
    metrics = a.metric or ["tremor_attenuation_db", "errors.combined_mm"]
    path = os.path.join(a.results, "runs.jsonl")
    try:
        fh = open(path)
    except OSError as e:
        sys.exit(f"{path}: {e.strerror}")
    runs = {}
    with fh:
        for n, line in enumerate(fh, 1):
            try:
                r = json.loads(line)
            except json.JSONDecodeError as e:
                sys.exit(f"{path}: line {n}: {e}")
            if r.get("status") != "ok":
                continue
            p = dict(r["params"])
            if a.axis not in p:
                sys.exit(f"{path}: line {n}: the run has no axis '{a.axis}'")
            value = p.pop(a.axis)
            others = tuple(sorted((k, json.dumps(v)) for k, v in p.items()))
            runs.setdefault((others, json.dumps(value)), {})[r["seed"]] = r["metrics"]
    base_key = json.dumps(a.baseline)
    heads = [f"{m}: mean difference [95 % CI] (range)" for m in metrics]
    print(f"| {a.axis} | other axes | seeds | " + " | ".join(heads)
          + f" | seeds with {metrics[0]} ≥ {a.at_least:g} more |")
    print("|---|---|---|" + "---|" * len(metrics) + "---|")
    printed = 0
    for (o, value), cell in sorted(runs.items()):
        base = runs.get((o, base_key))
        if value == base_key or base is None:
            continue
        seeds = sorted(set(cell) & set(base))
        if len(seeds) < 2:
            continue
        cols = []
        reach = 0
        for i, mp in enumerate(metrics):
            d = [metric(cell[s], mp) - metric(base[s], mp) for s in seeds]
            n = len(d)
            mean = sum(d) / n
            sd = math.sqrt(sum((x - mean) ** 2 for x in d) / (n - 1))
            h = t_quantile(0.975, n - 1) * sd / math.sqrt(n)
            cols.append(f"{mean:+.3f} [{mean - h:+.3f}, {mean + h:+.3f}] "
                        f"({min(d):+.3f} to {max(d):+.3f})")
            if i == 0:
                reach = sum(x >= a.at_least for x in d)
        other = ", ".join(f"{k} = {v}" for k, v in o) or "—"
        print(f"| {json.loads(value)} | {other} | {len(seeds)} | " + " | ".join(cols)
              + f" | {reach} / {len(seeds)} |")
        printed += 1
    if printed == 0:
        sys.exit(f"{path}: no cell pairs with {a.axis} = {a.baseline} on common seeds")


if __name__ == "__main__":
    main()
