#!/usr/bin/env python3
"""Two builds on the shipped scenarios, as shipped: steps, wall and CPU time, and the figures.

Each scenario runs on both binaries at once, one thread each, on the two cores; the pairs
alternate which binary starts first. Prints a markdown table: for each scenario, the steps,
wall seconds and CPU seconds of each build, their time ratio, and the figures each run
reports (its `verify` L1s and shock radius, its last measurements, the energy drift).

Usage: benches/shipped.py OLD NEW [--out DIR] [--only NAME ...] [--set KEY=VALUE ...]
"""

import argparse
import concurrent.futures as cf
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT = ["cooling", "gresho", "gresho_best", "kelvin_helmholtz", "keplerian_ring", "noh",
           "sedov_2d"]


def run(binary, scenario, out, sets):
    args = [binary, "run", os.path.join(ROOT, "scenarios", scenario + ".ron"), "--quiet",
            "--overwrite", "--threads", "1", "--out", out]
    for s in sets:
        args += ["--set", s]
    start = time.time()
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.time() - start
    cpu = usage.ru_utime + usage.ru_stime
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    return summary, wall, cpu, os.waitstatus_to_exitcode(status)


def figures(summary):
    parts = []
    v = summary.get("verify")
    if v:
        l1 = v["L1"]
        parts.append("L1 rho/v/p/u " + "/".join(f"{l1[k]:.4g}" for k in ("rho", "v", "p", "u")))
        if v.get("shock"):
            parts.append(f"shock {v['shock']['measured']:.4f} ({v['shock']['exact']:.4f})")
    if summary["measurements"]:
        last = summary["measurements"][-1]
        vals = ", ".join(f"{k} {x:.4g}" for k, x in last["values"] if not k.endswith("particles"))
        parts.append(f"t = {last['t']:.3g}: {vals}")
    parts.append(f"energy drift {summary['conservation_drift']['energy']:.2g}")
    return "; ".join(parts)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("old")
    p.add_argument("new")
    p.add_argument("--out", default=os.path.join(ROOT, "runs", "shipped"))
    p.add_argument("--only", nargs="*", default=DEFAULT)
    p.add_argument("--set", action="append", default=[])
    a = p.parse_args()
    print("| scenario | build | steps | wall s | CPU s | figures |")
    print("|---|---|---|---|---|---|")
    for k, name in enumerate(a.only):
        order = [("old", a.old), ("new", a.new)]
        if k % 2:
            order.reverse()
        with cf.ThreadPoolExecutor(2) as pool:
            jobs = {tag: pool.submit(run, b, name, os.path.join(a.out, name, tag), a.set)
                    for tag, b in order}
            results = {tag: job.result() for tag, job in jobs.items()}
        for tag in ("old", "new"):
            summary, wall, cpu, code = results[tag]
            status = "" if code == 0 else f" (exit {code}: {summary['status']})"
            print(f"| {name} | {tag} | {summary['steps']} | {wall:.1f} | {cpu:.1f} |"
                  f" {figures(summary)}{status} |", flush=True)
        ratio = results["old"][2] / results["new"][2]
        print(f"| {name} | old / new CPU | | | {ratio:.2f} | |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
