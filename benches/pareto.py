#!/usr/bin/env python3
"""Run time against error: each problem swept over resolution and the main choices.

For Toro's test 5, the vacuum fan (the paper's Figs. 1-3), Sedov 2D and the Fig. 4 disk, every
choice (integrator and time-step signal, individual time steps and their limiter, kernel,
gravity opening) runs at every resolution, one
thread per run, `--jobs` runs at a time. The CPU time of a run is its process's user + system
time (from `wait4`, so runs side by side do not count each other); the error is read back from
`summary.json`. Prints a markdown table, and writes `pareto.png` into the
output folder: error against CPU seconds per problem, one line per choice through its
resolutions, the best front (no other run both cheaper and more accurate) in black.

Usage: benches/pareto.py [--out DIR] [--jobs N] [--only PROBLEM ...] [--choices NAME ...]
(needs matplotlib: `pip install matplotlib`; runs already in DIR are reused, so an interrupted
sweep goes on where it stopped).
"""

import argparse
import concurrent.futures as cf
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from accuracy import NEBULA, ROOT  # noqa: E402

LEAPFROG = "integrator=Leapfrog(courant: 0.6)"
BLOCK = "integrator=Leapfrog(courant: 0.6, block: true)"
BLOCK_LIMITER_0 = "integrator=Leapfrog(courant: 0.7, block: true, limiter: 0)"
RK2 = "integrator=Rk2(courant: 0.3)"
RK2_PAIRWISE = "integrator=Rk2(courant: 0.3, signal: Pairwise)"
C4 = "hydro.kernel=WendlandC4"
GEOMETRIC = "gravity.opening=Geometric(theta: 0.5)"

# name -> the --set options of the choice; `rk2` is the paper's, written out.
CHOICES = {
    "rk2": [RK2],
    "rk2+pairwise": [RK2_PAIRWISE],
    "leapfrog": [LEAPFROG],
    "leapfrog+C4": [LEAPFROG, C4],
    "leapfrog+geometric": [LEAPFROG, GEOMETRIC],
    "block": [BLOCK],
    "block+limiter0": [BLOCK_LIMITER_0],
}


def toro5_sets(n):
    dl, dr = 1 / n, 1 / n * 5.99924 / 5.99242
    return [f"regions.0.spacing={dl}", f"regions.1.spacing={dr}"]


def sedov_sets(n):
    # The blast's energy E = 1 in the four particles nearest the centre, at every resolution.
    s = 1 / n
    blast = f"if(abs(x) < {s} && abs(y) < {s}, {n * n / 4}, 2.5e-6)"
    return [f"regions.0.spacing={s}", f'regions.0.state.internal_energy="{blast}"']


def l1_rho(run, summary):
    return summary["verify"]["L1"]["rho"]


def ring_spread(run, summary):
    vals = dict(summary["measurements"][-1]["values"])
    # Too coarse a disk has no ring with enough particles to measure.
    return vals["worst_spread"] if vals["rings_measured"] > 0 else None


# name -> (title, error label, scenario, options of every run, [(resolution label, options)],
#          error function, choices that apply)
PROBLEMS = {
    "toro5": ("Toro 5, t = 0.035", "L1 rho", "toro5_800.ron", ["outputs.every=null"],
              [(f"{n}", toro5_sets(n)) for n in (200, 400, 800, 1600)], l1_rho,
              ["rk2", "rk2+pairwise", "leapfrog", "leapfrog+C4", "block", "block+limiter0"]),
    "vacuum": ("vacuum fan, t = 0.5", "L1 rho (y-averaged)", "vacuum_staggered_random.ron",
               ["outputs.every=null", "outputs.maps=[]"],
               [(f"{round(1 / s)}^2", [f"regions.0.spacing={s}"]) for s in (0.02, 0.01, 0.005)],
               l1_rho,
               ["rk2", "rk2+pairwise", "leapfrog", "leapfrog+C4", "block", "block+limiter0"]),
    "sedov": ("Sedov 2D, t = 0.08928", "L1 rho (r < 0.45)", "sedov_2d.ron",
              ["outputs.every=null", "outputs.maps=[]"],
              [(f"{n}^2", sedov_sets(n)) for n in (32, 64, 128)], l1_rho,
              ["rk2", "leapfrog", "leapfrog+C4", "block", "block+limiter0"]),
    "disk": ("Fig. 4 disk, t = 0.5", "worst ring spread of rho", "disk_collapse.ron",
             ["outputs.maps=[]"],
             [(f"{round(2 / s)}", [f"regions.0.spacing={s}"]) for s in (0.04, 0.02, 0.01)],
             ring_spread, ["rk2", "leapfrog", "leapfrog+geometric", "block"]),
}


def run_one(out, problem, res, choice):
    _, _, scenario, common, resolutions, _, _ = PROBLEMS[problem]
    label, sets = next(r for r in resolutions if r[0] == res)
    run = os.path.join(out, problem, choice, res.replace("^", "_"))
    cpu_file = os.path.join(run, "cpu_seconds")
    if os.path.exists(cpu_file):
        return run
    args = [NEBULA, "run", os.path.join(ROOT, "scenarios", scenario), "--quiet", "--overwrite",
            "--threads", "1", "--out", run, "--set", "outputs.profile_plot=false"]
    for s in common + sets + CHOICES[choice]:
        args += ["--set", s]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, _, usage = os.wait4(proc.pid, 0)
    with open(cpu_file, "w") as f:
        f.write(f"{usage.ru_utime + usage.ru_stime}\n")
    return run


def front(points):
    """The runs no other run beats on both CPU time and error, cheapest first."""
    best, out = float("inf"), []
    for p in sorted(points):
        if p[1] < best:
            best = p[1]
            out.append(p)
    return out


def plot(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    cols = min(2, len(names))
    rows = (len(names) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 4.5 * rows), squeeze=False)
    colour = {c: f"C{k}" for k, c in enumerate(CHOICES)}
    for ax in axes.flat[len(names):]:
        ax.axis("off")
    for ax, name in zip(axes.flat, names):
        title, label = PROBLEMS[name][0], PROBLEMS[name][1]
        everything = []
        for choice, rows in results[name].items():
            pts = [(cpu, err) for _, cpu, err, _ in rows if err is not None]
            everything += pts
            if pts:
                ax.plot(*zip(*pts), "o-", color=colour[choice], label=choice)
                for (res, cpu, err, _) in rows:
                    if err is not None:
                        ax.annotate(res, (cpu, err), fontsize=7, xytext=(3, 3),
                                    textcoords="offset points")
        best = front(everything)
        if best:
            ax.step(*zip(*best), "k--", where="post", lw=1, label="best front")
            ax.plot(*zip(*best), "ks", mfc="none", ms=9)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU seconds (one thread)")
        ax.set_ylabel(label)
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--out", default=os.path.join(ROOT, "runs", "pareto"))
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--only", nargs="*", choices=list(PROBLEMS))
    p.add_argument("--choices", nargs="*", choices=list(CHOICES))
    a = p.parse_args()
    subprocess.run(["cargo", "build", "--release", "-q"], cwd=ROOT, check=True)
    problems = a.only or list(PROBLEMS)
    jobs = [(q, res, c) for q in problems for res, _ in PROBLEMS[q][4] for c in PROBLEMS[q][6]
            if not a.choices or c in a.choices]
    with cf.ThreadPoolExecutor(a.jobs) as pool:
        futures = {j: pool.submit(run_one, a.out, *j) for j in jobs}
    results = {}
    print("| problem | choice | resolution | particles | steps | CPU s | error | front |")
    print("|---|---|---|---|---|---|---|---|")
    table = []
    for (q, res, c) in jobs:
        run = futures[(q, res, c)].result()
        with open(os.path.join(run, "cpu_seconds")) as f:
            cpu = float(f.read())
        try:
            with open(os.path.join(run, "summary.json")) as f:
                summary = json.load(f)
            completed = summary["status"] == "completed"
            err = PROBLEMS[q][5](run, summary) if completed else None
            note = "" if err is not None else ("no measure" if completed else summary["status"])
            size = (summary["particles"], summary["steps"])
        except (OSError, KeyError, ValueError, IndexError) as e:
            err, note, size = None, f"failed ({e})", ("", "")
        results.setdefault(q, {}).setdefault(c, []).append((res, cpu, err, note))
        table.append((q, c, res, size, cpu, err, note))
    fronts = {q: front([(cpu, err) for rows in results[q].values()
                        for _, cpu, err, _ in rows if err is not None]) for q in results}
    for q, c, res, (n, steps), cpu, err, note in table:
        on = "yes" if err is not None and (cpu, err) in fronts[q] else ""
        shown = f"{err:.4g}" if err is not None else note
        print(f"| {q} | {c} | {res} | {n} | {steps} | {cpu:.1f} | {shown} | {on} |")
    os.makedirs(a.out, exist_ok=True)
    plot(results, os.path.join(a.out, "pareto.png"))
    print(f"\nfigure: {os.path.join(a.out, 'pareto.png')}")


if __name__ == "__main__":
    sys.exit(main())
