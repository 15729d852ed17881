#!/usr/bin/env python3
"""Accuracy tables: the paper's scheme against the modern options, problem by problem.

Every problem runs once per column (the same scenario with the column's `--set` options), one
thread per run, `--jobs` runs at a time, and the figures are read back from `summary.json` and
the last snapshot. Prints a markdown table per problem group; BENCHMARKS.md keeps them.

Usage: benches/accuracy.py [--out DIR] [--jobs N] [--only NAME ...] [--columns NAME ...]
(runs already in DIR are reused, so an interrupted sweep goes on where it stopped).
"""

import argparse
import concurrent.futures as cf
import csv
import glob
import json
import math
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NEBULA = os.path.join(ROOT, "target", "release", "nebula")

COND = "hydro.conductivity=Some((alpha_u: 1.0, signal: Velocity))"
BLOCK = "integrator=Leapfrog(courant: 0.6, block: true, limiter: 2)"
BETA2 = "hydro.viscosity.beta=2.0"
# The paper's scheme written out, so that the columns mean the same runs whatever the defaults.
PAPER = ["integrator=Rk2(courant: 0.3)", "hydro.viscosity.beta=0.5", "hydro.conductivity=None"]
CD = "hydro.viscosity.switch=CullenDehnen(alpha_min: 0.0)"
WC4 = "hydro.kernel=WendlandC4"
WC6 = "hydro.kernel=WendlandC6"

# The paper's scheme is RK2 and the M4 cubic spline with the Balsara switch at beta = 0.5; each
# column adds one option, and `best` the combination that measured best: conductivity in 1D
# (where the cubic spline on its lattice is exact and the Wendland kernels are not),
# conductivity and Wendland C6 in 2D. The `block` columns are the defaults' candidates:
# individual time steps, then beta = 2, then conductivity.
COLUMNS = {
    "paper": PAPER,
    "+cond": PAPER + [COND],
    "+CD": PAPER + [CD],
    "+C4": PAPER + [WC4],
    "best": PAPER + [COND],
    "block": PAPER[1:] + [BLOCK],
    "block+beta2": PAPER[2:] + [BLOCK, BETA2],
    "block+beta2+cond": [BLOCK, BETA2, COND],
}
BEST_2D = PAPER + [COND, WC6]


def toro(left, right, end_time):
    """Toro's test as the Toro-5 scenario with other states: equal masses, 800 per unit length."""
    (rl, vl, pl), (rr, vr, pr) = left, right
    dl, dr = 1 / 800, 1 / 800 * rl / rr
    state = "(density: {}, velocity: [{}], pressure: {})"
    regions = (
        f"[(shape: Box(min: [-1.4], max: [0.5]), spacing: {dl}, state: {state.format(rl, vl, pl)}),"
        f" (shape: Box(min: [0.5], max: [1.5]), spacing: {dr}, state: {state.format(rr, vr, pr)})]"
    )
    verify = (
        f"Some(Riemann(left: (density: {rl}, velocity: {vl}, pressure: {pl}),"
        f" right: (density: {rr}, velocity: {vr}, pressure: {pr}), x0: 0.5, interval: (0.0, 1.0)))"
    )
    return ("toro5_800.ron", [f"regions={regions}", f"end_time={end_time}", f"verify={verify}"])


def last_snapshot(run):
    files = sorted(glob.glob(os.path.join(run, "snapshots", "snap_*.csv")))
    with open(files[-1]) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def riemann(run, summary):
    l1 = summary["verify"]["L1"]
    return f"{l1['rho']:.4f} / {l1['v']:.4f} / {l1['p']:.3g} / {l1['u']:.3g}"


def toro5(run, summary):
    rows = last_snapshot(run)
    peak = max(r["p"] for r in rows if 0.7 < r["x"] < 0.9)
    return riemann(run, summary) + f" (contact p {peak:.0f})"


def last_measure(summary, name):
    for rec in reversed(summary["measurements"]):
        for key, value in rec["values"]:
            if key == name:
                return value
    raise KeyError(name)


def gresho(run, summary):
    return f"{last_measure(summary, 'L1_v_phi'):.4f}"


def radial_bins(rows, key, centre, r_max, bins):
    axes = "xyz"[:len(centre)]
    sums, counts = [0.0] * bins, [0] * bins
    for r in rows:
        d = math.dist([r[a] for a in axes], centre)
        k = int(d / r_max * bins)
        if k < bins:
            sums[k] += r[key]
            counts[k] += 1
    return [(r_max * (k + 0.5) / bins, s / c) for k, (s, c) in enumerate(zip(sums, counts)) if c]


def sedov(run, summary):
    # Bins one particle spacing wide; the exact shock sits at R = 0.3.
    prof = radial_bins(last_snapshot(run), "rho", (0.0, 0.0), 0.5, 64)
    r, rho = max(prof, key=lambda p: p[1])
    return f"R_peak {r:.4f} ({100 * (r / 0.3 - 1):+.1f}%), peak rho {rho:.2f} (jump 6)"


def sedov_3d(run, summary):
    # Bins 0.005 wide; the similarity radius at t = 0.0669 (E = 1, rho = 1, gamma = 5/3) is
    # 1.15167 (E t^2 / rho)^(1/5).
    r_exact = 1.15167 * (0.0669 ** 2) ** 0.2
    prof = radial_bins(last_snapshot(run), "rho", (0.5, 0.5, 0.5), 0.5, 100)
    r, rho = max(prof, key=lambda p: p[1])
    return f"R_peak {r:.4f} ({100 * (r / r_exact - 1):+.2f}% of {r_exact:.4f}), peak rho {rho:.2f} (jump 4)"


def noh(run, summary):
    rows = last_snapshot(run)
    centre = [r["u"] for r in rows if math.hypot(r["x"], r["y"]) < 0.03]
    u = sum(centre) / len(centre)
    return f"u(r<0.03) {u:.3f} ({u / 0.5:.2f} of 0.5)"


def kh_amplitude(rows):
    """The sin(4 pi x) mode of v_y at the two interfaces, weighted by exp(-4 pi |y - y_i|)."""
    s = c = w = 0.0
    for r in rows:
        d = min(abs(r["y"] - 0.25), abs(r["y"] - 0.75))
        k = r["m"] * math.exp(-4 * math.pi * d)
        s += k * r["vy"] * math.sin(4 * math.pi * r["x"])
        c += k * r["vy"] * math.cos(4 * math.pi * r["x"])
        w += k
    return 2 * math.hypot(s, c) / w


def kh(run, summary):
    files = sorted(glob.glob(os.path.join(run, "snapshots", "snap_*.csv")))
    amp = []
    for f in files:
        with open(f) as fh:
            amp.append(kh_amplitude([{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]))
    return " / ".join(f"{a:.4f}" for a in amp)


def vacuum(run, summary):
    v = summary["verify"]
    return (f"L1 rho {v['L1']['rho']:.4f}, head {v['head']['measured']:.3f}"
            f" (exact {v['head']['exact']:.3f}), y spread {v['y_spread']:.3f}")


def isotropy(run, summary):
    vals = dict(summary["measurements"][-1]["values"])
    return (f"worst ring spread {vals['worst_spread']:.3f} (r = {vals['worst_spread_radius']:.2f}),"
            f" central rho {vals['central_density']:.3f}")


PROBLEMS = [
    ("toro1", "Toro 1 (Sod), 800", *toro((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 0.25), riemann),
    ("toro2", "Toro 2 (123), 800", *toro((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), 0.15), riemann),
    ("toro3", "Toro 3, 800", *toro((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01), 0.012), riemann),
    ("toro4", "Toro 4, 800", *toro((1.0, 0.0, 0.01), (1.0, 0.0, 100.0), 0.035), riemann),
    ("toro5", "Toro 5, 800", "toro5_800.ron", [], toro5),
    ("sod", "Sod (PySPH layout)", "sod.ron", [], riemann),
    ("gresho64", "Gresho 64^2, L1 v_phi at t = 1", "gresho.ron", ["outputs.maps=[]"], gresho),
    ("gresho128", "Gresho 128^2", "gresho.ron",
     ["outputs.maps=[]", "regions.0.spacing=0.0078125"], gresho),
    ("sedov", "Sedov 2D 128^2, t = 0.08928", "sedov_2d.ron", ["outputs.maps=[]"], sedov),
    ("sedov3d", "Sedov 3D 32^3 lattice, t = 0.0669", "../benches/sedov_3d_32.ron",
     ["outputs.every=null"], sedov_3d),
    ("noh", "Noh 2D 100^2, t = 0.6", "noh.ron", ["outputs.maps=[]", "regions.0.spacing=0.02"], noh),
    ("kh", "Kelvin-Helmholtz, v_y mode at t = 0, 0.5, 1", "kelvin_helmholtz.ron",
     ["outputs.maps=[]", "end_time=1.0"], kh),
    ("vacuum", "vacuum fan 200^2, t = 0.5", "vacuum_staggered_random.ron",
     ["outputs.maps=[]", "regions.0.spacing=0.005", "outputs.every=null"], vacuum),
    ("fig4", "Fig. 4 disk 200 across, t = 0.5", "disk_collapse.ron",
     ["outputs.maps=[]", "regions.0.spacing=0.01"], isotropy),
]


def run_one(out, problem, column):
    name, _, scenario, sets, _ = problem
    run = os.path.join(out, name, column)
    if os.path.exists(os.path.join(run, "summary.json")):
        return run
    args = [NEBULA, "run", os.path.join(ROOT, "scenarios", scenario), "--quiet", "--overwrite",
            "--threads", "1", "--out", run, "--set", "outputs.profile_plot=false"]
    options = BEST_2D if column == "best" and not name.startswith(("toro", "sod")) else COLUMNS[column]
    for s in sets + options:
        args += ["--set", s]
    subprocess.run(args, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return run


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--out", default=os.path.join(ROOT, "runs", "accuracy"))
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--only", nargs="*")
    p.add_argument("--columns", nargs="*", default=list(COLUMNS))
    a = p.parse_args()
    subprocess.run(["cargo", "build", "--release", "-q"], cwd=ROOT, check=True)
    problems = [q for q in PROBLEMS if not a.only or q[0] in a.only]
    with cf.ThreadPoolExecutor(a.jobs) as pool:
        futures = {(q[0], c): pool.submit(run_one, a.out, q, c) for q in problems for c in a.columns}
        print("| problem | " + " | ".join(a.columns) + " |")
        print("|---|" + "---|" * len(a.columns))
        for q in problems:
            cells = []
            for c in a.columns:
                run = futures[(q[0], c)].result()
                try:
                    with open(os.path.join(run, "summary.json")) as f:
                        summary = json.load(f)
                    cell = q[4](run, summary)
                    if summary["status"] != "completed":
                        cell += f" ({summary['status']})"
                    cell += f", {summary['wall_seconds']:.0f} s"
                except (OSError, KeyError, ValueError, IndexError) as e:
                    cell = f"failed ({e})"
                cells.append(cell)
            print(f"| {q[1]} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
