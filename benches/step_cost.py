#!/usr/bin/env python3
"""The cost of a step against what it solves, from the `timesteps.csv` of runs with
`outputs.timesteps: true`: the least-squares `wall = a + b solves`, and the 10th percentile
and the median of the steps' wall times by how many particles they solved.

Usage: benches/step_cost.py RUN_DIR [RUN_DIR ...]
"""
import csv
import sys


def main(dirs):
    for d in dirs:
        rows = list(csv.DictReader(open(f"{d}/timesteps.csv")))
        n = [float(r["updates"]) for r in rows]
        w = [float(r["wall"]) for r in rows]
        k = len(n)
        mn, mw = sum(n) / k, sum(w) / k
        snn = sum((x - mn) ** 2 for x in n)
        b = sum((x - mn) * (y - mw) for x, y in zip(n, w)) / snn if snn > 0 else 0.0
        a = mw - b * mn
        print(f"{d}: {k} steps, their wall {sum(w):.2f} s, mean solves {mn:.0f}; "
              f"fit a = {a * 1e6:.1f} us + {b * 1e9:.1f} ns per solve")
        top = max(n)
        for lo, hi in [(1, 5), (50, 200), (500, 2000), (0.5 * top, top)]:
            sel = sorted(y for x, y in zip(n, w) if lo <= x <= hi)
            if sel:
                print(f"  solves {lo:.0f}-{hi:.0f}: {len(sel)} steps, "
                      f"p10 {sel[len(sel) // 10] * 1e6:.0f} us, median {sel[len(sel) // 2] * 1e6:.0f} us")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
